"""Hysteretic internal damping of the Jeffcott rotor (internal_damping="hysteretic", loss factor eta).

References: the Maxwell arms' complex stiffness evaluated in numpy (loss factor over the band);
the characteristic equation in complex coordinates with the rotating-frame arm transfer function
(numpy); the complex-stiffness model's whirl eigenvalues (numpy quadratics) and brentq onsets;
the viscous model (eta = 0) and scipy's expm; scipy's solve_ivp of the arms written in the
rotating frame.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant
from rotorjax.cli import main

M, KX, KI, KP, KD = 10.0, 5508.1229836124485, 11.016245967224897, -1000.0, -5.0
CE, K = -KI * KD, -(KX + KI * KP)  # PD damping (N s/m) and net stiffness (N/m) of the thesis values
KR, WN = K, math.sqrt(K / M)  # the default kr; the critical speed omega_n, rad/s
FIT_ERROR = {0.01: 0.0051, 0.05: 0.0054, 0.25: 0.0081}  # the module's stated max |tan(delta)/eta - 1|


def _hyst(**kw):
    return JeffcottPlant(internal_damping="hysteretic", **kw)


def _arms(p):
    return (np.asarray(a) for a in p.maxwell_arms())


def _H(s, k, tau):
    """Arms' force per rotating-frame deflection at Laplace variable s (numpy)."""
    s = np.asarray(s, dtype=complex)[..., None]
    return np.sum(k * tau * s / (1.0 + tau * s), axis=-1)


@pytest.mark.parametrize("eta", sorted(FIT_ERROR))
def test_maxwell_fit_loss_factor_over_the_band(eta):
    """Reference: K(i w) = kr + sum k_j i w tau_j / (1 + i w tau_j) in numpy: tan(delta) = Im K / Re K
    equals eta within the stated fit error over [0.1, 10] omega_n; K(0) = kr; the loss rolls off
    below the band (a causal model cannot hold it down to w = 0)."""
    k, tau = _arms(_hyst(eta=eta))
    assert np.all(k > 0) and k.shape == (6,)
    w = np.geomspace(0.1 * WN, 10.0 * WN, 3000)
    Kc = KR + _H(1j * w, k, tau)
    assert np.max(np.abs(Kc.imag / Kc.real / eta - 1.0)) < FIT_ERROR[eta]
    low = KR + _H(1j * 0.01 * WN, k, tau)
    assert low.imag / low.real < 0.5 * eta


def test_time_domain_eigenvalues_solve_the_rotating_frame_characteristic_equation():
    """Reference: in z = x + i y, m l^2 + (ce + ci) l + k - i Omega ci + sum_j k_j tau_j s/(1 + tau_j s) = 0
    with s = l - i Omega (the arms' transfer function in the rotating frame); the real system's
    eigenvalues are its roots and their conjugates."""
    for W in (10.0, 40.0, 80.0):
        p = _hyst(eta=0.1, ci=20.0, omega=W)
        k, tau = _arms(p)
        lam = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        assert lam.shape == (16,)

        def r(l):
            return (M * l**2 + (CE + 20.0) * l + K - 1j * W * 20.0 + _H(l - 1j * W, k, tau)) / (
                M * abs(l) ** 2 + (CE + 20.0) * abs(l) + K + W * 20.0 + k.sum())

        res = np.array([min(abs(r(l)), abs(r(np.conj(l)))) for l in lam])
        assert res.max() < 1e-10
        assert sum(abs(r(l)) < 1e-10 for l in lam) == 8  # 2 + 6 roots of z, their conjugates of z-bar


