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

What only some plants have (an imbalance model for any speed, retainer stations, coils,
an observer's levitation command or state guess) is a capability, a small abstract base the
plant also derives from and generic code asks with ``isinstance``
(:mod:`rotorjax.plants._capabilities`).
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import numpy as np
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._linalg import as_array

from ._params import ParamSpec


class AbstractPlant(eqx.Module):
    """Abstract rotor/AMB plant: a pure function of (t, state, input) and its own fields.

    Subclasses set the class variables ``n_states``, ``n_inputs`` and
    ``displacement_labels`` and implement :meth:`free_dynamics`, :meth:`forcing`,
    :meth:`displacements`, :meth:`control_current`, :attr:`synchronous_frequency` and
    :attr:`bias_current`. Everything else is derived or has a default. What only some plants
    have is a capability (module docstring).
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
    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = ()
    """The plant's scalar parameters, one :class:`rotorjax.ParamSpec` row each (name, unit,
    default, meaning, constraint, maximum), kept in the model's JAX-free table module
    (``rotorjax/plants/_<model>_table.py``): the one place a parameter is written. The fields'
    defaults (``_params.defaults``), :meth:`check_parameters`, ``--set`` and
    :func:`rotorjax.set_params`, ``rotorjax params MODEL`` and the class docstring's parameter list
    (``_params.with_parameters``) all read it. A wrapper's are its plant's and its own. Default: none."""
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

    def check_parameters(self, specs=None) -> None:
        """Check every concrete field named in ``specs`` (default ``PARAMETERS``; rows of
        :class:`rotorjax.ParamSpec`) against its constraint (``positive``, ``nonnegative``,
        ``finite``, ``positive_or_inf``) and its ``maximum``; ``ValueError`` names the parameter.
        Tracers (values inside ``jit``/``vmap``/``grad``) are not checked."""
        from .._validate import check_at_most, check_finite, check_positive

        model = getattr(self, "PARAMETER_LABEL", type(self).__name__)
        for spec in getattr(self, "PARAMETERS", ()) if specs is None else specs:
            value = self.parameter_where(spec.name)(self)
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
        return as_array(x0)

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

    def invariant_frame(self):
        """Generator ``S`` (n_states, n_states), 1/s, of a moving frame ``z = expm(S t) x`` in which a
        periodic plant's linear part is time-invariant, ``expm(S t) A(t) expm(-S t) + S = A(0) + S``
        (e.g. the frame of a rotor whose anisotropy turns with it), or None (the default: none
        known). The analyses verify the invariance of the loop before they use it."""
        return None

    def rotor_angle(self, t):
        """Angle (rad) of the imbalance forcing and of phi_d at time ``t`` (s):
        ``synchronous_frequency * t`` at constant speed (the default). A plant whose speed
        follows a profile (:class:`rotorjax.HasSpeedProfile`, :class:`rotorjax.RunUp`) returns
        the integral of its speed."""
        return self.synchronous_frequency * t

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
        """
        x0 = jnp.zeros(self.n_states)
        u0 = jnp.zeros(self.n_inputs)
        A = jax.jacfwd(lambda x: self.free_dynamics(t, x, u0))(x0)
        # reverse mode: forward mode rounds some plants' B differently (the shaft's listing presets)
        B = jax.jacrev(lambda u: self.free_dynamics(t, x0, u))(u0)
        return A, B
