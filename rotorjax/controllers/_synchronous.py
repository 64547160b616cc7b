"""Synchronous baselines beside ADR: unbalance force rejection, a notch on the current, unbalance
compensation.

Each is an adaptive feedforward at the synchronous frequency in the rotating frame (the "adaptive
vibration control" / LMS form; as a linear filter it is the generalised notch of Herzog, Buehler,
Gaehler & Larsonneur, IEEE TCST 4(5), 1996). With ``theta = plant.rotor_angle(t)`` (``w t``,
``w`` the plant's synchronous frequency) and the state ``(a, b)``, one vector of the plant's
inputs each,

    u      = a cos(theta) + b sin(theta)
    da/dt  = -2 g (Mr s cos(theta) + Mi s sin(theta))
    db/dt  =  2 g (Mi s cos(theta) - Mr s sin(theta))

where ``s`` (n_inputs,) is the signal whose synchronous component is driven to zero, ``g`` the
gain (1/s) and ``M = Mr + i Mi`` the learning direction. In phasors (``u = Re(U e^{i w t})``,
``U = a - i b``) this is ``dU/dt = -2 g M s e^{-i theta}``; averaged over a revolution,
``dU/dt = -g M S`` with ``S = S0 + T U`` the synchronous phasor of ``s``, ``S0`` the imbalance's
share and

    T(i w) = Cs (i w I - A)^-1 B + Ds         (the loop's synchronous transfer from u to s)

from the plant's linear part ``(A, B)`` (its own levitation loop closed) and ``s = Cs x + Ds u``.
The fixed point is ``S = 0`` whatever ``M``: in the periodic steady state the synchronous part of
``s`` vanishes exactly. Its stability is not: the averaged rates are ``-g eig(M T)``.

Which is which (``s`` and the steady state at speed ``w``, rigid rotor of mass ``m`` with the
imbalance ``u``, eccentricity ``e = u / m``, the bearing force ``Kx x + Ki i``):

- :class:`UnbalanceForceRejection` (force-free rotation, ``"ufrc"``): ``s = i + N x``, the bearing
  force over ``Ki`` (:meth:`rotorjax.HasNegativeStiffness.negative_stiffness_current`). The synchronous
  bearing force goes to zero: the rotor spins about its mass centre (synchronous displacement
  ``e``) and the synchronous current is the one that cancels the negative stiffness,
  ``Kx e / Ki``.
- :class:`CurrentNotch` (``"notch"``): ``s = i``, the total control current (levitation plus
  command). The synchronous current goes to zero, but the magnets' negative stiffness still acts:
  the displacement is ``u w^2 / (m w^2 + Kx)`` (less than ``e``), and the bearing still carries
  the force ``Kx x``.
- :class:`UnbalanceCompensation` (``"compensate"``): ``s`` = the displacement signals. The
  synchronous displacement goes to zero and the current carries the imbalance force,
  ``u w^2 / Ki``.

The low-speed instability. With the plain direction (``M`` a positive multiple of the identity,
``learning="plain"``) the averaged loop is stable only where every eigenvalue of ``T(i w)`` has a
positive real part: the phase of the synchronous loop within 90 degrees. For force rejection and
the notch on the Jeffcott rotor ``T`` is ``-m^2 w^2 / D`` and ``-(m / Ki)(m w^2 + Kx) / D`` with
``D = k - m w^2 + i w ce`` (``k`` the levitated stiffness, ``ce`` the PD damping): phase near 180
degrees below the rigid-body critical speed ``sqrt(k / m)``, unstable there; compensation
(``T = m / D``) is the other way round, unstable above it. The default ``learning="sensitivity"``
takes ``M = T(i w)^-1``, the inverse of the loop's synchronous sensitivity computed from the linear
loop at the plant's speed: the averaged rates are then ``-g`` at every speed (each synchronous
error decays as ``exp(-g t)``), for ``g`` well below the speed and the loop's own decay rates.
``M`` is taken at the plant's constant speed ``omega``; in a speed run-up
(:class:`rotorjax.RunUp`) the basis follows the rotor angle but ``M`` stays that of ``omega``.

At constant speed the law is a linear time-invariant filter of ``s``,
``u = -2 g (Mr s - w Mi) / (s^2 + w^2) s``; :meth:`AbstractSynchronousRejection.augmented_matrix`
gives the whole loop's state matrix in that form (its eigenvalues decide stability exactly).
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from .._linalg import mv
from .._validate import check_positive
from ._base import AbstractController

LEARNING = ("sensitivity", "plain")
"""Learning directions: the inverse synchronous sensitivity (default) or the identity."""
DEFAULT_GAIN = 1.0
"""Default gain ``g``, 1/s: the averaged decay rate of the synchronous error (sensitivity learning)."""


class SynchronousState(eqx.Module):
    """The rotating-frame coefficients of the command, ``u = a cos(theta) + b sin(theta)``, in the
    plant's input units, shapes (n_inputs,)."""

    a: Float[Array, " m"]
    b: Float[Array, " m"]


