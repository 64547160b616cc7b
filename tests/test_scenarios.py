"""Chapter 6 scenarios: verdicts against independent references, and the interventions that
explain the disagreements with the thesis.

- Verdicts: the Jeffcott rows without adaptation are linear loops, so their verdict follows from
  numpy eigenvalues of Eq. 5.10 typed in (unforced rows) or from a scipy ``solve_ivp`` of
  Eq. 5.3-5.7 written out here (forced rows), read with the verdict's rule (gap, or envelope
  growth over the last second); neither uses the code's disagreement records.
- Interventions: where a scenario disagrees with the thesis under a preset, its cause names one
  change (a reading, a parameter, an initial state, an adaptation rate, the observer); the run
  with that change must give the thesis' verdict (the thesis, not a record of ours, is the
  reference). Cheap rows here, the others in tests/conftest.py LONG_CHECKS.
- The cause checks' supporting numbers (``rotorjax.models._causes``) against this file's own
  matrix exponential, eigenvalues and brentq.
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


# ---- verdicts against independent references ---------------------------------------------------
CLEARANCE = 2e-3  # Table 5.1: the 2 mm air gap


def _eq_5_10(p, K=None):
    """Eq. 5.10 typed in from the thesis (PD loop, state (x, y, x', y')), minus B K (B = [0; I],
    Eq. 5.11) for a fixed gain ``K`` (2, 4)."""
    m, ci, w = float(p.m), float(p.ci), float(p.omega)
    kx, kd = float(p.Kx) + float(p.Ki) * float(p.Kp), float(p.Ki) * float(p.Kd)
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [kx / m, -w * ci / m, (kd - ci) / m, 0], [w * ci / m, kx / m, 0, (kd - ci) / m]])
    if K is not None:
        A = A - np.vstack([np.zeros((2, 2)), np.eye(2)]) @ np.asarray(K, dtype=float)
    return A


def _fixed_gain(loop):
    c = loop.controller
    return None if not hasattr(c, "members") else np.asarray(c.members[0].K)


@pytest.mark.parametrize("name,preset", [("fig6.1", "thesis"), ("fig6.5", "thesis"), ("fig6.6", "thesis"),
                                         ("fig6.6", "thesis_code")])
def test_unforced_linear_verdict_vs_numpy_eigenvalues(sim, name, preset):
    """u = 0, no adaptation: the loop is x' = A x with A of Eq. 5.10 (minus B K for the fixed gain),
    so the run is unstable exactly when numpy's largest real part is positive (all four rows are
    at least 0.5 1/s away from zero)."""
    s = scenarios.get(name)
    loop = s.build(preset)
    re = float(np.max(np.linalg.eigvals(_eq_5_10(loop.plant, _fixed_gain(loop))).real))
    assert abs(re) > 0.5
    r = _run(sim, s, preset)
    assert r.metrics.verdict == ("unstable" if re > 0 else "stable"), (name, preset, re)


def _solve_ivp_verdict(loop, t_end):
    """Eq. 5.3-5.7 written out (PD levitation, internal damping ci, the imbalance acceleration
    Omega^2 u (cos, sin)(w_s t) with w_s = freq_factor Omega; the fixed gain as -K q), integrated by
    scipy's DOP853 (rtol 1e-10) from jeff_fixed.m's initial state (x, y) = (0.5, -1.2) mm at rest; stop
    where |x| or |y| reaches the 2 mm gap. Returns ``(verdict, t_gap or None)`` by the verdict's rule:
    the gap, else an envelope growth ln(E2/E1)/0.5 s > 0.1 1/s over the last second."""
    from scipy.integrate import solve_ivp

    p = loop.plant
    A = _eq_5_10(p, _fixed_gain(loop))
    f0 = np.asarray(p.forcing(0.0), dtype=float)  # the amplitude only: Omega^2 u (eccentricity u)
    amp, ws = float(np.hypot(f0[2], f0[3])), float(p.freq_factor) * float(p.omega)

    def rhs(t, q):
        return A @ q + amp * np.array([0.0, 0.0, np.cos(ws * t), np.sin(ws * t)])

    def gap(t, q):
        return np.max(np.abs(q[:2])) - CLEARANCE

    gap.terminal, gap.direction = True, 1
    ts = np.linspace(0.0, t_end, int(t_end * 2000) + 1)
    sol = solve_ivp(rhs, (0.0, t_end), [0.5e-3, -1.2e-3, 0.0, 0.0], method="DOP853", rtol=1e-10, atol=1e-13,
                    t_eval=ts, events=gap)
    if sol.t_events[0].size:
        return "unstable", float(sol.t_events[0][0])
    r = np.max(np.abs(sol.y[:2]), axis=0)
    e2, e1 = r[ts > t_end - 0.5].max(), r[(ts > t_end - 1.0) & (ts <= t_end - 0.5)].max()
    return ("unstable" if np.log(e2 / e1) / 0.5 > 0.1 else "stable"), None


@pytest.mark.parametrize("name,preset", [("fig6.2", "thesis"), ("fig6.2", "thesis_code"), ("fig6.7", "thesis"),
                                         ("fig6.7", "thesis_code")])
def test_forced_verdict_vs_solve_ivp(sim, name, preset):
    """Forced loops without adaptation (no ADR, fixed gain): our verdict and gap time against
    :func:`_solve_ivp_verdict` (the gap time within one 0.5 ms sample and 1 %)."""
    s = scenarios.get(name)
    verdict, t_gap = _solve_ivp_verdict(s.build(preset), s.t_end)
    r = _run(sim, s, preset)
    assert r.metrics.verdict == verdict, (name, preset)
    assert bool(r.stopped) == (t_gap is not None)
    if t_gap is not None:
        assert abs(float(r.metrics.t_final) - t_gap) <= 5e-4 + 0.01 * t_gap, (float(r.metrics.t_final), t_gap)


# ---- interventions: the thesis' verdict comes back ----------------------------------------------
INTERVENTION_ROWS = (("fig6.4", "thesis"), ("fig6.7", "thesis"), ("fig6.9", "thesis"), ("fig6.12", "thesis"))
"""Cheap rows: the reading of the imbalance frequency (Jeffcott, hub) and the listing's bearing
constants (hub, subcritical). The observer, imbalance-bias, adaptation-rate and initial-state
interventions are in :data:`INTERVENTION_ROWS_LONG`."""
INTERVENTION_ROWS_LONG = (("fig6.10", "thesis"), ("fig6.16", "thesis_code_conditioned"), ("fig6.30", "fe_listing"),
                          ("fig6.26", "listing"))


def _intervened_verdict(sim, s, preset, iv):
    loop, x0 = s.intervened(preset, iv)
    return sim(loop, jnp.asarray(x0), s.t_end, rotorjax.SolverSettings()).metrics.verdict


@pytest.mark.parametrize("name,preset", INTERVENTION_ROWS + INTERVENTION_ROWS_LONG)
def test_intervention_brings_the_thesis_verdict_back(sim, name, preset):
    """The run with the change the disagreement's cause names (adaptive diffrax, the tests'
    solver) gives the verdict the thesis reports."""
    s = scenarios.get(name)
    iv = s.disagreements[preset].intervention
    assert iv is not None
    assert _intervened_verdict(sim, s, preset, iv) == s.thesis_verdict, (name, preset, iv.shown())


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
