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


BATCH_SIZE_CPU = 256
"""Grid points advanced together on a CPU device (``jax.lax.map`` over batches of
``jax.vmap``). Measured on a 2-core CPU (Jeffcott, ETDRK4, 4096 points): one
vmap over all points was ~1.9x slower per point than batches of 128-512,
whose working set stays in cache (benchmarks/bench_sweep.py). On GPUs and TPUs
the default is one vmap over each device's points. Results do not depend on it."""


def _default_batch_size() -> int | None:
    return BATCH_SIZE_CPU if jax.local_devices()[0].platform == "cpu" else None


def _map_points(one, flat: dict, batch_size: int | None):
    n = len(next(iter(flat.values())))
    if batch_size is None or n <= batch_size:
        return jax.vmap(one)(flat)
    return jax.lax.map(one, flat, batch_size=batch_size)


def _mesh():
    """1-d mesh over every device of the job: the local ones, or with
    ``jax.distributed.initialize`` those of all processes."""
    return jax.sharding.Mesh(np.array(jax.devices()), ("grid",))


def _over_devices(fn, flat: dict):
    """Apply ``fn`` (points -> per-point results) to the grid, each device taking its
    slice (``jax.shard_map`` over a 1-d mesh); a plain call on one device."""
    if jax.device_count() == 1:
        return fn(flat)
    spec = jax.sharding.PartitionSpec("grid")
    return jax.shard_map(fn, mesh=_mesh(), in_specs=spec, out_specs=spec, check_vma=False)(flat)


@eqx.filter_jit
def _run_batch(loop, flat, x0, t_end, settings, save_series, batch_size):
    if isinstance(settings, etd.ETDRK4):

        def one(values):
            return etd.run(set_params(loop, values), x0, t_end, settings, save_series)

    else:

        def one(values):
            return simulate(set_params(loop, values), x0, t_end, settings)

    return _over_devices(lambda pts: _map_points(one, pts, batch_size), flat)


def _shard(flat: dict, n: int) -> dict:
    """Pad the flat grid to a multiple of the device count and shard it over the devices
    along the grid axis (``jax.sharding``); a no-op on one device. Every process holds
    the whole (small) grid and places its own devices' slices."""
    nd = jax.device_count()
    if nd == 1:
        return {k: jnp.asarray(v) for k, v in flat.items()}
    pad = (-n) % nd
    sharding = jax.sharding.NamedSharding(_mesh(), jax.sharding.PartitionSpec("grid"))
    out = {}
    for k, v in flat.items():
        v = np.asarray(np.concatenate([v, np.repeat(v[-1:], pad)]) if pad else v, dtype=float)
        out[k] = jax.make_array_from_callback(v.shape, sharding, lambda idx, v=v: v[idx])
    return out


def _gather(res):
    """Per-point results as arrays every process can read (an all-gather across
    processes after a multi-process run; unchanged on one process)."""
    if jax.process_count() == 1:
        return res
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(res, tiled=True)


def run_points(
    loop, flat: dict, x0, t_end: float, settings, save_series: bool = False, batch_size: int | None = None
):
    """Run the flat grid ``{name: (P,) values}`` in one compiled, device-sharded program.

    Each device (of every process, after ``jax.distributed.initialize``; then every
    process must call this with the same arguments, and each gets all results)
    takes a slice of the grid and advances ``batch_size`` points at a
    time (``None``: :data:`BATCH_SIZE_CPU` on CPUs, all of a device's points in one
    ``vmap`` on GPUs/TPUs); the results do not depend on it.
    Returns the per-point results with a leading axis P (``ETDResult`` for
    :class:`ETDRK4` settings, ``SimulationResult`` for :class:`SolverSettings`).
    """
    n = len(next(iter(flat.values())))
    if batch_size is not None and int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1 or None, got {batch_size}")
    arrays = _shard(flat, n)
    x0 = jnp.asarray(x0, float)
    save = bool(save_series) and isinstance(settings, etd.ETDRK4)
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
        see :data:`BATCH_SIZE_CPU`; all of a device's points on GPUs); speed only, the
        results do not depend on it.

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
    res = run_points(loop, flat, x0, t_end, settings, save_series, batch_size)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), res)
