"""What generic code needs to know about a model: :class:`ModelSpec` and :class:`Preset`.

A *model* is a plant class with its named parameter sets (*presets*, each one
reading of the thesis or of a user's machine), its controller factories (ADR,
fixed gain), and its scenarios. Each model lives in one module of
:mod:`rotorjax.models` and is registered with :func:`rotorjax.register_model`;
generic code (loop, integrators, metrics, sweeps, tuning, reproduce, CLI) only
calls the methods declared here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..plants._base import AbstractPlant


class _PlantClass:
    """The field :attr:`ModelSpec.plant_cls`: given as the class or as its import path
    ``"package.module:Class"``, read as the class. A path is imported on first read, so a
    model's tables (``rotorjax params``, ``rotorjax scenarios``) are listed without importing
    JAX; the class is then checked as a class given directly is (:func:`_check_plant_class`)."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, spec, owner=None):
        if spec is None:
            raise AttributeError(self.name)  # no default value (dataclass field)
        value = spec.__dict__[self.name]
        if isinstance(value, str):
            module, _, attr = value.partition(":")
            value = getattr(importlib.import_module(module), attr)
            _check_plant_class(spec, value)
            spec.__dict__[self.name] = value
        return value

    def __set__(self, spec, value):  # by the dataclass' __init__ only (ModelSpec is frozen)
        spec.__dict__[self.name] = value


def _check_plant_class(spec, cls) -> None:
    """ValueError unless ``cls`` is an AbstractPlant subclass whose ``PARAMETERS`` and
    ``displacement_labels`` are the spec's ``parameters`` and ``displacement_labels`` (filled in
    from the class where the spec leaves them None)."""
    from ..plants._base import AbstractPlant

    if not (isinstance(cls, type) and issubclass(cls, AbstractPlant)):
        raise ValueError(f"model {spec.name}: plant_cls must be an AbstractPlant subclass, got {cls!r}")
    for name, attr in (("parameters", "PARAMETERS"), ("displacement_labels", "displacement_labels")):
        table = tuple(getattr(cls, attr, ()))
        given = getattr(spec, name)
        if given is None:
            object.__setattr__(spec, name, table)
        elif tuple(given) != table:
            raise ValueError(f"model {spec.name}: {name} differ from {cls.__name__}.{attr}")
    options = {k: tuple(v) for k, v in dict(getattr(cls, "OPTIONS", {})).items()}
    if spec.options is None:
        object.__setattr__(spec, "options", options)
    elif {k: tuple(v) for k, v in spec.options.items()} != options:
        raise ValueError(f"model {spec.name}: options differ from {cls.__name__}.OPTIONS")


