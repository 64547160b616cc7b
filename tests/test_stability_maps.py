"""Stability maps over (Omega, parameter), onset sensitivities, Campbell CLI.

References: the closed-form Jeffcott onset Omega_th = omega_n (1 + ce/ci) and its derivatives
d/dci = -omega_n ce/ci^2, d/dm = -Omega_th/(2 m); central differences of the hub's onset; numpy
eigenvalues of the thesis shaft's gyroscopic state matrix for the Campbell diagram.
"""

import json

import jax
import numpy as np
import scipy.linalg

from rotorjax import ClosedLoop, JeffcottPlant, get_model
from rotorjax.analysis import onset_sensitivity, onset_speeds
from rotorjax.cli import main


def test_onset_sensitivity_vs_closed_form():
    """Reference: d Omega_th/d ci = -omega_n ce/ci^2 and d Omega_th/d m = -Omega_th/(2 m) (closed form)."""
    p = JeffcottPlant()
    loop = ClosedLoop(p)
    w_star = float(p.onset_speed_closed_form())
    wn, ce, ci, m = float(p.natural_frequency), float(p.external_damping), float(p.ci), float(p.m)
    np.testing.assert_allclose(onset_sensitivity(loop, "ci", w_star), -wn * ce / ci**2, rtol=1e-6)
    np.testing.assert_allclose(onset_sensitivity(loop, "m", w_star), -w_star / (2 * m), rtol=1e-6)


def test_onset_sensitivity_vs_finite_difference_hub():
    """Reference: central difference (h = 1e-4 cH) of the hub's refined onset speed."""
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
    """Reference: the closed-form onset for each ci of the map and -omega_n ce/ci^2 for --sensitivity;
    the bad-input cases are input validation."""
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
    p = JeffcottPlant()
    wn, ce, ci = float(p.natural_frequency), float(p.external_damping), float(p.ci)
    np.testing.assert_allclose(out["onset_speeds"], [wn * (1 + ce / ci)], rtol=1e-8)
    np.testing.assert_allclose(out["onset_sensitivity"]["ci"], [-wn * ce / ci**2], rtol=1e-6)
    for argv, msg in ((["stability", "jeffcott", "--omega", "0:200:5", "--vary", "nope=1:2:2"], "--vary"),
                      (["stability", "jeffcott", "--omega", "0:200:5", "--vary", "m=-1:2:2"], "m must be > 0"),
                      (["stability", "jeffcott", "--omega", "0:200:5", "--sensitivity", "zz"], "unknown parameter"),
                      (["campbell", "--speed", "0:100:3", "--rotor", "/nonexistent.toml"], "not found")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err


def test_cli_campbell_vs_numpy_eigenvalues(capsys):
    """Reference: numpy eigenvalues of the thesis shaft's state matrix [[0, I], [-M^-1 K, -Omega M^-1 G]]
    (its assembled M, K, G; free-free; scipy eigh of (K, M) at rest): the four lowest positive
    frequencies above 1 rad/s per speed (below it: the rigid-body modes and the nutation at
    Omega Ip/Id < 0.05 rad/s)."""
    from rotorjax.fem import thesis_shaft

    assert main(["campbell", "--speed", "0:200:2", "--n", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    f = np.asarray(out["frequencies_rad_s"], dtype=float)
    mats = thesis_shaft().matrices()
    M, K, G = (np.asarray(a) for a in (mats.M, mats.K, mats.G))
    n = M.shape[0]
    MiK, MiG = np.linalg.solve(M, K), np.linalg.solve(M, G)
    assert out["speeds_rad_s"] == [0.0, 200.0]
    for i, om in enumerate(out["speeds_rad_s"]):
        if om == 0.0:  # no gyroscopics: the symmetric problem K v = w^2 M v, each frequency twice (x, y)
            w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
            im = np.sqrt(np.clip(w2, 0.0, None))
        else:
            im = np.linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)], [-MiK, -om * MiG]])).imag
        ref = np.sort(im[im > 1.0])[:4]
        np.testing.assert_allclose(f[i], ref, rtol=1e-7, err_msg=str(om))
    # gyroscopic splitting: the forward branch above the backward one, both around the rest value
    assert f[1, 0] < f[0, 0] < f[1, 1] and out["whirl"][1][:2] == ["backward", "forward"]


def test_onset_map_vs_numpy_brentq(capsys):
    """onset_map (all rows' brackets refined at once) vs scipy brentq on numpy eigenvalues of the hub's
    own A(Omega, cH), row by row (1e-8 relative); the map's values vs numpy eigvals; the CLI's
    --vary --sensitivity vs a central difference of those brentq onsets in kH."""
    import json

    import equinox as eqx
    from scipy.optimize import brentq

    from rotorjax import ClosedLoop, get_model
    from rotorjax.analysis import onset_map
    from rotorjax.cli import main

    plant = get_model("flexhub").make_plant("thesis")
    ws = np.linspace(0.0, 200.0, 101)
    cs = np.array([2.0, 5.0, 10.0, 20.0])

    matrix = jax.jit(lambda w, c, kH: eqx.tree_at(lambda q: (q.omega, q.cH, q.kH), plant, (w, c, kH)).linearise()[0])

    def max_re(w, c, kH=None):
        A = np.asarray(matrix(float(w), float(c), float(plant.kH) if kH is None else float(kH)))
        return np.max(np.linalg.eigvals(A).real)

    def first_onset(c, kH=None):
        g = [max_re(w, c, kH) for w in ws]
        i = next(k for k in range(len(ws) - 1) if g[k] < 0 <= g[k + 1])
        return brentq(lambda w: max_re(w, c, kH), ws[i], ws[i + 1], xtol=1e-13, rtol=1e-14)

    m = onset_map(ClosedLoop(plant), "cH", cs, ws)
    for j, c in enumerate(cs):
        np.testing.assert_allclose(m.max_real[::25, j], [max_re(w, c) for w in ws[::25]], rtol=1e-9, atol=1e-9)
        assert len(m.onsets[j]) == 1 and m.directions[j] == (1,)
        np.testing.assert_allclose(m.onsets[j][0], first_onset(c), rtol=1e-8)
    assert main(["stability", "flexhub", "--omega", "0:200:101", "--vary", "cH=10:20:2", "--sensitivity", "kH",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    kH = float(plant.kH)
    fd = (first_onset(10.0, kH * (1 + 1e-5)) - first_onset(10.0, kH * (1 - 1e-5))) / (2e-5 * kH)
    np.testing.assert_allclose(out["onset_sensitivity"]["kH"][0][0], fd, rtol=1e-4)
