"""Plants built around another plant: the base of the options every plant gains at once.

A retainer (back-up) bearing or a speed run-up is not a property of one rotor model: it
adds a force, or makes a coefficient a function of time, on whatever plant it is given.
:class:`AbstractPlantWrapper` is that plant: it holds the wrapped ``plant`` and passes every
part of the :class:`~rotorjax.AbstractPlant` interface through to it, so a subclass states
only what it changes (usually :meth:`free_dynamics` and :meth:`forcing`).

It keeps the wrapped plant's state (``n_states``, the displacement signals, the kinematic
pairs): controllers, observers and their output matrices built for the wrapped plant apply
unchanged. Its parameters are the wrapped plant's (set and swept by the same names, through
:meth:`~rotorjax.AbstractPlant.parameter_where`) and the wrapper's own ``OWN_PARAMETERS``.

A wrapper has a capability (:mod:`rotorjax.plants._capabilities`) exactly when the plant it
wraps has it: building one makes an instance of a subclass of the wrapper's class that also
derives from the wrapped plant's capabilities, each through the forwarding class of
:data:`FORWARDS` (or the wrapper's own, ``CAPABILITY_CLASSES``). The subclass is made once per
(wrapper, capability set) and keeps the wrapper's name. Nothing else is forwarded: a model's
own methods (the shaft's ``sensor_matrix``) are the wrapped plant's, ``wrapper.plant``.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import equinox as eqx

from ._base import AbstractPlant
from ._capabilities import (CAPABILITIES, HasCoils, HasImbalance, HasLevitationCommand, HasLevitationLoop,
                            HasNegativeStiffness,
                            HasRetainerStations, HasSpeedProfile, HasStateGuess, HasTouchdownBearing)
from ._params import ParamSpec


# ---- forwarding, one class per capability ---------------------------------------------------
class _ForwardImbalance(HasImbalance):
    def imbalance_forcing(self, angle, speed, acceleration):
        return self.plant.imbalance_forcing(angle, speed, acceleration)


class _ForwardRetainerStations(HasRetainerStations):
    def retainer_pairs(self):
        return self.plant.retainer_pairs()

    def station_force_matrix(self):
        return self.plant.station_force_matrix()

    def spin_sense(self):
        return self.plant.spin_sense()


class _ForwardCoils(HasCoils):
    def coil_currents(self, x, u):
        return self.plant.coil_currents(x, u)


class _ForwardLevitationCommand(HasLevitationCommand):
    def levitation_command(self, x):
        return self.plant.levitation_command(x)


class _ForwardStateGuess(HasStateGuess):
    def state_guess(self, y):
        return self.plant.state_guess(y)


class _ForwardLevitationLoop(HasLevitationLoop):
    def levitation_loop(self, t=0.0):
        return self.plant.levitation_loop(t)


class _ForwardNegativeStiffness(HasNegativeStiffness):
    def negative_stiffness_current(self):
        return self.plant.negative_stiffness_current()


class _ForwardSpeedProfile(HasSpeedProfile):
    @property
    def profile(self):
        return self.plant.profile


class _ForwardTouchdownBearing(HasTouchdownBearing):
    @property
    def retainer_clearance(self):
        return self.plant.retainer_clearance

    def contact(self, x):
        return self.plant.contact(x)

    def touchdown_penetration(self, x):
        return self.plant.touchdown_penetration(x)


FORWARDS = {HasImbalance: _ForwardImbalance, HasRetainerStations: _ForwardRetainerStations,
            HasCoils: _ForwardCoils, HasLevitationCommand: _ForwardLevitationCommand,
            HasStateGuess: _ForwardStateGuess, HasLevitationLoop: _ForwardLevitationLoop,
            HasNegativeStiffness: _ForwardNegativeStiffness,
            HasSpeedProfile: _ForwardSpeedProfile,
            HasTouchdownBearing: _ForwardTouchdownBearing}
"""Per capability, the class that passes its methods through to the wrapped ``plant``."""

_SUBCLASSES: dict = {}


class _WrapperMeta(type(eqx.Module)):
    """Builds a wrapper as an instance of its class made for the wrapped plant's capabilities."""

    def __call__(cls, *args, **kwargs):
        plant = kwargs["plant"] if "plant" in kwargs else (args[0] if args else None)
        made = _with_capabilities(cls.__dict__.get("_WRAPPER_CLASS", cls), plant)
        return super(_WrapperMeta, made).__call__(*args, **kwargs)


def _with_capabilities(cls, plant):
    """``cls`` (a wrapper class) derived also from the capabilities of ``plant`` that ``cls`` does
    not have by itself, through their forwarding classes; ``cls`` itself where there are none."""
    own = {**FORWARDS, **cls.CAPABILITY_CLASSES}
    missing = tuple(c for c in CAPABILITIES if isinstance(plant, c) and not issubclass(cls, c))
    if not missing:
        return cls
    key = (cls, missing)
    made = _SUBCLASSES.get(key)
    if made is None:
        namespace = {"_WRAPPER_CLASS": cls, "__module__": cls.__module__, "__qualname__": cls.__qualname__,
                     "__doc__": cls.__doc__}
        made = _WrapperMeta(cls.__name__, (cls, *(own[c] for c in missing)), namespace)
        _SUBCLASSES[key] = made
    return made


