"""A grid point of sweep() equals a single simulate() call with the same parameters."""

import numpy as np
import pytest

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant, scenarios


def test_sweep_matches_single_runs(sim):
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [40.0, 50.0], "dG": [0.0, 5000.0], "u": [0.0, 1e-4]}
    res = rotorjax.sweep(base, grid, t_end=1.5)
    assert res.metrics.max_displacement.shape == (2, 2, 2)
    for i, w in enumerate(grid["omega"]):
        for j, dG in enumerate(grid["dG"]):
            for k, u in enumerate(grid["u"]):
                one = sim(rotorjax.set_params(base, {"omega": w, "dG": dG, "u": u}), None, 1.5, rotorjax.SolverSettings())
                np.testing.assert_allclose(res.states[i, j, k], one.states, rtol=1e-10, atol=1e-15)
                assert res.metrics.verdict[i, j, k] == one.metrics.verdict


def test_sweep_bad_grid():
    base = ClosedLoop(JeffcottPlant())
    with pytest.raises(ValueError, match="empty"):
        rotorjax.sweep(base, {"omega": []})
    with pytest.raises(ValueError, match="unknown parameter"):
        rotorjax.sweep(base, {"nope": [1.0]})
    with pytest.raises(ValueError, match="m must be > 0"):
        rotorjax.sweep(base, {"m": [1.0, -2.0]})


def test_batch_size_does_not_change_results():
    """lax.map over batches of 2 (with a remainder) gives the same numbers as one vmap."""
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [35.0, 42.0, 50.0, 58.0, 65.0]}
    one = rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=100)
    two = rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=2)
    np.testing.assert_allclose(np.asarray(two.final_state), np.asarray(one.final_state), rtol=1e-13, atol=1e-20)
    np.testing.assert_array_equal(two.metrics.verdict, one.metrics.verdict)
    np.testing.assert_allclose(np.asarray(two.metrics.sync_amplitude), np.asarray(one.metrics.sync_amplitude), rtol=1e-12)
    with pytest.raises(ValueError, match="batch_size"):
        rotorjax.sweep(base, grid, t_end=0.2, settings=rotorjax.ETDRK4(), batch_size=0)
