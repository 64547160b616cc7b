"""Hysteretic internal damping of the Jeffcott rotor (internal_damping="hysteretic", loss factor eta).

References: the element's complex stiffness evaluated in numpy (loss over the band, storage by a
Kramers-Kronig integral of the loss, scipy quad); the characteristic equation in complex
coordinates with the rotating-frame arm transfer function (numpy); a numpy eigen-analysis of the
arm model written from the equations against the complex-stiffness model's whirl roots (numpy
quadratics) within the first-order effect of the fit residual; brute-force onsets (brentq on the
quadratics' roots) against the closed form; the viscous model (eta = 0) and scipy's expm; scipy's
solve_ivp of the arms written in the rotating frame.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant
from rotorjax.cli import main

M, KX, KI, KP, KD = 10.0, 5508.1229836124485, 11.016245967224897, -1000.0, -5.0
CE, K = -KI * KD, -(KX + KI * KP)  # PD damping (N s/m) and net stiffness (N/m) of the thesis values
KR, WN = K, math.sqrt(K / M)  # the default kr; the critical speed omega_n, rad/s
LOSS_ERROR = 0.0050  # the module's stated max |Im K_add / (eta kr) - 1| over [0.1, 10] omega_n


def _hyst(**kw):
    return JeffcottPlant(internal_damping="hysteretic", **kw)


def _arms(p):
    k, tau = (np.asarray(a) for a in p.maxwell_arms())
    return float(np.asarray(p.relaxed_stiffness)), k, tau


def _H(s, k0, k, tau):
    """The element's force per rotating-frame deflection at Laplace variable s (numpy):
    k0 + sum_j k_j tau_j s / (1 + tau_j s)."""
    s = np.asarray(s, dtype=complex)[..., None]
    return k0 + np.sum(k * tau * s / (1.0 + tau * s), axis=-1)


@pytest.mark.parametrize("eta", [0.01, 0.05, 0.25])
def test_element_loss_and_storage_over_the_band(eta):
    """Reference: K_add(i w) = k0 + sum k_j i w tau_j / (1 + i w tau_j) in numpy. The loss Im K_add
    equals eta kr within the stated fit error over [0.1, 10] omega_n; the storage is zero at
    omega_n (no storage added where the rotor whirls at rest) and elsewhere what Kramers-Kronig
    demands of that loss: Re K(w) - K(0) = (2 w^2/pi) PV int_0^inf Im K(v) / (v (w^2 - v^2)) dv
    (scipy quad of the loss alone); below the band the loss falls to zero, K_add(0) = k0 < 0."""
    k0, k, tau = _arms(_hyst(eta=eta))
    h = eta * KR
    assert np.all(k > 0) and k.shape == (6,) and k0 < 0
    w = np.geomspace(0.1 * WN, 10.0 * WN, 3000)
    Kc = _H(1j * w, k0, k, tau)
    assert np.max(np.abs(Kc.imag / h - 1.0)) < LOSS_ERROR
    assert abs(_H(1j * WN, k0, k, tau).real) < 1e-12 * h
    for wi in (0.1 * WN, 0.5 * WN, 3.0 * WN, 10.0 * WN):
        def loss(v):
            return _H(1j * v, k0, k, tau).imag

        near = quad(lambda v: loss(v) / (v * (v + wi)) if v > 0 else np.sum(k * tau) / wi, 0, 10 * wi,
                    weight="cauchy", wvar=wi, limit=400)[0]  # principal value at v = w
        tail = quad(lambda v: loss(v) / (v * (v * v - wi * wi)), 10 * wi, np.inf, limit=400)[0]
        assert _H(1j * wi, k0, k, tau).real - k0 == pytest.approx(-2 * wi**2 / np.pi * (near + tail), rel=1e-6)
        # a constant loss h over the band: storage ~ (2/pi) h ln(w / omega_n) inside it
        assert abs(_H(1j * wi, k0, k, tau).real - 2 / np.pi * h * math.log(wi / WN)) < 0.12 * h
    assert abs(_H(1j * 0.001 * WN, k0, k, tau).imag) < 0.05 * h
    assert _H(0.0, k0, k, tau) == pytest.approx(k0, rel=1e-15)


def test_time_domain_eigenvalues_solve_the_rotating_frame_characteristic_equation():
    """Reference: in z = x + i y, m l^2 + (ce + ci) l + k - i Omega ci + K_add(l - i Omega) = 0
    (the element's transfer function in the rotating frame, K_add(s) = k0 + sum_j k_j tau_j s/(1 + tau_j s));
    the real system's eigenvalues are its roots and their conjugates."""
    for W in (10.0, 40.0, 80.0):
        p = _hyst(eta=0.1, ci=20.0, omega=W)
        k0, k, tau = _arms(p)
        lam = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        assert lam.shape == (16,)

        def r(l):
            return (M * l**2 + (CE + 20.0) * l + K - 1j * W * 20.0 + _H(l - 1j * W, k0, k, tau)) / (
                M * abs(l) ** 2 + (CE + 20.0) * abs(l) + K + W * 20.0 + k.sum() + abs(k0))

        res = np.array([min(abs(r(l)), abs(r(np.conj(l)))) for l in lam])
        assert res.max() < 1e-10
        assert sum(abs(r(l)) < 1e-10 for l in lam) == 8  # 2 + 6 roots of z, their conjugates of z-bar


def _arm_matrix(W, ci, k0, k, tau):
    """The arm model written from the equations, complex coordinates: state (z, z', F_j),
    m z'' = -(ce + ci) z' - (k + k0) z + i W ci z - sum F_j, F_j' = k_j (z' - i W z) - F_j / tau_j + i W F_j."""
    n = k.size
    A = np.zeros((2 + n, 2 + n), dtype=complex)
    A[0, 1] = 1.0
    A[1, 0], A[1, 1], A[1, 2:] = (-(K + k0) + 1j * W * ci) / M, -(CE + ci) / M, -1.0 / M
    A[2:, 0], A[2:, 1] = -1j * W * k, k
    A[2:, 2:] = np.diag(-1.0 / tau + 1j * W)
    return A


def _cs_reference(W, eta, ci):
    """Complex-stiffness model's eigenvalues typed in: per branch s = +-1 the roots of
    m l^2 + (ce + ci) l + k - i W ci + i eta kr s whose whirl has that sign relative to W."""
    out = []
    for s in (1.0, -1.0):
        out += [l for l in np.roots([M, CE + ci, K - 1j * W * ci + 1j * eta * KR * s]) if (l.imag - W) * s > 0]
    return np.array(out)


@pytest.mark.parametrize("eta, ci", [(0.05, 0.0), (0.05, 60.0), (0.255652, 0.0)])
def test_time_domain_growth_vs_complex_stiffness_growth(eta, ci):
    """One material: each whirl root of the complex-stiffness model (numpy quadratics) has a
    time-domain root (numpy eigenvalues of the arm model written from the equations, which equal
    the plant's own) within the first-order effect of the element's residual at that root,
    |K_add(i w_rel) - i eta kr sign(w_rel)| / |2 m l + ce + ci|, plus that of evaluating the arms at
    l - i Omega instead of i w_rel; at rest and at speeds whose whirls lie inside the band, where
    the residual is the fit's. The growth rates (real parts) agree within the same bound."""
    h = eta * KR
    for W in (0.0, 10.0, 40.0, 60.0):
        p = _hyst(eta=eta, ci=ci, omega=W)
        k0, k, tau = _arms(p)
        td = np.linalg.eigvals(_arm_matrix(W, ci, k0, k, tau))
        mine = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        for l in td:
            assert np.min(np.abs(mine - l)) < 1e-8 * abs(l)
        cs = _cs_reference(W, eta, ci)
        assert cs.size == 2
        for lam in cs:
            wr = lam.imag - W
            assert 0.1 * WN < abs(wr) < 10 * WN
            resid = abs(_H(1j * wr, k0, k, tau) - 1j * h * np.sign(wr))
            d = 1e-4 * abs(wr)
            dH = abs(_H(1j * (wr + d), k0, k, tau) - _H(1j * (wr - d), k0, k, tau)) / (2 * d)
            tol = 1.5 * (resid + abs(lam.real) * dH) / abs(2 * M * lam + CE + ci)
            near = td[np.argmin(np.abs(td - lam))]
            assert abs(near - lam) < tol, (W, lam, near, tol)
            assert abs(near.real - lam.real) < tol
        if W == 0.0 and eta <= 0.05:  # storage exact at omega_n: a slowly decaying rest whirl differs by little
            lam = cs[np.argmax(cs.imag)]
            near = td[np.argmin(np.abs(td - lam))]
            assert abs(near.real - lam.real) < 0.02 * abs(lam.real)


@pytest.mark.parametrize("eta, ci", [(0.1, 30.0), (0.2, 60.0), (0.05, 60.0), (0.255652, 0.0), (0.3, 0.0),
                                     (0.3, 20.0), (0.35, 60.0)])
def test_complex_stiffness_onset_closed_form_vs_brute_force(eta, ci):
    """Reference: the largest real part of the complex-stiffness model's roots (numpy quadratics)
    on a grid, refined by brentq (a jump where the forward root changes branch is bracketed like
    a zero): the closed form, its roots at the onset, and the plant's eigenvalues above it."""
    h = eta * KR

    def g(w):
        return _cs_reference(w, eta, ci).real.max()

    grid = np.linspace(1.0, 200.0, 2000)
    vals = np.array([g(w) for w in grid])
    i = int(np.argmax(vals > 0))
    assert vals[i] > 0 and np.all(vals[:i] < 0)
    ref = brentq(g, grid[i - 1], grid[i], xtol=1e-13, rtol=1e-14)
    p = _hyst(eta=eta, ci=ci)
    assert float(p.onset_speed_closed_form()) == pytest.approx(ref, rel=1e-9)
    if CE * WN - h > 0:  # the s = -1 branch has the root l = i omega_n at the onset
        assert np.min(np.abs(np.roots([M, CE + ci, K - 1j * ref * ci - 1j * h]) - 1j * WN)) < 1e-6 * WN
    else:  # the growing s = -1 forward root becomes valid: Im l = Omega, Re l > 0
        lam = np.roots([M, CE + ci, K - 1j * ref * ci - 1j * h])
        lam = lam[np.argmax(lam.imag)]
        assert lam.imag == pytest.approx(ref, rel=1e-8) and lam.real > 0
        if ci == 0.0:
            assert float(p.onset_speed_closed_form()) == pytest.approx(lam.imag, rel=1e-12)
    got = np.sort_complex(_hyst(eta=eta, ci=ci, omega=ref * 1.1).exact_eigenvalues())
    want = _cs_reference(ref * 1.1, eta, ci)
    np.testing.assert_allclose(got, np.sort_complex(np.concatenate([want, want.conj()])), rtol=1e-12)


def test_closed_form_limits():
    """ci = 0 with margin ce omega_n > eta kr: never unstable (inf), and the model's roots agree up
    to 5 omega_n; the viscous law alone: Omega_th = omega_n (1 + ce/ci), unchanged; the reviewer's
    case eta kr = 60 omega_n, ci = 0: the damped frequency of m l^2 + ce l + k - i eta kr = 0."""
    assert math.isinf(float(_hyst(eta=0.1, ci=0.0).onset_speed_closed_form()))
    assert max(_cs_reference(w, 0.1, 0.0).real.max() for w in np.linspace(1, 5 * WN, 200)) < 0
    assert float(JeffcottPlant().onset_speed_closed_form()) == WN * (1.0 + CE / 60.0)
    eta = 60.0 * WN / KR
    lam = np.roots([M, CE, K - 1j * eta * KR])
    assert float(_hyst(eta=eta, ci=0.0).onset_speed_closed_form()) == pytest.approx(lam.imag.max(), rel=1e-12)
    assert JeffcottPlant().exact_eigenvalues() is None


def test_exact_growth_rate_is_the_plants_alone():
    """rotorjax.analysis.exact_growth_rate: the complex-stiffness model's largest real part (numpy
    quadratics) for the hysteretic plant; None for the viscous plant (its linear part is exact)
    and for a loop whose controller feeds back (the exact spectrum is the plant's alone)."""
    from rotorjax.analysis import exact_growth_rate
    from rotorjax.controllers.fixed_gain import StateFeedback

    grid = [5.0, 23.0, 24.0, 60.0]
    p = _hyst(eta=0.255652, ci=0.0)
    g = exact_growth_rate(ClosedLoop(p), grid)
    np.testing.assert_allclose(g, [_cs_reference(w, 0.255652, 0.0).real.max() for w in grid], rtol=1e-12)
    assert g[1] < 0 < g[2]  # the onset 23.499 lies between
    assert exact_growth_rate(ClosedLoop(JeffcottPlant()), grid) is None
    K = np.zeros((2, 16))
    K[0, 0] = 1.0
    assert exact_growth_rate(ClosedLoop(p, StateFeedback(K=K)), grid) is None


def test_viscous_limit():
    """Reference: the viscous model (scipy expm of its matrix). With eta = 0 the arms carry no force:
    the hysteretic plant's matrix holds the viscous one, its first four states follow it exactly,
    and its other eigenvalues are the arms' relaxations -1/tau_j +- i Omega."""
    v = JeffcottPlant(ci=60.0, omega=50.0)
    h = _hyst(eta=0.0, ci=60.0, omega=50.0)
    assert v.n_states == 4 and h.n_states == 16
    Av, Ah = (np.asarray(p.linearise()[0]) for p in (v, h))
    np.testing.assert_array_equal(Ah[:4, :4], Av)
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    x0h = np.concatenate([x0, np.zeros(12)])
    for t in (0.05, 0.3):
        np.testing.assert_allclose((scipy.linalg.expm(Ah * t) @ x0h)[:4], scipy.linalg.expm(Av * t) @ x0,
                                   rtol=1e-12, atol=1e-18)
    _, _, tau = _arms(_hyst(eta=0.05))
    relax = np.concatenate([-1 / tau + 50.0j, -1 / tau - 50.0j])
    lam = np.linalg.eigvals(Ah)
    for z in np.concatenate([np.linalg.eigvals(Av), relax]):
        assert np.min(np.abs(lam - z)) < 1e-8 * abs(z)


def test_linear_claim_and_options():
    """free_dynamics equals A x + B u (the exponential integrator's shortcut); bad options raise."""
    p = _hyst(eta=0.2, ci=10.0, omega=35.0)
    A, B = (np.asarray(a) for a in p.linearise())
    rng = np.random.default_rng(3)
    for _ in range(3):
        x, u, t = rng.normal(size=16) * 1e-3, rng.normal(size=2), rng.uniform(0, 2)
        np.testing.assert_allclose(np.asarray(p.free_dynamics(t, x, u)), A @ x + B @ u, rtol=1e-11,
                                   atol=1e-11 * np.abs(A @ x).max())
    assert np.asarray(p.forcing(0.3)).shape == (16,)
    with pytest.raises(ValueError, match="internal_damping='hysteretic'"):
        JeffcottPlant(eta=0.1)
    with pytest.raises(ValueError, match="internal_damping"):
        JeffcottPlant(internal_damping="coulomb")
    with pytest.raises(ValueError, match="eta"):
        _hyst(eta=0.7)
    with pytest.raises(ValueError, match="not passive"):
        _hyst(eta=0.1, maxwell_elements=8, band=(0.3, 5.0))
    with pytest.raises(ValueError, match="no static stiffness"):  # k + eta kr g0 <= 0, g0 = -2.69
        _hyst(eta=0.38)


@pytest.mark.parametrize("eta, ci", [(0.255652, 0.0), (0.05, 60.0)])
def test_cli_stability_reports_the_exact_and_the_time_domain_onsets(capsys, eta, ci):
    """Reference: the closed form (checked against brute force above) for the exact onset; the API
    (onset_speeds of the same plant) for the time-domain one. At eta = 0.05, ci = 60 the onset's
    whirl lies inside the band and the two agree within the first-order shift of the element's
    residual there (numpy, from the arms); at eta kr = 60 omega_n, ci = 0 the exact onset is
    where the relative whirl frequency passes 0, below the band, and the time-domain onset is set
    by the relaxed stiffness k + k0 there (the whirl frequency at w_rel = 0)."""
    argv = ["stability", "jeffcott", "--set", "internal_damping=hysteretic", "--set", f"eta={eta}",
            "--set", f"ci={ci}", "--omega", "1:200:200", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    p = _hyst(eta=eta, ci=ci)
    assert out["spectrum"] == "exact"
    assert out["onset_speeds"] == pytest.approx([float(p.onset_speed_closed_form())], rel=1e-9)
    grid = np.linspace(1, 200, 200)
    ref = rotorjax.onset_speeds(ClosedLoop(p), grid).speeds
    td = out["time_domain"]["onset_speeds"]
    assert td == pytest.approx(list(ref), rel=1e-12)
    assert out["max_real"] == pytest.approx([_cs_reference(w, eta, ci).real.max() for w in grid], rel=1e-9, abs=1e-12)
    k0, k, tau = _arms(p)
    exact = out["onset_speeds"][0]
    if ci > 0:
        lam = _cs_reference(exact, eta, ci)
        lam = lam[np.argmax(lam.real)]  # Re = 0 at the onset
        wr = lam.imag - exact
        dK = _H(1j * wr, k0, k, tau) - 1j * eta * KR * np.sign(wr)
        dsigma = -(dK / (2 * M * lam + CE + ci)).real  # first-order growth error of the arms
        dg = (_cs_reference(exact + 1e-3, eta, ci).real.max() - _cs_reference(exact - 1e-3, eta, ci).real.max()) / 2e-3
        predicted = -dsigma / dg
        assert len(td) == 1 and abs(td[0] - exact - predicted) < 0.3 * abs(predicted)
        assert abs(td[0] / exact - 1) < 0.01
    else:
        assert exact == pytest.approx(23.499, abs=1e-3)
        assert len(td) == 2 and out["time_domain"]["onset_directions"] == [1, -1]
        assert td[0] == pytest.approx(math.sqrt((K + k0) / M), rel=0.15)


def test_cli_map_says_it_is_the_time_domain_model(capsys):
    """--vary analyses the time-domain model and says so; its onsets are the API's (onset_map)."""
    argv = ["stability", "jeffcott", "--set", "internal_damping=hysteretic", "--set", "eta=0.05", "--set", "ci=60",
            "--omega", "20:60:9", "--vary", "eta=0.04:0.06:2", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["spectrum"] == "time_domain"
    ref = rotorjax.analysis.onset_map(ClosedLoop(_hyst(eta=0.05, ci=60.0)), "eta", [0.04, 0.06], np.linspace(20, 60, 9))
    assert out["onset_speeds"] == [pytest.approx(list(o), rel=1e-12) for o in ref.onsets]


def test_cli_bad_input(capsys):
    """Bad input is one line on stderr, exit 2."""
    for bad in (["--set", "eta=0.3"], ["--set", "internal_damping=coulomb"],
                ["--set", "internal_damping=hysteretic", "--set", "eta=0.45"]):
        assert main(["stability", "jeffcott", *bad, "--omega", "20:40:5"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:")


def test_simulate_vs_rotating_frame_reference():
    """Reference: scipy solve_ivp (rtol 1e-11) of the rotor with the arms written in the rotating
    frame, f_j' = k_j xi' - f_j / tau_j, xi = R(Omega t) (x, y), force on the rotor R^T (k0 xi + sum f_j),
    with imbalance; against rotorjax.simulate (adaptive diffrax) of the fixed-frame form."""
    W, eta, ci, u = 40.0, 0.1, 5.0, 1e-4  # u in kg m
    p = _hyst(eta=eta, ci=ci, omega=W, u=u)
    k0, k, tau = _arms(p)

    def rhs(t, y):
        x, vx, f = y[:2], y[2:4], y[4:].reshape(6, 2)
        c, s = math.cos(W * t), math.sin(W * t)
        R = np.array([[c, s], [-s, c]])
        dR = W * np.array([[-s, c], [-c, -s]])
        xi_dot = dR @ x + R @ vx
        df = k[:, None] * xi_dot[None, :] - f / tau[:, None]
        F = R.T @ (k0 * (R @ x) + f.sum(axis=0))
        amb = -K * x - CE * vx
        internal = -ci * (vx + W * np.array([x[1], -x[0]]))
        imb = W**2 * u * np.array([math.cos(W * t), math.sin(W * t)])  # force, N
        a = (amb + internal - F + imb) / M
        return np.concatenate([vx, a, df.ravel()])

    x0 = np.concatenate([[0.5e-3, -1.2e-3, 0.0, 0.0], np.zeros(12)])
    sol = rotorjax.simulate(ClosedLoop(p), x0, t_end=1.0)
    ts = np.asarray(sol.ts)
    ref = solve_ivp(rhs, (0.0, 1.0), x0, t_eval=ts, method="DOP853", rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(np.asarray(sol.displacements), ref.y[:2].T, rtol=0, atol=1e-9)


def test_adr_runs_on_the_hysteretic_plant_and_matches_the_viscous_limit():
    """The model's ADR gets zero columns for the Maxwell arms' states. Reference: the viscous limit
    (eta = 0: the arms have no stiffness and stay at rest), where the 16-state loop's displacements
    equal the 4-state loop's."""
    spec = rotorjax.get_model("jeffcott")
    settings = rotorjax.ETDRK4(dt=2e-4, allow_short=True)
    runs = []
    for plant in (JeffcottPlant(omega=50.0), _hyst(eta=0.0, omega=50.0)):
        adr = spec.make_adr("thesis", plant, dG=5000.0)
        assert adr.CG.shape == (2, plant.n_states)
        x0 = np.zeros(plant.n_states)
        x0[:2] = (0.5e-3, -1.2e-3)
        runs.append(np.asarray(settings.run(ClosedLoop(plant, adr), x0, 0.5, save_series=True).displacements))
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-12 * np.abs(runs[0]).max())
