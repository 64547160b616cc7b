"""Long sweeps on disk: chunks written atomically, ``resume`` from what is there.

Layout for an output ``OUT.npz``:

- ``OUT.json`` (sidecar, written first): model, preset, grid, base parameters,
  controller settings, solver settings, t_end, x0, a fingerprint of the loop
  (``loop_sha256``), rotorjax/jax versions, chunk size, the grid hash
  (``grid_sha256``) and ``status`` (``"running"`` or ``"complete"``).
- ``OUT.npz.lock``: held while a sweep writes to ``OUT`` (see *Lock* below).
- ``OUT.npz.parts/chunk_NNNNN.npz``: the results of grid points
  ``[N * chunk, (N + 1) * chunk)`` of the flattened grid, each written to a
  temporary file and renamed (``os.replace`` is atomic), so a sweep killed with
  ``kill -9`` loses at most the chunk in flight. Besides the arrays, a chunk
  records the grid hash (``__grid_sha256``), its index (``__chunk_index``), its
  range ``[lo, hi)`` (``__chunk_range``) and the sha256 of its arrays
  (``__sha256``, see :func:`arrays_sha256`).
- ``OUT.npz`` (when complete): ``grid_<name>`` axes and one array per field of
  :class:`rotorjax.Metrics` (every field, so new metrics are saved too;
  ``verdict`` as ``unstable`` together with ``determined`` and ``status``), plus the
  run result's :data:`RESULT_KEYS` (``stopped``, ``steps``, ``dt_suggested``,
  ``step_error``), each with the grid's shape; with ``sync_current=True`` also
  ``sync_current`` (A, NaN where undefined; :func:`rotorjax.sweep`).

The grid hash is the sha256 of everything that determines the results: the
grid (names and values), the caller's ``meta`` (model, preset, parameters,
controller, ...; version strings excluded), the loop's own fingerprint (its
class, parameter values and structure), ``t_end``, ``x0``, the solver
settings and the chunk size.

``resume=True`` checks that the sidecar describes the same job (else a
ValueError says what differs), then verifies every chunk on disk *before*
anything is computed: a chunk that cannot be read (empty, truncated, not an
npz), lacks the record above, belongs to another grid, holds another index or
range, has arrays of the wrong length or set, or fails its checksum is **not
used**. With ``on_bad_chunk="recompute"`` (default) it is recomputed and its
file named in a :class:`ChunkWarning`; with ``on_bad_chunk="raise"`` a
ValueError names the first such file and nothing is computed. The result is
bitwise the same as an uninterrupted run because every chunk is the same
compiled program on the same points.

*Lock.* ``OUT.npz.lock`` is created with ``O_CREAT | O_EXCL`` and holds the
writer's pid, host and start time; it is removed when the sweep ends, also on
exceptions. A second writer to the same ``OUT`` gets a ValueError. A lock
whose pid is not alive on this host (a sweep killed with ``kill -9``) is stale:
it is taken over, with a :class:`ChunkWarning`. A lock from another host cannot
be checked and is never taken over: delete the file by hand once no sweep
writes there.

*Paths.* Before anything is computed, the output is validated: ``OUT`` must end
in ``.npz``, its directory must exist, be a directory and be writable, ``OUT``,
the sidecar and the lock must not be directories, and ``OUT.npz.parts`` must
not be a file; otherwise a one-line ValueError says which path is wrong.

Every file is created with mode ``0o666 & ~umask`` (the parts directory with
``0o777 & ~umask``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import socket
import time
import uuid
import warnings
from collections.abc import Callable

import jax
import numpy as np

from . import etd
from ._io import atomic_write, feed
from ._io import current_umask  # noqa: F401 - a name of this module before rotorjax._io
from .metrics import Metrics
from .sweep import _check_grid, grid_points, run_points

#: Names of the per-run metric arrays stored per chunk and in ``OUT.npz``: every
#: field of :class:`rotorjax.Metrics`, in declaration order.
METRIC_KEYS = tuple(f.name for f in dataclasses.fields(Metrics))

#: Arrays stored besides the metrics, fields of the run result (:class:`rotorjax.etd.ETDResult`):
#: ``stopped``, ``steps``, and the step guard's ``dt_suggested`` (s, NaN unless it refused a step)
#: and ``step_error`` (the run's largest error estimate); a result without the last two (the
#: adaptive solver's :class:`rotorjax.SimulationResult`, which has no step guard) stores NaN there.
RESULT_KEYS = ("stopped", "steps", "dt_suggested", "step_error")
_GUARD_KEYS = ("dt_suggested", "step_error")

_RECORD = ("__grid_sha256", "__chunk_index", "__chunk_range", "__sha256")
_VERSION_KEYS = ("rotorjax_version", "jax_version")


class ChunkWarning(UserWarning):
    """A chunk on disk was not used and is recomputed, or a stale lock was taken over."""


# --------------------------------------------------------------------------- files


def atomic_savez(path: str, **arrays) -> None:
    """Write ``arrays`` to the ``.npz`` file ``path`` atomically (temporary file + rename,
    :func:`rotorjax._io.atomic_write`).

    The file gets mode ``0o666 & ~umask``; a reader sees the old file or the new one,
    never a partial one; on an exception nothing is left behind.
    """
    atomic_write(path, lambda fh: np.savez(fh, **arrays))


def atomic_json(path: str, payload: dict) -> None:
    """Write ``payload`` as indented JSON to ``path`` atomically (as :func:`atomic_savez`)."""
    atomic_write(path, lambda fh: json.dump(payload, fh, indent=2), binary=False)


def chunk_arrays(res) -> dict:
    """Numpy arrays of a (batched) run result: every :class:`rotorjax.Metrics` field,
    plus :data:`RESULT_KEYS`; each with the result's batch shape (``dt_suggested`` and
    ``step_error`` NaN for a result that lacks them); plus ``sync_current`` (A) where the
    sweep computed it (``outputs["sync_current"]``, :func:`rotorjax.sweep`)."""
    m = res.metrics
    out = {f.name: np.asarray(getattr(m, f.name)) for f in dataclasses.fields(m)}
    for k in RESULT_KEYS:
        value = getattr(res, k, None)
        if value is None and k in _GUARD_KEYS:
            value = np.full(np.shape(res.stopped), np.nan)
        out[k] = np.asarray(value)
    outputs = getattr(res, "outputs", None)
    if isinstance(outputs, dict) and "sync_current" in outputs:
        out["sync_current"] = np.asarray(outputs["sync_current"], dtype=float)
    return out


def sidecar_path(out: str) -> str:
    """The JSON sidecar of the sweep output ``out`` (``OUT.npz`` -> ``OUT.json``)."""
    return os.path.splitext(out)[0] + ".json"


def lock_path(out: str) -> str:
    """The lock file of the sweep output ``out`` (``OUT.npz`` -> ``OUT.npz.lock``)."""
    return out + ".lock"


def parts_path(out: str) -> str:
    """The chunk directory of the sweep output ``out`` (``OUT.npz`` -> ``OUT.npz.parts``)."""
    return out + ".parts"


# names the CLI imports
_atomic_savez = atomic_savez
_atomic_json = atomic_json
_chunk_arrays = chunk_arrays


# --------------------------------------------------------------------------- hashes


def arrays_sha256(arrays: dict) -> str:
    """Hex sha256 of ``{name: array}``: names (sorted), dtypes, shapes and C-order bytes."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def loop_fingerprint(loop) -> str:
    """Hex sha256 of a loop: classes, parameter values (bytes) and static settings."""
    h = hashlib.sha256()
    feed(h, loop)
    return h.hexdigest()


