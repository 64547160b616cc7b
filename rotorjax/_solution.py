"""One integrator interface and one solution type for every way a closed loop is run.

    solution = integrator.run(loop, x0, t_end, save_series)

- :class:`rotorjax.SolverSettings`: adaptive diffrax (the accurate reference; saves the
  sampled series always);
- :class:`rotorjax.ETDRK4`: the fixed-step exponential integrator (metrics streamed, series
  on request), the one sweeps, tuning and reproduce batch.

A sampled-data (digital controller) mode plugs in as a third :class:`AbstractIntegrator`:
a fixed sample period, the control held over it, discrete controller updates, returning the
same :class:`Solution`. Generic code (``simulate``, ``sweep``, ``reproduce``) calls only
``run``, ``describe`` and ``batched``; it never asks which integrator it holds.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._validate import check_finite, check_positive
from .metrics import BIN, STATUS, Metrics, _format_value, _has_tracer


class Solution(eqx.Module):
    """Outcome of one run (or of a grid of runs: leading batch axes on every array).

    Attributes
    ----------
    metrics : :class:`rotorjax.Metrics` (status and verdict included).
    stopped : bool, the run reached the clearance and was stopped (frozen) there.
    steps : int, accepted steps.
    final_state : (n_states,) plant state at ``metrics.t_final`` (the stop state of a stopped run).
    final_controller_state : controller state pytree at ``metrics.t_final``.
    dt_suggested : s, the step to rerun a fixed-step run with where ``metrics.status`` is
        ``step_unstable`` (:mod:`rotorjax.etd`, "Step guard"); NaN elsewhere and for adaptive runs.
    step_error : the largest embedded error estimate of a fixed-step run (a fraction of the
        clearance); NaN for adaptive runs.
    ts : (N,) sample times, s (None where the series was not saved).
    displacements : (N, k) displacement signals at ``ts``, m, named by ``labels`` (None if not saved;
        held at the stop value after a stop).
    valid : (N,) bool, samples inside the integrated interval (None if not saved).
    states : (N, n_states) plant states at ``ts`` (adaptive runs; None otherwise).
    controller_states : controller-state pytree at ``ts`` (adaptive runs; None otherwise).
    outputs : a fixed-step run's per-step samples of a caller's ``outputs(t, x, c)``
        (:func:`rotorjax.etd.run`; None where none were asked for).
    t_stop : s, when the run reached the clearance, interpolated inside the crossing step
        (differentiable), or ``t_end`` for a run that did not (None where not computed).
    labels : names of the displacement signals (static).
    """

    metrics: Metrics
    stopped: Bool[Array, "..."]
    steps: Array
    final_state: Float[Array, "... n"]
    final_controller_state: object
    dt_suggested: Float[Array, "..."]
    step_error: Float[Array, "..."]
    ts: Float[Array, "... N"] | None = None
    displacements: Float[Array, "... N k"] | None = None
    valid: Bool[Array, "... N"] | None = None
    states: Float[Array, "... N n"] | None = None
    controller_states: object = None
    outputs: object = None
    t_stop: Float[Array, "..."] | None = None
    labels: tuple[str, ...] = eqx.field(static=True, default=())

    def __repr__(self) -> str:
        """The metrics (values, not array placeholders), how the run ended, and the shapes of the
        saved series; traced solutions print as array shapes."""
        if _has_tracer(self):
            return eqx.tree_pformat(self)
        shape = np.shape(self.metrics.status)
        if shape == ():
            t_final = _format_value(self.metrics.t_final, "s")
            end = (f"stopped at the clearance at t = {t_final}" if bool(np.asarray(self.stopped))
                   else f"ran to t = {t_final}")
            head = f"Solution({end}, {int(np.asarray(self.steps))} steps"
        else:
            head = f"Solution(grid of shape {shape}, {int(np.sum(np.asarray(self.stopped)))} stopped at the clearance"
        series = ("no saved series" if self.ts is None
                  else f"series: ts {np.shape(self.ts)}, displacements {np.shape(self.displacements)} of {self.labels}")
        metrics = "\n  ".join(repr(self.metrics).splitlines())
        return f"{head}, {series},\n  metrics={metrics})"

    @property
    def success(self):
        """The integrator finished the run (or stopped it at the clearance): status is neither
        ``max_steps`` nor ``nonfinite``. A bool, or an array of a grid's shape."""
        s = self.metrics.status
        return (s != STATUS["max_steps"]) & (s != STATUS["nonfinite"])


