"""Flexible hub (Section 5.2): plant, reduced-order observer, ADR, scenarios 6.8-6.20, CLI.

Independent references named per test: the matrices of flexhub10.m / Eq. 5.48-5.52
typed in with numpy, the thesis' Eq. 5.33-5.36 typed in, scipy's Sylvester solver,
numpy eigenvalues and scipy brentq, the analytic error dynamics exp(F t),
central finite differences, scipy solve_ivp of the observer-based ADR written out
in numpy, scipy's generalized eigenvalues for zeros, and Eq. 5.63's printed value.
"""

import dataclasses
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import rotorjax
import rotorjax.cli
from rotorjax import ClosedLoop, SolverSettings, scenarios
from rotorjax.controllers import (
    ADRState,
    ObservedADR,
    ObservedADRState,
    Projection,
    ReducedOrderObserver,
    SigmaModification,
)
from rotorjax.models import get_model
from rotorjax.plants import FlexHubPlant

SPEC = get_model("flexhub")
KC = 3.22e-4 * 330**2 * 4e-7 * math.pi / 2e-3**2  # listing's Kc
KX = 3.22e-4 * 330**2 * 4e-7 * math.pi / 2e-3**3
C_MEAS = np.array([[1.0, 0, 0, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 0, 0, 0],
                   [0, 0, 0, 0, 0, 1, 0, 0]])


def listing_matrices(w, Kd_pos=10.0, Kp=1000.0, Kd=10.0, mS=0.238, mR=0.567, cH=4.84, kH=2000.0):
    """flexhub10.m's A, B, KK typed in (its Kd overwrite gives position stiffness 10); returns A + B KK, B."""
    A1 = np.array([[(-(2 * Kd_pos) - kH) / mS, (-w * cH) / mS, kH / mS, (w * cH) / mS],
                   [(w * cH) / mS, (-(2 * Kd_pos) - kH) / mS, (-w * cH) / mS, kH / mS],
                   [kH / mR, (w * cH) / mR, (-kH) / mR, (-w * cH) / mR],
                   [(-w * cH) / mR, kH / mR, (w * cH) / mR, (-kH) / mR]])
    A2 = np.array([[-cH / mS, 0, cH / mS, 0], [0, -cH / mS, 0, cH / mS], [cH / mR, 0, -cH / mR, 0],
                   [0, cH / mR, 0, -cH / mR]])
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [A1, A2]])
    B = np.zeros((8, 2))
    B[4, 0] = B[5, 1] = -2 * KC / mS
    KK = np.array([[Kp, 0, 0, 0, Kd, 0, 0, 0], [0, Kp, 0, 0, 0, Kd, 0, 0]])
    return A + B @ KK, B


def thesis_matrix(w, mS=0.238, mR=0.567, cH=4.84, kH=2000.0):
    """Eq. 5.37-5.40 with Eq. 5.45's force 2 (Kx x + Ki (Kp x + Kd x')), Table 5.2, as M, C, K in numpy."""
    kb, cb = -2 * (KX + KC * -1000.0), -2 * KC * -5.0
    M = np.diag([mS, mS, mR, mR])
    K = np.array([[kb + kH, 0, -kH, 0], [0, kb + kH, 0, -kH], [-kH, 0, kH, 0], [0, -kH, 0, kH]])
    Cd = np.array([[cb + cH, 0, -cH, 0], [0, cb + cH, 0, -cH], [-cH, 0, cH, 0], [0, -cH, 0, cH]])
    Kc = w * cH * np.array([[0, 1, 0, -1], [-1, 0, 1, 0], [0, -1, 0, 1], [1, 0, -1, 0]])
    Mi = np.linalg.inv(M)
    return np.block([[np.zeros((4, 4)), np.eye(4)], [-Mi @ (K + Kc), -Mi @ Cd]])


def _onsets(fn):
    ws = np.linspace(0, 200, 81)
    g = [np.max(np.linalg.eigvals(fn(w)).real) for w in ws]
    return [brentq(lambda w: np.max(np.linalg.eigvals(fn(w)).real), ws[i], ws[i + 1], xtol=1e-12)
            for i in range(len(ws) - 1) if g[i] * g[i + 1] < 0]


# ---- plant --------------------------------------------------------------------------
def test_linear_part_matches_listing_and_thesis():
    """Reference: flexhub10.m's A + B KK and Eq. 5.37-5.40/5.49 typed in (listing_matrices, thesis_matrix)."""
    for w in (0.0, 60.0, 80.0, 137.0):
        A, B = SPEC.make_plant("thesis_code", {"omega": w}).linearise()
        Aref, Bref = listing_matrices(w)
        np.testing.assert_allclose(np.asarray(A), Aref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.asarray(B), Bref, rtol=1e-12)
        A, B = SPEC.make_plant("thesis", {"omega": w}).linearise()
        np.testing.assert_allclose(np.asarray(A), thesis_matrix(w), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.asarray(B), Bref, rtol=1e-12)  # Eq. 5.49: B = -2 Ki/mS


