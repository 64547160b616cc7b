"""Chapter 6 scenarios: our verdict against the thesis' statement, per preset.

Where a preset disagrees with the thesis, the scenario records a ``Disagreement``: our
verdict, the cause in words and a check of the cause (``rotorjax.models._causes``: numpy /
scipy closed forms such as the exact trajectory of the linear loop by matrix exponential
plus the harmonic particular solution, eigenvalues, condition numbers, harmonic steady
states). For EVERY documented disagreement a test runs the scenario, asserts our verdict
is the entry's and that its check holds on that run, and that the numbers the cause states
are the ones the check computes:

- the Jeffcott scenarios under both presets here (adaptive diffrax runs);
- the hub under ``thesis``/``thesis_code`` in tests/test_flexhub.py, the shaft under
  ``fe``/``listing`` in tests/test_flexshaft.py (diffrax runs their verdict tests make);
- every other (scenario, preset) entry here, from ETDRK4 runs (``rotorjax.etd.run``)
  batched with ``jax.vmap`` per loop structure (:func:`test_other_presets_disagreements`).
"""

import types

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

import rotorjax
from rotorjax import etd, scenarios
from rotorjax.models._causes import (
    AdaptationTooSlow,
    GapBeforeControl,
    IllConditionedObserver,
    ImbalanceBiasedObserver,
    Subcritical,
)
from rotorjax.models._scenario import Disagreement, printed_tolerance

JEFF = scenarios.names("jeffcott")
PRESETS = ("thesis", "thesis_code")
VERDICT_TEST_PRESETS = {"jeffcott": PRESETS, "flexhub": ("thesis", "thesis_code"), "flexshaft": ("fe", "listing")}
"""Presets whose disagreements the per-model verdict tests check on their own runs."""
OTHER = [(name, p) for name in scenarios.names() for p in scenarios.get(name).disagreements
         if p not in VERDICT_TEST_PRESETS[scenarios.get(name).model]]


def _run(sim, scenario, preset, **over):
    loop = scenario.build(preset, over or None)
    return sim(loop, None, scenario.t_end, rotorjax.SolverSettings())


def _linear_trajectory(loop, ts):
    """Exact trajectory of the non-adaptive linear loop with the imbalance forcing (numpy/scipy)."""
    p = loop.plant
    A = np.asarray(loop.linear_matrix())
    w = float(p.synchronous_frequency)
    f = float(p.omega) ** 2 * float(p.u) / float(p.m) * np.array([0, 0, 1, -1j])  # force Omega^2 u, u in kg m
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
    d = s.disagreements.get(preset)
    if d is not None:
        assert r.metrics.verdict == d.verdict
        _assert_cause(d, s.build(preset), r)


def _assert_cause(d, loop, r):
    """The disagreement's check holds on run ``r`` and the cause's stated numbers are the check's."""
    c = d.evaluate(loop, r)
    assert c.holds, c.text()
    assert not d.stated_mismatches(c), d.stated_mismatches(c)
    return c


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


# ---- every other documented disagreement: batched ETDRK4 runs -----------------------------------
def _structure(loop):
    leaves, treedef = jax.tree.flatten(loop)
    return treedef, tuple((np.shape(a), np.asarray(a).dtype.str) for a in leaves)


@pytest.fixture(scope="module")
def other_runs():
    """ETDRK4 runs (``rotorjax.etd.run``, default 0.5 ms step) of the OTHER entries, from
    ``plant.default_state()``; loops of one structure run as one vmapped program."""
    groups = {}
    for name, preset in OTHER:
        s = scenarios.get(name)
        loop = s.build(preset)
        groups.setdefault((_structure(loop), s.t_end), []).append((name, preset, loop))
    out = {}
    for (_, t_end), items in groups.items():
        loops = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, dtype=float) for x in xs]),
                             *[lp for _, _, lp in items])
        x0s = jnp.stack([jnp.asarray(lp.plant.default_state(), dtype=float) for _, _, lp in items])
        res = jax.jit(jax.vmap(lambda lp, x: etd.run(lp, x, t_end)))(loops, x0s)
        for i, (name, preset, loop) in enumerate(items):
            out[(name, preset)] = (loop, jax.tree.map(lambda a: a[i], res))
    return out


@pytest.mark.parametrize("name,preset", OTHER)
def test_other_presets_disagreements(other_runs, name, preset):
    """Our ETDRK4 verdict is the entry's; the cause check holds on that run; for adaptation that
    is too slow, the run's final Gp is the closed-form estimate the cause states (within 15 %)."""
    s = scenarios.get(name)
    d = s.disagreements[preset]
    loop, r = other_runs[(name, preset)]
    assert r.metrics.verdict == d.verdict == s.expected_verdict(preset), (name, preset)
    c = _assert_cause(d, loop, r)
    if isinstance(d.check, AdaptationTooSlow) and "gain_linear" in d.stated:
        gp = float(np.max(np.abs(np.asarray(r.final_controller_state.Gp))))
        np.testing.assert_allclose(gp, c.values["gain_linear"], rtol=0.15)


