"""Traced programs kept on disk between processes (``jax.export``), so that a repeated sweep skips
tracing.

JAX's persistent compilation cache (:func:`rotorjax._config.use_compilation_cache`) reuses the
compiled program of an earlier process, but every process still traces the program first, to
find the cache's key: for a large sweep, seconds of a command that otherwise loads its compiled
program and runs (docs/benchmarks.md, "Start-up and the caches"). Here a traced program is
stored as JAX's serialized :class:`jax.export.Exported` (StableHLO, with its input and output
shapes and shardings) in ``<cache_dir>/programs/<key>.rjp``, and a later process with the same
key calls it without tracing; its compilation is then found in the compilation cache.

The key is a sha256 of everything the traced program depends on:

- the source of every module of the installed rotorjax (so an edit of the code is a new key);
- the JAX and jaxlib versions, the platform, device kinds and counts, and ``XLA_FLAGS``;
- the JAX options that change a trace (:data:`_TRACE_OPTIONS`) and the ``ROTORJAX_*``
  environment variables;
- the call's arguments: array arguments by shape, dtype and sharding; every other value (the
  static part of equinox's ``filter_jit``: floats, strings, classes, a loop held as constants)
  by its value.

A program is stored only where that description is complete: every class and function among the
static arguments must be rotorjax's own (module-level, so that its code is in the source digest)
or one of a few libraries' (:data:`_LIBRARIES`: diffrax, equinox, ..., their versions in the key),
and every other static value a plain number, string, ``None``, array or container of them. A
user's own plant class, a closure or a lambda in the arguments makes :func:`stored` return
``None``, and the caller traces as usual. Programs are stored only where rotorjax's compilation
cache is on (:func:`rotorjax._config.use_compilation_cache`: the command line; a library call
writes nothing unless its caller turned it on), and not in a multi-process job.

A program that JAX cannot export (one with host callbacks, as diffrax's checks of its save times
are) is run from its trace in this process and not stored.

A stored file holds the serialized program and its output structure (a pickle of the output
pytree with integer leaves, read back by an unpickler that accepts rotorjax's classes only). A
file that cannot be read is ignored and written anew. The numbers are those of the traced
program: a stored program is the same StableHLO as the one traced (tests/test_programs.py).
"""

from __future__ import annotations

import hashlib
import io
import os
import pickle
import sys

import equinox as eqx
import jax
import numpy as np

from . import _config
from ._io import Undescribable, atomic_write, feed

FORMAT = 1
"""Version of the stored file's layout (part of the key)."""
MAX_FILES = 256
"""Stored programs kept; the least recently used beyond this are deleted when one is written."""
_TRACE_OPTIONS = ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_rank_promotion",
                  "jax_numpy_dtype_promotion", "jax_default_prng_impl", "jax_threefry_partitionable",
                  "jax_enable_checks", "jax_debug_nans", "jax_debug_infs", "jax_disable_jit")
"""JAX options whose values are part of the key."""
_OWN = "rotorjax"
_LIBRARIES = ("diffrax", "equinox", "lineax", "optimistix", "jax", "numpy")
"""Packages besides rotorjax whose module-level classes and functions may be among the static
arguments (their versions are part of the key)."""
_SOURCE: list = []
_LOADED: dict = {}


_Incomplete = Undescribable
"""A static argument whose value the key cannot describe."""


def source_digest() -> str:
    """Hex sha256 of the source of every ``.py`` file of the installed rotorjax package (computed
    once per process)."""
    if not _SOURCE:
        root = os.path.dirname(os.path.abspath(__file__))
        h = hashlib.sha256()
        for folder, dirs, files in os.walk(root):
            dirs.sort()
            for name in sorted(files):
                if name.endswith(".py"):
                    path = os.path.join(folder, name)
                    h.update(os.path.relpath(path, root).encode() + b"\0")
                    with open(path, "rb") as f:
                        h.update(f.read())
        _SOURCE.append(h.hexdigest())
    return _SOURCE[0]


