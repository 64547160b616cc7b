"""Gradient-based tuning of ADR weights and observer poles, and parameter sensitivities.

Objective (documented once; units)
----------------------------------
For a list of closed loops (operating points: speeds, imbalances) the loss is
the mean over the points of

    J = (1/(N+1)) sum_k |d(t_k)|^2 / d_ref^2                       (displacement)
      + effort_weight  (1/(N+1)) sum_k |i(t_k)|^2 / i_ref^2          (control effort)
      + current_penalty (1/(N+1)) sum_k sum_j max(|i_j(t_k)| - current_max, 0)^2 / i_ref^2
      + growth_weight  (max(g, 0) / GROWTH_TOL)^2                    (envelope growth)
      + touchdown_weight (t_end - t_stop) / t_end                    (touchdown)

over the ``N + 1`` samples ``t_k = k dt`` (dt = 0.5 ms) of a fixed-step ETDRK4
run (:mod:`rotorjax.etd`) over ``[0, t_end]``, with ``d(t)`` all of the plant's
displacement signals (m; the hub's shaft and rim, the shaft's four sensors),
``d_ref = 1 mm`` (:data:`D_REF`) and ``i_ref = 1 A`` (:data:`I_REF`), so every
term is dimensionless and O(1) for millimetre motion and ampere currents.
The first term is the time mean of the squared displacement (the time integral
divided by ``t_end``). ``i(t)`` is the controller's command converted to coil
current, A, per axis (:func:`control_current`):

- Jeffcott (Eq. 5.11: the command is an acceleration ``u``, m/s^2, added to
  ``(Kx x + Ki ic)/m``): ``i = m u / Ki``, the current that produces the force
  ``m u`` through the current stiffness ``Ki`` (N/A).
- hub (Eq. 5.49: the command is a current, ``i = ic - u`` per bearing):
  ``i = -u``, the controller's share of each bearing's coil current.
- shaft (Eq. 5.85-5.93: the command ``u`` is the commanded control current of
  each axis, ``z' = (2 IB (u - KF x) - z)/tau``): ``i = u``, the current added
  to the coil pair around the bias ``IB``.

The plant's own levitation (the PD loop of the Jeffcott rotor and the hub,
the shaft's ``KF``) is not part of ``i``: it is not tuned. The penalty is a
squared hinge (continuous first derivative) on each axis' current beyond
``current_max``; its default is the bias current (:func:`bias_current`: 1 A for
the Jeffcott rotor and the hub, whose Kx, Ki are linearised at ib = 1 A, and the
shaft's ``IB`` = 0.225 A), the largest control current a differential coil pair
``IB +- i`` can carry without a coil current changing sign. ``current_max =
inf`` switches the penalty off; ``effort_weight = 0`` the effort. Defaults:
``effort_weight = 1e-3``, ``current_penalty = 1`` (a 1 A excess held over the
whole run costs as much as 1 mm rms displacement).

The touchdown term charges a run that reaches the air gap (``t_stop``: the
crossing time, interpolated inside the step, so the term is differentiable;
``t_stop = t_end`` for a run that stays inside) for the share of the horizon
after touchdown. The held samples after the stop already count in the
displacement term, but only at ``(gap / 1 mm)^2`` (4 for the hub's 2 mm): less
than a current excess of 2 A. With the default ``touchdown_weight = 100`` a
touchdown at t = 0 costs as much as 10 mm rms displacement over the whole run,
so the optimiser never prefers touching down to staying inside unless the
latter's current excess is about 10 A rms.

The growth term sees what a mean square over a short horizon barely does: a
slow instability (the shaft's internal damping grows at ~0.3 1/s, a factor 4
in amplitude over 5 s). ``g = ln(R2/R1) / W`` with R1, R2 the rms of ``|d|``
over the horizon's last two windows of ``W = 0.5 s`` (the smooth analogue of
:mod:`rotorjax.metrics`' ``growth_rate``, which uses envelope maxima), scaled
by the verdict's threshold ``GROWTH_TOL = 0.1 1/s``: a run growing at the
threshold costs ``growth_weight``. Default ``growth_weight = 0`` (off); it
needs a horizon of at least 1 s.

Parameters are log-parametrised (``value = exp(theta)``; observer poles
``f_i = -exp(theta_i)``), which keeps weights positive and poles stable, and
optimised with ``optax.adam`` (step ``learning_rate`` in log space).

Gradients (which adjoint, and why)
----------------------------------
Gradients are reverse mode through the ``lax.scan`` of the ETDRK4 run
(:func:`trajectory`), not through diffrax: "discretise, then differentiate",
the exact derivative of the discrete scheme, so ``jax.grad`` agrees with
central differences of the same discrete loss to round-off (tests: 1e-4
relative on every tuned parameter). With a fixed step there is no step-size
controller to differentiate (diffrax's ``RecursiveCheckpointAdjoint`` would
differentiate an adaptive Tsit5 run whose step is set by the stiffest pole:
~70,000 steps for the shaft; ``BacksolveAdjoint`` is approximate and
integrates the unstable loops backwards). Memory vs time for a 5 s horizon
(10,000 steps): plain reverse mode stores each step's residuals (the four
ETDRK4 stages of state and controller state) -- O(steps); with
``checkpoint=True`` each 0.05 s block of 100 steps is wrapped in
``jax.checkpoint``, so only the 100 block-boundary carries plus one block's
residuals are stored and each block is recomputed once in the backward pass
(about one extra forward run of time). ``benchmarks/bench_gradient.py``
measures both (time of one gradient vs one forward run, peak memory).

Gradients through diffrax work as well (:func:`rotorjax.simulate` is
differentiable with its ``SolverSettings.adjoint``, default
``RecursiveCheckpointAdjoint``; tests/test_tuning.py compares the two gradients,
1e-4); tuning does not use them for cost. Because the optimiser sees only the
discrete loss, it can walk into gains whose closed loop the step resolves badly
(measured on the hub: J 0.27 at dt = 0.5 ms, 0.47 converged), so :func:`tune`
ends with a discretisation check: the tuned loss at ``dt / 2``, and more steps at
``dt / 2`` where the two differ by more than ``refine_tol``.

Sensitivities
-------------
:func:`sensitivity` differentiates a metric of one run (:data:`METRICS`) with
respect to any plant or controller parameter by the same machinery; the onset
speed dispatches to :func:`rotorjax.analysis.onset_sensitivity` (implicit
function theorem on the eigenvalues, no time integration).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import etd
from .controllers._base import Parallel
from .params import get_param, parameter_names, set_params

D_REF = 1e-3
"""Displacement normalisation of the objective, m."""
I_REF = 1.0
"""Current normalisation of the objective, A."""
OBSERVER_POLES = "observer_poles"
"""Name of the observer-pole vector parameter (negative poles, 1/s)."""
DEFAULT_EFFORT_WEIGHT = 1e-3
DEFAULT_CURRENT_PENALTY = 1.0
DEFAULT_TOUCHDOWN_WEIGHT = 100.0
GROWTH_WINDOW = 0.5
"""Window of the growth term, s (the metrics' W)."""


# ---- parameters ----------------------------------------------------------------------------------
def _observer_getter(loop):
    c = loop.controller
    if hasattr(c, "observer") and hasattr(c.observer, "poles"):
        return lambda l: l.controller.observer
    if isinstance(c, Parallel):
        for i, member in enumerate(c.members):
            if hasattr(member, "observer") and hasattr(member.observer, "poles"):
                return lambda l, i=i: l.controller.members[i].observer
    return None


def tunable_names(loop) -> tuple[str, ...]:
    """Names :func:`get_tunable`/:func:`set_tunable` know: :func:`rotorjax.parameter_names`
    plus ``observer_poles`` for observer-based controllers."""
    names = parameter_names(loop)
    return names + ((OBSERVER_POLES,) if _observer_getter(loop) is not None else ())


def _check_name(loop, name, what="tune"):
    known = tunable_names(loop)
    if name not in known:
        raise ValueError(f"{what}: unknown parameter {name!r}; known: {', '.join(known)}")


def get_tunable(loop, name: str):
    """Value of ``name`` as stored on the loop (observer poles: the (r,) array, 1/s)."""
    _check_name(loop, name, "get_tunable")
    if name == OBSERVER_POLES:
        return _observer_getter(loop)(loop).poles
    return get_param(loop, name)


def set_tunable(loop, values: dict):
    """:func:`rotorjax.set_params` that also sets ``observer_poles`` (an (r,) array of negative poles)."""
    import equinox as eqx

    plain = {k: v for k, v in values.items() if k != OBSERVER_POLES}
    if OBSERVER_POLES in values:
        where = _observer_getter(loop)
        if where is None:
            raise ValueError("observer_poles: this loop's controller has no observer")
        old = where(loop).poles
        new = jnp.asarray(values[OBSERVER_POLES], dtype=float).reshape(-1)
        if new.shape != jnp.shape(old):
            raise ValueError(f"observer_poles: this observer has {jnp.shape(old)[0]} poles, got {new.shape[0]}")
        if not isinstance(new, jax.core.Tracer) and not np.all(np.asarray(new) < 0):
            raise ValueError(f"observer_poles must be negative and finite, got {np.asarray(new).tolist()}")
        loop = eqx.tree_at(lambda l: where(l).poles, loop, new)
    return set_params(loop, plain) if plain else loop


# ---- currents --------------------------------------------------------------------------------------
def control_current(plant, u):
    """The controller command ``u`` of ``plant`` as coil control current per axis, A (module docstring)."""
    from .plants.flexhub import FlexHubPlant
    from .plants.flexshaft import FlexShaftPlant
    from .plants.jeffcott import JeffcottPlant

    if isinstance(plant, JeffcottPlant):
        return u * plant.m / plant.Ki
    if isinstance(plant, FlexHubPlant):
        return -u
    if isinstance(plant, FlexShaftPlant):
        return u
    raise ValueError(f"control_current: no command-to-current mapping for {type(plant).__name__}")


def bias_current(plant):
    """Default ``current_max``, A: the shaft's ``IB``; 1 A (ib of Table 5.2 / the listings) otherwise."""
    from .plants.flexshaft import FlexShaftPlant

    return plant.IB if isinstance(plant, FlexShaftPlant) else 1.0


# ---- the differentiable run --------------------------------------------------------------------------
def trajectory(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), checkpoint: bool = False):
    """Displacements and control currents of an ETDRK4 run, sampled at ``k dt``, k = 0..N, and its stop time.

    The same steps as :func:`rotorjax.etd.run` (and its stop at the clearance
    when ``settings.stop_at_clearance``: the crossing step ended on the gap by
    ``etd._onto_gap``, state and outputs held after it), as one ``lax.scan`` that
    reverse mode differentiates.

    Parameters
    ----------
    loop, x0 : closed loop and (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of 0.05 s (static). settings : :class:`rotorjax.ETDRK4`.
    checkpoint : wrap each 0.05 s block in ``jax.checkpoint`` (memory O(blocks) instead of O(steps)).

    Returns
    -------
    ``(displacements (N + 1, k) m, currents (N + 1, m) A, t_stop s)``; ``t_stop`` is the
    time the run reached the clearance, interpolated inside the crossing step
    (differentiable), or ``t_end`` for a run that did not.
    """
    h = float(settings.dt)
    n_steps = int(round(float(t_end) / h))
    spb = settings.steps_per_bin
    if not float(t_end) > 0 or abs(n_steps * h - float(t_end)) > 1e-9 * float(t_end) or n_steps % spb:
        raise ValueError(f"t_end = {t_end} s must be a positive whole multiple of {etd.BIN} s")
    loop = loop.prepared()
    plant = loop.plant
    x, c = loop.initial_state(x0)
    guarded = etd._guarded(loop, settings)

    def current(t, x, c):
        return control_current(plant, loop.controller.output(t, c, x, plant))

    def advance(carry, _):
        k, x, c, i_prev, stopped, t_stop = carry
        x1, c1, active, hit, frac = guarded(k, x, c, stopped)
        kf = k.astype(x.dtype)
        i1 = jnp.where(active, current((kf + 1.0) * h, x1, c1), i_prev)
        t_stop1 = jnp.where(active & hit, (kf + frac) * h, t_stop)
        stopped1 = stopped | (active & hit)
        return (k + 1, x1, c1, i1, stopped1, t_stop1), (plant.displacements(x1), i1)

    def block(carry, _):
        return jax.lax.scan(advance, carry, None, length=spb)

    if checkpoint:
        block = jax.checkpoint(block)
    i0 = current(jnp.asarray(0.0), x, c)
    carry0 = (jnp.asarray(0), x, c, i0, jnp.asarray(False), jnp.asarray(n_steps * h, dtype=x.dtype))
    carry, (ds, cs) = jax.lax.scan(block, carry0, None, length=n_steps // spb)
    disp = jnp.concatenate([plant.displacements(x)[None], ds.reshape(-1, ds.shape[-1])], axis=0)
    cur = jnp.concatenate([i0[None], cs.reshape(-1, cs.shape[-1])], axis=0)
    return disp, cur, carry[5]


# ---- the objective ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Objective:
    """Weights of the objective (module docstring). Hashable: a static argument of ``jit``.

    effort_weight : >= 0, weight of the mean squared control current (per I_REF^2).
    current_max : bound on each axis' control current, A (> 0; ``inf``: no penalty;
        None: the plant's :func:`bias_current`).
    current_penalty : >= 0, weight of the squared excess over the bound.
    checkpoint : ``jax.checkpoint`` per 0.05 s block (see :func:`trajectory`).
    growth_weight : >= 0, weight of the squared positive envelope growth over the
        horizon's last second, per GROWTH_TOL^2 (0: off).
    touchdown_weight : >= 0, weight of the share of the horizon after the run reached the gap.
    """

    effort_weight: float = DEFAULT_EFFORT_WEIGHT
    current_max: float | None = None
    current_penalty: float = DEFAULT_CURRENT_PENALTY
    checkpoint: bool = False
    growth_weight: float = 0.0
    touchdown_weight: float = DEFAULT_TOUCHDOWN_WEIGHT

    def __post_init__(self):
        for name in ("effort_weight", "current_penalty", "growth_weight", "touchdown_weight"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        cm = self.current_max
        if cm is not None and not (isinstance(cm, (int, float)) and not math.isnan(cm) and cm > 0):
            raise ValueError(f"current_max must be > 0 (A; inf for no bound), got {cm!r}")


def objective_terms(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), objective: Objective = Objective()):
    """The three terms of J for one loop and their weighted sum: dict of scalars (dimensionless)."""
    disp, cur, t_stop = trajectory(loop, x0, t_end, settings, objective.checkpoint)
    return terms_from_series(disp, cur, loop.plant, objective, settings.dt, t_stop)


def growth_of(disp, dt: float):
    """Smooth envelope growth rate of sampled displacements (N, k) m at interval ``dt`` s: ``ln(R2/R1)/W``,
    R1, R2 the rms of |d| over the last two windows of W = 0.5 s, 1/s (0 when both are 0)."""
    n = int(round(GROWTH_WINDOW / float(dt)))
    if disp.shape[0] < 2 * n:
        raise ValueError(f"the growth term needs at least {2 * GROWTH_WINDOW:g} s of samples, got "
                         f"{disp.shape[0]} samples at {dt} s")
    r2 = jnp.sum(disp**2, axis=-1) / D_REF**2
    m1, m2 = jnp.mean(r2[-2 * n:-n]), jnp.mean(r2[-n:])
    tiny = 1e-300
    safe1, safe2 = jnp.where(m1 > tiny, m1, 1.0), jnp.where(m2 > tiny, m2, 1.0)
    return jnp.where((m1 > tiny) & (m2 > tiny), 0.5 * jnp.log(safe2 / safe1) / GROWTH_WINDOW, 0.0)


def terms_from_series(disp, cur, plant, objective: Objective = Objective(), dt: float = 5e-4, t_stop=None):
    """J's terms from sampled displacements (N, k) m and currents (N, m) A (any integrator's samples
    at interval ``dt``, s, from t = 0; after a stop at the gap, held at the stop values).

    ``t_stop`` : s, when the run reached the gap (None or >= the last sample time: it did not).
    """
    from .metrics import GROWTH_TOL

    d2 = jnp.mean(jnp.sum(disp**2, axis=-1)) / D_REF**2
    effort = jnp.mean(jnp.sum(cur**2, axis=-1)) / I_REF**2
    bound = bias_current(plant) if objective.current_max is None else objective.current_max
    excess = jnp.maximum(jnp.abs(cur) - bound, 0.0) / I_REF
    penalty = jnp.mean(jnp.sum(excess**2, axis=-1))
    total = d2 + objective.effort_weight * effort + objective.current_penalty * penalty
    horizon = (disp.shape[0] - 1) * float(dt)
    touchdown = (jnp.asarray(0.0) if t_stop is None
                 else jnp.clip(horizon - jnp.asarray(t_stop, dtype=disp.dtype), 0.0, horizon) / horizon)
    total = total + objective.touchdown_weight * touchdown
    terms = {"displacement": d2, "effort": effort, "penalty": penalty, "touchdown": touchdown}
    if objective.growth_weight > 0:
        terms["growth"] = (jnp.maximum(growth_of(disp, dt), 0.0) / GROWTH_TOL) ** 2
        total = total + objective.growth_weight * terms["growth"]
    return {**terms, "total": total}


def displacement_cost(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4()):
    """Mean squared displacement of one run over its samples, in units of ``D_REF^2`` (scalar)."""
    disp, _, _ = trajectory(loop, x0, t_end, settings)
    return jnp.mean(jnp.sum(disp**2, axis=-1)) / D_REF**2


def _values(theta, layout):
    out = {}
    for name, (start, size) in layout.items():
        t = theta[start:start + size]
        out[name] = -jnp.exp(t) if name == OBSERVER_POLES else jnp.exp(t[0])
    return out


def _loss(theta, loops, layout, x0, t_end, settings, objective=Objective(effort_weight=0.0, current_max=math.inf)):
    """Mean objective over ``loops`` at log-parameters ``theta``; ``layout``: tuple of (name, start, size)."""
    if isinstance(layout, tuple) and layout and isinstance(layout[0], str):  # plain names: scalars
        layout = tuple((n, i, 1) for i, n in enumerate(layout))
    return _mean_terms(theta, loops, layout, x0, t_end, settings, objective)["total"]


def _loss_and_terms(theta, loops, layout, x0, t_end, settings, objective):
    terms = _mean_terms(theta, loops, layout, x0, t_end, settings, objective)
    return terms["total"], terms


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`: parameter values (as stored on the loop; observer poles as
    lists of negative floats) before and after, the loss before and after (both at the final
    step ``dt``, s), the loss at every optimiser step of every refinement level (``history[0]``
    = before at the first ``dt``), the objective used, and ``loss_check``: the tuned point's
    loss at ``dt / 2`` (the discretisation check)."""

    initial: dict
    tuned: dict
    loss_initial: float
    loss_tuned: float
    history: np.ndarray
    objective: Objective
    terms_initial: dict | None = None
    terms_tuned: dict | None = None
    dt: float | None = None
    loss_check: float | None = None


def _check_loops(loops):
    loops = list(loops) if isinstance(loops, (list, tuple)) else [loops]
    if not loops:
        raise ValueError("tune: give at least one closed loop")
    return loops


def _start(loop, names):
    start = {}
    for n in names:
        _check_name(loop, n)
        v = np.asarray(get_tunable(loop, n), dtype=float)
        if n == OBSERVER_POLES:
            if not np.all(np.isfinite(v)) or not np.all(v < 0):
                raise ValueError(f"tune: observer poles must start negative and finite, got {v.tolist()}")
            start[n] = v.reshape(-1).tolist()
        else:
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"tune: {n} must start positive (log-parametrised), got {float(v)}")
            start[n] = float(v)
    return start


def _log_layout(values: dict):
    """``({name: value}) -> (layout ((name, start, size), ...), theta)``: log-parameters of positive
    values and of observer poles' magnitudes, concatenated in the dict's order."""
    layout, theta, pos = [], [], 0
    for n, value in values.items():
        v = np.atleast_1d(np.abs(np.asarray(value, dtype=float)))
        layout.append((n, pos, v.size))
        theta.extend(np.log(v).tolist())
        pos += v.size
    return tuple(layout), jnp.asarray(theta)


def evaluate(loops, values: dict, x0=None, t_end: float = 2.0, settings: etd.ETDRK4 = etd.ETDRK4(),
             objective: Objective = Objective()) -> dict:
    """The objective's terms, mean over ``loops``, with the parameters ``values`` ({name: value}, stored
    units, as :class:`TuneResult` holds them; observer poles as a list): dict of floats incl. ``total``."""
    loops = _check_loops(loops)
    start = _start(set_tunable(loops[0], values), tuple(values))
    if x0 is None:
        from .simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    layout, theta = _log_layout(start)
    _, terms = _VALUE(theta, loops, layout, jnp.asarray(x0, float), float(t_end), settings, objective)
    return {k: float(v) for k, v in terms.items()}


def tune(
    loops,
    names=("dG", "dH"),
    x0=None,
    t_end: float = 2.0,
    steps: int = 30,
    learning_rate: float = 0.2,
    settings: etd.ETDRK4 = etd.ETDRK4(),
    *,
    effort_weight: float = DEFAULT_EFFORT_WEIGHT,
    current_max: float | None = None,
    current_penalty: float = DEFAULT_CURRENT_PENALTY,
    checkpoint: bool = False,
    growth_weight: float = 0.0,
    touchdown_weight: float = DEFAULT_TOUCHDOWN_WEIGHT,
    refine_tol: float = 0.05,
    max_refinements: int = 2,
    start: dict | None = None,
) -> TuneResult:
    """Minimise the mean objective J (module docstring) over ``loops`` w.r.t. the parameters ``names``.

    Parameters
    ----------
    loops : a closed loop or a list of them (the operating points; they must share their
        parameter structure, e.g. the same scenario at several speeds and imbalances).
    names : parameters to tune, e.g. ``("dG", "dH", "observer_poles")`` (positive values
        log-parametrised; observer poles as ``-exp(theta)``); the starting point is the
        first loop's current values.
    x0 : (n_states,) plant initial state (default: the first plant's default).
    t_end : horizon, s (a multiple of 0.05 s), or a list of horizons: a continuation, ``steps``
        Adam steps (and the discretisation check) on each in turn, each from where the last ended
        (hub 6.17: 0.5, 1.5, 5 s reach a stable run that 5 s from the thesis' gains does not).
    steps : optimiser steps per horizon and refinement level (>= 1).
    learning_rate : Adam step in log space (0.2 = about 20 % per step).
    effort_weight : >= 0, weight of the mean squared control current (A^2 / I_REF^2).
    current_max : bound on each axis' control current, A (> 0; default: the bias current;
        ``math.inf`` switches the penalty off).
    current_penalty : >= 0, weight of the squared hinge beyond ``current_max``.
    checkpoint : ``jax.checkpoint`` per 0.05 s block (less memory, ~1 extra forward run of time).
    growth_weight : >= 0, weight of the envelope-growth term (module docstring; needs t_end >= 1 s).
    touchdown_weight : >= 0, weight of the share of the horizon after touchdown on the gap.
    refine_tol, max_refinements : discretisation check. After ``steps`` Adam steps at
        ``settings.dt`` the best point's loss is recomputed at ``dt / 2``; where the two differ by
        more than ``refine_tol`` (relative), another ``steps`` are taken from it at ``dt / 2``, at
        most ``max_refinements`` times (0: no refinement; the check is still reported).
    start : optional {name: value} (stored units) to start the optimiser from instead of the
        loops' own values, e.g. :func:`grid_start`'s best; ``initial`` and ``loss_initial``
        still report the loops' own values (the thesis' gains).

    Returns
    -------
    :class:`TuneResult`; ``tuned`` is the iterate with the lowest loss seen at the final ``dt``
    (Adam is not monotone); ``loss_initial`` and ``loss_tuned`` are both at that ``dt`` and on the
    last horizon.
    """
    loops = _check_loops(loops)
    if isinstance(steps, bool) or int(steps) != steps or int(steps) < 1:
        raise ValueError(f"tune: steps must be >= 1, got {steps}")
    if isinstance(max_refinements, bool) or int(max_refinements) != max_refinements or int(max_refinements) < 0:
        raise ValueError(f"tune: max_refinements must be an integer >= 0, got {max_refinements}")
    horizons = tuple(t_end) if isinstance(t_end, (list, tuple)) else (t_end,)
    if not horizons:
        raise ValueError("tune: t_end must be a horizon or a non-empty list of them")
    for name, v in [("t_end", h) for h in horizons] + [("learning_rate", learning_rate), ("refine_tol", refine_tol)]:
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"tune: {name} must be a finite number > 0, got {v!r}")
    horizons = tuple(float(h) for h in horizons)
    names = tuple(names)
    if not names:
        raise ValueError("tune: give at least one parameter name")
    if len(set(names)) != len(names):
        raise ValueError(f"tune: repeated parameter names in {names}")
    objective = Objective(float(effort_weight), None if current_max is None else float(current_max),
                          float(current_penalty), bool(checkpoint), float(growth_weight),
                          float(touchdown_weight))
    if objective.growth_weight > 0 and min(horizons) < 2 * GROWTH_WINDOW - 1e-12:
        raise ValueError(f"tune: the growth term needs t_end >= {2 * GROWTH_WINDOW:g} s, got {min(horizons):g}")
    initial = _start(loops[0], names)
    if start is not None:
        unknown = set(start) - set(names)
        if unknown:
            raise ValueError(f"tune: start gives {', '.join(sorted(unknown))}, which are not tuned ({', '.join(names)})")
        begin = {**initial, **_start(set_tunable(loops[0], start), tuple(start))}
    else:
        begin = initial
    for lp in loops[1:]:
        for n in names:
            _check_name(lp, n)
    if x0 is None:
        from .simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    x0 = jnp.asarray(x0, float)
    if not bool(jnp.all(jnp.isfinite(x0))):
        raise ValueError("tune: x0 must be finite")
    layout, theta = _log_layout(initial)
    _, theta_begin = _log_layout(begin)
    vg, fwd = _VALUE_AND_GRAD, _VALUE
    history = []

    def evaluate(theta, settings, horizon):
        (loss, terms), g = vg(theta, loops, layout, x0, horizon, settings, objective)
        return float(loss), {k: float(v) for k, v in terms.items()}, g

    def value(theta, settings, horizon):
        loss, terms = fwd(theta, loops, layout, x0, horizon, settings, objective)
        return float(loss), {k: float(v) for k, v in terms.items()}

    def adam(theta, settings, horizon):
        """``steps`` Adam steps from ``theta``: the best finite (loss, theta, terms) seen."""
        opt = optax.adam(learning_rate)
        state = opt.init(theta)
        best = (math.inf, theta, None)
        for _ in range(int(steps)):
            loss, terms, g = evaluate(theta, settings, horizon)
            history.append(loss)
            if not math.isfinite(loss) or not bool(jnp.all(jnp.isfinite(g))):
                return best  # keep the best finite iterate
            if loss < best[0]:
                best = (loss, theta, terms)
            updates, state = opt.update(g, state)
            theta = optax.apply_updates(theta, updates)
        loss, terms, _ = evaluate(theta, settings, horizon)
        history.append(loss)
        return (loss, theta, terms) if loss < best[0] else best

    # Per horizon (one, or a continuation): optimise, then check the discretisation. The optimiser may
    # walk into gains whose closed loop the step resolves badly (measured: hub 6.16, J 0.27 at
    # dt = 0.5 ms, 0.47 converged), so the tuned point is re-evaluated at dt/2 and, where the two
    # differ by more than refine_tol, tuning continues from it at dt/2.
    current, check, point, best, best_settings = settings, None, theta_begin, None, settings
    for horizon in horizons:
        best = None
        for level in range(int(max_refinements) + 1):
            trial = adam(point, current, horizon)
            if not math.isfinite(trial[0]):
                if best is None:
                    raise ValueError(f"tune: the loss is not finite at the start of the {horizon:g} s horizon")
                current = best_settings  # keep the last finite level and its step
                break
            best, best_settings, point = trial, current, trial[1]
            finer = etd.ETDRK4(dt=float(current.dt) / 2, stop_at_clearance=current.stop_at_clearance)
            check = value(point, finer, horizon)[0]
            if abs(best[0] - check) <= refine_tol * abs(check) or level == int(max_refinements):
                break
            current = finer
    loss_initial, terms_initial = value(theta, current, horizons[-1])
    lay = {n: (s, k) for n, s, k in layout}
    tuned = {n: (v.tolist() if n == OBSERVER_POLES else float(v))
             for n, v in ((n, np.asarray(x)) for n, x in _values(best[1], lay).items())}
    return TuneResult(initial, tuned, loss_initial, best[0], np.asarray(history), objective, terms_initial, best[2],
                      dt=float(current.dt), loss_check=check)


@dataclass(frozen=True)
class GridStart:
    """Outcome of :func:`grid_start`: the grid ``values`` (stored units), the mean loss at each
    (inf where not finite) and the ``best`` value (lowest loss)."""

    name: str
    values: np.ndarray
    losses: np.ndarray
    best: float


def grid_start(loops, name: str, values, x0=None, t_end: float = 2.0, settings: etd.ETDRK4 = etd.ETDRK4(),
               objective: Objective = Objective()) -> GridStart:
    """The mean objective over ``loops`` at each of ``values`` of the scalar parameter ``name``, in one
    vmapped program, and the value with the lowest loss: a global first look before :func:`tune`'s
    local steps (the shaft 6.30: its stable region lies beyond dG ~ 2700, which a local method started
    at the thesis' dG = 50 walks away from).

    Parameters
    ----------
    loops : a closed loop or a list of them. name : a scalar tunable parameter (e.g. ``"dG"``).
    values : (P,) positive values, stored units (e.g. ``np.geomspace(50, 1e5, 23)``).
    x0, t_end, settings, objective : as for :func:`tune` (``Objective`` holds the weights).
    """
    loops = _check_loops(loops)
    _check_name(loops[0], name, "grid_start")
    if name == OBSERVER_POLES or np.ndim(get_tunable(loops[0], name)) != 0:
        raise ValueError(f"grid_start: {name} is not a scalar parameter")
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0 or not np.all(np.isfinite(v)) or not np.all(v > 0):
        raise ValueError(f"grid_start: values of {name} must be a non-empty list of positive finite numbers")
    if x0 is None:
        from .simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    x0 = jnp.asarray(x0, float)
    layout = ((name, 0, 1),)
    losses = _grid_losses(jnp.log(jnp.asarray(v))[:, None], loops, layout, x0, float(t_end), settings, objective)
    losses = np.where(np.isfinite(np.asarray(losses)), np.asarray(losses), np.inf)
    if not np.any(np.isfinite(losses)):
        raise ValueError(f"grid_start: the loss is not finite at any value of {name}")
    return GridStart(name, v, losses, float(v[int(np.argmin(losses))]))


@functools.partial(jax.jit, static_argnums=(2, 4, 5, 6))
def _grid_losses(thetas, loops, layout, x0, t_end, settings, objective):
    return jax.vmap(lambda th: _loss(th, loops, layout, x0, t_end, settings, objective))(thetas)


_VALUE_AND_GRAD = jax.jit(jax.value_and_grad(_loss_and_terms, has_aux=True), static_argnums=(2, 4, 5, 6))
_VALUE = jax.jit(_loss_and_terms, static_argnums=(2, 4, 5, 6))
_TRAJECTORY = jax.jit(trajectory, static_argnums=(2, 3))
# module-level, so that repeated tune()/summarize() calls on loops of one structure compile once


def _mean_terms(theta, loops, layout, x0, t_end, settings, objective):
    values = _values(theta, {n: (s, k) for n, s, k in layout})
    terms = [objective_terms(set_tunable(lp, values), x0, t_end, settings, objective) for lp in loops]
    return {k: sum(t[k] for t in terms) / len(terms) for k in terms[0]}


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
    from .metrics import compute_metrics, steady_state_settling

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


# ---- sensitivities -------------------------------------------------------------------------------------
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
        from .analysis import onset_sensitivity, onset_speeds
        from .loop import ClosedLoop

        if omegas is None:
            raise ValueError("sensitivity: onset_speed needs a speed grid (omegas)")
        bare = ClosedLoop(loop.plant)
        plant_names = {p.name for p in type(loop.plant).PARAMETERS}
        for n in names:
            if n not in plant_names or n == "omega":
                raise ValueError(f"sensitivity: onset_speed depends on plant parameters only, got {n!r}")
        speeds = list(onset_speeds(bare, omegas).speeds)
        return SensitivityResult(metric, speeds, {n: [onset_sensitivity(bare, n, s) for s in speeds] for n in names})
    if x0 is None:
        from .simulate import default_initial_state

        x0 = default_initial_state(loop.plant)
    x0 = jnp.asarray(x0, float)
    p0 = jnp.asarray([float(get_tunable(loop, n)) for n in names])

    def f(p):
        return metric_value(set_tunable(loop, dict(zip(names, p))), metric, x0, t_end, settings, objective)

    value, grad = jax.jit(jax.value_and_grad(f))(p0)
    return SensitivityResult(metric, float(value), {n: float(g) for n, g in zip(names, np.asarray(grad))})