def grid_hash(job: dict) -> str:
    """Hex sha256 of a sweep's job description (canonical JSON, version strings left out)."""
    payload = {k: v for k, v in job.items() if k not in _VERSION_KEYS}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


# --------------------------------------------------------------------------- paths and lock


def check_output_path(out: str) -> None:
    """Raise ValueError (one line) unless a sweep can write ``out`` (see module docstring)."""
    if not isinstance(out, str) or not out.endswith(".npz"):
        raise ValueError(f"the sweep output must be a .npz file, got {out!r}")
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.exists(out_dir):
        raise ValueError(f"output directory does not exist: {out_dir}")
    if not os.path.isdir(out_dir):
        raise ValueError(f"output directory is not a directory: {out_dir}")
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise ValueError(f"output directory is not writable: {out_dir}")
    for path, what in ((out, "the sweep output"), (sidecar_path(out), "the sweep's sidecar"),
                       (lock_path(out), "the sweep's lock file")):
        if os.path.isdir(path):
            raise ValueError(f"{what} {path} is a directory")
    parts = parts_path(out)
    if os.path.exists(parts) and not os.path.isdir(parts):
        raise ValueError(f"the sweep's chunk directory {parts} exists and is not a directory")
    if os.path.isdir(parts) and not os.access(parts, os.W_OK | os.X_OK):
        raise ValueError(f"the sweep's chunk directory {parts} is not writable")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    except (OSError, OverflowError, ValueError):
        return False
    return True


