"""What a plant can do beyond the core interface: small abstract bases, asked with ``isinstance``.

:class:`~rotorjax.AbstractPlant` holds the few methods every plant has (vector field, forcing,
displacement signals, control current). A plant that also has an imbalance model, retainer
stations, coils with amplifiers, a levitation command or a state guess for observers, or a levitation
loop that can be broken at its controller says so
by deriving from the matching base below::

    class JeffcottPlant(AbstractPlant, HasImbalance, HasRetainerStations, HasCoils): ...

and generic code asks ``isinstance(plant, HasImbalance)`` before it calls
``plant.imbalance_forcing``, never ``hasattr``. Each base is an abstract ``eqx.Module`` whose
methods are abstract (``abc.abstractmethod``, ``eqx.AbstractVar``): a plant that claims a
capability and leaves one of its methods out cannot be built (``TypeError``).

Wrappers (:class:`rotorjax.Retainer`, :class:`rotorjax.RunUp`, :class:`rotorjax.HarmonicForce`)
have a capability exactly when the plant they wrap has it, so that ``isinstance`` stays the one
question. Since ``isinstance`` is a property of the class, the class of a wrapper is made per
capability set: ``Retainer(plant, ...)`` builds an instance of a subclass of ``Retainer`` that
also derives from the capabilities of ``plant`` (made once per set and cached,
:mod:`rotorjax.plants._wrapper`). That subclass forwards each capability's methods to the
wrapped plant through one explicit forwarding class per capability; a wrapper that changes a
capability (the harmonic force adds to the imbalance) gives its own class for it. The
subclass has the wrapper's name, so ``repr``, ``isinstance(w, Retainer)`` and the pytree
structure read as before. A wrapper adds the capabilities it brings itself by its class
statement (a :class:`~rotorjax.Retainer` is :class:`HasTouchdownBearing`, a
:class:`~rotorjax.RunUp` is :class:`HasSpeedProfile`), and refuses a plant that lacks one it
needs (``ValueError``).

:func:`capabilities` lists the capabilities a plant has, in the order of :data:`CAPABILITIES`.
"""

# No ``from __future__ import annotations`` here: equinox reads ``eqx.AbstractVar`` from the
# evaluated annotation (as a string it would become a dataclass field of every plant).
import abc

import equinox as eqx
from jaxtyping import Array, Float


class HasImbalance(eqx.Module):
    """An imbalance model for any rotor angle, speed and angular acceleration (a speed run-up,
    :class:`rotorjax.RunUp`)."""

    @abc.abstractmethod
    def imbalance_forcing(self, angle, speed, acceleration) -> Float[Array, " n_states"]:
        """The imbalance's contribution to dx/dt (n_states,) at the rotor angle ``angle`` (rad),
        speed ``speed`` (rad/s) and angular acceleration ``acceleration`` (rad/s^2): an eccentric
        mass ``m`` at ``e`` pushes with ``m e (speed^2 cos(angle + phase) + acceleration
        sin(angle + phase), speed^2 sin(angle + phase) - acceleration cos(angle + phase))``.
        At constant speed ``forcing(t) == imbalance_forcing(synchronous_frequency t, omega, 0)``."""


class HasRetainerStations(eqx.Module):
    """Stations where a retainer (back-up) bearing or an external force acts
    (:class:`rotorjax.Retainer`, :class:`rotorjax.HarmonicForce`)."""

    @abc.abstractmethod
    def retainer_pairs(self) -> tuple[tuple[int, int], ...]:
        """``((i_x, i_y), ...)``: indices into ``displacements(x)`` of the ``(x, y)`` pairs at the
        stations where a retainer bearing sits. Static; at least one pair."""

    @abc.abstractmethod
    def station_force_matrix(self) -> Float[Array, "n_states k"]:
        """``G`` (n_states, k): a force ``f`` (N) acting at the ``k`` displacement signals (in the
        order of ``displacement_labels``) adds ``G f`` to dx/dt."""

    @abc.abstractmethod
    def spin_sense(self) -> float:
        """+1.0 where the rotor spins about +z (from +x towards +y) in the plant's own equations
        of motion, -1.0 where about -z; the retainer's friction and the whirl direction refer to
        it. Static."""


class HasCoils(eqx.Module):
    """A model of the bearing coils and their amplifiers (:func:`rotorjax.amb.coil_current_report`).

    The class has the model; where a static option of the plant leaves the coils out (the
    linear bearing of :class:`rotorjax.JeffcottPlant` and :class:`rotorjax.FlexHubPlant`, whose
    force is ``Kx x + Ki i``), :meth:`coil_currents` raises ``ValueError`` naming the option."""

    @abc.abstractmethod
    def coil_currents(self, x, u):
        """Coil currents (A, plant-defined shape) and per amplifier whether it saturates (bool)
        at state ``x`` (n_states,) under the command ``u`` (n_inputs,)."""


