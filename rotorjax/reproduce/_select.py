"""Which rows a study runs: scenario names and presets matched against the user's patterns."""

from __future__ import annotations

import fnmatch

from .. import scenarios
from ..models import MODELS, get_model, model_names


def onset_scenarios() -> dict:
    """``{name: OnsetScenario}`` over every registered model (``ModelSpec.onset_scenarios``),
    in registration order."""
    return {o.name: o for m in model_names() for o in get_model(m).onset_scenarios}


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
    """Every row name in thesis order: the onset scenarios (Figure 5.5), then the scenarios."""
    return tuple(onset_scenarios()) + scenarios.names()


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
    onsets = onset_scenarios()
    out = []
    for name in _all_names():
        if patterns and not _matches(name, patterns):
            continue
        model = onsets[name].model if name in onsets else scenarios.get(name).model
        spec = get_model(model)
        for preset in spec.presets:
            if not wanted or preset in wanted:
                out.append((name, model, preset))
    if not out:
        what = f"--only {','.join(patterns)!s}" if patterns else "the study"
        names = _all_names()
        raise ValueError(f"nothing to run: {what} with presets {','.join(wanted) or 'all'} matches no scenario; "
                         f"names: {names[0]}, {names[1]} ... {names[-1]}")
    return out