def _own(obj) -> bool:
    """``obj`` (a class or function) is defined at module level in rotorjax or in one of
    :data:`_LIBRARIES`."""
    module = (getattr(obj, "__module__", None) or "").split(".")[0]
    qualname = getattr(obj, "__qualname__", "")
    return (module == _OWN or module in _LIBRARIES) and "<locals>" not in qualname


def _describe(h, obj, values: bool) -> None:
    """Feed ``h`` a complete description of the argument ``obj``; arrays by value where ``values``
    (compile-time constants), by shape, dtype and sharding otherwise. :class:`_Incomplete` where
    the description could miss a difference (:func:`rotorjax._io.feed`, admitting the classes
    and functions of :func:`_own`)."""
    feed(h, obj, values, admit=_own)


def _version(name: str) -> str | None:
    """The version of the installed package ``name``: its ``__version__`` where it is imported,
    else its distribution's (a stored program is found without importing diffrax, and its key
    still holds diffrax's version); None where it is not installed."""
    module = sys.modules.get(name)
    if module is not None:
        return getattr(module, "__version__", None)
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _environment(h) -> None:
    """Feed ``h`` the versions, devices, flags and options a trace depends on."""
    import jaxlib

    devices = jax.devices()
    versions = tuple((name, _version(name)) for name in _LIBRARIES)
    h.update(repr((FORMAT, sys.version_info[:2], versions, jaxlib.__version__, source_digest(),
                   jax.default_backend(), tuple(d.device_kind for d in devices), len(devices),
                   jax.local_device_count(), os.environ.get("XLA_FLAGS", ""),
                   sorted((k, v) for k, v in os.environ.items() if k.startswith("ROTORJAX_")),
                   tuple((name, repr(getattr(jax.config, name, None))) for name in _TRACE_OPTIONS))).encode())


def key(name: str, args: tuple) -> str | None:
    """Hex sha256 key of the program ``name`` called with ``args`` in this process's environment
    (see the module docstring), or ``None`` where it cannot be described completely."""
    h = hashlib.sha256(name.encode() + b"\0")
    try:
        _environment(h)
        _describe(h, args, False)
    except _Incomplete:
        return None
    return h.hexdigest()


class _OwnUnpickler(pickle.Unpickler):
    """Unpickles rotorjax's classes only (a stored output structure)."""

    def find_class(self, module, name):
        if module == _OWN or module.startswith(_OWN + "."):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not rotorjax's")


class Program(eqx.Module):
    """A traced program, from disk or traced here: call it with the arguments it was keyed on.

    Attributes
    ----------
    call : the compiled call of the exported program (``jax.jit`` of ``Exported.call``).
    out_tree : the output pytree structure.
    out_bytes : bytes of all its outputs.
    """

    call: object
    out_tree: object
    out_bytes: int

    def __call__(self, *args):
        leaves = self.call(*jax.tree.leaves(eqx.filter(args, eqx.is_array)))
        return jax.tree.unflatten(self.out_tree, leaves)


def _folder() -> str | None:
    """``<cache_dir>/programs`` where rotorjax's compilation cache is on in this process
    (:func:`rotorjax._config.use_compilation_cache`, as the command line calls it), else None."""
    path = _config.cache_dir()
    if path is None or getattr(jax.config, "jax_compilation_cache_dir", None) != path:
        return None
    return os.path.join(path, "programs")


def _read(path: str):
    """``(Exported, out_tree)`` from a stored file, or None where it cannot be read."""
    from jax import export

    try:
        with open(path, "rb") as f:
            record = _OwnUnpickler(io.BytesIO(f.read())).load()
        if not (isinstance(record, dict) and record.get("format") == FORMAT):
            return None
        exported = export.deserialize(bytearray(record["exported"]))
        skeleton = record["skeleton"]
        leaves, tree = jax.tree.flatten(skeleton)
        if leaves != list(range(len(leaves))) or len(leaves) != len(exported.out_avals):
            return None
        os.utime(path)  # recently used
        return exported, tree
    except Exception:  # noqa: BLE001 - any unreadable file is a miss, written anew
        return None


