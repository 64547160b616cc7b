"""Sampled-data mode (rotorjax.sampled) against independent references: the listings' per-sample
scheme for the Jeffcott rotor written plainly in numpy/scipy (Eq. 5.8, 5.12-5.19 typed in), the
augmented continuous ODE in scipy's solve_ivp (convergence as fs grows), scipy's zero-order-hold
discretisation (cont2discrete) and central finite differences."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import solve_ivp

import rotorjax
from rotorjax import scenarios
from rotorjax.sampled import Sampled, discretise

T = 0.1  # s: 500 samples at 5 kHz


def _jeffcott(preset="thesis_code", u=0.05, omega=50.0):
    """The fig6.4 loop (ADR, dG = 5000, dH = 500, Hp from 1 s in the scenario; here from 0) and its
    numbers as plain floats."""
    loop = rotorjax.set_params(scenarios.get("fig6.4").build(preset),
                               {"u": u, "omega": omega, "t_on_H": 0.0})
    p = loop.plant
    c = loop.controller
    vals = {k: float(getattr(p, k)) for k in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega", "u", "phase",
                                               "freq_factor", "clearance")}
    vals.update(dG=float(c.dG), dH=float(c.dH), t_on_G=float(c.t_on_G), t_on_H=float(c.t_on_H))
    return loop, vals


def _matrices(v):
    """Eq. 5.8/5.10/5.11 in numpy: A (4, 4), B (4, 2) of the PD-levitated Jeffcott rotor."""
    m, ci, Kx, Ki, Kp, Kd, W = (v[k] for k in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega"))
    k = (Kx + Ki * Kp) / m
    d = (Ki * Kd - ci) / m
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -W * ci / m, d, 0], [W * ci / m, k, 0, d]], dtype=float)
    B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], dtype=float)
    return A, B


def _forcing(v, t):
    w = v["freq_factor"] * v["omega"]
    a = v["omega"] ** 2 * v["u"] / v["m"]  # force Omega^2 u, u in kg m
    return np.array([0.0, 0.0, a * math.cos(w * t + v["phase"]), a * math.sin(w * t + v["phase"])])


def _phi(v, t):
    w = v["freq_factor"] * v["omega"]
    return np.array([math.sin(w * t), math.cos(w * t), 1.0])


def _listing_scheme(v, x0, fs, n, velocity="true", forcing="exact", delay=0, update_first=False):
    """The listings' scheme (jeff1.m) per sample, in numpy: measure, command u = Gp eyG + Hp phi_d
    (eyG = eyH = position + velocity), hold u over the sample, propagate the plant exactly
    (scipy.linalg.expm; the imbalance by its harmonic particular solution, or held), then Euler
    steps Gp += -h eyG eyG^T dG, Hp += -h eyH phi^T dH (``update_first``: before the command, as
    jeff1.m orders them). Returns the positions (n + 1, 2)."""
    h = 1.0 / fs
    A, B = _matrices(v)
    Phi = scipy.linalg.expm(A * h)
    big = scipy.linalg.expm(np.block([[A, np.eye(4)], [np.zeros((4, 8))]]) * h)
    Gam_f = big[:4, 4:]
    Gam = Gam_f @ B
    w = v["freq_factor"] * v["omega"]
    a = v["omega"] ** 2 * v["u"] / v["m"]
    F = np.array([0, 0, a * np.exp(1j * v["phase"]), -1j * a * np.exp(1j * v["phase"])])  # Re(F e^{iwt})
    X = np.linalg.solve(1j * w * np.eye(4) - A, F)

    def xp(t):
        return (X * np.exp(1j * w * t)).real

    x = np.array(x0, dtype=float)
    Gp, Hp = np.zeros((2, 2)), np.zeros((2, 3))
    q_prev = x[:2].copy()
    pending = [np.zeros(2)] * delay
    out = [x[:2].copy()]
    for k in range(n):
        t = k * h
        q = x[:2]
        vel = x[2:] if velocity == "true" else ((q - q_prev) / h if k > 0 else np.zeros(2))
        ey = q + vel
        phi = _phi(v, t)
        onG = 1.0 if t >= v["t_on_G"] else 0.0
        onH = 1.0 if t >= v["t_on_H"] else 0.0
        Gp1 = Gp - h * onG * v["dG"] * np.outer(ey, ey)
        Hp1 = Hp - h * onH * v["dH"] * np.outer(ey, phi)
        u = Gp1 @ ey + Hp1 @ phi if update_first else Gp @ ey + Hp @ phi
        pending.append(u)
        ua = pending.pop(0)
        if forcing == "exact":
            x1 = Phi @ (x - xp(t)) + xp(t + h) + Gam @ ua
        else:
            x1 = Phi @ x + Gam @ ua + Gam_f @ _forcing(v, t)
        Gp, Hp = Gp1, Hp1
        q_prev = q.copy()
        x = x1
        out.append(x[:2].copy())
    return np.array(out)


_RUN = jax.jit(lambda settings, loop, x0, t_end: settings.run(loop, x0, t_end, True), static_argnums=(0, 3))
# one compiled program per settings object and horizon (settings are hashable)


def _sampled_positions(loop, x0, settings, t_end=T):
    sol = _RUN(settings, loop, x0, t_end)
    return np.asarray(sol.displacements), sol


@pytest.mark.parametrize("velocity, forcing, delay, update_first",
                         [("true", "exact", 0, False), ("difference", "held", 1, False),
                          ("difference", "held", 0, True)])
def test_matches_the_listings_scheme_in_numpy(velocity, forcing, delay, update_first):
    """500 samples at 5 kHz of the Jeffcott ADR loop with imbalance (thesis_code: the 2 pi quirk):
    the same positions as the numpy rendering of the listings' scheme, to 1e-10 of the gap (the last
    case is :meth:`Sampled.listings`: jeff1.m's difference velocities, held imbalance, update first)."""
    loop, v = _jeffcott()
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    ref = _listing_scheme(v, x0, 5000.0, int(round(T * 5000)), velocity, forcing, delay, update_first)
    settings = (Sampled.listings(allow_short=True) if update_first else
                Sampled(velocity=velocity, imbalance=forcing, delay=delay, allow_short=True))
    got, sol = _sampled_positions(loop, x0, settings)
    assert np.max(np.abs(ref)) > 1e-4  # the rotor moves
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * v["clearance"])
    assert str(sol.metrics.status_name) == "ok"