def total_control_current(plant, x, u):
    """The total control current per axis of the plant's levitation loop, A, shape (m,): the
    levitation current ``-K_P x`` (:meth:`rotorjax.HasLevitationLoop.levitation_loop`) plus the
    controller's share ``plant.control_current(u)``. ``ValueError`` for a plant without a
    levitation loop (:class:`rotorjax.HasLevitationLoop`)."""
    from ..plants._capabilities import HasLevitationLoop

    if not isinstance(plant, HasLevitationLoop):
        raise ValueError(f"{type(plant).__name__} has no levitation loop (HasLevitationLoop): its total control "
                         "current is not defined")
    K_P = plant.levitation_loop()[2]
    return -mv(K_P, x) + plant.control_current(u)


class AbstractSynchronousRejection(AbstractController):
    """The synchronous adaptive feedforward of the module docstring; subclasses give :meth:`signal`.

    Parameters
    ----------
    gain : ``g``, 1/s (> 0): with ``learning="sensitivity"`` the averaged decay rate of the
        synchronous error (default :data:`DEFAULT_GAIN`).
    learning : static; ``"sensitivity"`` (``M = T(i w)^-1``, stable at every speed for small ``g``)
        or ``"plain"`` (``M = I / ||T(i w)||_2``: no phase correction, the classic law with its
        low-speed instability, kept to show it).
    direction : the learning direction ``(Mr, Mi)`` (n_inputs, n_inputs) precomputed by
        :meth:`prepare`; None (default) computes it from the plant where it is needed.
    """

    gain: Float[Array, ""] = DEFAULT_GAIN
    learning: str = eqx.field(static=True, default="sensitivity")
    direction: tuple | None = None

    NAME = ""
    """The name the CLI gives it (``--controller``)."""

    def __check_init__(self):
        check_positive(f"{type(self).__name__}.gain", self.gain)
        if self.learning not in LEARNING:
            raise ValueError(f"{type(self).__name__}.learning must be one of {', '.join(LEARNING)}, "
                             f"got {self.learning!r}")

    @abc.abstractmethod
    def signal(self, x, u, plant):
        """The signal ``s`` (n_inputs,) whose synchronous component the law drives to zero, at the
        plant state ``x`` (n_states,) under the command ``u`` (n_inputs,); linear in both."""

    def named_parameters(self) -> dict:
        """``sync_gain``: the gain ``g``, 1/s."""
        return {"sync_gain": lambda c: c.gain}

    # ---- the linear loop ----------------------------------------------------------------------
    def signal_matrices(self, plant):
        """``(Cs, Ds)`` with ``s = Cs x + Ds u``, shapes (n_inputs, n_states) and (n_inputs, n_inputs)
        (the derivatives of :meth:`signal` at zero: exact, the signal is linear)."""
        x0 = jnp.zeros(plant.n_states)
        u0 = jnp.zeros(plant.n_inputs)
        Cs = jax.jacfwd(lambda x: self.signal(x, u0, plant))(x0)
        Ds = jax.jacfwd(lambda u: self.signal(x0, u, plant))(u0)
        return Cs, Ds

    def synchronous_transfer(self, plant):
        """``T(i w) = Cs (i w I - A)^-1 B + Ds`` (n_inputs, n_inputs), complex: the synchronous
        phasor of ``s`` per unit phasor of the command, ``w`` the plant's synchronous frequency,
        ``(A, B)`` its linear part at t = 0 (module docstring)."""
        A, B = plant.linearise()
        Cs, Ds = self.signal_matrices(plant)
        w = plant.synchronous_frequency
        n = A.shape[0]
        X = jnp.linalg.solve(1j * w * jnp.eye(n) - A, B.astype(complex))
        return Cs @ X + Ds

    def learning_direction(self, plant):
        """``(Mr, Mi)``, the real and imaginary parts of ``M`` (n_inputs, n_inputs): ``T(i w)^-1``
        (``learning="sensitivity"``) or ``I / ||T(i w)||_2`` (``"plain"``), in command units per
        signal unit."""
        if self.direction is not None:
            return self.direction
        T = self.synchronous_transfer(plant)
        if self.learning == "sensitivity":
            M = jnp.linalg.inv(T)
        else:
            M = jnp.eye(T.shape[0], dtype=T.dtype) / jnp.linalg.norm(T, 2)
        return jnp.real(M), jnp.imag(M)

    def augmented_matrix(self, plant):
        """State matrix (n + 2 m, n + 2 m) of the loop at constant speed in the filter's
        time-invariant form: state ``(x, w_f, v_f)`` with ``w_f'' + w^2 w_f = s``, ``v_f = w_f'`` and
        ``u = -2 g (Mr v_f - w Mi w_f)`` (module docstring; the same input-output map as
        ``(a, b)`` from zero). Its eigenvalues (1/s) decide the loop's stability."""
        A, B = plant.linearise()
        Cs, Ds = self.signal_matrices(plant)
        Mr, Mi = self.learning_direction(plant)
        w = plant.synchronous_frequency
        m = plant.n_inputs
        Kw = 2.0 * self.gain * w * Mi
        Kv = -2.0 * self.gain * Mr
        I, Z = jnp.eye(m), jnp.zeros((m, A.shape[0]))
        top = jnp.concatenate([A, B @ Kw, B @ Kv], axis=1)
        mid = jnp.concatenate([Z, jnp.zeros((m, m)), I], axis=1)
        bot = jnp.concatenate([Cs, -(w**2) * I + Ds @ Kw, Ds @ Kv], axis=1)
        return jnp.concatenate([top, mid, bot], axis=0)

    # ---- the controller interface -------------------------------------------------------------
    def _check_plant(self, plant):
        name = type(self).__name__
        s = jax.eval_shape(lambda: self.signal(jnp.zeros(plant.n_states), jnp.zeros(plant.n_inputs), plant))
        if s.shape != (plant.n_inputs,):
            raise ValueError(f"{name}: its signal has {s.shape[0] if s.shape else 1} entries on this plant, but the "
                             f"plant has {plant.n_inputs} inputs (one synchronous signal per input is needed)")
        w = plant.synchronous_frequency
        if isinstance(w, Tracer) or any(isinstance(v, Tracer) for v in jax.tree.leaves(plant)):
            return
        if not float(np.asarray(w)) > 0:
            raise ValueError(f"{name} needs a rotating rotor (synchronous frequency > 0), got {float(np.asarray(w)):g} "
                             "rad/s")
        T = self.synchronous_transfer(plant)
        if isinstance(T, Tracer):  # inside a jit: no values to check
            return
        T = np.asarray(T)
        if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e12:
            raise ValueError(f"{name}: the synchronous signal does not respond to the command at "
                             f"{float(np.asarray(w)):g} rad/s (T(i w) singular)")

    def init_state(self, plant):
        self._check_plant(plant)
        z = jnp.zeros(plant.n_inputs)
        return SynchronousState(a=z, b=z)

    def output(self, t, state, x, plant):
        theta = plant.rotor_angle(t)
        return state.a * jnp.cos(theta) + state.b * jnp.sin(theta)

    def rates(self, t, state, x, plant):
        theta = plant.rotor_angle(t)
        c, sn = jnp.cos(theta), jnp.sin(theta)
        u = state.a * c + state.b * sn
        s = self.signal(x, u, plant)
        Mr, Mi = self.learning_direction(plant)
        Ms_r, Ms_i = mv(Mr, s), mv(Mi, s)
        g2 = 2.0 * self.gain
        return SynchronousState(a=-g2 * (Ms_r * c + Ms_i * sn), b=g2 * (Ms_i * c - Ms_r * sn))

    def prepare(self, plant):
        """This controller with its learning direction computed once for ``plant``."""
        return eqx.tree_at(lambda c: c.direction, self, self.learning_direction(plant),
                           is_leaf=lambda v: v is None)

    def feedback_matrix(self, plant):
        """None: the law is dynamic (:meth:`augmented_matrix` is its linear form)."""
        return None


