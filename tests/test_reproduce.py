"""``rotorjax reproduce`` on a fast subset: files written, HTML lists every run, verdicts as the tests assert.

Independent references: the adaptive diffrax run of the same loop (``rotorjax.simulate``) against
the batched ETDRK4 runs of the report, for the rows and for the interventions that explain a
disagreement (the thesis' verdict is the reference of ``holds``), the exact linear trajectory
(scipy expm) for gap times, numpy eigenvalues and brentq for Figure 5.5's onsets, Python's
html.parser and json for the files, and headless Chromium (slow test) for the page as a browser
renders it.
"""

import html.parser
import json
import os
import shutil
import subprocess

import equinox as eqx
import numpy as np
import pytest

from rotorjax import scenarios
from rotorjax.cli import main
from rotorjax.models import get_model

ONLY = "fig5.5,fig6.1,fig6.4"  # two compiled Jeffcott batches (no ADR; ADR with its dH = 0 reference) + eigenvalues
EXPECTED_RUNS = {(s, p) for s in ("fig6.1", "fig6.4") for p in ("thesis", "thesis_code")}
EXPECTED_ONSETS = {("fig5.5", p) for p in get_model("flexhub").presets}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    import contextlib
    import io

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        rc = main(["reproduce", "--out", str(out), "--only", ONLY, "--json"])
    assert rc == 0, err.getvalue()
    return out, json.loads(buf.getvalue()), err.getvalue()


