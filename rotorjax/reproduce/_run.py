"""Running a study's jobs: loops that share a pytree structure are stacked and run as one
vmapped, compiled ETDRK4 program; the diffrax reference runs one jitted loop at a time."""

from __future__ import annotations

import time
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _programs
from ..loop import ClosedLoop
from ..metrics import STATUS_NAMES, Metrics
from ..simulate import SolverSettings, simulate_compiled
from ._select import _all_names


@dataclass
class _Outcome:
    """One finished run: the fields of a single-run :class:`rotorjax.SimulationResult` that the
    report and :func:`rotorjax.plotting.plot_time_series` read.

    ``ts`` (N,) s; ``displacements`` (N, k) m, named by ``labels``; ``valid`` (N,) samples inside
    the run; ``metrics`` the run's :class:`rotorjax.Metrics` (numpy scalars); ``values`` the same
    metrics as Python scalars (:func:`_metrics_dict`); ``stopped``: the run reached the air gap;
    ``finite``: no NaN or inf where it matters; ``controller_states`` None (not kept).
    """

    metrics: Metrics
    values: dict
    ts: np.ndarray
    displacements: np.ndarray
    valid: np.ndarray
    labels: tuple
    stopped: bool
    solver: str | None = None
    controller_states: object = None
    """The controller's saved states: not kept by the study (its figures show the displacements)."""


@dataclass
class _Job:
    """One run to do: ``key`` = (scenario, model, preset, "run" or "no_hp"), the loop, the initial
    state ``x0`` (n_states,) and the horizon ``t_end``, s."""

    key: tuple
    loop: ClosedLoop
    x0: np.ndarray
    t_end: float


_METRIC_NAMES = ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate", "unstable", "t_final",
                 "settling_time", "settled", "determined")


def _metrics_dict(m: Metrics) -> dict:
    """The scalar metrics of one run as Python floats and bools (NaN where undefined), with
    ``status`` its name (:data:`rotorjax.metrics.STATUS_NAMES`)."""
    out = {k: np.asarray(getattr(m, k)).item() for k in _METRIC_NAMES}
    out["status"] = STATUS_NAMES[int(np.asarray(m.status))]
    return out


def _structure_key(job: _Job):
    leaves, treedef = jax.tree.flatten(job.loop)
    return (treedef, tuple((np.shape(a), np.asarray(a).dtype.str) for a in leaves), job.t_end)


def _batch_program(loops, x0s, t_end, settings):
    return jax.vmap(lambda lp, x: settings.run(lp, x, t_end, True))(loops, x0s)


_batch_traced = eqx.filter_jit(_batch_program)


def _batch(loops, x0s, t_end, settings):
    """The group's runs: the program stored by an earlier study where the cache is on
    (:func:`rotorjax._programs.stored`), else traced."""
    args = (loops, x0s, t_end, settings)
    program = _programs.stored("reproduce.batch", _batch_program, args)
    return (_batch_traced if program is None else program)(*args)


def _run_group_batched(jobs, settings) -> list[_Outcome]:
    """One vmapped program for jobs of one loop structure (integrators with ``batched``)."""
    loops = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, dtype=float) for x in xs]), *[j.loop for j in jobs])
    x0s = jnp.stack([jnp.asarray(j.x0, dtype=float) for j in jobs])
    res = _batch(loops, x0s, float(jobs[0].t_end), settings)
    disp, ts, valid = np.asarray(res.displacements), np.asarray(res.ts), np.asarray(res.valid)
    stopped = np.asarray(res.stopped)
    metrics = jax.tree.map(np.asarray, res.metrics)
    out = []
    for i, j in enumerate(jobs):
        mi = jax.tree.map(lambda a: a[i], metrics)
        out.append(_Outcome(mi, _metrics_dict(mi), ts[i], disp[i], valid[i], j.loop.plant.displacement_labels,
                            bool(stopped[i])))
    return out


def _run_group_each(jobs, settings, solver: str | None = None) -> list[_Outcome]:
    """The jobs one jitted run at a time (adaptive integrators); ``solver``: the rows' note."""
    out = []
    for j in jobs:
        r = simulate_compiled(j.loop, jnp.asarray(j.x0, dtype=float), float(j.t_end), settings)
        metrics = jax.tree.map(np.asarray, r.metrics)
        out.append(_Outcome(metrics, _metrics_dict(metrics), np.asarray(r.ts), np.asarray(r.displacements),
                            np.asarray(r.valid), j.loop.plant.displacement_labels, bool(r.stopped), solver))
    return out


RERUN_SETTINGS = SolverSettings()
"""The adaptive reference (diffrax Tsit5, rtol 1e-8, atol 1e-12) a study falls back to for a run
whose fixed ETDRK4 step the step guard refused (status ``step_unstable``)."""


def _run_jobs(jobs, settings, progress, done0, total, t0) -> dict:
    """Run ``jobs`` grouped by loop structure (one compiled program per group); ``{job.key: _Outcome}``.

    ``progress(done, total, message)`` (or None) hears of each group, counting on from ``done0``;
    ``t0``: the study's start (``time.perf_counter()``, s). Runs whose fixed ETDRK4 step is
    refused (status ``step_unstable``) are rerun with :data:`RERUN_SETTINGS`; a run that is still
    not determined (``nonfinite``, ``max_steps``) keeps its status and verdict ``undetermined``.
    """
    groups: dict = {}
    for j in jobs:
        groups.setdefault(_structure_key(j), []).append(j)
    results = {}
    done = done0
    runner = _run_group_batched if settings.batched else _run_group_each
    for gi, group in enumerate(groups.values()):
        order = _all_names()
        names = sorted({j.key[0] for j in group}, key=order.index)
        label = f"{group[0].key[1]} batch {gi + 1}/{len(groups)}: {len(group)} runs ({names[0]}..{names[-1]})"
        if progress is not None:
            progress(done, total, "running " + label)
        outcomes = runner(group, settings)
        refused = [k for k, o in enumerate(outcomes) if o.values["status"] == "step_unstable"]
        if refused:
            # a numerical failure is never a verdict: rerun with the adaptive reference
            note = "diffrax Tsit5 (the fixed ETDRK4 step was refused by the step guard)"
            if progress is not None:
                progress(done, total, f"rerunning {len(refused)} run(s) of {label} with diffrax: "
                                      "ETDRK4 step refused")
            for k, o in zip(refused, _run_group_each([group[k] for k in refused], RERUN_SETTINGS, note)):
                outcomes[k] = o
        for j, o in zip(group, outcomes):
            results[j.key] = o
        done += len(group)
        if progress is not None:
            progress(done, total, f"done {label} at {time.perf_counter() - t0:.0f} s")
    return results


def _solver_text(settings) -> str:
    """The report's one-line description of the solver ``settings`` (any integrator)."""
    how = ("runs of one loop structure batched with jax.vmap" if settings.batched else "one jitted run at a time")
    return (f"{settings.describe()}; {how}; a stop at the air gap is dated to the crossing; runs whose fixed "
            "step the step guard refused are rerun with diffrax Tsit5 (rtol 1e-8)")
