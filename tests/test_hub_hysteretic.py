"""Hysteretic internal damping of the flexible hub (internal_damping="hysteretic", loss eta kH).

References, typed from the equations of Section 5.2 in complex coordinates (zS, zR, d = zR - zS):
the characteristic determinant (mS l^2 + (cb + cH) l + kb + kc)(mR l^2 + cH l + kc) - (cH l + kc)^2
as a numpy polynomial, kc = kH - i Omega cH + i eta kH s per branch s = sign(Im l - Omega)
(complex stiffness) or kc = kH - i Omega cH + K_add(l - i Omega) (the arms' rotating-frame
transfer function); brentq onsets of the polynomial roots; the first-order shift of a root by the
element's residual, -D_arms(l) / D'(l); scipy solve_ivp of the arms written in the rotating frame,
for a trajectory and a growth rate.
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
from rotorjax.cli import main

MS, MR, KH, CH = 0.238, 0.567, 2000.0, 4.84  # Table 5.2
KX, KI, KP, KD = 5508.1229836124485, 11.016245967224897, -1000.0, -5.0
KB, CB = -2.0 * (KX + KI * KP), -2.0 * KI * KD  # both bearings' net stiffness (N/m) and damping (N s/m)
_A, _B = (KB + KH) / MS + KH / MR, KB * KH / (MS * MR)
WH = math.sqrt((_A - math.sqrt(_A * _A - 4.0 * _B)) / 2.0)  # lower undamped natural frequency at rest, rad/s
VISCOUS_ONSET = 91.387  # docs/models.md, the thesis preset


def _hyst(**kw):
    return FlexHubPlant(internal_damping="hysteretic", **kw)


def _arms(p):
    k, tau = (np.asarray(a) for a in p.maxwell_arms())
    return float(np.asarray(p.relaxed_stiffness)), k, tau


def _H(s, k0, k, tau):
    """The arms' force per rotating-frame deformation at Laplace variable s: k0 + sum k_j tau_j s / (1 + tau_j s)."""
    s = np.asarray(s, dtype=complex)[..., None]
    return k0 + np.sum(k * tau * s / (1.0 + tau * s), axis=-1)


def _det(lam, kc, cH=CH):
    """The hub's characteristic determinant in complex coordinates at l (kc: the hub's complex spring)."""
    return (MS * lam**2 + (CB + cH) * lam + KB + kc) * (MR * lam**2 + cH * lam + kc) - (cH * lam + kc) ** 2


def _det_poly(kc, cH=CH):
    return np.polysub(np.polymul([MS, CB + cH, KB + kc], [MR, cH, kc]), np.polymul([cH, kc], [cH, kc]))


def _cs_reference(W, eta, cH=CH):
    """Complex-stiffness roots of z: per branch s = +-1 the quartic's roots whose whirl has sign s relative to W."""
    out = []
    for s in (1.0, -1.0):
        kc = KH - 1j * W * cH + 1j * eta * KH * s
        out += [lam for lam in np.roots(_det_poly(kc, cH)) if (lam.imag - W) * s > 0]
    return np.array(out)


def test_reference_frequency_is_the_hubs_rest_mode():
    """omega_H: the undamped, non-rotating hub's lower natural frequency (the 2 x 2 generalised
    eigenproblem, numpy), 54.35 rad/s; the arms' storage is zero there and their loss eta kH within 0.5 %
    over [0.1, 10] omega_H."""
    p = _hyst(eta=0.05)
    K = np.array([[KB + KH, -KH], [-KH, KH]])
    w = np.sqrt(np.sort(np.linalg.eigvals(np.diag([1 / MS, 1 / MR]) @ K).real))
    assert float(p.hub_frequency) == pytest.approx(w[0], rel=1e-12) == pytest.approx(WH, rel=1e-12)
    assert w[0] == pytest.approx(54.354, abs=1e-3)
    k0, k, tau = _arms(p)
    h = 0.05 * KH
    assert k.shape == (6,) and np.all(k > 0) and k0 < 0
    assert abs(_H(1j * WH, k0, k, tau).real) < 1e-12 * h
    band = np.geomspace(0.1 * WH, 10 * WH, 2000)
    assert np.max(np.abs(_H(1j * band, k0, k, tau).imag / h - 1)) < 0.005