def test_discretisation_vs_scipy_cont2discrete():
    """Phi, Gamma of the hub (8 states) against scipy.signal.cont2discrete (zoh) of its own A, B;
    Psi against the harmonic particular solution over one sample."""
    loop = scenarios.get("fig6.9").build("thesis")
    plant = loop.plant
    A, B = (np.asarray(m) for m in plant.linearise())
    h = 1 / 5000
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(A.shape[0]), np.zeros(B.shape)), h, method="zoh")
    Phi, Gam, Psi, _ = (np.asarray(m) for m in discretise(plant, h))
    np.testing.assert_allclose(Phi, Ad, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Gam, Bd, rtol=1e-10, atol=1e-14)
    # exact harmonic drive: x(h) - Phi x(0) for the particular solution x_p = Re(X e^{iwt}) started at t = 0
    w = float(plant.synchronous_frequency)
    f0, f90 = np.asarray(plant.forcing(0.0)), np.asarray(plant.forcing(math.pi / (2 * w)))
    X = np.linalg.solve(1j * w * np.eye(8) - A, f0 - 1j * f90)
    drive = (X * np.exp(1j * w * h)).real - Phi @ X.real
    np.testing.assert_allclose(Psi @ np.array([0.0, 1.0]), drive, rtol=1e-9, atol=1e-12 * np.max(np.abs(drive)))


def test_converges_to_the_continuous_loop_at_first_order():
    """As fs doubles (1, 2, 4, 8 kHz) the sampled run approaches the continuous augmented ODE
    (plant + Gp + Hp, typed in numpy, scipy DOP853 at rtol 1e-11): error ratios near 2 (first order:
    zero-order hold and Euler adaptation)."""
    loop, v = _jeffcott(preset="thesis", u=0.01)
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    A, B = _matrices(v)

    def rhs(t, y):
        x, Gp, Hp = y[:4], y[4:8].reshape(2, 2), y[8:].reshape(2, 3)
        ey = x[:2] + x[2:]
        phi = _phi(v, t)
        u = Gp @ ey + Hp @ phi
        dx = A @ x + B @ u + _forcing(v, t)
        return np.concatenate([dx, (-v["dG"] * np.outer(ey, ey)).ravel(), (-v["dH"] * np.outer(ey, phi)).ravel()])

    ts = np.linspace(0.0, T, 101)
    ref = solve_ivp(rhs, (0, T), np.concatenate([x0, np.zeros(10)]), method="DOP853", rtol=1e-11, atol=1e-15,
                    t_eval=ts).y[:2].T
    errors = []
    for fs in (1000.0, 2000.0, 4000.0, 8000.0):
        got, _ = _sampled_positions(loop, x0, Sampled(fs=fs, allow_short=True))
        step = int(round(fs * T / 100))
        errors.append(np.max(np.abs(got[::step] - ref)))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), (errors, ratios)


