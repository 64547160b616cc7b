"""Named scenarios of the registered models: ``get("fig6.3")``, ``names(model)``.

Each model defines its scenarios in its own module (the thesis' Chapter 6
figures are in :mod:`rotorjax.models.jeffcott`, ``flexhub`` and ``flexshaft``);
this module looks them up over every registered model.
"""

from .models import Scenario, all_scenarios, get_model


def get(name: str) -> Scenario:
    """The scenario called ``name`` (e.g. ``"fig6.3"``); ValueError naming the known ones otherwise."""
    table = all_scenarios()
    if name not in table:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(table)}")
    return table[name]


def names(model: str | None = None) -> tuple[str, ...]:
    """Scenario names, optionally only those of one model (ValueError for an unknown model)."""
    if model is not None:
        return tuple(s.name for s in get_model(model).scenarios)
    return tuple(all_scenarios())


__all__ = ["Scenario", "get", "names"]
