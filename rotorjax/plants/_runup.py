"""Speed run-up: the rotor speed follows a profile ``Omega(t)`` through the critical speeds.

:class:`RunUp` wraps any plant (:class:`~rotorjax.plants._wrapper.AbstractPlantWrapper`) and makes
its speed a function of time. With the rotor angle ``theta(t) = int_0^t Omega(s) ds``:

- the speed-dependent coefficients (internal damping ``Omega ci``, gyroscopic terms, the
  Jeffcott rotor's Maxwell arms) are the wrapped plant's at ``Omega(t)``: ``free_dynamics(t, x, u)``
  is the wrapped plant's with its ``omega`` replaced by ``Omega(t)``;
- the imbalance follows the true angle, with its angular-acceleration term: an eccentric mass
  ``m`` at radius ``e`` and phase ``phase`` pushes the rotor with
  ``m e (theta'^2 cos(theta + phase) + theta'' sin(theta + phase),
  theta'^2 sin(theta + phase) - theta'' cos(theta + phase))``
  (:meth:`rotorjax.HasImbalance.imbalance_forcing`); at constant speed it is the plant's
  ``forcing(t)``;
- phi_d of the ADR laws is evaluated at ``theta(t)`` (:meth:`RunUp.rotor_angle`).

The angle is not an extra state: each profile integrates its speed in closed form
(:meth:`AbstractSpeedProfile.angle`), so the wrapper keeps the wrapped plant's state and every
controller built for that plant applies unchanged. The speed is imposed (the drive holds the
profile whatever the load): the rotor's torque balance is not modelled. The flexible shaft's
gyroscopic coupling follows ``Omega(t)``; the term in ``Omega'`` that a changing spin adds to the
gyroscopic moments (``Ip Omega'`` times a tilt) is not modelled.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from .._validate import check_at_most, check_finite, check_positive
from ._base import AbstractPlant
from ._capabilities import HasImbalance, HasLevitationLoop, HasSpeedProfile
from ._params import MAX_SPEED, ParamSpec
from ._wrapper import AbstractPlantWrapper


class AbstractSpeedProfile(eqx.Module):
    """A rotor speed profile ``Omega(t)``, for ``t >= 0`` s.

    Subclasses implement :meth:`speed`, :meth:`acceleration` and :meth:`angle` (the exact
    integral of the speed from 0) as pure, traceable functions of a scalar ``t``, and
    :attr:`final_speed`. ``PARAMETERS``: the scalar fields settable and sweepable by name
    through :class:`RunUp` (:func:`rotorjax.set_params`, :func:`rotorjax.sweep`).
    """

    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = ()

    @abc.abstractmethod
    def speed(self, t) -> Float[Array, ""]:
        """Rotor speed ``Omega(t)``, rad/s."""

    @abc.abstractmethod
    def acceleration(self, t) -> Float[Array, ""]:
        """Angular acceleration ``Omega'(t)``, rad/s^2."""

    @abc.abstractmethod
    def angle(self, t) -> Float[Array, ""]:
        """Rotor angle ``theta(t) = int_0^t Omega(s) ds``, rad (exact)."""

    @property
    @abc.abstractmethod
    def final_speed(self) -> Float[Array, ""]:
        """The speed the profile ends at (held afterwards), rad/s."""


def _check_speed(what, value):
    check_positive(what, value, allow_zero=True)
    check_at_most(what, value, MAX_SPEED, "rad/s")


class SpeedRamp(AbstractSpeedProfile):
    """Constant ``omega_start`` until ``t_start``, a linear ramp over ``ramp_time`` to ``omega_end``,
    then constant ``omega_end``.

    Parameters
    ----------
    omega_start : speed before the ramp, rad/s (>= 0).
    omega_end : speed after the ramp, rad/s (>= 0; below ``omega_start``: a run-down).
    t_start : start of the ramp, s (>= 0).
    ramp_time : duration of the ramp, s (> 0); the rate is ``(omega_end - omega_start) / ramp_time``.

    The angle is the closed-form integral, piecewise quadratic in t:
    ``theta = omega_start t + (omega_end - omega_start) (tau^2 / (2 ramp_time) + max(t - t_start - ramp_time, 0))``
    with ``tau = clip(t - t_start, 0, ramp_time)``.
    """

    omega_start: Float[Array, ""] = 10.0
    omega_end: Float[Array, ""] = 40.0
    t_start: Float[Array, ""] = 0.0
    ramp_time: Float[Array, ""] = 2.0

    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("omega_start", "rad/s", 10.0, "run-up: speed before the ramp", "nonnegative", MAX_SPEED),
        ParamSpec("omega_end", "rad/s", 40.0, "run-up: speed after the ramp", "nonnegative", MAX_SPEED),
        ParamSpec("t_start", "s", 0.0, "run-up: start of the ramp", "nonnegative"),
        ParamSpec("ramp_time", "s", 2.0, "run-up: duration of the ramp", "positive"),
    )

    def __check_init__(self):
        _check_speed("run-up omega_start", self.omega_start)
        _check_speed("run-up omega_end", self.omega_end)
        check_positive("run-up t_start", self.t_start, allow_zero=True)
        check_positive("run-up ramp_time", self.ramp_time)

    @property
    def rate(self):
        """Angular acceleration during the ramp, ``(omega_end - omega_start) / ramp_time``, rad/s^2."""
        return (self.omega_end - self.omega_start) / self.ramp_time

    def _tau(self, t):
        return jnp.clip(t - self.t_start, 0.0, self.ramp_time)

    def speed(self, t):
        return self.omega_start + self.rate * self._tau(t)

    def acceleration(self, t):
        on = (t >= self.t_start) & (t < self.t_start + self.ramp_time)
        return jnp.where(on, self.rate, 0.0)

    def angle(self, t):
        tau = self._tau(t)
        after = jnp.maximum(t - self.t_start - self.ramp_time, 0.0)
        dw = self.omega_end - self.omega_start
        return self.omega_start * t + dw * (tau**2 / (2.0 * self.ramp_time) + after)

    @property
    def final_speed(self):
        return jnp.asarray(self.omega_end, dtype=float)