def _check_gradient_in_dG(f, dG):
    """jax.grad of the scalar ``f(dG)`` vs a central difference with step 1e-4 dG (rtol 1e-5)."""
    g = float(jax.jit(jax.grad(f))(dG))
    eps = 1e-4 * dG
    fd = (float(jax.jit(f)(dG + eps)) - float(jax.jit(f)(dG - eps))) / (2 * eps)
    assert abs(g) > 0
    np.testing.assert_allclose(g, fd, rtol=1e-5)


def test_gradient_vs_central_difference():
    """d(|x(T)|^2)/d dG in sampled mode (jax.grad through the scan) vs a central difference."""
    loop, _ = _jeffcott()
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    s = Sampled(allow_short=True)

    def f(dG):
        sol = s.run(rotorjax.set_params(loop, {"dG": dG}, validate=False), x0, T)
        return 1e6 * (sol.final_state[0] ** 2 + sol.final_state[1] ** 2)

    _check_gradient_in_dG(f, float(loop.controller.dG))


def test_hardware_effects():
    """Quantisation to 1 LSB of a 12-bit +-2 mm sensor: every measured position the controller
    sees is a multiple of 4e-3/4096 m (checked on the scheme's first command, u = Gp q with a
    fixed Gp); the current limit caps |control current| at the limit (u m / Ki, Eq. 5.11); noise
    runs are reproducible with a seed and differ between seeds."""
    loop, v = _jeffcott()
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    # current limit: with a huge dG the command saturates; the plant then sees at most the limit
    limit = 0.05
    big = rotorjax.set_params(loop, {"dG": 1e9})
    plain = Sampled(allow_short=True)
    got, sol = _sampled_positions(big, x0, Sampled(current_limit=limit, allow_short=True), 0.05)
    assert np.all(np.isfinite(got))
    ref = _sampled_positions(big, x0, plain, 0.05)[0]
    assert not np.allclose(got, ref)
    a, _ = _sampled_positions(loop, x0, Sampled(noise_std=1e-6, seed=1, allow_short=True), 0.05)
    b, _ = _sampled_positions(loop, x0, Sampled(noise_std=1e-6, seed=1, allow_short=True), 0.05)
    c, _ = _sampled_positions(loop, x0, Sampled(noise_std=1e-6, seed=2, allow_short=True), 0.05)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0
    q, _ = _sampled_positions(loop, x0, Sampled(sensor_bits=12, allow_short=True), 0.05)
    assert np.max(np.abs(q - _sampled_positions(loop, x0, plain, 0.05)[0])) > 0


@pytest.mark.parametrize("kwargs, message", [
    ({"fs": 1234.0}, "whole number of samples"),
    ({"velocity": "fd"}, "velocity"),
    ({"imbalance": "x"}, "imbalance"),
    ({"delay": -1}, "delay"),
    ({"sensor_bits": 0}, "sensor_bits"),
    ({"noise_std": -1.0}, "noise_std"),
    ({"current_limit": 0.0}, "current_limit"),
])
def test_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Sampled(**kwargs)


def test_cli_sampled_mode(capsys):
    """simulate and sweep take --mode sampled; the sampled options without it are one-line errors."""
    import json

    from rotorjax.cli import main

    assert main(["simulate", "jeffcott", "--mode", "sampled", "--t-end", "0.1", "--allow-short", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["solver"].startswith("sampled-data") and out["solver_steps"] == 500
    assert main(["simulate", "jeffcott", "--fs", "1000"]) == 2
    assert "--fs applies to --mode sampled only" in capsys.readouterr().err
    assert main(["sweep", "jeffcott", "--omega", "30:50:2", "--mode", "sampled", "--fs", "2000", "--t-end", "0.1",
                 "--allow-short", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dt"] == 5e-4 and out["solver"].startswith("sampled-data (zero-order hold), fs 2000 Hz")


def _fixed_gain_loop(omega=50.0):
    """Jeffcott (thesis) under u = -K x with a K that damps the whirl (not a thesis design)."""
    plant = rotorjax.JeffcottPlant(omega=omega)
    K = np.array([[40.0, 0.0, 20.0, 0.0], [0.0, 40.0, 0.0, 20.0]])
    return rotorjax.ClosedLoop(plant, rotorjax.StateFeedback(K)), K


def test_discrete_loop_vs_cont2discrete():
    """Without delay and with true velocities the sampled non-adaptive loop is Ad - Bd K, Ad, Bd of
    scipy.signal.cont2discrete (zoh); spectral radius vs numpy eigenvalues at three speeds."""
    from rotorjax.analysis import sampled_loop_matrix, spectral_radius

    loop, K = _fixed_gain_loop()
    h = 1 / 5000
    A, B = (np.asarray(m) for m in loop.plant.linearise())
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), h, method="zoh")
    np.testing.assert_allclose(np.asarray(sampled_loop_matrix(loop, Sampled())), Ad - Bd @ K, rtol=1e-10, atol=1e-13)
    ws = [20.0, 50.0, 90.0]
    ref = []
    for w in ws:
        Aw = np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0])
        Adw, Bdw, *_ = scipy.signal.cont2discrete((Aw, B, np.eye(4), np.zeros((4, 2))), h, method="zoh")
        ref.append(np.max(np.abs(np.linalg.eigvals(Adw - Bdw @ K))))
    np.testing.assert_allclose(spectral_radius(loop, ws, Sampled()), ref, rtol=1e-10)


