"""Floquet analysis of the time-periodic (anisotropic) hub, rotorjax.floquet.

References: numpy eigenvalues of the isotropic loop (exp(lambda T)), scipy's solve_ivp
integration of the fundamental matrix of the anisotropic hub typed in from Eq. 5.33-5.36,
the isotropic loop's eigenvalue onset (brentq on numpy eigenvalues in test_flexhub).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import rotorjax
from rotorjax import ClosedLoop, FlexHubPlant
from rotorjax.analysis import growth_rate, onset_map, onset_speeds
from rotorjax.cli import main
from rotorjax.floquet import default_steps, monodromy_matrices, periods

MS, MR, KH, CH, KX, KI, KP, KD = 0.238, 0.567, 2000.0, 4.84, 5508.1229836124485, 11.016245967224897, -1000.0, -5.0


def _hub_rhs(t, q, W, dkH, dcH):
    """Eq. 5.28-5.36 typed in: the rim (Q3, Q4 of Eq. 5.35/5.36), the shaft with the opposite hub
    force and two AMBs (Eq. 5.44/5.45, the thesis preset's sign convention), q (8,)."""
    xS, yS, xR, yR, vxS, vyS, vxR, vyR = q
    cX, cY, kX, kY = CH + dcH, CH - dcH, KH + dkH, KH - dkH
    c2, s2, sc = math.cos(W * t) ** 2, math.sin(W * t) ** 2, math.sin(W * t) * math.cos(W * t)
    Q3 = (cX * c2 + cY * s2) * ((vxS - vxR) + W * (yS - yR)) + sc * ((vyR - vyS) - W * (xR - xS)) * (cY - cX)
    Q4 = (cX * s2 + cY * c2) * ((vyS - vyR) - W * (xS - xR)) + sc * ((vxR - vxS) + W * (yR - yS)) * (cY - cX)
    fRx, fRy = Q3 - kX * (xR - xS), Q4 - kY * (yR - yS)
    fbx = 2 * (KX * xS + KI * (KP * xS + KD * vxS))
    fby = 2 * (KX * yS + KI * (KP * yS + KD * vyS))
    return np.array([vxS, vyS, vxR, vyR, (fbx - fRx) / MS, (fby - fRy) / MS, fRx / MR, fRy / MR])


def _hub_matrix(t, W, dkH, dcH):
    return np.stack([_hub_rhs(t, e, W, dkH, dcH) for e in np.eye(8)], axis=1)


def _reference_monodromy(W, dkH, dcH):
    T = math.pi / W

    def f(t, y):
        return (_hub_matrix(t, W, dkH, dcH) @ y.reshape(8, 8)).ravel()

    sol = solve_ivp(f, (0.0, T), np.eye(8).ravel(), method="DOP853", rtol=1e-13, atol=1e-16)
    assert sol.success
    return sol.y[:, -1].reshape(8, 8)


def _loop(**kw):
    return ClosedLoop(FlexHubPlant(form="anisotropic", **kw))


def test_monodromy_vs_solve_ivp():
    """Reference: scipy DOP853 (rtol 1e-13) on the fundamental matrix of Eq. 5.28-5.36 typed in:
    the default steps reach rtol 1e-10, and so the largest multiplier."""
    W, dkH, dcH = 90.0, 300.0, 2.0
    ref = _reference_monodromy(W, dkH, dcH)
    loop = _loop(omega=W, dkH=dkH, dcH=dcH)
    Phi = monodromy_matrices(loop, [W])[0]
    assert np.linalg.norm(Phi - ref) / np.linalg.norm(ref) < 1e-10
    mu = rotorjax.floquet_multipliers(loop, [W])[0]
    assert abs(abs(mu[0]) - np.abs(np.linalg.eigvals(ref)).max()) < 1e-10


def test_magnus_integrator_is_sixth_order():
    """Reference: the same scipy fundamental matrix; halving the step (64 -> 128 per period)
    divides the error by about 2^6 = 64."""
    W, dkH, dcH = 40.0, 300.0, 2.0
    ref = _reference_monodromy(W, dkH, dcH)
    loop = _loop(omega=W, dkH=dkH, dcH=dcH)
    assert default_steps(loop, [W]) == 128
    e64, e128 = (np.linalg.norm(monodromy_matrices(loop, [W], steps=n)[0] - ref) / np.linalg.norm(ref)
                 for n in (64, 128))
    assert 40.0 < e64 / e128 < 90.0


def test_isotropic_limit_multipliers_are_exp_lambda_T():
    """Reference: numpy eigenvalues lambda of the isotropic loop (Eq. 5.37-5.40): with kHX = kHY and
    cHX = cHY the multipliers are exp(lambda T), T = pi / Omega, and the exponents Re lambda."""
    ws = np.array([30.0, 80.0, 120.0])
    mu = rotorjax.floquet_multipliers(_loop(), ws, steps=64)  # A is constant: any step is exact
    ex = rotorjax.floquet_exponents(_loop(), ws, steps=64)
    for w, row, erow in zip(ws, mu, ex):
        lam = np.linalg.eigvals(_hub_matrix(0.0, w, 0.0, 0.0))  # Eq. 5.37-5.40
        ref = np.exp(lam * math.pi / w)
        for z in ref:
            assert np.min(np.abs(row - z)) < 1e-11 * np.abs(ref).max()
        big = np.abs(ref) > 1e-6 * np.abs(ref).max()  # exponents of multipliers above round-off
        np.testing.assert_allclose(np.sort(erow[np.abs(row) > 1e-6 * np.abs(row).max()]), np.sort(lam.real[big]),
                                   rtol=1e-9)


def test_stiffness_anisotropy_alone_is_time_invariant():
    """kHX != kHY with cHX = cHY: the hub's stiffness acts in the fixed frame (Eq. 5.22), so A is
    constant and the largest exponent is the largest real part of numpy's eigenvalues of A."""
    ws = np.array([60.0, 100.0])
    g = rotorjax.floquet_growth_rate(_loop(dkH=400.0), ws, steps=64)
    ref = [np.linalg.eigvals(_hub_matrix(0.0, w, 400.0, 0.0)).real.max() for w in ws]
    np.testing.assert_allclose(g, ref, rtol=1e-9)


def test_onset_speeds_dispatch_to_floquet():
    """Reference: with kHX = kHY, cHX = cHY the isotropic loop's onset, brentq on numpy eigenvalues
    of Eq. 5.37-5.40 typed in."""
    iso = brentq(lambda w: np.linalg.eigvals(_hub_matrix(0.0, w, 0.0, 0.0)).real.max(), 85.0, 95.0, xtol=1e-12)
    assert onset_speeds(_loop(), np.linspace(85.0, 95.0, 3)).speeds == pytest.approx([iso], rel=1e-7)


def test_onsets_and_map_dispatch_to_floquet():
    """growth_rate, onset_speeds and onset_map use the largest Floquet exponent for a periodic
    plant. References: with dcH = 0 the isotropic eigenvalue onset (brentq-checked in
    test_flexhub); with dcH = 2 the map's row equals floquet_growth_rate and the onset lies
    where the exponent changes sign."""
    ws = np.linspace(80.0, 100.0, 5)
    iso = onset_speeds(ClosedLoop(FlexHubPlant()), ws).speeds
    m = onset_map(_loop(), "dcH", [0.0, 2.0], ws)
    assert len(m.onsets[0]) == 1 and abs(m.onsets[0][0] - iso[0]) < 1e-6 * iso[0]
    np.testing.assert_allclose(m.max_real[:, 1], growth_rate(_loop(dcH=2.0), ws), rtol=1e-9, atol=1e-12)
    (w1,) = m.onsets[1]
    g = rotorjax.floquet_growth_rate(_loop(dcH=2.0), [w1 * (1 - 1e-6), w1 * (1 + 1e-6)])
    assert g[0] < 0 < g[1]
    assert onset_speeds(_loop(dcH=2.0), ws).speeds == pytest.approx([w1], rel=1e-7)


def test_periodic_plants_refuse_eigenvalues_and_bad_grids():
    """Input validation (no numerical reference)."""
    loop = _loop(dcH=1.0)
    assert loop.plant.period() is not None and FlexHubPlant().period() is None
    with pytest.raises(ValueError, match="time-periodic"):
        rotorjax.eigenvalues(loop, [80.0])
    with pytest.raises(ValueError, match="time-invariant"):
        rotorjax.floquet_multipliers(ClosedLoop(FlexHubPlant()), [80.0])
    mu = rotorjax.floquet_multipliers(loop, [0.0, 80.0])  # no period at rest: undefined, not refused
    assert np.isnan(mu[0]).all() and np.isfinite(mu[1]).all()
    with pytest.raises(ValueError, match=">= 0"):
        rotorjax.floquet_multipliers(loop, [-1.0, 80.0])
    with pytest.raises(ValueError, match="steps"):
        monodromy_matrices(loop, [80.0], steps=0)
    np.testing.assert_allclose(periods(loop, [80.0]), [math.pi / 80.0])
    assert default_steps(loop, [80.0]) >= 32


def test_cli_stability_uses_floquet(capsys):
    """The CLI's numbers are the API's (floquet_multipliers); bad input is one line, exit 2."""
    argv = ["stability", "flexhub", "--set", "form=anisotropic", "--set", "dcH=2", "--omega", "85:95:3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["analysis"] == "floquet"
    mu = rotorjax.floquet_multipliers(_loop(dcH=2.0), [85.0, 90.0, 95.0])
    np.testing.assert_allclose(out["max_multiplier"], np.abs(mu[:, 0]), rtol=1e-12)
    assert len(out["onset_speeds"]) == 1 and 90.0 < out["onset_speeds"][0] < 95.0
    assert main(argv[:-2] + ["0:95:3", "--json"]) == 0  # from rest: eigenvalues at 0 rad/s (no period)
    out = json.loads(capsys.readouterr().out)
    assert out["max_multiplier"][0] is None and out["period"][0] is None
    lam0 = np.linalg.eigvals(_hub_matrix(0.0, 0.0, 0.0, 2.0)).real.max()
    assert out["floquet_exponent"][0] == pytest.approx(lam0, rel=1e-9)
    aniso = ["stability", "flexhub", "--set", "form=anisotropic", "--set", "dcH=2"]
    for bad, says in ((aniso + ["--omega=-10:95:3"], ">= 0"),
                      (aniso + ["--omega", "85:95:3", "--sensitivity", "kH"], "time-periodic"),
                      (aniso + ["--omega", "85:95:3", "--mode", "sampled"], "time-periodic"),
                      (["stability", "flexhub", "--set", "form=elliptic", "--omega", "85:95:3"], "isotropic, anisotropic"),
                      (["stability", "flexhub", "--set", "kH=stiff", "--omega", "85:95:3"], "must be a number")):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:") and says in err[0], err