class SpeedTable(AbstractSpeedProfile):
    """A user profile: the speed piecewise linear through ``(times[i], speeds[i])``, held constant
    before the first and after the last point.

    Parameters
    ----------
    times : (k,) strictly increasing times, s, k >= 2.
    speeds : (k,) speeds at those times, rad/s (>= 0).

    The angle is integrated exactly (piecewise quadratic): traceable in both arrays.
    """

    times: Float[Array, " k"]
    speeds: Float[Array, " k"]

    def __init__(self, times, speeds):
        self.times = jnp.asarray(times, dtype=float)
        self.speeds = jnp.asarray(speeds, dtype=float)

    def __check_init__(self):
        if jnp.ndim(self.times) != 1 or jnp.shape(self.times) != jnp.shape(self.speeds) or jnp.shape(self.times)[0] < 2:
            raise ValueError(f"SpeedTable: times and speeds must be 1-d arrays of the same length >= 2, got shapes "
                             f"{jnp.shape(self.times)} and {jnp.shape(self.speeds)}")
        check_finite("SpeedTable times", self.times)
        _check_speed("SpeedTable speeds", self.speeds)
        if not isinstance(self.times, Tracer) and not np.all(np.diff(np.asarray(self.times)) > 0):
            raise ValueError(f"SpeedTable times must be strictly increasing, got {np.asarray(self.times).tolist()}")

    def _segment(self, t):
        k = self.times.shape[0]
        j = jnp.clip(jnp.searchsorted(self.times, t, side="right") - 1, 0, k - 2)
        h = jnp.diff(self.times)
        slope = jnp.diff(self.speeds) / h
        return j, h, slope

    def speed(self, t):
        return jnp.interp(t, self.times, self.speeds)

    def acceleration(self, t):
        j, _, slope = self._segment(t)
        inside = (t >= self.times[0]) & (t < self.times[-1])
        return jnp.where(inside, slope[j], 0.0)

    def _antiderivative(self, t):
        """``F(t)`` with ``F' = speed`` and ``F(times[0]) = 0``."""
        j, h, slope = self._segment(t)
        segments = 0.5 * (self.speeds[:-1] + self.speeds[1:]) * h
        cumulative = jnp.concatenate([jnp.zeros(1, dtype=segments.dtype), jnp.cumsum(segments)])
        d = jnp.clip(t - self.times[j], 0.0, h[j])
        inside = cumulative[j] + self.speeds[j] * d + 0.5 * slope[j] * d**2
        before = self.speeds[0] * jnp.minimum(t - self.times[0], 0.0)
        after = self.speeds[-1] * jnp.maximum(t - self.times[-1], 0.0)
        return inside + before + after

    def angle(self, t):
        return self._antiderivative(t) - self._antiderivative(jnp.zeros_like(jnp.asarray(t, dtype=float)))

    @property
    def final_speed(self):
        return self.speeds[-1]


class _RunUpLevitationLoop(HasLevitationLoop):
    def levitation_loop(self, t=0.0):
        """The wrapped plant's levitation loop at the speed ``Omega(t)`` (the frozen-speed plant)."""
        return self.at_speed(t).levitation_loop(t)