class AbstractIntegrator(eqx.Module):
    """How a :class:`rotorjax.ClosedLoop` is integrated: one method, :meth:`run`.

    Subclasses are settings objects (frozen, hashable: static arguments of ``jit``)."""

    batched: ClassVar[bool] = False
    """Whether many runs of one loop structure are best run as one ``jax.vmap`` (fixed-step
    integrators: every member takes the same steps) or one at a time (adaptive ones)."""

    rows: ClassVar[bool] = False
    """Whether :meth:`run`'s step loop goes through :func:`rotorjax._rows.scan`, so that a sweep in
    a process where batches run as rows (:func:`rotorjax._rows.enabled`) evaluates it so. Such a
    sweep then takes :data:`rotorjax._devices.BATCH_SIZE_ROWS` points per batch and compiles a
    small loop's arrays in as constants (``rotorjax.sweep._Constants``), whose known numbers the
    rows fold."""

    @abc.abstractmethod
    def run(self, loop, x0, t_end: float, save_series: bool = False) -> Solution:
        """Integrate ``loop`` from the plant state ``x0`` (n_states,), SI units, over ``[0, t_end]``
        (s, static). ``save_series``: also return the sampled displacements (integrators that
        always keep them ignore it). Pure and traceable (``jax.vmap``, ``jax.grad``)."""

    @abc.abstractmethod
    def describe(self) -> str:
        """One line for reports: the method and its settings."""

    def refined(self):
        """The same integrator with its discretisation halved, for a check that a result does
        not depend on it (tuning), or None where there is nothing to refine (adaptive steps;
        the sampled-data loop, whose sample interval is part of the physics). Fixed-step
        integrators also take ``run(..., outputs=f, checkpoint=bool)``: per-step samples of
        ``f(t, x, c)`` into :attr:`Solution.outputs` and ``jax.checkpoint`` per bin."""
        return None


def _tracing() -> bool:
    """Whether a JAX transformation (jit, vmap, grad, ...) is tracing the caller."""
    try:
        from jax._src import core

        return not core.trace_state_clean()
    except (ImportError, AttributeError):  # private API moved: treat every call as traced
        return True


def compiled_when_eager(fn):
    """``fn`` (a run of a fixed-step integrator) compiled as a whole (``equinox.filter_jit``:
    arrays traced, other leaves static) when it is called outside any JAX transformation, and
    inlined into the caller's trace otherwise (a sweep's ``vmap``, tuning's ``grad``).

    Called eagerly, the run would otherwise dispatch its set-up (matrix exponentials, tables)
    operation by operation and compile its loops one by one, several times slower
    (docs/benchmarks.md).
    """
    compiled = eqx.filter_jit(fn)

    @functools.wraps(fn)
    def run(*args, **kwargs):
        return fn(*args, **kwargs) if _tracing() else compiled(*args, **kwargs)

    return run


def no_value(like):
    """A NaN of ``like``'s dtype (a field a solution of this integrator does not have)."""
    return jnp.full((), jnp.nan, dtype=jnp.result_type(like, float))


def onto_gap(plant, x, c, x1, c1):
    """A step ``(x, c) -> (x1, c1)`` that crosses the clearance, ended on it.

    The state is interpolated linearly inside the step to where max|d| reaches the
    clearance (an unstable run with a large Gp can otherwise jump to absurd
    amplitudes in one step), then scaled onto the gap (max|d| = clearance
    (1 + 1e-12), so that the verdict's ``max|d| >= clearance`` holds); the stop time
    stays the step's end. Returns ``(x1, c1, hit, s)``, unchanged where not ``hit``;
    ``s`` in [0, 1] is the fraction of the step at the crossing (1 where not ``hit``),
    so the crossing time ``(k + s) dt`` is differentiable (the tuning's touchdown term).
    """
    r0 = jnp.max(jnp.abs(plant.displacements(x)))
    r1 = jnp.max(jnp.abs(plant.displacements(x1)))
    hit = r1 >= plant.clearance
    # safe denominators (where-inside-where): no inf/NaN in the value or the gradient
    cross = hit & (r1 > r0)
    s = jnp.where(cross, jnp.clip((plant.clearance - r0) / jnp.where(cross, r1 - r0, 1.0), 0.0, 1.0),
                  jnp.where(hit, 0.0, 1.0))
    xs = x + s * (x1 - x)
    rs = jnp.max(jnp.abs(plant.displacements(xs)))
    ok = hit & (rs > 0)
    x1 = jnp.where(ok, xs * (plant.clearance * (1.0 + 1e-12) / jnp.where(ok, rs, 1.0)), jnp.where(hit, xs, x1))
    c1 = jax.tree.map(lambda a, b: a + s * (b - a), c, c1)
    return x1, c1, hit, s