@pytest.mark.parametrize("eta, cH", [(0.05, CH), (0.2, CH), (0.05, 0.0)])
def test_exact_spectrum_is_the_complex_coordinate_equations(eta, cH):
    """exact_eigenvalues: the branch-selected roots of the typed determinant and their conjugates."""
    for W in (0.0, 30.0, 70.0, 120.0, 190.0):
        want = _cs_reference(W, eta, cH)
        assert want.size == 4
        got = np.sort_complex(_hyst(eta=eta, cH=cH, omega=W).exact_eigenvalues())
        np.testing.assert_allclose(got, np.sort_complex(np.concatenate([want, want.conj()])), rtol=1e-9)


def test_viscous_limit():
    """eta = 0: the exact spectrum is the viscous hub's (its own linear part, numpy eigvals), the
    hysteretic hub's matrix holds the viscous one, and the arms only relax, -1/tau_j +- i Omega."""
    v, h = FlexHubPlant(omega=80.0), _hyst(eta=0.0, omega=80.0)
    assert v.n_states == 8 and h.n_states == 20 and v.exact_eigenvalues() is None
    Av, Ah = (np.asarray(p.linearise()[0]) for p in (v, h))
    np.testing.assert_array_equal(Ah[:8, :8], Av)
    np.testing.assert_allclose(np.sort_complex(h.exact_eigenvalues()), np.sort_complex(np.linalg.eigvals(Av)),
                               rtol=1e-9)
    _, _, tau = _arms(_hyst(eta=0.05))
    lam = np.linalg.eigvals(Ah)
    for z in np.concatenate([-1 / tau + 80.0j, -1 / tau - 80.0j]):
        assert np.min(np.abs(lam - z)) < 1e-8 * abs(z)


def test_time_domain_eigenvalues_solve_the_arms_characteristic_equation():
    """The plant's 20 eigenvalues: 10 roots of the determinant with kc = kH - i Omega cH + K_add(l - i Omega)
    (2 x 2 rotor, 6 arms), and their conjugates."""
    for W in (20.0, 50.0, 120.0):  # W > 0: the z and z-bar families differ
        p = _hyst(eta=0.1, omega=W)
        k0, k, tau = _arms(p)
        lam = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        assert lam.shape == (20,)

        def r(lam_):
            kc = KH - 1j * W * CH + _H(lam_ - 1j * W, k0, k, tau)
            scale = abs(MS * lam_**2 + (CB + CH) * lam_ + KB + kc) * abs(MR * lam_**2 + CH * lam_ + kc) \
                + abs(CH * lam_ + kc) ** 2
            return _det(lam_, kc) / scale  # relative to the determinant's terms

        assert max(min(abs(r(x)), abs(r(np.conj(x)))) for x in lam) < 1e-10
        assert sum(abs(r(x)) < 1e-10 for x in lam) == 10


@pytest.mark.parametrize("eta", [0.05, 0.2])
def test_time_domain_growth_vs_exact_growth(eta):
    """One material: each lightly damped whirl root of the complex-stiffness hub whose relative frequency
    lies inside the band has a time-domain root (the plant's eigenvalues) at l + dl, dl = -D_arms(l) / D'(l)
    the first-order shift by the element's residual (numpy, from the arms), within 0.3 |dl|; where the
    dominant root decays slower than the arms relax, the growth rates (largest real parts) agree within
    1.5 |dl| of the dominant root."""
    for W in (0.0, 40.0, 70.0, 100.0, 150.0):
        p = _hyst(eta=eta, omega=W)
        k0, k, tau = _arms(p)
        td = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        cs = _cs_reference(W, eta)
        shift = {}
        for lam in cs:
            wr = lam.imag - W
            if not (0.1 * WH < abs(wr) < 10 * WH and abs(lam.real) < 0.3 * WH):
                continue
            kc = KH - 1j * W * CH + 1j * eta * KH * np.sign(wr)
            e = 1e-6 * abs(lam)
            dl = -_det(lam, KH - 1j * W * CH + _H(lam - 1j * W, k0, k, tau)) / (
                (_det(lam + e, kc) - _det(lam - e, kc)) / (2 * e))
            near = td[np.argmin(np.abs(td - (lam + dl)))]
            assert abs(near - lam - dl) < 0.3 * abs(dl), (W, lam, near, dl)
            shift[lam] = dl
        top = cs[np.argmax(cs.real)]
        assert top in shift  # the dominant root is a rim whirl inside the band
        if top.real > -1.0:  # above the arms' own slowest relaxation, about -1/tau_max = -2.7 1/s
            assert abs(td.real.max() - top.real) < 1.5 * abs(shift[top]), (W, td.real.max(), top.real)


