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
diffrax and optimistix are imported where a run is traced, not with this module: a
program stored by an earlier process (:mod:`rotorjax._programs`) runs without them.

Runs that reach the clearance are stopped by a ``diffrax.Event`` (their
verdict is known); samples after the stop are marked invalid, never NaN. The
event's condition is real-valued, ``max_j |d_j| - clearance`` (upward
crossings only), and a bisection root finder (optimistix) puts the stop on the
crossing inside the step, so the stop state lies on the gap and the stop time is
the crossing time: against the closed-form trajectory of the linear Jeffcott
loops of fig6.1, 6.2 and 6.6 the stop time is within 1e-9 s of the exact
crossing (measured; the tests ask for 1e-7 s). A boolean condition stops at the end of the crossing step:
there it reported max|d| 0.3 ... 2.2 % beyond the clearance, 0.2 ... 1.6 ms late.
The stop state is then scaled onto the gap, ``max|d| = clearance (1 + 1e-12)``,
as :mod:`rotorjax.etd` does, so that the verdict's ``max|d| >= clearance`` holds
whatever the root finder's last digit.

A force that is singular at the clearance (a nonlinear bearing whose clearance is its air gap:
Eq. 3.2 grows as ``1/(d - x)^2``, and a rotor pulled in reaches the pole face in finite time
with unbounded speed) makes the steps collapse before any step ends beyond the clearance, so
the event cannot fire: the solver stops on ``max_steps`` a few picometres short of the gap.
A run that gives up with ``max|d| >= clearance (1 - GAP_STALL_RTOL)`` (1e-6: 2 nm of a 2 mm
gap) is read as having reached the clearance where it gave up, status ``reached_gap``: the
displacement is on the gap to six digits, so this is what the rotor did, not a failure read
as physics; a solver that gives up further from the gap keeps ``max_steps``. The stop time
is where the steps collapsed: on the Jeffcott rotor's pull-in at 1.25 A it agrees with an
independent solution's crossing of ``1 - 1e-6`` of the gap to 1e-5 s (tests).

The run's status (:mod:`rotorjax.metrics`): ``max_steps`` where the solver gave
up, ``nonfinite`` where the vector field at the initial state, a saved state or
the stop state is not finite (e.g. a NaN parameter set through
:func:`rotorjax.set_params`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from . import _programs
from ._solution import AbstractIntegrator, Solution, no_value
from ._validate import check_finite, check_positive
from .loop import ClosedLoop
from .metrics import compute_metrics
from .plants._capabilities import HasTouchdownBearing


GAP_STALL_RTOL = 1e-6
"""A run whose steps collapse (``max_steps``) with ``max|d|`` within this fraction of the
clearance has reached the clearance (module docstring): 2 nm of a 2 mm air gap."""


class SolverSettings(AbstractIntegrator):
    """How the augmented ODE is integrated.

    Parameters
    ----------
    solver : a diffrax solver; ``None`` (the default) is ``diffrax.Tsit5()``.
    rtol, atol : step-size controller tolerances (atol in the state's SI units).
    pcoeff, icoeff : PID step-size coefficients.
    max_steps : upper bound on solver steps.
    sample_rate : samples per second of the saved time series (Hz); metrics use them.
    stop_at_clearance : stop a run once a displacement reaches the clearance.
    adjoint : diffrax adjoint for gradients; ``None`` (the default) is
        ``diffrax.RecursiveCheckpointAdjoint()``.
    allow_short : accept runs shorter than the metrics' final second (t_end < 1 s):
        status ``ok`` with ``short`` instead of ``too_short`` (:mod:`rotorjax.metrics`).
    """

    solver: object = None  # diffrax.AbstractSolver; None: Tsit5 (diffrax is imported where a run is traced)
    rtol: float = eqx.field(static=True, default=1e-8)
    atol: float = eqx.field(static=True, default=1e-12)
    pcoeff: float = eqx.field(static=True, default=0.4)
    icoeff: float = eqx.field(static=True, default=0.3)
    max_steps: int = eqx.field(static=True, default=500_000)
    sample_rate: float = eqx.field(static=True, default=2000.0)
    stop_at_clearance: bool = eqx.field(static=True, default=True)
    adjoint: object = None  # diffrax.AbstractAdjoint; None: RecursiveCheckpointAdjoint
    allow_short: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        for name in ("rtol", "atol", "sample_rate"):
            check_positive(f"SolverSettings.{name}", getattr(self, name))
        if int(self.max_steps) < 1:
            raise ValueError(f"SolverSettings.max_steps must be >= 1, got {self.max_steps}")

    def run(self, loop, x0, t_end: float, save_series: bool = True) -> Solution:
        """The adaptive diffrax run (:func:`simulate`); the sampled series is always saved."""
        return _run_diffrax(self, loop, x0, t_end)

    def describe(self) -> str:
        """``"diffrax <solver>, rtol ..., atol ..."``."""
        solver = "Tsit5" if self.solver is None else type(self.solver).__name__
        return (f"diffrax {solver}, adaptive steps (PID {self.pcoeff:g}/{self.icoeff:g}), "
                f"rtol {self.rtol:g}, atol {self.atol:g} m")


SimulationResult = Solution
"""The result of :func:`simulate`: a :class:`rotorjax.Solution`."""


def default_initial_state(plant):
    """The plant's default initial state, ``plant.default_state()`` (n_states,): the
    listings' starts, e.g. (0.5e-3, -1.2e-3) m at rest for the Jeffcott rotor
    (jeff_fixed.m), flexhub10.m's and Model.m's for the hub and the shaft."""
    return jnp.asarray(plant.default_state(), dtype=float)


def _finite_tree(tree):
    out = jnp.asarray(True)
    for leaf in jax.tree.leaves(tree):
        out = out & jnp.all(jnp.isfinite(leaf))
    return out


def _check_run(loop, x0, t_end):
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"simulate expects a ClosedLoop, got {type(loop).__name__}")
    check_positive("t_end", t_end)
    check_finite("initial state x0", x0)