def held(take, new, old):
    """``new`` where ``take`` (a bool, or one per run under ``vmap``), ``old`` elsewhere, leaf by
    leaf of two pytrees of one structure: a step a run does not take leaves it as it was."""
    return jax.tree.map(lambda a, b: jnp.where(take, a, b), new, old)


def fixed_steps(t_end: float, x0, h: float, per_bin: int, mode: str) -> int:
    """The number of steps of ``h`` s in ``[0, t_end]`` of a fixed-step run, after checking
    ``t_end`` (s, > 0, a whole multiple of the metrics' bin of ``per_bin`` steps) and ``x0``
    (finite); ``mode`` names the integrator in the ValueError (``"for ETDRK4"``)."""
    check_positive("t_end", t_end)
    check_finite("initial state x0", x0)
    n = int(round(float(t_end) / h))
    if abs(n * h - float(t_end)) > 1e-9 * float(t_end) or n % per_bin:
        raise ValueError(f"t_end = {t_end} s must be a whole multiple of {BIN} s {mode} (the metrics' bins)")
    return n


def checked_step(plant, stop_at_clearance: bool, x, c, x1, c1):
    """A step ``(x, c) -> (x1, c1)`` of a fixed-step run checked: ``(x1, c1, hit, frac, finite)``,
    ``finite`` whether the new state (plant and controller) is finite; with ``stop_at_clearance``
    a step that reaches the clearance ended on it (:func:`onto_gap`: ``hit``, and ``frac`` the
    fraction of the step at the crossing), otherwise ``hit`` False and ``frac`` 1."""
    finite = jnp.all(jnp.isfinite(x1))
    for leaf in jax.tree.leaves(c1):
        finite = finite & jnp.all(jnp.isfinite(leaf))
    if stop_at_clearance:
        x1, c1, hit, frac = onto_gap(plant, x, c, x1, c1)
    else:
        hit, frac = jnp.asarray(False), jnp.asarray(1.0, dtype=x.dtype)
    return x1, c1, hit, frac, finite