def _read_lock(path: str) -> tuple[str, dict | None]:
    """``(raw text, parsed dict or None)``; raises FileNotFoundError if the lock vanished."""
    with open(path) as fh:
        text = fh.read()
    try:
        info = json.loads(text)
    except ValueError:
        return text, None
    return text, info if isinstance(info, dict) else None


def acquire_lock(out: str) -> dict:
    """Take ``OUT.npz.lock`` (``O_CREAT | O_EXCL``); return what it holds.

    Returns
    -------
    dict with ``pid``, ``host``, ``started`` (Unix time, s) and ``token`` (unique
    to this holder), as written in the file; give it to :func:`release_lock`.

    Raises
    ------
    ValueError if another sweep holds the lock (its pid is alive on this host, or it
    is on another host, or the file cannot be read as a lock), or the directory
    refuses the file. A lock whose pid is not alive on this host is taken over
    (with a :class:`ChunkWarning`).
    """
    path = lock_path(out)
    host = socket.gethostname()
    mine = {"pid": os.getpid(), "host": host, "started": time.time(), "token": uuid.uuid4().hex}
    for _ in range(3):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            try:
                text, info = _read_lock(path)
            except FileNotFoundError:  # released meanwhile: try again
                continue
            except OSError as err:
                raise ValueError(f"cannot read the sweep lock {path}: {err.strerror}") from None
            clear = f"if no sweep writes to {out}, delete {path}"
            if info is None or not isinstance(info.get("pid"), int):
                raise ValueError(f"another sweep holds {path} (unreadable lock; {clear})")
            if info.get("host") != host:
                raise ValueError(f"another sweep holds {path} (pid {info['pid']} on host "
                                 f"{info.get('host')!r}; {clear})")
            if _pid_alive(info["pid"]):
                raise ValueError(f"another sweep holds {path} (pid {info['pid']} on this host; {clear})")
            try:  # stale: take it over, unless it changed since it was read
                if _read_lock(path)[0] != text:
                    continue
                os.remove(path)
            except FileNotFoundError:
                continue
            warnings.warn(f"took over the stale sweep lock {path} (pid {info['pid']} is not running)",
                          ChunkWarning, stacklevel=3)
            continue
        except OSError as err:
            raise ValueError(f"cannot create the sweep lock {path}: {err.strerror}") from None
        with os.fdopen(fd, "w") as fh:
            json.dump(mine, fh)
        return mine
    raise ValueError(f"could not take the sweep lock {path} (other sweeps keep taking it)")


