"""Grids of runs (rotorjax.sweep).

References: every grid point against scipy solve_ivp (DOP853, rtol 1e-11) of the Jeffcott loop with
ADR written out in numpy (Eq. 5.3-5.19), so that each point's parameters are shown to reach the
plant and controller they name; batching is an invariant (the numbers may not depend on it).
"""

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant, scenarios

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


def jeffcott_adr_rhs(m, ci, Kx, Ki, Kp, Kd, w, u, dG):
    """Eq. 5.3-5.19 in numpy: x'' = (Kx x + Ki (Kp x + Kd x') - ci x' - w ci y)/m + u_ADR + w^2 u cos(w t) / m,
    likewise y; u_ADR = Gp (q + q'), dGp/dt = -eyG eyG^T dG (Hp off)."""
    k, c, g = (Kx + Ki * Kp) / m, (Ki * Kd - ci) / m, w * ci / m
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -g, c, 0], [g, k, 0, c]])

    def rhs(t, s):
        q, Gp = s[:4], s[4:].reshape(2, 2)
        ey = C @ q
        dq = A @ q
        dq[2:] += Gp @ ey + w**2 * u / m * np.array([np.cos(w * t), np.sin(w * t)])  # u in kg m
        return np.concatenate([dq, (-np.outer(ey, ey) * dG).ravel()])

    return rhs


def test_sweep_points_vs_scipy():
    """Reference: scipy solve_ivp of jeffcott_adr_rhs with each point's (omega, dG, u), from
    jeff_fixed.m's (0.5, -1.2) mm; the verdict is the one of the numpy trajectory's amplitude."""
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [40.0, 50.0], "dG": [0.0, 5000.0], "u": [0.0, 1e-3]}
    res = rotorjax.sweep(base, grid, t_end=1.5)
    assert res.metrics.max_displacement.shape == (2, 2, 2)
    p = JeffcottPlant()
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    ts = np.asarray(res.ts)[0, 0, 0]  # the 2 kHz samples the metrics are computed on
    for i, w in enumerate(grid["omega"]):
        for j, dG in enumerate(grid["dG"]):
            for k, u in enumerate(grid["u"]):
                rhs = jeffcott_adr_rhs(10.0, 60.0, float(p.Kx), float(p.Ki), -1000.0, -5.0, w, u, dG)
                ref = solve_ivp(rhs, (0, 1.5), np.concatenate([x0, np.zeros(4)]), method="DOP853", rtol=1e-11,
                                atol=1e-14, t_eval=ts, max_step=0.01)
                got = np.asarray(res.states[i, j, k])
                np.testing.assert_allclose(got[:, :2], ref.y[:2].T, atol=1e-6 * 1.2e-3, err_msg=str((w, dG, u)))
                np.testing.assert_allclose(np.asarray(res.controller_states.Gp[i, j, k]).reshape(-1, 4),
                                           ref.y[4:].T, atol=1e-6 * max(1.0, np.abs(ref.y[4:]).max()))
                peak = np.abs(ref.y[:2]).max()
                np.testing.assert_allclose(float(res.metrics.max_displacement[i, j, k]), peak, rtol=1e-6)
    # 40 rad/s is below the closed-form onset (45.0 rad/s), 50 above: without Gp only 50 grows
    assert res.metrics.verdict[0, 0, 0] == "stable" and res.metrics.verdict[1, 0, 0] == "unstable"


def test_sweep_bad_grid():
    """Input validation (no numerical reference): empty axes, unknown names and invalid values are
    refused with messages that name them."""
    base = ClosedLoop(JeffcottPlant())
    with pytest.raises(ValueError, match="empty"):
        rotorjax.sweep(base, {"omega": []})
    with pytest.raises(ValueError, match="unknown parameter"):
        rotorjax.sweep(base, {"nope": [1.0]})
    with pytest.raises(ValueError, match="m must be > 0"):
        rotorjax.sweep(base, {"m": [1.0, -2.0]})


def test_batch_size_does_not_change_results():
    """Invariant (no numerical reference): lax.map over batches of 2 (with a remainder) gives the
    same numbers as one vmap; batch_size 0 is refused."""
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [35.0, 42.0, 50.0, 58.0, 65.0]}
    one = rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=100)
    two = rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=2)
    np.testing.assert_allclose(np.asarray(two.final_state), np.asarray(one.final_state), rtol=1e-13, atol=1e-20)
    np.testing.assert_array_equal(two.metrics.verdict, one.metrics.verdict)
    np.testing.assert_allclose(np.asarray(two.metrics.sync_amplitude), np.asarray(one.metrics.sync_amplitude), rtol=1e-12)
    with pytest.raises(ValueError, match="batch_size"):
        rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=0)