@dataclass(frozen=True)
class Preset:
    """A named reading of the thesis: plant parameter overrides and what they mean."""

    name: str
    description: str
    overrides: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ModelSpec:
    """A model: its plant class, presets, controller factories and scenarios.

    Attributes
    ----------
    name : the name the CLI and :func:`rotorjax.get_model` use (``"jeffcott"``).
    plant_cls : the :class:`rotorjax.AbstractPlant` subclass; its ``PARAMETERS``
        table (names, units, defaults, constraints) is the model's parameter table. It may be
        given as its import path ``"package.module:Class"`` (then with ``parameters`` and
        ``displacement_labels``): the class is imported when first used, so listing the model
        (``rotorjax params``, ``rotorjax scenarios``) imports no JAX where the model's module
        and tables import none. Read, it is always the class.
    presets : ``{name: Preset}``; ``default_preset`` one of them.
    CG, CH : ADR output matrices (n_outputs, n_states) of the ADR laws' errors
        ``eyG = CG x``, ``eyH = CH x`` (models whose matrices depend on the plant
        override :meth:`make_adr`).
    adr_nd : number of phi_d terms of the model's ADR.
    description : one line for ``rotorjax params``.
    scenarios : the model's named scenarios (:class:`rotorjax.scenarios.Scenario`),
        e.g. the thesis' figures; names are unique over all registered models.
    onset_scenarios : the model's claims on the onset of instability of its loop without
        added control over speed (:class:`rotorjax.models.OnsetScenario`, e.g. the hub's
        Figure 5.5); ``rotorjax reproduce`` checks every registered model's.
    source_discrepancies : ``(topic, what the source's text and listings say, what rotorjax
        does)`` triples where the source disagrees with itself; ``rotorjax reproduce`` lists
        those of every registered model (a topic once, first model first).
    tune_scenario : the scenario ``rotorjax tune MODEL`` starts from when none is
        given (None: the model's first ADR scenario).
    title_parameters : plant parameters shown in figure titles and reports
        (default: ``omega`` and ``u``).
    parameters : the plant class's ``PARAMETERS`` (:class:`rotorjax.ParamSpec` rows); None
        (default): read from ``plant_cls``. Required with an import path; checked against the
        class when it is imported.
    displacement_labels : the plant class's ``displacement_labels`` (the signals of ``--x0``
        and of the plots); the same rules as ``parameters``.
    options : the plant class's ``OPTIONS`` (``{field: allowed strings}``, the first the
        default; ``rotorjax params`` lists them); None (default): read from ``plant_cls`` (with
        an import path, when the class is imported: :meth:`plant_options`).
    readings : the model's alternative readings of its source (:class:`rotorjax.models._readings.ReadingSet`:
        reading axes, each with the values the source supports and how a value changes a
        scenario), run by ``rotorjax reproduce --readings`` for rows that disagree; None: none.
    """

    name: str
    plant_cls: type | str = _PlantClass()
    presets: dict
    default_preset: str
    CG: np.ndarray
    CH: np.ndarray
    adr_nd: int = 3
    description: str = ""
    scenarios: tuple = ()
    onset_scenarios: tuple = ()
    source_discrepancies: tuple = ()
    tune_scenario: str | None = None
    title_parameters: tuple[str, ...] = ("omega", "u")
    parameters: tuple | None = None
    displacement_labels: tuple | None = None
    options: dict | None = None
    readings: object = None

    def plant_options(self) -> dict:
        """``{field: allowed strings}`` of the plant's static options, the first the default
        (:attr:`rotorjax.AbstractPlant.OPTIONS`); imports the plant class only where the spec
        does not give them."""
        if self.options is None:
            self.plant_cls  # noqa: B018  (importing the class fills in options)
        return {k: tuple(v) for k, v in self.options.items()}

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"model name must be an identifier-like string, got {self.name!r}")
        plant = self.__dict__["plant_cls"]
        if isinstance(plant, str):
            module, _, attr = plant.partition(":")
            if not (module and attr):
                raise ValueError(f"model {self.name}: plant_cls must be an AbstractPlant subclass or an import "
                                 f"path 'package.module:Class', got {plant!r}")
            if self.parameters is None or self.displacement_labels is None:
                raise ValueError(f"model {self.name}: plant_cls given as an import path needs parameters and "
                                 "displacement_labels (the class's PARAMETERS and displacement_labels)")
            object.__setattr__(self, "parameters", tuple(self.parameters))
            object.__setattr__(self, "displacement_labels", tuple(self.displacement_labels))
        else:
            _check_plant_class(self, plant)
        if self.default_preset not in self.presets:
            raise ValueError(f"model {self.name}: default preset {self.default_preset!r} is not one of its presets")
        for s in tuple(self.scenarios) + tuple(self.onset_scenarios):
            if s.model != self.name:
                raise ValueError(f"model {self.name}: scenario {s.name!r} names model {s.model!r}")

    def default_tune_scenario(self) -> str:
        """Name of the scenario ``rotorjax tune`` uses by default (ValueError if the model has none)."""
        if self.tune_scenario is not None:
            return self.tune_scenario
        for s in self.scenarios:
            if s.controller in ("adr", "fixed"):
                return s.name
        raise ValueError(f"model {self.name} has no ADR scenario to tune; give --scenario")

    def parameter_names(self) -> tuple[str, ...]:
        """Names of the plant parameters (:attr:`parameters`), in table order."""
        return tuple(p.name for p in self.parameters)

    def make_plant(self, preset: str | None = None, overrides: dict | None = None) -> AbstractPlant:
        """Plant of this model with a preset and ``{name: value}`` overrides (validated).

        Scalar values are converted to float; array values (modal data of FE
        plants) are passed through unchanged.
        """
        values = self.preset_values(preset, overrides)
        return self.plant_cls(**{k: _scalar_or_array(v) for k, v in values.items()})

    def preset_values(self, preset: str | None = None, overrides: dict | None = None) -> dict:
        """``{name: value}``: the preset's overrides updated with ``overrides`` (ValueError for an
        unknown preset, a name neither in the parameter table nor one of the plant's static
        :attr:`~rotorjax.AbstractPlant.OPTIONS`, a string for a parameter, or an option value
        not among its choices)."""
        values = dict(self.presets[self.check_preset(preset)].overrides)
        for name, value in (overrides or {}).items():
            if name in self.parameter_names():
                if isinstance(value, str):
                    raise ValueError(f"parameter {name} of model {self.name} must be a number, got {value!r}")
            else:
                options = getattr(self.plant_cls, "OPTIONS", {})
                if name not in options:
                    known = ", ".join((*self.parameter_names(), *options))
                    raise ValueError(f"unknown parameter {name!r} for model {self.name}; known: {known}")
                if value not in options[name]:
                    raise ValueError(f"option {name} of model {self.name} must be one of "
                                     f"{', '.join(options[name])}, got {value!r}")
            values[name] = value
        return values

    def check_preset(self, preset: str | None) -> str:
        """``preset`` or the default one; ValueError naming the known presets if unknown."""
        preset = preset or self.default_preset
        if preset not in self.presets:
            raise ValueError(f"unknown preset {preset!r} for model {self.name}; known: {', '.join(self.presets)}")
        return preset

    def adr_outputs(self, preset, plant) -> tuple:
        """``(CG, CH)``: the output matrices of the ADR's laws (Eq. 5.59-5.62), ``(p_G, n)`` and
        ``(p_H, n)`` for the plant's ``n`` states: the model's own :attr:`CG`, :attr:`CH`. Models
        whose outputs depend on the plant or the preset (FE plants) override this method.

        ``CG``, ``CH`` are written for the model's own states; a plant with more states, which
        follow those (the Jeffcott rotor's Maxwell arms under ``internal_damping="hysteretic"``),
        gets zero columns for them: the laws' outputs do not read them."""

        def padded(C):
            C = np.asarray(C, dtype=float)
            extra = int(plant.n_states) - C.shape[1]
            return np.pad(C, ((0, 0), (0, extra))) if extra > 0 else C

        return padded(self.CG), padded(self.CH)

    def make_adr(self, preset, plant, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, nd: int | None = None, *,
                 guard=None):
        """The thesis' ADR for this model on the outputs :meth:`adr_outputs`, with weights ``dG``,
        ``dH`` (as stored on the controller: thesis units times :meth:`adr_scale`), activation
        times (s), ``nd`` phi_d terms (None: :attr:`adr_nd`) and an optional ``guard``
        (:class:`rotorjax.controllers.SigmaModification`, ...). Models whose ADR needs more (an
        observer) override this method."""
        from .._linalg import as_array
        from ..controllers import ADR

        CG, CH = self.adr_outputs(preset, plant)
        return ADR(
            CG=as_array(CG),
            CH=as_array(CH),
            dG=as_array(dG, dtype=float),
            dH=as_array(dH, dtype=float),
            nd=self.adr_nd if nd is None else nd,
            t_on_G=float(t_on_G),
            t_on_H=float(t_on_H),
            guard=guard,
        )

    def make_fixed_gain(self, preset, design_plant: AbstractPlant):
        """Fixed-gain baseline designed on ``design_plant`` by mirroring its unstable poles
        (:meth:`fixed_gain_design` on its linearisation)."""
        import jax.numpy as jnp

        from ..controllers import StateFeedback

        A, B = design_plant.linearise()
        return StateFeedback(K=jnp.asarray(self.fixed_gain_design(np.asarray(A), np.asarray(B))))

    def fixed_gain_design(self, A, B) -> np.ndarray:
        """``K`` (m, n) of the fixed-gain baseline from the design model's ``A`` (n, n), ``B``
        (n, m): :func:`rotorjax.controllers.mirror_design` (the listings' ``place``)."""
        from ..controllers import mirror_design

        return mirror_design(A, B)

    def make_controller(
        self, kind: str, preset, plant, *, dG=0.0, dH=0.0, t_on_G=0.0, t_on_H=0.0, design_plant=None, observer=None
    ):
        """Controller of kind ``"none"``, ``"adr"`` or ``"fixed"`` (fixed gain designed on
        ``design_plant``, default ``plant``, plus ADR with the given weights). ``observer``: the
        name of an observer variant for models whose ADR uses one (flexhub; None: the preset's)."""
        from ..controllers import NoControl, Parallel

        if observer is not None and not self.has_observer:
            raise ValueError(f"observer: the {self.name} model's ADR has no observer")
        if kind == "none":
            return NoControl()
        extra = {} if observer is None else {"observer": observer}
        adr = self.make_adr(preset, plant, dG, dH, t_on_G, t_on_H, **extra)
        if kind == "adr":
            return adr
        if kind == "fixed":
            fixed = self.make_fixed_gain(preset, plant if design_plant is None else design_plant)
            return Parallel((fixed, adr))
        raise ValueError(f"unknown controller {kind!r}; known: none, adr, fixed")

    @property
    def observer_names(self) -> tuple[str, ...]:
        """Names of the observer variants :meth:`make_adr` accepts (``()``: the model's ADR has no observer)."""
        return ()

    @property
    def has_observer(self) -> bool:
        """Whether :meth:`make_adr` takes an ``observer`` variant (an observer-based ADR)."""
        return bool(self.observer_names)

    def adr_scale(self, name: str) -> float:
        """Factor from the thesis/CLI units of ADR setting ``name`` (``dG``, ``dH``) to the
        value stored on the controller (what :func:`rotorjax.set_params` sets). 1 by default."""
        return 1.0

    def spr_outputs(self, preset, plant) -> dict:
        """The output matrices whose ASPR conditions ``rotorjax spr`` checks: ``{name: C}``."""
        return {"CG": np.asarray(self.CG), "CH": np.asarray(self.CH)}

    def default_x0(self, plant):
        """Default plant initial state (n_states,), SI units: ``plant.default_state()``."""
        import jax.numpy as jnp

        return jnp.asarray(plant.default_state(), dtype=float)


def _scalar_or_array(v):
    if isinstance(v, str):  # a static option (AbstractPlant.OPTIONS)
        return v
    if np.ndim(v) == 0 and not hasattr(v, "aval"):
        return float(v)
    return v


