"""Sensitivities: derivatives of a metric of one run (:data:`METRICS`) w.r.t. plant or controller parameters."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import etd
from ._objective import D_REF, Objective, terms_from_series
from ._parameters import OBSERVER_POLES, _check_name, get_tunable, set_tunable
from ._trajectory import trajectory


def _final_window(disp, dt, window=0.5):
    n = int(round(window / dt))
    return disp[-n:]


def _sync_amplitude(disp, dt, w):
    """metrics.py's synchronous fit over the last second (a sin + b cos + c per signal), largest hypot(a, b)."""
    n = int(round(2 * 0.5 / dt))
    t = jnp.arange(disp.shape[0] - n, disp.shape[0]) * dt
    basis = jnp.stack([jnp.sin(w * t), jnp.cos(w * t), jnp.ones_like(t)], axis=-1)
    coef = jnp.linalg.solve(basis.T @ basis, basis.T @ disp[-n:])
    return jnp.max(jnp.hypot(coef[0], coef[1]))


P_SMOOTH = 32
"""Exponent of the smooth maximum of ``final_amplitude`` (sensitivities)."""


METRICS = {
    "mean_square": "time mean of |d|^2 over the run, (1 mm)^2 units (the objective's displacement term)",
    "objective": "the tuning objective J with the default weights (module docstring)",
    "sync_amplitude": "synchronous amplitude over the last second (metrics.py's fit), m; the max over signals is "
                      "exact (differentiable where no two signals tie)",
    "final_amplitude": f"smooth final amplitude: the L^{P_SMOOTH} mean of the displacements over the last 0.5 s, m "
                       "(below the sampled max, by 6 % for a sinusoid; differentiable everywhere)",
    "onset_speed": "onset speed of instability of the non-adaptive loop, rad/s (implicit function theorem, "
                   "rotorjax.analysis.onset_sensitivity; needs a speed grid)",
}


def metric_values(loop, metrics, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(),
                  objective: Objective = Objective()):
    """Differentiable values of several ``metrics`` (:data:`METRICS`, not ``onset_speed``) of ONE
    ETDRK4 run: a 1-d array in the order given."""
    for metric in metrics:
        if metric not in METRICS or metric == "onset_speed":
            raise ValueError(f"unknown metric {metric!r}; known: {', '.join(m for m in METRICS if m != 'onset_speed')}")
        need = 1.0 if metric == "sync_amplitude" else (0.5 if metric == "final_amplitude" else 0.0)
        if t_end < need - 1e-12:
            raise ValueError(f"metric {metric} needs t_end >= {need:g} s (its fit/window), got {t_end}")
    disp, cur, t_stop = trajectory(loop, x0, t_end, settings, objective.checkpoint)
    out = []
    for metric in metrics:
        if metric == "mean_square":
            out.append(jnp.mean(jnp.sum(disp**2, axis=-1)) / D_REF**2)
        elif metric == "objective":
            out.append(terms_from_series(disp, cur, loop.plant, objective, settings.dt, t_stop)["total"])
        elif metric == "sync_amplitude":
            out.append(_sync_amplitude(disp, float(settings.dt), loop.plant.synchronous_frequency))
        else:
            tail = _final_window(disp, float(settings.dt))
            scale = jnp.max(jnp.abs(jax.lax.stop_gradient(tail))) + 1e-300  # exact rescaling, no under/overflow
            out.append(scale * jnp.mean((tail / scale) ** P_SMOOTH) ** (1.0 / P_SMOOTH))
    return jnp.stack(out)


def metric_value(loop, metric: str, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(),
                 objective: Objective = Objective()):
    """Differentiable value of ``metric`` (:data:`METRICS`, not ``onset_speed``) of one ETDRK4 run."""
    return metric_values(loop, (metric,), x0, t_end, settings, objective)[0]


@dataclass(frozen=True)
class SensitivityResult:
    """``value`` of ``metric`` and ``derivatives`` {parameter name: d metric / d parameter}
    (units: metric units per parameter unit, the parameter as stored on the loop; for
    ``onset_speed`` lists, one entry per onset speed in ``values``)."""

    metric: str
    value: object
    derivatives: dict


def sensitivity(loop, metric: str, params, x0=None, t_end: float = 5.0, settings: etd.ETDRK4 = etd.ETDRK4(),
                *, omegas=None, objective: Objective = Objective()) -> SensitivityResult:
    """d(metric)/d(parameter) of one run for one or more plant or controller parameters.

    Parameters
    ----------
    loop : closed loop. metric : a key of :data:`METRICS`.
    params : a name or names (:func:`tunable_names`; scalar parameters only, e.g. ``cH``, ``ci``, ``dG``).
    x0 : plant initial state (default: the plant's default). t_end : s (multiple of 0.05 s).
    settings : :class:`rotorjax.ETDRK4` (``stop_at_clearance=False`` for runs that leave the gap).
    omegas : ascending speed grid bracketing the onset, rad/s (``onset_speed`` only).
    objective : weights of ``metric="objective"``.

    Reverse mode through :func:`trajectory` (one forward and one backward pass for all
    parameters); ``onset_speed`` uses :func:`rotorjax.analysis.onset_sensitivity`.
    """
    names = (params,) if isinstance(params, str) else tuple(params)
    if not names:
        raise ValueError("sensitivity: give at least one parameter")
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; known: {', '.join(METRICS)}")
    for n in names:
        _check_name(loop, n, "sensitivity")
        if n == OBSERVER_POLES or np.ndim(get_tunable(loop, n)) != 0:
            raise ValueError(f"sensitivity: {n} is not a scalar parameter")
    if metric == "onset_speed":
        from ..analysis import onset_sensitivity, onset_speeds
        from ..loop import ClosedLoop

        if omegas is None:
            raise ValueError("sensitivity: onset_speed needs a speed grid (omegas)")
        bare = ClosedLoop(loop.plant)
        plant_names = {p.name for p in loop.plant.PARAMETERS}
        for n in names:
            if n not in plant_names or n == "omega":
                raise ValueError(f"sensitivity: onset_speed depends on plant parameters only, got {n!r}")
        speeds = list(onset_speeds(bare, omegas).speeds)
        return SensitivityResult(metric, speeds, {n: [onset_sensitivity(bare, n, s) for s in speeds] for n in names})
    if x0 is None:
        from ..simulate import default_initial_state

        x0 = default_initial_state(loop.plant)
    x0 = jnp.asarray(x0, float)
    p0 = jnp.asarray([float(get_tunable(loop, n)) for n in names])

    def f(p):
        return metric_value(set_tunable(loop, dict(zip(names, p))), metric, x0, t_end, settings, objective)

    value, grad = jax.jit(jax.value_and_grad(f))(p0)
    return SensitivityResult(metric, float(value), {n: float(g) for n, g in zip(names, np.asarray(grad))})
