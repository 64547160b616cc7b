"""Run status and verdict (rotorjax.metrics "Status of a run", rotorjax.etd "Step guard") end to end.

References are independent of the code under test: adaptive diffrax at tight tolerances for the
fixed-step runs, the closed-form trajectory of a linear loop (scipy expm + the harmonic particular
solution, root by brentq) for the gap stop.
"""

import json

import jax
import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import rotorjax
from rotorjax import etd, scenarios
from rotorjax.metrics import BIN

RUN = jax.jit(etd.run, static_argnums=(2, 3, 4))
TIGHT = dict(rtol=1e-10, atol=1e-14)


def _divides_bin(dt):
    n = BIN / dt
    return abs(n - round(n)) < 1e-9 * n


def _stiff_adaptation():
    """fig6.3's Jeffcott loop at omega = 50 rad/s with dG = 1e12 (CLI: sweep jeffcott --omega 50 --dG 1e12)."""
    return rotorjax.set_params(scenarios.get("fig6.3").build(), {"dG": 1e12, "omega": 50.0})


def test_fixed_step_blow_up_is_step_unstable_not_a_touchdown(sim):
    """Reference: adaptive diffrax (Tsit5, rtol 1e-10, atol 1e-14) of the same loop says stable inside
    the gap; ETDRK4 at the suggested step and at 1e-4 s agrees with it (max displacement, 1e-9)."""
    loop = _stiff_adaptation()
    x0 = loop.plant.default_state()
    r = RUN(loop, x0, 0.2, etd.ETDRK4(allow_short=True), False)
    m = r.metrics
    # before the guard: "unstable, reached the gap at 0.1245 s"
    assert m.status_name == "step_unstable" and m.verdict == "undetermined"
    assert not bool(r.stopped) and not bool(m.unstable) and not bool(m.determined)
    assert 0.1 < float(m.t_final) <= 0.1245
    assert float(r.step_error) > etd.STEP_ERROR_TOL
    d = m.as_dict()
    assert d["max_displacement"] is None and d["status"] == "step_unstable"
    json.dumps(d, allow_nan=False)
    dt_s = float(r.dt_suggested)
    assert dt_s <= 2.5e-4 and _divides_bin(dt_s)

    # the reference: diffrax says stable inside the gap (and too short without allow_short)
    ref = sim(loop, x0, 0.2, rotorjax.SolverSettings(**TIGHT, allow_short=True))
    assert ref.metrics.status_name == "ok" and bool(ref.metrics.short) and ref.metrics.verdict == "stable"
    assert sim(loop, x0, 0.2, rotorjax.SolverSettings(**TIGHT)).metrics.status_name == "too_short"
    for dt in sorted({dt_s, 1e-4}):
        again = RUN(loop, x0, 0.2, etd.ETDRK4(dt=dt, allow_short=True), False)
        assert again.metrics.status_name == "ok" and again.metrics.verdict == "stable", dt
        assert np.isnan(float(again.dt_suggested)) and float(again.step_error) < 1e-3
        np.testing.assert_allclose(float(again.metrics.max_displacement), float(ref.metrics.max_displacement),
                                   rtol=1e-9)
    assert RUN(loop, x0, 0.2, etd.ETDRK4(dt=1e-4), False).metrics.status_name == "too_short"


def test_sweep_keeps_status_and_suggested_step():
    """Plumbing (no numerical reference): a sweep keeps each point's status and suggested step."""
    base = scenarios.get("fig6.3").build()
    res = rotorjax.sweep(base, {"omega": [50.0], "dG": [5000.0, 1e12]}, t_end=0.2,
                         settings=etd.ETDRK4(allow_short=True))
    assert res.metrics.status.shape == (1, 2) and res.dt_suggested.shape == (1, 2)
    assert res.metrics.status_name.tolist() == [["ok", "step_unstable"]]
    assert res.metrics.verdict.tolist() == [["stable", "undetermined"]]
    assert res.metrics.short.tolist() == [[True, False]]
    assert np.isnan(float(res.dt_suggested[0, 0])) and _divides_bin(float(res.dt_suggested[0, 1]))


def test_printed_observer_first_step_is_unresolved(sim):
    """fig6.10 (thesis): the printed observer's loop reaches the gap within 3e-5 s (diffrax); one step of
    0.5 ms cannot say so. The suggested step resolves it and finds the touchdown diffrax finds.
    Reference: adaptive diffrax's touchdown time."""
    loop = scenarios.get("fig6.10").build("thesis")
    x0 = loop.plant.default_state()
    r = RUN(loop, x0, 0.05, etd.ETDRK4(allow_short=True), False)
    assert r.metrics.status_name == "step_unstable" and float(r.metrics.t_final) == 0.0
    dt_s = float(r.dt_suggested)
    assert 1e-6 <= dt_s <= 1e-5 and _divides_bin(dt_s)
    ref = sim(loop, x0, 0.05, rotorjax.SolverSettings(allow_short=True))
    assert ref.metrics.status_name == "reached_gap" and float(ref.metrics.t_final) < 1e-4
    fine = RUN(loop, x0, 0.05, etd.ETDRK4(dt=dt_s, allow_short=True), False)
    assert fine.metrics.status_name == "reached_gap" and fine.metrics.verdict == "unstable"
    assert abs(float(fine.metrics.t_final) - float(ref.metrics.t_final)) <= 2 * dt_s


