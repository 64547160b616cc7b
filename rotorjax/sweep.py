"""Grids of runs in one compiled program: the same :func:`simulate` under ``jax.vmap``."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .loop import ClosedLoop
from .params import set_params, validated
from .simulate import SimulationResult, SolverSettings, default_initial_state, simulate


def grid_points(grid: dict) -> tuple[dict, tuple[int, ...]]:
    """Outer product of 1-d value lists: ``({name: (P,) array}, shape)`` with P = prod(shape)."""
    if not grid:
        raise ValueError("the grid is empty: give at least one parameter with values")
    axes = []
    for name, values in grid.items():
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.size == 0:
            raise ValueError(f"grid values for {name!r} are empty")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"grid values for {name!r} contain NaN or inf")
        axes.append(v)
    mesh = np.meshgrid(*axes, indexing="ij")
    shape = mesh[0].shape
    return {name: m.reshape(-1) for name, m in zip(grid, mesh)}, shape


@eqx.filter_jit
def _run_batch(loop, flat, x0, t_end, settings):
    def one(values):
        return simulate(set_params(loop, values), x0, t_end, settings)

    return jax.vmap(one)(flat)


def sweep(
    loop: ClosedLoop,
    grid: dict,
    x0=None,
    t_end: float = 5.0,
    settings: SolverSettings = SolverSettings(),
) -> SimulationResult:
    """Simulate ``loop`` at every point of the outer-product ``grid``.

    Parameters
    ----------
    loop : base loop; each grid point replaces the named parameters.
    grid : ``{name: 1-d values}`` over any parameter of :func:`rotorjax.parameter_names`
        (e.g. ``omega``, ``dG``, ``dH``, ``u``, ``ci``).
    x0, t_end, settings : as :func:`simulate` (shared by all points).

    Returns
    -------
    :class:`SimulationResult` whose arrays have the grid's shape as leading axes
    (``len(grid[name])`` per name, in the order given).
    """
    flat, shape = grid_points(grid)
    # Validate the corners of the grid with the concrete constructors' checks.
    for idx in (0, -1):
        validated(set_params(loop, {k: v[idx] for k, v in flat.items()}))
    for k, v in flat.items():
        for value in (v.min(), v.max()):
            validated(set_params(loop, {k: value}))
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    res = _run_batch(loop, {k: jnp.asarray(v) for k, v in flat.items()}, jnp.asarray(x0, float), float(t_end), settings)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), res)
