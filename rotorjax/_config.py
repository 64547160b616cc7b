"""Numerical configuration: float64 is switched on when rotorjax is imported.

Displacements are micrometres and adaptation weights reach 1e9, so single
precision (error floor near 6e-6, see SOLVER_NOTES) is not good enough.
Importing :mod:`rotorjax` switches on ``jax_enable_x64``; set the environment variable
``ROTORJAX_NO_X64=1`` to leave JAX's default alone (not recommended).

:func:`use_compilation_cache` (called by the command line) turns on JAX's persistent
compilation cache in ``$ROTORJAX_CACHE_DIR`` (default ``~/.cache/rotorjax/jax``), so a
repeated command reuses the compiled programs of the last one; ``ROTORJAX_NO_CACHE=1``
turns it off. :func:`checks_without_callbacks` (also called by the command line) makes those
programs cacheable where equinox's checks would have put a host callback in them.

This module does not import JAX (``rotorjax --help`` and ``rotorjax params`` run without it):
where JAX is not imported yet, an option is set through the environment variable JAX reads
when it is imported (``JAX_ENABLE_X64``, ``JAX_COMPILATION_CACHE_DIR``, ...), so it holds for
every later import of JAX in this process and in the processes it starts; where JAX is
already imported, through ``jax.config.update``.
"""

import os
import sys


def _set_jax_option(name: str, value) -> None:
    """Set JAX's configuration option ``name`` (``"jax_enable_x64"``, ...) without importing JAX."""
    jax = sys.modules.get("jax")
    if jax is not None and hasattr(jax, "config"):
        jax.config.update(name, value)
    else:
        os.environ[name.upper()] = str(value)


def enable_x64() -> None:
    """Switch on float64 in JAX (unless ``ROTORJAX_NO_X64=1``); run when rotorjax is imported."""
    if os.environ.get("ROTORJAX_NO_X64", "") != "1":
        _set_jax_option("jax_enable_x64", True)


def cache_dir() -> str | None:
    """The persistent compilation cache folder, or None when ``ROTORJAX_NO_CACHE=1``."""
    if os.environ.get("ROTORJAX_NO_CACHE", "") == "1":
        return None
    default = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                           "rotorjax", "jax")
    return os.environ.get("ROTORJAX_CACHE_DIR") or default


def use_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache in :func:`cache_dir` (programs that took at least
    0.5 s to compile); returns the folder, or None where it is off or cannot be created."""
    path = cache_dir()
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    _set_jax_option("jax_compilation_cache_dir", path)
    _set_jax_option("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path


def checks_without_callbacks() -> None:
    """Equinox's runtime checks (``eqx.error_if``) return NaN where they fail instead of raising
    through a host callback (``EQX_ON_ERROR=nan``), unless ``EQX_ON_ERROR`` is set already; only
    before equinox is imported (the command line calls it first).

    Why: diffrax checks its save times with such a callback, and JAX neither caches a program
    holding a host callback on disk nor exports it, so every adaptive ``simulate`` was compiled
    anew in each process (about 5 s for the Jeffcott loop). rotorjax forms the save times itself
    (``linspace(0, t_end)``), so those checks cannot fail; a check that did fail elsewhere gives
    NaN, which a run reports as ``nonfinite`` (undetermined), never as a verdict.
    """
    if "equinox" not in sys.modules:
        os.environ.setdefault("EQX_ON_ERROR", "nan")


enable_x64()
