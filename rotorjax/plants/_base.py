"""The plant interface every rotor model implements.

A plant is a vector field first (it may be nonlinear or time-periodic); its
linear part ``(A, B)`` is *derived* from that vector field by automatic
differentiation, never written twice. The disturbance (imbalance) forcing is a
separate term so that sampled-data execution can propagate the linear part
exactly and add the forcing on its own.

    dx/dt = free_dynamics(t, x, u) + forcing(t)

- ``x``: plant state, shape ``(n_states,)``, SI units (m, m/s, rad, A, ...).
- ``u``: the input of the adaptive/fixed-gain controller, shape ``(n_inputs,)``,
  in the units the plant's docstring states (the Jeffcott plant of Eq. 5.11
  takes an acceleration, m/s^2).
- ``forcing(t)``: the imbalance term, shape ``(n_states,)``.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import numpy as np
import jax.numpy as jnp
from jaxtyping import Array, Float


class AbstractPlant(eqx.Module):
    """Abstract rotor/AMB plant: a pure function of (t, state, input) and its own fields.

    Subclasses set the class variables ``n_states``, ``n_inputs`` and
    ``displacement_labels`` and implement :meth:`free_dynamics`,
    :meth:`forcing` and :meth:`displacements`. Everything else is derived.
    """

    omega: eqx.AbstractVar[Float[Array, ""]]
    """Rotor speed Omega, rad/s."""
    clearance: eqx.AbstractVar[Float[Array, ""]]
    """Bearing clearance used by the verdict (air gap), m."""

    n_states: ClassVar[int]
    n_inputs: ClassVar[int]
    displacement_labels: ClassVar[tuple[str, ...]]
    plot_labels: ClassVar[tuple[str, ...] | None] = None
    """Signals the thesis' figures show (default: all ``displacement_labels``)."""

    @abc.abstractmethod
    def free_dynamics(self, t, x, u) -> Float[Array, " n_states"]:
        """State derivative without the disturbance forcing, shape ``(n_states,)``."""

    @abc.abstractmethod
    def forcing(self, t) -> Float[Array, " n_states"]:
        """Disturbance (imbalance) contribution to dx/dt at time ``t`` (s)."""

    @abc.abstractmethod
    def displacements(self, x) -> Float[Array, " n_disp"]:
        """Displacement signals (m) checked against the clearance and plotted, in the
        order of ``displacement_labels``."""

    @property
    @abc.abstractmethod
    def synchronous_frequency(self) -> Float[Array, ""]:
        """Angular frequency (rad/s) of the imbalance forcing and of phi_d."""

    # ---- derived -------------------------------------------------------------
    def default_state(self):
        """Default initial state (n_states,), SI units: displacement (0.5e-3, -1.2e-3) m at
        rest on the first two coordinates (jeff_fixed.m). Plants whose listing starts
        elsewhere override it; :func:`rotorjax.simulate`, :func:`rotorjax.sweep` and the
        CLI use it when no ``x0`` is given."""
        x0 = np.zeros(self.n_states)
        x0[:2] = (0.5e-3, -1.2e-3)
        return jnp.asarray(x0)

    @property
    def is_linear(self) -> bool:
        """``free_dynamics(t, x, u) == A x + B u`` at every t (A, B of :meth:`linearise`).

        Lets the exponential integrator skip the linear part it propagates exactly
        (tests check the identity for every plant that claims it). Default False."""
        return False

    def vector_field(self, t, x, u):
        """Full state derivative ``free_dynamics(t, x, u) + forcing(t)``."""
        return self.free_dynamics(t, x, u) + self.forcing(t)

    def linearise(self, t=0.0):
        """Linear part at the origin: ``(A, B)`` with shapes ``(n, n)``, ``(n, m)``.

        Obtained with ``jax.jacfwd`` of :meth:`free_dynamics` at ``x = 0, u = 0``;
        for the linear thesis plants this is exact (Eq. 5.10, 5.11).
        """
        x0 = jnp.zeros(self.n_states)
        u0 = jnp.zeros(self.n_inputs)
        A = jax.jacfwd(lambda x: self.free_dynamics(t, x, u0))(x0)
        B = jax.jacfwd(lambda u: self.free_dynamics(t, x0, u))(u0)
        return A, B
