"""Grids of runs in one compiled program: the same :func:`simulate` under ``jax.vmap``."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import etd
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


@eqx.filter_jit
def _run_batch_etd(loop, flat, x0, t_end, settings, save_series):
    def one(values):
        return etd.run(set_params(loop, values), x0, t_end, settings, save_series)

    return jax.vmap(one)(flat)


def _shard(flat: dict, n: int) -> dict:
    """Pad the flat grid to a multiple of the local device count and shard it over the
    devices along the grid axis (``jax.sharding``); a no-op on one device."""
    devices = jax.local_devices()
    nd = len(devices)
    if nd == 1:
        return {k: jnp.asarray(v) for k, v in flat.items()}
    pad = (-n) % nd
    mesh = jax.sharding.Mesh(np.array(devices), ("grid",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("grid"))
    out = {}
    for k, v in flat.items():
        v = np.concatenate([v, np.repeat(v[-1:], pad)]) if pad else v
        out[k] = jax.device_put(jnp.asarray(v), sharding)
    return out


def run_points(loop, flat: dict, x0, t_end: float, settings, save_series: bool = False):
    """Run the flat grid ``{name: (P,) values}`` in one compiled, device-sharded batch.

    Returns the per-point results with a leading axis P (``ETDResult`` for
    :class:`ETDRK4` settings, ``SimulationResult`` for :class:`SolverSettings`).
    """
    n = len(next(iter(flat.values())))
    arrays = _shard(flat, n)
    x0 = jnp.asarray(x0, float)
    if isinstance(settings, etd.ETDRK4):
        res = _run_batch_etd(loop, arrays, x0, float(t_end), settings, bool(save_series))
    else:
        res = _run_batch(loop, arrays, x0, float(t_end), settings)
    return jax.tree.map(lambda a: a[:n], res)


def _check_grid(loop, flat):
    # Validate the corners and per-axis extremes with the concrete constructors' checks.
    for idx in (0, -1):
        validated(set_params(loop, {k: v[idx] for k, v in flat.items()}))
    for k, v in flat.items():
        for value in (v.min(), v.max()):
            validated(set_params(loop, {k: value}))


def sweep(
    loop: ClosedLoop,
    grid: dict,
    x0=None,
    t_end: float = 5.0,
    settings=SolverSettings(),
    save_series: bool = False,
):
    """Simulate ``loop`` at every point of the outer-product ``grid``.

    Parameters
    ----------
    loop : base loop; each grid point replaces the named parameters.
    grid : ``{name: 1-d values}`` over any parameter of :func:`rotorjax.parameter_names`
        (e.g. ``omega``, ``dG``, ``dH``, ``u``, ``ci``).
    x0, t_end : as :func:`simulate` (shared by all points).
    settings : :class:`SolverSettings` (adaptive diffrax; full series kept) or
        :class:`rotorjax.ETDRK4` (fixed-step exponential integrator, metrics
        accumulated during the run: memory O(points x states) unless
        ``save_series``).
    save_series : with ETDRK4, also return the sampled displacements.

    Returns
    -------
    :class:`SimulationResult` (SolverSettings) or :class:`rotorjax.etd.ETDResult`
    (ETDRK4) whose arrays have the grid's shape as leading axes (``len(grid[name])``
    per name, in the order given). The grid is sharded over all local devices.
    """
    flat, shape = grid_points(grid)
    _check_grid(loop, flat)
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    res = run_points(loop, flat, x0, t_end, settings, save_series)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), res)