class StepCarry(eqx.Module):
    """What a fixed-step run (:func:`rotorjax.etd.run`, :func:`rotorjax.sampled.run`) carries from
    one step to the next, per run (under ``jax.vmap`` every leaf has the batch as leading axis).

    A field an integrator does not keep is None (no leaf). A run that has stopped, was refused
    or is no longer finite (:attr:`frozen`) takes no more steps: every field stays as it is.

    Attributes
    ----------
    k : int, steps taken; the run is at ``t = k h``.
    x : (n_states,) plant state, SI units.
    c : controller state pytree.
    acc : :class:`rotorjax.metrics.MetricsAccumulator` updated at every step (sampled runs;
        ETDRK4 runs update theirs per bin, outside the steps' carry).
    q_prev : (n_positions,) m, the measured positions of the last sample (sampled runs: the
        backward-difference velocities).
    ubuf : (delay, n_inputs) the commands computed but not yet applied (sampled runs'
        computation delay; zero rows for no delay).
    out : the last taken step's sample of the caller's ``outputs(t, x, c)`` (None: none asked).
    t_stop : s, when the run reached the clearance, interpolated inside the crossing step;
        ``t_end`` until it does.
    stopped : bool, the run reached the clearance and is frozen there.
    refused : bool, the step guard refused a step (ETDRK4, status ``step_unstable``).
    bad : bool, a step's new state was not finite (status ``nonfinite``).
    err_max : the largest step error estimate ``eps_n`` of the steps tried (ETDRK4), a fraction of
        ``max(clearance, max|d|)``.
    touched : bool, the retainer was touched (ETDRK4; False for a plant without a retainer).
    """

    k: Array
    x: Float[Array, " n"]
    c: object
    acc: object = None
    q_prev: Float[Array, " p"] | None = None
    ubuf: Float[Array, "delay m"] | None = None
    out: object = None
    t_stop: Float[Array, ""] | None = None
    stopped: Bool[Array, ""] | None = None
    refused: Bool[Array, ""] | None = None
    bad: Bool[Array, ""] | None = None
    err_max: Float[Array, ""] | None = None
    touched: Bool[Array, ""] | None = None

    @classmethod
    def start(cls, x, c, t_stop, out=None, acc=None, q_prev=None, ubuf=None, guarded: bool = False,
              touched=None) -> "StepCarry":
        """The carry of a run at ``t = 0`` from the state ``x``, ``c``: no step taken, ``t_stop``
        (s, the run's end until it reaches the clearance), not stopped, not bad; with ``guarded``
        (a step guard, ETDRK4) also not refused, ``err_max`` 0 and ``touched`` (default False).
        The counters and flags are numpy numbers, not traced values: a number known when the
        program is traced stays known to a sweep's row evaluation (:mod:`rotorjax._rows`)."""
        false = np.asarray(False)
        if guarded and touched is None:
            touched = false
        return cls(k=np.asarray(0), x=x, c=c, acc=acc, q_prev=q_prev, ubuf=ubuf, out=out,
                   t_stop=np.asarray(t_stop, dtype=x.dtype), stopped=false, refused=false if guarded else None,
                   bad=false, err_max=np.zeros((), dtype=x.dtype) if guarded else None, touched=touched)

    @property
    def frozen(self):
        """bool: the run takes no more steps (stopped at the clearance, refused, not finite)."""
        done = self.stopped if self.refused is None else self.stopped | self.refused
        return done | self.bad

    def advanced(self, take, x1, c1, hit, t_hit, nonfinite, t_next, outputs):
        """The carry after a step to ``(x1, c1)`` that the run takes where ``take``: one more
        step, the new state, ``outputs(t_next, x1, c1)`` sampled (``outputs`` None: none),
        ``t_stop = t_hit`` (s) where the step reached the clearance (``hit``), and the run
        marked not finite where ``nonfinite``. Where not ``take`` everything stays as it was
        (``nonfinite`` aside). Returns the new carry; integrator-specific fields unchanged."""
        x1, c1 = held(take, (x1, c1), (self.x, self.c))
        out1 = self.out if outputs is None else held(take, outputs(t_next, x1, c1), self.out)
        return dataclasses.replace(
            self, k=jnp.where(take, self.k + 1, self.k), x=x1, c=c1, out=out1,
            t_stop=jnp.where(take & hit, t_hit, self.t_stop), stopped=self.stopped | (take & hit),
            bad=self.bad | nonfinite)


def fixed_step_solution(plant, carry: StepCarry, metrics, h: float, n_steps: int, disp0, ds, outs,
                        out0, dt_suggested, step_error) -> Solution:
    """The :class:`Solution` of a fixed-step run of ``n_steps`` steps of ``h`` s from its last
    carry. ``disp0`` (k,) the start's displacements and ``ds`` (bins, steps per bin, k) the
    steps' (None: series not saved); ``outs`` the steps' samples of ``outputs`` (leading axes
    bins, steps per bin) after ``out0``, the start's (None: none asked)."""
    series = ts = valid = sampled = None
    if ds is not None:
        series = jnp.concatenate([disp0[None], ds.reshape(-1, ds.shape[-1])], axis=0)
        ts = jnp.arange(n_steps + 1, dtype=carry.x.dtype) * h
        valid = ts <= carry.k.astype(carry.x.dtype) * h + 0.5 * h
    if out0 is not None:
        sampled = jax.tree.map(lambda a0, a: jnp.concatenate([a0[None], a.reshape(-1, *a.shape[2:])], axis=0),
                               out0, outs)
    return Solution(
        metrics=metrics, final_state=carry.x, final_controller_state=carry.c, stopped=carry.stopped,
        steps=carry.k, dt_suggested=dt_suggested, step_error=step_error, displacements=series, ts=ts,
        valid=valid, outputs=sampled, t_stop=carry.t_stop, labels=plant.displacement_labels,
    )
