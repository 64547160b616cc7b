"""Files written atomically, TOML files read and written, fingerprints of pytrees: the one home
of each.

:func:`atomic_write` is how rotorjax writes a file another process may read while it is
written (a sweep's chunks and sidecar, :mod:`rotorjax.sweep_io`; a stored program,
:mod:`rotorjax._programs`; a reproduction report, :mod:`rotorjax.reproduce`): a reader sees
the old file or the new one, never a partial one.

:func:`feed` describes a pytree (a loop, a call's arguments) to a hash: a sweep's fingerprint
of its loop (:func:`rotorjax.sweep_io.loop_fingerprint`, every value described, unknown objects
by their name) and a stored program's key (:func:`rotorjax._programs.key`, where a value the
description could miss makes the key undefined: :class:`Undescribable`).

:func:`read_toml`, :func:`toml_lines` and the checks of single values read from a file
(:func:`toml_number`, ...) serve rotor files (:mod:`rotorjax.fem`) and system files
(:func:`rotorjax.load_system`). The module imports neither JAX nor numpy: :mod:`rotorjax.models`
reads system files without starting them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import tomllib
import types
from collections.abc import Callable, Mapping

MAX_DEPTH = 64
"""Deepest nesting :func:`feed` describes."""


# --------------------------------------------------------------------------- atomic files


def current_umask() -> int:
    """The process' umask (an int such as ``0o022``), read without changing it where possible."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def atomic_write(path: str, write: Callable, binary: bool = True) -> None:
    """Write the file ``path`` atomically: ``write(fh)`` fills a temporary file beside it (an
    open binary file, or a UTF-8 text file where ``binary`` is false), which is flushed to disk
    and renamed onto ``path`` (``os.replace``).

    The file gets mode ``0o666 & ~umask``; a reader sees the old file or the new one, never a
    partial one; on an exception (raised again) the temporary file is removed.
    """
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8") as fh:
            fd = None  # closed with fh
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if fd is not None:
            os.close(fd)
        if os.path.exists(tmp):
            os.remove(tmp)


# --------------------------------------------------------------------------- TOML files


def check_file(path, what: str) -> None:
    """``IsADirectoryError`` / ``FileNotFoundError`` / ``ValueError`` unless ``path`` names an
    existing regular file (``what``: how the messages name it, e.g. ``"rotor file"``)."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise IsADirectoryError(f"{what} {path} is a directory")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{what} not found: {path}")
    if not os.path.isfile(path):
        raise ValueError(f"{what} {path} is not a regular file")


def read_toml(path, what: str, max_bytes: int, limit_of: str) -> dict:
    """The table of the TOML file ``path``: :func:`check_file`, at most ``max_bytes`` bytes
    (``limit_of``: what the limit is of, for the message), UTF-8 TOML; otherwise one-line errors
    naming ``path``."""
    path = os.fspath(path)
    check_file(path, what)
    size = os.path.getsize(path)
    if size > max_bytes:
        raise ValueError(f"{what} {path} is {size} bytes, more than the {max_bytes} {limit_of} may have")
    with open(path, "rb") as f:
        try:
            return tomllib.load(f)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"{path}: invalid TOML: {err}") from None
        except UnicodeDecodeError as err:
            raise ValueError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
        except RecursionError:
            raise ValueError(f"{path}: invalid TOML: nested too deeply") from None


def toml_number(where: str, value) -> float:
    """``value`` read from a file as a finite float (an integer or a float, not a boolean);
    ValueError naming ``where`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return value


def toml_integer(where: str, value, minimum: int | None = None) -> int:
    """``value`` read from a file as an integer (not a boolean), at least ``minimum`` where
    given; ValueError naming ``where`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{where} must be >= {minimum}, got {value}")
    return value


def toml_string(where: str, value) -> str:
    """``value`` read from a file as a string; ValueError naming ``where`` otherwise."""
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string, got {value!r}")
    return value


def _toml_value(v) -> str:
    """One TOML value: booleans, integers, floats (``repr``: written exactly), strings (JSON's
    quoting is TOML's basic string), lists of these; ValueError for anything else."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ValueError(f"cannot write {v!r} to TOML")


def _tables_of(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(t, Mapping) for t in v)


def toml_lines(d: Mapping, prefix: str = "") -> list[str]:
    """TOML lines of ``d``: its values, then its tables ``[prefix.key]`` and arrays of tables
    ``[[prefix.key]]``, each after a blank line, in ``d``'s order (:func:`_toml_value`)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, Mapping) and not _tables_of(v)]
    for k, v in d.items():
        if isinstance(v, Mapping):
            lines += ["", f"[{prefix}{k}]"] + toml_lines(v, f"{prefix}{k}.")
        elif _tables_of(v):
            for t in v:
                lines += ["", f"[[{prefix}{k}]]"] + toml_lines(t, f"{prefix}{k}.")
    return lines


