"""Fixed-step exponential integration of the augmented ODE, metrics accumulated on the way.

Why a second integrator
-----------------------
The adaptive diffrax path (:func:`rotorjax.simulate` with :class:`SolverSettings`)
is the accurate reference, but its step size is set by the fastest pole of the
loop: the flexible shaft's amplifier/coil poles near -1.8e4 1/s force tens of thousands
of explicit steps per 5 s (docs/solver.md), and under ``vmap`` a batch runs as long
as its slowest member. Sweeps over thousands of grid points need a scheme whose
step is set by the *signals* (the rotor speed, the adaptation), not by the
stiffest pole.

The scheme (ETDRK4, Cox & Matthews, J. Comput. Phys. 176, 2002)
--------------------------------------------------------------
Split the plant part of the augmented state ``y = (x, c)`` into its linear part
``L`` and the rest,

    dx/dt = L x + N_x(t, x, c),      dc/dt = N_c(t, x, c),

with ``L = A - B K`` the non-adaptive loop (:meth:`ClosedLoop.linear_matrix`;
the plant's ``A`` when the controller has no static part) and ``N`` whatever
the vector field adds to it (ADR output, imbalance forcing, any nonlinearity;
``N = f - L x`` exactly, so nothing is approximated in the split). With
``Z = L h`` and the phi-functions ``phi_k(Z)`` (all from ONE matrix exponential
of a 4n x 4n block matrix, computed once per grid point), a step of size ``h``
is

    a  = e^{Z/2} x_n + h/2 phi_1(Z/2) N(t_n, x_n)
    b  = e^{Z/2} x_n + h/2 phi_1(Z/2) N(t_n + h/2, a)
    c  = e^{Z/2} a   + h/2 phi_1(Z/2) (2 N(t_n + h/2, b) - N(t_n, x_n))
    x_{n+1} = e^Z x_n + h [f_1 N_n + f_2 (N_a + N_b) + f_3 N_c],
    f_1 = phi_1 - 3 phi_2 + 4 phi_3,  f_2 = 2 phi_2 - 4 phi_3,  f_3 = -phi_2 + 4 phi_3.

The linear part, stiff or not, is propagated exactly; the controller states
(for which ``L = 0``) get exactly the classical RK4 step (the formulas reduce to
it). Stage times sit 1e-9 h inside the step, so activation times that are
whole multiples of ``dt`` (all scenarios') switch exactly between steps. The step is fixed
(default 0.5 ms, the 2 kHz sampling of the metrics) and must resolve the synchronous frequency
and the adaptation; tests compare the results with tight adaptive diffrax solutions.

Step guard (``status = step_unstable``)
----------------------------------------
A fixed step that does not resolve the loop can blow up while the physics stays bounded (a
very large adaptation weight stiffens the loop as the gains grow, until ``h |lambda|`` leaves
RK4's stability region). The guard uses the scheme's own stages: stage ``c`` above is a
second-order approximation of ``x(t_n + h)`` (for the controller states the midpoint-type
``y + h k_3`` of classical RK4), so

    eps_n = max_j |d_j(x_{n+1}) - d_j(c)| / max(clearance, max_j |d_j(x_n)|)

(``d`` the displacement signals) is an O(h^3) estimate of the local error of the lower-order
solution, in the quantity the verdict compares with the clearance, at one difference per step
(tests: the ratio is 8 per halving of dt). A step with ``eps_n > ETDRK4.max_step_error``
(default :data:`STEP_ERROR_TOL` = 0.1, a tenth of the clearance) is not taken: the run is frozen
at the state before it with status ``step_unstable`` (never a touchdown), and ``dt_suggested``
= the largest step ``v 10^k``, ``v`` in {1, 1.25, 2, 2.5, 5}, that divides the bin and satisfies
``dt_suggested <= min(dt / 2, STEP_TARGET / rho)``, ``rho`` the spectral radius of ``dN/dy`` at
the start of the refused step's bin (:func:`spectral_radius`, once per run; the state just
before the refused step can already carry the growth the guard saw) and :data:`STEP_TARGET`.
A loop that stiffens further later in the run may need the suggestion again. How the bound and
the target were chosen, and what the guard gives on the thesis' scenarios: docs/solver.md.

Memory
------
The forward-only path (:func:`run`) keeps per run only the state, the controller state and a
:class:`rotorjax.metrics.MetricsAccumulator` (O(states) numbers, independent of ``t_end``); a
run that reaches the clearance is frozen there (its verdict is known; state and metrics stop
changing, so no inf or NaN appear): the crossing step's state is interpolated to the clearance,
so a stopped run reports max|d| = clearance, not the overshoot of its last step.
``save_series=True`` also returns the sampled displacements (for plots, gradients through
``lax.scan``). The metrics take each bin's samples at once after its steps (the bin's
displacements, ``steps_per_bin x k`` numbers per run, are the only per-bin buffer).

The batched loop
----------------
A sweep runs this loop under ``jax.vmap``; per step and run the work is a few hundred
multiply-adds, so the loop is written for what XLA:CPU makes of it (each choice timed in
docs/benchmarks.md):

- the phases of ``N`` linear in ``t`` (phi_d's ``w_k t``, the imbalance's ``w t + phase``) are
  advanced by exact rotations (:mod:`rotorjax._phases`): one sine and cosine per phase and bin,
  then two products per stage, instead of a float64 library sine per value and stage; the
  metrics' fit basis ``(sin, cos)(w t)`` likewise;
- the metrics are accumulated per bin (:meth:`MetricsAccumulator.update_bin`), not per step; a
  feedback matrix known to be zero (ADR's) is left out of ``N``;
- under ``vmap``, a batch whose runs have all stopped (at the clearance, refused by the step
  guard, or no longer finite) skips the steps of its later bins (:func:`rotorjax._rows.scan`'s
  ``idle``; the numbers are unchanged, bitwise), so a batch costs the bins of its longest
  run, not ``t_end``;
- the step suggestion's spectral radius (16 products of the Jacobian) is computed only in
  batches that hold a refused run (:func:`_refused_radius`);
- with the XLA:CPU options :func:`rotorjax.sweep.use_cpu_cores` sets, each while loop of a batch
  runs as one compiled kernel, and a batch's bin of steps runs as rows over the runs
  (:mod:`rotorjax._rows`, through :func:`_bin_scan`; a step with more than
  :data:`rotorjax._rows.MAX_ELEMENT_OPS` element operations keeps ``vmap``). The sweep then
  compiles the loop's own numbers in as constants (``ETDRK4.rows``), so the rows fold its known
  zeros and ones, and the bins' loop (:func:`rotorjax._rows.scan_fixed`) stops carrying the
  gains of a law switched off (``dH = 0``).

How the small matrix-vector products are formed is :func:`rotorjax._linalg.mv`'s choice.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from . import _rows
from ._linalg import expm_fixed, mv
from ._phases import Phases
from ._solution import (AbstractIntegrator, Solution, StepCarry, checked_step, compiled_when_eager, fixed_step_solution,
                        fixed_steps, held)
from ._validate import check_positive
from .metrics import BIN, MetricsAccumulator
from .plants._capabilities import HasTouchdownBearing

STEP_ERROR_TOL = 0.1
"""Default ``ETDRK4.max_step_error``: the largest embedded error estimate of one step's
displacements a run accepts, as a fraction of ``max(clearance, max|d|)`` (module docstring)."""
STEP_TARGET = 0.65
"""``h rho`` that ``dt_suggested`` aims at: a quarter of the radius 2.6156 of the largest left
half-disk inside the stability region of classical RK4 (room for a loop that stiffens on)."""
_SQUARINGS = 16


def _step_candidates():
    out = []
    for e in range(-9, -1):
        for v in (1.0, 1.25, 2.0, 2.5, 5.0):
            dt = float(f"{v:g}e{e}")  # 5e-06, not 5.0 * 10.0**-6 = 4.9999999999999996e-06
            n = BIN / dt
            if abs(n - round(n)) < 1e-9 * n:
                out.append(dt)
    return tuple(sorted(out))


_STEP_CANDIDATES = _step_candidates()


class ETDRK4(AbstractIntegrator):
    """Settings of the fixed-step exponential integrator (see module docstring).

    Parameters
    ----------
    dt : step = sample interval, s (default 5e-4). Must divide the metrics' bin
        of :data:`rotorjax.metrics.BIN` = 0.05 s into a whole number of steps.
    stop_at_clearance : freeze a run once a displacement reaches the clearance.
    allow_short : accept runs shorter than the metrics' final second (t_end < 1 s):
        status ``ok`` with ``short`` instead of ``too_short`` (:mod:`rotorjax.metrics`).
    max_step_error : the step guard's bound on ``eps_n`` (module docstring), a
        fraction of the clearance (> 0; ``inf`` switches the guard off).
    """

    dt: float = eqx.field(static=True, default=5e-4)
    stop_at_clearance: bool = eqx.field(static=True, default=True)
    allow_short: bool = eqx.field(static=True, default=False)
    max_step_error: float = eqx.field(static=True, default=STEP_ERROR_TOL)

    def __check_init__(self):
        check_positive("ETDRK4.dt", self.dt)
        ratio = BIN / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"ETDRK4.dt must divide {BIN} s into whole steps, got dt = {self.dt}")
        if not float(self.max_step_error) > 0:
            raise ValueError(f"ETDRK4.max_step_error must be > 0, got {self.max_step_error}")

    @property
    def steps_per_bin(self) -> int:
        return int(round(BIN / self.dt))

    batched: ClassVar[bool] = True
    rows: ClassVar[bool] = True

    def run(self, loop, x0, t_end: float, save_series: bool = False, *, outputs=None,
            checkpoint: bool = False) -> Solution:
        """:func:`rotorjax.etd.run` with these settings (``outputs``, ``checkpoint`` as there)."""
        return run(loop, x0, t_end, self, save_series, outputs=outputs, checkpoint=checkpoint)

    def refined(self) -> "ETDRK4":
        """The same settings at half the step (tuning's discretisation check)."""
        return ETDRK4(dt=self.dt / 2, stop_at_clearance=self.stop_at_clearance, allow_short=self.allow_short,
                      max_step_error=self.max_step_error)

    def describe(self) -> str:
        """``"ETDRK4, fixed step ... ms"`` and the step guard's bound."""
        return f"ETDRK4, fixed step {self.dt * 1e3:g} ms, step guard at {self.max_step_error:g}"


ETDResult = Solution
"""The result of :func:`run`: a :class:`rotorjax.Solution` (``ts``/``displacements``/``valid``
only with ``save_series=True``; ``states`` and ``controller_states`` are not kept)."""


def phi_functions(Z):
    """``(e^Z, phi_1(Z), phi_2(Z), phi_3(Z))`` of a square matrix ``Z`` (n, n).

    ``phi_k(Z) = sum_j Z^j / (j + k)!``; all four are blocks of the first block
    row of ``expm([[Z, I, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]])``.
    """
    n = Z.shape[0]
    eye = jnp.eye(n, dtype=Z.dtype)
    zero = jnp.zeros((n, n), dtype=Z.dtype)
    M = jnp.block(
        [[Z, eye, zero, zero], [zero, zero, eye, zero], [zero, zero, zero, eye], [zero, zero, zero, zero]]
    )
    E = expm_fixed(M)
    return E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n : 3 * n], E[:n, 3 * n :]