@pytest.mark.parametrize("name,preset", [
    ("fig6.3", "thesis"),
    ("fig6.4", "thesis_code"),
    ("fig6.1", "thesis"),  # a physical touchdown at 1.78 s
    ("fig6.14", "thesis_code"),  # observer pole at -4000 1/s: h |lambda| = 2 at 0.5 ms
    ("fig6.17", "thesis_code_conditioned"),  # the largest step error of all scenarios: touchdown at 2.5 ms
])
def test_normal_scenarios_are_not_step_unstable(sim, name, preset):
    """Reference: adaptive diffrax (Tsit5, rtol 1e-8) gives the same verdict and status; the step
    guard's estimate stays a decade below its tolerance."""
    loop = scenarios.get(name).build(preset)
    x0 = loop.plant.default_state()
    r = RUN(loop, x0, 5.0, etd.ETDRK4(), False)
    assert r.metrics.status_name in ("ok", "reached_gap")
    assert float(r.step_error) < etd.STEP_ERROR_TOL / 10
    ref = sim(loop, x0, 5.0, rotorjax.SolverSettings())
    assert r.metrics.verdict == ref.metrics.verdict and ref.metrics.status_name == r.metrics.status_name


def _closed_form_crossing(loop):
    """First time the linear Jeffcott loop's exact trajectory reaches the clearance (numpy/scipy)."""
    p = loop.plant
    A = np.asarray(loop.linear_matrix())
    w = float(p.synchronous_frequency)
    f = float(p.omega) ** 2 * float(p.u) / float(p.m) * np.array([0, 0, 1, -1j])  # force Omega^2 u, u in kg m
    xp = np.linalg.solve(1j * w * np.eye(4) - A, f)
    x0 = np.asarray(p.default_state())

    def r(t):
        x = scipy.linalg.expm(A * t) @ (x0 - xp.real) + (xp * np.exp(1j * w * t)).real
        return np.max(np.abs(x[:2])) - float(p.clearance)

    ts = np.arange(0.0, 5.0, 1e-4)
    rs = np.array([r(t) for t in ts])
    i = int(np.argmax(rs >= 0))
    assert i > 0
    return scipy.optimize.brentq(r, ts[i - 1], ts[i], xtol=1e-14)


@pytest.mark.parametrize("name", ["fig6.1", "fig6.6"])
def test_gap_stop_lies_on_the_gap_in_both_integrators(sim, name):
    """Reference: _closed_form_crossing (scipy expm plus the harmonic particular solution, brentq to
    1e-14 s): diffrax's event within 1e-7 s, ETDRK4's stop at the first step at or after it; both
    put the stopped displacement on the gap."""
    loop = scenarios.get(name).build("thesis")
    cl = float(loop.plant.clearance)
    t_exact = _closed_form_crossing(loop)
    s = sim(loop, None, 5.0, rotorjax.SolverSettings())
    assert s.metrics.status_name == "reached_gap" and bool(s.stopped)
    assert abs(float(s.metrics.t_final) - t_exact) < 1e-7
    assert 0.0 <= float(s.metrics.max_displacement) / cl - 1.0 < 1e-9
    assert np.max(np.abs(np.asarray(s.displacements))) <= cl * (1 + 1e-9)
    dt = 5e-4
    e = RUN(loop, loop.plant.default_state(), 5.0, etd.ETDRK4(dt=dt), False)
    assert e.metrics.status_name == "reached_gap" and bool(e.stopped)
    assert t_exact - 1e-9 <= float(e.metrics.t_final) < t_exact + dt + 1e-9
    assert 0.0 <= float(e.metrics.max_displacement) / cl - 1.0 < 1e-9


@pytest.mark.parametrize("name", ["m", "dG"])
def test_nan_parameters_are_nonfinite(sim, name):
    """Behaviour (no numerical reference): concrete NaNs are refused, unvalidated and traced ones give
    status nonfinite in both integrators, never a verdict."""
    base = scenarios.get("fig6.3").build()
    with pytest.raises(ValueError):
        rotorjax.set_params(base, {name: np.nan})  # concrete values are validated
    loop = rotorjax.set_params(base, {name: np.nan}, validate=False)
    x0 = loop.plant.default_state()
    for m in (RUN(loop, x0, 1.0, etd.ETDRK4(), False).metrics, sim(loop, x0, 1.0, rotorjax.SolverSettings()).metrics):
        assert m.status_name == "nonfinite" and m.verdict == "undetermined" and not bool(m.unstable)
        json.dumps(m.as_dict(), allow_nan=False)
    # traced values are never validated: the NaN reaches the run (as in a sweep's vmap)
    traced = jax.jit(lambda v: etd.run(rotorjax.set_params(base, {name: v}), x0, 1.0).metrics.status)(np.nan)
    assert int(traced) == rotorjax.metrics.STATUS["nonfinite"]


def test_nan_clearance_is_nonfinite_in_simulate(sim):
    """Behaviour (no numerical reference): a NaN clearance gives status nonfinite."""
    loop = rotorjax.set_params(scenarios.get("fig6.3").build(), {"clearance": np.nan}, validate=False)
    m = sim(loop, None, 1.0, rotorjax.SolverSettings()).metrics
    assert m.status_name == "nonfinite" and m.verdict == "undetermined"


def test_solver_that_gives_up_is_undetermined(sim):
    """Behaviour: a solver that runs out of steps is max_steps, undetermined. Reference for the one
    number: max_displacement is the initial state's |y| = 1.2 mm (jeff_fixed.m)."""
    loop = scenarios.get("fig6.3").build()
    r = sim(loop, None, 1.0, rotorjax.SolverSettings(max_steps=20))
    assert not bool(r.success) and r.metrics.status_name == "max_steps" and r.metrics.verdict == "undetermined"
    d = r.metrics.as_dict()
    assert 0.0 < d["t_final"] < 1.0 and d["final_amplitude"] is None
    np.testing.assert_allclose(d["max_displacement"], 1.2e-3, rtol=1e-6)  # the initial state's |y|
