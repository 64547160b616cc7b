"""rotorjax.metrics' definitions written out in numpy: the independent reference of the metrics
tests (test_metrics, test_etd). The constants are typed in from the definitions, not imported."""

import numpy as np

SETTLE, WINDOW = 0.05, 0.5  # 5 % settling band, 0.5 s windows


def numpy_metrics(ts, d, w):
    """For a run that reaches t_end: max r, final amplitude E2, growth ln(E2/E1)/W, the
    least-squares synchronous amplitude over the last second, the last exit from 5 % of r(0)
    (and whether it is before T - W). ``ts`` (N,) s, ``d`` (N, k) m, ``w`` rad/s."""
    r = np.abs(d).max(axis=1)
    T = ts[-1]
    e2, e1 = r[ts > T - WINDOW].max(), r[(ts > T - 2 * WINDOW) & (ts <= T - WINDOW)].max()
    fit = ts > T - 2 * WINDOW
    basis = np.stack([np.sin(w * ts[fit]), np.cos(w * ts[fit]), np.ones(fit.sum())], axis=1)
    coef = np.linalg.lstsq(basis, d[fit], rcond=None)[0]
    out = r > SETTLE * r[0]
    settling = ts[out].max() if out.any() else 0.0
    return dict(max_displacement=r.max(), final_amplitude=e2, growth_rate=np.log(e2 / e1) / WINDOW,
                sync_amplitude=np.hypot(coef[0], coef[1]).max(), settling_time=settling,
                settled=bool(settling <= T - WINDOW))
