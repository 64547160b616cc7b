"""Chapter 6 scenarios: our verdict against the thesis' statement, per preset.

Where a preset disagrees with the thesis (documented in the scenario and the
README), the test checks the disagreement's cause against an independent
closed form: the linear loop's exact trajectory (matrix exponential plus the
harmonic particular solution) reaches the air gap at the time our run stops.
"""

import numpy as np
import pytest
import scipy.linalg

import rotorjax
from rotorjax import scenarios

JEFF = scenarios.names("jeffcott")
PRESETS = ("thesis", "thesis_code")


def _run(sim, scenario, preset, **over):
    loop = scenario.build(preset, over or None)
    return sim(loop, None, scenario.t_end, rotorjax.SolverSettings())


def _linear_trajectory(loop, ts):
    """Exact trajectory of the non-adaptive linear loop with the imbalance forcing (numpy/scipy)."""
    p = loop.plant
    A = np.asarray(loop.linear_matrix())
    w = float(p.synchronous_frequency)
    f = float(p.omega) ** 2 * float(p.u) * np.array([0, 0, 1, -1j])
    xp = np.linalg.solve(1j * w * np.eye(4) - A, f)
    x0 = np.asarray(rotorjax.default_initial_state(p))
    return np.stack([scipy.linalg.expm(A * t) @ (x0 - xp.real) + (xp * np.exp(1j * w * t)).real for t in ts]), xp


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("name", JEFF)
def test_verdict(sim, name, preset):
    s = scenarios.get(name)
    r = _run(sim, s, preset)
    assert bool(r.success)
    assert r.metrics.verdict == s.expected_verdict(preset), (name, preset, r.metrics.as_dict())
    if preset in s.disagreements:
        ts = np.arange(0, 0.05, 1e-5)
        traj, _ = _linear_trajectory(s.reference_loop(preset) if s.controller != "fixed" else s.build(preset), ts)
        hit = ts[np.argmax(np.max(np.abs(traj[:, :2]), axis=1) >= 2e-3)]
        assert 0 < hit < 0.05
        assert bool(r.stopped) and abs(float(r.metrics.t_final) - hit) < 2e-3


def test_fig64_hp_reduces_synchronous_vibration(sim):
    s = scenarios.get("fig6.4")
    with_h = _run(sim, s, "thesis_code")
    loop = rotorjax.set_params(s.build("thesis_code"), {"dH": 0.0})
    without_h = sim(loop, None, s.t_end, rotorjax.SolverSettings())
    assert with_h.metrics.verdict == without_h.metrics.verdict == "stable"
    assert float(with_h.metrics.sync_amplitude) < float(without_h.metrics.sync_amplitude)


def test_fig67_fixed_gain_leaves_synchronous_vibration(sim):
    s = scenarios.get("fig6.7")
    r = _run(sim, s, "thesis_code")
    _, xp = _linear_trajectory(s.build("thesis_code"), [0.0])
    steady = np.max(np.abs(xp[:2]))  # closed-form forced amplitude of the fixed-gain loop
    assert float(r.metrics.sync_amplitude) >= 0.5 * steady
    np.testing.assert_allclose(float(r.metrics.sync_amplitude), steady, rtol=0.05)


def test_fixed_gain_off_design_eigenvalues():
    """The fig6.6 note: unstable at ci = 10 and 200, stable at 120 (eigenvalues vs numpy)."""
    s = scenarios.get("fig6.6")
    K = np.asarray(s.build("thesis").controller.members[0].K)
    for ci, unstable in ((10.0, True), (120.0, False), (200.0, True)):
        p = rotorjax.JeffcottPlant(ci=ci)
        A, B = (np.asarray(M) for M in p.linearise())
        assert (np.max(np.linalg.eigvals(A - B @ K).real) > 0) == unstable


def test_unknown_scenario():
    with pytest.raises(ValueError, match="unknown scenario"):
        scenarios.get("fig9.99")
