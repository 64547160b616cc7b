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
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx

from ._base import AbstractPlant
from ._params import ParamSpec


class AbstractPlantWrapper(AbstractPlant):
    """A plant that wraps ``plant`` and passes its interface through (module docstring).

    Subclasses declare the field ``plant``, their own parameter fields with their table
    ``OWN_PARAMETERS`` (:class:`~rotorjax.ParamSpec` rows; checked like a plant's) and override
    what they change. ``HIDDEN_PARAMETERS`` names wrapped-plant parameters the wrapper replaces
    (a run-up's profile replaces ``omega``): they are neither listed nor settable.
    """

    plant: eqx.AbstractVar[AbstractPlant]
    OWN_PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = ()
    HIDDEN_PARAMETERS: ClassVar[tuple[str, ...]] = ()

    def __check_init__(self):
        if not isinstance(self.plant, AbstractPlant):
            raise TypeError(f"{type(self).__name__}.plant must be a plant, got {type(self.plant).__name__}")
        self.check_parameters(self.OWN_PARAMETERS)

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

    def levitation_command(self, x):
        return self.plant.levitation_command(x)

    def state_guess(self, y):
        return self.plant.state_guess(y)

    def default_state(self):
        return self.plant.default_state()

    def coil_currents(self, x, u):
        return self.plant.coil_currents(x, u)

    def retainer_pairs(self):
        return self.plant.retainer_pairs()

    def station_force_matrix(self):
        return self.plant.station_force_matrix()

    def spin_sense(self):
        return self.plant.spin_sense()

    def touchdown_penetration(self, x):
        return self.plant.touchdown_penetration(x)

    def period(self):
        return self.plant.period()

    def invariant_frame(self):
        return self.plant.invariant_frame()

    def rotor_angle(self, t):
        return self.plant.rotor_angle(t)

    def imbalance_forcing(self, angle, speed, acceleration):
        return self.plant.imbalance_forcing(angle, speed, acceleration)

    @property
    def constant_speed(self) -> bool:
        return self.plant.constant_speed

    def __getattr__(self, name):
        """Any other attribute (a model's own methods, e.g. the shaft's ``sensor_matrix``) is the
        wrapped plant's."""
        if name.startswith("__") or name == "plant":
            raise AttributeError(name)
        return getattr(self.plant, name)
