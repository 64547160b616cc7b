"""Settling to the synchronous steady state (rotorjax.metrics.steady_state_settling), the run status and
absent metrics, vs closed forms."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from _numpy_reference import numpy_metrics
from rotorjax.metrics import (
    GROWTH_TOL,
    SETTLE_FRACTION,
    STATUS,
    STATUS_NAMES,
    WINDOW,
    MetricsAccumulator,
    compute_metrics,
    steady_state_settling,
)

DT = 5e-4
TS = np.arange(0.0, 5.0 + DT / 2, DT)


def _last_outside(ts, transient, band):
    """Last sample time where the closed-form transient is outside the band (numpy, independent)."""
    out = np.abs(transient) > band
    return ts[out].max() if out.any() else 0.0


@pytest.mark.parametrize("two_signals", [False, True])
def test_decaying_transient_on_a_synchronous_orbit(two_signals):
    """Reference: the closed-form transient A e^{-sigma t} cos(wn t): its last exit from 5 % of A
    (numpy), once the fit has removed the synchronous orbit and the offset."""
    A, sigma, wn, B, W, C = 1e-3, 3.0, 2 * np.pi * 7.3, 2e-4, 150.0, 3e-5
    transient = A * np.exp(-sigma * TS) * np.cos(wn * TS)
    d = transient + B * np.sin(W * TS + 0.4) + C
    disp = d[:, None]
    if two_signals:  # the second signal: smaller transient, larger orbit; e is the max over signals
        disp = np.stack([d, 0.3 * transient + 2 * B * np.cos(W * TS)], axis=1)
    s = steady_state_settling(TS, disp, np.ones_like(TS, bool), W, 1.0)
    # the fit removes the orbit: e(t) = |transient| (up to the e^-12 tail inside the fit window)
    expected = _last_outside(TS, transient, SETTLE_FRACTION * A)
    assert abs(float(s.time) - expected) <= 1.5 * DT
    assert abs(float(s.band) - SETTLE_FRACTION * A) < 1e-6 * A
    assert bool(s.settled)
    # the initial-displacement settling time of the same run never settles: the orbit is above 5 % of d(0)
    m = rotorjax.compute_metrics(TS, disp, np.ones_like(TS, bool), W, 1.0)
    assert not bool(m.settled)


def test_growing_run_is_not_settled_and_zero_frequency_means_an_offset():
    """Reference: closed forms: an envelope e^{0.8 t} never settles; with w = 0 the settling time is
    the last exit of the closed-form transient 2e-4 e^{-4 t} from 5 % of its start (numpy)."""
    grow = 1e-5 * np.exp(0.8 * TS) * np.sin(60.0 * TS)
    s = steady_state_settling(TS, grow[:, None], np.ones_like(TS, bool), 150.0, 1.0)
    assert not bool(s.settled) and float(s.time) > 4.5
    # w = 0: settling onto a constant offset; the transient decays at 4 1/s (its tail
    # inside the fit window biases the fitted offset by ~1e-10 m, far below the band)
    tr = 2e-4 * np.exp(-4.0 * TS)
    s0 = steady_state_settling(TS, (tr + 1e-4)[:, None], np.ones_like(TS, bool), 0.0, 1.0)
    assert abs(float(s0.time) - _last_outside(TS, tr, SETTLE_FRACTION * 2e-4)) <= 1.5 * DT


def test_invalid_tail_is_ignored_and_shapes_are_checked():
    """Reference: the closed-form last exit computed on the valid samples only (numpy); the shape
    check is input validation."""
    A, sigma = 1e-3, 4.0
    tr = A * np.exp(-sigma * TS) * np.cos(40.0 * TS)
    d = tr + 1e-4 * np.sin(150.0 * TS)
    valid = TS <= 4.0
    d_bad = np.where(valid, d, np.nan)  # samples after the end must not matter
    s = steady_state_settling(TS, np.nan_to_num(d_bad, nan=5.0)[:, None], valid, 150.0, 1.0)
    assert abs(float(s.time) - _last_outside(TS[valid], tr[valid], SETTLE_FRACTION * A)) <= 1.5 * DT
    with pytest.raises(ValueError, match="need ts"):
        steady_state_settling(TS, d, valid, 150.0, 1.0)


# --- status and absent metrics (rotorjax.metrics: "Status of a run") ---------------------------------

def _decay(ts, A=1e-3, sigma=3.0, wn=40.0):
    return (A * np.exp(-sigma * ts) * np.cos(wn * ts))[:, None]


def test_status_precedence():
    """Reference: the precedence list of rotorjax.metrics ("Status of a run": step_unstable >
    nonfinite > max_steps > reached_gap > too_short > ok), case by case; no numerical reference.
    ``STATUS`` inverts ``STATUS_NAMES``."""
    v = np.ones_like(TS, bool)
    d, big = _decay(TS), 3 * _decay(TS)  # big starts beyond the 2 mm gap
    assert compute_metrics(TS, d, v, 40.0, 2e-3).status_name == "ok"
    assert compute_metrics(TS, big, v, 40.0, 2e-3).status_name == "reached_gap"
    assert compute_metrics(TS, big, v, 40.0, 2e-3, max_steps=True).status_name == "max_steps"
    assert compute_metrics(TS, big, v, 40.0, 2e-3, max_steps=True, nonfinite=True).status_name == "nonfinite"
    short = TS <= 0.5
    assert compute_metrics(TS[short], d[short], v[short], 40.0, 2e-3).status_name == "too_short"
    assert compute_metrics(TS[short], big[short], v[short], 40.0, 2e-3).status_name == "reached_gap"
    acc = MetricsAccumulator.start(d[0], 100, 5e-4, 40.0, 2e-3)
    assert acc.finish(2e-3, nonfinite=True, step_unstable=True).status_name == "step_unstable"
    assert all(STATUS_NAMES[STATUS[n]] == n for n in STATUS_NAMES) and len(STATUS) == len(STATUS_NAMES)


def test_full_run_is_ok_and_all_metrics_are_numbers():
    """Reference: the windows, growth rate and settling time of the sampled closed-form decay,
    computed with numpy from the definitions."""
    m = compute_metrics(TS, _decay(TS), np.ones_like(TS, bool), 40.0, 2e-3)
    d = m.as_dict()
    assert d["status"] == "ok" and d["verdict"] == "stable" and d["determined"] and not d["short"]
    # growth over the final second: closed form ln(E2/E1)/W of the sampled envelope (numpy)
    r = np.abs(_decay(TS)[:, 0])
    e2, e1 = r[TS > 5.0 - WINDOW].max(), r[(TS > 5.0 - 2 * WINDOW) & (TS <= 5.0 - WINDOW)].max()
    np.testing.assert_allclose(d["growth_rate"], np.log(e2 / e1) / WINDOW, rtol=1e-12)
    np.testing.assert_allclose(d["final_amplitude"], e2, rtol=1e-12)
    # settled: the settling time is the closed-form last exit from 5 % of r(0)
    assert d["settled"] and abs(d["settling_time"] - _last_outside(TS, r, SETTLE_FRACTION * 1e-3)) < 1e-12
    json.dumps(d, allow_nan=False)


def test_unsettled_run_has_no_settling_time_and_growth_is_unstable():
    """Reference: closed forms: a 1e-4 m orbit never enters the band (5 % of the clearance from
    rest); the growth rate is ln(E2/E1)/W of the sampled envelope (numpy), 2 GROWTH_TOL to 5 %."""
    orbit = (1e-4 * np.sin(150.0 * TS))[:, None]  # never inside 5 % of r(0) = 0 -> band of the clearance
    m = compute_metrics(TS, orbit + _decay(TS, A=3e-4), np.ones_like(TS, bool), 150.0, 1e-3)
    assert m.verdict == "stable" and not bool(m.settled) and m.as_dict()["settling_time"] is None
    assert np.isnan(float(m.settling_time))
    grow = (1e-5 * np.exp(2 * GROWTH_TOL * TS) * np.sin(60.0 * TS))[:, None]
    g = compute_metrics(TS, grow, np.ones_like(TS, bool), 60.0, 1.0)
    assert g.status_name == "ok" and g.verdict == "unstable" and bool(g.unstable) and bool(g.determined)
    r = np.abs(grow[:, 0])
    e2, e1 = r[TS > 5.0 - WINDOW].max(), r[(TS > 5.0 - 2 * WINDOW) & (TS <= 5.0 - WINDOW)].max()
    np.testing.assert_allclose(float(g.growth_rate), np.log(e2 / e1) / WINDOW, rtol=1e-12)
    np.testing.assert_allclose(float(g.growth_rate), 2 * GROWTH_TOL, rtol=0.05)  # the sampled peaks' phase


@pytest.mark.parametrize("t_end", [0.2, 0.95])
def test_short_run_is_too_short_unless_allowed(t_end):
    """Behaviour of ``too_short`` (module docstring; no numerical reference except the closed-form
    max_displacement r(0) = 1e-3 m)."""
    ts = TS[TS <= t_end + 1e-12]
    valid = np.ones_like(ts, bool)
    m = compute_metrics(ts, _decay(ts), valid, 40.0, 2e-3)
    d = m.as_dict()
    assert d["status"] == "too_short" and d["verdict"] == "undetermined" and not d["determined"]
    assert not bool(m.unstable)
    for key in ("final_amplitude", "growth_rate", "sync_amplitude", "settling_time"):
        assert d[key] is None, key
    assert d["max_displacement"] == pytest.approx(1e-3)
    a = compute_metrics(ts, _decay(ts), valid, 40.0, 2e-3, allow_short=True)
    assert a.status_name == "ok" and a.verdict == "stable" and bool(a.short)
    assert a.as_dict()["final_amplitude"] is None


def test_gap_before_the_final_second_is_unstable_with_no_window_metrics():
    """Behaviour (module docstring): the envelope 1e-3 e^{4 t} crosses the 2 mm gap at ln(2)/4 = 0.17 s
    (closed form), before the final second exists, so the window metrics are absent."""
    d = (1e-3 * np.exp(4.0 * TS) * np.cos(30.0 * TS))[:, None]
    valid = TS <= TS[np.argmax(np.abs(d[:, 0]) >= 2e-3)]  # up to the first sample beyond the gap
    m = compute_metrics(TS, d, valid, 30.0, 2e-3).as_dict()
    assert m["status"] == "reached_gap" and m["verdict"] == "unstable" and m["t_final"] < 2 * WINDOW
    assert np.log(2.0) / 4.0 <= m["t_final"] < 0.25  # the first sample at or after the envelope's crossing
    assert m["final_amplitude"] is None and m["growth_rate"] is None and m["sync_amplitude"] is None


@pytest.mark.parametrize("where", ["sample", "clearance", "sync_freq"])
def test_nonfinite_inputs_are_never_stable(where):
    """Behaviour (module docstring, no numerical reference): a NaN sample, clearance or frequency
    makes the run ``nonfinite``, never stable, and JSON stays strict."""
    d = _decay(TS)
    clearance, w = 2e-3, 40.0
    if where == "sample":
        d = d.copy()
        d[4000, 0] = np.nan
    elif where == "clearance":
        clearance = np.nan
    else:
        w = np.nan
    m = compute_metrics(TS, d, np.ones_like(TS, bool), w, clearance)
    out = m.as_dict()
    assert out["status"] == "nonfinite" and out["verdict"] == "undetermined" and not bool(m.unstable)
    assert all(out[k] is None for k in ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate"))
    json.dumps(out, allow_nan=False)


def test_zero_synchronous_frequency_has_no_synchronous_amplitude():
    """Behaviour (module docstring, no numerical reference): w = 0 defines no synchronous fit."""
    m = compute_metrics(TS, _decay(TS), np.ones_like(TS, bool), 0.0, 2e-3)
    assert m.status_name == "ok" and m.as_dict()["sync_amplitude"] is None


def test_accumulator_flags_and_grid_dicts():
    """Reference: numpy_metrics (the definitions in numpy, tests/_numpy_reference.py) for the streaming accumulator's metrics
    of a decaying transient plus a synchronous orbit; its integrator flags and the grid dicts are
    behaviour (no numerical reference)."""
    dt, spb, w = 5e-4, 100, 150.0
    d = np.concatenate([_decay(TS), _decay(TS, A=5e-4, sigma=1.0, wn=25.0)], axis=1)
    d = d + 2e-5 * np.stack([np.sin(w * TS + 0.3), np.cos(w * TS)], axis=1)
    def stream(d):  # sample by sample, a bin closed every spb samples (as rotorjax.etd does)
        def step(a, k):
            a = a.update(k, d[k])
            return jax.lax.cond(k % spb == 0, lambda b: b.close_bin(), lambda b: b, a), None

        a0 = MetricsAccumulator.start(d[0], spb, dt, w, 2e-3)
        return jax.lax.scan(step, a0, jnp.arange(1, d.shape[0]))[0]

    acc = jax.jit(stream)(jnp.asarray(d))
    m = acc.finish(2e-3)
    assert m.status_name == "ok" and m.verdict == "stable" and bool(m.settled)
    for key, value in numpy_metrics(TS, d, w).items():
        np.testing.assert_allclose(float(getattr(m, key)), value, rtol=1e-9, err_msg=key)
    assert acc.finish(2e-3, step_unstable=True).status_name == "step_unstable"
    assert acc.finish(2e-3, nonfinite=True).status_name == "nonfinite"
    # a grid of runs: arrays of names, nested lists with None
    grid = jax.tree.map(lambda *a: np.stack(a), m, acc.finish(2e-3, step_unstable=True))
    assert list(grid.verdict) == ["stable", "undetermined"] and list(grid.status_name) == ["ok", "step_unstable"]
    gd = grid.as_dict()
    assert gd["status"] == ["ok", "step_unstable"] and gd["max_displacement"][1] is None
    json.dumps(gd, allow_nan=False)


def test_rest_has_no_growth_rate():
    """A series whose final second stays below AMPLITUDE_FLOOR (1e-9 m: rest) with roundoff-sized
    wiggles that would give a positive ``ln(E2/E1)/W`` (here ln(4)/W): stable, final amplitude
    reported, growth rate absent (null in JSON). The same series scaled above the floor keeps it."""
    from rotorjax.metrics import AMPLITUDE_FLOOR

    rng = np.random.default_rng(0)
    noise = rng.standard_normal((TS.size, 1))
    noise[TS > 5.0 - WINDOW] *= 4.0
    noise /= np.abs(noise).max()
    rest = 4e-15 * noise
    d = compute_metrics(TS, rest, np.ones_like(TS, bool), 40.0, 2e-3).as_dict()
    assert d["status"] == "ok" and d["verdict"] == "stable"
    assert d["final_amplitude"] == pytest.approx(4e-15, rel=1e-12)
    assert d["growth_rate"] is None
    json.dumps(d, allow_nan=False)
    above = compute_metrics(TS, rest * (10 * AMPLITUDE_FLOOR / 4e-15), np.ones_like(TS, bool), 40.0, 2e-3).as_dict()
    r = np.abs(rest[:, 0])
    e2, e1 = r[TS > 5.0 - WINDOW].max(), r[(TS > 5.0 - 2 * WINDOW) & (TS <= 5.0 - WINDOW)].max()
    assert above["growth_rate"] == pytest.approx(np.log(e2 / e1) / WINDOW, rel=1e-9)