# --------------------------------------------------------------------------- fingerprints


class Undescribable(Exception):
    """A value :func:`feed` cannot describe completely (with ``admit``)."""


def feed(h, obj, arrays_by_value: bool = True, admit: Callable | None = None, depth: int = 0) -> None:
    """Update the hash ``h`` (``hashlib``'s ``update``) with a deterministic description of ``obj``.

    Arrays (JAX, numpy) by dtype, shape and C-order bytes; with ``arrays_by_value`` false by
    dtype, shape and sharding only (a traced argument; numpy scalars still by value). Numbers,
    strings, bytes and ``None`` by type and ``repr``; dataclasses by class and fields; lists,
    tuples and dicts (keys in ``repr`` order) by their entries; classes and functions by module
    and qualified name; an object holding a ``loop`` in ``__slots__`` (a loop held as
    compile-time constants, ``rotorjax.sweep._Constants``) by its loop, arrays by value.

    ``admit`` (a predicate on classes and functions) makes the description complete or
    impossible: a class, function or dataclass it does not admit, a function with a closure,
    a container subclass, a dict key that is not a string, another object, or nesting deeper
    than :data:`MAX_DEPTH` raise :class:`Undescribable`. Without it such values are described
    by their class's name (their reprs may hold addresses), nesting below :data:`MAX_DEPTH` as
    one marker.
    """
    import jax
    import numpy as np

    strict = admit is not None
    if depth > MAX_DEPTH:
        if strict:
            raise Undescribable("nested too deeply")
        h.update(b"<deep>")
        return
    again = lambda v, by_value=arrays_by_value: feed(h, v, by_value, admit, depth + 1)  # noqa: E731
    if isinstance(obj, (jax.Array, np.ndarray, np.generic)):
        if arrays_by_value or isinstance(obj, np.generic):
            a = np.ascontiguousarray(np.asarray(obj))
            h.update(f"A{a.dtype.str}{a.shape}:".encode())
            h.update(a.tobytes())
        else:
            sharding = getattr(obj, "sharding", None)
            spec = getattr(sharding, "spec", None)
            h.update(f"T{np.dtype(obj.dtype).str}{tuple(obj.shape)}{type(sharding).__name__}{spec};".encode())
    elif obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        h.update(f"S{type(obj).__name__}:{obj!r};".encode())
    elif strict and (isinstance(obj, type) or isinstance(obj, types.FunctionType)):
        if not admit(obj) or getattr(obj, "__closure__", None):
            raise Undescribable(f"{obj!r} is not admitted")
        h.update(f"O{obj.__module__}.{obj.__qualname__};".encode())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        if strict and not admit(cls):
            raise Undescribable(f"{cls!r} is not admitted")
        h.update(f"D{cls.__module__}.{cls.__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            again(getattr(obj, f.name, None))
        h.update(b")")
    elif type(obj) in (list, tuple) or (not strict and isinstance(obj, (list, tuple))):
        h.update(f"L{type(obj).__name__}{len(obj)}[".encode())
        for v in obj:
            again(v)
        h.update(b"]")
    elif type(obj) is dict or (not strict and isinstance(obj, dict)):
        h.update(f"M{len(obj)}{{".encode())
        for k in sorted(obj, key=repr):
            if strict and not isinstance(k, str):
                raise Undescribable("a dict key that is not a string")
            h.update(f"{k!r}:".encode())
            again(obj[k])
        h.update(b"}")
    elif hasattr(obj, "loop") and hasattr(type(obj), "__slots__") and (not strict or admit(type(obj))):
        # a loop held as compile-time constants (rotorjax.sweep._Constants): its arrays by value
        h.update(f"C{type(obj).__module__}.{type(obj).__qualname__}(".encode())
        again(obj.loop, True)
        h.update(b")")
    elif strict:
        raise Undescribable(f"cannot describe {type(obj).__qualname__}")
    else:  # functions, classes, other objects: by their name (reprs may hold addresses)
        name = getattr(obj, "__qualname__", None) or type(obj).__qualname__
        h.update(f"O{getattr(obj, '__module__', '')}.{name};".encode())