def simulate(
    loop: ClosedLoop,
    x0=None,
    t_end: float = 5.0,
    settings: AbstractIntegrator = None,
) -> Solution:
    """Integrate the augmented closed-loop ODE from ``t = 0`` to ``t_end``.

    Parameters
    ----------
    loop : :class:`ClosedLoop` (plant + controller).
    x0 : (n_states,) plant initial state in SI units; default
        :func:`default_initial_state`. Controller states start at their
        ``init_state`` (zero gains for ADR).
    t_end : end time, s (> 0, static: a grid shares one ``t_end``).
    settings : the integrator (:class:`rotorjax.AbstractIntegrator`): :class:`SolverSettings`
        (adaptive diffrax, default) or :class:`rotorjax.ETDRK4` (fixed step; the series is saved).

    Returns
    -------
    :class:`rotorjax.Solution` with the sampled series, metrics and the verdict.

    The function is pure and traceable: ``jax.vmap`` over a batch of loops
    (see :func:`rotorjax.sweep`) and ``jax.grad`` of any metric work.
    """
    settings = SolverSettings() if settings is None else settings
    if not isinstance(settings, AbstractIntegrator):
        raise ValueError(f"simulate: settings must be an integrator (SolverSettings, ETDRK4), "
                         f"got {type(settings).__name__}")
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    return settings.run(loop, x0, t_end, True)


_SIMULATE = jax.jit(simulate, static_argnums=(2, 3))


def _traced_numbers(tree):
    """``tree`` with its Python numbers as JAX scalars (as ``jax.jit`` traces them: weakly typed;
    ``jax.device_put`` makes the same arrays as ``jnp.asarray`` without compiling a conversion)."""
    return jax.tree.map(lambda v: jax.device_put(v) if isinstance(v, (bool, int, float)) else v, tree)


def simulate_compiled(loop: ClosedLoop, x0, t_end: float, settings: AbstractIntegrator) -> Solution:
    """:func:`simulate` as one compiled program (``jax.jit``; ``t_end`` and ``settings`` static,
    the loop's numbers and ``x0`` (n_states,) traced), from the program stored by an earlier
    process where the compilation cache is on (:func:`rotorjax._programs.stored`: the command
    line), so that a repeated run is neither traced nor compiled again. The numbers are those of
    ``jax.jit(simulate)``."""
    x0 = jnp.asarray(x0, float)
    args = (_traced_numbers(loop), x0, float(t_end), settings)
    program = _programs.stored("simulate", simulate, args)
    if program is None:
        return _SIMULATE(loop, x0, float(t_end), settings)
    return program(*args)


