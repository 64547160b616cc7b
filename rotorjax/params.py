"""Named parameters of a closed loop: ``omega``, ``ci``, ``u``, ``dG``, ``dH``, ``observer_poles``, ...

A name refers to a field of the plant (its ``PARAMETERS`` table: units,
defaults, constraints) or to one of the controller's
:meth:`~rotorjax.AbstractController.named_parameters` (ADR: ``dG``, ``dH``,
``t_on_G``, ``t_on_H``; observer-based ADR also ``observer_poles``). These
functions are the one place that maps names to pytree locations; the CLI,
:func:`rotorjax.sweep` and :mod:`rotorjax.tuning` use them. Concrete values are
validated by the same checks as the constructors (the plant's parameter table,
the controller's ``__check_init__``); traced values (inside ``jit``/``vmap``/
``grad``) are not, since the concrete loop they replace was.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
from jax.core import Tracer

from .loop import ClosedLoop


def _plant_names(loop: ClosedLoop) -> tuple[str, ...]:
    return tuple(p.name for p in loop.plant.PARAMETERS)


def parameter_names(loop: ClosedLoop) -> tuple[str, ...]:
    """All names settable on this loop: the plant's ``PARAMETERS``, then the controller's."""
    plant = _plant_names(loop)
    return plant + tuple(n for n in loop.controller.named_parameters() if n not in plant)


def _where(loop: ClosedLoop, name: str):
    if name in _plant_names(loop):
        where = loop.plant.parameter_where(name)
        return lambda l: where(l.plant)
    table = loop.controller.named_parameters()
    if name in table:
        getter = table[name]
        return lambda l: getter(l.controller)
    known = ", ".join(parameter_names(loop))
    raise ValueError(f"unknown parameter {name!r} for this {type(loop.plant).__name__} loop; known: {known}")


def get_param(loop: ClosedLoop, name: str):
    """Current value of parameter ``name`` (a 0-d array, or the stored array for vector parameters)."""
    return _where(loop, name)(loop)


def set_params(loop: ClosedLoop, values: dict, validate: bool = True) -> ClosedLoop:
    """A copy of ``loop`` with the named parameters replaced (values may be tracers).

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop`.
    values : ``{name: value}``; a value must have the shape of the one it replaces
        (scalars for plant parameters; ``observer_poles`` an (r,) array).
    validate : re-run the constructors' checks when every new value is concrete
        (default True): ``ValueError`` names the bad parameter (e.g. a negative mass,
        NaN). Traced values are never checked.
    """
    concrete = True
    for name, value in values.items():
        where = _where(loop, name)
        old = where(loop)
        new = jnp.asarray(value, dtype=float)
        if jnp.shape(new) != jnp.shape(old) and not (jnp.ndim(old) == 0 and jnp.size(new) == 1):
            raise ValueError(f"parameter {name} must have shape {jnp.shape(old)}, got {jnp.shape(new)}")
        new = new.reshape(jnp.shape(old))
        concrete = concrete and not isinstance(value, Tracer)
        loop = eqx.tree_at(where, loop, new)
    if validate and concrete and values:
        validated(loop)
    return loop


def validated(loop: ClosedLoop) -> ClosedLoop:
    """Re-run every ``__check_init__`` of the loop's modules (raises ``ValueError`` on bad values).

    Returns the loop rebuilt from its fields (equal to ``loop``)."""
    return _rebuild(loop)


def _rebuild(module):
    if not isinstance(module, eqx.Module):
        if isinstance(module, tuple):
            return tuple(_rebuild(m) for m in module)
        return module
    fields = {f.name: _rebuild(getattr(module, f.name)) for f in dataclasses.fields(module) if f.init}
    return type(module)(**fields)