def test_isotropic_and_anisotropic_forms_agree():
    """Invariant: without anisotropy the time-periodic form (checked against Eq. 5.33-5.36 below)
    gives the isotropic form's vector field at random states, inputs and times."""
    rng = np.random.default_rng(0)
    iso = FlexHubPlant(omega=80.0)
    aniso = FlexHubPlant(omega=80.0, form="anisotropic")
    for _ in range(5):
        x, u, t = rng.normal(size=8) * 1e-3, rng.normal(size=2), rng.uniform(0, 5)
        np.testing.assert_allclose(np.asarray(aniso.vector_field(t, x, u)), np.asarray(iso.vector_field(t, x, u)),
                                   rtol=1e-12, atol=1e-12)


def test_anisotropic_form_vs_eq_5_33_to_5_36():
    """Reference: rim equations 5.30/5.31 with Q3, Q4 of Eq. 5.35/5.36 typed in from the thesis."""
    rng = np.random.default_rng(1)
    p = FlexHubPlant(omega=70.0, kH=2000.0, dkH=150.0, cH=4.84, dcH=1.3, form="anisotropic")
    cX, cY, kX, kY, W = 6.14, 3.54, 2150.0, 1850.0, 70.0
    for _ in range(5):
        q, t = rng.normal(size=8) * 1e-3, rng.uniform(0, 3)
        xS, yS, xR, yR, vxS, vyS, vxR, vyR = q
        c2, s2, sc = math.cos(W * t) ** 2, math.sin(W * t) ** 2, math.sin(W * t) * math.cos(W * t)
        Q3 = (cX * c2 + cY * s2) * ((vxS - vxR) + W * (yS - yR)) + sc * ((vyR - vyS) - W * (xR - xS)) * (cY - cX)
        Q4 = (cX * s2 + cY * c2) * ((vyS - vyR) - W * (xS - xR)) + sc * ((vxR - vxS) + W * (yR - yS)) * (cY - cX)
        axR = (Q3 - kX * (xR - xS)) / 0.567
        ayR = (Q4 - kY * (yR - yS)) / 0.567
        dq = np.asarray(p.free_dynamics(t, q, np.zeros(2)))
        np.testing.assert_allclose(dq[6:], [axR, ayR], rtol=1e-11)
        # the shaft receives the opposite hub force (Eq. 5.33/5.34 with the bearing force)
        fb = 2 * (p.Kx * q[:2] + p.Ki * (p.Kp * q[:2] + p.Kd * q[4:6]))
        np.testing.assert_allclose(dq[4:6] * 0.238, fb - 0.567 * dq[6:], rtol=1e-10)


def test_isotropic_form_rejects_anisotropy():
    """Input validation (no numerical reference)."""
    with pytest.raises(ValueError, match="anisotropic"):
        FlexHubPlant(dcH=1.0)


# ---- Figure 5.5 -------------------------------------------------------------------------
def test_eigenvalues_and_onsets_vs_numpy():
    """Reference: numpy eigenvalues of the typed-in matrices and scipy brentq onsets (_onsets);
    the SEED_NOTES' brackets (about 91 and 74.5 rad/s)."""
    ws = np.linspace(0, 200, 21)
    for preset, ref in (("thesis", thesis_matrix), ("thesis_code", lambda w: listing_matrices(w)[0])):
        loop = ClosedLoop(SPEC.make_plant(preset))
        mr = rotorjax.max_real_part(loop, ws)
        np.testing.assert_allclose(mr, [np.max(np.linalg.eigvals(ref(w)).real) for w in ws], rtol=1e-9, atol=1e-9)
        on = rotorjax.onset_speeds(loop, np.linspace(0, 200, 41)).speeds
        np.testing.assert_allclose(on, _onsets(ref), rtol=1e-7)
    # SEED_NOTES: about 91 (Table 5.2, Eq. 5.6 convention) and about 74.5 (flexhub10.m)
    assert 91.0 < rotorjax.onset_speeds(ClosedLoop(SPEC.make_plant("thesis")), ws).speeds[0] < 92.0
    assert 74.0 < rotorjax.onset_speeds(ClosedLoop(SPEC.make_plant("thesis_code")), ws).speeds[0] < 75.0


