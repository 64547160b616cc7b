"""Input validation shared by all modules.

Checks run on concrete values only (at construction, before any tracing); a
value that is a JAX tracer (inside ``jit``/``vmap``/``grad``) is not checked
here, since it was checked when the concrete pytree was built.
"""

from __future__ import annotations

import numpy as np
from jax.core import Tracer


def _concrete(value):
    if isinstance(value, Tracer):
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"expected a number, got {value!r}") from None


def check_finite(name: str, value) -> None:
    """Raise ``ValueError`` if ``value`` (scalar or array) has NaN or inf."""
    arr = _concrete(value)
    if arr is not None and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {_show(arr)}")


def check_positive(name: str, value, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` unless every entry of ``value`` is finite and > 0 (>= 0)."""
    arr = _concrete(value)
    if arr is None:
        return
    check_finite(name, arr)
    bad = np.any(arr < 0) if allow_zero else np.any(arr <= 0)
    if bad:
        rel = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {rel}, got {_show(arr)}")


def check_at_most(name: str, value, maximum: float, unit: str = "") -> None:
    """Raise ``ValueError`` if any entry of ``value`` exceeds ``maximum`` (its physical range)."""
    arr = _concrete(value)
    if arr is not None and np.any(arr > maximum):
        unit = f" {unit}" if unit and unit != "-" else ""
        raise ValueError(f"{name} must be <= {maximum:g}{unit} (physical range), got {_show(arr)}")


def _show(arr: np.ndarray) -> str:
    if arr.ndim == 0:
        return repr(float(arr))
    return np.array2string(arr, threshold=6, precision=4)