def test_every_disagreement_is_checked_somewhere():
    """Every entry is a Disagreement with the opposite of the thesis' verdict, and each is either
    run here (OTHER) or under a preset its model's verdict test runs (VERDICT_TEST_PRESETS)."""
    for name in scenarios.names():
        s = scenarios.get(name)
        for preset, d in s.disagreements.items():
            assert isinstance(d, Disagreement) and {d.verdict, s.thesis_verdict} == {"stable", "unstable"}
            assert ((name, preset) in OTHER) != (preset in VERDICT_TEST_PRESETS[s.model])


# ---- the checks themselves ---------------------------------------------------------------------
def _fake_run(t_final, stopped, growth=0.0):
    """A run as the checks read it: metrics with ``t_final`` (s), ``growth_rate`` (1/s), a stop flag."""
    return types.SimpleNamespace(stopped=stopped, metrics=types.SimpleNamespace(
        t_final=t_final, growth_rate=growth, max_displacement=2e-3 if stopped else 1e-4))


def test_gap_check_vs_expm_and_its_failure_modes():
    """fig6.7 (thesis): t_lin from the check equals the crossing of this file's own expm trajectory
    (1e-5 s grid); the check fails for a run that stops elsewhere or not at all."""
    loop = scenarios.get("fig6.7").build("thesis")
    c = GapBeforeControl().evaluate(loop, _fake_run(0.0165, True))
    ts = np.arange(0.0, 0.0201, 1e-3)  # coarse, then 1e-5 s around the first crossing
    traj, _ = _linear_trajectory(loop, ts)
    k = int(np.argmax(np.max(np.abs(traj[:, :2]), axis=1) >= 2e-3))
    assert k > 0
    ts = np.arange(ts[k - 1], ts[k] + 5e-6, 1e-5)
    traj, _ = _linear_trajectory(loop, ts)
    hit = ts[np.argmax(np.max(np.abs(traj[:, :2]), axis=1) >= 2e-3)]
    assert abs(c.measured - hit) <= 1.5e-5 and c.holds
    assert not GapBeforeControl().evaluate(loop, _fake_run(0.03, True)).holds
    assert not GapBeforeControl().evaluate(loop, _fake_run(5.0, False)).holds
    # an adaptation switched on before the linear touchdown: the cause is not 'before control'
    early = rotorjax.set_params(scenarios.get("fig6.4").build("thesis"), {"t_on_G": 0.01, "t_on_H": 0.01})
    assert not GapBeforeControl().evaluate(early, _fake_run(0.0165, True)).holds


def test_subcritical_and_observer_checks_fail_where_the_cause_is_absent():
    """Subcritical on the supercritical listing plant (onset 74.6 rad/s) at 80 rad/s, the
    ill-conditioned-observer check on the conditioned observer (cond ~1e6), the imbalance-bias
    check with the observer that models the synchronous force, the growth check on a run that
    does not grow: none holds."""
    hub9 = scenarios.get("fig6.9")
    sub = Subcritical().evaluate(hub9.build("thesis_code"), None)
    assert sub.measured > 0 and not sub.holds
    A = np.asarray(hub9.build("thesis_code").linear_matrix())
    np.testing.assert_allclose(sub.measured, np.max(np.linalg.eigvals(A).real), rtol=1e-12)
    # the onset the thesis-preset entry states, against scipy brentq on numpy eigenvalues
    plant = hub9.build("thesis").plant

    def max_re(w):
        return np.max(np.linalg.eigvals(np.asarray(eqx.tree_at(lambda p: p.omega, plant, w).linearise()[0])).real)

    onset = Subcritical(onset_search=(0.0, 200.0)).evaluate(hub9.build("thesis"), None).values["onset_rad_s"]
    np.testing.assert_allclose(onset, brentq(max_re, 85.0, 95.0, xtol=1e-12), rtol=1e-9)
    ill = IllConditionedObserver().evaluate(scenarios.get("fig6.10").build("thesis_conditioned"),
                                            _fake_run(5e-4, True))
    assert 1e5 < ill.measured < 1e7 and not ill.holds  # the cause text's "cond ~1e6"
    aware = scenarios.get("fig6.16").build("thesis_code", observer="imbalance_aware")
    imb = ImbalanceBiasedObserver().evaluate(aware, _fake_run(4e-3, True))
    assert imb.measured < 1e-6 * imb.reference and not imb.holds
    shaft = scenarios.get("fig6.24").build("fe")
    assert not AdaptationTooSlow().evaluate(shaft, _fake_run(5.0, False, growth=-0.5)).holds


def test_printed_tolerance():
    assert printed_tolerance("0.017") == pytest.approx(5e-4)
    assert printed_tolerance("2.9e9") == pytest.approx(5e7)
    assert printed_tolerance("-0.66") == pytest.approx(5e-3)
    assert printed_tolerance("8.2e-11") == pytest.approx(5e-13)
    with pytest.raises(ValueError, match="does not appear"):
        Disagreement("unstable", "gap at t = 0.02 s", GapBeforeControl(), stated={"measured": "0.017"})


def test_unknown_scenario():
    with pytest.raises(ValueError, match="unknown scenario"):
        scenarios.get("fig9.99")