def _rebuild(cls, fields):
    return cls(**fields)


class AbstractPlantWrapper(AbstractPlant, metaclass=_WrapperMeta):
    """A plant that wraps ``plant`` and passes its interface through (module docstring).

    Subclasses declare the field ``plant`` (first: the class made for its capabilities is
    chosen from the first argument or ``plant=``), their own parameter fields with their table
    ``OWN_PARAMETERS`` (:class:`~rotorjax.ParamSpec` rows; checked like a plant's) and override
    what they change. ``HIDDEN_PARAMETERS`` names wrapped-plant parameters the wrapper replaces
    (a run-up's profile replaces ``omega``): they are neither listed nor settable.
    """

    plant: eqx.AbstractVar[AbstractPlant]
    OWN_PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = ()
    HIDDEN_PARAMETERS: ClassVar[tuple[str, ...]] = ()
    CAPABILITY_CLASSES: ClassVar[dict] = {}
    """``{capability: class}``: the wrapper's own class for a capability it changes (used instead
    of the plain forwarding of :data:`FORWARDS` where the wrapped plant has it)."""

    def __check_init__(self):
        if not isinstance(self.plant, AbstractPlant):
            raise TypeError(f"{type(self).__name__}.plant must be a plant, got {type(self.plant).__name__}")
        self.check_parameters(self.OWN_PARAMETERS)

    def __reduce__(self):
        """Pickled as the call that builds it again (its class is made per capability set)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return _rebuild, (type(self).__dict__.get("_WRAPPER_CLASS", type(self)), fields)

    # ---- parameters ------------------------------------------------------------
    @property
    def PARAMETERS(self) -> tuple[ParamSpec, ...]:  # noqa: N802 (the plants' table name)
        """The wrapped plant's parameters (less ``HIDDEN_PARAMETERS``), then ``OWN_PARAMETERS``."""
        inner = tuple(p for p in self.plant.PARAMETERS if p.name not in self.HIDDEN_PARAMETERS)
        return inner + tuple(self.OWN_PARAMETERS)

    def parameter_where(self, name: str):
        """Own parameters are fields of the wrapper; the others are the wrapped plant's."""
        if any(p.name == name for p in self.OWN_PARAMETERS):
            return lambda p: getattr(p, name)
        if name in self.HIDDEN_PARAMETERS:
            raise ValueError(f"parameter {name!r} is set by the {type(self).__name__} wrapper, not by itself")
        inner = self.plant.parameter_where(name)
        return lambda p: inner(p.plant)

    @property
    def PARAMETER_LABEL(self) -> str:  # noqa: N802
        """The wrapped plant's label (error messages name the model the user chose)."""
        return self.plant.PARAMETER_LABEL

    @property
    def OPTIONS(self) -> dict:  # noqa: N802
        """The wrapped plant's static options."""
        return self.plant.OPTIONS

    # ---- passed through ----------------------------------------------------------
    @property
    def omega(self):
        """The wrapped plant's rotor speed, rad/s."""
        return self.plant.omega

    @property
    def clearance(self):
        """The wrapped plant's air gap, m."""
        return self.plant.clearance

    @property
    def n_states(self) -> int:
        return self.plant.n_states

    @property
    def n_inputs(self) -> int:
        return self.plant.n_inputs

    @property
    def displacement_labels(self) -> tuple[str, ...]:
        return self.plant.displacement_labels

    @property
    def plot_labels(self):
        return self.plant.plot_labels

    @property
    def is_linear(self) -> bool:
        """False: a wrapper adds a nonlinear or time-varying term (override where it does not)."""
        return False

    @property
    def synchronous_frequency(self):
        return self.plant.synchronous_frequency

    @property
    def bias_current(self):
        return self.plant.bias_current

    def free_dynamics(self, t, x, u):
        return self.plant.free_dynamics(t, x, u)

    def forcing(self, t):
        return self.plant.forcing(t)

    def displacements(self, x):
        return self.plant.displacements(x)

    def control_current(self, u):
        return self.plant.control_current(u)

    def displacement_matrix(self):
        return self.plant.displacement_matrix()

    def state_from_displacements(self, d):
        return self.plant.state_from_displacements(d)

    def kinematic_pairs(self):
        return self.plant.kinematic_pairs()

    def default_state(self):
        return self.plant.default_state()

    def period(self):
        return self.plant.period()

    def invariant_frame(self):
        return self.plant.invariant_frame()

    def exact_eigenvalues(self):
        return self.plant.exact_eigenvalues()

    def rotor_angle(self, t):
        return self.plant.rotor_angle(t)
