"""The frame of the flexible hub's anisotropy (``aniso_frame``: thesis, rotating, fixed).

References, all typed in from the equations and independent of the code under test:
- the rotating-frame equations of the hub whose anisotropy turns with it, second order in the
  rotating coordinates rho = R r with their own velocities (centrifugal, Coriolis and the
  bearings' circulatory terms written out), numpy eigenvalues;
- the fixed-frame, time-periodic form of the same hub, ``f_R = -R^T K R d - R^T C R (d' + Omega J
  d)``, scipy solve_ivp (DOP853) monodromy matrix; its multipliers are ``-exp(lambda pi / Omega)``
  of the rotating-frame eigenvalues (``R(pi) = -I``);
- the fixed-frame constant matrix of the support anisotropy, numpy eigenvalues;
- the undamped hub's unstable band: where the rotating frame's static stiffness (4 x 4,
  centrifugal softening) is singular (scipy brentq on its determinant), which for stiff bearings
  tends to the Jeffcott rotor's band sqrt(kHY/mR) < Omega < sqrt(kHX/mR);
- the isotropic plant (Eq. 5.37-5.40) in the isotropic limit.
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
from rotorjax.analysis import growth_rate, onset_map, onset_sensitivity, onset_speeds, stability_method
from rotorjax.cli import main
from rotorjax.controllers.fixed_gain import StateFeedback
from rotorjax.floquet import periods

MS, MR, KH, CH, KX, KI, KP, KD = 0.238, 0.567, 2000.0, 4.84, 5508.1229836124485, 11.016245967224897, -1000.0, -5.0
J = np.array([[0.0, 1.0], [-1.0, 0.0]])


def _fixed_rhs(t, q, W, frame, dkH, dcH, cH=CH, kp=KP):
    """The fixed-frame equations of each frame of anisotropy (hub force on the rim and the
    opposite on the shaft, two PD-levitated AMBs), q (8,)."""
    rS, rR, vS, vR = q[0:2], q[2:4], q[4:6], q[6:8]
    d, dv = rR - rS, vR - vS
    c, s = math.cos(W * t), math.sin(W * t)
    R = np.array([[c, s], [-s, c]])
    K, C = np.diag([KH + dkH, KH - dkH]), np.diag([cH + dcH, cH - dcH])
    rate = dv + W * J @ d
    if frame == "rotating":
        fR = -R.T @ K @ R @ d - R.T @ C @ R @ rate
    elif frame == "fixed":
        fR = -K @ d - C @ rate
    else:  # thesis
        fR = -K @ d - R.T @ C @ R @ rate
    fb = 2 * (KX * rS + KI * (kp * rS + KD * vS))
    return np.concatenate([vS, vR, (fb - fR) / MS, fR / MR])


def _fixed_matrix(t, W, frame, dkH, dcH, **kw):
    return np.stack([_fixed_rhs(t, e, W, frame, dkH, dcH, **kw) for e in np.eye(8)], axis=1)


def _rotating_frame_matrix(W, dkH, dcH, cH=CH, kp=KP):
    """The rotating-frame equations, state (rhoS, rhoR, rhoS', rhoR'):
    mR (rhoR'' - 2 W J rhoR' - W^2 rhoR) = -K delta - C delta',
    mS (rhoS'' - 2 W J rhoS' - W^2 rhoS) = 2 (KX + KI kp) rhoS + 2 KI KD (rhoS' - W J rhoS) + K delta + C delta'."""
    K, C = np.diag([KH + dkH, KH - dkH]), np.diag([cH + dcH, cH - dcH])
    Z, I = np.zeros((2, 2)), np.eye(2)
    M = np.block([[MS * I, Z], [Z, MR * I]])
    G = np.block([[-2 * W * MS * J - 2 * KI * KD * I + C, -C], [-C, -2 * W * MR * J + C]])  # on rho'
    Kst = np.block([[-MS * W**2 * I - 2 * (KX + KI * kp) * I + 2 * KI * KD * W * J + K, -K],
                    [-K, -MR * W**2 * I + K]])  # on rho
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((4, 4)), np.eye(4)], [-Minv @ Kst, -Minv @ G]])