@pytest.mark.parametrize("controller", ["none", "fixed"])
def test_batched_sweep_of_a_loop_without_controller_states(controller):
    """A loop whose controller has no states (no control, a fixed gain: empty state arrays)
    swept in batches with a remainder: each point's final state and verdict equal a single
    ETDRK4 run of that point (rotorjax.etd.run, no batching). Such a sweep used to raise
    ZeroDivisionError in jax.lax.map's batching."""
    from rotorjax import etd

    base = scenarios.get("fig6.1").build("thesis")
    if controller == "fixed":  # the fixed gain alone (a StateFeedback)
        fixed = scenarios.get("fig6.5").build("thesis")
        base = ClosedLoop(fixed.plant, fixed.controller.members[0])
    assert all(np.size(a) == 0 for a in jax.tree.leaves(base.initial_state(base.plant.default_state())[1]))
    grid = {"omega": [35.0, 42.0, 50.0, 58.0, 65.0]}
    swept = rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(allow_short=True), batch_size=2)
    for i, w in enumerate(grid["omega"]):
        loop = rotorjax.set_params(base, {"omega": w})
        single = etd.run(loop, loop.plant.default_state(), 0.2, rotorjax.ETDRK4(allow_short=True))
        # 1e-10: a sweep evaluated as rows over the runs (rotorjax._rows) orders a product's sums
        # differently (2e-12 measured)
        np.testing.assert_allclose(np.asarray(swept.final_state[i]), np.asarray(single.final_state), rtol=1e-10,
                                   atol=1e-20)
        assert swept.metrics.verdict[i] == single.metrics.verdict


def test_adaptive_sweep_with_and_without_gap_crossings_in_one_batch():
    """The default (diffrax) sweep over a grid where one run reaches the gap and one does not:
    the event's root finder runs for every member of the batch (it once refused the member whose
    step holds no crossing); each verdict and max displacement equals the run on its own."""
    import numpy as np

    import rotorjax
    from rotorjax import scenarios

    loop = rotorjax.set_params(scenarios.get("fig6.3").build("thesis"), {"dG": 0.0})
    ws = np.array([30.0, 70.0])
    res = rotorjax.sweep(loop, {"omega": ws}, t_end=2.0)
    verdicts = list(np.asarray(res.metrics.verdict).reshape(-1))
    assert verdicts == ["stable", "unstable"]
    for w, v, d in zip(ws, verdicts, np.asarray(res.metrics.max_displacement).reshape(-1)):
        one = rotorjax.simulate(rotorjax.set_params(loop, {"omega": w}), t_end=2.0)
        assert str(one.metrics.verdict) == v
        np.testing.assert_allclose(d, float(one.metrics.max_displacement), rtol=1e-9)


def test_results_too_large_for_memory_are_refused_before_running(monkeypatch, capsys):
    """Reference: the bytes of a real one-point sweep's arrays (the estimate is ``jax.eval_shape``
    of one run); a sweep whose results exceed the memory share is refused in one line, and the
    command exits 2."""
    import importlib

    from rotorjax.cli import main

    sweep_mod = importlib.import_module("rotorjax.sweep")
    loop = scenarios.get("fig6.3").build("thesis")
    x0 = jax.numpy.asarray(loop.plant.default_state(), float)
    settings = rotorjax.SolverSettings(allow_short=True)
    real = rotorjax.sweep(loop, {"omega": [40.0]}, t_end=0.5, settings=settings)
    actual = sum(np.asarray(a).nbytes for a in jax.tree.leaves(real))
    estimate = sweep_mod._point_bytes(loop, {"omega": np.array([40.0])}, x0, 0.5, settings, True)
    assert estimate == actual
    memory = sweep_mod.os.sysconf("SC_PAGE_SIZE") * sweep_mod.os.sysconf("SC_PHYS_PAGES")
    # a share at which three points of 0.5 s no longer fit
    monkeypatch.setattr(sweep_mod, "RESULT_MEMORY_SHARE", 2.5 * actual / memory)
    sweep_mod._check_result_memory(loop, {"omega": np.array([40.0, 50.0])}, x0, 0.5, settings, True, 2)  # two fit
    with pytest.raises(ValueError, match=r"results of 3 points would take .* GiB"):
        rotorjax.sweep(loop, {"omega": [40.0, 50.0, 60.0]}, t_end=0.5, settings=settings)
    monkeypatch.setattr(sweep_mod, "RESULT_MEMORY_SHARE", 1e-12)
    assert main(["sweep", "jeffcott", "--omega", "40:50:2", "--t-end", "0.2", "--allow-short"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GiB" in err[0]
