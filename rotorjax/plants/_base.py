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
    PARAMETER_LABEL: ClassVar[str]
    """Prefix of parameter names in error messages (``"jeffcott parameter m must be > 0"``)."""
    plot_labels: ClassVar[tuple[str, ...] | None] = None
    """Signals the thesis' figures show (default: all ``displacement_labels``)."""
    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {}
    """Static structural choices ``{field: allowed strings}`` (the hub's ``form``, the Jeffcott
    rotor's ``internal_damping``): set by name like a parameter when the plant is built
    (``--set form=anisotropic``), never traced, swept or tuned. Default: none."""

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

    @abc.abstractmethod
    def control_current(self, u) -> Float[Array, " n_inputs"]:
        """The controller command ``u`` (n_inputs,) as coil control current per axis, A.

        The plant's own levitation current is not included: this is the share of
        the coil current that the added controller (ADR, fixed gain) commands.
        """

    @property
    @abc.abstractmethod
    def bias_current(self) -> Float[Array, ""]:
        """Bias current of the plant's differential coil pairs, A: the largest control
        current a pair ``IB +- i`` can carry without a coil current changing sign."""

    # ---- derived -------------------------------------------------------------
    def displacement_matrix(self) -> Float[Array, "k n_states"]:
        """``Cd`` with ``displacements(x) = Cd x`` (k, n_states), by ``jax.jacfwd`` at x = 0.

        Exact for plants whose displacement signals are linear in the state (all
        built-in plants); the derivative at the origin otherwise."""
        return jax.jacfwd(self.displacements)(jnp.zeros(self.n_states))

    def state_from_displacements(self, d) -> Float[Array, " n_states"]:
        """A state at rest whose displacement signals are ``d`` (k,), m (order of
        ``displacement_labels``): the least-norm solution of ``Cd x = d`` with every
        velocity-like coordinate zero.

        Default: ``x = pinv(Cd) d``; plants whose state holds coordinates other than
        displacements and velocities override it. Raises ``ValueError`` if ``d`` has the
        wrong length, is not finite, or cannot be reached exactly."""
        d = np.asarray(d, dtype=float).reshape(-1)
        labels = self.displacement_labels
        if d.shape != (len(labels),):
            raise ValueError(f"x0: this plant's displacement signals are {', '.join(labels)} "
                             f"({len(labels)} values, m), got {d.size}")
        if not np.all(np.isfinite(d)):
            raise ValueError(f"x0 must be finite, got {d.tolist()}")
        Cd = np.asarray(self.displacement_matrix())
        x = np.linalg.pinv(Cd) @ d
        if not np.allclose(Cd @ x, d, rtol=1e-9, atol=1e-15):
            raise ValueError(f"x0: displacements {d.tolist()} m are not reachable by one state of this plant")
        return jnp.asarray(x)

    def kinematic_pairs(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """``(positions, velocities)``: state indices with ``d/dt x[positions[i]] =
        x[velocities[i]]`` (the sampled mode's finite-difference velocities,
        :mod:`rotorjax.sampled`). Static (the same for every parameter value).
        Default: none (a plant without position/velocity coordinates)."""
        return (), ()

    def levitation_command(self, x) -> Float[Array, " n_inputs"]:
        """The plant's own levitation current in the controller's input units (n_inputs,),
        for observers fed the total coil current. Plants without one raise ``ValueError``."""
        raise ValueError(f"{type(self).__name__} has no levitation command in input units "
                         "(an observer fed the total coil current needs one)")

    def levitation_loop(self, t=0.0):
        """The plant's own levitation loop split at the controller: ``(A_P, B_P, K_P, labels)`` with
        ``A_P`` (n_states, n_states) the plant's linear part at time ``t`` (s) without its levitation
        feedback, ``B_P`` (n_states, m) the way the levitation controller's output (one signal per
        bearing axis, in the plant's own current units) enters, ``K_P`` (m, n_states) the levitation
        law as negative feedback, ``output = -K_P x`` (a derivative in ``K_P`` is a velocity state),
        and ``labels`` the ``m`` bearing axes. They satisfy ``A_P - B_P K_P == linearise(t)[0]``.
        Breaking the loop there gives ``L(s) = K_P (s I - A_P)^-1 B_P`` and the sensitivity
        ``(I + L)^-1`` (:mod:`rotorjax.margins`). Default: ``ValueError`` (no levitation loop
        inside the plant)."""
        raise ValueError(f"{type(self).__name__} has no levitation loop inside it to break at the controller")

    def state_guess(self, y) -> Float[Array, " n_states"]:
        """A plant state guessed from the measured outputs ``y`` (observers starting from a
        guess). Plants without one raise ``ValueError``."""
        raise ValueError(f"{type(self).__name__} gives no state guess from measured outputs")

    def check_parameters(self, specs=None) -> None:
        """Check every concrete field named in ``specs`` (default ``PARAMETERS``; rows of
        :class:`rotorjax.ParamSpec`) against its constraint (``positive``, ``nonnegative``,
        ``finite``, ``positive_or_inf``) and its ``maximum``; ``ValueError`` names the parameter.
        Tracers (values inside ``jit``/``vmap``/``grad``) are not checked."""
        from .._validate import check_at_most, check_finite, check_positive

        model = getattr(self, "PARAMETER_LABEL", type(self).__name__)
        for spec in getattr(self, "PARAMETERS", ()) if specs is None else specs:
            value = getattr(self, spec.name)
            what = f"{model} parameter {spec.name}"
            if spec.constraint == "positive":
                check_positive(what, value)
            elif spec.constraint == "positive_or_inf":  # a limit that inf switches off
                arr = np.asarray(value, dtype=float) if not isinstance(value, jax.core.Tracer) else None
                if arr is not None and (np.any(np.isnan(arr)) or np.any(arr <= 0)):
                    raise ValueError(f"{what} must be > 0 (inf: no limit), got {arr.tolist()}")
            elif spec.constraint == "nonnegative":
                check_positive(what, value, allow_zero=True)
            else:
                check_finite(what, value)
            if spec.maximum is not None:
                check_at_most(what, value, spec.maximum, spec.unit)

    def default_state(self):
        """Default initial state (n_states,), SI units: displacement (0.5e-3, -1.2e-3) m at
        rest on the first two coordinates (jeff_fixed.m). Plants whose listing starts
        elsewhere override it; :func:`rotorjax.simulate`, :func:`rotorjax.sweep` and the
        CLI use it when no ``x0`` is given."""
        x0 = np.zeros(self.n_states)
        x0[:2] = (0.5e-3, -1.2e-3)
        return jnp.asarray(x0)

    def coil_currents(self, x, u):
        """Coil currents (A, plant-defined shape) and per amplifier whether it saturates (bool)
        at state ``x`` under the command ``u``, for plants with an amplifier model
        (:func:`rotorjax.amb.coil_current_report`). Default: ``ValueError`` (no coil model)."""
        raise ValueError(f"{type(self).__name__} has no coil current model")

    # ---- retainer (back-up) bearing stations (rotorjax.Retainer) ----------------
    def retainer_pairs(self) -> tuple[tuple[int, int], ...]:
        """``((i_x, i_y), ...)``: indices into :meth:`displacements` of the ``(x, y)`` pairs at
        the stations where a retainer bearing sits (:class:`rotorjax.Retainer`). Static.
        Default: ``ValueError`` (no retainer stations)."""
        raise ValueError(f"{type(self).__name__} has no retainer stations")

    def station_force_matrix(self) -> Float[Array, "n_states k"]:
        """``G`` (n_states, k): a force ``f`` (N) acting at the ``k`` displacement signals (in the
        order of ``displacement_labels``) adds ``G f`` to dx/dt. Default: ``ValueError``."""
        raise ValueError(f"{type(self).__name__} has no retainer stations")

    def touchdown_penetration(self, x):
        """The largest penetration into a touchdown (retainer) bearing at state ``x``, m (a
        scalar, negative while the rotor is clear of it), or ``None`` for a plant without one
        (the default; :class:`rotorjax.Retainer` has one). The metrics' ``touched`` flag and the
        verdict ``touchdown`` read it."""
        return None

    def spin_sense(self) -> float:
        """+1.0 where the rotor spins about +z (from +x towards +y) in the plant's own equations
        of motion, -1.0 where about -z; the retainer's friction and the whirl direction refer to
        it. Static. Default: ``ValueError``."""
        raise ValueError(f"{type(self).__name__} has no retainer stations")

    @property
    def is_linear(self) -> bool:
        """``free_dynamics(t, x, u) == A x + B u`` at every t (A, B of :meth:`linearise`).

        Lets the exponential integrator skip the linear part it propagates exactly
        (tests check the identity for every plant that claims it). Default False."""
        return False

    def period(self):
        """Period ``T`` (s) of the time-periodic coefficients of :meth:`free_dynamics`
        (``A(t + T) = A(t)``), or None for a time-invariant plant (the default).

        Whether a plant is periodic is static (the same for every parameter value); ``T``
        itself may be traced. Stability of a periodic plant is a Floquet problem
        (:mod:`rotorjax.floquet`): the eigenvalues of ``A(0)`` say nothing about it."""
        return None

    def exact_eigenvalues(self):
        """Eigenvalues (1/s, numpy, concrete values) at this speed of the model that the plant's
        time-domain form approximates, where the two differ (an element defined in the frequency
        domain and fitted by extra states, e.g. hysteretic damping), or None (the default: the
        linear part is the model itself). :func:`rotorjax.analysis.exact_growth_rate` and
        ``rotorjax stability`` report it beside the time-domain eigenvalues."""
        return None

    def rotor_angle(self, t):
        """Angle (rad) of the imbalance forcing and of phi_d at time ``t`` (s):
        ``synchronous_frequency * t`` at constant speed (the default). A plant whose speed
        changes with time (:class:`rotorjax.RunUp`) returns the integral of its speed."""
        return self.synchronous_frequency * t

    def imbalance_forcing(self, angle, speed, acceleration) -> Float[Array, " n_states"]:
        """The imbalance's contribution to dx/dt (n_states,) at the rotor angle ``angle`` (rad),
        speed ``speed`` (rad/s) and angular acceleration ``acceleration`` (rad/s^2): an eccentric
        mass ``m`` at ``e`` pushes with ``m e (speed^2 cos(angle + phase) + acceleration
        sin(angle + phase), speed^2 sin(angle + phase) - acceleration cos(angle + phase))``.
        At constant speed ``forcing(t) == imbalance_forcing(synchronous_frequency t, omega, 0)``.
        Used by :class:`rotorjax.RunUp`; plants without it raise ``ValueError``."""
        raise ValueError(f"{type(self).__name__} has no imbalance model for a speed profile "
                         "(imbalance_forcing); a run-up of it is not available")

    @property
    def constant_speed(self) -> bool:
        """True when the rotor speed is the constant ``omega`` (the default); False for a plant
        whose speed follows a profile (:class:`rotorjax.RunUp`). Static."""
        return True

    def parameter_where(self, name: str):
        """``where(plant)`` locating parameter ``name`` in this plant's pytree (for
        ``eqx.tree_at``, :func:`rotorjax.set_params`): the field ``name`` (the default); a
        wrapper (:class:`rotorjax.plants._wrapper.AbstractPlantWrapper`) points into the plant it
        wraps."""
        return lambda p: getattr(p, name)

    def vector_field(self, t, x, u):
        """Full state derivative ``free_dynamics(t, x, u) + forcing(t)``."""
        return self.free_dynamics(t, x, u) + self.forcing(t)

    def linearise(self, t=0.0):
        """Linear part at the origin: ``(A, B)`` with shapes ``(n, n)``, ``(n, m)``.

        Obtained by differentiating :meth:`free_dynamics` at ``x = 0, u = 0`` (``A`` in forward,
        ``B`` in reverse mode); for the linear thesis plants this is exact (Eq. 5.10, 5.11).
        Reverse mode keeps ``B`` a number known when a sweep is traced wherever the input path
        does not involve a swept parameter (forward mode stages it with the speed's terms), so
        the sweep's row evaluation folds its zeros (:mod:`rotorjax._rows`).
        """
        x0 = jnp.zeros(self.n_states)
        u0 = jnp.zeros(self.n_inputs)
        A = jax.jacfwd(lambda x: self.free_dynamics(t, x, u0))(x0)
        B = jax.jacrev(lambda u: self.free_dynamics(t, x0, u))(u0)
        return A, B
