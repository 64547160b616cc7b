"""Forward check of a run (:func:`summarize`): the verdict, amplitudes, settling, peak current and J's terms."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import etd
from ._objective import Objective, terms_from_series
from ._currents import control_current


def _forward(loop, x0, t_end: float, settings: etd.ETDRK4, objective: Objective):
    """The arrays of :func:`summarize`, in one compiled program."""
    from ..metrics import steady_state_settling

    prepared = loop.prepared()
    plant = prepared.plant

    def outputs(t, x, c):
        return control_current(plant, prepared.controller.output(t, c, x, plant))

    res = settings.run(loop, x0, t_end, True, outputs=outputs)
    disp, cur, t_stop = res.displacements, res.outputs, res.t_stop
    n = res.displacements.shape[0]
    ts = jnp.arange(n) * float(settings.dt)
    valid = jnp.arange(n) <= res.steps  # the steps taken (held after a stop or a refused step)
    st = steady_state_settling(ts, res.displacements, valid, plant.synchronous_frequency, plant.clearance,
                               allow_short=settings.allow_short)
    terms = terms_from_series(disp, cur, plant, objective, settings.dt, t_stop)
    peak = jnp.max(jnp.where(valid[:, None], jnp.abs(cur), 0.0))
    return res, st, peak, terms


_FORWARD = jax.jit(_forward, static_argnums=(2, 3, 4))
# module-level, so that repeated summarize() calls on loops of one structure compile once


@dataclass(frozen=True)
class RunSummary:
    """What a before/after table shows for one forward ETDRK4 run (:func:`summarize`).

    verdict : "stable"/"unstable"/"undetermined" (:mod:`rotorjax.metrics`).
    status : the run's status name (:data:`rotorjax.metrics.STATUS_NAMES`); ``short`` as
        :class:`rotorjax.Metrics` (a run under 1 s accepted with ``allow_short``).
    t_final : s (the stop time of a run that reached the gap, or where a refused step froze it).
    max_displacement, sync_amplitude : m. growth_rate : 1/s (metrics' envelope growth);
        NaN where the run cannot define them (:mod:`rotorjax.metrics`).
    steady_settling_time : s, settling to the run's own synchronous orbit
        (:func:`rotorjax.metrics.steady_state_settling`); ``steady_settled`` its flag.
    peak_current : A, the largest control current of any axis (:func:`control_current`).
    dt_suggested : s, the step to rerun with where ``status`` is ``step_unstable`` (the step
        guard of :mod:`rotorjax.etd`), else NaN. step_error : the run's largest error estimate.
    terms : the objective's terms over the run (dict of floats).
    """

    verdict: str
    status: str
    short: bool
    t_final: float
    max_displacement: float
    sync_amplitude: float
    growth_rate: float
    steady_settling_time: float
    steady_settled: bool
    peak_current: float
    dt_suggested: float
    step_error: float
    terms: dict

    def as_dict(self):
        return dict(self.__dict__)


def summarize(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), objective: Objective = Objective()):
    """Forward run of ``loop`` from ``x0`` over ``t_end`` s (ETDRK4, the tuning's integrator) -> :class:`RunSummary`.

    The verdict, status and amplitudes are those of :func:`rotorjax.etd.run` with ``settings``
    (its step guard included, and ``settings.allow_short`` for a horizon under 1 s); the
    currents and the objective's terms come from :func:`trajectory`, as the tuning sees them.
    """
    res, st, peak, terms = _FORWARD(loop, jnp.asarray(x0, float), float(t_end), settings, objective)
    m = res.metrics
    return RunSummary(
        verdict=str(m.verdict), status=str(m.status_name), short=bool(m.short), t_final=float(m.t_final),
        max_displacement=float(m.max_displacement), sync_amplitude=float(m.sync_amplitude),
        growth_rate=float(m.growth_rate), steady_settling_time=float(st.time),
        steady_settled=bool(st.settled) and bool(m.determined) and not bool(m.unstable),
        peak_current=float(peak), dt_suggested=float(res.dt_suggested), step_error=float(res.step_error),
        terms={k: float(v) for k, v in terms.items()},
    )
