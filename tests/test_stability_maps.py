"""Stability maps over (Omega, parameter), onset sensitivities, Campbell CLI."""

import json

import numpy as np
import pytest

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant, get_model
from rotorjax.analysis import onset_sensitivity, onset_speeds
from rotorjax.cli import main


def test_onset_sensitivity_vs_closed_form():
    p = JeffcottPlant()
    loop = ClosedLoop(p)
    w_star = float(p.onset_speed_closed_form())
    wn, ce, ci, m = float(p.natural_frequency), float(p.external_damping), float(p.ci), float(p.m)
    np.testing.assert_allclose(onset_sensitivity(loop, "ci", w_star), -wn * ce / ci**2, rtol=1e-6)
    np.testing.assert_allclose(onset_sensitivity(loop, "m", w_star), -w_star / (2 * m), rtol=1e-6)


def test_onset_sensitivity_vs_finite_difference_hub():
    spec = get_model("flexhub")
    grid = np.linspace(50, 120, 15)

    def onset(cH):
        return onset_speeds(ClosedLoop(spec.make_plant("thesis_code", {"cH": cH})), grid).speeds[0]

    cH0 = float(spec.make_plant("thesis_code").cH)
    h = 1e-4 * cH0
    fd = (onset(cH0 + h) - onset(cH0 - h)) / (2 * h)
    ift = onset_sensitivity(ClosedLoop(spec.make_plant("thesis_code")), "cH", onset(cH0))
    np.testing.assert_allclose(ift, fd, rtol=1e-4)


def test_cli_vary_map_and_sensitivity(tmp_path, capsys):
    assert main(["stability", "jeffcott", "--omega", "0:200:41", "--vary", "ci=20:120:3", "--json",
                 "--plot", str(tmp_path / "m.png"), "--out", str(tmp_path / "m.npz")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.asarray(out["max_real"]).shape == (41, 3)
    for ci, speeds in zip(out["vary"]["values"], out["onset_speeds"]):
        expected = float(JeffcottPlant(ci=ci).onset_speed_closed_form())
        np.testing.assert_allclose(speeds, [expected], rtol=1e-8)
    assert (tmp_path / "m.png").stat().st_size > 0
    assert main(["stability", "jeffcott", "--omega", "0:200:41", "--sensitivity", "ci", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["onset_sensitivity"]["ci"]) == 1
    for argv, msg in ((["stability", "jeffcott", "--omega", "0:200:5", "--vary", "nope=1:2:2"], "--vary"),
                      (["stability", "jeffcott", "--omega", "0:200:5", "--vary", "m=-1:2:2"], "m must be > 0"),
                      (["stability", "jeffcott", "--omega", "0:200:5", "--sensitivity", "zz"], "unknown parameter"),
                      (["campbell", "--speed", "0:100:3", "--rotor", "/nonexistent.toml"], "not found")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err


def test_cli_campbell_matches_modes(capsys):
    assert main(["campbell", "--speed", "0:200:3", "--n", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert main(["modes", "--n", "4", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["frequencies_rad_s"][0], modes["natural_frequencies_rad_s"], rtol=1e-6)
    # gyroscopic splitting grows with speed (forward up, backward down)
    f = np.asarray(out["frequencies_rad_s"], dtype=float)
    assert f[2, 1] - f[2, 0] > f[1, 1] - f[1, 0] > 0
