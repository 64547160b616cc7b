"""Settling to the synchronous steady state (rotorjax.metrics.steady_state_settling), the run status and
absent metrics, vs closed forms."""

import json

import jax
import numpy as np
import pytest

import rotorjax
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
    grow = 1e-5 * np.exp(0.8 * TS) * np.sin(60.0 * TS)
    s = steady_state_settling(TS, grow[:, None], np.ones_like(TS, bool), 150.0, 1.0)
    assert not bool(s.settled) and float(s.time) > 4.5
    # w = 0: settling onto a constant offset; the transient decays at 4 1/s (its tail
    # inside the fit window biases the fitted offset by ~1e-10 m, far below the band)
    tr = 2e-4 * np.exp(-4.0 * TS)
    s0 = steady_state_settling(TS, (tr + 1e-4)[:, None], np.ones_like(TS, bool), 0.0, 1.0)
    assert abs(float(s0.time) - _last_outside(TS, tr, SETTLE_FRACTION * 2e-4)) <= 1.5 * DT


def test_invalid_tail_is_ignored_and_shapes_are_checked():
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


def test_status_names_and_codes():
    assert STATUS_NAMES == ("ok", "reached_gap", "nonfinite", "step_unstable", "max_steps", "too_short")
    assert all(STATUS_NAMES[STATUS[n]] == n for n in STATUS_NAMES)


def test_full_run_is_ok_and_all_metrics_are_numbers():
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
    orbit = (1e-4 * np.sin(150.0 * TS))[:, None]  # never inside 5 % of r(0) = 0 -> band of the clearance
    m = compute_metrics(TS, orbit + _decay(TS, A=3e-4), np.ones_like(TS, bool), 150.0, 1e-3)
    assert m.verdict == "stable" and not bool(m.settled) and m.as_dict()["settling_time"] is None
    assert np.isnan(float(m.settling_time))
    grow = (1e-5 * np.exp(2 * GROWTH_TOL * TS) * np.sin(60.0 * TS))[:, None]
    g = compute_metrics(TS, grow, np.ones_like(TS, bool), 60.0, 1.0)
    assert g.status_name == "ok" and g.verdict == "unstable" and bool(g.unstable) and bool(g.determined)


@pytest.mark.parametrize("t_end", [0.2, 0.95])
def test_short_run_is_too_short_unless_allowed(t_end):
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
    d = (1e-3 * np.exp(4.0 * TS) * np.cos(30.0 * TS))[:, None]
    valid = TS <= TS[np.argmax(np.abs(d[:, 0]) >= 2e-3)]  # up to the first sample beyond the gap
    m = compute_metrics(TS, d, valid, 30.0, 2e-3).as_dict()
    assert m["status"] == "reached_gap" and m["verdict"] == "unstable" and m["t_final"] < 2 * WINDOW
    assert m["final_amplitude"] is None and m["growth_rate"] is None and m["sync_amplitude"] is None


@pytest.mark.parametrize("where", ["sample", "clearance", "sync_freq"])
def test_nonfinite_inputs_are_never_stable(where):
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
    m = compute_metrics(TS, _decay(TS), np.ones_like(TS, bool), 0.0, 2e-3)
    assert m.status_name == "ok" and m.as_dict()["sync_amplitude"] is None


def test_accumulator_flags_and_grid_dicts():
    dt, spb = 5e-4, 100
    d = _decay(TS)
    acc = MetricsAccumulator.start(d[0], spb, dt, 40.0, 2e-3)
    for k in range(1, len(TS)):
        acc = acc.update(k, d[k])
        if k % spb == 0:
            acc = acc.close_bin()
    ref = compute_metrics(TS, d, np.ones_like(TS, bool), 40.0, 2e-3)
    m = acc.finish(2e-3)
    assert m.status_name == ref.status_name == "ok"
    np.testing.assert_allclose(float(m.growth_rate), float(ref.growth_rate), rtol=1e-9)
    assert acc.finish(2e-3, step_unstable=True).status_name == "step_unstable"
    assert acc.finish(2e-3, nonfinite=True).status_name == "nonfinite"
    # a grid of runs: arrays of names, nested lists with None
    grid = jax.tree.map(lambda *a: np.stack(a), m, acc.finish(2e-3, step_unstable=True))
    assert list(grid.verdict) == ["stable", "undetermined"] and list(grid.status_name) == ["ok", "step_unstable"]
    gd = grid.as_dict()
    assert gd["status"] == ["ok", "step_unstable"] and gd["max_displacement"][1] is None
    json.dumps(gd, allow_nan=False)