def _linear_part(loop):
    K = loop.controller.feedback_matrix(loop.plant)
    A, B = loop.plant.linearise()
    return A if K is None else A - B @ K


def _nonlinear_part(loop, L):
    """``N(t, x, c) = f_x(t, x, c) - L x`` and the controller rates.

    For a plant with ``is_linear`` (``free_dynamics = A x + B u``) and ``L = A - B K``
    this is ``B (u + K x) + forcing(t)``, formed without the plant's linear part (the
    scheme propagates it exactly): for the 20-state shaft that drops the modal
    dynamics' small products and ``L x`` from each of the four stages. Otherwise the
    full vector field minus ``L x`` (exact too: nothing is approximated).
    """
    plant, ctrl = loop.plant, loop.controller
    if plant.is_linear:
        # B by numpy where the plant's numbers are known, so that the rows fold its zeros (as the start)
        B = _rows.known(lambda: plant.linearise()[1])
        with jax.ensure_compile_time_eval():  # a known zero K (ADR's) costs no products per stage
            K = ctrl.feedback_matrix(plant)
        if K is not None and not isinstance(K, jax.core.Tracer) and not np.any(np.asarray(K)):
            K = None

        def N(t, x, c):
            u = ctrl.output(t, c, x, plant)
            v = u if K is None else u + mv(K, x)
            return mv(B, v) + plant.forcing(t), ctrl.rates(t, c, x, plant)

        return N

    def N_general(t, x, c):
        dx, dc = loop.vector_field(t, (x, c))
        return dx - mv(L, x), dc

    return N_general


