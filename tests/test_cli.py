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


def test_device_file_is_not_a_rotor(capsys):
    code, _, err = run(capsys, "modes", "--rotor", "/dev/null")
    assert code == 2 and "not a regular file" in err
