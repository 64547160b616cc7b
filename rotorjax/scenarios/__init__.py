"""Named Chapter 6 scenarios: ``get("fig6.3")``, ``names(model)``."""

from ._base import Scenario
from .flexhub import SCENARIOS as _FLEXHUB
from .flexshaft import SCENARIOS as _FLEXSHAFT
from .jeffcott import SCENARIOS as _JEFFCOTT

_ALL = {s.name: s for s in _JEFFCOTT}
_ALL.update({s.name: s for s in _FLEXHUB})
_ALL.update({s.name: s for s in _FLEXSHAFT})


def get(name: str) -> Scenario:
    """The scenario called ``name`` (e.g. ``"fig6.3"``); ValueError naming the known ones otherwise."""
    if name not in _ALL:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(_ALL)}")
    return _ALL[name]


def names(model: str | None = None) -> tuple[str, ...]:
    """Scenario names, optionally only those of one model."""
    return tuple(n for n, s in _ALL.items() if model is None or s.model == model)


__all__ = ["Scenario", "get", "names"]