def _stage_offsets(h):
    """Times of the four stages' N evaluations after ``t_n``: ``eps, h/2, h/2, h - eps`` (module
    docstring), as indices into the three distinct offsets ``(eps, h/2, h - eps)``."""
    eps = 1e-9 * h
    return (eps, h / 2, h - eps), (0, 1, 1, 2)


def _make_stages(loop, L, h):
    """``stages(t, x, c, N) -> (x1, c1, x_low)``: one ETDRK4 step and its stage ``c`` (x part), the
    second-order approximation of ``x(t + h)`` the step guard compares with. ``N(t, x, c, j)`` is
    the nonlinear part at stage time ``t`` (``j`` indexes :func:`_stage_offsets`' offsets)."""
    E, p1, p2, p3 = phi_functions(L * h)
    Eh, p1h, _, _ = phi_functions(L * (h / 2))
    F1 = p1 - 3.0 * p2 + 4.0 * p3
    F2 = 2.0 * p2 - 4.0 * p3
    F3 = -p2 + 4.0 * p3
    half = h / 2
    (eps, _, _), which = _stage_offsets(h)

    def add(c, *terms):
        return jax.tree.map(lambda a, *ds: a + sum(ds[1:], ds[0]), c, *terms)

    def scale(s, tree):
        return jax.tree.map(lambda a: s * a, tree)

    # Stage times are pulled in by 1e-9 h from the step's ends, so that a switch
    # at a step boundary (an ADR activation time t_on = k dt) is seen by all four
    # stages of a step or by none; otherwise one stage would see the other side
    # and the step would lose its order (O(dt) error; measured, see tests).
    # The shift changes smooth terms by ~1e-9 h |dN/dt|.

    def stages(t, x, c, N):
        nu_x, nu_c = N(t + eps, x, c, which[0])
        ex = mv(Eh, x)
        a_x = ex + half * mv(p1h, nu_x)
        a_c = add(c, scale(half, nu_c))
        na_x, na_c = N(t + half, a_x, a_c, which[1])
        b_x = ex + half * mv(p1h, na_x)
        b_c = add(c, scale(half, na_c))
        nb_x, nb_c = N(t + half, b_x, b_c, which[2])
        c_x = mv(Eh, a_x) + half * mv(p1h, 2.0 * nb_x - nu_x)
        c_c = add(c, scale(h, nb_c))
        nc_x, nc_c = N(t + h - eps, c_x, c_c, which[3])
        x1 = mv(E, x) + h * (mv(F1, nu_x) + mv(F2, na_x + nb_x) + mv(F3, nc_x))
        c1 = add(c, scale(h / 6, nu_c), scale(h / 3, na_c), scale(h / 3, nb_c), scale(h / 6, nc_c))
        return x1, c1, c_x

    return stages