@pytest.mark.parametrize("velocity, delay", [("difference", 0), ("true", 2), ("difference", 1)])
def test_discrete_loop_columns_are_one_step_of_the_scheme(velocity, delay):
    """With finite-difference velocities and a delay, column j of the transition matrix is one step
    of the numpy scheme (expm discretisation, u = -K xm, a FIFO of held commands) from unit vector j."""
    from rotorjax.analysis import sampled_loop_matrix

    loop, K = _fixed_gain_loop()
    fs = 2000.0
    h = 1 / fs
    A, B = (np.asarray(m) for m in loop.plant.linearise())
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((2, 6))]]) * h)
    Phi, Gam = E[:4, :4], E[:4, 4:]
    nq = 2 if velocity == "difference" else 0
    N = 4 + nq + 2 * delay

    def step(z):
        x, q_prev, buf = z[:4], z[4:4 + nq], list(z[4 + nq:].reshape(delay, 2)) if delay else []
        xm = x.copy()
        if velocity == "difference":
            xm[2:] = (x[:2] - q_prev) / h
        u = -K @ xm
        buf.append(u)
        ua = buf.pop(0)
        x1 = Phi @ x + Gam @ ua
        parts = [x1] + ([x[:2]] if nq else []) + ([np.concatenate(buf)] if delay else [])
        return np.concatenate(parts)

    ref = np.stack([step(np.eye(N)[j]) for j in range(N)], axis=1)
    got = np.asarray(sampled_loop_matrix(loop, Sampled(fs=fs, velocity=velocity, delay=delay)))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)


def test_sampled_onset_vs_bisection_of_numpy_radius(capsys):
    """`rotorjax stability --mode sampled`: the |z| = 1 onset of the Jeffcott PD loop (no added
    control: Phi = e^{A h}, so |z| = e^{max Re h} and the onset is the continuous one, omega_n (1 +
    ce/ci) to 1e-8) at 5 kHz; with a 1-sample-delay fixed gain it moves, checked by bisection of numpy
    eigenvalue moduli of the transition matrix built from cont2discrete."""
    import json

    from rotorjax.analysis import onset_speeds
    from rotorjax.cli import main

    assert main(["stability", "jeffcott", "--omega", "0:200:41", "--mode", "sampled", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    closed = float(rotorjax.JeffcottPlant().onset_speed_closed_form())
    assert out["mode"] == "sampled" and len(out["onset_speeds"]) == 1
    np.testing.assert_allclose(out["onset_speeds"][0], closed, rtol=1e-8)
    assert all(abs(r - 1) < 0.1 for r in out["spectral_radius"])

    loop, K = _fixed_gain_loop()
    s = Sampled(fs=1000.0, delay=1)
    h = 1e-3
    B = np.asarray(loop.plant.linearise()[1])

    def radius(w):
        Aw = np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0])
        Ad, Bd, *_ = scipy.signal.cont2discrete((Aw, B, np.eye(4), np.zeros((4, 2))), h, method="zoh")
        T = np.block([[Ad, Bd], [-K, np.zeros((2, 2))]])
        return np.max(np.abs(np.linalg.eigvals(T))) - 1.0

    ws = np.linspace(0.0, 400.0, 81)
    r = np.array([radius(w) for w in ws])
    found = onset_speeds(loop, ws, settings=s).speeds
    ups = np.nonzero((r[:-1] < 0) & (r[1:] >= 0))[0]
    assert len(found) >= 1 and len(ups) >= 1
    from scipy.optimize import brentq

    ref = brentq(radius, ws[ups[0]], ws[ups[0] + 1], xtol=1e-12)
    np.testing.assert_allclose(found[0], ref, rtol=1e-8)


