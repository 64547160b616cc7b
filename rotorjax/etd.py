"""Fixed-step exponential integration of the augmented ODE, metrics accumulated on the way.

Why a second integrator
-----------------------
The adaptive diffrax path (:func:`rotorjax.simulate` with :class:`SolverSettings`)
is the accurate reference, but its step size is set by the fastest pole of the
loop: the flexible shaft's amplifier/coil poles near -1.8e4 1/s force ~70,000
explicit steps per 5 s (SOLVER_NOTES), and under ``vmap`` a batch runs as long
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
whole multiples of ``dt`` (all scenarios') switch exactly between steps. The step is fixed (default 0.5 ms, the 2 kHz sampling of the metrics) and
must resolve the synchronous frequency and the adaptation; tests compare the
results with tight adaptive diffrax solutions.

Memory
------
The forward-only path (:func:`run`) keeps per run only the state, the
controller state and a :class:`rotorjax.metrics.MetricsAccumulator`
(O(states) numbers, independent of ``t_end``); a run that reaches the
clearance is frozen there (its verdict is known; state and metrics stop
changing, so no inf or NaN appear): the crossing step's state is interpolated to
the clearance, so a stopped run reports max|d| = clearance, not the overshoot of
its last step. ``save_series=True`` also returns the sampled
displacements (for plots, gradients through ``lax.scan``).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ._linalg import mv
from ._validate import check_finite, check_positive
from .metrics import BIN, Metrics, MetricsAccumulator


class ETDRK4(eqx.Module):
    """Settings of the fixed-step exponential integrator (see module docstring).

    Parameters
    ----------
    dt : step = sample interval, s (default 5e-4). Must divide the metrics' bin
        of :data:`rotorjax.metrics.BIN` = 0.05 s into a whole number of steps.
    stop_at_clearance : freeze a run once a displacement reaches the clearance.
    """

    dt: float = eqx.field(static=True, default=5e-4)
    stop_at_clearance: bool = eqx.field(static=True, default=True)

    def __check_init__(self):
        check_positive("ETDRK4.dt", self.dt)
        ratio = BIN / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"ETDRK4.dt must divide {BIN} s into whole steps, got dt = {self.dt}")

    @property
    def steps_per_bin(self) -> int:
        return int(round(BIN / self.dt))


class ETDResult(eqx.Module):
    """Outcome of :func:`run` (leading batch axes under ``vmap``).

    Attributes
    ----------
    metrics : :class:`rotorjax.Metrics` (accumulated during the run).
    final_state : (n_states,) plant state at ``t_final`` (the stop state of a stopped run).
    final_controller_state : controller state pytree at ``t_final``.
    stopped : bool, the run reached the clearance and was frozen there.
    steps : int, steps taken.
    displacements : (N + 1, k) sampled displacements at ``k dt`` (only with
        ``save_series=True``, else None; held at the stop value after a stop).
    """

    metrics: Metrics
    final_state: Float[Array, "... n"]
    final_controller_state: object
    stopped: Bool[Array, "..."]
    steps: Array
    displacements: Float[Array, "... N k"] | None = None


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
    E = _expm_fixed(M)
    return E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n : 3 * n], E[:n, 3 * n :]


def _expm_fixed(M, max_squarings: int = 24, degree: int = 16):
    """Matrix exponential by scaling and squaring with a STATIC loop.

    ``jax.scipy.linalg.expm`` picks its squarings with data-dependent control
    flow; under ``vmap`` inside the long ``lax.scan`` that program deadlocked
    XLA:CPU (jax 0.10.2, measured). Here ``s = ceil(log2 |M|_1)`` (clipped to
    0..24) sets the scale ``M / 2^s``, a degree-16 Taylor polynomial (Horner)
    approximates the exponential of the scaled matrix (norm <= 1: truncation
    < 1e-14), and 24 masked squarings apply the first ``s`` of them. Checked
    against scipy's expm in the tests.
    """
    norm = jnp.max(jnp.sum(jnp.abs(M), axis=0))
    s = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300))), 0, max_squarings)
    A = M / (2.0**s)
    eye = jnp.eye(M.shape[0], dtype=M.dtype)
    E = eye
    for j in range(degree, 0, -1):
        E = eye + (A @ E) / j
    for i in range(max_squarings):
        E = jnp.where(i < s, E @ E, E)
    return E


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
        B = plant.linearise()[1]
        K = ctrl.feedback_matrix(plant)

        def N(t, x, c):
            u = ctrl.output(t, c, x, plant)
            v = u if K is None else u + mv(K, x)
            return mv(B, v) + plant.forcing(t), ctrl.rates(t, c, x, plant)

        return N

    def N_general(t, x, c):
        dx, dc = loop.vector_field(t, (x, c))
        return dx - mv(L, x), dc

    return N_general


def _make_step(loop, L, h):
    E, p1, p2, p3 = phi_functions(L * h)
    Eh, p1h, _, _ = phi_functions(L * (h / 2))
    F1 = p1 - 3.0 * p2 + 4.0 * p3
    F2 = 2.0 * p2 - 4.0 * p3
    F3 = -p2 + 4.0 * p3
    half = h / 2
    N = _nonlinear_part(loop, L)

    def add(c, *terms):
        return jax.tree.map(lambda a, *ds: a + sum(ds[1:], ds[0]), c, *terms)

    def scale(s, tree):
        return jax.tree.map(lambda a: s * a, tree)

    # Stage times are pulled in by 1e-9 h from the step's ends, so that a switch
    # at a step boundary (an ADR activation time t_on = k dt) is seen by all four
    # stages of a step or by none; otherwise one stage would see the other side
    # and the step would lose its order (O(dt) error; measured, see tests).
    # The shift changes smooth terms by ~1e-9 h |dN/dt|.
    eps = 1e-9 * h

    def step(t, x, c):
        nu_x, nu_c = N(t + eps, x, c)
        a_x = mv(Eh, x) + half * (mv(p1h, nu_x))
        a_c = add(c, scale(half, nu_c))
        na_x, na_c = N(t + half, a_x, a_c)
        b_x = mv(Eh, x) + half * (mv(p1h, na_x))
        b_c = add(c, scale(half, na_c))
        nb_x, nb_c = N(t + half, b_x, b_c)
        c_x = mv(Eh, a_x) + half * (mv(p1h, 2.0 * nb_x - nu_x))
        c_c = add(c, scale(h, nb_c))
        nc_x, nc_c = N(t + h - eps, c_x, c_c)
        x1 = mv(E, x) + h * (mv(F1, nu_x) + mv(F2, na_x + nb_x) + mv(F3, nc_x))
        c1 = add(c, scale(h / 6, nu_c), scale(h / 3, na_c), scale(h / 3, nb_c), scale(h / 6, nc_c))
        return x1, c1

    return step


def _onto_gap(plant, x, c, x1, c1):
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


def _guarded(loop, settings: ETDRK4):
    """The one step both stepping loops take (:func:`run`, :func:`rotorjax.tuning.trajectory`).

    Returns ``advance(k, x, c, stopped) -> (x1, c1, active, hit, frac)``: an ETDRK4
    step from ``t = k dt`` (``loop`` already :meth:`~rotorjax.ClosedLoop.prepared`),
    with ``settings.stop_at_clearance`` the crossing step ended on the gap
    (:func:`_onto_gap`; ``frac`` its fraction of the step, 1 otherwise), and the
    state held where ``stopped`` (``active = ~stopped``).
    """
    h = float(settings.dt)
    plant = loop.plant
    step = _make_step(loop, _linear_part(loop), h)
    stop = settings.stop_at_clearance

    def advance(k, x, c, stopped):
        x1, c1 = step(k.astype(x.dtype) * h, x, c)
        if stop:
            x1, c1, hit, frac = _onto_gap(plant, x, c, x1, c1)
        else:
            hit, frac = jnp.asarray(False), jnp.asarray(1.0, dtype=x.dtype)
        active = ~stopped
        x1, c1 = jax.tree.map(lambda a, b: jnp.where(active, a, b), (x1, c1), (x, c))
        return x1, c1, active, hit, frac

    return advance


def run(loop, x0, t_end: float, settings: ETDRK4 = ETDRK4(), save_series: bool = False) -> ETDResult:
    """Integrate ``loop`` from ``x0`` over ``[0, t_end]`` with ETDRK4, metrics on the way.

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop`.
    x0 : (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of the metrics' bin 0.05 s (static).
    settings : :class:`ETDRK4`.
    save_series : also return the sampled displacements (memory O(t_end / dt));
        this path is a plain ``lax.scan`` and reverse-mode differentiable.

    Returns
    -------
    :class:`ETDResult`. Pure and traceable: ``jax.vmap`` runs grids.
    """
    check_positive("t_end", t_end)
    check_finite("initial state x0", x0)
    h = float(settings.dt)
    n_steps = int(round(float(t_end) / h))
    if abs(n_steps * h - float(t_end)) > 1e-9 * float(t_end) or n_steps % settings.steps_per_bin:
        raise ValueError(f"t_end = {t_end} s must be a whole multiple of {BIN} s for ETDRK4 (the metrics' bins)")
    loop = loop.prepared()
    plant = loop.plant
    x, c = loop.initial_state(x0)
    guarded = _guarded(loop, settings)
    disp0 = plant.displacements(x)
    acc0 = MetricsAccumulator.start(disp0, settings.steps_per_bin, h, plant.synchronous_frequency, plant.clearance)

    def advance(carry):
        k, x, c, acc, stopped = carry
        x1, c1, active, hit, _ = guarded(k, x, c, stopped)
        d1 = plant.displacements(x1)
        acc1 = jax.tree.map(lambda a, b: jnp.where(active, a, b), acc.update(k + 1, d1), acc)
        k1 = jnp.where(active, k + 1, k)
        stopped1 = stopped | (active & hit)
        return (k1, x1, c1, acc1, stopped1), d1

    carry0 = (jnp.asarray(0), x, c, acc0, jnp.asarray(False))
    spb = settings.steps_per_bin

    def one_bin(cr, _):
        # steps_per_bin steps touching only the current bin, then one shift of the history
        cr, ds = jax.lax.scan(lambda cc, _: advance(cc), cr, None, length=spb)
        k, x, c, acc, stopped = cr
        return (k, x, c, acc.close_bin(), stopped), (ds if save_series else None)

    # A plain scan: a run frozen at the clearance costs the same as a live one.
    carry, ds = jax.lax.scan(one_bin, carry0, None, length=n_steps // spb)
    k, x, c, acc, stopped = carry
    series = jnp.concatenate([disp0[None], ds.reshape(-1, ds.shape[-1])], axis=0) if save_series else None
    metrics = acc.finish(plant.clearance)
    return ETDResult(
        metrics=metrics, final_state=x, final_controller_state=c, stopped=stopped, steps=k, displacements=series
    )
