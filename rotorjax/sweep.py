"""Grids of runs in one compiled program: the same :func:`simulate` under ``jax.vmap``."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._devices import _default_batch_size, _gather, _map_points, _over_devices, _shard, use_cpu_cores  # noqa: F401
from .loop import ClosedLoop
from .params import set_params, validated
from .simulate import SolverSettings, default_initial_state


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
def _run_batch(loop, flat, x0, t_end, settings, save_series, batch_size):
    def one(values):
        return settings.run(set_params(loop, values), x0, t_end, save_series)

    return _over_devices(lambda pts: _map_points(one, pts, batch_size), flat)


def run_points(
    loop, flat: dict, x0, t_end: float, settings, save_series: bool = False, batch_size: int | None = None
):
    """Run the flat grid ``{name: (P,) values}`` in one compiled, device-sharded program.

    Each device (of every process, after ``jax.distributed.initialize``; then every
    process must call this with the same arguments, and each gets all results)
    takes a slice of the grid and advances ``batch_size`` points at a
    time (``None``: :data:`rotorjax._devices.BATCH_SIZE_CPU` on CPUs, all of a device's points in one
    ``vmap`` on GPUs/TPUs); the results do not depend on it.
    Returns the per-point :class:`rotorjax.Solution` with a leading axis P (``settings``: any
    :class:`rotorjax.AbstractIntegrator`).
    """
    n = len(next(iter(flat.values())))
    if batch_size is not None and int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1 or None, got {batch_size}")
    arrays = _shard(flat, n)
    x0 = jnp.asarray(x0, float)
    save = bool(save_series)
    bs = _default_batch_size() if batch_size is None else int(batch_size)
    res = _gather(_run_batch(loop, arrays, x0, float(t_end), settings, save, bs))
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
    batch_size: int | None = None,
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
    batch_size : grid points advanced together on each device (``None``: 256 on CPUs,
        see :data:`rotorjax._devices.BATCH_SIZE_CPU`; all of a device's points on GPUs); speed only, the
        results do not depend on it.

    Returns
    -------
    :class:`rotorjax.Solution` whose arrays have the grid's shape as leading axes (``len(grid[name])``
    per name, in the order given). The grid is sharded over all local devices.
    Every field comes along, the run status too: ``metrics.status`` / ``determined`` /
    ``short`` (:mod:`rotorjax.metrics`; count ``unstable`` only where ``determined``) and,
    for ETDRK4, ``dt_suggested`` / ``step_error`` (:mod:`rotorjax.etd`, "Step guard").
    """
    flat, shape = grid_points(grid)
    _check_grid(loop, flat)
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    res = run_points(loop, flat, x0, t_end, settings, save_series, batch_size)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), res)
