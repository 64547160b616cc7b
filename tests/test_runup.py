"""Speed run-up (rotorjax.RunUp): against a scipy reference of the same ODE written here in numpy
with the rotor angle as an extra state, the constant-speed limit, quadrature of the profiles'
angles, and a central finite difference of a gradient."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import rotorjax as rj
from rotorjax import scenarios
from rotorjax.cli import main as cli

# ---- the reference: Jeffcott rotor (Eq. 5.3-5.11) + ADR (Eq. 4.17/4.18), numpy -----------------


def ramp_speed(t, w0, w1, ts, T):
    """Speed and acceleration of the linear ramp, written from its definition."""
    if t < ts:
        return w0, 0.0
    if t < ts + T:
        return w0 + (w1 - w0) * (t - ts) / T, (w1 - w0) / T
    return w1, 0.0


def reference(p, ramp, dG, dH, x0, ts_out, tangential=True):
    """scipy solve_ivp of the Jeffcott rotor + ADR (CG = CH = [I I], phi_d = [sin, cos, 1] of the
    angle) with the angle theta' = Omega(t) as a state; displacements (N, 2) at ts_out."""
    m, ci, Kx, Ki, Kp, Kd, u, ph = (float(getattr(p, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "u", "phase"))
    ecc = u / m  # eccentricity of the imbalance u (kg m), m

    def f(t, y):
        px, py, vx, vy = y[:4]
        Gp, Hp, th = y[4:8].reshape(2, 2), y[8:14].reshape(2, 3), y[14]
        W, a = ramp_speed(t, *ramp)
        a = a if tangential else 0.0
        e = np.array([px + vx, py + vy])
        phi = np.array([math.sin(th), math.cos(th), 1.0])
        uc = Gp @ e + Hp @ phi
        fx = Kx * px + Ki * (Kp * px + Kd * vx)
        fy = Kx * py + Ki * (Kp * py + Kd * vy)
        ax = (fx - ci * vx - W * ci * py) / m + uc[0] + ecc * (W**2 * math.cos(th + ph) + a * math.sin(th + ph))
        ay = (fy - ci * vy + W * ci * px) / m + uc[1] + ecc * (W**2 * math.sin(th + ph) - a * math.cos(th + ph))
        dGp = -dG * np.outer(e, e)
        dHp = -dH * np.outer(e, phi)
        return np.concatenate([[vx, vy, ax, ay], dGp.ravel(), dHp.ravel(), [W]])

    y0 = np.concatenate([x0, np.zeros(11)])
    knots = [ramp[2], ramp[2] + ramp[3]]  # integrate piecewise: the acceleration jumps there
    pieces, t0, y = [], 0.0, y0
    for t1 in [k for k in knots if 0.0 < k < ts_out[-1]] + [ts_out[-1]]:
        sel = ts_out[(ts_out >= t0) & (ts_out <= t1)]
        sol = solve_ivp(f, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-15, t_eval=sel, dense_output=True)
        pieces.append((sel, sol.y[:2].T))
        t0, y = t1, sol.sol(t1)
    d = np.zeros((ts_out.size, 2))
    for sel, vals in pieces:
        d[np.searchsorted(ts_out, sel)] = vals
    return d


def jeffcott_loop(ramp, u=2e-3, dG=5000.0, dH=500.0, phase=0.3):
    s = scenarios.get("fig6.4")
    base = s.build(None, {"u": u, "phase": phase}, controller="adr", dG=dG, dH=dH, t_on_G=0.0, t_on_H=0.0)
    return rj.ClosedLoop(rj.RunUp(base.plant, rj.SpeedRamp(*ramp)), base.controller)


X0 = np.array([1e-4, -5e-5, 0.0, 0.0])
# the Jeffcott rotor's critical speed sqrt(-(Kx + Ki Kp) / m): the ramps below cross it
OMEGA_N = math.sqrt(-(rj.JeffcottPlant().Kx + rj.JeffcottPlant().Ki * -1000.0) / 10.0)


def test_ramp_crosses_the_critical_speed():
    assert 10.0 < OMEGA_N < 40.0


def test_runup_vs_scipy_reference_diffrax():
    """10 -> 40 rad/s in 0.4 s from t = 0.3 s (75 rad/s^2), ADR on: diffrax (the default)
    against solve_ivp; the reference without the tangential imbalance term differs by far more
    than the tolerance, so the term is tested too."""
    ramp = (10.0, 40.0, 0.3, 0.4)
    loop = jeffcott_loop(ramp)
    r = rj.simulate(loop, jnp.asarray(X0), 1.5, rj.SolverSettings(allow_short=True))
    ts = np.asarray(r.ts)
    p = loop.plant.plant
    ref = reference(p, ramp, 5000.0, 500.0, X0, ts)
    without = reference(p, ramp, 5000.0, 500.0, X0, ts, tangential=False)
    d = np.asarray(r.displacements)
    peak = np.abs(ref).max()
    err = np.abs(d - ref).max() / peak
    assert err < 1e-6, err
    assert np.abs(without - ref).max() / peak > 1e-2


@pytest.mark.slow
def test_angular_acceleration_term_vs_scipy_etdrk4():
    """A fast ramp (10 -> 40 rad/s in 0.2 s, 150 rad/s^2 ~ 0.27 omega_n^2) with the imbalance
    alone (ADR off): ETDRK4 with a small step against the reference; the reference without the
    tangential term is far off, so the term is tested."""
    ramp = (10.0, 40.0, 0.1, 0.2)
    loop = jeffcott_loop(ramp, u=2e-3, dG=0.0, dH=0.0)
    r = rj.simulate(loop, jnp.zeros(4), 1.0, rj.ETDRK4(dt=1e-4))
    ts = np.asarray(r.ts)
    d = np.asarray(r.displacements)
    ref = reference(loop.plant.plant, ramp, 0.0, 0.0, np.zeros(4), ts)
    without = reference(loop.plant.plant, ramp, 0.0, 0.0, np.zeros(4), ts, tangential=False)
    peak = np.abs(ref).max()
    err = np.abs(d - ref).max() / peak
    assert err < 1e-8, err
    assert np.abs(without - ref).max() / peak > 1e-2  # the term matters here


@pytest.mark.slow
def test_runup_with_adr_vs_scipy_etdrk4_fast_ramp():
    ramp = (10.0, 40.0, 0.2, 0.5)
    loop = jeffcott_loop(ramp)
    r = rj.simulate(loop, jnp.asarray(X0), 2.0, rj.ETDRK4(dt=1e-4))
    ts = np.asarray(r.ts)
    ref = reference(loop.plant.plant, ramp, 5000.0, 500.0, X0, ts)
    err = np.abs(np.asarray(r.displacements) - ref).max() / np.abs(ref).max()
    assert err < 1e-8, err


@pytest.mark.slow
def test_constant_speed_limit():
    """omega_start = omega_end: the run-up is the plain plant's run (same integrator)."""
    s = scenarios.get("fig6.4")
    plain = s.build(None, {"omega": 30.0, "u": 1e-3, "phase": 0.4}, controller="adr", dG=5000.0, dH=500.0,
                    t_on_G=0.0, t_on_H=0.5)
    ru = rj.ClosedLoop(rj.RunUp(plain.plant, rj.SpeedRamp(30.0, 30.0, 0.2, 1.0)), plain.controller)
    for settings in (rj.ETDRK4(dt=5e-4), rj.SolverSettings()):
        a = rj.simulate(plain, None, 1.5, settings)
        b = rj.simulate(ru, None, 1.5, settings)
        da, db = np.asarray(a.displacements), np.asarray(b.displacements)
        assert np.abs(da - db).max() <= 1e-10 * np.abs(da).max()


# ---- profiles ----------------------------------------------------------------------------------


def test_speed_ramp_angle_vs_quad():
    p = rj.SpeedRamp(12.0, 37.0, 0.4, 1.3)
    for t in (0.0, 0.2, 0.4, 0.9, 1.7, 2.5):
        want = quad(lambda s: ramp_speed(s, 12.0, 37.0, 0.4, 1.3)[0], 0.0, t, points=[0.4, 1.7], limit=200)[0]
        assert abs(float(p.angle(t)) - want) < 1e-12 * max(1.0, want)
        assert float(p.speed(t)) == pytest.approx(ramp_speed(t, 12.0, 37.0, 0.4, 1.3)[0], rel=1e-14)
    assert float(p.acceleration(1.0)) == pytest.approx(25.0 / 1.3, rel=1e-14)
    assert float(p.acceleration(0.1)) == 0.0 and float(p.acceleration(2.0)) == 0.0


def test_speed_table_angle_vs_quad():
    times = np.array([0.3, 0.8, 1.1, 2.0, 2.6])
    speeds = np.array([5.0, 20.0, 20.0, 45.0, 30.0])
    p = rj.SpeedTable(times, speeds)
    angle = jax.jit(lambda t: p.angle(t))
    for t in (0.0, 0.1, 0.3, 0.55, 1.0, 1.5, 2.6, 3.4):
        want = quad(lambda s: np.interp(s, times, speeds), 0.0, t, points=list(times), limit=200)[0]
        assert abs(float(angle(t)) - want) < 1e-12 * max(1.0, want)
        assert float(p.speed(t)) == pytest.approx(np.interp(t, times, speeds), rel=1e-14)
    h = 1e-6
    for t in (0.5, 1.5, 2.3):  # acceleration = derivative of the speed inside a segment
        assert float(p.acceleration(t)) == pytest.approx((np.interp(t + h, times, speeds)
                                                          - np.interp(t - h, times, speeds)) / (2 * h), rel=1e-6)
    assert float(p.acceleration(0.1)) == 0.0 and float(p.acceleration(3.0)) == 0.0


@pytest.mark.slow
def test_speed_table_in_a_run_equals_the_same_ramp():
    """A table through the ramp's corners is the ramp (ETDRK4; also checks the loop accepts it)."""
    base = jeffcott_loop((10.0, 40.0, 0.2, 0.5), dG=0.0, dH=0.0)
    table = rj.ClosedLoop(rj.RunUp(base.plant.plant, rj.SpeedTable([0.2, 0.7], [10.0, 40.0])), base.controller)
    a = rj.simulate(base, jnp.zeros(4), 1.0, rj.ETDRK4(dt=5e-4))
    b = rj.simulate(table, jnp.zeros(4), 1.0, rj.ETDRK4(dt=5e-4))
    da, db = np.asarray(a.displacements), np.asarray(b.displacements)
    assert np.abs(da - db).max() <= 1e-9 * np.abs(da).max()


# ---- imbalance model of each plant ---------------------------------------------------------------


def _plants():
    yield rj.JeffcottPlant(u=3e-3, phase=0.7, omega=37.0)
    yield rj.JeffcottPlant(u=3e-3, phase=0.7, omega=37.0, internal_damping="hysteretic", eta=0.05)
    yield rj.FlexHubPlant(u=2e-5, u_scale=2.0, phase=-0.4, omega=61.0)
    yield rj.get_model("flexshaft").make_plant(None, {"u": 1e-5, "phase": 0.2, "omega": 120.0,
                                                      "imbalance_sense": -1.0})


def test_imbalance_forcing_at_constant_speed_is_forcing():
    for p in _plants():
        w = float(p.synchronous_frequency)
        for t in (0.0, 0.013, 0.71):
            a = np.asarray(p.forcing(t))
            b = np.asarray(p.imbalance_forcing(w * t, p.omega, 0.0))
            assert np.abs(a - b).max() <= 1e-13 * np.abs(a).max()


def test_tangential_term_is_the_eccentric_mass_acceleration():
    """The Jeffcott forcing under a ramp = - (acceleration of the eccentric point) per unit
    eccentricity, by a central difference of its position at the profile's angle."""
    prof = rj.SpeedRamp(10.0, 40.0, 0.0, 0.3)
    p = rj.RunUp(rj.JeffcottPlant(u=1e-2, phase=0.5), prof)
    h = 1e-4
    for t in (0.05, 0.17):
        pos = [1e-3 * np.array([math.cos(float(prof.angle(s)) + 0.5), math.sin(float(prof.angle(s)) + 0.5)])
               for s in (t - h, t, t + h)]
        acc = (pos[2] - 2 * pos[1] + pos[0]) / h**2  # u = 1e-2 kg m on 10 kg: 1e-3 m
        f = np.asarray(p.forcing(t))[2:4]
        np.testing.assert_allclose(f, -acc, rtol=1e-6)


# ---- gradients, sweep ------------------------------------------------------------------------------


@pytest.mark.slow
def test_gradients_vs_central_difference():
    """Reverse mode through the diffrax run against central differences (tight tolerances, so the
    differences are not step-size noise): the peak of the sampled displacements in ramp_time (the
    peak comes before the ramp's end), and the peak and the mean square in omega_end. (The mean
    square in ramp_time is not checked: the tangential term jumps at the ramp's end, and the
    derivative of moving that jump is missed by differentiating the integrand; docs/runup.md.)"""
    loop = jeffcott_loop((10.0, 40.0, 0.1, 1.0), dG=0.0, dH=0.0, u=1e-3)
    settings = rj.SolverSettings(rtol=1e-11, atol=1e-15)

    def terms(p):
        r = rj.simulate(rj.set_params(loop, {"ramp_time": p[0], "omega_end": p[1]}), jnp.zeros(4), 1.5, settings)
        d = r.displacements
        return jnp.stack([jnp.max(jnp.abs(d)) / 1e-4, jnp.mean(jnp.sum(d**2, axis=1)) / 1e-8])

    f = jax.jit(terms)
    p0 = jnp.array([1.0, 40.0])
    g = np.asarray(jax.jit(jax.jacrev(terms))(p0))
    h = jnp.array([1e-4, 1e-3])
    fd = np.stack([(f(p0.at[i].add(h[i])) - f(p0.at[i].add(-h[i]))) / (2 * h[i]) for i in range(2)], axis=1)
    assert np.all(np.isfinite(g)) and np.all(np.abs(g) > 1e-3)
    np.testing.assert_allclose(g[0, 0], fd[0, 0], rtol=1e-4)  # peak in ramp_time
    np.testing.assert_allclose(g[:, 1], fd[:, 1], rtol=1e-4)  # peak and mean square in omega_end


@pytest.mark.slow
def test_sweep_over_ramp_time_equals_single_runs():
    loop = jeffcott_loop((10.0, 40.0, 0.1, 1.0))
    settings = rj.ETDRK4(dt=1e-3)
    Ts = jnp.array([0.5, 2.0])
    res = rj.sweep(loop, {"ramp_time": Ts}, jnp.zeros(4), 1.0, settings)
    for i, T in enumerate(Ts):
        one = rj.simulate(rj.set_params(loop, {"ramp_time": T}), jnp.zeros(4), 1.0, settings)
        assert float(res.metrics.max_displacement[i]) == pytest.approx(float(one.metrics.max_displacement),
                                                                      rel=1e-12)


# ---- refusals ------------------------------------------------------------------------------------


def test_bad_input():
    with pytest.raises(ValueError, match="ramp_time"):
        rj.SpeedRamp(ramp_time=-1.0)
    with pytest.raises(ValueError, match="omega_end"):
        rj.SpeedRamp(omega_end=float("nan"))
    with pytest.raises(ValueError, match="increasing"):
        rj.SpeedTable([0.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="freq_factor"):
        rj.RunUp(rj.get_model("jeffcott").make_plant("thesis_code", {}))
    with pytest.raises(ValueError, match="time-periodic"):
        rj.RunUp(rj.FlexHubPlant(form="anisotropic", dkH=100.0))
    loop = jeffcott_loop((10.0, 40.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="omega"):
        rj.set_params(loop, {"omega": 20.0})
    with pytest.raises(ValueError, match="ramp_time"):
        rj.set_params(loop, {"ramp_time": 0.0})
    with pytest.raises(ValueError, match="unknown parameter"):
        rj.set_params(loop, {"ramp_rate": 1.0})
    with pytest.raises(ValueError, match="run-up"):
        rj.eigenvalues(loop, [10.0, 20.0])
    with pytest.raises(ValueError, match="linear plant"):
        rj.simulate(loop, None, 1.0, rj.Sampled())


def test_harmonic_observer_is_refused():
    s = scenarios.get("fig6.10")
    base = s.build(None, {}, controller="adr", dG=s.dG, dH=s.dH, t_on_G=0.0, t_on_H=0.0)
    ctrl = base.controller
    assert isinstance(ctrl, rj.ObservedADR)  # the hub's observer-based ADR (flexhub10.m)
    import dataclasses

    harmonic = dataclasses.replace(ctrl, harmonic=True)
    with pytest.raises(ValueError, match="harmonic"):
        harmonic.model(rj.RunUp(base.plant, rj.SpeedRamp(40.0, 80.0, 0.0, 1.0)))


def test_cli_bad_runup_exits_2(capsys):
    assert cli(["simulate", "jeffcott", "--runup", "10:40:-1"]) == 2
    assert "ramp_time" in capsys.readouterr().err
    assert cli(["simulate", "jeffcott", "--runup", "10:40"]) == 2
    assert cli(["simulate", "jeffcott", "--preset", "thesis_code", "--runup", "10:40:2"]) == 2
    assert "freq_factor" in capsys.readouterr().err
    assert cli(["simulate", "jeffcott", "--runup", "10:40:2", "--omega", "30"]) == 2


@pytest.mark.slow
def test_cli_runup_simulate_and_sweep(capsys):
    """The options build the same loop as the library: the CLI's peaks equal rotorjax's."""
    import json

    args = ["--runup", "10:40:0.5:0.1", "--imbalance", "1e-3", "--x0", "0,0", "--t-end", "1.5", "--json"]
    assert cli(["simulate", "jeffcott", *args]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["parameters"]["ramp_time"] == 0.5 and "omega" not in out["parameters"]
    loop = jeffcott_loop((10.0, 40.0, 0.1, 0.5), u=1e-3, dG=0.0, dH=0.0, phase=0.0)
    one = rj.simulate(loop, jnp.zeros(4), 1.5)
    assert out["max_displacement"] == pytest.approx(float(one.metrics.max_displacement), rel=1e-6)
    assert cli(["sweep", "jeffcott", *args, "--ramp-time", "0.5,1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["grid"]["ramp_time"] == [0.5, 1.0]
    res = rj.sweep(loop, {"ramp_time": jnp.array([0.5, 1.0])}, jnp.zeros(4), 1.5, rj.ETDRK4(dt=5e-4))
    np.testing.assert_allclose(np.ravel(out["max_displacement"]), np.asarray(res.metrics.max_displacement),
                               rtol=1e-9)
