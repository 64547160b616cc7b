"""The model registry: :func:`register_model`, :func:`get_model`, :func:`model_names`.

Built-in models (``jeffcott``, ``flexhub``, ``flexshaft``) are registered when
:mod:`rotorjax.models` is imported. Other packages add models in two ways:

- in Python, ``rotorjax.register_model(spec)`` with a :class:`rotorjax.ModelSpec`;
- as a plugin, an entry point in the group ``rotorjax.models`` (the Python
  packaging convention), e.g. in the plugin's ``pyproject.toml``::

      [project.entry-points."rotorjax.models"]
      tworotor = "mypackage.rotor:SPEC"

  whose object is a :class:`rotorjax.ModelSpec` or a callable returning one.
  Entry points are loaded the first time a model is looked up by name, so every
  CLI command sees them.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from ._spec import ModelSpec

ENTRY_POINT_GROUP = "rotorjax.models"
"""Entry-point group scanned for plugin models."""

_MODELS: dict[str, ModelSpec] = {}
_SCENARIO_OWNER: dict[str, str] = {}
_plugins_loaded = False


def register_model(spec: ModelSpec, *, replace: bool = False) -> ModelSpec:
    """Register ``spec`` under ``spec.name`` (and its scenarios under their names).

    Parameters
    ----------
    spec : the :class:`ModelSpec`.
    replace : allow replacing a model registered under the same name (its
        scenarios are replaced with it).

    Returns ``spec``. Raises ``ValueError`` for a duplicate model name or a
    scenario name already owned by another model.
    """
    if not isinstance(spec, ModelSpec):
        raise ValueError(f"register_model expects a ModelSpec, got {type(spec).__name__}")
    if spec.name in _MODELS and not replace:
        raise ValueError(f"a model named {spec.name!r} is already registered (pass replace=True to replace it)")
    names = [s.name for s in spec.scenarios]
    if len(set(names)) != len(names):
        raise ValueError(f"model {spec.name}: duplicate scenario names")
    for n in names:
        owner = _SCENARIO_OWNER.get(n)
        if owner is not None and owner != spec.name:
            raise ValueError(f"model {spec.name}: scenario {n!r} is already defined by model {owner!r}")
    if spec.name in _MODELS:
        for s in _MODELS[spec.name].scenarios:
            _SCENARIO_OWNER.pop(s.name, None)
    _MODELS[spec.name] = spec
    for n in names:
        _SCENARIO_OWNER[n] = spec.name
    return spec


def unregister_model(name: str) -> None:
    """Remove the model ``name`` and its scenarios from the registry (ValueError if unknown)."""
    if name not in _MODELS:
        raise ValueError(f"unknown model {name!r}; known: {', '.join(_MODELS)}")
    spec = _MODELS.pop(name)
    for s in spec.scenarios:
        _SCENARIO_OWNER.pop(s.name, None)


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        obj = ep.load()
        spec = obj() if callable(obj) and not isinstance(obj, ModelSpec) else obj
        if not isinstance(spec, ModelSpec):
            raise ValueError(f"entry point {ep.name!r} ({ep.value}) of group {ENTRY_POINT_GROUP} "
                             f"gives {type(spec).__name__}, not a rotorjax.ModelSpec")
        if spec.name not in _MODELS:
            register_model(spec)


def model_names() -> tuple[str, ...]:
    """Names of all registered models (built-ins first, then plugins), in registration order."""
    _load_plugins()
    return tuple(_MODELS)


def get_model(name: str) -> ModelSpec:
    """The registered model called ``name`` (ValueError naming the closest registered name, by
    :func:`difflib.get_close_matches`, and the known ones otherwise)."""
    if name not in _MODELS:
        _load_plugins()
    if name not in _MODELS:
        import difflib

        close = difflib.get_close_matches(str(name), list(_MODELS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown model {name!r}{hint} (known: {', '.join(_MODELS)})")
    return _MODELS[name]


def all_scenarios() -> dict:
    """``{scenario name: Scenario}`` over every registered model, in registration order."""
    _load_plugins()
    return {s.name: s for spec in _MODELS.values() for s in spec.scenarios}