def _make_step(loop, L, h):
    """``step(t, x, c) -> (x1, c1)``: one ETDRK4 step of size ``h`` (module docstring)."""
    stages = _make_stages(loop, L, h)
    N = _nonlinear_part(loop, L)

    def step(t, x, c):
        x1, c1, _ = stages(t, x, c, lambda t, x, c, j: N(t, x, c))
        return x1, c1

    return step


def _max_abs(d):
    """``max_j |d_j|`` of a short vector, as elementwise maxima (no reduction kernel)."""
    r = jnp.abs(d[..., 0])
    for j in range(1, d.shape[-1]):
        r = jnp.maximum(r, jnp.abs(d[..., j]))
    return r


def _checked(loop, settings: ETDRK4):
    """The step of :func:`run` with the step guard's inputs.

    Returns ``advance(k, x, c, N) -> (x1, c1, hit, frac, err, finite)``: an ETDRK4 step
    from ``t = k dt`` (``loop`` already :meth:`~rotorjax.ClosedLoop.prepared`; ``N`` as
    :func:`_make_stages` takes it), with ``settings.stop_at_clearance`` the crossing step ended on
    the gap (:func:`rotorjax._solution.checked_step`; ``frac`` its fraction of the step, 1
    otherwise); ``err`` the step's ``eps_n`` (module docstring, "Step guard") and ``finite``
    whether the step's new state is finite.
    """
    h = float(settings.dt)
    plant = loop.plant
    stages = _make_stages(loop, _linear_part(loop), h)
    stop = settings.stop_at_clearance

    def advance(k, x, c, N):
        x1, c1, x_low = stages(k.astype(x.dtype) * h, x, c, N)
        r0 = _max_abs(plant.displacements(x))
        err = _max_abs(plant.displacements(x1) - plant.displacements(x_low)) / jnp.maximum(plant.clearance, r0)
        x1, c1, hit, frac, finite = checked_step(plant, stop, x, c, x1, c1)
        return x1, c1, hit, frac, err, finite

    return advance