def test_exact_onset_vs_brute_force_and_the_viscous_hub():
    """Brentq on the typed roots' largest real part: rotorjax.analysis.exact_onset_speeds; eta = 0 is the
    viscous hub's 91.387 rad/s; eta = 0.05 lowers the onset."""
    from rotorjax.analysis import exact_onset_speeds

    def g(w, eta):
        return _cs_reference(w, eta).real.max()

    grid = np.linspace(0.0, 200.0, 201)
    for eta in (0.0, 0.05, 0.2):
        vals = np.array([g(w, eta) for w in grid])
        i = int(np.argmax(vals > 0))
        assert vals[i] > 0 and np.all(vals[:i] < 0)
        ref = brentq(lambda w: g(w, eta), grid[i - 1], grid[i], xtol=1e-12, rtol=1e-13)
        got = exact_onset_speeds(ClosedLoop(_hyst(eta=eta)), grid)
        assert got.speeds[0] == pytest.approx(ref, rel=1e-9) and got.directions[0] == 1
        if eta == 0.0:
            assert ref == pytest.approx(VISCOUS_ONSET, abs=1e-3)
        else:
            assert ref < VISCOUS_ONSET


def test_simulate_and_growth_vs_rotating_frame_reference():
    """scipy solve_ivp (DOP853, rtol 1e-11) of the hub with the arms written in the rotating frame,
    f_j' = k_j delta' - f_j / tau_j, delta = R(Omega t) d, force on the rim -R^T (k0 delta + sum f_j), with
    the shaft's imbalance: rotorjax.simulate's displacements; and without imbalance above the time-domain
    onset the slope of ln |zR| over the last half of 2 s: the plant's largest real part."""
    eta, W = 0.05, 100.0
    p = _hyst(eta=eta, omega=W, u=1e-6)
    k0, k, tau = _arms(p)

    def rhs(t, y, u):
        r, v, f = y[:4], y[4:8], y[8:].reshape(6, 2)
        c, s = math.cos(W * t), math.sin(W * t)
        R = np.array([[c, s], [-s, c]])
        dR = W * np.array([[-s, c], [-c, -s]])
        d, dv = r[2:4] - r[0:2], v[2:4] - v[0:2]
        delta_dot = dR @ d + R @ dv
        df = k[:, None] * delta_dot[None, :] - f / tau[:, None]
        hub = -KH * d - CH * (dv + W * np.array([d[1], -d[0]])) - R.T @ (k0 * (R @ d) + f.sum(axis=0))
        bearing = -KB * r[0:2] - CB * v[0:2]
        imb = u * W**2 * np.array([c, s])
        return np.concatenate([v, (bearing - hub + imb) / MS, hub / MR, df.ravel()])

    x0 = np.concatenate([[1.5e-4, -1.0e-4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], np.zeros(12)])
    sol = rotorjax.simulate(ClosedLoop(p), x0, t_end=0.5)
    ts = np.asarray(sol.ts)
    ref = solve_ivp(rhs, (0.0, 0.5), x0, t_eval=ts, method="DOP853", rtol=1e-11, atol=1e-16, args=(1e-6,))
    scale = np.abs(ref.y[:4]).max()
    np.testing.assert_allclose(np.asarray(sol.displacements), ref.y[:4].T, rtol=0, atol=1e-6 * scale)

    t = np.linspace(1.0, 2.0, 2001)
    free = solve_ivp(rhs, (0.0, 2.0), x0, t_eval=t, method="DOP853", rtol=1e-11, atol=1e-16, args=(0.0,))
    slope = np.polyfit(t, np.log(np.hypot(free.y[2], free.y[3])), 1)[0]
    sigma = np.linalg.eigvals(np.asarray(p.linearise()[0])).real.max()
    assert sigma > 0.5
    assert slope == pytest.approx(sigma, rel=0.02)