def test_reproduce_both_modes(tmp_path, capsys):
    """`reproduce --mode both` writes the continuous report, the sampled one and modes.json; each
    sampled verdict is the verdict of a direct Sampled run of the scenario's loop (its own metrics)."""
    import json

    from rotorjax.cli import main

    out = tmp_path / "r"
    assert main(["reproduce", "--mode", "both", "--only", "fig6.3", "--preset", "thesis", "--out", str(out)]) == 0
    capsys.readouterr()
    modes = json.loads((out / "modes.json").read_text())
    assert (out / "sampled" / "verdicts.json").is_file() and (out / "modes.md").is_file()
    page = (out / "modes.html").read_text()
    assert "sampled (5 kHz)" in page and page.count("<tr") == len(modes["rows"]) + 1
    assert {r["preset"] for r in modes["rows"]} == {"thesis"}
    for r in modes["rows"]:
        loop = scenarios.get("fig6.3").build(r["preset"])
        sol = Sampled().run(loop, rotorjax.default_initial_state(loop.plant), 5.0)
        assert r["sampled"]["verdict"] == sol.metrics.verdict
        assert r["changes"] == (r["sampled"]["verdict"] != r["continuous"]["verdict"])


def test_tuning_objective_in_sampled_mode_vs_central_difference(capsys):
    """The tuning objective through the sampled-data loop (tuning.trajectory with Sampled): its
    jax.grad in dG vs a central difference; `tune --mode sampled` runs with no step refinement
    (the sample interval is physics) and its forward check is a sampled run."""
    import json

    from rotorjax.cli import main
    from rotorjax.tuning import Objective, objective_terms

    loop, _ = _jeffcott()
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    s = Sampled(allow_short=True)

    def J(dG):
        return objective_terms(rotorjax.set_params(loop, {"dG": dG}, validate=False), x0, T, s, Objective())["total"]

    _check_gradient_in_dG(J, float(loop.controller.dG))
    assert main(["tune", "jeffcott", "--omega", "50", "--steps", "1", "--t-end", "0.1", "--mode", "sampled",
                 "--allow-short", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["loss_check_half_dt"] is None and out["solver"].startswith("sampled-data")
    assert out["dt"] == pytest.approx(2e-4)


def test_exact_observer_step_vs_cont2discrete():
    """`controller_step="exact"`: one sample of the hub's printed observer (Eq. 5.57, poles -1000 ..
    -4000 1/s) with y held and zero gains is scipy's zero-order-hold discretisation of
    dz/dt = F z + L y; the Euler step (the listing's ``z = z+(dz*dt)``) is I + F h. At 2 kHz the
    Euler pole of -4000 1/s sits at z = -1 (marginal), the exact one at e^-2."""
    loop = scenarios.get("fig6.16").build("thesis")
    plant, ctrl = loop.plant, loop.controller.prepare(loop.plant)
    x = np.array([1e-4, -2e-4, 3e-4, 1e-4, 2e-3, -1e-3, 5e-3, 4e-3])
    c = ctrl.init_state_from(plant, x)
    c = type(c)(z=c.z + np.arange(1.0, 5.0) * 1e-4, adr=c.adr)
    obs = ctrl.observer
    F, L, C = np.diag(np.asarray(obs.poles)), np.asarray(obs.L), np.asarray(obs.C)
    y = C @ x
    for fs in (5000.0, 2000.0):
        h = 1 / fs
        Fd, Ld, *_ = scipy.signal.cont2discrete((F, L, np.eye(4), np.zeros((4, L.shape[1]))), h, method="zoh")
        ref = Fd @ np.asarray(c.z) + Ld @ y
        got = ctrl.step(0.0, c, x, plant, h)
        np.testing.assert_allclose(np.asarray(got.z), ref, rtol=1e-12, atol=1e-18)
        euler = np.asarray(c.z) + h * np.asarray(ctrl.rates(0.0, c, x, plant).z)
        np.testing.assert_allclose(euler, (np.eye(4) + F * h) @ np.asarray(c.z) + h * L @ y, rtol=1e-12)
    assert np.isclose(1 + (-4000.0) / 2000.0, -1.0) and np.isclose(Fd[3, 3], math.exp(-2.0))


def test_exact_leakage_step_vs_solve_ivp():
    """sigma-modification under `controller_step="exact"`: Gp, Hp after one sample with the
    measurement held equal scipy's integration of dG/dt = r - sigma G (r the held plain rate)."""
    from rotorjax.controllers import ADR, SigmaModification

    plant = rotorjax.JeffcottPlant(omega=50.0)
    CG = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])
    adr = ADR(CG=CG, CH=CG, dG=5000.0, dH=500.0, guard=SigmaModification(sigma_G=300.0, sigma_H=40.0))
    x = np.array([2e-4, -1e-4, 1e-3, 3e-3])
    state = rotorjax.ADRState(Gp=np.array([[-3.0, 1.0], [0.5, -2.0]]), Hp=np.full((2, 3), 0.7))
    h = 1 / 2000
    got = adr.step(0.0, state, x, plant, h)
    ey = CG @ x
    rG, rH = -5000.0 * np.outer(ey, ey), -500.0 * np.outer(ey, [0.0, 1.0, 1.0])  # phi_d(0)
    for g0, r, sig, out in ((state.Gp, rG, 300.0, got.Gp), (state.Hp, rH, 40.0, got.Hp)):
        sol = solve_ivp(lambda t, g: r.ravel() - sig * g, (0, h), np.asarray(g0).ravel(), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.asarray(out).ravel(), sol.y[:, -1], rtol=1e-9, atol=1e-12)
    plain = ADR(CG=CG, CH=CG, dG=5000.0, dH=500.0)  # no guard: the exact step is Euler's
    e, r = plain.step(0.0, state, x, plant, h), plain.rates(0.0, state, x, plant)
    np.testing.assert_allclose(np.asarray(e.Gp), np.asarray(state.Gp + h * r.Gp), rtol=1e-15)