class _Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.rows, self.images, self.external = [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and "data-scenario" in a:
            self.rows.append((a["data-scenario"], a["data-preset"], a["class"]))
        if tag == "img":
            self.images.append(a["src"][:30])
        for key in ("src", "href"):
            v = a.get(key)
            if v is not None and not (v.startswith("data:") or v.startswith("#")):
                self.external.append(v)


def test_files_written_and_progress(report):
    out, summary, err = report
    for name in ("index.html", "index.md", "verdicts.json"):
        assert (out / name).stat().st_size > 1000
    pngs = sorted(p.name for p in (out / "figures").iterdir())
    assert pngs == sorted(f"{s}_{p}.png" for s, p in EXPECTED_RUNS | EXPECTED_ONSETS)
    for p in (out / "figures").iterdir():
        assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 10_000
    assert "runs" in err and "finished" in err  # progress lines on stderr
    assert summary["rows"] == len(EXPECTED_RUNS | EXPECTED_ONSETS)
    assert summary["files"]["index.html"].endswith("index.html")


def test_json_schema(report):
    out, _, _ = report
    d = json.loads((out / "verdicts.json").read_text())
    assert d["schema"] == "rotorjax.reproduce/1"
    assert {"rotorjax", "jax", "numpy", "python"} <= set(d["versions"])
    assert d["run_time_s"] > 0 and "ETDRK4" in d["solver"]
    assert {(r["scenario"], r["preset"]) for r in d["scenarios"]} == EXPECTED_RUNS
    assert {(r["scenario"], r["preset"]) for r in d["figure_5_5"]} == EXPECTED_ONSETS
    for r in d["scenarios"]:
        assert r["verdict"] in ("stable", "unstable") and isinstance(r["agree"], bool)
        assert r["agree"] == (r["verdict"] == r["thesis_verdict"])
        for key in ("max_displacement_mm", "t_final"):
            assert isinstance(r[key], float)
        # the growth rate needs the final second inside the run: absent (null) for earlier gap stops
        assert (r["growth_rate"] is None) == (r["t_final"] < 1.0) and r["status"] in ("ok", "reached_gap")
        assert set(r["parameters"]) >= {"omega", "u"} and r["statement"]
        assert (r["gap_time"] is not None) == (r["max_displacement_mm"] >= 2.0)  # 2 mm air gap of both plants
        if r["cause_check"] is not None:
            c = r["cause_check"]
            assert r["disagreement"] and set(c) >= {"name", "intervention", "verdict_after", "holds", "measured",
                                                   "reference", "alone"}
            assert c["holds"] == (c["verdict_after"] == r["thesis_verdict"])
    assert len(d["seed_discrepancies"]) >= 5
    assert set(d["presets"]) == {"jeffcott/thesis", "jeffcott/thesis_code"} | {
        f"flexhub/{p}" for p in get_model("flexhub").presets}


def test_html_lists_every_run_and_links_its_figures(report):
    out, _, _ = report
    page = _Page()
    page.feed((out / "index.html").read_text())
    d = json.loads((out / "verdicts.json").read_text())
    assert {(s, p) for s, p, _ in page.rows} == EXPECTED_RUNS | EXPECTED_ONSETS
    agree = {(r["scenario"], r["preset"]): r["agree"] for r in d["scenarios"] + d["figure_5_5"]}
    for s, p, cls in page.rows:
        assert cls == ("yes" if agree[(s, p)] else "no")
    assert page.images == []  # figures linked, not embedded
    figs = sorted(v for v in page.external if v.startswith("figures/"))
    assert figs == sorted(f"figures/{s}_{p}.png" for s, p in EXPECTED_RUNS | EXPECTED_ONSETS)
    assert all((out / v).is_file() for v in figs) and set(page.external) == set(figs)  # nothing else outside
    assert (out / "index.html").stat().st_size < 200_000
    md = (out / "index.md").read_text()
    for s, p in EXPECTED_RUNS | EXPECTED_ONSETS:
        assert f"| {s} | " in md and f"({p})" in md
    row = next(r for r in d["scenarios"] if (r["scenario"], r["preset"]) == ("fig6.4", "thesis"))
    assert not row["agree"] and row["disagreement"] in md  # documented cause, in the table
    assert "fig6.4 (thesis)**: thesis: stable; ours: unstable (gap at 0.017 s)" in md  # ... and plainly


def test_undocumented_disagreement_is_called_so(report):
    """A row whose verdict differs from the thesis without a recorded cause for its preset (as
    fig6.9 under thesis_conditioned does in the full run) says so in the table."""
    import dataclasses

    from rotorjax.reproduce import load_report, render_html, render_markdown

    out, _, _ = report
    rep = load_report(str(out / "verdicts.json"))
    row = next(r for r in rep.rows if (r.scenario, r.preset) == ("fig6.4", "thesis_code"))
    fake = dataclasses.replace(row, verdict="unstable", agree=False, matches_documented=False, disagreement=None)
    rep = dataclasses.replace(rep, rows=(fake,), onsets=())
    md, page = render_markdown(rep), render_html(rep)
    for text in (md, page):
        assert "NOT DOCUMENTED for this preset" in text and "recorded for thesis: u = 0.05 kg m (a 5 mm eccentricity)" in text
    assert "0 of the 1 figures rerun here come out as the thesis reports them" in md
    assert "0 of 1 runs agree with the thesis' verdict and 1 do not." in md
    assert "the thesis' verdict came back in 0 of them; it did not in 1: fig6.4 (thesis_code)." in md


def test_intervention_rerun_vs_diffrax(report, sim):
    """fig6.4 (thesis): the report reruns the scenario with its cause's intervention (the listings'
    imbalance frequency 2 pi Omega); its verdict is the adaptive diffrax run's of the same changed
    loop, and ``holds`` is whether that verdict is the thesis' (stable). The headline counts it."""
    import math

    import rotorjax

    out, _, _ = report
    d = json.loads((out / "verdicts.json").read_text())
    row = next(r for r in d["scenarios"] if (r["scenario"], r["preset"]) == ("fig6.4", "thesis"))
    c = row["cause_check"]
    assert c["intervention"] == {"freq_factor": pytest.approx(2 * math.pi)}
    s = scenarios.get("fig6.4")
    loop = s.build("thesis", {"freq_factor": 2 * math.pi})
    ref = sim(loop, get_model("jeffcott").default_x0(loop.plant), s.t_end, rotorjax.SolverSettings())
    assert c["verdict_after"] == ref.metrics.verdict == "stable" and c["holds"] is True
    assert d["summary"]["explained"] == sum(1 for r in d["scenarios"] + d["figure_5_5"]
                                            if not r["agree"] and r["cause_check"] and r["cause_check"]["holds"])
    md = (out / "index.md").read_text()
    assert "intervention freq_factor = 6.28319 -> stable: the thesis' verdict" in md


def test_verdicts_match_diffrax(report, sim):
    """Each row's ETDRK4 verdict equals the adaptive diffrax verdict of the same loop and initial
    state."""
    import rotorjax

    out, _, _ = report
    d = json.loads((out / "verdicts.json").read_text())
    for r in d["scenarios"]:
        s = scenarios.get(r["scenario"])
        loop = s.build(r["preset"])
        ref = sim(loop, get_model(s.model).default_x0(loop.plant), s.t_end, rotorjax.SolverSettings())
        assert ref.metrics.verdict == r["verdict"], (r["scenario"], r["preset"])
        if bool(ref.stopped):
            # diffrax's Event fires at the end of the step that crosses the gap (no root finding):
            # never before the crossing, so never more than one ETDRK4 sample (0.5 ms) before ours
            t_ref = float(ref.metrics.t_final)
            assert t_ref - 0.05 < r["gap_time"] <= t_ref + 5e-4 + 1e-9, (r["scenario"], r["preset"], t_ref)
        else:
            np.testing.assert_allclose(r["max_displacement_mm"], float(ref.metrics.max_displacement) * 1e3, rtol=1e-3)
    # claim of fig6.4 (thesis_code): Hp reduces the synchronous amplitude (test_scenarios' check)
    r = next(r for r in d["scenarios"] if (r["scenario"], r["preset"]) == ("fig6.4", "thesis_code"))
    assert r["claim"] == "sync_reduced" and r["claim_holds"] and r["claim_ratio"] < 1


def test_gap_time_vs_exact_linear_trajectory(report):
    """fig6.1 (no ADR, u = 0, a linear loop): the reported gap time is the first 0.5 ms sample at or
    after the crossing of the exact trajectory expm(A t) x0 (scipy, 1e-5 s grid)."""
    import scipy.linalg

    out, _, _ = report
    d = json.loads((out / "verdicts.json").read_text())
    for r in (r for r in d["scenarios"] if r["scenario"] == "fig6.1"):
        loop = scenarios.get("fig6.1").build(r["preset"])
        A = np.asarray(loop.linear_matrix())
        x0 = np.asarray(get_model("jeffcott").default_x0(loop.plant))
        t = r["gap_time"] - 2e-3
        x = scipy.linalg.expm(A * t) @ x0
        step = scipy.linalg.expm(A * 1e-5)
        while np.max(np.abs(x[:2])) < 2e-3 and t < r["gap_time"] + 1e-3:
            x, t = step @ x, t + 1e-5
        assert r["gap_time"] - 5e-4 - 1e-5 <= t <= r["gap_time"] + 1e-9, (r["preset"], t, r["gap_time"])


def test_figure_55_onsets(report):
    """Onsets of the hub's PD loop: 91.387 (thesis) and 74.590 rad/s (thesis_code), numpy eigenvalues."""
    from scipy.optimize import brentq

    out, _, _ = report
    d = json.loads((out / "verdicts.json").read_text())
    rows = {r["preset"]: r for r in d["figure_5_5"]}
    for preset, agree in (("thesis", False), ("thesis_code", True)):
        spec = get_model("flexhub")

        plant = spec.make_plant(preset)

        def max_re(w):
            A = np.asarray(eqx.tree_at(lambda p: p.omega, plant, w).linearise()[0])
            return np.max(np.linalg.eigvals(A).real)

        ref = brentq(max_re, 72.0, 95.0, xtol=1e-10)
        np.testing.assert_allclose(rows[preset]["onset_speeds"][0], ref, rtol=1e-7)
        assert rows[preset]["agree"] is agree
        if not agree:
            # the documented cause: flexhub10.m's bearing constants (Kx = -10 N/m, Kd = -10) move the
            # onset into 70-80 rad/s; brentq on numpy eigenvalues of the plant with them set
            moved = eqx.tree_at(lambda p: (p.Kx, p.Kd), plant, (-10.0, -10.0))

            def max_re_moved(w):
                A = np.asarray(eqx.tree_at(lambda p: p.omega, moved, w).linearise()[0])
                return np.max(np.linalg.eigvals(A).real)

            ref_moved = brentq(max_re_moved, 60.0, 90.0, xtol=1e-10)
            c = rows[preset]["cause_check"]
            assert c["intervention"] == {"Kx": -10.0, "Kd": -10.0}
            assert c["holds"] and 70.0 <= ref_moved <= 80.0
            np.testing.assert_allclose(float(c["verdict_after"].split()[1]), ref_moved, rtol=1e-5)
            np.testing.assert_allclose(c["measured"], ref_moved, rtol=1e-5)
            np.testing.assert_allclose(c["reference"], ref, rtol=1e-5)
        else:
            assert rows[preset]["cause_check"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--preset", "nope"], "unknown preset 'nope'"),
        (["--only", "fig9.9*"], "nothing to run"),
        (["--only", "fig6.1", "--preset", "fe"], "nothing to run"),
    ],
)
def test_bad_input_one_line(capsys, tmp_path, argv, message):
    assert main(["reproduce", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("rotorjax: error:")


def test_unwritable_out_one_line(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker / "sub"), "--only", "fig6.1"]) == 2
    err = capsys.readouterr().err
    assert "cannot create output folder" in err and err.count("\n") == 1


