"""Where grids of independent runs execute: batches per device, devices per job.

One place for the execution layout shared by :mod:`rotorjax.sweep` (time-domain
grids) and :mod:`rotorjax.analysis` (eigenvalue maps): the grid is padded to a
multiple of the device count and sharded along its only axis over every device
of the job (``jax.sharding`` / ``jax.shard_map``; with ``jax.distributed`` the
devices of all processes), and each device advances its points in batches.
Nothing here changes a number: only where and in which groups it is computed.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np

from . import _rows

BATCH_SIZE_CPU = 256
"""Grid points advanced together on a CPU device (``jax.lax.map`` over batches of
``jax.vmap``): one vmap over all points is slower per point than batches of a few
hundred, whose working set stays in cache (docs/benchmarks.md). On GPUs and TPUs
the default is one vmap over each device's points. Results do not depend on it."""


BATCH_SIZE_ROWS = 64
"""Grid points advanced together on a CPU device in a process where the fixed-step loops can run
as rows over the runs (:func:`rotorjax._rows.enabled`), for the sweeps whose integrator's loop
does (``AbstractIntegrator.rows``: ETDRK4; the sampled-data loop keeps :data:`BATCH_SIZE_CPU`).
The step's few hundred rows of a batch then stay in cache (the batch sizes timed:
docs/benchmarks.md)."""


def _default_batch_size(rows: bool = True) -> int | None:
    """Points per batch on this process's devices; ``rows``: the integrator's loop can run as rows
    (``AbstractIntegrator.rows``)."""
    if jax.local_devices()[0].platform != "cpu":
        return None
    return BATCH_SIZE_ROWS if rows and _rows.enabled() else BATCH_SIZE_CPU


def _map_points(one, flat: dict, batch_size: int | None):
    """``one`` over the points of ``flat`` ({name: (n,) array}): one ``vmap``, or a ``lax.map``
    over batches of ``batch_size`` points (a ``vmap`` each) and one ``vmap`` for the rest.

    The batches are formed here with explicit shapes: ``jax.lax.map(..., batch_size=...)``
    reshapes its outputs with an inferred axis, which fails (ZeroDivisionError) for the empty
    arrays a run without controller states returns (jax 0.10.2)."""
    n = len(next(iter(flat.values())))
    if batch_size is None or n <= batch_size:
        return jax.vmap(one)(flat)
    nb = n // batch_size
    head = jax.tree.map(lambda a: a[: nb * batch_size].reshape((nb, batch_size) + a.shape[1:]), flat)
    out = jax.lax.map(jax.vmap(one), head)
    out = jax.tree.map(lambda a: a.reshape((nb * batch_size,) + a.shape[2:]), out)
    if nb * batch_size == n:
        return out
    rest = jax.vmap(one)(jax.tree.map(lambda a: a[nb * batch_size:], flat))
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b]), out, rest)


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


def use_cpu_cores() -> None:
    """Make each CPU core a JAX device (``--xla_force_host_platform_device_count``), so that
    a sweep, sharded over the devices, uses every core: XLA:CPU runs the small per-step
    kernels of a batch on one core. Used by ``rotorjax sweep`` only (eigenvalue maps stay
    on one device: see :func:`rotorjax.analysis.eigenvalues`). Only before JAX starts its
    backend; ``ROTORJAX_CPU_DEVICES=N`` overrides the count, an explicit XLA_FLAGS wins."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    try:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            return
    except (ImportError, AttributeError):  # private API moved: leave JAX's default
        return
    text = os.environ.get("ROTORJAX_CPU_DEVICES", "")
    try:
        n = int(text) if text else len(os.sched_getaffinity(0))
    except (ValueError, AttributeError):
        n = os.cpu_count() or 1
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()
