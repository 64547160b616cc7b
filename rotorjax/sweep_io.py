"""Long sweeps on disk: chunks written atomically, ``resume`` from what is there.

Layout for an output ``OUT.npz``:

- ``OUT.json`` (sidecar, written first): model, preset, grid, base parameters,
  controller settings, solver settings, t_end, x0, rotorjax/jax versions,
  chunk size, and ``status`` (``"running"`` or ``"complete"``).
- ``OUT.npz.parts/chunk_NNNNN.npz``: the metrics of grid points
  ``[N * chunk, (N + 1) * chunk)`` of the flattened grid, each written to a
  temporary file and renamed (``os.replace`` is atomic), so a sweep killed with
  ``kill -9`` loses at most the chunk in flight.
- ``OUT.npz`` (when complete): ``grid_<name>`` axes and one array per metric
  with the grid's shape (``verdict`` as 0 stable / 1 unstable in ``unstable``).

``resume=True`` checks that the sidecar describes the same job (else a
ValueError says what differs) and computes only the missing chunks; the
result is bitwise the same as an uninterrupted run because every chunk is the
same compiled program on the same points.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable

import jax
import numpy as np

from . import etd
from .sweep import _check_grid, grid_points, run_points

METRIC_KEYS = (
    "max_displacement",
    "final_amplitude",
    "sync_amplitude",
    "growth_rate",
    "unstable",
    "t_final",
    "settling_time",
    "settled",
)


def _atomic_savez(path: str, **arrays) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp.npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _atomic_json(path: str, payload: dict) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp.json")
    with os.fdopen(fd, "w") as fh:
        json.dump(payload, fh, indent=2)
    os.replace(tmp, path)


def _chunk_arrays(res) -> dict:
    m = res.metrics
    out = {k: np.asarray(getattr(m, k)) for k in METRIC_KEYS}
    out["stopped"] = np.asarray(res.stopped)
    out["steps"] = np.asarray(res.steps)
    return out


def sidecar_path(out: str) -> str:
    return os.path.splitext(out)[0] + ".json"


def _agreed(mask: np.ndarray) -> np.ndarray:
    """Process 0's ``mask`` on every process (one process: unchanged)."""
    if jax.process_count() == 1:
        return mask
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.broadcast_one_to_all(mask.astype(np.int32))).astype(bool)


def run_sweep_to_disk(
    loop,
    grid: dict,
    out: str,
    *,
    x0,
    t_end: float,
    settings: etd.ETDRK4,
    meta: dict,
    chunk: int = 1000,
    resume: bool = False,
    progress: Callable[[int, int, float], None] | None = None,
) -> dict:
    """Run ``grid`` in chunks of ``chunk`` points, writing each to disk; return the arrays.

    Parameters
    ----------
    loop, grid, x0, t_end, settings : as :func:`rotorjax.sweep` (``settings`` an ETDRK4).
    out : path of the final ``.npz``.
    meta : JSON-able description of the job (model, preset, parameters, ...), stored
        in the sidecar and compared on ``resume``.
    chunk : grid points per compiled batch (>= 1).
    resume : continue a previous run of the same job from its chunks on disk.
    progress : called as ``progress(done_points, total_points, elapsed_s)`` after each chunk.

    Returns
    -------
    dict of arrays with the grid's shape (see module docstring), plus ``grid_<name>``;
    ``None`` on the processes other than 0 of a ``jax.distributed`` job (every process
    calls this with the same arguments and computes its devices' share of each chunk;
    process 0 writes the files and the sidecar).
    """
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    if not out.endswith(".npz"):
        raise ValueError(f"the sweep output must be a .npz file, got {out!r}")
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir):
        raise FileNotFoundError(f"output directory does not exist: {out_dir}")
    flat, shape = grid_points(grid)
    _check_grid(loop, flat)
    total = int(np.prod(shape))
    n_chunks = -(-total // chunk)
    job = {
        **meta,
        "grid": {k: np.asarray(v, float).reshape(-1).tolist() for k, v in grid.items()},
        "shape": list(shape),
        "t_end": float(t_end),
        "x0": [float(v) for v in np.asarray(x0).reshape(-1)],
        "solver": {"method": "ETDRK4", "dt": settings.dt, "stop_at_clearance": settings.stop_at_clearance},
        "chunk": int(chunk),
    }
    side = sidecar_path(out)
    parts = out + ".parts"
    if resume:
        if not os.path.isfile(side):
            raise FileNotFoundError(f"--resume: no sidecar {side} from an earlier run")
        with open(side) as fh:
            old = json.load(fh)
        diff = [k for k in job if k not in ("rotorjax_version", "jax_version") and old.get(k) != job[k]]
        if diff:
            raise ValueError(f"--resume: {side} describes a different sweep (differs in: {', '.join(diff)})")
    lead = jax.process_index() == 0  # with jax.distributed: process 0 alone touches the files
    if lead:
        if not resume and os.path.isdir(parts):
            for name in os.listdir(parts):
                if name.startswith("chunk_"):
                    os.remove(os.path.join(parts, name))
        os.makedirs(parts, exist_ok=True)
        _atomic_json(side, {**job, "status": "running"})
    paths = [os.path.join(parts, f"chunk_{i:05d}.npz") for i in range(n_chunks)]
    done = _agreed(np.array([resume and lead and os.path.isfile(p) for p in paths]))

    t0 = time.perf_counter()
    x0 = np.asarray(x0, float)
    for i in range(n_chunks):
        path = paths[i]
        if done[i]:
            continue
        lo, hi = i * chunk, min(total, (i + 1) * chunk)
        sl = {k: v[lo:hi] for k, v in flat.items()}
        if hi - lo < chunk:  # pad the last chunk so every chunk reuses one compiled program
            sl = {k: np.concatenate([v, np.repeat(v[-1:], chunk - (hi - lo))]) for k, v in sl.items()}
        res = jax.block_until_ready(run_points(loop, sl, x0, t_end, settings))
        arrays = {k: v[: hi - lo] for k, v in _chunk_arrays(res).items()}
        if lead:
            _atomic_savez(path, **arrays)
        if progress is not None and lead:
            progress(hi, total, time.perf_counter() - t0)
    if not lead:
        return None

    pieces = [dict(np.load(os.path.join(parts, f"chunk_{i:05d}.npz"))) for i in range(n_chunks)]
    result = {k: np.concatenate([p[k] for p in pieces]).reshape(shape) for k in pieces[0]}
    for k, v in grid.items():
        result[f"grid_{k}"] = np.asarray(v, float).reshape(-1)
    _atomic_savez(out, **result)
    _atomic_json(side, {**job, "status": "complete"})
    return result
