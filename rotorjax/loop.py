"""The closed loop: plant + controller as ONE augmented vector field.

State ``y = (x, c)``: ``x`` the plant state (n_states,), ``c`` the controller's
state pytree (for ADR: Gp, Hp; for observer-based ADR also the observer state).

    u      = controller.output(t, c, x, plant)
    dx/dt  = plant.free_dynamics(t, x, u) + plant.forcing(t)
    dc/dt  = controller.rates(t, c, x, plant)

This is the augmented ODE the design card asks for; :func:`rotorjax.simulate`
integrates it with diffrax, and ``jax.vmap`` over the loop's array fields runs
grids of speeds and gains in one compiled program.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .controllers._base import AbstractController, NoControl
from .plants._base import AbstractPlant


class ClosedLoop(eqx.Module):
    """A plant and the controller acting on it.

    Parameters
    ----------
    plant : AbstractPlant
    controller : AbstractController (default :class:`NoControl`, the plant's levitation loop alone).
    """

    plant: AbstractPlant
    controller: AbstractController = NoControl()

    def __check_init__(self):
        if not isinstance(self.plant, AbstractPlant):
            raise TypeError(f"ClosedLoop.plant must be a plant, got {type(self.plant).__name__}")
        if not isinstance(self.controller, AbstractController):
            raise TypeError(f"ClosedLoop.controller must be a controller, got {type(self.controller).__name__}")

    def initial_state(self, x0):
        """Augmented initial state ``(x0, controller.init_state_from(plant, x0))``."""
        x0 = jnp.asarray(x0, dtype=float)
        if x0.shape != (self.plant.n_states,):
            raise ValueError(f"initial plant state must have shape ({self.plant.n_states},), got {x0.shape}")
        return (x0, self.controller.init_state_from(self.plant, x0))

    def prepared(self) -> "ClosedLoop":
        """The same loop with the controller's run-constant quantities precomputed
        (:meth:`AbstractController.prepare`); used once per run by the fixed-step integrator."""
        return ClosedLoop(self.plant, self.controller.prepare(self.plant))

    def vector_field(self, t, y, args=None):
        """d/dt of the augmented state ``(x, c)``; signature fits ``diffrax.ODETerm``."""
        x, c = y
        u = self.controller.output(t, c, x, self.plant)
        dx = self.plant.vector_field(t, x, u)
        dc = self.controller.rates(t, c, x, self.plant)
        return (dx, dc)

    def control_current(self, t, x, c):
        """The total control current per bearing axis of the plant's levitation loop at time ``t``
        (s), plant state ``x`` (n_states,) and controller state ``c``, A, shape (m,): the
        levitation current ``-K_P x`` (:meth:`rotorjax.HasLevitationLoop.levitation_loop`) plus
        the controller's share ``plant.control_current(u)`` of its command ``u`` (for the Jeffcott
        rotor ``Kp x + Kd x' + m u / Ki``, Eq. 5.7 and 5.11). The current the control law asks
        for, before any coil limit. Traceable (``jax.vmap`` over saved states).
        ``ValueError`` for a plant without a levitation loop (:class:`rotorjax.HasLevitationLoop`)."""
        from .controllers._synchronous import total_control_current

        return total_control_current(self.plant, x, self.controller.output(t, c, x, self.plant))

    def linear_matrix(self, t=0.0):
        """State matrix of the non-adaptive loop at time ``t`` (s), ``A(t) - B K`` (n_states, n_states).

        ``K`` is the controller's static feedback (zero for ADR with zero
        initial gains, which is the thesis' "ADR off" loop). Raises if the
        controller has no static linear part. ``A`` depends on ``t`` only for a
        time-periodic plant (:meth:`AbstractPlant.period`; its stability:
        :mod:`rotorjax.floquet`).
        """
        A, B = self.plant.linearise(t)
        K = self.controller.feedback_matrix(self.plant)
        if K is None:
            raise ValueError(f"{type(self.controller).__name__} has no static linear feedback to analyse")
        return A - B @ K