def test_complex_stiffness_model_vs_time_domain_whirl_eigenvalues():
    """Reference: the constant-loss-factor complex-stiffness model at the whirl frequency,
    m l^2 + ce l + k + (kr + S)(1 + i eta sign(w_rel)) - kr = 0 (S the arms' storage at w_rel, the
    causal model's Kramers-Kronig rise), solved by fixed point on numpy quadratics. The time-domain
    whirl eigenvalues agree within the first-order effect of the fit error and of evaluating the
    arms at l - i Omega instead of i w_rel; without the storage rise the model is off by more."""
    eta = 0.05
    for W in (15.0, 40.0, 60.0):
        p = _hyst(eta=eta, ci=0.0, omega=W)
        k, tau = _arms(p)
        td = np.linalg.eigvals(np.asarray(p.linearise()[0]))
        cs = p.complex_stiffness_eigenvalues()
        plain = cs[:cs.size // 2]  # the roots of the z equation (the rest: their conjugates)
        for lam0 in plain:
            lam = lam0
            for _ in range(100):
                wr = lam.imag - W
                S = _H(1j * abs(wr), k, tau).real
                roots = np.roots([M, CE, K + (KR + S) * (1 + 1j * eta * np.sign(wr)) - KR])
                lam = roots[np.argmin(np.abs(roots - lam))]
            wr, S = lam.imag - W, _H(1j * abs(lam.imag - W), k, tau).real
            d = 1e-4 * abs(wr)
            dH = abs(_H(1j * (wr + d), k, tau) - _H(1j * (wr - d), k, tau)) / (2 * d)
            tol = 1.5 * (FIT_ERROR[eta] * eta * (KR + S) + abs(lam.real) * dH) / abs(2 * M * lam + CE)
            err = np.min(np.abs(td - lam))
            assert err < tol, (W, lam, err, tol)
            assert abs(lam - lam0) > 5 * tol


def _cs_reference(W, eta, ci):
    """Complex-stiffness model's eigenvalues typed in: per branch s = +-1 the roots of
    m l^2 + (ce + ci) l + k - i W ci + i eta kr s whose whirl has that sign relative to W."""
    out = []
    for s in (1.0, -1.0):
        out += [l for l in np.roots([M, CE + ci, K - 1j * W * ci + 1j * eta * KR * s]) if (l.imag - W) * s > 0]
    return np.array(out)


def test_complex_stiffness_onset_closed_form_vs_brentq():
    """Reference: brentq on the largest real part of the complex-stiffness model's eigenvalues
    (numpy quadratics): with ci the onset moves to omega_n (1 + (ce - eta kr / omega_n) / ci); with
    ci = 0 the rotor is unstable from the critical speed once eta kr > ce omega_n, never otherwise."""
    for eta, ci in ((0.1, 30.0), (0.2, 60.0)):
        p = _hyst(eta=eta, ci=ci)
        ref = brentq(lambda w: _cs_reference(w, eta, ci).real.max(), WN * 1.001, 5 * WN, xtol=1e-12)
        assert float(p.onset_speed_closed_form()) == pytest.approx(ref, rel=1e-9)
        got = np.sort_complex(_hyst(eta=eta, ci=ci, omega=ref * 1.1).complex_stiffness_eigenvalues())
        want = _cs_reference(ref * 1.1, eta, ci)
        np.testing.assert_allclose(got, np.sort_complex(np.concatenate([want, want.conj()])), rtol=1e-12)
    assert float(_hyst(eta=0.3, ci=0.0).onset_speed_closed_form()) == pytest.approx(WN, rel=1e-12)
    assert _cs_reference(0.99 * WN, 0.3, 0.0).real.max() < 0 < _cs_reference(1.01 * WN, 0.3, 0.0).real.max()
    assert math.isinf(float(_hyst(eta=0.1, ci=0.0).onset_speed_closed_form()))
    assert _cs_reference(5 * WN, 0.1, 0.0).real.max() < 0
    # the viscous law alone: Omega_th = omega_n (1 + ce/ci), unchanged
    assert float(JeffcottPlant().onset_speed_closed_form()) == WN * (1.0 + CE / 60.0)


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
    _, tau = _arms(_hyst(eta=0.05))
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
        _hyst(eta=0.5, band=(0.01, 100.0))


def test_cli_stability_of_the_time_domain_model(capsys):
    """Reference: the API (onset_speeds of the same plant); bad input is one line, exit 2."""
    argv = ["stability", "jeffcott", "--set", "internal_damping=hysteretic", "--set", "eta=0.3", "--set", "ci=0",
            "--omega", "20:40:5", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    ref = rotorjax.onset_speeds(ClosedLoop(_hyst(eta=0.3, ci=0.0)), np.linspace(20, 40, 5)).speeds
    assert out["onset_speeds"] == pytest.approx(list(ref), rel=1e-12) and len(ref) == 1
    assert WN < ref[0] < 1.3 * WN  # the causal model's onset: just above the critical speed
    for bad in (["--set", "eta=0.3"], ["--set", "internal_damping=coulomb"]):
        assert main(["stability", "jeffcott", *bad, "--omega", "20:40:5"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:")


def test_simulate_vs_rotating_frame_reference():
    """Reference: scipy solve_ivp (rtol 1e-11) of the rotor with the arms written in the rotating
    frame, f_j' = k_j xi' - f_j / tau_j, xi = R(Omega t) (x, y), force on the rotor R^T sum f_j,
    with imbalance; against rotorjax.simulate (adaptive diffrax) of the fixed-frame form."""
    W, eta, ci, u = 40.0, 0.1, 5.0, 1e-4  # u in kg m
    p = _hyst(eta=eta, ci=ci, omega=W, u=u)
    k, tau = _arms(p)

    def rhs(t, y):
        x, vx, f = y[:2], y[2:4], y[4:].reshape(6, 2)
        c, s = math.cos(W * t), math.sin(W * t)
        R = np.array([[c, s], [-s, c]])
        dR = W * np.array([[-s, c], [-c, -s]])
        xi_dot = dR @ x + R @ vx
        df = k[:, None] * xi_dot[None, :] - f / tau[:, None]
        F = R.T @ f.sum(axis=0)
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