def spectral_radius(loop, t, x, c, squarings: int = _SQUARINGS):
    """Spectral radius of ``dN/d(x, c)`` (the explicitly integrated part), 1/s.

    ``loop`` :meth:`~rotorjax.ClosedLoop.prepared`; ``t`` s; ``x`` (n_states,), ``c`` the
    controller state. The Jacobian ``J`` (forward mode, one Jacobian-vector product per
    state) is squared ``squarings`` times with renormalisation, ``rho = |J^k|^(1/k)`` with
    ``k = 2^squarings`` (Gelfand's formula; the constant of a non-normal ``J`` enters as
    its k-th root). Unlike a power iteration it does not stall where eigenvalues of nearly
    equal modulus have different phases (the printed hub observer's loop: a real 1.221e5
    and a complex pair of modulus 1.224e5 1/s). Device-independent (no eigenvalue solver).
    """
    N = _nonlinear_part(loop, _linear_part(loop))
    y0, unravel = ravel_pytree((x, c))

    def f(y):
        xx, cc = unravel(y)
        return ravel_pytree(N(t, xx, cc))[0]

    J = jax.jacfwd(f)(y0)
    tiny = jnp.finfo(J.dtype).tiny

    def square(carry, _):
        B, log_rho, weight = carry
        n = jnp.linalg.norm(B)
        B = B / jnp.maximum(n, tiny)
        log_rho = log_rho + weight * jnp.log(n)
        return (B @ B, log_rho, weight / 2), None

    (_, log_rho, _), _ = jax.lax.scan(square, (J, jnp.zeros((), J.dtype), jnp.ones((), J.dtype)), None,
                                      length=int(squarings))
    return jnp.where(jnp.isnan(log_rho), jnp.nan, jnp.exp(log_rho))


def _refused_radius(loop, refused, t, x, c):
    """:func:`spectral_radius` of a run the step guard refused (NaN for the others).

    Under ``jax.vmap`` (a sweep) it is computed only in batches that hold a refused run
    (``jax.custom_batching.custom_vmap``; a select would compute it for every run): its 16
    products of the Jacobian, 166 x 166 for the shaft at nd = 71, took a third of that sweep.
    Not differentiable (the step suggestion is not); its inputs are ``stop_gradient`` values.
    """
    dyn, static = eqx.partition(loop, eqx.is_array)
    dyn = jax.lax.stop_gradient(dyn)  # custom_vmap takes no tangents: the suggestion is not differentiated

    def radius(refused, dyn, t, x, c):
        return jnp.where(refused, spectral_radius(eqx.combine(dyn, static), t, x, c), jnp.nan)

    @jax.custom_batching.custom_vmap
    def where_refused(refused, dyn, t, x, c):
        return radius(refused, dyn, t, x, c)

    @where_refused.def_vmap
    def batched(size, in_batched, refused, dyn, t, x, c):
        axes = jax.tree.map(lambda b: 0 if b else None, in_batched)
        out = jax.lax.cond(jnp.any(refused), lambda: jax.vmap(radius, in_axes=tuple(axes), axis_size=size)(
            refused, dyn, t, x, c), lambda: jnp.full((size,), jnp.nan, dtype=x.dtype))
        return out, True

    return where_refused(refused, dyn, t, x, c)


def _nice_step(limit):
    """The largest of :data:`_STEP_CANDIDATES` at or below ``limit`` s (the smallest one if none is)."""
    cand = jnp.asarray(_STEP_CANDIDATES)
    return jnp.max(jnp.where(cand <= limit, cand, cand[0]))


