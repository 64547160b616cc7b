"""Gradient-based tuning of ADR weights (first part of the tuning issue; no CLI yet).

Objective (documented once)
---------------------------
For a list of closed loops (operating points: speeds, imbalances), the loss is
the mean over the points of

    J = (1/N) sum_k |d(t_k)|^2 / d_ref^2,

the mean squared displacement over the ``N + 1`` samples of a fixed-step
ETDRK4 run (:mod:`rotorjax.etd`, 0.5 ms), normalised by ``d_ref`` = 1 mm so
that J is O(1). Parameters are log-parametrised (``value = exp(theta)``), which
keeps weights positive, and optimised with ``optax.adam``.

Gradients: reverse mode through the ``lax.scan`` of the ETDRK4 run (exact
derivative of the discrete scheme; memory grows with the number of steps,
about (states + controller states) x 4 stages x 8 bytes per step, ~10 MB for a
5 s Jeffcott run). The tests check ``jax.grad`` against central differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import etd
from .params import get_param, parameter_names, set_params

D_REF = 1e-3
"""Displacement normalisation of the objective, m."""


def displacement_cost(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4()):
    """Mean squared displacement of one run over its samples, in units of ``D_REF^2`` (scalar)."""
    r = etd.run(loop, x0, t_end, settings, save_series=True)
    return jnp.mean(jnp.sum(r.displacements**2, axis=-1)) / D_REF**2


def _loss(theta, loops, names, x0, t_end, settings):
    values = {n: jnp.exp(t) for n, t in zip(names, theta)}
    costs = [displacement_cost(set_params(lp, values), x0, t_end, settings) for lp in loops]
    return sum(costs[1:], costs[0]) / len(costs)


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`: parameter values (as stored on the loop) before and after,
    the loss before and after, and the loss at every optimiser step."""

    initial: dict
    tuned: dict
    loss_initial: float
    loss_tuned: float
    history: np.ndarray


def tune(
    loops,
    names=("dG", "dH"),
    x0=None,
    t_end: float = 2.0,
    steps: int = 30,
    learning_rate: float = 0.2,
    settings: etd.ETDRK4 = etd.ETDRK4(),
) -> TuneResult:
    """Minimise the mean :func:`displacement_cost` over ``loops`` w.r.t. the parameters ``names``.

    Parameters
    ----------
    loops : a closed loop or a list of them (the operating points; they must share their
        parameter structure, e.g. the same scenario at several speeds).
    names : parameters to tune (positive: log-parametrised), e.g. ``("dG", "dH")``; the
        starting point is each loop's current value (the first loop's).
    x0 : (n_states,) plant initial state (default: the first plant's default).
    t_end : horizon, s (a multiple of 0.05 s). steps : optimiser steps (>= 1).
    learning_rate : Adam step in log space (0.2 = about 20 % per step).
    """
    loops = list(loops) if isinstance(loops, (list, tuple)) else [loops]
    if not loops:
        raise ValueError("tune: give at least one closed loop")
    if int(steps) < 1:
        raise ValueError(f"tune: steps must be >= 1, got {steps}")
    known = parameter_names(loops[0])
    for n in names:
        if n not in known:
            raise ValueError(f"tune: unknown parameter {n!r}; known: {', '.join(known)}")
    start = {n: float(get_param(loops[0], n)) for n in names}
    for n, v in start.items():
        if not v > 0:
            raise ValueError(f"tune: {n} must start positive (log-parametrised), got {v}")
    if x0 is None:
        from .simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    x0 = jnp.asarray(x0, float)
    theta = jnp.log(jnp.asarray([start[n] for n in names]))
    vg = jax.jit(jax.value_and_grad(_loss), static_argnums=(2, 4, 5))
    opt = optax.adam(learning_rate)
    state = opt.init(theta)
    history = []
    for _ in range(int(steps)):
        loss, g = vg(theta, loops, tuple(names), x0, float(t_end), settings)
        history.append(float(loss))
        updates, state = opt.update(g, state)
        theta = optax.apply_updates(theta, updates)
    final, _ = vg(theta, loops, tuple(names), x0, float(t_end), settings)
    tuned = {n: float(np.exp(t)) for n, t in zip(names, np.asarray(theta))}
    return TuneResult(start, tuned, history[0], float(final), np.asarray(history + [float(final)]))
