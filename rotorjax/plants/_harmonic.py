"""A rotating force at a multiple of the rotor angle, on any plant (:class:`HarmonicForce`).

The thesis' disturbance is the static imbalance: a force at the rotor speed. Real machines
also see forces at other multiples ("orders") of the speed, for example a twice-per-revolution
force of a shaft with a transverse crack, an out-of-round journal or a sensor target with
runout. :class:`HarmonicForce` adds one such force to the plant it wraps, at one of its
displacement stations (a pair of displacement signals ``(x, y)``, by default the first retainer
station, i.e. at a bearing):

    f(t) = F (cos(n theta(t) + phi), sin(n theta(t) + phi)),   dx/dt += G f

with ``theta`` the rotor angle (:meth:`rotorjax.AbstractPlant.rotor_angle`: ``Omega t`` at
constant speed), ``n`` the order (static; 2 for a twice-per-revolution force, 0.5 for a
half-speed one), ``F`` (N) the amplitude ``disturbance_force``, ``phi`` (rad) the phase
``disturbance_phase`` and ``G`` the plant's :meth:`~rotorjax.HasRetainerStations.station_force_matrix`.

ADR rejects what its disturbance basis phi_d holds: the default phi_d (Eq. 5.19, ``nd = 3``)
holds the synchronous terms only, so a 2x force passes through it; ``ADR(nd=5,
harmonics=(1, 2))`` adds the 2x pair (examples/harmonic_disturbance.py measures the
difference). The wrapped plant is no longer a single-frequency forced linear system, so the
sampled-data mode (whose forcing term is exact for one frequency) refuses it.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._base import AbstractPlant
from ._capabilities import HasImbalance, HasRetainerStations
from ._params import ParamSpec
from ._wrapper import AbstractPlantWrapper

PARAMETERS = (
    ParamSpec("disturbance_force", "N", 0.0, "amplitude of the rotating force at order x the rotor angle",
              "nonnegative"),
    ParamSpec("disturbance_phase", "rad", 0.0, "phase of that force at t = 0"),
)
"""The own parameters of :class:`HarmonicForce` (settable and sweepable by name)."""


class _HarmonicImbalance(HasImbalance):
    """A harmonic force's imbalance model, where its wrapped plant has one (:class:`HarmonicForce`)."""

    def imbalance_forcing(self, angle, speed, acceleration):
        """The plant's imbalance at ``angle`` (rad) plus the rotating force at ``order x angle``, so
        that the force follows the true angle in a run-up (:class:`rotorjax.RunUp`)."""
        return self.plant.imbalance_forcing(angle, speed, acceleration) + self._force(angle)


class HarmonicForce(AbstractPlantWrapper):
    """``plant`` with a rotating force of ``order`` x the rotor angle at one station (module docstring).

    Parameters
    ----------
    plant : the plant to add the force to (any plant with stations,
        :class:`rotorjax.HasRetainerStations`).
    disturbance_force : amplitude F, N (>= 0).
    disturbance_phase : phase phi, rad.
    order : n, the force's frequency over the rotor speed (> 0; static). Default 2.
    station : ``(i_x, i_y)`` indices into the plant's displacement signals where the force acts
        (static); default None, the plant's first retainer station
        (:meth:`~rotorjax.HasRetainerStations.retainer_pairs`).

    Where the wrapped plant has an imbalance model (:class:`rotorjax.HasImbalance`), so does the
    wrapper: the plant's plus the rotating force at ``order x angle``.
    """

    plant: AbstractPlant
    disturbance_force: float = 0.0
    disturbance_phase: float = 0.0
    order: float = eqx.field(static=True, default=2.0)
    station: tuple[int, int] | None = eqx.field(static=True, default=None)

    OWN_PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = PARAMETERS
    CAPABILITY_CLASSES: ClassVar[dict] = {HasImbalance: _HarmonicImbalance}

    def __check_init__(self):
        if not isinstance(self.plant, HasRetainerStations):
            raise ValueError(f"{type(self.plant).__name__} has no retainer stations (HasRetainerStations) for "
                             "the HarmonicForce to act at")
        if isinstance(self.order, bool) or not isinstance(self.order, (int, float)) \
                or not np.isfinite(self.order) or self.order <= 0:
            raise ValueError(f"HarmonicForce order must be a finite number > 0, got {self.order!r}")
        k = len(self.plant.displacement_labels)
        pair = self.force_station()
        if len(pair) != 2 or any(not isinstance(i, int) or not 0 <= i < k for i in pair) or pair[0] == pair[1]:
            raise ValueError(f"HarmonicForce station must be two different indices in [0, {k}) of "
                             f"{', '.join(self.plant.displacement_labels)}, got {self.station!r}")

    def force_station(self) -> tuple[int, int]:
        """The ``(i_x, i_y)`` displacement signals where the force acts."""
        if self.station is not None:
            return tuple(self.station)
        return tuple(self.plant.retainer_pairs()[0])

    def _force(self, angle):
        G = self.plant.station_force_matrix()
        ix, iy = self.force_station()
        arg = self.order * angle + self.disturbance_phase
        return self.disturbance_force * (G[:, ix] * jnp.cos(arg) + G[:, iy] * jnp.sin(arg))

    def forcing(self, t):
        """The plant's forcing plus ``G f(t)`` (module docstring), shape (n_states,)."""
        return self.plant.forcing(t) + self._force(self.plant.rotor_angle(t))