def _bin_scan(body, init, xs, length: int, idle=None):
    """The scan over one metrics bin's steps: :func:`rotorjax._rows.scan` (``jax.lax.scan``, with
    a batch of runs evaluated as rows over the runs where XLA:CPU's multi-output fusion is on;
    otherwise skipped for a batch whose runs are all ``idle``: stopped at the clearance, refused
    by the step guard or no longer finite)."""
    return _rows.scan(body, init, xs, length=length, idle=idle)


def run(loop, x0, t_end: float, settings: ETDRK4 = ETDRK4(), save_series: bool = False, *,
        outputs=None, checkpoint: bool = False) -> ETDResult:
    """Integrate ``loop`` from ``x0`` over ``[0, t_end]`` with ETDRK4, metrics on the way.

    The one step loop of every fixed-step run: sweeps, reproduce, and tuning's
    differentiable objective (:func:`rotorjax.tuning.trajectory`, through ``outputs``).

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop`.
    x0 : (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of the metrics' bin 0.05 s (static).
    settings : :class:`ETDRK4`.
    save_series : also return the sampled displacements (memory O(t_end / dt));
        this path is a plain ``lax.scan`` and reverse-mode differentiable.
    outputs : optional ``outputs(t, x, c) -> pytree`` of arrays (``loop`` already
        :meth:`~rotorjax.ClosedLoop.prepared`), sampled at ``t = k dt``, k = 0..N, into
        :attr:`Solution.outputs` (leading axis N + 1); after a stop, a refused or a
        non-finite step, held at the last taken step's value.
    checkpoint : wrap each 0.05 s bin in ``jax.checkpoint`` (reverse mode stores O(bins)
        instead of O(steps)).

    Returns
    -------
    :class:`rotorjax.Solution`. Pure and traceable: ``jax.vmap`` runs grids. A step whose new
    state is not finite, or that the step guard refuses, is not taken: the run is
    frozen before it (status ``nonfinite`` / ``step_unstable``, :mod:`rotorjax.metrics`).
    ``t_stop`` is the time the run reached the clearance, interpolated inside the crossing
    step (differentiable), or ``t_end`` for a run that did not.
    """
    fixed_steps(t_end, x0, float(settings.dt), settings.steps_per_bin, "for ETDRK4")
    return _run(loop, x0, float(t_end), settings, bool(save_series), outputs, bool(checkpoint))