def release_lock(out: str, holder: dict) -> None:
    """Remove ``OUT.npz.lock`` if it still holds ``holder`` (from :func:`acquire_lock`)."""
    path = lock_path(out)
    try:
        _, info = _read_lock(path)
        if info is not None and info.get("token") == holder.get("token"):
            os.remove(path)
    except OSError:
        pass


# --------------------------------------------------------------------------- chunks


def read_chunk(path: str, *, grid_sha256: str, index: int, lo: int, hi: int,
               keys: tuple[str, ...] | None = None) -> tuple[dict | None, str]:
    """Load and verify one chunk file.

    Parameters
    ----------
    path : the chunk's ``.npz``.
    grid_sha256 : the sweep's grid hash (:func:`grid_hash`).
    index, lo, hi : the chunk's index and its range ``[lo, hi)`` of flattened grid points.
    keys : the array names it must hold (``None``: :data:`METRIC_KEYS` + :data:`RESULT_KEYS`).

    Returns
    -------
    ``(arrays, "")`` with ``{name: (hi - lo,) array}`` when the chunk is intact, else
    ``(None, reason)`` with a short reason.
    """
    keys = METRIC_KEYS + RESULT_KEYS if keys is None else tuple(keys)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # own handle: closed on errors too
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        return None, "missing"
    except Exception as err:  # empty, truncated, not a zip, bad member: unreadable
        text = str(err).strip()
        return None, f"unreadable ({type(err).__name__}{': ' + text.splitlines()[0] if text else ''})"
    if any(k not in data for k in _RECORD):
        return None, "no chunk record (grid hash, index, range, checksum)"
    try:
        g = str(data.pop("__grid_sha256"))
        i = int(data.pop("__chunk_index"))
        rng = [int(v) for v in np.asarray(data.pop("__chunk_range")).reshape(-1)]
        digest = str(data.pop("__sha256"))
    except (TypeError, ValueError):
        return None, "malformed chunk record"
    if g != grid_sha256:
        return None, "from another sweep (grid hash differs)"
    if i != index:
        return None, f"holds chunk {i}, expected chunk {index}"
    if rng != [lo, hi]:
        return None, f"holds points {rng}, expected [{lo}, {hi}]"
    if sorted(data) != sorted(keys):
        return None, f"holds arrays {sorted(data)}, expected {sorted(keys)}"
    if any(np.shape(v)[:1] != (hi - lo,) for v in data.values()):
        return None, f"arrays of the wrong length (expected {hi - lo} points)"
    if arrays_sha256(data) != digest:
        return None, "checksum mismatch"
    return data, ""


def write_chunk(path: str, arrays: dict, *, grid_sha256: str, index: int, lo: int, hi: int) -> None:
    """Write one chunk (``{name: (hi - lo,) array}``) with its record, atomically."""
    atomic_savez(path, **arrays, __grid_sha256=np.array(grid_sha256), __chunk_index=np.array(index, np.int64),
                 __chunk_range=np.array([lo, hi], np.int64), __sha256=np.array(arrays_sha256(arrays)))


def _agreed(mask: np.ndarray) -> np.ndarray:
    """Process 0's ``mask`` on every process (one process: unchanged)."""
    if jax.process_count() == 1:
        return mask
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.broadcast_one_to_all(mask.astype(np.int32))).astype(bool)


def _chunk_name(i: int) -> str:
    return f"chunk_{i:05d}.npz"


def _chunk_keys(job: dict) -> tuple[str, ...]:
    """The arrays each chunk of ``job`` holds: :data:`METRIC_KEYS` + :data:`RESULT_KEYS`, and
    ``sync_current`` where the job computes it."""
    return METRIC_KEYS + RESULT_KEYS + (("sync_current",) if job.get("sync_current") else ())