def test_selection_patterns():
    from rotorjax.reproduce import select

    assert {n for n, _, _ in select(only="fig6.3")} == {"fig6.3"}  # exact name, not fig6.30-6.33
    assert {n for n, _, _ in select(only="fig6.2*")} == {"fig6.2"} | {f"fig6.2{i}" for i in range(10)}
    assert {n for n, _, _ in select(only="6.3")} == {"fig6.3", "fig6.30", "fig6.31", "fig6.32", "fig6.33"}
    assert {p for _, _, p in select(only="fig6.21", presets=["listing,fe"])} == {"listing", "fe"}
    full = select()
    assert len(full) == 4 + 7 * 2 + 13 * 4 + 13 * 4  # fig5.5 per hub preset, then every scenario and preset


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.slow
def test_html_renders_in_headless_chromium(report, tmp_path):
    """The page as a browser builds it: Chromium's DOM has the table rows."""
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium binary on PATH (Debian: apt-get install chromium)")
    out, _, _ = report
    url = "file://" + os.path.abspath(out / "index.html")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([exe, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    page = _Page()
    page.feed(dom)
    assert {(s, p) for s, p, _ in page.rows} == EXPECTED_RUNS | EXPECTED_ONSETS
    shot = tmp_path / "shot.png"
    subprocess.run([exe, *flags, f"--screenshot={shot}", "--window-size=1400,1000", url],
                   capture_output=True, timeout=120)
    assert shot.stat().st_size > 20_000  # a rendered page, not a blank one


def test_rerun_into_the_same_folder_removes_only_its_own_stale_figures(report, tmp_path):
    """A second report written into a folder removes the figures of earlier runs that it did not produce
    (named <scenario>_<preset>.png), keeps its own and any other file."""
    from rotorjax.reproduce import load_report, write_report

    out, _, _ = report
    again = tmp_path / "again"
    shutil.copytree(out, again)
    stale, other = again / "figures" / "fig6.9_thesis_code.png", again / "figures" / "my_notes.png"
    stale.write_bytes(b"\x89PNG old")
    other.write_bytes(b"\x89PNG mine")
    write_report(load_report(str(again / "verdicts.json")), str(again))
    names = sorted(p.name for p in (again / "figures").iterdir())
    assert names == sorted([f"{s}_{p}.png" for s, p in EXPECTED_RUNS | EXPECTED_ONSETS] + ["my_notes.png"])


# ---- alternative readings (rotorjax reproduce --readings) ------------------------------------


def test_reading_axes_per_model():
    """Each thesis model declares its reading axes; a row runs the full product of its axes where it
    is small (fig6.4: 2 x 2 x 3 = 12 readings, 11 besides the preset's), else each axis' other
    values alone (fig6.16: 1 + 1 + 2 + 1 + 1 + 1 = 7), and reading_loop applies the value the
    source gives (Table 5.1's kg m: the caption's 0.005 as u; a stop-free clearance)."""
    from rotorjax.models._readings import reading_loop

    for m in ("jeffcott", "flexhub", "flexshaft"):
        assert get_model(m).readings is not None and get_model(m).readings.axes
    s = scenarios.get("fig6.4")
    rs = get_model("jeffcott").readings
    alts, combined = rs.alternatives(s, "thesis")
    assert combined and len(alts) == 11 and rs.current(s, "thesis") not in alts
    loop, _ = reading_loop(s, "thesis", {"imbalance_unit": "kg m"})
    assert float(loop.plant.u) == pytest.approx(0.005)
    loop, _ = reading_loop(s, "thesis_code", {"frequency": "Omega", "clearance": "no stop"})
    assert float(loop.plant.freq_factor) == 1.0 and float(loop.plant.clearance) >= 1.0
    hub = scenarios.get("fig6.16")
    hub_rs = get_model("flexhub").readings
    alts, combined = hub_rs.alternatives(hub, "thesis")
    base = hub_rs.current(hub, "thesis")
    assert not combined and len(alts) == 7 and all(sum(a[k] != v for k, v in base.items()) == 1 for a in alts)
    with pytest.raises(ValueError, match="unknown value"):
        reading_loop(s, "thesis", {"clearance": "maybe"})
    with pytest.raises(ValueError, match="does not bear on"):
        reading_loop(scenarios.get("fig6.1"), "thesis", {"imbalance_unit": "kg m"})


def _fake_readings(rep):
    """Two reading entries for the report's disagreeing fig6.4 (thesis) row: one agreeing, one not."""
    base = {"scenario": "fig6.4", "model": "jeffcott", "preset": "thesis", "changed": ["clearance"],
            "structural": False, "thesis_verdict": "stable", "gap_time": None, "max_displacement_mm": 1.0,
            "status": "ok", "solver": None}
    return ({**base, "reading": {"imbalance_unit": "eccentricity", "frequency": "Omega", "clearance": "no stop"},
             "verdict": "stable", "agree": True},
            {**base, "reading": {"imbalance_unit": "eccentricity", "frequency": "Omega", "clearance": "retainer"},
             "verdict": "unstable", "agree": False})


def test_figures_reproduced_and_readings_table(report):
    """figures_reproduced: the figures with a row or a reading that agrees (counted here from the
    JSON's own entries); the HTML's readings table names the agreeing reading and links the figure."""
    import dataclasses

    from rotorjax.reproduce import load_report, render_html

    out, _, _ = report
    rep = load_report(str(out / "verdicts.json"))
    assert rep.as_dict()["readings"] is None and rep.as_dict()["summary"]["figures_reproduced"] == [
        f for f in ("fig5.5", "fig6.1", "fig6.4") if any(r.agree for r in rep.rows + rep.onsets if r.scenario == f)]
    rep = dataclasses.replace(rep, rows=tuple(r for r in rep.rows if r.preset == "thesis" or r.scenario != "fig6.4"),
                              readings=_fake_readings(rep), readings_note={})
    d = json.loads(json.dumps(rep.as_dict()))
    agreeing = {r["scenario"] for r in d["scenarios"] + d["figure_5_5"] if r["agree"]} | {
        e["scenario"] for e in d["readings"] if e["agree"]}
    assert set(d["summary"]["figures_reproduced"]) == agreeing and "fig6.4" in agreeing
    assert d["summary"]["figures_reproduced_by_readings_only"] == ["fig6.4"]
    page = render_html(rep)
    table = page.split("id='readings-table'", 1)[1].split("</table>", 1)[0]
    assert "thesis: clearance = no stop" in table and "retainer" not in table
    assert "<a href='figures/fig6.4_thesis.png'>fig6.4</a>" in table and "base64" not in page


@pytest.fixture(scope="module")
def readings_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("readings")
    import contextlib
    import io

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        rc = main(["reproduce", "--out", str(out), "--only", "fig6.4", "--preset", "thesis", "--readings", "--json"])
    assert rc == 0, err.getvalue()
    return out, json.loads(buf.getvalue())


@pytest.mark.slow
def test_readings_run_vs_public_api(readings_report, report, sim):
    """fig6.4 (thesis) with --readings: the row's own verdict is the run without readings'; the JSON
    lists every reading with its verdict; three readings rebuilt through the public API (the
    caption's u = 0.005 as kg m, a clearance of 1 m, a retainer of 1 mm inside the 2 mm gap) and
    run with rotorjax.simulate give the same verdicts; figures_reproduced counts the agreeing
    figures; the HTML has the readings table and links its figure."""
    import rotorjax

    out, summary = readings_report
    d = json.loads((out / "verdicts.json").read_text())
    plain = json.loads((report[0] / "verdicts.json").read_text())
    row = d["scenarios"][0]
    ref_row = next(r for r in plain["scenarios"] if (r["scenario"], r["preset"]) == ("fig6.4", "thesis"))
    assert row["verdict"] == ref_row["verdict"] and row["max_displacement_mm"] == ref_row["max_displacement_mm"]
    assert len(d["readings"]) == 11 and d["readings_note"]["jeffcott"]["combined"] == ["fig6.4 (thesis)"]
    for e in d["readings"]:
        assert set(e) >= {"scenario", "reading", "verdict", "agree"} and e["agree"] == (e["verdict"] == "stable")
        assert set(e["reading"]) == {"imbalance_unit", "frequency", "clearance"}
    s = scenarios.get("fig6.4")
    base = s.build("thesis")
    x0 = get_model("jeffcott").default_x0(base.plant)
    cases = {("kg m", "Omega", "stop"): s.build("thesis", {"u": 0.005}),
             ("eccentricity", "Omega", "no stop"): s.build("thesis", {"clearance": 1.0}),
             ("eccentricity", "Omega", "retainer"): rotorjax.ClosedLoop(
                 rotorjax.Retainer(base.plant, retainer_clearance=1e-3), base.controller)}
    for key, loop in cases.items():
        e = next(e for e in d["readings"] if tuple(e["reading"].values()) == key)
        ref = sim(loop, x0, s.t_end, rotorjax.ETDRK4())
        assert e["verdict"] == ref.metrics.verdict, key
        np.testing.assert_allclose(e["max_displacement_mm"], float(ref.metrics.max_displacement) * 1e3, rtol=1e-6)
    agreeing = {r["scenario"] for r in d["scenarios"] if r["agree"]} | {e["scenario"] for e in d["readings"]
                                                                         if e["agree"]}
    assert set(d["summary"]["figures_reproduced"]) == agreeing == set(summary["figures_reproduced"])
    page = (out / "index.html").read_text()
    assert "id='readings-table'" in page and "<a href='figures/fig6.4_thesis.png'>" in page
    assert "base64" not in page and "<details>" in page