@compiled_when_eager
def _run(loop, x0, t_end: float, settings: ETDRK4, save_series: bool, outputs, checkpoint: bool) -> ETDResult:
    """:func:`run` after its argument checks (compiled as a whole when called eagerly)."""
    h = float(settings.dt)
    n_steps = int(round(float(t_end) / h))
    loop = loop.prepared()
    plant = loop.plant
    # the start by numpy where its inputs are known (zero gains): the rows see values, not their making
    x, c = _rows.known(loop.initial_state, x0)
    checked = _checked(loop, settings)
    tol = float(settings.max_step_error)
    spb = settings.steps_per_bin
    disp0 = plant.displacements(x)
    acc0 = MetricsAccumulator.start(disp0, spb, h, plant.synchronous_frequency, plant.clearance)
    zero = jnp.zeros((), dtype=x.dtype)

    # The phases of N linear in t (phi_d, the imbalance): per run a table of cos, sin of
    # a (n h + o) for the bin's steps n and the stage offsets o, per bin one sine and cosine
    # at the bin's start; every stage's value is their angle sum (rotorjax._phases).
    N0 = _nonlinear_part(loop, _linear_part(loop))
    phases = Phases(N0, zero, x, c)
    offsets, _ = _stage_offsets(h)
    delay = np.arange(spb)[:, None] * h + np.asarray(offsets)[None, :]  # (spb, 3) s
    turns = []
    for a in phases.slopes(zero):
        arg = jnp.asarray(delay).reshape(delay.shape + (1,) * jnp.ndim(a)) * a
        turns.append((jnp.cos(arg), jnp.sin(arg)))
    # the metrics' fit basis (sin, cos)(w t) at the bin's samples k0 + 1 ... k0 + spb, likewise
    w_sync = plant.synchronous_frequency
    sample_arg = jnp.asarray(np.arange(1, spb + 1) * h) * w_sync
    sample_turn = (jnp.cos(sample_arg), jnp.sin(sample_arg))

    touchdown = isinstance(plant, HasTouchdownBearing)  # static: a plant with a retainer

    def advance(cr, turn, base):
        def N(t, xx, cc, j):
            def trig(g):
                (rc, rs), (sb, cb) = (turn[g][0][j], turn[g][1][j]), base[g]
                return sb * rc + cb * rs, cb * rc - sb * rs

            return phases(t, (xx, cc), trig)

        x1, c1, hit, frac, err, finite = checked(cr.k, cr.x, cr.c, N)
        active = ~cr.frozen
        unresolved = active & (err > tol)  # NaN compares False: a NaN step is nonfinite, not unresolved
        nonfinite = active & ~finite & ~unresolved
        take = active & ~unresolved & ~nonfinite
        kf = cr.k.astype(x.dtype)
        cr1 = cr.advanced(take, x1, c1, hit, (kf + frac) * h, nonfinite, (kf + 1.0) * h, outputs)
        touched = cr.touched
        if touchdown:
            touched = touched | (take & (plant.touchdown_penetration(cr1.x) > 0))
        cr1 = dataclasses.replace(
            cr1, refused=cr.refused | unresolved, touched=touched,
            err_max=jnp.where(active & ~jnp.isnan(err), jnp.maximum(cr.err_max, err), cr.err_max))
        return cr1, (plant.displacements(cr1.x), take, cr1.out)

    out0 = None if outputs is None else outputs(zero, x, c)
    carry0 = StepCarry.start(x, c, n_steps * h, out0, guarded=True,
                             touched=(plant.touchdown_penetration(x) > 0) if touchdown else None)

    def steps(cr, base):
        return _bin_scan(lambda cc, turn: advance(cc, turn, base), cr, turns, spb, idle=lambda cc: cc.frozen)

    if checkpoint:
        steps = jax.checkpoint(steps)

    def one_bin(state, _):
        cr, acc, snap = state
        # the state at the start of the bin, kept from before a refused step (for dt_suggested)
        snap = held(cr.frozen, snap, (cr.k, cr.x, cr.c))
        t_bin = cr.k.astype(x.dtype) * h
        base = [(jnp.sin(p), jnp.cos(p)) for p in phases.phases(t_bin)]
        k0 = cr.k
        cr, (ds, takes, outs) = steps(cr, base)
        # the bin's samples into the metrics at once, then one shift of the history
        bs, bc = jnp.sin(w_sync * t_bin), jnp.cos(w_sync * t_bin)
        rc, rs = sample_turn
        phi = jnp.stack([bs * rc + bc * rs, bc * rc - bs * rs, jnp.ones_like(rc)], axis=-1)
        acc = acc.update_bin(k0 + 1 + jnp.arange(spb), ds, takes, phi).close_bin()
        return (cr, acc, snap), ((ds if save_series else None), outs)

    # A scan over the bins: a frozen run costs what a live one does, until every run of its
    # batch is frozen (then, except for rows, a bin costs one step: _bin_scan's idle).
    # (carries that keep known values, a switched-off law's zero gains, are constants of the bins)
    (carry, acc, snap), (ds, outs) = _rows.scan_fixed(one_bin, (carry0, acc0, (carry0.k, x, c)), None,
                                                      length=n_steps // spb)
    metrics = acc.finish(plant.clearance, allow_short=settings.allow_short, nonfinite=carry.bad,
                         step_unstable=carry.refused, touched=carry.touched)
    # the explicit part's stiffness at the start of the bin of the refused step sets the step
    # (the held state itself may already carry the growth the guard saw)
    k_s, x_s, c_s = jax.lax.stop_gradient(snap)  # a suggestion, not differentiated
    rho = _refused_radius(loop, carry.refused, k_s.astype(x.dtype) * h, x_s, c_s)
    limit = jnp.minimum(h / 2, STEP_TARGET / jnp.where(rho > 0, rho, jnp.inf))
    dt_suggested = jnp.where(carry.refused, _nice_step(limit), jnp.nan)
    return fixed_step_solution(plant, carry, metrics, h, n_steps, disp0, ds, outs, out0, dt_suggested,
                               carry.err_max)