def _reference_monodromy(W, frame, dkH, dcH):
    T = math.pi / W

    def f(t, y):
        return (_fixed_matrix(t, W, frame, dkH, dcH) @ y.reshape(8, 8)).ravel()

    sol = solve_ivp(f, (0.0, T), np.eye(8).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y[:, -1].reshape(8, 8)


def _loop(frame, **kw):
    return ClosedLoop(FlexHubPlant(form="anisotropic", aniso_frame=frame, **kw))


def _match(a, b, tol):
    """Every value of b has one of a within tol (the sets agree; sizes equal)."""
    assert len(a) == len(b)
    for z in b:
        assert np.min(np.abs(a - z)) < tol, (z, a)


def test_vector_fields_vs_typed_in_frames():
    """Each frame's vector field equals its fixed-frame equations typed in, at random states and
    times; ``rotating`` and ``fixed`` differ from ``thesis`` (Eq. 5.33-5.36 as printed)."""
    rng = np.random.default_rng(3)
    for frame in ("thesis", "rotating", "fixed"):
        p = FlexHubPlant(omega=70.0, dkH=150.0, dcH=1.3, form="anisotropic", aniso_frame=frame)
        for _ in range(3):
            q, t = rng.normal(size=8) * 1e-3, rng.uniform(0, 3)
            ref = _fixed_rhs(t, q, 70.0, frame, 150.0, 1.3)
            np.testing.assert_allclose(np.asarray(p.free_dynamics(t, q, np.zeros(2))), ref, rtol=1e-11,
                                       atol=1e-11 * np.abs(ref).max())
    assert FlexHubPlant(form="anisotropic", aniso_frame="fixed", dkH=1.0).period() is None
    assert FlexHubPlant(form="anisotropic", aniso_frame="fixed", dkH=1.0).is_linear


def test_rotating_frame_eigenvalues_vs_typed_in_rotating_equations():
    """Reference: numpy eigenvalues of the rotating-frame equations typed in (module docstring);
    the analysis uses them (``frame_eigenvalues``), their real parts are its growth rate."""
    ws = np.array([0.0, 40.0, 55.0, 120.0])
    loop = _loop("rotating", dkH=200.0, dcH=2.42)
    assert stability_method(loop, ws) == "frame_eigenvalues"
    lam = rotorjax.eigenvalues(loop, ws)
    for w, row in zip(ws, lam):
        ref = np.linalg.eigvals(_rotating_frame_matrix(w, 200.0, 2.42))
        _match(row, ref, 1e-9 * np.abs(ref).max())
    np.testing.assert_allclose(growth_rate(loop, ws),
                               [np.linalg.eigvals(_rotating_frame_matrix(w, 200.0, 2.42)).real.max() for w in ws],
                               rtol=1e-9, atol=1e-9)


def test_floquet_of_the_fixed_frame_form_vs_rotating_frame_eigenvalues():
    """Reference: scipy's monodromy matrix of the fixed-frame, time-periodic form of the rotating
    anisotropy; its multipliers are -exp(lambda T) of the typed-in rotating-frame eigenvalues
    (T = pi / Omega, R(T) = -I), and rotorjax's Floquet multipliers of the same plant agree."""
    W, dkH, dcH = 55.0, 200.0, 2.42  # inside the unstable band
    T = math.pi / W
    Phi = _reference_monodromy(W, "rotating", dkH, dcH)
    lam = np.linalg.eigvals(_rotating_frame_matrix(W, dkH, dcH))
    mu_ref = -np.exp(lam * T)
    _match(np.linalg.eigvals(Phi), mu_ref, 1e-9 * np.abs(mu_ref).max())
    mu = rotorjax.floquet_multipliers(_loop("rotating", dkH=dkH, dcH=dcH), [W])[0]
    _match(mu, mu_ref, 1e-9 * np.abs(mu_ref).max())
    assert np.abs(mu).max() > 1.0  # the band: unstable


def test_fixed_frame_eigenvalues_vs_typed_in_matrix():
    """Reference: numpy eigenvalues of the typed-in constant fixed-frame matrix."""
    ws = np.array([0.0, 80.0, 150.0])
    loop = _loop("fixed", dkH=800.0, dcH=2.42)
    assert stability_method(loop, ws) == "eigenvalues"
    for w, row in zip(ws, rotorjax.eigenvalues(loop, ws)):
        ref = np.linalg.eigvals(_fixed_matrix(0.3, w, "fixed", 800.0, 2.42))
        _match(row, ref, 1e-9 * np.abs(ref).max())


def test_isotropic_limit_of_every_frame():
    """Reference: the isotropic plant's largest real part (Eq. 5.37-5.40; numpy-checked in
    test_flexhub): without anisotropy every frame gives it (thesis: Floquet, 64 steps)."""
    ws = np.array([0.0, 60.0, 95.0])
    iso = rotorjax.max_real_part(ClosedLoop(FlexHubPlant()), ws)
    for frame in ("rotating", "fixed"):
        np.testing.assert_allclose(growth_rate(_loop(frame), ws), iso, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rotorjax.floquet_growth_rate(_loop("thesis"), ws, steps=64), iso, rtol=1e-9,
                               atol=1e-12)


def _static_det(W, kX, kY, kp):
    """det of the rotating frame's static stiffness of the undamped hub (cH = 0): a rotor
    standing still in the rotating frame (rho' = 0) exists where it vanishes; a real
    eigenvalue crosses 0 there."""
    K = np.diag([kX, kY])
    I = np.eye(2)
    kb, cb = -2 * (KX + KI * kp), -2 * KI * KD
    S = np.block([[(kb - MS * W**2) * I - cb * W * J + K, -K], [-K, K - MR * W**2 * I]])
    return np.linalg.det(S)


def test_undamped_band_is_between_the_critical_speeds():
    """Undamped hub (cH = dcH = 0), anisotropy turning with it: one unstable band, entered (+1)
    and left (-1) where the rotating frame's static stiffness is singular (brentq on its
    determinant); with stiff bearings (kp = -1e5 A/m) it tends to the Jeffcott rotor's band
    sqrt(kHY/mR) < Omega < sqrt(kHX/mR)."""
    dkH = 300.0
    kX, kY = KH + dkH, KH - dkH
    for kp, jeffcott in ((KP, None), (-1e5, 2e-3)):
        loop = _loop("rotating", dkH=dkH, cH=0.0, Kp=kp)
        o = onset_speeds(loop, np.linspace(0.0, 120.0, 121))
        lo, hi = math.sqrt(kY / MR), math.sqrt(kX / MR)
        a = brentq(lambda w: _static_det(w, kX, kY, kp), 0.9 * lo * (0.5 if jeffcott is None else 1), lo + 1.0,
                   xtol=1e-12)
        b = brentq(lambda w: _static_det(w, kX, kY, kp), lo + 1.0, hi * 1.01, xtol=1e-12)
        assert o.directions == (1, -1)
        np.testing.assert_allclose(o.speeds, [a, b], rtol=1e-7)
        if jeffcott is not None:
            np.testing.assert_allclose(o.speeds, [lo, hi], rtol=jeffcott)


def test_band_from_zero_speed_and_directions():
    """A grid from 0 rad/s works in every frame (eigenvalues at rest, where the thesis frame has
    no period); the rotating anisotropy's band comes out as an entering (+1) and a leaving (-1)
    onset, whose growth rates change sign (reference: the typed-in rotating-frame eigenvalues)."""
    ws = np.linspace(0.0, 100.0, 101)  # finer than the band (2.7 rad/s wide)
    o = onset_speeds(_loop("rotating", dkH=200.0, dcH=2.42), ws)
    assert o.directions == (1, -1, 1)
    for s, d in zip(o.speeds, o.directions):
        g = [np.linalg.eigvals(_rotating_frame_matrix(w, 200.0, 2.42)).real.max() for w in (s - 1e-5, s + 1e-5)]
        assert np.sign(g[1]) == d and np.sign(g[0]) == -d
    lt = _loop("thesis", dkH=200.0, dcH=2.42)
    g0 = rotorjax.floquet_growth_rate(lt, [0.0, 50.0])
    assert g0[0] == pytest.approx(np.linalg.eigvals(_fixed_matrix(0.0, 0.0, "thesis", 200.0, 2.42)).real.max(),
                                  rel=1e-9)
    assert np.isnan(rotorjax.floquet_multipliers(lt, [0.0])).all()
    assert periods(lt, [0.0, 50.0])[0] == np.inf


def test_a_feedback_that_breaks_the_frame_falls_back_to_floquet():
    """A state feedback acting on the x axis only is not invariant in the rotating frame: the
    analysis notices (Floquet); an isotropic one keeps the frame. Reference: scipy's monodromy
    of the typed-in fixed-frame equations with that feedback."""
    W, dkH, dcH = 70.0, 200.0, 2.42
    Kx = np.zeros((2, 8))
    Kx[0, 0] = 50.0  # u_x = -50 xS only
    plant = FlexHubPlant(form="anisotropic", aniso_frame="rotating", dkH=dkH, dcH=dcH, omega=W)
    broken = ClosedLoop(plant, StateFeedback(Kx))
    assert stability_method(broken, [W]) == "floquet"
    Kiso = np.zeros((2, 8))
    Kiso[0, 0] = Kiso[1, 1] = 50.0
    assert stability_method(ClosedLoop(plant, StateFeedback(Kiso)), [W]) == "frame_eigenvalues"
    B = np.zeros((8, 2))
    B[4:6] = -2 * KI / MS * np.eye(2)

    def f(t, y):
        return ((_fixed_matrix(t, W, "rotating", dkH, dcH) - B @ Kx) @ y.reshape(8, 8)).ravel()

    sol = solve_ivp(f, (0.0, math.pi / W), np.eye(8).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    ref = np.abs(np.linalg.eigvals(sol.y[:, -1].reshape(8, 8))).max()
    assert growth_rate(broken, [W])[0] == pytest.approx(math.log(ref) / (math.pi / W), rel=1e-7)


def test_map_over_dkH_in_the_rotating_frame():
    """onset_map uses the frame's eigenvalues (no Floquet); every onset of a row equals
    onset_speeds of that value (reference: the brentq-checked onset_speeds above)."""
    ws = np.linspace(0.0, 100.0, 21)
    m = onset_map(_loop("rotating", dcH=2.42), "dkH", [200.0, 800.0], ws)
    assert m.method == "frame_eigenvalues"
    for v, on, di in zip([200.0, 800.0], m.onsets, m.directions):
        o = onset_speeds(_loop("rotating", dcH=2.42, dkH=v), ws)
        np.testing.assert_allclose(on, o.speeds, rtol=1e-7)
        assert di == o.directions


def test_cli_frames(capsys):
    """The CLI's numbers are the API's; bad frames are one line, exit 2."""
    argv = ["stability", "flexhub", "--set", "form=anisotropic", "--set", "aniso_frame=rotating", "--set", "dcH=2.42",
            "--set", "dkH=200", "--omega", "0:100:101", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    ref = onset_speeds(_loop("rotating", dkH=200.0, dcH=2.42), np.linspace(0.0, 100.0, 101))
    assert out["analysis"] == "frame_eigenvalues"
    np.testing.assert_allclose(out["onset_speeds"], ref.speeds, rtol=1e-12)
    assert out["onset_directions"] == [1, -1, 1]
    assert main(argv[:-1]) == 0
    assert "(stable above)" in capsys.readouterr().out
    fixed = ["stability", "flexhub", "--set", "form=anisotropic", "--set", "aniso_frame=fixed", "--set", "dkH=800",
             "--omega", "0:100:3", "--json"]
    assert main(fixed) == 0
    assert json.loads(capsys.readouterr().out)["analysis"] == "eigenvalues"
    for bad, says in ((["stability", "flexhub", "--set", "form=anisotropic", "--set", "aniso_frame=tilted",
                        "--omega", "85:95:3"], "thesis, rotating, fixed"),
                      (["stability", "flexhub", "--set", "aniso_frame=rotating", "--omega", "85:95:3"],
                       "needs form='anisotropic'")):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:") and says in err[0], err


def test_onset_sensitivity_in_the_rotating_frame_vs_finite_difference():
    """Reference: central finite difference (dkH +- 0.1 N/m) of the band's edges from onset_speeds;
    the implicit-function derivative differentiates the frame's matrix A(0) - B K + S."""
    ws = np.linspace(50.0, 60.0, 3)
    o = onset_speeds(_loop("rotating", dkH=200.0), ws)
    up, dn = (onset_speeds(_loop("rotating", dkH=200.0 + h), ws, rtol=1e-13).speeds for h in (0.1, -0.1))
    for k, s in enumerate(o.speeds):
        fd = (up[k] - dn[k]) / 0.2
        assert onset_sensitivity(_loop("rotating", dkH=200.0), "dkH", s) == pytest.approx(fd, rel=1e-5)