def test_cli_stability_reports_the_exact_and_the_time_domain_onsets(capsys):
    """The exact onset is the brute-force one (brentq on the typed roots); the time-domain one is the
    API's (onset_speeds of the same plant), below the exact one by about the first-order shift of the
    element's residual at the onset's root (numpy, from the arms: dOmega = -Re dl / (d max Re / dOmega))."""
    argv = ["stability", "flexhub", "--set", "internal_damping=hysteretic", "--set", "eta=0.05",
            "--omega", "0:200:201", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["spectrum"] == "exact"

    def g(w):
        return _cs_reference(w, 0.05).real.max()

    exact = brentq(g, 70.0, 71.0, xtol=1e-12)
    assert out["onset_speeds"] == pytest.approx([exact], rel=1e-9)
    grid = np.linspace(0.0, 200.0, 201)
    p = _hyst(eta=0.05)
    td = out["time_domain"]["onset_speeds"]
    assert td == pytest.approx(list(rotorjax.onset_speeds(ClosedLoop(p), grid).speeds), rel=1e-12)
    k0, k, tau = _arms(p)
    lam = _cs_reference(exact, 0.05)
    lam = lam[np.argmax(lam.real)]
    kc = KH - 1j * exact * CH + 1j * 0.05 * KH * np.sign(lam.imag - exact)
    e = 1e-6 * abs(lam)
    dl = -_det(lam, KH - 1j * exact * CH + _H(lam - 1j * exact, k0, k, tau)) / (
        (_det(lam + e, kc) - _det(lam - e, kc)) / (2 * e))
    predicted = -dl.real / ((g(exact + 1e-3) - g(exact - 1e-3)) / 2e-3)
    assert len(td) == 1 and td[0] < exact
    assert abs(td[0] - exact - predicted) < 0.3 * abs(predicted)


def test_linear_claim_and_options():
    """free_dynamics equals A x + B u; the arms' states get no forcing; bad options raise one line."""
    p = _hyst(eta=0.2, omega=60.0, u=1e-5)
    A, B = (np.asarray(a) for a in p.linearise())
    rng = np.random.default_rng(5)
    for _ in range(3):
        x, u, t = rng.normal(size=20) * 1e-3, rng.normal(size=2), rng.uniform(0, 1)
        np.testing.assert_allclose(np.asarray(p.free_dynamics(t, x, u)), A @ x + B @ u, rtol=1e-11,
                                   atol=1e-11 * np.abs(A @ x).max())
    f = np.asarray(p.forcing(0.3))
    assert f.shape == (20,) and np.all(f[8:] == 0.0) and np.any(f[4:6] != 0.0)
    assert np.asarray(p.station_force_matrix()).shape == (20, 4)
    assert np.asarray(p.state_guess(np.ones(4))).shape == (20,)
    with pytest.raises(ValueError, match="internal_damping='hysteretic'"):
        FlexHubPlant(eta=0.1)
    with pytest.raises(ValueError, match="internal_damping"):
        FlexHubPlant(internal_damping="coulomb")
    with pytest.raises(ValueError, match="form='isotropic'"):
        _hyst(eta=0.1, form="anisotropic", dkH=100.0)
    with pytest.raises(ValueError, match="eta"):
        _hyst(eta=0.7)
    with pytest.raises(ValueError, match="no static stiffness"):  # kH (1 + eta g0) <= 0, g0 = -2.69
        _hyst(eta=0.38)
    with pytest.raises(ValueError, match="not passive"):
        _hyst(eta=0.1, maxwell_elements=8, band=(0.3, 5.0))
    with pytest.raises(ValueError, match="levitating"):
        _hyst(eta=0.1, Kp=0.0)
    assert _hyst(eta=0.0, form="anisotropic", dkH=100.0).exact_eigenvalues() is None
    for bad in (["--set", "eta=0.3"], ["--set", "internal_damping=coulomb"],
                ["--set", "internal_damping=hysteretic", "--set", "eta=0.45"]):
        assert main(["stability", "flexhub", *bad, "--omega", "20:40:5"]) == 2


def test_cli_bad_input_is_one_line(capsys):
    """Bad input is one line on stderr, exit 2."""
    for bad in (["--set", "eta=0.3"], ["--set", "internal_damping=hysteretic", "--set", "eta=0.1",
                                       "--set", "form=anisotropic", "--set", "dkH=100"]):
        assert main(["stability", "flexhub", *bad, "--omega", "20:40:5"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:")