class RunUp(AbstractPlantWrapper, HasSpeedProfile):
    """``plant`` with its speed following ``profile`` (module docstring).

    Parameters
    ----------
    plant : the rotor model (:class:`rotorjax.JeffcottPlant`, :class:`rotorjax.FlexHubPlant`
        (isotropic), :class:`rotorjax.FlexShaftPlant`, or any plant with an imbalance model,
        :class:`rotorjax.HasImbalance`). Its imbalance must turn with the rotor
        (``synchronous_frequency == omega``: ``freq_factor = 1``, the ``thesis`` presets; the
        listings' ``freq_factor = 2 pi`` has no physical rotor angle) and its coefficients must not
        be time-periodic (``period()`` None). Its ``omega`` is replaced by the profile.
    profile : :class:`SpeedRamp` (default: 10 -> 40 rad/s in 2 s from t = 0) or :class:`SpeedTable`.

    Parameters by name: the wrapped plant's (less ``omega``) and the profile's ``PARAMETERS``
    (a :class:`SpeedRamp`'s ``omega_start``, ``omega_end``, ``t_start``, ``ramp_time``), so
    ``rotorjax.sweep(loop, {"ramp_time": ...})`` sweeps the ramp rate.

    :attr:`synchronous_frequency` and :attr:`omega` are the profile's final speed: the metrics'
    synchronous amplitude is fitted at that frequency over the final second (meaningful when the
    profile has reached it by then). The plant is time-varying and not periodic:
    :meth:`~rotorjax.AbstractPlant.linearise` at ``t`` gives the frozen-speed plant at
    ``Omega(t)``, whose eigenvalues say nothing about the run-up's stability; the sampled mode
    (needs a linear plant) refuses it.
    """

    plant: AbstractPlant
    profile: AbstractSpeedProfile = SpeedRamp()

    HIDDEN_PARAMETERS: ClassVar[tuple[str, ...]] = ("omega",)

    CAPABILITY_CLASSES: ClassVar[dict] = {HasLevitationLoop: _RunUpLevitationLoop}

    def __check_init__(self):
        if not isinstance(self.profile, AbstractSpeedProfile):
            raise ValueError(f"RunUp.profile must be a speed profile (SpeedRamp, SpeedTable), got "
                             f"{type(self.profile).__name__}")
        sync, omega = self.plant.synchronous_frequency, self.plant.omega
        if not isinstance(sync, Tracer) and not isinstance(omega, Tracer):
            if not np.allclose(np.asarray(sync, dtype=float), np.asarray(omega, dtype=float), rtol=1e-12, atol=0.0):
                raise ValueError("RunUp needs the imbalance at the rotor speed (synchronous_frequency = omega, "
                                 "freq_factor = 1, the 'thesis' presets): freq_factor != 1 has no physical rotor angle")
        if self.plant.period() is not None:
            raise ValueError(f"RunUp: this {type(self.plant).__name__} has time-periodic coefficients (period() not "
                             "None) that turn with Omega t; a run-up of it is not modelled")
        if not isinstance(self.plant, HasImbalance):
            raise ValueError(f"{type(self.plant).__name__} has no imbalance model for a speed profile "
                             "(imbalance_forcing); a run-up of it is not available")

    @property
    def OWN_PARAMETERS(self) -> tuple[ParamSpec, ...]:  # noqa: N802 (the wrapper's table name)
        """The profile's ``PARAMETERS``."""
        return tuple(self.profile.PARAMETERS)

    def parameter_where(self, name: str):
        """The profile's parameters are fields of ``profile``; the others the wrapped plant's."""
        if any(p.name == name for p in self.profile.PARAMETERS):
            return lambda p: getattr(p.profile, name)
        return super().parameter_where(name)

    # ---- the speed -----------------------------------------------------------------
    def at_speed(self, t):
        """The wrapped plant with its ``omega`` replaced by ``Omega(t)`` (the frozen-speed plant)."""
        where = self.plant.parameter_where("omega")
        return eqx.tree_at(where, self.plant, jnp.asarray(self.profile.speed(t), dtype=float))

    @property
    def omega(self):
        """The profile's final speed, rad/s (the speed at time t is ``profile.speed(t)``)."""
        return self.profile.final_speed

    @property
    def synchronous_frequency(self):
        """The profile's final speed, rad/s: the frequency of the metrics' final-second fit."""
        return self.profile.final_speed

    def rotor_angle(self, t):
        """``theta(t) = int_0^t Omega``, rad (:meth:`AbstractSpeedProfile.angle`)."""
        return self.profile.angle(t)

    def period(self):
        """None: the coefficients change with the speed, not periodically."""
        return None

    def free_dynamics(self, t, x, u):
        """The wrapped plant's ``free_dynamics`` at the speed ``Omega(t)``."""
        return self.at_speed(t).free_dynamics(t, x, u)

    def forcing(self, t):
        """The imbalance at the angle ``theta(t)``, speed ``Omega(t)`` and acceleration ``Omega'(t)``
        (:meth:`~rotorjax.HasImbalance.imbalance_forcing`), shape (n_states,)."""
        p = self.profile
        return self.plant.imbalance_forcing(p.angle(t), p.speed(t), p.acceleration(t))
