"""Named parameters of a closed loop: ``omega``, ``ci``, ``u``, ``dG``, ``dH``, ...

A name refers to a field of the plant (its ``PARAMETERS``) or of the loop's ADR
controller (``dG``, ``dH``, ``t_on_G``, ``t_on_H``). These functions are the one
place that maps names to pytree locations; the CLI and :func:`rotorjax.sweep`
use them.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .controllers._base import Parallel
from .controllers.adr import ADR
from .loop import ClosedLoop

ADR_PARAMETERS = ("dG", "dH", "t_on_G", "t_on_H")


def _adr_getter(loop: ClosedLoop):
    c = loop.controller
    if isinstance(c, ADR):
        return lambda l: l.controller
    if isinstance(getattr(c, "adr", None), ADR):  # a wrapper such as ObservedADR
        return lambda l: l.controller.adr
    if isinstance(c, Parallel):
        for i, member in enumerate(c.members):
            if isinstance(member, ADR):
                return lambda l, i=i: l.controller.members[i]
            if isinstance(getattr(member, "adr", None), ADR):
                return lambda l, i=i: l.controller.members[i].adr
    return None


def parameter_names(loop: ClosedLoop) -> tuple[str, ...]:
    """All names settable on this loop."""
    names = tuple(p.name for p in type(loop.plant).PARAMETERS)
    if _adr_getter(loop) is not None:
        names += ADR_PARAMETERS
    return names


def _where(loop: ClosedLoop, name: str):
    plant_names = {p.name for p in type(loop.plant).PARAMETERS}
    if name in plant_names:
        return lambda l: getattr(l.plant, name)
    adr = _adr_getter(loop)
    if name in ADR_PARAMETERS and adr is not None:
        return lambda l: getattr(adr(l), name)
    known = ", ".join(parameter_names(loop))
    raise ValueError(f"unknown parameter {name!r} for this {type(loop.plant).__name__} loop; known: {known}")


def get_param(loop: ClosedLoop, name: str):
    """Current value of parameter ``name``."""
    return _where(loop, name)(loop)


def set_params(loop: ClosedLoop, values: dict) -> ClosedLoop:
    """A copy of ``loop`` with the named parameters replaced (values may be tracers).

    Replacement goes through the modules' constructors' checks only for concrete
    values; use :func:`validated` to re-run them explicitly.
    """
    for name, value in values.items():
        where = _where(loop, name)
        loop = eqx.tree_at(where, loop, jnp.asarray(value, dtype=float))
    return loop


def validated(loop: ClosedLoop) -> ClosedLoop:
    """Re-run every ``__check_init__`` of the loop (raises ``ValueError`` on bad values)."""
    def rebuild(module):
        fields = {f: getattr(module, f) for f in module.__dataclass_fields__ if f in _init_fields(module)}
        return type(module)(**fields)

    plant = rebuild(loop.plant)
    controller = loop.controller
    adr = _adr_getter(loop)
    if adr is not None:
        rebuild(adr(loop))
    return ClosedLoop(plant, controller)


def _init_fields(module):
    import dataclasses

    return {f.name for f in dataclasses.fields(module) if f.init}
