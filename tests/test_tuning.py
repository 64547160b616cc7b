"""Gradient-based tuning of ADR weights and observer poles.

References: central differences of the loss (jax.grad through ETDRK4); scipy solve_ivp (DOP853,
rtol 1e-10) of the Jeffcott loop with ADR written out in numpy (Eq. 5.3-5.19), with the objective's
terms, the metrics and the control current (Eq. 5.11: i = m u / Ki) computed from that trajectory
in numpy; the gradient through diffrax (an independent discretisation). The optimiser's bookkeeping
(histories, continuation, grid start) is checked as invariants.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rotorjax
from rotorjax import scenarios
from rotorjax.tuning import D_REF, Objective, _loss, set_tunable, terms_from_series, tune

T = 1.0
C_JEFF = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


def _loop():
    return scenarios.get("fig6.4").build("thesis_code", t_on_H=0.0)


def jeffcott_adr(p, dG, dH, t_on_H, t_end, events=None):
    """scipy solve_ivp (DOP853, rtol 1e-10) of Eq. 5.3-5.19 in numpy from jeff_fixed.m's (0.5, -1.2) mm,
    sampled at 2 kHz: ``(ts, displacements (N, 2), control currents (N, 2) A, solution)``. Imbalance
    w^2 u / m (cos, sin)(ws t) (u in kg m) and phi_d = (sin, cos, 1)(ws t) at ws = freq_factor Omega; u_ADR = Gp eyG
    + Hp phi_d (m/s^2), the coil current m u_ADR / Ki (Eq. 5.11)."""
    m, ci, Kx, Ki, Kp, Kd, w = (float(getattr(p, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega"))
    ws, u = float(p.freq_factor) * w, float(p.u) / m  # acceleration w^2 u / m, u in kg m
    k, c, g = (Kx + Ki * Kp) / m, (Ki * Kd - ci) / m, w * ci / m
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -g, c, 0], [g, k, 0, c]])

    def command(t, s):
        phi = np.array([math.sin(ws * t), math.cos(ws * t), 1.0])
        return s[4:8].reshape(2, 2) @ (C_JEFF @ s[:4]) + s[8:14].reshape(2, 3) @ phi, phi

    def rhs(t, s):
        ua, phi = command(t, s)
        ey = C_JEFF @ s[:4]
        dq = A @ s[:4]
        dq[2:] += ua + w**2 * u * np.array([math.cos(ws * t), math.sin(ws * t)])
        return np.concatenate([dq, (-np.outer(ey, ey) * dG).ravel(), (-np.outer(ey, phi) * dH * (t >= t_on_H)).ravel()])

    ts = np.arange(int(round(t_end / 5e-4)) + 1) * 5e-4
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    sol = solve_ivp(rhs, (0, t_end), np.concatenate([x0, np.zeros(10)]), method="DOP853", rtol=1e-10, atol=1e-13,
                    t_eval=ts, max_step=2e-3, events=events)
    assert sol.success
    ts = sol.t
    cur = np.array([command(t, y)[0] for t, y in zip(ts, sol.y.T)]) * m / Ki
    return ts, sol.y[:2].T, cur, sol


def numpy_terms(disp, cur, objective, bias=1.0):
    """The objective's terms (rotorjax.tuning) in numpy for a run that did not touch down:
    mean |d|^2 / D_REF^2, mean |i|^2 (per 1 A^2), mean squared excess of |i| over the bound."""
    bound = bias if objective.current_max is None else objective.current_max
    d2 = np.mean(np.sum(disp**2, -1)) / 1e-3**2
    effort = np.mean(np.sum(cur**2, -1))
    penalty = np.mean(np.sum(np.maximum(np.abs(cur) - bound, 0.0) ** 2, -1))
    return {"displacement": d2, "effort": effort, "penalty": penalty,
            "total": d2 + objective.effort_weight * effort + objective.current_penalty * penalty}


def test_gradient_vs_central_difference():
    """Jeffcott, dG and dH, effort and penalty on (the bound 0.3 A is active). Reference: central
    differences of the loss."""
    loop = _loop()
    x0 = rotorjax.default_initial_state(loop.plant)
    obj = Objective(effort_weight=0.1, current_max=0.3, current_penalty=10.0)
    layout = (("dG", 0, 1), ("dH", 1, 1))
    loss = lambda th: _loss(th, [loop], layout, x0, T, rotorjax.ETDRK4(), obj)  # noqa: E731
    theta = jnp.log(jnp.asarray([5000.0, 500.0]))
    _fd_check(loss, theta, h=1e-4)
    terms = jax.jit(lambda th: rotorjax.tuning._mean_terms(th, [loop], layout, x0, T, rotorjax.ETDRK4(), obj))(theta)
    assert float(terms["penalty"]) > 0 and float(terms["effort"]) > 0


def test_tune_lowers_the_loss_checked_by_scipy():
    """Reference: numpy_terms of jeffcott_adr (scipy) at the initial and the tuned gains: the loss
    before and after tuning and its terms, to 1e-4."""
    loop = _loop()
    res = tune([loop], ("dG", "dH"), t_end=T, steps=6, learning_rate=0.3)
    assert res.loss_tuned < res.loss_initial
    assert res.terms_initial["penalty"] > 0  # the thesis' Hp needs more than the 1 A bias current
    p = loop.plant
    before = numpy_terms(*jeffcott_adr(p, res.initial["dG"], res.initial["dH"], 0.0, T)[1:3], res.objective)
    after = numpy_terms(*jeffcott_adr(p, res.tuned["dG"], res.tuned["dH"], 0.0, T)[1:3], res.objective)
    np.testing.assert_allclose(before["total"], res.loss_initial, rtol=1e-4)
    np.testing.assert_allclose(after["total"], res.loss_tuned, rtol=1e-4)
    assert after["total"] < before["total"]
    for key in ("displacement", "effort", "penalty"):
        np.testing.assert_allclose(before[key], res.terms_initial[key], rtol=1e-4, err_msg=key)


def _fd_check(loss, theta, h=1e-5, rtol=1e-4):
    g = jax.jit(jax.grad(loss))(theta)
    f = jax.jit(loss)
    for i in range(theta.shape[0]):
        e = jnp.zeros_like(theta).at[i].set(h)
        fd = (f(theta + e) - f(theta - e)) / (2 * h)
        np.testing.assert_allclose(g[i], fd, rtol=rtol, err_msg=f"parameter {i}")
    return g


def test_gradient_hub_observer_poles_vs_central_difference():
    """Hub (6.16 settings, Hp from 0): dG, dH and all four observer poles, effort and bound on.
    Reference: central differences of the loss."""
    loop = scenarios.get("fig6.16").build("thesis_code_conditioned", t_on_H=0.0)
    x0 = rotorjax.get_model("flexhub").default_x0(loop.plant)
    obj = Objective(effort_weight=0.1, current_max=0.05, current_penalty=10.0)
    layout = (("dG", 0, 1), ("dH", 1, 1), ("observer_poles", 2, 4))
    settings = rotorjax.ETDRK4(stop_at_clearance=False)
    theta = jnp.log(jnp.asarray([1.5e8, 100.0, 100.0, 200.0, 300.0, 400.0]))
    loss = lambda th: _loss(th, [loop], layout, x0, 0.05, settings, obj)  # noqa: E731
    g = _fd_check(loss, theta)
    assert np.all(np.abs(np.asarray(g)) > 0)


def test_tune_bad_input():
    """Input validation (no numerical reference)."""
    loop = _loop()
    with pytest.raises(ValueError, match="unknown parameter"):
        tune([loop], ("nope",), steps=1)
    with pytest.raises(ValueError, match="unknown parameter 'observer_poles'"):
        tune([loop], ("observer_poles",), steps=1)  # the Jeffcott ADR has no observer
    with pytest.raises(ValueError, match="must start positive"):
        tune([rotorjax.set_params(loop, {"dG": 0.0})], ("dG",), steps=1)
    with pytest.raises(ValueError, match="steps must be >= 1"):
        tune([loop], steps=0)
    with pytest.raises(ValueError, match="current_max must be > 0"):
        tune([loop], steps=1, current_max=-1.0)
    with pytest.raises(ValueError, match="current_max must be > 0"):
        tune([loop], steps=1, current_max=float("nan"))
    with pytest.raises(ValueError, match="effort_weight must be"):
        tune([loop], steps=1, effort_weight=float("nan"))
    with pytest.raises(ValueError, match="x0 must be finite"):
        tune([loop], steps=1, x0=[float("nan"), 0, 0, 0])
    with pytest.raises(ValueError, match="observer_poles must be negative"):
        set_tunable(scenarios.get("fig6.16").build("thesis_code_conditioned"), {"observer_poles": [1.0, -2, -3, -4]})


def test_cli_tune_json_units_and_errors(tmp_path, capsys):
    """Plumbing and input validation (no numerical reference beyond Figure 6.4's caption gains
    dG = 5000, dH = 500 as the start): the tuned values are in simulate's units."""
    import json

    from rotorjax.cli import main

    rc = main(["tune", "jeffcott", "--preset", "thesis_code", "--omega", "45,50", "--steps", "2", "--t-end", "0.5",
               "--json", "--plot", str(tmp_path / "loss.png")])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["initial"] == {"dG": 5000.0, "dH": 500.0}
    assert set(out["tuned"]) == {"dG", "dH"} and len(out["loss_history"]) == 3
    assert (tmp_path / "loss.png").stat().st_size > 0
    # the tuned values are in simulate's units: simulate accepts them
    assert main(["simulate", "jeffcott", "--scenario", "fig6.4", "--preset", "thesis_code", "--t-end", "0.5",
                 "--dG", str(out["tuned"]["dG"]), "--dH", str(out["tuned"]["dH"])]) == 0
    capsys.readouterr()
    for argv, msg in ((["tune", "jeffcott", "--omega", "a,b"], "comma-separated"),
                      (["tune", "jeffcott", "--omega", "50", "--param", "m"], "--param"),
                      (["tune", "jeffcott", "--omega", "50", "--steps", "0"], "--steps"),
                      (["tune", "jeffcott", "--omega", "-5"], "omega"),
                      (["tune", "jeffcott", "--omega", "50", "--current-max", "-1"], "--current-max"),
                      (["tune", "jeffcott", "--omega", "50", "--current-max", "nan"], "--current-max"),
                      (["tune", "jeffcott", "--omega", "50", "--effort-weight", "-1"], "--effort-weight"),
                      (["tune", "jeffcott", "--omega", "50", "--param", "observer_poles"], "--param"),
                      (["simulate", "jeffcott", "--observer-poles", "-1,-2"], "observer")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err


def test_cli_tune_observer_poles_feed_back_into_simulate(capsys):
    """--observer picks the hub's observer variant (Scenario.build(observer=...)); the tuned poles, fed
    back with --observer-poles, are what simulate runs; models without an observer are one-line errors.
    Plumbing (no numerical reference beyond Table 5.2's dG = 1500 as the start)."""
    import json

    from rotorjax.cli import main

    lib = scenarios.get("fig6.16").build("thesis_code", observer="imbalance_aware")
    poles0 = np.asarray(rotorjax.tuning.get_tunable(lib, "observer_poles"))
    assert poles0.size == 8  # the imbalance-aware observer also estimates the synchronous force
    rc = main(["tune", "flexhub", "--preset", "thesis_code", "--observer", "imbalance_aware", "--omega", "80",
               "--imbalance", "0.005", "--param", "dG,observer_poles", "--steps", "1", "--t-end", "0.05",
               "--effort-weight", "0.01", "--current-max", "2", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["initial"]["observer_poles"], poles0)
    assert out["initial"]["dG"] == 1500.0 and out["current_max"] == 2.0 and out["effort_weight"] == 0.01
    assert set(out["terms_tuned"]) == {"displacement", "effort", "penalty", "touchdown", "total"}
    tuned = out["check"][0]["tuned"]  # a 0.05 s run: it reaches the gap or is too short for a verdict
    assert out["touchdown_weight"] == 100.0 and (tuned["verdict"], tuned["status"]) in (
        ("unstable", "reached_gap"), ("undetermined", "too_short"))
    assert len(out["tuned"]["observer_poles"]) == 8 and all(p < 0 for p in out["tuned"]["observer_poles"])
    poles = ",".join(str(p) for p in out["tuned"]["observer_poles"])
    assert main(["simulate", "flexhub", "--scenario", "fig6.16", "--preset", "thesis_code", "--observer",
                 "imbalance_aware", "--t-end", "0.05", "--dG", str(out["tuned"]["dG"]), f"--observer-poles={poles}",
                 "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(sim["controller"]["observer_poles"], out["tuned"]["observer_poles"])
    assert sim["controller"]["observer"] == "imbalance_aware"
    for argv, msg in ((["simulate", "jeffcott", "--observer", "printed"], "no observer"),
                      (["simulate", "flexhub", "--observer", "bogus"], "unknown observer")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err


def test_etdrk4_gradient_agrees_with_the_gradient_through_diffrax():
    """Reverse mode through the ETDRK4 scan vs reverse mode through diffrax (Tsit5, rtol 1e-8,
    RecursiveCheckpointAdjoint): two independent discretisations of the same continuous derivative.
    Reference: the value and gradient through diffrax."""
    loop = _loop()
    x0 = rotorjax.default_initial_state(loop.plant)

    def values(th):
        return {"dG": jnp.exp(th[0]), "dH": jnp.exp(th[1])}

    def j_etd(th):
        d, _, _ = rotorjax.tuning.trajectory(set_tunable(loop, values(th)), x0, 0.5)
        return jnp.mean(jnp.sum(d**2, -1)) / D_REF**2

    def j_dfx(th):
        r = rotorjax.simulate(set_tunable(loop, values(th)), x0, 0.5, rotorjax.SolverSettings())
        return jnp.mean(jnp.sum(r.displacements**2, -1)) / D_REF**2

    th = jnp.log(jnp.asarray([5000.0, 500.0]))
    v1, g1 = jax.jit(jax.value_and_grad(j_etd))(th)
    v2, g2 = jax.jit(jax.value_and_grad(j_dfx))(th)
    np.testing.assert_allclose(v1, v2, rtol=1e-5)
    np.testing.assert_allclose(g1, g2, rtol=1e-4)
    assert np.all(np.abs(np.asarray(g1)) > 1e-3)


def test_touchdown_term_time_and_gradient():
    """A run that reaches the gap (Jeffcott, `thesis` preset: the 5 mm eccentricity at Omega).
    Reference: the gap-crossing time of jeffcott_adr (scipy, a terminal event at |x| = 2 mm) for
    t_stop; the term's definition (share of the horizon after t_stop); central differences."""
    loop = scenarios.get("fig6.4").build("thesis")
    x0 = rotorjax.default_initial_state(loop.plant)
    d, c, t_stop = jax.jit(rotorjax.tuning.trajectory, static_argnums=(2,))(loop, x0, 0.05)

    def gap(t, s):
        return max(abs(s[0]), abs(s[1])) - 2e-3

    gap.terminal = True
    sol = jeffcott_adr(loop.plant, 5000.0, 500.0, 1.0, 0.05, events=gap)[3]
    t_event = float(sol.t_events[0][0])
    # t_stop is interpolated inside the 0.5 ms crossing step
    assert abs(float(t_stop) - t_event) < 2e-6, (float(t_stop), t_event)  # 2.3e-7 s measured
    terms = terms_from_series(d, c, loop.plant, Objective(), 5e-4, t_stop)
    np.testing.assert_allclose(float(terms["touchdown"]), (0.05 - float(t_stop)) / 0.05, rtol=1e-12)
    obj = Objective(effort_weight=0.0, current_max=float("inf"), touchdown_weight=100.0)
    layout = (("dG", 0, 1), ("dH", 1, 1))
    loss = lambda th: _loss(th, [set_tunable(loop, {"dG": 5000.0, "dH": 500.0})], layout, x0, 0.05,  # noqa: E731
                            rotorjax.ETDRK4(), obj)
    g = _fd_check(loss, jnp.log(jnp.asarray([5000.0, 500.0])), h=1e-5, rtol=1e-4)
    assert np.all(np.isfinite(np.asarray(g)))


def test_growth_term_value_and_gradient():
    """The growth term: value vs numpy (ln of the rms ratio of the last two 0.5 s windows) and
    grad vs central differences, on a run that grows (Jeffcott fig6.3 with a slow Gp, dG = 20: 0.52 1/s).
    Reference: numpy from the run's samples, and central differences."""
    loop = scenarios.get("fig6.3").build("thesis_code", dG=20.0, dH=5.0)
    x0 = rotorjax.default_initial_state(loop.plant)
    settings = rotorjax.ETDRK4(stop_at_clearance=False)
    obj = Objective(effort_weight=0.0, current_max=float("inf"), growth_weight=1.0)
    d, c, t_stop = jax.jit(rotorjax.tuning.trajectory, static_argnums=(2, 3))(loop, x0, 1.0, settings)
    terms = terms_from_series(d, c, loop.plant, obj, 5e-4, t_stop)
    dn = np.asarray(d) / D_REF
    r1, r2 = (np.mean(np.sum(dn[-2000:-1000] ** 2, -1)), np.mean(np.sum(dn[-1000:] ** 2, -1)))
    g_np = 0.5 * np.log(r2 / r1) / 0.5
    np.testing.assert_allclose(float(terms["growth"]), (max(g_np, 0.0) / 0.1) ** 2, rtol=1e-10)
    assert float(terms["growth"]) > 0
    layout = (("dG", 0, 1), ("dH", 1, 1))
    loss = lambda th: _loss(th, [loop], layout, x0, 1.0, settings, obj)  # noqa: E731
    g = _fd_check(loss, jnp.log(jnp.asarray([20.0, 5.0])), h=1e-5, rtol=1e-4)
    assert float(g[0]) < 0  # a faster Gp slows the growth
    with pytest.raises(ValueError, match="growth term needs"):
        tune([loop], ("dG",), t_end=0.5, steps=1, growth_weight=1.0)


def test_summarize_agrees_with_scipy():
    """tune's forward check (ETDRK4). Reference: jeffcott_adr (scipy) over 2 s and, from its samples
    in numpy, the max displacement, the least-squares synchronous amplitude over the last second,
    the settling time to that orbit (rotorjax.metrics' steady_settling_time: last exit of
    max_j |d_j - s_j| from 5 % of its maximum) and the peak control current."""
    loop = _loop()
    x0 = rotorjax.default_initial_state(loop.plant)
    s = rotorjax.tuning.summarize(loop, x0, 2.0)
    ts, d, cur, _ = jeffcott_adr(loop.plant, 5000.0, 500.0, 0.0, 2.0)
    w = float(loop.plant.synchronous_frequency)
    fit = ts > 1.0
    basis = np.stack([np.sin(w * ts), np.cos(w * ts), np.ones_like(ts)], axis=1)
    coef = np.linalg.lstsq(basis[fit], d[fit], rcond=None)[0]
    e = np.abs(d - basis @ coef).max(axis=1)
    settle = ts[e > 0.05 * e.max()].max()
    assert s.verdict == "stable" and np.abs(d).max() < 2e-3
    np.testing.assert_allclose(s.max_displacement, np.abs(d).max(), rtol=1e-4)
    np.testing.assert_allclose(s.sync_amplitude, np.hypot(coef[0], coef[1]).max(), rtol=1e-3)
    assert abs(s.steady_settling_time - settle) <= 1e-3 and 0.1 < s.steady_settling_time < 2.0
    np.testing.assert_allclose(s.peak_current, np.abs(cur).max(), rtol=1e-3)


def test_discretisation_check_refines_the_step():
    """With a coarse step (5 ms) the tuned loss differs from its value at dt/2: tune halves dt and goes on
    until they agree to refine_tol (or max_refinements); loss_check is the loss at the final dt/2.
    Reference: the loss recomputed at dt/2 (a finer discretisation of the same loss)."""
    loop = _loop()
    x0 = rotorjax.default_initial_state(loop.plant)
    coarse = rotorjax.ETDRK4(dt=5e-3)
    t = 0.5
    res = tune([loop], ("dG", "dH"), t_end=t, steps=2, settings=coarse, refine_tol=0.01, max_refinements=1)
    assert res.dt == 2.5e-3 and len(res.history) == 6  # 2 steps + the final point, twice
    # loss_check is an independent forward value: the tuned point at dt/2, recomputed here
    fine = rotorjax.tuning.evaluate([loop], res.tuned, x0, t, rotorjax.ETDRK4(dt=res.dt / 2), res.objective)
    np.testing.assert_allclose(res.loss_check, fine["total"], rtol=1e-12)
    coarse_loss = rotorjax.tuning.evaluate([loop], res.tuned, x0, t, coarse, res.objective)
    # the refined loss is closer to the finer one than the coarse step's
    assert abs(res.loss_tuned - res.loss_check) < abs(float(coarse_loss["total"]) - res.loss_check)
    off = tune([loop], ("dG", "dH"), t_end=t, steps=2, settings=coarse, max_refinements=0)
    assert off.dt == 5e-3 and len(off.history) == 3 and off.loss_check is not None
    with pytest.raises(ValueError, match="max_refinements"):
        tune([loop], ("dG",), t_end=T, steps=1, max_refinements=-1)


def test_grid_start_and_cli_scan(capsys):
    """grid_start's vmapped losses vs one-by-one forward evaluations; --scan picks its best as the start
    and the before/after table still compares against the thesis' gains; --t-end with a list.
    Invariant (no numerical reference): the vmapped scan equals the loop of single evaluations."""
    import json

    from rotorjax.cli import main

    loop = scenarios.get("fig6.4").build("thesis_code")  # as the CLI builds it (Hp from 1 s)
    x0 = rotorjax.default_initial_state(loop.plant)
    values = np.geomspace(1e3, 1e5, 4)
    g = rotorjax.tuning.grid_start([loop], "dG", values, x0, 0.5)
    one = [rotorjax.tuning.evaluate([loop], {"dG": v}, x0, 0.5)["total"] for v in values]
    np.testing.assert_allclose(g.losses, one, rtol=1e-10)
    assert g.best == values[int(np.argmin(one))]
    with pytest.raises(ValueError, match="positive"):
        rotorjax.tuning.grid_start([loop], "dG", [], x0, 0.5)
    assert main(["tune", "jeffcott", "--preset", "thesis_code", "--omega", "50", "--imbalance", "0.05",
                 "--t-end", "0.25,0.5", "--steps", "1", "--scan", "dG=1000:100000:4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["horizons"] == [0.25, 0.5] and out["t_end"] == 0.5 and len(out["loss_history"]) >= 4
    assert out["scan"]["best"] == pytest.approx(g.best) and out["initial"]["dG"] == 5000.0  # scan on the last
    np.testing.assert_allclose(out["scan"]["losses"], one, rtol=1e-10)
    for bad in ("dG=5:1", "dG=1:10:1", "Kd=1:10:3", "dG"):
        assert main(["tune", "jeffcott", "--omega", "50", "--scan", bad]) == 2
        assert "--scan" in capsys.readouterr().err



def test_horizon_continuation_equals_successive_tunes():
    """t_end=(0.25, 0.5): the same iterates as tuning on 0.25 s and then, from that result, on 0.5 s;
    loss_initial is the starting gains' loss on the last horizon (the CLI's --t-end 0.25,0.5: the scan test).
    Invariant (no numerical reference)."""
    loop = _loop()
    both = tune([loop], ("dG", "dH"), t_end=(0.25, 0.5), steps=2, max_refinements=0)
    a = tune([loop], ("dG", "dH"), t_end=0.25, steps=2, max_refinements=0)
    b = tune([set_tunable(loop, a.tuned)], ("dG", "dH"), t_end=0.5, steps=2, max_refinements=0)
    assert both.tuned == pytest.approx(b.tuned, rel=1e-12) and len(both.history) == 6
    np.testing.assert_allclose(both.history, np.concatenate([a.history, b.history]), rtol=1e-12)
    start = rotorjax.tuning.evaluate([loop], {"dG": 5000.0, "dH": 500.0}, None, 0.5)
    np.testing.assert_allclose(both.loss_initial, start["total"], rtol=1e-12)
    # start=: the optimiser begins there, initial/loss_initial still report the loop's own values
    moved = tune([loop], ("dG", "dH"), t_end=0.25, steps=1, max_refinements=0, start={"dG": 2e4})
    at = rotorjax.tuning.evaluate([loop], {"dG": 2e4, "dH": 500.0}, None, 0.25)
    np.testing.assert_allclose(moved.history[0], at["total"], rtol=1e-12)
    assert moved.initial == {"dG": 5000.0, "dH": 500.0}
    np.testing.assert_allclose(moved.loss_initial, a.loss_initial, rtol=1e-12)
    with pytest.raises(ValueError, match="not tuned"):
        tune([loop], ("dG",), t_end=0.25, steps=1, start={"dH": 1.0})
