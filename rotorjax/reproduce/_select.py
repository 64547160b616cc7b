"""Which rows a study runs: scenario names and presets matched against the user's patterns."""

from __future__ import annotations

import fnmatch

from .. import scenarios
from ..models import MODELS, get_model

FIG55 = "fig5.5"
"""Name of the Figure 5.5 row (hub onset of instability)."""


def _matches(name: str, patterns) -> bool:
    for pat in patterns:
        if name == pat:
            return True
        if any(ch in pat for ch in "*?[") and fnmatch.fnmatchcase(name, pat):
            return True
        if not any(ch in pat for ch in "*?[") and pat not in _all_names() and pat in name:
            return True
    return False


def _all_names() -> tuple[str, ...]:
    """Every row name in thesis order: Figure 5.5, then the scenarios."""
    return (FIG55,) + scenarios.names()


def _split(values) -> list[str]:
    """``"a,b"``, ``["a", "b,c"]`` or None as a flat list of stripped names."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


def select(presets=None, only=None) -> list[tuple[str, str, str]]:
    """The ``(name, model, preset)`` triples a :func:`rotorjax.reproduce.reproduce` call runs, in thesis order.

    Parameters
    ----------
    presets : preset names (str, comma list or iterable; default every preset of each model).
        A scenario runs under each given preset its model has.
    only : name patterns (str, comma list or iterable; default all): an exact name
        (``fig6.3``), a glob (``fig6.1*``) or a substring (``6.2``).

    Raises ``ValueError`` for a preset no model has, or a selection that is empty.
    """
    wanted = _split(presets)
    known = sorted({p for spec in MODELS.values() for p in spec.presets})
    for p in wanted:
        if p not in known:
            raise ValueError(f"unknown preset {p!r}; known: {', '.join(known)}")
    patterns = _split(only)
    out = []
    for name in _all_names():
        if patterns and not _matches(name, patterns):
            continue
        model = "flexhub" if name == FIG55 else scenarios.get(name).model
        spec = get_model(model)
        for preset in spec.presets:
            if not wanted or preset in wanted:
                out.append((name, model, preset))
    if not out:
        what = f"--only {','.join(patterns)!s}" if patterns else "the study"
        raise ValueError(f"nothing to run: {what} with presets {','.join(wanted) or 'all'} matches no scenario; "
                         f"names: {FIG55}, fig6.1 ... fig6.33")
    return out
