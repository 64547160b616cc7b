"""Forward check of a run (:func:`summarize`): the verdict, amplitudes, settling, peak current and J's terms."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import etd
from ._objective import Objective, terms_from_series
from ._trajectory import trajectory

_TRAJECTORY = jax.jit(trajectory, static_argnums=(2, 3))
# module-level, so that repeated summarize() calls on loops of one structure compile once


@dataclass(frozen=True)
class RunSummary:
    """What a before/after table shows for one forward ETDRK4 run (:func:`summarize`).

    verdict : "stable"/"unstable" (:mod:`rotorjax.metrics`). t_final : s (the stop time of a run that reached the gap).
    max_displacement, sync_amplitude : m. growth_rate : 1/s (metrics' envelope growth).
    steady_settling_time : s, settling to the run's own synchronous orbit
        (:func:`rotorjax.metrics.steady_state_settling`); ``steady_settled`` its flag.
    peak_current : A, the largest control current of any axis (:func:`control_current`).
    terms : the objective's terms over the run (dict of floats).
    """

    verdict: str
    t_final: float
    max_displacement: float
    sync_amplitude: float
    growth_rate: float
    steady_settling_time: float
    steady_settled: bool
    peak_current: float
    terms: dict

    def as_dict(self):
        return dict(self.__dict__)


def summarize(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), objective: Objective = Objective()):
    """Forward run of ``loop`` from ``x0`` over ``t_end`` s (ETDRK4, the tuning's integrator) -> :class:`RunSummary`."""
    from ..metrics import compute_metrics, steady_state_settling

    x0 = jnp.asarray(x0, float)
    disp, cur, t_stop = _TRAJECTORY(loop, x0, float(t_end), settings)
    plant = loop.plant
    ts = jnp.arange(disp.shape[0]) * float(settings.dt)
    r = jnp.max(jnp.abs(disp), axis=1)
    hit = r >= plant.clearance * (1 - 1e-9)  # a stopped run ends on the gap (etd._onto_gap)
    first = jnp.where(jnp.any(hit), jnp.argmax(hit), disp.shape[0] - 1)
    valid = jnp.arange(disp.shape[0]) <= first
    m = compute_metrics(ts, disp, valid, plant.synchronous_frequency, plant.clearance)
    st = steady_state_settling(ts, disp, valid, plant.synchronous_frequency, plant.clearance)
    terms = terms_from_series(disp, cur, plant, objective, settings.dt, t_stop)
    return RunSummary(
        verdict=str(m.verdict), t_final=float(m.t_final), max_displacement=float(m.max_displacement),
        sync_amplitude=float(m.sync_amplitude), growth_rate=float(m.growth_rate),
        steady_settling_time=float(st.time), steady_settled=bool(st.settled),
        peak_current=float(jnp.max(jnp.where(valid[:, None], jnp.abs(cur), 0.0))),
        terms={k: float(v) for k, v in terms.items()},
    )