def _run_diffrax(settings: "SolverSettings", loop: ClosedLoop, x0, t_end: float) -> Solution:
    """The adaptive diffrax run of :class:`SolverSettings` (see :func:`simulate`)."""
    import diffrax
    import optimistix as optx

    _check_run(loop, x0, t_end)
    t_end = float(t_end)
    n = int(round(t_end * settings.sample_rate))
    ts = jnp.linspace(0.0, t_end, n + 1)
    y0 = loop.initial_state(x0)
    plant = loop.plant

    event = None
    if settings.stop_at_clearance:

        def cond(t, y, args, **kwargs):
            return jnp.max(jnp.abs(plant.displacements(y[0]))) - plant.clearance

        # bisection inside the step that triggered (diffrax passes its ends): the condition has
        # kinks (a max over signals), where Newton cycled under jit (fig6.19, thesis_code). The
        # condition rises through 0 (direction=True), so flip=False: with "detect" the bracket
        # check fails under vmap for the members of a batch whose step holds no crossing (the
        # root finder runs for every member; their results are discarded)
        root = optx.Bisection(rtol=1e-12, atol=1e-12 * t_end, flip=False)
        event = diffrax.Event(cond, root_finder=root, direction=True)

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(loop.vector_field),
        diffrax.Tsit5() if settings.solver is None else settings.solver,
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
        adjoint=diffrax.RecursiveCheckpointAdjoint() if settings.adjoint is None else settings.adjoint,
        throw=False,
    )
    (xs, cs), (x_end, c_end) = sol.ys
    x_end = x_end[0]
    t_stop = sol.ts[1][0]
    stopped = sol.result == diffrax.RESULTS.event_occurred
    max_steps = sol.result == diffrax.RESULTS.max_steps_reached
    if settings.stop_at_clearance:
        # steps that collapse within GAP_STALL_RTOL of the clearance: the rotor is at the gap (a
        # pull-in onto a pole face whose force is singular there, module docstring)
        at_gap = max_steps & (jnp.max(jnp.abs(plant.displacements(x_end))) >= plant.clearance * (1.0 - GAP_STALL_RTOL))
        stopped, max_steps = stopped | at_gap, max_steps & ~at_gap
    success = (sol.result == diffrax.RESULTS.successful) | stopped
    if settings.stop_at_clearance:
        # onto the gap exactly (the root finder's last digits), as rotorjax._solution.onto_gap
        r_end = jnp.max(jnp.abs(plant.displacements(x_end)))
        onto = stopped & (r_end > 0)
        x_end = jnp.where(onto, x_end * (plant.clearance * (1.0 + 1e-12) / jnp.where(onto, r_end, 1.0)), x_end)
    reached = jnp.isfinite(sol.ts[0])  # samples the solver got to (inf where it gave up before them)
    valid = reached & (ts <= t_stop)
    xs = jnp.where(valid[:, None], xs, x_end)
    cs = jax.tree.map(
        lambda a, e: jnp.where(valid.reshape((-1,) + (1,) * (a.ndim - 1)), a, e[0]), cs, c_end
    )
    disp = jax.vmap(plant.displacements)(xs)
    # Include the stop state itself, so a run stopped at the clearance shows it.
    ts_m = jnp.concatenate([ts, t_stop[None]])
    disp_m = jnp.concatenate([disp, plant.displacements(x_end)[None]])
    valid_m = jnp.concatenate([valid, jnp.array([True])])
    finite = _finite_tree(loop.vector_field(0.0, y0)) & _finite_tree((xs, cs, x_end, c_end)) & jnp.isfinite(t_stop)
    touched = False
    if isinstance(plant, HasTouchdownBearing):  # a plant with a touchdown bearing: any sample in contact
        pen = jnp.concatenate([jax.vmap(plant.touchdown_penetration)(xs), plant.touchdown_penetration(x_end)[None]])
        touched = jnp.any(valid_m & (pen > 0))
    metrics = compute_metrics(ts_m, disp_m, valid_m, plant.synchronous_frequency, plant.clearance,
                              allow_short=settings.allow_short, max_steps=max_steps, nonfinite=~finite,
                              touched=touched)
    del success  # the status carries it (Solution.success)
    return Solution(
        ts=ts,
        states=xs,
        controller_states=cs,
        displacements=disp,
        valid=valid,
        metrics=metrics,
        stopped=stopped,
        steps=sol.stats["num_accepted_steps"],
        final_state=x_end,
        final_controller_state=jax.tree.map(lambda e: e[0], c_end),
        dt_suggested=no_value(t_stop),
        step_error=no_value(t_stop),
        labels=plant.displacement_labels,
    )
