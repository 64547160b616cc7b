"""A global first look before :func:`tune`: the objective over a grid of one scalar parameter, vmapped."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import etd
from ._objective import Objective, _loss
from ._optimise import _check_loops
from ._parameters import OBSERVER_POLES, _check_name, get_tunable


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
        from ..simulate import default_initial_state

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