class UnbalanceForceRejection(AbstractSynchronousRejection):
    """Unbalance force rejection (force-free rotation): ``s = i + N x``, the bearing force over
    ``Ki`` (module docstring). Steady state: no synchronous bearing force; the rotor spins about
    its mass centre, and the synchronous current cancels the negative stiffness. Needs
    :meth:`rotorjax.HasNegativeStiffness.negative_stiffness_current`."""

    NAME = "ufrc"

    def signal(self, x, u, plant):
        """``i + N x`` (A): the total control current plus the negative stiffness' current."""
        from ..plants._capabilities import HasNegativeStiffness

        if not isinstance(plant, HasNegativeStiffness):
            raise ValueError(f"{type(plant).__name__} does not state its bearings' negative stiffness "
                             "(HasNegativeStiffness), which force-free control (ufrc) needs")
        i = total_control_current(plant, x, u)
        return i + mv(plant.negative_stiffness_current(), x)


class CurrentNotch(AbstractSynchronousRejection):
    """A synchronous notch on the total control current: ``s = i`` (module docstring). Steady state:
    no synchronous current; the negative stiffness still acts (not force-free)."""

    NAME = "notch"

    def signal(self, x, u, plant):
        """``i`` (A): the levitation current plus the command's."""
        return total_control_current(plant, x, u)


class UnbalanceCompensation(AbstractSynchronousRejection):
    """Unbalance (synchronous) compensation: ``s`` = the displacement signals (m; as many as the
    plant has inputs). Steady state: no synchronous displacement; the current carries the
    imbalance force (module docstring)."""

    NAME = "compensate"

    def signal(self, x, u, plant):
        """The displacement signals ``plant.displacements(x)``, m."""
        return plant.displacements(x)


BASELINES = {c.NAME: c for c in (UnbalanceForceRejection, CurrentNotch, UnbalanceCompensation)}
"""The baselines by their CLI name: ``ufrc``, ``notch``, ``compensate``."""


def make_baseline(name: str, gain=DEFAULT_GAIN, learning: str = "sensitivity") -> AbstractSynchronousRejection:
    """The baseline called ``name`` (:data:`BASELINES`) with the gain ``gain`` (1/s) and the
    learning direction ``learning``; ``ValueError`` naming the known ones for another name."""
    if name not in BASELINES:
        import difflib

        close = difflib.get_close_matches(str(name), list(BASELINES), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown synchronous baseline {name!r}{hint} (known: {', '.join(BASELINES)})")
    return BASELINES[name](gain=float(gain), learning=learning)