def _prepare(out: str, job: dict, digest: str, ranges: list, resume: bool, on_bad_chunk: str) -> np.ndarray:
    """Under the lock: check the sidecar, clear or verify the chunks, write the sidecar.

    Returns the (n_chunks,) bool mask of intact chunks to reuse.
    """
    side = sidecar_path(out)
    parts = parts_path(out)
    n_chunks = len(ranges)
    if resume:
        if not os.path.isfile(side):
            raise FileNotFoundError(f"--resume: no sidecar {side} from an earlier run")
        try:
            with open(side) as fh:
                old = json.load(fh)
        except ValueError:
            raise ValueError(f"--resume: the sidecar {side} is not valid JSON") from None
        if not isinstance(old, dict):
            raise ValueError(f"--resume: the sidecar {side} does not describe a sweep")
        diff = [k for k in job if k not in _VERSION_KEYS and old.get(k) != job[k]]
        if diff:
            raise ValueError(f"--resume: {side} describes a different sweep (differs in: {', '.join(diff)})")
    if os.path.isdir(parts):
        for name in os.listdir(parts):
            if name.endswith(".tmp") or (not resume and name.startswith("chunk_")):
                os.remove(os.path.join(parts, name))  # a killed write's temporary, or an earlier sweep
    os.makedirs(parts, exist_ok=True)
    done = np.zeros(n_chunks, bool)
    if resume:
        bad = []
        for i, (lo, hi) in enumerate(ranges):
            path = os.path.join(parts, _chunk_name(i))
            if not os.path.lexists(path):
                continue
            if not os.path.isfile(path):
                raise ValueError(f"--resume: chunk {path} is not a file")
            arrays, why = read_chunk(path, grid_sha256=digest, index=i, lo=lo, hi=hi, keys=_chunk_keys(job))
            if arrays is not None:
                done[i] = True
                continue
            if on_bad_chunk == "raise":
                raise ValueError(f"--resume: chunk {path} cannot be used: {why}")
            bad.append(f"{path} ({why})")
        if bad:
            warnings.warn(f"--resume: {len(bad)} chunk(s) not used and recomputed: " + "; ".join(bad),
                          ChunkWarning, stacklevel=3)
    atomic_json(side, {**job, "grid_sha256": digest, "status": "running"})
    return done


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
    on_bad_chunk: str = "recompute",
    sync_current: bool = False,
) -> dict:
    """Run ``grid`` in chunks of ``chunk`` points, writing each to disk; return the arrays.

    Parameters
    ----------
    loop, grid, x0, t_end, settings : as :func:`rotorjax.sweep` (``settings`` an ETDRK4;
        ``x0`` of shape (n_states,), ``t_end`` in s).
    out : path of the final ``.npz`` (validated, and its lock taken, before anything is
        computed; see the module docstring).
    meta : JSON-able description of the job (model, preset, parameters, ...), stored
        in the sidecar, compared on ``resume`` and part of the grid hash.
    chunk : grid points per compiled batch (>= 1).
    resume : continue a previous run of the same job from its chunks on disk; every
        chunk is verified first.
    progress : called as ``progress(done_points, total_points, elapsed_s)`` after each
        computed chunk (``done_points`` the end of that chunk's range).
    on_bad_chunk : ``"recompute"`` (default): a chunk that fails verification on
        ``resume`` is recomputed and named in a :class:`ChunkWarning`; ``"raise"``: a
        ValueError names it before anything is computed.
    sync_current : also store each point's ``sync_current`` (A; :func:`rotorjax.sweep`), computed
        in the sweep's program; part of the job (a sweep without it is another job).

    Returns
    -------
    dict of arrays with the grid's shape (see module docstring), plus ``grid_<name>``
    (P,) axes; ``None`` on the processes other than 0 of a ``jax.distributed`` job
    (every process calls this with the same arguments and computes its devices' share
    of each chunk; process 0 checks and writes the files, the sidecar and the lock).

    Raises
    ------
    ValueError for a bad output path, an output held by another sweep's lock, a
    ``resume`` of a different sweep, or (``on_bad_chunk="raise"``) an unusable chunk;
    FileNotFoundError for ``resume`` without a sidecar.
    """
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    if on_bad_chunk not in ("recompute", "raise"):
        raise ValueError(f"on_bad_chunk must be 'recompute' or 'raise', got {on_bad_chunk!r}")
    if not isinstance(out, str) or not out.endswith(".npz"):
        raise ValueError(f"the sweep output must be a .npz file, got {out!r}")
    flat, shape = grid_points(grid)
    _check_grid(loop, flat)
    total = int(np.prod(shape))
    n_chunks = -(-total // chunk)
    ranges = [(i * chunk, min(total, (i + 1) * chunk)) for i in range(n_chunks)]
    solver = {"method": type(settings).__name__}
    if dataclasses.is_dataclass(settings):
        solver.update({f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)})
    job = {
        **meta,
        "grid": {k: np.asarray(v, float).reshape(-1).tolist() for k, v in grid.items()},
        "shape": list(shape),
        "t_end": float(t_end),
        "x0": [float(v) for v in np.asarray(x0).reshape(-1)],
        "solver": solver,
        "loop_sha256": loop_fingerprint(loop),
        "chunk": int(chunk),
    }
    if sync_current:
        job["sync_current"] = True
    digest = grid_hash(job)
    parts = parts_path(out)
    paths = [os.path.join(parts, _chunk_name(i)) for i in range(n_chunks)]

    lead = jax.process_index() == 0  # with jax.distributed: process 0 alone touches the files
    holder = None
    try:
        error = None
        done = np.zeros(n_chunks, bool)
        if lead:
            try:
                check_output_path(out)
                holder = acquire_lock(out)
                done = _prepare(out, job, digest, ranges, resume, on_bad_chunk)
            except (ValueError, OSError) as err:
                error = err
        agreed = _agreed(np.concatenate([[error is None], done]))
        if error is not None:
            raise error
        if not agreed[0]:
            raise ValueError(f"process 0 refused the sweep output {out} (see its error)")
        done = agreed[1:]

        t0 = time.perf_counter()
        x0 = np.asarray(x0, float)
        for i, (lo, hi) in enumerate(ranges):
            if done[i]:
                continue
            sl = {k: v[lo:hi] for k, v in flat.items()}
            if hi - lo < chunk:  # pad the last chunk so every chunk reuses one compiled program
                sl = {k: np.concatenate([v, np.repeat(v[-1:], chunk - (hi - lo))]) for k, v in sl.items()}
            res = jax.block_until_ready(run_points(loop, sl, x0, t_end, settings, sync_current=sync_current))
            if lead:
                arrays = {k: v[: hi - lo] for k, v in chunk_arrays(res).items()}
                write_chunk(paths[i], arrays, grid_sha256=digest, index=i, lo=lo, hi=hi)
                if progress is not None:
                    progress(hi, total, time.perf_counter() - t0)
        if not lead:
            return None

        pieces = []
        for i, (lo, hi) in enumerate(ranges):
            arrays, why = read_chunk(paths[i], grid_sha256=digest, index=i, lo=lo, hi=hi, keys=_chunk_keys(job))
            if arrays is None:
                raise ValueError(f"chunk {paths[i]} changed while the sweep ran: {why}")
            pieces.append(arrays)
        result = {k: np.concatenate([p[k] for p in pieces]).reshape(shape + np.shape(pieces[0][k])[1:])
                  for k in pieces[0]}
        for k, v in grid.items():
            result[f"grid_{k}"] = np.asarray(v, float).reshape(-1)
        atomic_savez(out, **result)
        atomic_json(sidecar_path(out), {**job, "grid_sha256": digest, "status": "complete"})
        return result
    finally:
        if holder is not None:
            release_lock(out, holder)
