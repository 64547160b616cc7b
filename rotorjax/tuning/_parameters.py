"""What :func:`rotorjax.tuning.tune` can tune: parameter names, get/set (observer poles included)
and the log parametrisation the optimiser works in."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..params import get_param, parameter_names, set_params

OBSERVER_POLES = "observer_poles"
"""Name of the observer-pole vector parameter (negative poles, 1/s) of observer-based controllers."""


def tunable_names(loop) -> tuple[str, ...]:
    """Names :func:`get_tunable`/:func:`set_tunable` know: :func:`rotorjax.parameter_names`
    (the plant's parameter table and the controller's named parameters, ``observer_poles``
    included for observer-based ADR)."""
    return parameter_names(loop)


def _check_name(loop, name, what="tune"):
    known = tunable_names(loop)
    if name not in known:
        raise ValueError(f"{what}: unknown parameter {name!r}; known: {', '.join(known)}")


def get_tunable(loop, name: str):
    """Value of ``name`` as stored on the loop (observer poles: the (r,) array, 1/s)."""
    _check_name(loop, name, "get_tunable")
    return get_param(loop, name)


def set_tunable(loop, values: dict):
    """:func:`rotorjax.set_params` (``observer_poles``: an (r,) array of negative poles, 1/s)."""
    return set_params(loop, values)


# ---- log parametrisation ---------------------------------------------------------------------------
def _values(theta, layout):
    """Log-parameters ``theta`` -> {name: value}; ``layout``: {name: (start, size)}."""
    out = {}
    for name, (start, size) in layout.items():
        t = theta[start:start + size]
        out[name] = -jnp.exp(t) if name == OBSERVER_POLES else jnp.exp(t[0])
    return out


def _log_layout(values: dict):
    """``({name: value}) -> (layout ((name, start, size), ...), theta)``: log-parameters of positive
    values and of observer poles' magnitudes, concatenated in the dict's order."""
    layout, theta, pos = [], [], 0
    for n, value in values.items():
        v = np.atleast_1d(np.abs(np.asarray(value, dtype=float)))
        layout.append((n, pos, v.size))
        theta.extend(np.log(v).tolist())
        pos += v.size
    return tuple(layout), jnp.asarray(theta)