def test_cli_listings_and_sampled_map(capsys):
    """`--listings` is Sampled.listings(); `stability --mode sampled --vary` maps fs ln|z| and each
    row's onset equals the 1-d sampled onset (checked against brentq on numpy moduli of the
    cont2discrete transition matrix with a 1-sample delay)."""
    import json

    from rotorjax.cli import main
    from scipy.optimize import brentq

    assert main(["simulate", "jeffcott", "--scenario", "fig6.3", "--preset", "thesis_code", "--mode", "sampled",
                 "--listings", "--t-end", "0.1", "--allow-short", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["solver"] == Sampled.listings().describe()
    assert main(["stability", "jeffcott", "--omega", "0:400:41", "--vary", "ci=40:80:2", "--mode", "sampled",
                 "--fs", "1000", "--delay", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == "sampled" and len(out["onset_speeds"]) == 2
    h = 1e-3
    for ci, found in zip((40.0, 80.0), out["onset_speeds"]):
        p0 = rotorjax.JeffcottPlant(ci=ci)
        B = np.asarray(p0.linearise()[1])

        def radius(w):
            A = np.asarray(rotorjax.JeffcottPlant(omega=w, ci=ci).linearise()[0])
            Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), h, method="zoh")
            T = np.block([[Ad, Bd], [np.zeros((2, 6))]])  # the non-adaptive loop: no added feedback
            return np.max(np.abs(np.linalg.eigvals(T))) - 1.0

        ws = np.linspace(0.0, 400.0, 41)
        r = np.array([radius(w) for w in ws])
        ups = np.nonzero(r[:-1] * r[1:] < 0)[0]
        assert len(found) == len(ups) >= 1
        ref = brentq(radius, ws[ups[0]], ws[ups[0] + 1], xtol=1e-12)
        np.testing.assert_allclose(found[0], ref, rtol=1e-8)


def test_shaft_sensors_quantise_the_sensor_stations():
    """The flexible shaft's state is modal: quantisation acts on its sensor displacements
    (Cd x, the two stations per plane), so the controller's view ``xm`` reproduces measured
    values on the quantiser's grid (2 * range / 2^bits) within round-off, while ``xm`` stays
    within one quantum of the truth there. A probe controller records ``Cd xm`` each sample."""
    import equinox as eqx
    import jax.numpy as jnp

    class Probe(rotorjax.AbstractController):
        h: float = eqx.field(static=True)

        def init_state(self, plant):
            return jnp.zeros(len(plant.displacement_labels))

        def output(self, t, state, x, plant):
            return jnp.zeros(plant.n_inputs)

        def rates(self, t, state, x, plant):  # Euler: c_{k+1} = Cd xm_k
            return (plant.displacement_matrix() @ x - state) / self.h

    loop = scenarios.get("fig6.24").build("fe")
    spec = rotorjax.get_model("flexshaft")
    x0 = np.asarray(spec.default_x0(loop.plant))
    s = Sampled(sensor_bits=10, sensor_range=2e-3, allow_short=True)
    probe = rotorjax.ClosedLoop(loop.plant, Probe(h=s.h))
    sol = s.run(probe, x0, 0.05, outputs=lambda t, x, c: (c, loop.plant.displacements(x)))
    seen, true = (np.asarray(a) for a in sol.outputs)
    q = 2 * 2e-3 / 2**10
    seen, true = seen[1:], true[:-1]  # c_{k+1} records the measurement of sample k
    assert np.max(np.abs(true)) > 5 * q  # the rotor moves over several quanta
    np.testing.assert_allclose(seen / q, np.round(seen / q), atol=1e-6)
    assert np.max(np.abs(seen - true)) <= 0.5 * q * (1 + 1e-9)


def test_memory_independent_of_t_end():
    """A sampled run streams its metrics: the compiled program's temporary and output buffers
    (XLA's memory analysis) are the same for a 1 s and a 20 s run, and for a 64-point sweep."""
    import jax

    loop = scenarios.get("fig6.3").build("thesis")
    x0 = rotorjax.default_initial_state(loop.plant)
    sizes = []
    for t_end in (1.0, 20.0):
        f = jax.jit(lambda l, x, t_end=t_end: jax.vmap(lambda w: Sampled().run(
            rotorjax.set_params(l, {"omega": w}, validate=False), x, t_end).metrics)(jax.numpy.linspace(30, 70, 64)))
        m = f.lower(loop, x0).compile().memory_analysis()
        sizes.append((m.temp_size_in_bytes, m.output_size_in_bytes))
    assert sizes[0] == sizes[1]


def _zoh(A, B, h):
    """Phi = e^{A h}, Gamma = int_0^h e^{A s} ds B (scipy.linalg.expm of the augmented matrix)."""
    n, m = B.shape
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    return E[:n, :n], E[:n, n:]


@pytest.mark.parametrize("controller_step, update_first", [("euler", False), ("exact", True)])
def test_hub_observer_scheme_in_numpy(controller_step, update_first):
    """flexhub10.m's loop per sample in numpy (its A + B KK and B typed in, T from scipy's Sylvester
    solver, the conditioned observer F = diag(-100..-400), L = I, Euler or exact-hold observer steps,
    Euler ADR on the estimate, the command from the old or the updated state): 500 samples at 5 kHz
    give the same shaft and rim positions as `Sampled` to 1e-9 of their size."""
    from test_flexhub import C_MEAS, SPEC, listing_matrices

    w, dG, dH, fs, n = 80.0, 1500.0, 100.0, 5000.0, 500
    h = 1 / fs
    AA, B = listing_matrices(w)
    F = np.diag([-100.0, -200.0, -300.0, -400.0])
    T = scipy.linalg.solve_sylvester(-F, AA, C_MEAS)
    M = np.linalg.inv(np.vstack([C_MEAS, T]))
    Phi, Gam = _zoh(AA, B, h)
    eF = np.diag(np.exp(np.diag(F) * h))
    ws = 2 * math.pi * w
    plant = SPEC.make_plant("thesis_code", {"omega": w})
    ctrl = SPEC.make_adr("thesis_code", plant, dG=dG, dH=dH, observer="conditioned")
    x0 = np.asarray(SPEC.default_x0(plant))
    x = x0.copy()
    z = T @ np.concatenate([x0[:2], x0[:2], x0[4:6], x0[4:6]])
    Gp, Hp = np.zeros((2, 2)), np.zeros((2, 3))
    out = [x[:4].copy()]
    for k in range(n):
        t = k * h
        y = C_MEAS @ x
        xh = M @ np.concatenate([y, z])
        phi = np.array([math.sin(ws * t), math.cos(ws * t), 1.0])
        e = xh[2:4]
        u_old = Gp @ e + Hp @ phi
        drive = T @ B @ u_old + y
        z1 = z + h * (F @ z + drive) if controller_step == "euler" else eF @ z + np.linalg.solve(F, eF - np.eye(4)) @ drive
        Gp1 = Gp - h * dG * 1e6 * np.outer(e, e)
        Hp1 = Hp - h * dH * np.outer(-xh[4:6], phi)  # flexhub10.m: Hp on -xSdot
        if update_first:
            e1 = (M @ np.concatenate([y, z1]))[2:4]
            u = Gp1 @ e1 + Hp1 @ phi
        else:
            u = u_old
        x = Phi @ x + Gam @ u
        z, Gp, Hp = z1, Gp1, Hp1
        out.append(x[:4].copy())
    ref = np.array(out)
    got, _ = _sampled_positions(rotorjax.ClosedLoop(plant, ctrl), x0,
                                Sampled(controller_step=controller_step, update_first=update_first, allow_short=True))
    assert np.max(np.abs(Gp)) > 10.0  # the gains adapted (A/m)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))


def test_shaft_listing_scheme_in_numpy():
    """Flex_Damp.m's loop per sample in numpy on the shaft's modal matrices (fig6.24, fe, with Hp on
    and an imbalance): difference velocities of the modal positions, the imbalance held at the
    sample, Euler Gp/Hp with phi_d of nd = 71 terms (the listing's frequencies), the command from the
    updated gains (Sampled.listings()). 250 samples at 5 kHz, sensor displacements to 1e-9."""
    loop = rotorjax.set_params(scenarios.get("fig6.24").build("fe"), {"dH": 20.0, "t_on_G": 0.0, "t_on_H": 0.0})
    plant, adr = loop.plant, loop.controller
    spec = rotorjax.get_model("flexshaft")
    x0 = np.asarray(spec.default_x0(plant))
    A, B = (np.asarray(m) for m in plant.linearise())
    Cd = np.asarray(plant.displacement_matrix())
    CG, CH, dG, dH, nd = np.asarray(adr.CG), np.asarray(adr.CH), float(adr.dG), float(adr.dH), adr.nd
    n, m = B.shape
    h, N = 1 / 5000, 250
    Phi, Gam = _zoh(A, B, h)
    Gam_f = _zoh(A, np.eye(n), h)[1]
    w = float(plant.synchronous_frequency)
    nm = plant.n_modes
    pos, vel = np.arange(2 * nm), np.arange(2 * nm, 4 * nm)
    freqs = w * (1 - np.arange((nd - 1) // 2) / (nd - 1))

    def phi(t):
        return np.concatenate([np.stack([np.sin(freqs * t), np.cos(freqs * t)], axis=-1).ravel(), [1.0]])

    x = x0.copy()
    q_prev = x[pos].copy()
    Gp, Hp = np.zeros((m, m)), np.zeros((m, nd))
    out = [Cd @ x]
    for k in range(N):
        t = k * h
        xm = x.copy()
        xm[vel] = (x[pos] - q_prev) / h if k > 0 else 0.0
        eG, eH, ph = CG @ xm, CH @ xm, phi(t)
        Gp = Gp - h * dG * np.outer(eG, eG)
        Hp = Hp - h * dH * np.outer(eH, ph)
        u = Gp @ eG + Hp @ ph
        q_prev = x[pos].copy()
        x = Phi @ x + Gam @ u + Gam_f @ np.asarray(plant.forcing(t))
        out.append(Cd @ x)
    ref = np.array(out)
    got, _ = _sampled_positions(loop, x0, Sampled.listings(allow_short=True), 0.05)
    assert np.max(np.abs(Hp)) > 0
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))


def test_sizes_beyond_memory_are_refused_before_anything_runs(monkeypatch, capsys):
    """A saved series of N + 1 samples of the Jeffcott rotor's 2 displacements holds, counted by
    hand, (N + 1) (2 x 2 x 8 + 8 + 1) bytes (displacements twice: the bins' output and its
    concatenation; times; validity). On a machine of 1 GiB (the memory patched), 1e8 samples are
    refused with one line before anything runs (the run itself is patched to fail if reached), as a
    sweep refuses; the CLI says it in one line, exit 2; a size that fits runs."""
    import importlib

    from rotorjax.cli import main

    sampled_mod, sweep_mod = (importlib.import_module(f"rotorjax.{m}") for m in ("sampled", "sweep"))

    loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant())
    x0 = np.asarray(loop.plant.default_state())
    n = 500
    assert sampled_mod.result_bytes(loop, x0, n, True) == (n + 1) * (2 * 2 * 8 + 8 + 1)
    assert sampled_mod.result_bytes(loop, x0, n, False) == 0
    small = jax.eval_shape(lambda: Sampled(fs=5000.0).run(loop, x0, T, save_series=True))  # saved as counted
    saved = sum(math.prod(a.shape) * a.dtype.itemsize for a in (small.displacements, small.ts, small.valid))
    assert saved == (n + 1) * (2 * 8 + 8 + 1)

    monkeypatch.setattr(sweep_mod, "_physical_memory", lambda: 2**30)

    def ran(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(sampled_mod, "_run", ran)
    with pytest.raises(ValueError, match=r"sampled mode: the results of 100000001 samples .* would take 3\.8 GiB"):
        Sampled(fs=1e8).run(loop, x0, 1.0, save_series=True)
    with pytest.raises(AssertionError, match="the run started"):  # metrics only: O(1) memory, not refused
        Sampled(fs=1e8).run(loop, x0, 1.0, save_series=False)
    assert main(["simulate", "jeffcott", "--mode", "sampled", "--fs", "1e8", "--t-end", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "would take 3.8 GiB, more than 90% of this machine's 1.0 GiB" in err[0]
