"""Time-domain simulation of a closed loop with diffrax.

Solver choice (documented decision)
-----------------------------------
The thesis plants without amplifier lags (Jeffcott, hub) are non-stiff: their
fastest closed-loop poles are a few hundred 1/s, and the ADR gains Gp, Hp
change slowly. We integrate them with ``diffrax.Tsit5`` (explicit 5th-order
Runge-Kutta, 4th-order dense output), adaptive steps from a
``PIDController`` with ``pcoeff=0.4, icoeff=0.3`` (fewer rejected steps than
plain I-control on these oscillatory systems, SOLVER_NOTES), ``rtol=1e-8``
and ``atol=1e-12``. Displacements are O(1e-3 ... 1e-6) m, so the absolute
tolerance must sit far below a micrometre; at these settings the Jeffcott
results agree with the matrix exponential to ~1e-9 relative (tests). Stiff
plants (the flexible shaft with its amplifier poles near -1.8e4 1/s) need a
different stepping scheme; :class:`SolverSettings` takes any diffrax solver.

Runs that reach the clearance are stopped by a ``diffrax.Event`` (their
verdict is known); samples after the stop are marked invalid, never NaN.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ._validate import check_finite, check_positive
from .loop import ClosedLoop
from .metrics import Metrics, compute_metrics


class SolverSettings(eqx.Module):
    """How the augmented ODE is integrated.

    Parameters
    ----------
    solver : a diffrax solver (default Tsit5).
    rtol, atol : step-size controller tolerances (atol in the state's SI units).
    pcoeff, icoeff : PID step-size coefficients.
    max_steps : upper bound on solver steps.
    sample_rate : samples per second of the saved time series (Hz); metrics use them.
    stop_at_clearance : stop a run once a displacement reaches the clearance.
    adjoint : diffrax adjoint for gradients (default ``RecursiveCheckpointAdjoint``).
    """

    solver: diffrax.AbstractSolver = diffrax.Tsit5()
    rtol: float = eqx.field(static=True, default=1e-8)
    atol: float = eqx.field(static=True, default=1e-12)
    pcoeff: float = eqx.field(static=True, default=0.4)
    icoeff: float = eqx.field(static=True, default=0.3)
    max_steps: int = eqx.field(static=True, default=500_000)
    sample_rate: float = eqx.field(static=True, default=2000.0)
    stop_at_clearance: bool = eqx.field(static=True, default=True)
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint()

    def __check_init__(self):
        for name in ("rtol", "atol", "sample_rate"):
            check_positive(f"SolverSettings.{name}", getattr(self, name))
        if int(self.max_steps) < 1:
            raise ValueError(f"SolverSettings.max_steps must be >= 1, got {self.max_steps}")


class SimulationResult(eqx.Module):
    """One run (or a grid of runs, with leading batch axes on every array).

    Attributes
    ----------
    ts : (N,) sample times, s.
    states : (N, n_states) plant states at ``ts`` (held at the stop state after a stop).
    controller_states : pytree of controller states at ``ts`` (e.g. ADRState with Gp (N, m, p)).
    displacements : (N, k) displacement signals, m, labelled by ``labels``.
    valid : (N,) bool, samples inside the integrated interval.
    metrics : :class:`rotorjax.Metrics`.
    stopped : bool, the run reached the clearance and was stopped early.
    steps : number of accepted solver steps.
    success : bool, the solver finished (or stopped on the clearance event).
    """

    ts: Float[Array, "... N"]
    states: Float[Array, "... N n"]
    controller_states: object
    displacements: Float[Array, "... N k"]
    valid: Bool[Array, "... N"]
    metrics: Metrics
    stopped: Bool[Array, "..."]
    steps: Array
    success: Bool[Array, "..."]
    labels: tuple[str, ...] = eqx.field(static=True)


def default_initial_state(plant):
    """The plant's default initial state, ``plant.default_state()`` (n_states,): the
    listings' starts, e.g. (0.5e-3, -1.2e-3) m at rest for the Jeffcott rotor
    (jeff_fixed.m), flexhub10.m's and Model.m's for the hub and the shaft."""
    return jnp.asarray(plant.default_state(), dtype=float)


def _check_run(loop, x0, t_end):
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"simulate expects a ClosedLoop, got {type(loop).__name__}")
    check_positive("t_end", t_end)
    check_finite("initial state x0", x0)


def simulate(
    loop: ClosedLoop,
    x0=None,
    t_end: float = 5.0,
    settings: SolverSettings = SolverSettings(),
) -> SimulationResult:
    """Integrate the augmented closed-loop ODE from ``t = 0`` to ``t_end``.

    Parameters
    ----------
    loop : :class:`ClosedLoop` (plant + controller).
    x0 : (n_states,) plant initial state in SI units; default
        :func:`default_initial_state`. Controller states start at their
        ``init_state`` (zero gains for ADR).
    t_end : end time, s (> 0, static: a grid shares one ``t_end``).
    settings : :class:`SolverSettings`.

    Returns
    -------
    :class:`SimulationResult` with metrics and the verdict.

    The function is pure and traceable: ``jax.vmap`` over a batch of loops
    (see :func:`rotorjax.sweep`) and ``jax.grad`` of any metric work.
    """
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    _check_run(loop, x0, t_end)
    t_end = float(t_end)
    n = int(round(t_end * settings.sample_rate))
    ts = jnp.linspace(0.0, t_end, n + 1)
    y0 = loop.initial_state(x0)
    plant = loop.plant

    event = None
    if settings.stop_at_clearance:

        def cond(t, y, args, **kwargs):
            return jnp.max(jnp.abs(plant.displacements(y[0]))) >= plant.clearance

        event = diffrax.Event(cond)

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(loop.vector_field),
        settings.solver,
        t0=0.0,
        t1=t_end,
        dt0=None,
        y0=y0,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(
            rtol=settings.rtol, atol=settings.atol, pcoeff=settings.pcoeff, icoeff=settings.icoeff
        ),
        event=event,
        max_steps=settings.max_steps,
        adjoint=settings.adjoint,
        throw=False,
    )
    (xs, cs), (x_end, c_end) = sol.ys
    x_end = x_end[0]
    t_stop = sol.ts[1][0]
    valid = ts <= t_stop
    xs = jnp.where(valid[:, None], xs, x_end)
    cs = jax.tree.map(
        lambda a, e: jnp.where(valid.reshape((-1,) + (1,) * (a.ndim - 1)), a, e[0]), cs, c_end
    )
    disp = jax.vmap(plant.displacements)(xs)
    # Include the stop state itself, so a run stopped at the clearance shows it.
    ts_m = jnp.concatenate([ts, t_stop[None]])
    disp_m = jnp.concatenate([disp, plant.displacements(x_end)[None]])
    valid_m = jnp.concatenate([valid, jnp.array([True])])
    metrics = compute_metrics(ts_m, disp_m, valid_m, plant.synchronous_frequency, plant.clearance)
    stopped = sol.result == diffrax.RESULTS.event_occurred
    success = (sol.result == diffrax.RESULTS.successful) | stopped
    return SimulationResult(
        ts=ts,
        states=xs,
        controller_states=cs,
        displacements=disp,
        valid=valid,
        metrics=metrics,
        stopped=stopped,
        steps=sol.stats["num_accepted_steps"],
        success=success,
        labels=plant.displacement_labels,
    )
