"""The command line, run in-process (rotorjax.cli.main) as a user would call it."""

import json

import numpy as np
import pytest

import rotorjax
from rotorjax.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_params_json(capsys):
    code, out, _ = run(capsys, "params", "jeffcott", "--json")
    assert code == 0
    names = {p["name"] for p in json.loads(out)["parameters"]}
    assert {"m", "ci", "Kx", "Ki", "Kp", "Kd"} <= names


def test_simulate_scenario_json_and_plot(capsys, tmp_path):
    png = tmp_path / "f.png"
    code, out, _ = run(capsys, "simulate", "jeffcott", "--scenario", "fig6.3", "--json", "--plot", str(png))
    assert code == 0
    d = json.loads(out)
    for key in ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate", "verdict"):
        assert key in d
    assert d["verdict"] == "stable" and d["agrees_with_thesis"]
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_simulate_options(capsys):
    code, out, _ = run(capsys, "simulate", "jeffcott", "--omega", "30", "--dG", "0", "--t-end", "1",
                       "--x0", "1e-4,0", "--set", "ci=20", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["parameters"]["omega"] == 30 and d["parameters"]["ci"] == 20 and d["x0"][:2] == [1e-4, 0]
    assert d["verdict"] == "stable"


def test_stability_json_matches_closed_form(capsys):
    code, out, _ = run(capsys, "stability", "jeffcott", "--omega", "0:200:21", "--set", "ci=30", "--json")
    assert code == 0
    d = json.loads(out)
    assert len(d["omega"]) == len(d["max_real"]) == 21
    closed = float(rotorjax.JeffcottPlant(ci=30.0).onset_speed_closed_form())
    assert len(d["onset_speeds"]) == 1 and abs(d["onset_speeds"][0] - closed) < 1e-8 * closed


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "jeffcott", "--set", "m=-1"], "m must be > 0"),
    (["simulate", "jeffcott", "--set", "m=nan"], "finite"),
    (["simulate", "jeffcott", "--set", "zz=1"], "unknown parameter 'zz'"),
    (["simulate", "jeffcott", "--scenario", "fig0"], "unknown scenario"),
    (["simulate", "nomodel"], "unknown model"),
    (["simulate", "jefcott"], "unknown model 'jefcott'; did you mean 'jeffcott'?"),
    (["stability", "jeffcott", "--omega", "100:0:5"], "reversed"),
    (["stability", "jeffcott", "--omega", "0:100:0"], "empty"),
    (["stability", "jeffcott", "--omega", "abc"], "START:STOP:N"),
    (["simulate", "jeffcott", "--x0", "1,2,3"], "--x0"),
    (["simulate", "jeffcott", "--t-end", "-1"], "t-end"),
    (["simulate", "jeffcott", "--preset", "nope"], "unknown preset"),
    (["simulate", "jeffcott", "--x0="], "--x0 expects 2 displacements"),
    (["simulate", "flexhub", "--x0", "1e-4,0"], "--x0 expects 4 displacements"),
    (["simulate", "jeffcott", "--t-on-G", "-1"], "t_on_G must be >= 0"),
    (["simulate", "jeffcott", "--omega", "1", "--omega", "2"], "more than once"),
    (["stability", "jeffcott", "--omega", "-10:10:3"], "speeds must be >= 0"),
    (["stability", "jeffcott", "--omega", "nan:5:3"], "finite"),
    (["stability", "jeffcott", "--omega", "0:200:1000000000"], "ROTORJAX_MAX_POINTS"),
    (["stability", "jeffcott", "--omega", "1:10:3", "--out", "/"], "must end in .npz"),
    (["stability", "jeffcott", "--omega", "1:10:3", "--out", "/no/such/dir/m.npz"], "does not exist"),
    (["simulate", "jeffcott", "--plot", "/"], "is a directory"),
    (["scenarios", "nosuch"], "unknown model"),
    (["tune", "jeffcott", "--omega", "50", "--t-end", "0.2,0.1"], "strictly increasing"),
    (["simulate", "jeffcott", "--x0", "3e-3,0"], "not inside the clearance"),
    (["simulate", "jeffcott", "--set", "clearance=1e-3"], "give --x0 inside the clearance"),
    (["sweep", "jeffcott", "--omega", "50", "--x0=0,-1e300"], "not inside the clearance"),
    (["simulate", "jeffcott", "--set", "ci=3", "--set", "ci=4"], "--set ci given more than once"),
    (["simulate", "jeffcott", "--omega", "5", "--set", "omega=3"], "omega given twice"),
    (["sweep", "jeffcott", "--omega", "5", "--set", "omega=3"], "omega given twice"),
    (["spr", "jeffcott", "--omega", "5", "--set", "omega=3"], "omega given twice"),
    (["simulate", "jeffcott", "--observer-poles="], "--observer-poles expects"),
    ([], "no command given"),
    (["tune", "jeffcott", "--omega", "50", "--scan", "dG=1:1e300:1000000000"], "ROTORJAX_MAX_POINTS"),
    # 4 mu0 Ag N^2 IB^2 / d^3 overflows float64 for each of these (1e400 N/m and more)
    (["spr", "flexshaft", "--set", "N=1e200"], "Kx = 4 mu0 Ag N^2 IB^2 / d^3 = inf"),
    (["spr", "flexshaft", "--set", "IB=1e200"], "Kx = 4 mu0 Ag N^2 IB^2 / d^3 = inf"),
    (["spr", "flexshaft", "--set", "d=1e-200"], "must be finite and Ki > 0"),
    (["stability", "jeffcott", "--omega", "0:1e300:3"], "speeds must be <= 1e+06 rad/s"),
    (["sweep", "jeffcott", "--omega", "2e6", "--t-end", "1"], "omega must be <= 1e+06 rad/s"),
])
def test_bad_input_one_line_error(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rotorjax: error:") and needle in lines[0], err


def test_modes_json(capsys):
    code, out, _ = run(capsys, "modes", "--json")
    assert code == 0
    w = json.loads(out)["natural_frequencies_rad_s"]
    assert w == sorted(w) and len(w) >= 4
    # Table 5.3 of the thesis: first flexible free-free mode 95.6 rad/s (listed twice at speed 0)
    assert abs(w[0] - 95.6) < 0.005 * 95.6 and abs(w[1] - w[0]) < 1e-6 * w[0]


def test_modes_missing_file(capsys):
    code, _, err = run(capsys, "modes", "--rotor", "/no/such/rotor.toml")
    assert code == 2 and "not found" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("content, needle", [
    (None, "is a directory"),
    (b'name = "\xff\xfe"\n', "not UTF-8"),
    (b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply"),
])
def test_rotor_file_errors_one_line(capsys, tmp_path, content, needle):
    path = tmp_path
    if content is not None:
        path = tmp_path / "r.toml"
        path.write_bytes(content)
    code, _, err = run(capsys, "modes", "--rotor", str(path))
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_bearing_stiffness_outside_physical_range(capsys, tmp_path):
    """kxx = 1e300 N/m would give natural frequencies of ~1e150 rad/s: refused with the entry named."""
    path = tmp_path / "r.toml"
    path.write_text(
        "[material]\nE = 2.0e11\nG = 8.0e10\nrho = 7800\n"
        "[[shaft]]\nlength = 0.5\nouter_diameter = 0.05\nn_elements = 2\n"
        "[[bearing]]\nnode = 0\nkxx = 1e300\nkyy = 1e6\n[[bearing]]\nnode = 2\nkxx = 1e6\nkyy = 1e6\n"
    )
    code, _, err = run(capsys, "modes", "--rotor", str(path))
    assert code == 2 and "bearing[0].kxx must be within +-1e+16" in err and len(err.strip().splitlines()) == 1


def test_device_file_is_not_a_rotor(capsys):
    code, _, err = run(capsys, "modes", "--rotor", "/dev/null")
    assert code == 2 and "not a regular file" in err


def _strict(text):
    """JSON without NaN / Infinity tokens."""
    def refuse(token):
        raise AssertionError(f"non-strict JSON token {token}")
    return json.loads(text, parse_constant=refuse)


def test_sweep_step_guard_names_the_step_and_the_finer_step_agrees_with_diffrax(capsys):
    """The fixed 0.5 ms step blows up at omega 50, dG 1e12 (rotorjax.etd, "Step guard"): not a touchdown
    but step_unstable with the step to use; at that step (and short runs allowed) the run is stable, as the
    adaptive diffrax run of simulate is."""
    base = ["sweep", "jeffcott", "--omega", "50", "--dG", "1e12", "--t-end", "0.2"]
    code, out, _ = run(capsys, *base)
    assert code == 0 and "step_unstable" in out and "rerun with --dt 0.0001" in out
    assert "reached" not in out and "nan" not in out
    assert "stable: 0, unstable: 0, undetermined: 1" in out
    code, out, _ = run(capsys, *base, "--json")
    d = _strict(out)
    assert d["status"] == [["step_unstable"]] and d["verdict"] == [["undetermined"]]
    assert d["dt_suggested"] == [[1e-4]] and d["max_displacement"] == [[None]]
    assert 0.1 < d["t_final"][0][0] < 0.1245 and d["step_error"][0][0] > 0.1  # refused before the gap

    code, out, _ = run(capsys, *base, "--dt", "1e-4", "--allow-short", "--json")
    fine = _strict(out)
    assert code == 0 and fine["verdict"] == [["stable"]] and fine["status"] == [["ok"]] and fine["short"] == [[True]]
    assert fine["dt_suggested"] == [[None]] and fine["step_error"][0][0] < 0.1
    code, out, _ = run(capsys, "simulate", "jeffcott", "--omega", "50", "--dG", "1e12", "--t-end", "0.2",
                       "--allow-short", "--json")
    ref = _strict(out)
    assert code == 0 and ref["verdict"] == "stable" and ref["status"] == "ok" and ref["short"]
    clearance = rotorjax.JeffcottPlant().clearance
    assert ref["max_displacement"] < clearance and fine["max_displacement"][0][0] < clearance
    np.testing.assert_allclose(fine["max_displacement"][0][0], ref["max_displacement"], rtol=1e-6)


def test_simulate_short_horizon_undetermined_unless_allowed(capsys):
    """Under 1 s the final second is missing: verdict undetermined (too_short) with a note naming
    --allow-short; with it status ok, short, judged by the gap; undefined metrics are null / 'undefined'."""
    argv = ["simulate", "jeffcott", "--t-end", "0.5"]
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "too_short" in out and "undetermined" in out and "--allow-short" in out
    assert "nan" not in out.lower() and "final_amplitude    undefined" in out
    code, out, _ = run(capsys, *argv, "--json")
    d = _strict(out)
    assert d["status"] == "too_short" and d["verdict"] == "undetermined" and not d["determined"]
    assert d["final_amplitude"] is None and d["growth_rate"] is None and d["sync_amplitude"] is None
    assert d["max_displacement"] == pytest.approx(1.2e-3, rel=1e-9)  # the default start, decaying after it
    code, out, _ = run(capsys, *argv, "--allow-short", "--json")
    d = _strict(out)
    assert d["status"] == "ok" and d["short"] and d["verdict"] == "stable" and d["final_amplitude"] is None
    code, out, _ = run(capsys, "simulate", "jeffcott", "--scenario", "fig6.3", "--t-end", "0.5", "--json")
    d = _strict(out)
    assert d["verdict"] == "undetermined" and d["agrees_with_thesis"] is None


def test_sweep_counts_stable_unstable_undetermined(capsys):
    """Four runs of 1 s: stable (omega 40), touchdown (omega 60; the non-adaptive loop's onset lies
    between, 45 rad/s) and two runs the 0.5 ms step cannot resolve (dG 1e12)."""
    code, out, _ = run(capsys, "sweep", "jeffcott", "--omega", "40:60:2", "--dG", "0:1e12:2", "--t-end", "1")
    assert code == 0 and "stable: 1, unstable: 1, undetermined: 2 (step_unstable: 2)" in out
    assert "nan" not in out.lower() and "reached_gap at" in out
    code, out, _ = run(capsys, "stability", "jeffcott", "--omega", "40:60:201", "--json")
    onset = _strict(out)["onset_speeds"]
    assert len(onset) == 1 and 40 < onset[0] < 60


def test_sweep_save_series_checks_the_output_first(capsys, tmp_path, monkeypatch):
    """--save-series validates --out and takes the sweep's lock before computing."""
    import rotorjax.cli._sweep as cli_sweep

    computed = []
    real = cli_sweep.sweep
    monkeypatch.setattr(cli_sweep, "sweep", lambda *a, **k: (computed.append(1), real(*a, **k))[1])
    argv = ["sweep", "jeffcott", "--omega", "40", "--t-end", "0.05", "--allow-short", "--save-series"]
    for out, needle in ((tmp_path / "x.txt", "must be a .npz"), (tmp_path / "no" / "x.npz", "does not exist")):
        code, _, err = run(capsys, *argv, "--out", str(out))
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    out = tmp_path / "s.npz"
    (tmp_path / "s.npz.lock").write_text(json.dumps({"pid": 1, "host": "elsewhere"}))
    code, _, err = run(capsys, *argv, "--out", str(out))
    assert code == 2 and "another sweep holds" in err
    code, _, err = run(capsys, *argv, "--out", str(out), "--resume")
    assert code == 2 and "--resume" in err
    assert not computed
    (tmp_path / "s.npz.lock").unlink()
    code, _, err = run(capsys, *argv, "--out", str(out))
    assert code == 0 and computed and not (tmp_path / "s.npz.lock").exists()
    with np.load(out) as z:
        assert z["series_displacements"].shape == (1, 101, 2) and np.isnan(z["dt_suggested"]).all()


@pytest.mark.parametrize("argv,needle", [
    (["sweep", "jeffcott", "--omega", "50", "--t-end", "1e300"], "<= 1000 s"),
    (["sweep", "jeffcott", "--omega", "50", "--t-end", "0.33"], "whole multiple of 0.05"),
    (["sweep", "jeffcott", "--omega", "50", "--t-end", "1", "--dt", "1e-300"], "exceed the limit"),
    (["sweep", "jeffcott", "--omega", "50", "--dt", "3e-4"], "--dt 0.0003"),
    (["sweep", "jeffcott", "--omega", "50", "--chunk", "0"], "--chunk must be >= 1"),
    (["simulate", "jeffcott", "--t-end", "1e300"], "<= 1000 s"),
    (["tune", "jeffcott", "--omega", "50", "--t-end", "1,5000"], "<= 1000 s"),
])
def test_horizon_and_step_refused_up_front(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("rotorjax: error:") and needle in lines[0], err


def _synopsis():
    """``{command: set of options}`` of the README's synopsis, its SYSTEM, GRID and SAMPLED
    abbreviations expanded."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    block = text.split("[start:synopsis]")[1].split("[end:synopsis]")[0]
    abbreviations = dict(re.findall(r"^([A-Z]+)\s+= (.*(?:\n {10}.*)*)", block, flags=re.M))
    commands, current = {}, None
    for line in block.splitlines():
        m = re.match(r"rotorjax (\w+)", line)
        if m:
            current = m.group(1)
            commands[current] = ""
        elif not line.startswith(" "):
            current = None
        if current is not None:
            commands[current] += " " + line
    options = {}
    for name, line in commands.items():
        for abbr, meaning in abbreviations.items():
            line = re.sub(rf"\b{abbr}\b", meaning, line)
        options[name] = set(re.findall(r"(?<![\w-])--[a-zA-Z][a-zA-Z0-9-]*", line))
    return options


def test_readme_synopsis_lists_every_option_of_every_command():
    """The README's synopsis against the parser: every command, and per command exactly the options
    the parser has (help aside)."""
    import argparse

    from rotorjax.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    synopsis = _synopsis()
    assert set(synopsis) == set(sub.choices)
    for name, parser in sub.choices.items():
        parsed = {o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"}
        assert synopsis[name] == parsed, (name, sorted(synopsis[name] - parsed), sorted(parsed - synopsis[name]))


@pytest.mark.parametrize("argv,expected", [
    (["--omega", "0,500,1500"], [0.0, 500.0, 1500.0]),
    (["--omega", "0:1500:4"], [0.0, 500.0, 1000.0, 1500.0]),
    (["--omega", "7"], [7.0]),
])
def test_grid_options_take_lists_and_ranges(argv, expected):
    """parse_range: a list A,B,C and START:STOP:N alike (numpy's linspace for the range)."""
    from rotorjax.cli import parse_range

    assert parse_range(argv[1]).tolist() == expected


@pytest.mark.parametrize("argv,needle", [
    (["stability", "jeffcott", "--omega", "50,40"], "strictly ascending"),
    (["stability", "jeffcott", "--omega", "50,x"], "a list A,B,C or START:STOP:N"),
    (["tune", "jeffcott", "--omega", "50", "--scan", "dG=5,1"], "strictly ascending"),
])
def test_grid_lists_refused_when_bad(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and needle in err, err


def test_list_grid_runs_and_plot_is_named(capsys, tmp_path):
    """stability --omega as a list runs those speeds, and --plot names its file on stderr (stdout
    keeps the strict JSON)."""
    png = tmp_path / "s.png"
    code, out, err = run(capsys, "stability", "jeffcott", "--omega", "0,100,200", "--json", "--plot", str(png))
    assert code == 0 and json.loads(out)["omega"] == [0.0, 100.0, 200.0]
    assert err.strip() == f"rotorjax stability: wrote {png}" and png.read_bytes()[:4] == b"\x89PNG"


def test_tune_notes_currents_above_the_bias():
    """A forward check whose peak control current exceeds the bias current (here 1 A) gets a note
    naming the point and the current; one at or below the bias gets none."""
    from types import SimpleNamespace

    from rotorjax.cli._tune import _bias_notes

    checks = [(SimpleNamespace(peak_current=0.4), SimpleNamespace(peak_current=1.0)),
              (SimpleNamespace(peak_current=2.5), SimpleNamespace(peak_current=0.9)),
              (SimpleNamespace(peak_current=float("nan")), SimpleNamespace(peak_current=1.2))]
    notes = _bias_notes([(50.0, None), (60.0, 0.005), (70.0, None)], checks, 1.0)
    assert len(notes) == 2
    assert notes[0].startswith("omega 60, imbalance 0.005: peak control current (initial 2.5 A) exceeds the bias")
    assert notes[1].startswith("omega 70: peak control current (tuned 1.2 A)")