def _write(folder: str, path: str, exported, out_tree) -> None:
    """Store atomically (a partly written file never has the final name); keep :data:`MAX_FILES`."""
    try:
        os.makedirs(folder, exist_ok=True)
        record = {"format": FORMAT, "exported": bytes(exported.serialize()),
                  "skeleton": jax.tree.unflatten(out_tree, list(range(out_tree.num_leaves)))}
        atomic_write(path, lambda f: pickle.dump(record, f, protocol=pickle.HIGHEST_PROTOCOL))
        files = sorted((os.path.join(folder, n) for n in os.listdir(folder) if n.endswith(".rjp")),
                       key=os.path.getmtime)
        for old in files[:-MAX_FILES]:
            os.remove(old)
    except Exception:  # noqa: BLE001 - a cache that cannot be written only costs the next trace
        return


def _nbytes(avals) -> int:
    return sum(int(np.prod(a.shape)) * np.dtype(a.dtype).itemsize for a in avals)


def stored(name: str, fn, args: tuple, compiler_options: dict | None = None, check=None) -> Program | None:
    """The program ``fn(*args)`` (its array leaves traced, every other leaf static, as
    ``eqx.filter_jit``), from disk where it was stored by an earlier process, else traced and stored.

    Parameters
    ----------
    name : the program's name, which must identify ``fn`` (the key holds the name, not the
        function; the function's code is in the source digest).
    fn : the function; its outputs a pytree of arrays.
    args : its arguments (see :func:`key` for what may be among them).
    compiler_options : XLA compile options of the call (as ``jax.jit``'s).
    check : called as ``check(out_bytes)`` before anything is compiled (a refusal raises).

    Returns
    -------
    A :class:`Program`, or ``None`` where the program cannot be stored (an argument the key
    cannot describe, a multi-process job, the cache turned off): trace as usual then.
    """
    if jax.process_count() != 1:
        return None
    folder = _folder()
    if folder is None:
        return None
    digest = key(name, args)
    if digest is None:
        return None
    if digest in _LOADED:
        program = _LOADED[digest]
        if check is not None:
            check(program.out_bytes)
        return program
    try:
        from jax import export
    except ImportError:  # a JAX without jax.export: traced as usual
        return None

    options = None if not compiler_options else dict(compiler_options)
    path = os.path.join(folder, f"{digest}.rjp")
    found = _read(path) if os.path.exists(path) else None
    if found is None:
        dynamic, static = eqx.partition(args, eqx.is_array)
        leaves, tree = jax.tree.flatten(dynamic)
        out = []

        def flat(*traced):
            result = fn(*eqx.combine(jax.tree.unflatten(tree, traced), static))
            values, structure = jax.tree.flatten(result)
            out[:] = [structure]
            return values

        jitted = jax.jit(flat, compiler_options=options)
        if not hasattr(jitted, "trace"):  # a JAX without ahead-of-time tracing
            return None
        traced = jitted.trace(*leaves)
        out_bytes = _nbytes(jax.tree.leaves(traced.out_info))
        if check is not None:
            check(out_bytes)
        try:
            exported = export.export(jitted)(*leaves)
        except Exception:  # noqa: BLE001 - a program JAX cannot export (a host callback): run as traced
            program = Program(jitted, out[0], out_bytes)
        else:
            _write(folder, path, exported, out[0])
            program = Program(jax.jit(exported.call, compiler_options=options), out[0], out_bytes)
    else:
        exported, out_tree = found
        out_bytes = _nbytes(exported.out_avals)
        if check is not None:
            check(out_bytes)
        program = Program(jax.jit(exported.call, compiler_options=options), out_tree, out_bytes)
    if len(_LOADED) >= 64:
        _LOADED.clear()
    _LOADED[digest] = program
    return program
