"""Gradient-based tuning (:func:`tune`): Adam in log space on the mean objective over operating
points, horizon continuation and the discretisation check; :func:`evaluate` for the objective at
given values."""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import etd
from ..metrics import WINDOW
from ._objective import (DEFAULT_CURRENT_PENALTY, DEFAULT_EFFORT_WEIGHT, DEFAULT_TOUCHDOWN_WEIGHT,
                         Objective, _loss_and_terms)
from ._parameters import OBSERVER_POLES, _check_name, _log_layout, _values, get_tunable, set_tunable

_VALUE_AND_GRAD = jax.jit(jax.value_and_grad(_loss_and_terms, has_aux=True), static_argnums=(2, 4, 5, 6))
_VALUE = jax.jit(_loss_and_terms, static_argnums=(2, 4, 5, 6))
# module-level, so that repeated tune()/evaluate() calls on loops of one structure compile once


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


def evaluate(loops, values: dict, x0=None, t_end: float = 2.0, settings: etd.ETDRK4 = etd.ETDRK4(),
             objective: Objective = Objective()) -> dict:
    """The objective's terms, mean over ``loops``, with the parameters ``values`` ({name: value}, stored
    units, as :class:`TuneResult` holds them; observer poles as a list): dict of floats incl. ``total``."""
    loops = _check_loops(loops)
    start = _start(set_tunable(loops[0], values), tuple(values))
    if x0 is None:
        from ..simulate import default_initial_state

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
    if any(b <= a for a, b in zip(horizons, horizons[1:])):
        raise ValueError(f"tune: a horizon continuation must be strictly increasing, got {list(horizons)}")
    names = tuple(names)
    if not names:
        raise ValueError("tune: give at least one parameter name")
    if len(set(names)) != len(names):
        raise ValueError(f"tune: repeated parameter names in {names}")
    objective = Objective(float(effort_weight), None if current_max is None else float(current_max),
                          float(current_penalty), bool(checkpoint), float(growth_weight),
                          float(touchdown_weight))
    if objective.growth_weight > 0 and min(horizons) < 2 * WINDOW - 1e-12:
        raise ValueError(f"tune: the growth term needs t_end >= {2 * WINDOW:g} s, got {min(horizons):g}")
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
        from ..simulate import default_initial_state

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
            finer = current.refined()
            if finer is None:  # nothing to refine (the sampled-data loop): no discretisation check
                check = None
                break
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
