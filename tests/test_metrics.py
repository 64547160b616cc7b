"""Settling to the synchronous steady state (rotorjax.metrics.steady_state_settling) vs closed forms."""

import numpy as np
import pytest

import rotorjax
from rotorjax.metrics import SETTLE_FRACTION, steady_state_settling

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