class HasLevitationCommand(eqx.Module):
    """The plant's own levitation current in the controller's input units, for an observer fed
    the total coil current (:class:`rotorjax.ObservedADR` with ``feed="total"``)."""

    @abc.abstractmethod
    def levitation_command(self, x) -> Float[Array, " n_inputs"]:
        """The levitation current at state ``x`` (n_states,) in input units (n_inputs,)."""


class HasStateGuess(eqx.Module):
    """A plant state guessed from the measured outputs (an observer starting from a guess,
    :class:`rotorjax.ObservedADR` with ``z0="shaft"``)."""

    @abc.abstractmethod
    def state_guess(self, y) -> Float[Array, " n_states"]:
        """A state (n_states,) whose measured outputs are ``y``."""


class HasLevitationLoop(eqx.Module):
    """The plant's own levitation loop, split at the controller so that the loop can be broken
    there (the sensitivity margins of ISO 14839-3, :mod:`rotorjax.margins`)."""

    @abc.abstractmethod
    def levitation_loop(self, t=0.0):
        """``(A_P, B_P, K_P, labels)``: ``A_P`` (n_states, n_states) the plant's linear part at time
        ``t`` (s) without its levitation feedback, ``B_P`` (n_states, m) the way the levitation
        controller's output (one signal per bearing axis, in the plant's own current units) enters,
        ``K_P`` (m, n_states) the levitation law as negative feedback, ``output = -K_P x`` (a
        derivative in ``K_P`` is a velocity state), and ``labels`` the ``m`` bearing axes. They
        satisfy ``A_P - B_P K_P == linearise(t)[0]``. Breaking the loop there gives
        ``L(s) = K_P (s I - A_P)^-1 B_P`` and the sensitivity ``(I + L)^-1``."""


class HasNegativeStiffness(eqx.Module):
    """A bearing force law that states the magnets' negative (position) stiffness as a current:
    what force-free control (unbalance force rejection, :class:`rotorjax.UnbalanceForceRejection`)
    drives to zero."""

    @abc.abstractmethod
    def negative_stiffness_current(self) -> Float[Array, "m n_states"]:
        """``N`` (m, n_states), A per state unit: the bearing force on each axis of the levitation
        loop (:class:`HasLevitationLoop`) is ``Ki (i + N x)`` with ``i`` that axis' total control
        current (the levitation current ``-K_P x`` plus the controller's ``control_current(u)``), so
        ``i = -N x`` is the current that cancels the magnets' negative stiffness and leaves the
        rotor free of bearing force."""


class HasSpeedProfile(eqx.Module):
    """A rotor speed that follows a profile ``Omega(t)`` instead of the constant ``omega``
    (:class:`rotorjax.RunUp`); the plant's ``rotor_angle(t)`` is the profile's angle."""

    profile: eqx.AbstractVar[eqx.Module]
    """The speed profile (:class:`rotorjax.AbstractSpeedProfile`: ``speed``, ``acceleration``,
    ``angle`` of t, rad/s, rad/s^2, rad)."""


class HasTouchdownBearing(eqx.Module):
    """A touchdown (retainer) bearing with its contact force (:class:`rotorjax.Retainer`): the
    metrics' ``touched`` flag, the verdict ``touchdown`` and :func:`rotorjax.touchdown_report`
    read it."""

    retainer_clearance: eqx.AbstractVar[Float[Array, ""]]
    """Radial clearance of the retainer ring, m."""

    @abc.abstractmethod
    def contact(self, x):
        """``(f, delta, F_n, whirl)`` at state ``x``: the force on the rotor at the displacement
        signals (k,), N; per retainer station the penetration (m, negative when clear), the normal
        force (N) and the whirl rate (rad/s)."""

    @abc.abstractmethod
    def touchdown_penetration(self, x) -> Float[Array, ""]:
        """The largest penetration into the retainer at state ``x``, m (negative while clear)."""


CAPABILITIES = (HasImbalance, HasRetainerStations, HasCoils, HasLevitationCommand, HasStateGuess,
                HasLevitationLoop, HasNegativeStiffness, HasSpeedProfile, HasTouchdownBearing)
"""Every capability, in the order :func:`capabilities` lists them."""


def capabilities(plant) -> tuple[type, ...]:
    """The capabilities (:data:`CAPABILITIES`) ``plant`` has, in that order."""
    return tuple(c for c in CAPABILITIES if isinstance(plant, c))