@pytest.mark.parametrize("preset", ["thesis", "thesis_code"])
def test_cli_stability(preset, capsys):
    """Reference: the brentq onsets of the typed-in matrices (_onsets)."""
    assert rotorjax.cli.main(["stability", "flexhub", "--omega", "0:200:41", "--preset", preset, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["omega"]) == len(out["max_real"]) == 41
    ref = _onsets(thesis_matrix if preset == "thesis" else (lambda w: listing_matrices(w)[0]))
    np.testing.assert_allclose(out["onset_speeds"], ref, rtol=1e-7)


# ---- observer ---------------------------------------------------------------------------
def test_sylvester_row_solve_vs_scipy():
    """Reference: scipy.linalg.solve_sylvester of -F T + T A = L C (Eq. 5.55), and the SEED_NOTES'
    cond[C; T] ~ 2e9."""
    A, _ = SPEC.make_plant("thesis_code").linearise()
    obs = SPEC.make_adr("thesis_code", SPEC.make_plant("thesis_code")).observer
    T = np.asarray(obs.solve_T(A))
    F = np.diag(np.asarray(obs.poles))
    ref = scipy.linalg.solve_sylvester(-F, np.asarray(A), np.asarray(obs.L) @ C_MEAS)  # -F T + T A = L C
    np.testing.assert_allclose(T, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    # the printed observer is this ill-conditioned (SEED_NOTES: ~2e9)
    assert 1e9 < np.linalg.cond(np.vstack([C_MEAS, T])) < 1e10


def _observer_run(sim, poles, z0, t_end, preset="thesis_code", omega=60.0):
    plant = SPEC.make_plant(preset, {"omega": omega})
    obs = ReducedOrderObserver(poles=np.asarray(poles, float), L=np.eye(4), C=C_MEAS)
    ctrl = ObservedADR(adr=SPEC.make_adr(preset, plant).adr, observer=obs, feed="adr", z0=z0)
    loop = ClosedLoop(plant, ctrl)
    r = sim(loop, SPEC.default_x0(plant), t_end, SolverSettings())
    return plant, ctrl, r


def test_observer_error_decays_as_exp_Ft(sim):
    """Matching model, no noise: e = z - T x obeys de/dt = F e. Reference: the analytic e(0) exp(F t)."""
    poles = (-20.0, -30.0, -45.0, -60.0)
    plant, ctrl, r = _observer_run(sim, poles, "zero", 0.2)
    T = np.asarray(ctrl.observer.solve_T(plant.linearise()[0]))
    ts = np.asarray(r.ts)
    e = np.asarray(r.controller_states.z) - np.asarray(r.states) @ T.T
    ref = e[0][None, :] * np.exp(np.outer(ts, poles))
    np.testing.assert_allclose(e, ref, atol=1e-6 * np.abs(e[0]).max())
    # the rate itself: log-slope of each component over the run
    for i, f in enumerate(poles):
        k = np.searchsorted(ts, 0.1)
        assert abs(math.log(abs(e[k, i] / e[0, i])) / ts[k] - f) < 1e-3 * abs(f)


def test_estimate_equals_true_rim_once_converged(sim):
    """Reference: the run's true rim position and velocity, once the observer error (poles -100..-400)
    has decayed."""
    plant, ctrl, r = _observer_run(sim, (-100.0, -200.0, -300.0, -400.0), "shaft", 0.5)
    k = np.searchsorted(np.asarray(r.ts), 0.3)
    xs = np.asarray(r.states)[k:]
    zs = np.asarray(r.controller_states.z)[k:]
    xh = np.stack([np.asarray(ctrl.estimate(0.0, ObservedADRState(z=jnp.asarray(z), adr=None), jnp.asarray(x), plant))
                   for x, z in zip(xs[::40], zs[::40])])
    scale = np.abs(xs[:, 2:4]).max()
    np.testing.assert_allclose(xh[:, 2:4], xs[::40, 2:4], atol=1e-6 * scale)
    np.testing.assert_allclose(xh[:, 6:8], xs[::40, 6:8], atol=1e-5 * np.abs(xs[:, 6:8]).max())


def test_gradient_wrt_observer_pole_vs_fd():
    """d/d f_1 of the rim estimate (algebraic) and of a simulated ADR loss. Reference: central
    differences."""
    plant = SPEC.make_plant("thesis_code")
    A, _ = plant.linearise()
    y = jnp.array([1e-3, -2e-4, 0.05, 0.01])
    z = jnp.array([1e-6, -3e-6, 2e-6, 5e-7])

    def est(f1):
        obs = ReducedOrderObserver(poles=jnp.stack([f1, -200.0, -300.0, -400.0]), L=jnp.eye(4), C=jnp.asarray(C_MEAS))
        return jnp.sum(obs.estimate(obs.solve_T(A), y, z)[2:4] ** 2)

    g = float(jax.grad(est)(-100.0))
    h = 1e-3
    fd = (float(est(-100.0 + h)) - float(est(-100.0 - h))) / (2 * h)
    assert abs(g - fd) < 1e-6 * abs(fd)

    base = SPEC.make_adr("thesis_code", plant, dG=1500.0, observer="conditioned")
    x0 = SPEC.default_x0(plant)
    settings = SolverSettings(rtol=1e-10, atol=1e-14)

    def loss(f1):
        loop = ClosedLoop(plant, ObservedADR(
            adr=base.adr, observer=ReducedOrderObserver(poles=jnp.stack([f1, -200.0, -300.0, -400.0]),
                                                        L=base.observer.L, C=base.observer.C),
            feed=base.feed, z0=base.z0))
        r = rotorjax.simulate(loop, x0, 0.1, settings)
        return jnp.sum(r.controller_states.adr.Gp[-1] ** 2)

    g = float(jax.jit(jax.grad(loss))(-100.0))
    lj = jax.jit(loss)
    h = 1e-2
    fd = (float(lj(-100.0 + h)) - float(lj(-100.0 - h))) / (2 * h)
    assert abs(g - fd) < 1e-4 * abs(fd), (g, fd)


def test_imbalance_aware_observer_removes_the_bias(sim):
    """Unmodelled imbalance biases the rim estimate; the harmonic model removes it (true rim as reference)."""
    plant = SPEC.make_plant("thesis_code", {"omega": 80.0, "u": 0.005})
    out = {}
    for name in ("conditioned", "imbalance_aware"):
        ctrl = SPEC.make_adr("thesis_code", plant, observer=name)
        r = sim(ClosedLoop(plant, ctrl), SPEC.default_x0(plant), 0.4, SolverSettings(stop_at_clearance=False))
        x, z = np.asarray(r.states)[-1], np.asarray(r.controller_states.z)[-1]
        xh = np.asarray(ctrl.estimate(0.4, ObservedADRState(z=jnp.asarray(z), adr=None), jnp.asarray(x), plant))
        out[name] = (np.abs(xh[2:4] - x[2:4]).max(), np.abs(x[2:4]).max())
    err_c, amp = out["conditioned"]
    err_h, _ = out["imbalance_aware"]
    assert err_c > 5 * amp  # bias larger than the rim's own motion
    assert err_h < 1e-4 * amp


# ---- ADR vs scipy -----------------------------------------------------------------------
def test_observed_adr_run_vs_scipy(sim):
    """thesis_code, Omega=80, dG=1500 (x1e6), dH=100 from 0.3 s, conditioned observer. Reference:
    scipy solve_ivp (DOP853, rtol 1e-11) of the loop written out in numpy (T from scipy's Sylvester solver)."""
    w, dG, dH, t_on = 80.0, 1500e6, 100.0, 0.3
    AA, B = listing_matrices(w)
    F = np.diag([-100.0, -200.0, -300.0, -400.0])
    T = scipy.linalg.solve_sylvester(-F, AA, C_MEAS)
    M = np.linalg.inv(np.vstack([C_MEAS, T]))
    ws = 2 * math.pi * w

    def rhs(t, s):
        x, z, Gp, Hp = s[:8], s[8:12], s[12:16].reshape(2, 2), s[16:].reshape(2, 3)
        y = C_MEAS @ x
        xh = M @ np.concatenate([y, z])
        phi = np.array([math.sin(ws * t), math.cos(ws * t), 1.0])
        e = xh[2:4]
        u = Gp @ e + Hp @ phi
        dx = AA @ x + B @ u
        dz = F @ z + T @ B @ u + y
        dGp = -np.outer(e, e) * dG
        dHp = -np.outer(-xh[4:6], phi) * dH * (t >= t_on)  # flexhub10.m: DH = -100 on xSdot
        return np.concatenate([dx, dz, dGp.ravel(), dHp.ravel()])

    plant = SPEC.make_plant("thesis_code", {"omega": w})
    ctrl = SPEC.make_adr("thesis_code", plant, dG=1500.0, dH=100.0, t_on_H=t_on, observer="conditioned")
    x0 = np.asarray(SPEC.default_x0(plant))
    r = sim(ClosedLoop(plant, ctrl), x0, 1.0, SolverSettings())
    guess = np.concatenate([x0[:2], x0[:2], x0[4:6], x0[4:6]])
    s0 = np.concatenate([x0, T @ guess, np.zeros(10)])
    t_eval = np.asarray(r.ts)[::40]
    ref = solve_ivp(rhs, (0, 1.0), s0, method="DOP853", rtol=1e-11, atol=1e-15, t_eval=t_eval, max_step=2e-3)
    assert ref.success
    scale = np.abs(ref.y[:4]).max()
    np.testing.assert_allclose(np.asarray(r.states)[::40, :4], ref.y[:4].T, atol=1e-6 * scale)
    Gp = np.asarray(r.controller_states.adr.Gp)[::40].reshape(-1, 4)
    np.testing.assert_allclose(Gp, ref.y[12:16].T, atol=1e-6 * np.abs(ref.y[12:16]).max())
    assert np.abs(ref.y[12:16]).max() > 10.0  # Gp actually adapted (A/m)


# ---- guard ------------------------------------------------------------------------------
def test_guards_rates_vs_numpy():
    """Reference: sigma-modification as the plain rate minus sigma Gp (numpy); projection removes the
    radial (outward) part of the rate on the ball's boundary (a geometric identity)."""
    adr = SPEC.make_adr("thesis", SPEC.make_plant("thesis"), dG=1.0, dH=2.0).adr
    plant = SPEC.make_plant("thesis")
    rng = np.random.default_rng(3)
    st = ADRState(Gp=jnp.asarray(rng.normal(size=(2, 2)) * 50), Hp=jnp.asarray(rng.normal(size=(2, 3))))
    x = jnp.asarray(rng.normal(size=8) * 1e-3)
    plain = adr.rates(0.5, st, x, plant)
    sig = dataclasses.replace(adr, guard=SigmaModification(sigma_G=0.7, sigma_H=0.2)).rates(0.5, st, x, plant)
    np.testing.assert_allclose(np.asarray(sig.Gp), np.asarray(plain.Gp) - 0.7 * np.asarray(st.Gp), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(sig.Hp), np.asarray(plain.Hp) - 0.2 * np.asarray(st.Hp), rtol=1e-14)
    # projection: on the ball's boundary an outward rate loses its radial component
    G = np.asarray(st.Gp)
    proj = dataclasses.replace(adr, guard=Projection(G_max=float(np.linalg.norm(G)) * 0.99))
    pr = np.asarray(proj.rates(0.5, st, x, plant).Gp)
    if np.sum(G * np.asarray(plain.Gp)) > 0:
        assert abs(np.sum(G * pr)) < 1e-10 * np.linalg.norm(G) * np.linalg.norm(pr)
    else:
        np.testing.assert_allclose(pr, np.asarray(plain.Gp))
    with pytest.raises(ValueError, match="sigma_G"):
        SigmaModification(sigma_G=-1.0)
    with pytest.raises(ValueError, match="G_max"):
        Projection(G_max=0.0)


def test_projection_bounds_gp_in_a_run(sim):
    """Invariant (no numerical reference): with projection, ||Gp|| never exceeds G_max in a run that
    would go beyond it."""
    s = scenarios.get("fig6.11")
    plant = s.build("thesis_code").plant
    ctrl = SPEC.make_adr("thesis_code", plant, s.dG, s.dH, observer="conditioned", guard=Projection(G_max=50.0))
    r = sim(ClosedLoop(plant, ctrl), SPEC.default_x0(plant), 2.0, SolverSettings())
    norms = np.linalg.norm(np.asarray(r.controller_states.adr.Gp).reshape(-1, 4), axis=1)
    assert norms.max() < 50.0 * 1.001 and norms.max() > 45.0


# ---- scenarios --------------------------------------------------------------------------
HUB = scenarios.names("flexhub")


def _run(sim, s, preset):
    loop = s.build(preset)
    return sim(loop, SPEC.default_x0(loop.plant), s.t_end, SolverSettings())


def _printed_tolerance(number):
    """Half a unit in the last digit a number is printed with ("0.047" -> 5e-4, "2.9e9" -> 5e7)."""
    mantissa, _, exponent = number.lower().partition("e")
    return 0.5 * 10.0 ** (int(exponent or 0) - len(mantissa.partition(".")[2]))


def _hub_A(preset, w):
    """The non-adaptive loop's A typed in: Eq. 5.37-5.40 (thesis) or flexhub10.m (thesis_code)."""
    return thesis_matrix(w) if preset == "thesis" else listing_matrices(w)[0]


def _hub_forced(preset, w, u):
    """Imbalance phasor F (forcing = Re(F e^{i ws t})), its frequency ws and the closed-form forced
    response X = (i ws I - A)^-1 F: Eq. 5.41's u Omega^2 at Omega on the shaft (thesis), flexhub10.m's
    2 u Omega^2 at 2 pi Omega with phase pi (thesis_code), per unit shaft mass 0.238 kg."""
    scale, ws, phase = (1.0, w, 0.0) if preset == "thesis" else (2.0, 2 * math.pi * w, math.pi)
    a = scale * u * w**2 / 0.238 * np.exp(1j * phase)
    F = np.zeros(8, complex)
    F[4], F[5] = a, -1j * a
    return F, ws, np.linalg.solve(1j * ws * np.eye(8) - _hub_A(preset, w), F)


def _hub_gap_time(preset, w, u, t_max=0.25, dt=1e-5):
    """First time (1e-5 s grid) the exact trajectory e^{A t} (x0 - Re X) + Re(X e^{i ws t}) of the
    non-adaptive loop from flexhub10.m's x0 puts a shaft or rim coordinate on the 2 mm gap (scipy expm)."""
    _, ws, X = _hub_forced(preset, w, u)
    Phi = scipy.linalg.expm(_hub_A(preset, w) * dt)
    h = np.array([1.5e-3, -1.0e-3, 0, 0, 0, 0, 0, 0]) - X.real
    for k in range(int(t_max / dt) + 1):
        if np.abs(h[:4] + (X[:4] * np.exp(1j * ws * k * dt)).real).max() >= 2e-3:
            return k * dt
        h = Phi @ h
    return math.inf


def _independent_cause(s, preset, r):
    """The documented cause of a disagreement under ``preset``, computed here (numpy/scipy, this
    file's matrices); asserts the cause's relation on our run ``r`` and returns the quantities the
    cause text prints ({key of Disagreement.stated: value})."""
    d = s.disagreements[preset]
    kind = type(d.check).__name__
    w, u = float(s.params["omega"]), float(s.params.get("u", 0.0))
    m = r.metrics
    if kind == "Subcritical":  # the loop without ADR is stable at Omega: numpy eigenvalues
        re = float(np.max(np.linalg.eigvals(_hub_A(preset, w)).real))
        assert s.controller == "none" and u == 0.0 and float(m.growth_rate) == pytest.approx(re, rel=0.1)
        # an unforced linear loop whose eigenvalues all lie left of the axis decays: stable
        return {"verdict": "stable" if re < 0 else "unstable", "measured": re,
                "onset_rad_s": _onsets(lambda v: _hub_A(preset, v))[0]}
    if kind == "GapBeforeControl":  # the exact trajectory without adaptation reaches the gap when our run does
        t_lin = _hub_gap_time(preset, w, u)
        t_act = min([t for t, g in ((s.t_on_G, s.dG), (s.t_on_H, s.dH)) if g] or [math.inf])
        assert bool(r.stopped) and abs(float(m.t_final) - t_lin) <= 5e-4 + 0.05 * t_lin
        # the loop is the linear one until the adaptation starts: a crossing before then is a touchdown
        return {"verdict": "unstable" if t_lin < min(t_act, s.t_end) else None, "measured": t_lin,
                "forced_amplitude_mm": float(np.abs(_hub_forced(preset, w, u)[2][:4]).max()) * 1e3}
    if kind == "IllConditionedObserver":  # the printed observer (F = diag(-1000..-4000), L = I, z(0) = 0)
        T = scipy.linalg.solve_sylvester(-np.diag([-1000.0, -2000.0, -3000.0, -4000.0]), _hub_A(preset, w), C_MEAS)
        M = np.vstack([C_MEAS, T])
        x0 = np.array([1.5e-3, -1.0e-3, 0, 0, 0, 0, 0, 0])
        x_hat = np.linalg.solve(M, np.concatenate([C_MEAS @ x0, np.zeros(4)]))
        cond = float(np.linalg.cond(M))
        error = float(np.abs(x_hat[:4] - x0[:4]).max())
        assert cond > 1e8 and bool(r.stopped) and float(m.t_final) <= 1e-3
        # not an independent verdict: a first estimate a hundred gaps off, fed to Gp' = -dG e e^T,
        # is read as the touchdown the run shows (no scipy run of the printed observer here)
        return {"verdict": "unstable" if error > 100 * 2e-3 else None, "measured": cond,
                "first_estimate_error_m": error}
    raise AssertionError(f"{s.name} {preset}: no independent check of a {kind} cause in this file")


@pytest.mark.parametrize("preset", ["thesis", "thesis_code"])
@pytest.mark.parametrize("name", HUB)
def test_verdict(sim, name, preset):
    """Reference: the thesis' verdict (Chapter 6), except where a disagreement is documented: there
    the verdict comes from the cause computed here (_independent_cause: numpy eigenvalues and brentq
    onset, the exact linear trajectory with scipy expm, cond[C; T] with scipy's Sylvester solver),
    never from the disagreement's record; the cause holds on this run and reproduces the numbers
    its text prints. The linear rows under every preset: tests/test_row_references.py."""
    s = scenarios.get(name)
    r = _run(sim, s, preset)
    assert bool(r.success)
    d = s.disagreements.get(preset)
    if d is None:
        assert r.metrics.verdict == s.thesis_verdict, (name, preset, r.metrics.as_dict())
        return
    computed = _independent_cause(s, preset, r)
    assert r.metrics.verdict == computed["verdict"] != s.thesis_verdict, (name, preset, r.metrics.as_dict())
    for key, number in d.stated.items():
        tol = _printed_tolerance(number) + 1e-9 * abs(float(number))
        assert abs(computed[key] - float(number)) <= tol, (name, preset, key, number, computed[key])


def test_fig612_persistent_sync_and_fig614_hp_cancels(sim):
    """thesis_code: 6.12's sync amplitude equals the closed-form forced response; Hp (6.14) removes > 95 % of it.
    Reference: (i ws I - A)^-1 F with flexhub10.m's A typed in (_hub_forced)."""
    s12, s14 = scenarios.get("fig6.12"), scenarios.get("fig6.14")
    r12, r14 = _run(sim, s12, "thesis_code"), _run(sim, s14, "thesis_code")
    steady = float(np.abs(_hub_forced("thesis_code", 70.0, 0.005)[2][:4]).max())
    np.testing.assert_allclose(float(r12.metrics.sync_amplitude), steady, rtol=0.05)
    assert float(r14.metrics.sync_amplitude) < 0.05 * float(r12.metrics.sync_amplitude)


def test_fig615_sync_rejected_while_unstable(sim):
    """thesis_code, 80 rad/s: with Hp the run is still unstable (no Gp) but its synchronous amplitude is
    below a tenth of the loop's forced response without ADR. Reference: the closed-form forced
    response (i ws I - A)^-1 F with flexhub10.m's A typed in (0.54 mm, what fig6.13 measures)."""
    r15 = _run(sim, scenarios.get("fig6.15"), "thesis_code")
    assert r15.metrics.verdict == "unstable" and float(r15.metrics.growth_rate) > 0.1
    forced = float(np.abs(_hub_forced("thesis_code", 80.0, 0.005)[2][:4]).max())
    assert float(r15.metrics.sync_amplitude) < 0.1 * forced


def test_thesis_imbalance_reaches_gap_by_linear_theory():
    """fig6.12 disagreement under `thesis`: the forced response alone exceeds the 2 mm clearance.
    Reference: _hub_forced (Eq. 5.37-5.41 typed in, numpy solve)."""
    assert np.abs(_hub_forced("thesis", 70.0, 0.005)[2][:4]).max() > 2e-3


def test_imbalance_bias_check_vs_run(sim):
    """Reference: the estimate recomputed in numpy from the run. The fig6.16 (thesis_code_conditioned)
    cause check's closed-form steady error of the rim
    estimate against a run of the same observer with Gp frozen (dG = 0; Hp starts at 1 s): the
    estimate's rim error over 0.3-0.4 s (observer error decayed as exp(-100 t)), with x_hat from
    [C; T]^-1 [y; z] and T from scipy's Sylvester solver, within 3 %."""
    s = scenarios.get("fig6.16")
    d = s.disagreements["thesis_code_conditioned"]
    loop = rotorjax.set_params(s.build("thesis_code_conditioned"), {"dG": 0.0})
    r = sim(loop, SPEC.default_x0(loop.plant), 0.4, SolverSettings(stop_at_clearance=False))
    c = d.check.evaluate(loop, r)
    A = np.asarray(loop.plant.linearise()[0])
    T = scipy.linalg.solve_sylvester(-np.diag([-100.0, -200.0, -300.0, -400.0]), A, C_MEAS)
    M = np.vstack([C_MEAS, T])
    ts = np.asarray(r.ts)
    k = ts >= 0.3
    x, z = np.asarray(r.states)[k], np.asarray(r.controller_states.z)[k]
    x_hat = np.linalg.solve(M, np.concatenate([x @ C_MEAS.T, z], axis=1).T).T
    err_mm = np.abs(x_hat[:, 2:4] - x[:, 2:4]).max() * 1e3
    np.testing.assert_allclose(c.measured, err_mm, rtol=0.03)
    assert c.measured > 100 * c.reference  # the bias dwarfs the true forced rim motion (0.011 mm)


# ---- SPR --------------------------------------------------------------------------------
def _pencil_zeros(A, B, C):
    n, m = B.shape
    Mbig = np.block([[A, B], [-C, np.zeros((m, m))]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((m, n)), np.zeros((m, m))]])
    z = scipy.linalg.eigvals(Mbig, N)
    return np.sort_complex(z[np.isfinite(z)])


def test_spr_cxb_and_zeros(capsys):
    """Reference: Eq. 5.63's printed Cx B = 92.57 I; scipy's generalized eigenvalues of the Rosenbrock
    pencil for the zeros; the thesis' "some zeros ... are 0"."""
    assert rotorjax.cli.main(["spr", "flexhub", "--omega", "80", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["Cx"]["CB"], [[92.57, 0], [0, 92.57]], atol=0.01)  # Eq. 5.63 as printed
    assert out["Cx"]["CB_positive_definite"] and out["CH"]["CB_positive_definite"]
    A, B = (np.asarray(M) for M in SPEC.make_plant("thesis", {"omega": 80.0}).linearise())
    for name in ("Cx", "CH"):
        ours = np.sort_complex(np.array([complex(a, b) for a, b in out[name]["zeros"]]))
        ref = _pencil_zeros(A, B, np.asarray(SPEC.spr_outputs("thesis", None)[name]))
        assert len(ours) == len(ref) == 6
        # a fourfold zero at 0 (Cx) is found only to ~eps^(1/4)
        for z in ref:
            assert np.min(np.abs(ours - z)) < 1e-3
    # the thesis: "some zeros ... are 0" -> not minimum phase
    assert not out["Cx"]["minimum_phase"]


# ---- CLI --------------------------------------------------------------------------------
def test_cli_plot_fig616(tmp_path):
    """Smoke test (no numerical reference): a PNG is written, with the thesis' signal labels."""
    path = tmp_path / "fig616.png"
    assert rotorjax.cli.main(["simulate", "flexhub", "--scenario", "fig6.16", "--plot", str(path)]) == 0
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert FlexHubPlant.displacement_labels[0] == "shaft X" and FlexHubPlant.displacement_labels[2] == "rim X"


@pytest.mark.parametrize("argv,msg", [
    (["simulate", "flexhub", "--set", "mS=-1"], "mS"),
    (["simulate", "flexhub", "--set", "kHX=3"], "unknown parameter"),
    (["simulate", "flexhub", "--preset", "nope"], "unknown preset"),
    (["simulate", "flexhub", "--scenario", "fig6.3"], "belongs to model"),
])
def test_cli_bad_input(argv, msg, capsys):
    """Input validation (no numerical reference): one line, exit status 2."""
    assert rotorjax.cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rotorjax: error:") and msg in err and "\n" not in err


def test_bad_input_one_line_value_errors():
    """Input validation (no numerical reference): one-line ValueErrors."""
    cases = [
        lambda: FlexHubPlant(mR=0.0),
        lambda: FlexHubPlant(form="wobbly"),
        lambda: ReducedOrderObserver(poles=np.array([-1.0, -2.0]), L=np.eye(4), C=C_MEAS),
        lambda: ReducedOrderObserver(poles=np.array([-1.0, 2.0, -3, -4]), L=np.eye(4), C=C_MEAS),
        lambda: ObservedADR(adr=SPEC.make_adr("thesis", FlexHubPlant()).adr,
                            observer=SPEC.make_adr("thesis", FlexHubPlant()).observer, feed="everything"),
        lambda: SPEC.make_adr("thesis", FlexHubPlant(), observer="psychic"),
    ]
    for make in cases:
        with pytest.raises(ValueError) as info:
            make()
        assert "\n" not in str(info.value)


def test_named_parameters_reach_the_wrapped_adr():
    """rotorjax.set_params/get_param find the ADR inside ObservedADR. Reference: Table 5.2's dG = 1500
    in flexhub10.m's SI weight (DG = 1500*1e6)."""
    loop = scenarios.get("fig6.11").build("thesis_code")
    assert float(rotorjax.get_param(loop, "dG")) == 1500e6
    assert float(rotorjax.get_param(rotorjax.set_params(loop, {"dG": 5e8}), "dG")) == 5e8
    assert float(rotorjax.get_param(scenarios.get("fig6.19").build("thesis"), "dH")) == 0.0


@pytest.mark.parametrize("preset", ["thesis", "thesis_code"])
def test_fixed_gain_places_the_mirrored_poles(preset):
    """flexhub_fixed.m's design at Omega = 80, cH = 4.84 (fig6.18): numpy eigenvalues of the design
    loop with the fixed gain are those of the loop without it, the unstable ones mirrored; under
    `thesis` none is unstable and the gain is zero."""
    loop = scenarios.get("fig6.18").build(preset)
    K = np.asarray([m for m in loop.controller.members if hasattr(m, "K")][0].K)
    A, B = (np.asarray(M) for M in loop.plant.linearise())
    w = np.linalg.eigvals(A)
    target = np.where(w.real > 1e-5, -w, w)
    got = np.linalg.eigvals(A - B @ K)
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(target), atol=1e-8 * np.abs(w).max())
    assert np.any(w.real > 1e-5) == (preset == "thesis_code") and (np.all(K == 0.0) == (preset == "thesis"))
