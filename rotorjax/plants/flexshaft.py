"""Flexible shaft on two radial AMBs: modal model with amplifiers (Section 5.3).

Equations of motion (Eq. 5.76, 5.77, 5.82, 5.94; Model.m, flex_ode.m), in the
``nm`` free-free (or supported) mass-normalised modes of an FE rotor, the same
shapes in both planes::

    qx'' = -Lambda qx - CI qx' + Omega CI qy + Omega Gamma qy' + Phi_b^T Fx + f_imb,x
    qy'' = -Lambda qy - CI qy' - Omega CI qx - Omega Gamma qx' + Phi_b^T Fy + f_imb,y

with ``Lambda = diag(omega_i^2)``, ``CI = zeta diag(omega_i)`` (Eq. 5.82), the
modal gyroscopic matrix ``Gamma = psi^T diag(Ip) psi`` (Model.m, ``gamm``) and
``Phi_b`` the displacement shapes at the two bearing nodes (Eq. 5.94). Each AMB
axis is a differential pair of coils with the force of Eq. 5.72-5.75
(``mu0 Ag N^2 (I1^2/(d - x)^2 - I2^2/(d + x)^2)``), linearised at the bias
current ``IB``::

    F = Kx x_b + Ki z,     Kx = 4 mu0 Ag N^2 IB^2 / d^3,   Ki = 2 mu0 Ag N^2 / d^2

where ``z = IB i1 - IB i2`` (A^2) is the current state of Eq. 5.85 (Model.m's
``lKx`` summed over the two coils of an axis, and ``lKi``). The coil/amplifier
law of Eq. 5.86-5.93, ``di/dt = (kA v - i) a(gap)``, linearised at the bias
point (where ``kA v_B = I_B``, so the gap dependence of the bandwidth drops
out), gives for each axis::

    z' = (2 IB u - z) / tau

with ``u`` the commanded control current (A; ``kA v`` of Eq. 5.86), in the
order ``(x1, y1, x2, y2)`` (bearing 1 = ``nb1``, Model.m's column order).

State (Eq. 5.85, Model.m's order): ``x = (qx[nm], qy[nm], qx'[nm], qy'[nm], z[4])``,
``4 nm + 4`` states (modal coordinates in m sqrt(kg), their rates, A^2).

Input: ``u`` (4,), control currents in A, from the ADR / fixed-gain controller.
With ``levitation = 1`` the plant contains the listings' levitation feedback
``u_total = u - KF x`` (Flex_Damp.m: ``ac1 = ac - b1 Kc``), the way the
Jeffcott plant contains its PD loop; ``KF`` is designed by
:func:`levitation_gain` (mirrored poles of the model without internal damping,
current columns zeroed).

Imbalance (Eq. 5.68, 5.69, Flex_Damp.m): point imbalances ``u_j`` (kg m) at
nodes with shapes ``phi_j``, phases ``p_j``, give the modal forces
``sum_j phi_j u_j Omega^2 (cos, s sin)(w_s t + p_j)``, with ``w_s =
freq_factor Omega`` and ``s = imbalance_sense``.

Hysteretic internal damping (``internal_damping="hysteretic"``, loss factor ``eta``; default
``"viscous"``, the thesis' model exactly). The shaft's rotating elastic element is its bending
stiffness, in the free-free mass-normalised modes ``Lambda = diag(omega_i^2)`` (zero on the rigid
modes, the AMBs not in it). Beside ``CI`` each flexible mode has the loss ``i h_i sign(w_rel)``,
``h_i = eta omega_i^2``, of the rotating frame, no added storage; Eq. 5.76/5.77 spin at ``-Omega``
in ``z = qx + i qy`` (``CI (z' + i Omega z)``), so ``w_rel = w + Omega`` for a whirl ``e^{i w t}``.
Stability (:meth:`FlexShaftPlant.exact_eigenvalues`): per branch ``s = +-1`` the coupled
complex-coordinate eigenproblem with ``-i s h_i q_i`` on mode i, a root kept where its relative
whirl has the sign s (one whirl of the whole shaft: the branch per root is exact). Time domain: per
flexible mode a relaxed spring ``k0_i = eta g0 omega_i^2`` and ``maxwell_elements`` Maxwell arms
``k_ij = eta omega_i^2 g_j``, ``tau_ij = tau_hat_j / omega_i`` (:mod:`rotorjax.plants._maxwell`'s
fit over ``band`` x ``omega_i``, no storage at ``omega_i``), whose fixed-frame forces obey
``F' = k (q' + i Omega q) - F / tau - i Omega F`` (real: ``Fx' = k (qx' - Omega qy) - Fx / tau +
Omega Fy``, ``Fy' = k (qy' + Omega qx) - Fy / tau - Omega Fx``); the mode feels
``-k0 q - sum_j F_j``. The states ``(F_x, F_y)`` of mode ``n_rigid + m``, arm j, follow the
``4 nm + 4`` of the rotor at ``4 nm + 4 + 2 (m maxwell_elements + j)``.

Decisions where the thesis disagrees with itself (docs/flexshaft_notes.md)
-------------------------------------------------------------------------
* Sign conventions. Eq. 5.76/5.77 (and Model.m's ``damp``, ``stiffcc``) are
  self-consistent: both the gyroscopic and the circulatory internal-damping
  terms are those of a shaft spinning from ``+y`` to ``+x`` (a spin about
  ``-z``). The FE builder's modal equations (spin about ``+z``,
  ``qx'' + Omega gamma qy' + ...``) are the same equations with ``Omega ->
  -Omega``, i.e. with ``x`` and ``y`` swapped; we keep the thesis' signs and use
  the FE ``gamma`` (a symmetric matrix, the same in both conventions). The
  imbalance of Eq. 5.68/5.69 (``cos`` in x, ``sin`` in y, as in Flex_Damp.m)
  turns from ``+x`` to ``+y``: *against* that spin. ``imbalance_sense = +1``
  keeps Eq. 5.68/5.69 as printed and run; ``-1`` makes the imbalance turn with
  the spin (physically consistent).
* AMB forces on the modes: Eq. 5.66/5.94 project the bearing forces on all
  modes (``phi^T F``); Model.m puts the AMB stiffness and current forces on
  the rigid-body modes only (``for i=1:2 %...for rigid body modes only``).
  ``amb_flexible = 1`` is the text, ``0`` the listing.
* Amplifier time constant: Table 5.3 gives ``tau = 2.53e-5 s`` =
  ``1/(2 pi (h2 + h1 d))`` (the listing's ``lk2``; Eq. 5.86 as printed,
  ``h1 - h2 (d - y)``, would be 2.87e6 1/s); Model.m uses the pole
  ``kA lk2 = 17777 1/s`` (``rk3 = rka*rk2``), i.e. ``tau = 5.63e-5 s``.
* Bias current: Table 5.3 prints ``IB = 0.5 A``; Model.m uses ``lib = lvb*lka
  = 0.5 V * 0.45 A/V = 0.225 A`` (Eq. 5.80/5.81: ``IB = kA VB``). We use
  0.225 A (the 0.5 is the bias voltage). Ag: Table 3.23e-4, Model.m 3.2258e-4.
* Velocities: the listings feed the ADR numerically differentiated sensor
  positions; this plant is continuous and integrates true velocities (as
  flex_ode.m does). The finite differences are an option of the sampled-data
  mode (:class:`rotorjax.Sampled`, ``velocity="difference"``).
"""

from __future__ import annotations

from typing import ClassVar, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._validate import check_finite, check_positive
from .._amb_law import MU0, check_clearance, pair_force
from ..amb import limit_current
from . import _maxwell
from ._base import AbstractPlant
from ._capabilities import HasCoils, HasImbalance, HasLevitationLoop, HasRetainerStations
from ._flexshaft_table import BEARINGS as _BEARINGS
from ._flexshaft_table import INTERNAL_DAMPING as _DAMPING
from ._flexshaft_table import OPTIONS as _OPTIONS
from ._flexshaft_table import DISPLACEMENT_LABELS as _DISPLACEMENT_LABELS
from ._flexshaft_table import PARAMETERS as _PARAMETERS
# re-exported: tests/test_flexshaft.py imports them from here
from ._flexshaft_table import GAP, H1, H2, IB_LISTING, KA, TAU_LISTING, TAU_TABLE  # noqa: F401
from ._params import ParamSpec, defaults, with_parameters

_DEFAULTS = defaults(_PARAMETERS)

_SIGN_PARAMETERS = ("imbalance_sense",)  # must be +1 or -1
_UNIT_PARAMETERS = ("amb_flexible", "levitation")  # must lie in [0, 1]
MAXWELL_ELEMENTS = 6
"""Maxwell arms per flexible mode of the hysteretic shaft's time-domain approximation (default)."""
MAXWELL_BAND = (0.1, 10.0)
"""Band of relative (rotating-frame) frequency, in units of each mode's ``omega_i``, where that
mode's arms hold the loss ``eta omega_i^2`` (default)."""


def amb_stiffness(Ag, N, d, IB):
    """Linearised AMB axis of Eq. 5.72 at bias ``IB``: ``(Kx, Ki)``.

    Parameters
    ----------
    Ag : pole face area, m^2. N : turns per leg. d : nominal air gap, m. IB : bias current, A.

    Returns
    -------
    Kx : ``4 mu0 Ag N^2 IB^2 / d^3``, N/m (negative spring, destabilising).
    Ki : ``2 mu0 Ag N^2 / d^2``, N/A^2 (force per unit current state ``z = IB i1 - IB i2``).

    These are Model.m's ``lKx(1)+lKx(2)`` and ``lKi`` without the mode shape.
    """
    k = MU0 * Ag * N**2
    return 4.0 * k * IB**2 / d**3, 2.0 * k / d**2


def _sign_patterns(listing: bool):
    """4 x 2 sign patterns (x part, y part) of the pseudo-output CG, Eq. 5.102 / Flex_Damp.m.

    Returns ``(S1, S2)``: ``S1`` multiplies ``Omega omega_flex`` on the modal positions,
    ``S2`` multiplies ``omega_flex`` on the modal velocities.
    """
    if listing:  # Flex_Damp.m cx1
        S1 = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    else:  # Eq. 5.102 as printed
        S1 = np.array([[1, -1], [-1, -1], [-1, 1], [1, 1]], dtype=float)
    S2 = np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)  # both: cx2
    return S1, S2


class FlexShaftPlant(AbstractPlant, HasImbalance, HasRetainerStations, HasCoils, HasLevitationLoop):
    """Flexible shaft with internal damping on two linearised AMBs with amplifiers (Section 5.3).

    Build it with :meth:`from_rotor` (any :class:`rotorjax.fem.Rotor`) or
    :func:`rotorjax.models.get_model("flexshaft").make_plant`; the constructor
    takes the modal data directly.

    The scalar fields are the rows of ``PARAMETERS`` (``rotorjax params flexshaft``; the parameter
    tables of the API page; defaults are the ``fe`` preset's): each default is written there once.

    Parameters
    ----------
    frequencies : (nm,) natural frequencies omega_i, rad/s (rigid modes 0; Table 5.3 / FE).
    gamma : (nm, nm) modal gyroscopic matrix ``psi^T Ip psi``, kg m^2 per modal unit^2.
    phi_bearing : (2, nm) displacement shapes at the bearing nodes (nb1, nb2), m per modal unit.
    phi_sensor : (2, nm) displacement shapes at the sensor nodes (np1, np2).
    phi_imbalance : (k, nm) displacement shapes at the imbalance nodes.
    imbalance_u : (k,) imbalance magnitudes, kg m; entry 0 is replaced by the scalar ``u``.
    imbalance_phase : (k,) phases, rad; entry 0 is replaced by the scalar ``phase``.
    modal_damping : (nm, nm) passive (bearing) damping ``shapes^T C shapes``, 1/s (0 free-free).
    KF : (4, 4 nm + 4) levitation state feedback (A per state unit), see :func:`levitation_gain`.
    n_rigid : int (static), number of leading rigid-body modes (2 free-free).
    bearing : static, ``"linear"`` (Eq. 5.85, the thesis) or ``"nonlinear"`` (Eq. 5.72-5.75 with
        bias currents and the amplifier limits; see :meth:`free_dynamics`; its ``clearance`` may
        not exceed the air gap ``d``, where the force is singular).
    """
    __doc__ = with_parameters(__doc__, _PARAMETERS)

    frequencies: Float[Array, " nm"] = eqx.field(kw_only=True)
    gamma: Float[Array, "nm nm"] = eqx.field(kw_only=True)
    phi_bearing: Float[Array, "2 nm"] = eqx.field(kw_only=True)
    phi_sensor: Float[Array, "2 nm"] = eqx.field(kw_only=True)
    phi_imbalance: Float[Array, "k nm"] = eqx.field(kw_only=True)
    imbalance_u: Float[Array, " k"] = eqx.field(kw_only=True)
    imbalance_phase: Float[Array, " k"] = eqx.field(kw_only=True)
    modal_damping: Float[Array, "nm nm"] = eqx.field(kw_only=True)
    KF: Float[Array, "4 n"] = eqx.field(kw_only=True)
    omega: Float[Array, ""] = _DEFAULTS["omega"]
    zeta: Float[Array, ""] = _DEFAULTS["zeta"]
    u: Float[Array, ""] = _DEFAULTS["u"]
    phase: Float[Array, ""] = _DEFAULTS["phase"]
    freq_factor: Float[Array, ""] = _DEFAULTS["freq_factor"]
    imbalance_sense: Float[Array, ""] = _DEFAULTS["imbalance_sense"]
    Ag: Float[Array, ""] = _DEFAULTS["Ag"]
    N: Float[Array, ""] = _DEFAULTS["N"]
    d: Float[Array, ""] = _DEFAULTS["d"]
    IB: Float[Array, ""] = _DEFAULTS["IB"]
    tau: Float[Array, ""] = _DEFAULTS["tau"]
    amb_flexible: Float[Array, ""] = _DEFAULTS["amb_flexible"]
    levitation: Float[Array, ""] = _DEFAULTS["levitation"]
    clearance: Float[Array, ""] = _DEFAULTS["clearance"]
    i_max: Float[Array, ""] = _DEFAULTS["i_max"]
    slew: Float[Array, ""] = _DEFAULTS["slew"]
    n_rigid: int = eqx.field(static=True, default=2)
    bearing: str = eqx.field(static=True, default=_OPTIONS["bearing"][0])
    eta: Float[Array, ""] = _DEFAULTS["eta"]
    internal_damping: str = eqx.field(static=True, default=_OPTIONS["internal_damping"][0])
    maxwell_elements: int = eqx.field(static=True, default=MAXWELL_ELEMENTS)
    band: tuple[float, float] = eqx.field(static=True, default=MAXWELL_BAND)

    PARAMETER_LABEL: ClassVar[str] = "flexshaft"
    n_inputs: ClassVar[int] = 4
    displacement_labels: ClassVar[tuple[str, ...]] = _DISPLACEMENT_LABELS
    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = _OPTIONS
    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = _PARAMETERS

    def __check_init__(self):
        self.check_parameters()
        if self.bearing not in _BEARINGS:
            raise ValueError(f"flexshaft option bearing must be one of {', '.join(_BEARINGS)}, got {self.bearing!r}")
        if self.bearing == "nonlinear" and not any(isinstance(v, jax.core.Tracer) for v in (self.clearance, self.d)):
            check_clearance("flexshaft", self.clearance, self.d, "d")
        for pname in _SIGN_PARAMETERS + _UNIT_PARAMETERS:
            value = getattr(self, pname)
            if not isinstance(value, jax.core.Tracer):
                v = float(np.asarray(value))
                if pname in _SIGN_PARAMETERS and v not in (-1.0, 1.0):
                    raise ValueError(f"flexshaft parameter {pname} must be +1 or -1, got {v!r}")
                if pname in _UNIT_PARAMETERS and not 0.0 <= v <= 1.0:
                    raise ValueError(f"flexshaft parameter {pname} must be in [0, 1], got {v!r}")
        nm = jnp.shape(self.frequencies)[0] if jnp.ndim(self.frequencies) == 1 else -1
        if nm < 1:
            raise ValueError(f"flexshaft frequencies must be a 1-d array, got shape {jnp.shape(self.frequencies)}")
        shapes = {
            "gamma": (nm, nm),
            "phi_bearing": (2, nm),
            "phi_sensor": (2, nm),
            "modal_damping": (nm, nm),
            "KF": (4, 4 * nm + 4),
        }
        for name, shape in shapes.items():
            got = tuple(jnp.shape(getattr(self, name)))
            if got != shape:
                raise ValueError(f"flexshaft {name} must have shape {shape}, got {got}")
        k = jnp.shape(self.imbalance_u)
        if jnp.ndim(self.phi_imbalance) != 2 or jnp.shape(self.phi_imbalance)[1] != nm or len(k) != 1 \
                or jnp.shape(self.phi_imbalance)[0] != k[0] or jnp.shape(self.imbalance_phase) != k or k[0] < 1:
            raise ValueError(
                "flexshaft imbalances: phi_imbalance must be (k, nm), imbalance_u and imbalance_phase (k,), k >= 1"
            )
        for name in ("frequencies", "gamma", "phi_bearing", "phi_sensor", "phi_imbalance", "imbalance_phase",
                     "modal_damping", "KF"):
            check_finite(f"flexshaft {name}", getattr(self, name))
        check_positive("flexshaft frequencies", self.frequencies, allow_zero=True)
        check_positive("flexshaft imbalance_u", self.imbalance_u, allow_zero=True)
        if not isinstance(self.n_rigid, int) or not 0 <= self.n_rigid <= nm:
            raise ValueError(f"flexshaft n_rigid must be an integer in 0..{nm}, got {self.n_rigid!r}")
        amb = [getattr(self, n) for n in ("Ag", "N", "d", "IB")]
        if not any(isinstance(v, jax.core.Tracer) for v in amb):
            with np.errstate(all="ignore"):
                Kx, Ki = amb_stiffness(*(np.float64(np.asarray(v)) for v in amb))
            if not (np.isfinite(Kx) and np.isfinite(Ki) and Ki > 0):
                raise ValueError(
                    f"flexshaft AMB constants Kx = 4 mu0 Ag N^2 IB^2 / d^3 = {float(Kx):.4g} N/m and "
                    f"Ki = 2 mu0 Ag N^2 / d^2 = {float(Ki):.4g} N/A^2 must be finite and Ki > 0 "
                    f"(Ag = {float(amb[0]):.4g} m^2, N = {float(amb[1]):.4g}, d = {float(amb[2]):.4g} m, "
                    f"IB = {float(amb[3]):.4g} A)"
                )
        self._check_internal_damping()

    def _check_internal_damping(self):
        """The hysteretic shaft's options and parameters (module docstring, "Hysteretic internal damping"); ValueError naming the problem."""
        if self.internal_damping not in _DAMPING:
            raise ValueError(f"flexshaft internal_damping must be one of {', '.join(_DAMPING)}, "
                             f"got {self.internal_damping!r}")
        _maxwell.check_arms("flexshaft", self.maxwell_elements, self.band)
        if isinstance(self.eta, jax.core.Tracer):
            return
        eta = float(np.asarray(self.eta))
        if self.internal_damping == "viscous":
            if eta != 0.0:
                raise ValueError("flexshaft parameter eta != 0 needs internal_damping='hysteretic'")
            return
        g0 = _maxwell.passive_relaxed_weight("flexshaft", self.maxwell_elements, self.band, "omega_i")
        if not isinstance(self.frequencies, jax.core.Tracer):
            flex = np.asarray(self.frequencies)[self.n_rigid:]
            if np.any(flex <= 0.0):
                raise ValueError("flexshaft: internal_damping='hysteretic' needs positive frequencies of the "
                                 "flexible modes (each mode's Maxwell arms are fitted around its omega_i)")
        if eta > 0.0 and 1.0 + eta * g0 <= 0.0:
            raise ValueError(f"flexshaft: with eta = {eta:g} the hysteretic shaft's relaxed springs "
                             f"(eta g0 omega_i^2, eta g0 = {eta * g0:.6g}) leave the flexible modes no static "
                             "stiffness; lower eta or narrow the band")

    # ---- sizes ------------------------------------------------------------------
    @property
    def n_modes(self) -> int:
        """Number of modes ``nm`` per plane."""
        return int(jnp.shape(self.frequencies)[0])

    @property
    def n_states(self) -> int:
        """``4 nm + 4`` (Eq. 5.85): positions, velocities (x, y), four current states; with
        ``internal_damping="hysteretic"`` followed by ``2 maxwell_elements`` per flexible mode
        (the Maxwell arms' forces, module docstring, "Hysteretic internal damping")."""
        return self._n_rotor + self._n_arm_states

    @property
    def _n_rotor(self) -> int:
        return 4 * self.n_modes + 4

    @property
    def _n_arm_states(self) -> int:
        if self.internal_damping != "hysteretic":
            return 0
        return 2 * self.maxwell_elements * (self.n_modes - self.n_rigid)

    def _pad(self, v):
        """``v`` (4 nm + 4,) followed by zeros on the Maxwell arms' states, shape (n_states,)."""
        if self._n_arm_states == 0:
            return v
        return jnp.concatenate([v, jnp.zeros(self._n_arm_states, dtype=v.dtype)])

    def _pad_columns(self, M):
        """``M`` (r, 4 nm + 4) with zero columns for the Maxwell arms' states, (r, n_states)."""
        if self._n_arm_states == 0:
            return M
        return jnp.concatenate([M, jnp.zeros((M.shape[0], self._n_arm_states), dtype=M.dtype)], axis=1)

    # ---- hysteretic internal damping -------------------------------------------------
    def hysteretic_loss(self):
        """``h_i = eta omega_i^2`` (nm,), 1/s^2: the hysteretic loss of each mode's bending stiffness
        (zero on the rigid modes; module docstring, "Hysteretic internal damping"). Traceable."""
        flex = jnp.arange(self.n_modes) >= self.n_rigid
        return jnp.where(flex, self.eta * self.frequencies**2, 0.0)

    def maxwell_arms(self):
        """``(k_ij, rate_ij)`` of the hysteretic shaft's Maxwell arms on the flexible modes, shapes
        (nm - n_rigid, maxwell_elements): the stiffness ``eta omega_i^2 g_j`` (1/s^2, per modal unit)
        and the relaxation rate ``1 / tau_ij = omega_i / tau_hat_j`` (1/s), from
        :func:`rotorjax.plants._maxwell.fit_weights` with mode i's ``omega_i`` as the reference
        frequency. Traceable."""
        tau_hat, _, g = _maxwell.fit_weights(self.maxwell_elements, self.band)
        w = self.frequencies[self.n_rigid:]
        return self.eta * (w**2)[:, None] * jnp.asarray(g)[None, :], w[:, None] / jnp.asarray(tau_hat)[None, :]

    def relaxed_stiffness(self):
        """``k0_i = eta g0 omega_i^2`` (nm - n_rigid,), 1/s^2 (negative): the relaxed spring of each
        flexible mode's element, which makes its storage zero at the relative frequency ``omega_i``."""
        g0 = _maxwell.fit_weights(self.maxwell_elements, self.band)[1]
        return self.eta * g0 * self.frequencies[self.n_rigid:] ** 2

    # ---- derived constants ----------------------------------------------------------
    @property
    def Kx(self):
        """AMB position stiffness per axis, N/m (:func:`amb_stiffness`)."""
        return amb_stiffness(self.Ag, self.N, self.d, self.IB)[0]

    @property
    def Ki(self):
        """AMB force per unit current state z, N/A^2 (:func:`amb_stiffness`)."""
        return amb_stiffness(self.Ag, self.N, self.d, self.IB)[1]

    def amb_shapes(self):
        """Bearing shapes seen by the AMB forces, (2, nm): flexible columns times ``amb_flexible``."""
        mask = jnp.where(jnp.arange(self.n_modes) < self.n_rigid, 1.0, self.amb_flexible)
        return self.phi_bearing * mask[None, :]

    def internal_damping_matrix(self):
        """``CI = zeta diag(omega_i)`` (Eq. 5.82), (nm, nm), 1/s (the viscous internal damping; the
        field ``internal_damping`` names the law)."""
        return jnp.diag(self.zeta * self.frequencies)

    def default_state(self):
        """Model.m/Flex_Damp.m: ``q(1) = 5e-4``, ``q(5) = -1e-4`` (first mode, x and y), rest zero."""
        return jnp.zeros(self.n_states).at[0].set(5e-4).at[self.n_modes].set(-1e-4)

    # ---- vector field -----------------------------------------------------------------
    @property
    def is_linear(self) -> bool:
        """True for the linearised bearings (``bearing="linear"``, the thesis' model)."""
        return self.bearing == "linear"

    def _amplifier(self, x, u):
        """Per axis ``(x1, y1, x2, y2)``: the control current ``delta = z / (2 IB)`` (A), the
        amplifier's target (the command ``u - KF x``, clipped so that both coil currents
        ``IB +- delta`` stay in ``[0, i_max]``) and whether the target was clipped."""
        nm = self.n_modes
        delta = x[4 * nm:4 * nm + 4] / (2.0 * self.IB)
        clipped, limited = limit_current(u - self.levitation * (self.KF @ x[:4 * nm + 4]), self.IB, self.i_max)
        return delta, clipped, limited

    def coil_currents(self, x, u):
        """Coil currents ``(IB + delta, IB - delta)`` per axis, A, shape (2, 4) (axis order
        ``(x1, y1, x2, y2)``), and per axis whether the amplifier saturates: its target current
        is clipped to keep the coils in ``[0, i_max]``, or its slew limit holds ``|d delta/dt|``
        (only with ``bearing="nonlinear"``; shape (4,), bool)."""
        delta, target, clipped = self._amplifier(x, u)
        rate = (target - delta) / self.tau
        slewing = jnp.abs(rate) > self.slew
        limited = (clipped | slewing) & (self.bearing == "nonlinear")
        return jnp.stack([self.IB + delta, self.IB - delta]), limited

    def free_dynamics(self, t, x, u):
        """Eq. 5.76/5.77 with the AMBs and amplifiers (Eq. 5.85-5.93), written out.

        ``bearing="linear"`` (default): ``F = Kx x_b + Ki z`` and ``z' = (2 IB u - z) / tau``.
        ``bearing="nonlinear"``: each axis' pair of coils with the currents ``IB +- delta``,
        ``delta = z / (2 IB)``, pulls with Eq. 5.72-5.75,
        ``F = mu0 Ag N^2 ((IB + delta)^2 / (d - x_b)^2 - (IB - delta)^2 / (d + x_b)^2)``
        (whose derivatives at the centre are ``Kx`` and ``Ki`` exactly), and the amplifier
        drives ``delta`` towards its command ``u - KF x`` clipped so that both coil currents stay
        in ``[0, i_max]``, at ``d delta/dt = clip((target - delta) / tau, -slew, slew)``.
        """
        nm = self.n_modes
        qx, qy = x[:nm], x[nm:2 * nm]
        vx, vy = x[2 * nm:3 * nm], x[3 * nm:4 * nm]
        z = x[4 * nm:4 * nm + 4]
        lam = self.frequencies**2
        ci = self.zeta * self.frequencies
        W = self.amb_shapes()  # (2, nm)
        Kx, Ki = self.Kx, self.Ki
        # bearing forces (N): axis order z = (x1, y1, x2, y2)
        if self.bearing == "linear":
            fx = Kx * (W @ qx) + Ki * jnp.stack([z[0], z[2]])
            fy = Kx * (W @ qy) + Ki * jnp.stack([z[1], z[3]])
            u_total = u - self.levitation * (self.KF @ x[:4 * nm + 4])
            dz = (2.0 * self.IB * u_total - z) / self.tau
        else:
            delta, target, _ = self._amplifier(x, u)
            xb = jnp.stack([(W @ qx)[0], (W @ qy)[0], (W @ qx)[1], (W @ qy)[1]])
            f = pair_force(MU0 * self.Ag * self.N**2, self.IB, self.d, xb, delta)
            fx, fy = jnp.stack([f[0], f[2]]), jnp.stack([f[1], f[3]])
            dz = 2.0 * self.IB * jnp.clip((target - delta) / self.tau, -self.slew, self.slew)
        D = self.modal_damping
        ax = (-lam * qx - ci * vx + self.omega * ci * qy + self.omega * (self.gamma @ vy) - D @ vx + W.T @ fx)
        ay = (-lam * qy - ci * vy - self.omega * ci * qx - self.omega * (self.gamma @ vx) - D @ vy + W.T @ fy)
        if self.internal_damping == "viscous":
            return jnp.concatenate([vx, vy, ax, ay, dz])
        # Maxwell arms on each flexible mode (module docstring): F' = k (q' + i Omega q) - F / tau - i Omega F
        r, w = self.n_rigid, self.omega
        k, rate = self.maxwell_arms()
        F = x[4 * nm + 4:].reshape(nm - r, self.maxwell_elements, 2)
        Fx, Fy = F[..., 0], F[..., 1]
        k0 = self.relaxed_stiffness()
        ax = ax.at[r:].add(-k0 * qx[r:] - jnp.sum(Fx, axis=1))
        ay = ay.at[r:].add(-k0 * qy[r:] - jnp.sum(Fy, axis=1))
        dFx = k * (vx[r:, None] - w * qy[r:, None]) - rate * Fx + w * Fy
        dFy = k * (vy[r:, None] + w * qx[r:, None]) - rate * Fy - w * Fx
        return jnp.concatenate([vx, vy, ax, ay, dz, jnp.stack([dFx, dFy], axis=-1).reshape(-1)])

    def imbalance_magnitudes(self):
        """(k,) imbalance magnitudes, kg m (entry 0 is ``u``)."""
        return jnp.asarray(self.imbalance_u, dtype=float).at[0].set(self.u)

    def imbalance_phases(self):
        """(k,) imbalance phases, rad (entry 0 is ``phase``)."""
        return jnp.asarray(self.imbalance_phase, dtype=float).at[0].set(self.phase)

    def forcing(self, t):
        """Modal imbalance forces, Eq. 5.68/5.69 projected as Eq. 5.66/5.67 (Flex_Damp.m ``imbx, imby``)."""
        nm = self.n_modes
        arg = self.synchronous_frequency * t + self.imbalance_phases()
        amp = self.imbalance_magnitudes() * self.omega**2
        fx = self.phi_imbalance.T @ (amp * jnp.cos(arg))
        fy = self.phi_imbalance.T @ (amp * jnp.sin(arg)) * self.imbalance_sense
        zero = jnp.zeros(2 * nm, dtype=fx.dtype)
        return self._pad(jnp.concatenate([zero, fx, fy, jnp.zeros(4, dtype=fx.dtype)]))

    def imbalance_forcing(self, angle, speed, acceleration):
        """Modal imbalance forces at the rotor angle ``angle`` (rad), speed ``speed`` (rad/s) and
        angular acceleration ``acceleration`` (rad/s^2): Eq. 5.68/5.69 with the tangential term of
        each imbalance ``m_k e_k (speed^2 cos + acceleration sin, speed^2 sin - acceleration cos)``
        at ``angle + phase_k`` (the y part times ``imbalance_sense``), projected as Eq. 5.66/5.67,
        shape (n_states,). :meth:`forcing` is this at ``(w_s t, omega, 0)``."""
        nm = self.n_modes
        arg = angle + self.imbalance_phases()
        c, s = jnp.cos(arg), jnp.sin(arg)
        m = self.imbalance_magnitudes()
        w2 = speed**2
        fx = self.phi_imbalance.T @ (m * (w2 * c + acceleration * s))
        fy = self.phi_imbalance.T @ (m * (w2 * s - acceleration * c)) * self.imbalance_sense
        zero = jnp.zeros(2 * nm, dtype=fx.dtype)
        return self._pad(jnp.concatenate([zero, fx, fy, jnp.zeros(4, dtype=fx.dtype)]))

    def sensor_matrix(self):
        """``C`` with the sensor positions ``(x_p1, y_p1, x_p2, y_p2)`` (Model.m ``cprox``), (4, n)."""
        nm = self.n_modes
        C = jnp.zeros((4, self.n_states))
        C = C.at[0, :nm].set(self.phi_sensor[0]).at[1, nm:2 * nm].set(self.phi_sensor[0])
        C = C.at[2, :nm].set(self.phi_sensor[1]).at[3, nm:2 * nm].set(self.phi_sensor[1])
        return C

    def bearing_matrix(self):
        """``C`` with the bearing positions ``(x_b1, y_b1, x_b2, y_b2)`` (Eq. 5.94, Model.m ``cbear``), (4, n)."""
        nm = self.n_modes
        P = self.phi_bearing
        C = jnp.zeros((4, self.n_states))
        C = C.at[0, :nm].set(P[0]).at[1, nm:2 * nm].set(P[0])
        C = C.at[2, :nm].set(P[1]).at[3, nm:2 * nm].set(P[1])
        return C

    def levitation_loop(self, t=0.0):
        """The levitation feedback split at the controller (Flex_Damp.m ``ac1 = ac - b1 Kc``): the
        amplifier command (A) per bearing axis ``(x1, y1, x2, y2)`` enters as the input matrix ``B``
        of :meth:`linearise`, and the levitation law is ``-K_P x`` with ``K_P = levitation KF``;
        ``A_P`` is the linear part without it (:meth:`bare_matrices`,
        :meth:`rotorjax.HasLevitationLoop.levitation_loop`)."""
        A, B = self.linearise(t)
        K = self._pad_columns(self.levitation * jnp.asarray(self.KF, dtype=jnp.result_type(A)))
        return A + B @ K, B, K, ("x_b1", "y_b1", "x_b2", "y_b2")

    def kinematic_pairs(self):
        """Modal positions ``(qx, qy)`` = state 0..2 nm - 1; their velocities = 2 nm..4 nm - 1."""
        nm = self.n_modes
        return tuple(range(2 * nm)), tuple(range(2 * nm, 4 * nm))

    def displacements(self, x):
        """Sensor displacements ``(x_p1, x_p2, y_p1, y_p2)`` (Eq. 5.95), m (the thesis' legend order)."""
        nm = self.n_modes
        qx, qy = x[:nm], x[nm:2 * nm]
        px = self.phi_sensor @ qx
        py = self.phi_sensor @ qy
        return jnp.stack([px[0], px[1], py[0], py[1]])

    def retainer_pairs(self):
        """The sensor stations ``(x_p1, y_p1)``, ``(x_p2, y_p2)``: displacement signals (0, 2) and
        (1, 3) (:class:`rotorjax.Retainer`)."""
        return ((0, 2), (1, 3))

    def station_force_matrix(self):
        """``G`` (4 nm + 4, 4): a force (N) at the sensor signals ``(x_p1, x_p2, y_p1, y_p2)`` enters
        the mass-normalised modal accelerations as ``phi_sensor^T f`` per plane (Eq. 5.66/5.94 with
        the sensor shapes in place of the bearing shapes)."""
        nm = self.n_modes
        P = jnp.asarray(self.phi_sensor)
        G = jnp.zeros((self.n_states, 4), dtype=jnp.result_type(P, float))
        G = G.at[2 * nm:3 * nm, 0].set(P[0]).at[2 * nm:3 * nm, 1].set(P[1])
        return G.at[3 * nm:4 * nm, 2].set(P[0]).at[3 * nm:4 * nm, 3].set(P[1])

    def spin_sense(self):
        """-1: Eq. 5.76/5.77 are those of a shaft spinning from +y to +x (module docstring,
        "Sign conventions")."""
        return -1.0

    @property
    def synchronous_frequency(self):
        return self.freq_factor * self.omega

    def state_from_displacements(self, d):
        """A state at rest with sensor displacements ``d = (x_p1, x_p2, y_p1, y_p2)``, m: the
        rotor displaced as a rigid body (the two rigid-body modes of each plane, solved
        exactly from the two sensors), flexible modes, velocities and currents zero. Without
        two rigid-body modes, the least-norm modal coordinates (:class:`AbstractPlant`)."""
        if self.n_rigid < 2:
            return super().state_from_displacements(d)
        d = np.asarray(d, dtype=float).reshape(-1)
        if d.shape != (4,):
            raise ValueError(f"x0: this plant's displacement signals are {', '.join(self.displacement_labels)} "
                             f"(4 values, m), got {d.size}")
        if not np.all(np.isfinite(d)):
            raise ValueError(f"x0 must be finite, got {d.tolist()}")
        S = np.asarray(self.phi_sensor)[:, : self.n_rigid]  # (2 sensors, rigid modes)
        qx = np.linalg.lstsq(S, d[:2], rcond=None)[0]
        qy = np.linalg.lstsq(S, d[2:], rcond=None)[0]
        x = np.zeros(self.n_states)
        x[: self.n_rigid] = qx
        x[self.n_modes : self.n_modes + self.n_rigid] = qy
        if not np.allclose(np.asarray(self.displacements(jnp.asarray(x))), d, rtol=1e-9, atol=1e-15):
            raise ValueError(f"x0: sensor displacements {d.tolist()} m are not reachable by a rigid-body position")
        return jnp.asarray(x)

    def control_current(self, u):
        """Eq. 5.85-5.93: the command ``u`` (4,) is the commanded control current of each axis
        (``z' = (2 IB (u - KF x) - z)/tau``), the current added to the coil pair around ``IB``, A."""
        return u

    @property
    def bias_current(self):
        """The bias current ``IB``, A (Model.m: 0.225 A)."""
        return jnp.asarray(self.IB)

    # ---- pseudo-outputs of the ADR (Eq. 5.102, 5.103) --------------------------------
    def CG(self, reading: str = "text", current_weight=0.0):
        """Pseudo-output of Gp, (4, n): ``zeta [Omega S1 (x) omega_f, S2 (x) omega_f, c I]`` (Eq. 5.102).

        Parameters
        ----------
        reading : ``"text"`` (Eq. 5.102 as printed) or ``"listing"`` (Flex_Damp.m ``cx``: the
            y-position signs of rows 1-4 flipped). The sign patterns multiply every flexible mode
            (columns ``n_rigid..nm``); for the thesis' nm = 4 this is exactly the printed matrix.
        current_weight : ``c``, weight of the current states (0 in Eq. 5.102 and Flex_Damp.m;
            1/400 in Flex_Damp20_ver.m, where ``cx = zeta [w cx1, cx2, eye(4)/400]``).
        """
        if reading not in ("text", "listing"):
            raise ValueError(f"CG reading must be 'text' or 'listing', got {reading!r}")
        S1, S2 = _sign_patterns(reading == "listing")
        nm = self.n_modes
        flex = jnp.where(jnp.arange(nm) >= self.n_rigid, self.frequencies, 0.0)
        pos = jnp.concatenate([jnp.outer(S1[:, 0], flex), jnp.outer(S1[:, 1], flex)], axis=1)
        vel = jnp.concatenate([jnp.outer(S2[:, 0], flex), jnp.outer(S2[:, 1], flex)], axis=1)
        cur = current_weight * jnp.eye(4)
        return self._pad_columns(self.zeta * jnp.concatenate([self.omega * pos, vel, cur], axis=1))

    def CH(self):
        """Output of Hp (Eq. 5.103, Flex_Damp.m ``cvprox``): sensor positions plus velocities, (4, n)."""
        nm = self.n_modes
        C = self.sensor_matrix()
        return C.at[:, 2 * nm:4 * nm].set(C[:, :2 * nm])

    # ---- the exact spectrum of the hysteretic shaft -----------------------------------
    def _viscous(self) -> "FlexShaftPlant":
        """This plant with ``internal_damping="viscous"`` and ``eta = 0``: the rotor's ``4 nm + 4``
        states without the hysteretic loss (``zeta`` kept)."""
        import dataclasses

        return dataclasses.replace(self, internal_damping="viscous", eta=0.0)

    def complex_stiffness_eigenvalues(self) -> np.ndarray:
        """Eigenvalues (1/s, numpy, concrete values) of the shaft with the hysteretic loss
        ``i eta omega_i^2 sign(w_rel)`` of each flexible mode's bending stiffness beside ``CI``
        (module docstring, "Hysteretic internal damping"), without Maxwell states.

        In ``z = qx + i qy`` (and the current states ``z_x + i z_y`` of each bearing) the linear
        model (levitation included) is ``z' = (P + i Q) z`` with ``P``, ``Q`` the x-x and y-x
        blocks of the real matrix of the ``4 nm + 4`` rotor states; per branch ``s = +-1`` the loss
        adds ``-i s h_i q_i`` to mode i's acceleration. Eq. 5.76/5.77 spin from +y to +x, i.e. at
        ``-Omega`` in ``z``, so the relative whirl of a root is ``Im lambda + Omega`` and a root of
        branch s is kept where ``s (Im lambda + Omega) > 0``
        (:func:`rotorjax.plants._maxwell.branch_roots`), with the conjugates. Shape
        ``(4 nm + 4,)`` except near a root's change of branch, where a root may be missing or
        doubled. ``ValueError`` if the loop is not isotropic (a levitation gain that couples x and
        y otherwise than a rotation)."""
        nm = self.n_modes
        A = np.asarray(self._viscous().linearise()[0], dtype=float)
        X = np.r_[0:nm, 2 * nm:3 * nm, [4 * nm, 4 * nm + 2]]
        Y = np.r_[nm:2 * nm, 3 * nm:4 * nm, [4 * nm + 1, 4 * nm + 3]]
        P, Q = A[np.ix_(X, X)], A[np.ix_(Y, X)]
        scale = max(np.max(np.abs(A)), 1.0)
        if not (np.allclose(A[np.ix_(Y, Y)], P, rtol=0, atol=1e-9 * scale)
                and np.allclose(A[np.ix_(X, Y)], -Q, rtol=0, atol=1e-9 * scale)):
            raise ValueError("flexshaft: the hysteretic shaft's exact spectrum needs an isotropic loop (the same "
                             "x-x and y-y blocks, opposite x-y and y-x blocks)")
        Ac = P + 1j * Q
        h = np.asarray(self.hysteretic_loss(), dtype=float)

        def branch(s):
            M = Ac.copy()
            M[nm + np.arange(nm), np.arange(nm)] -= 1j * s * h  # velocity rows, position columns
            return np.linalg.eigvals(M)

        return _maxwell.branch_roots(branch, -float(np.asarray(self.omega)), float(np.max(h, initial=0.0)))

    def exact_eigenvalues(self):
        """With ``internal_damping="hysteretic"``: :meth:`complex_stiffness_eigenvalues`, the model the
        Maxwell arms approximate; None with viscous damping (the linear part is exact)."""
        if self.internal_damping == "viscous":
            return None
        return self.complex_stiffness_eigenvalues()

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_rotor(
        cls,
        rotor,
        bearing_nodes: Sequence,
        sensor_nodes: Sequence,
        imbalances: Sequence = (),
        n_modes: int = 4,
        frequencies=None,
        design: bool = True,
        **params,
    ) -> "FlexShaftPlant":
        """Modal AMB plant of any FE rotor (:mod:`rotorjax.fem`).

        Parameters
        ----------
        rotor : :class:`rotorjax.fem.Rotor`. Its own bearings (if any) act as passive supports
            in the modes and in ``modal_damping``; with none the modes are free-free (Section 5.3).
            It must be isotropic (same shapes in x and y).
        bearing_nodes : (nb1, nb2), node indices or names of the two AMBs.
        sensor_nodes : (np1, np2), node indices or names of the position sensors.
        imbalances : sequence of ``(node, u [kg m], phase [rad])``; default one zero imbalance
            at the node midway between the bearings.
        n_modes : int, modes per plane (default 4: two rigid, two flexible for the thesis shaft).
        frequencies : optional (n_modes,) override of the natural frequencies (rad/s), e.g.
            Table 5.3's (0, 0, 39.6, 95.6); shapes and gamma stay the FE ones.
        design : design the levitation feedback ``KF`` now (:func:`levitation_gain`);
            otherwise ``KF = 0``.
        **params : scalar parameters (``PARAMETERS``), e.g. ``omega=150.0, zeta=0.01``.
        """
        from ..fem import planar_modes

        if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
            raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
        if len(bearing_nodes) != 2 or len(sensor_nodes) != 2:
            raise ValueError("bearing_nodes and sensor_nodes must each name exactly two nodes")
        if rotor.support_nodes or any(b.link is not None for b in rotor.bearings + rotor.bearing_tables):
            raise ValueError("the flexible-shaft plant has no support nodes or linked bearings (support_nodes, link); "
                             "their modes and Campbell diagram are in rotorjax.fem")
        if not rotor.is_isotropic():
            raise ValueError("the flexible-shaft plant needs an isotropic rotor (kxx == kyy, cxx == cyy)")
        idx_b = [rotor.node_index(n) for n in bearing_nodes]
        idx_p = [rotor.node_index(n) for n in sensor_nodes]
        if idx_b[0] == idx_b[1]:
            raise ValueError("the two AMBs must be at different nodes")
        n_dof = 2 * rotor.n_nodes - len(rotor.massless_dofs())
        if n_modes > n_dof:
            raise ValueError(f"n_modes = {n_modes} exceeds the {n_dof} modes of this rotor")
        modes = planar_modes(rotor, n_modes, plane="x", supports=True)
        if not imbalances:
            imbalances = (((idx_b[0] + idx_b[1]) // 2, 0.0, 0.0),)
        phi_imb, imb_u, imb_ph = [], [], []
        for item in imbalances:
            if len(item) != 3:
                raise ValueError(f"an imbalance is (node, u [kg m], phase [rad]), got {item!r}")
            node, mag, ph = item
            phi_imb.append(np.asarray(modes.phi)[rotor.node_index(node)])
            imb_u.append(float(mag))
            imb_ph.append(float(ph))
        freqs = np.asarray(modes.omega, dtype=float)
        if frequencies is not None:
            freqs = np.asarray(frequencies, dtype=float).reshape(-1)
            if freqs.shape != (n_modes,):
                raise ValueError(f"frequencies must have {n_modes} entries, got {freqs.shape[0]}")
        if np.any(freqs < 0):
            raise ValueError("negative natural frequencies (statically unstable supports) are not supported")
        _, _, C, _ = rotor.planar_matrices("x", True)
        shapes = np.asarray(modes.shapes)
        damping = shapes.T @ np.asarray(C) @ shapes
        phi = np.asarray(modes.phi)
        u0 = params.pop("u", imb_u[0])
        ph0 = params.pop("phase", imb_ph[0])
        plant = cls(
            frequencies=jnp.asarray(freqs),
            gamma=jnp.asarray(modes.gamma),
            phi_bearing=jnp.asarray(phi[idx_b]),
            phi_sensor=jnp.asarray(phi[idx_p]),
            phi_imbalance=jnp.asarray(np.stack(phi_imb)),
            imbalance_u=jnp.asarray(imb_u),
            imbalance_phase=jnp.asarray(imb_ph),
            modal_damping=jnp.asarray(damping),
            KF=jnp.zeros((4, 4 * n_modes + 4)),
            n_rigid=int(modes.n_rigid),
            u=float(u0),
            phase=float(ph0),
            **{k: float(v) for k, v in params.items()},
        )
        return with_levitation(plant) if design else plant

    # ---- linear models used by the designs ---------------------------------------------
    def bare_matrices(self, zeta=None):
        """``(A, B)`` of the plant without levitation feedback (Eq. 5.97/5.98; 5.99/5.100), numpy.

        ``zeta = 0`` gives Model.m's ``a1`` (no internal damping: with hysteretic damping also
        ``eta = 0``, the arms unloaded), ``zeta = self.zeta`` (default) its ``ac``; both of
        ``n_states``.
        """
        p = eqx.tree_at(lambda q: q.levitation, self, 0.0)
        if zeta is not None:
            p = eqx.tree_at(lambda q: q.zeta, p, float(zeta))
            if float(zeta) == 0.0:
                p = eqx.tree_at(lambda q: q.eta, p, 0.0)
        A, B = p.linearise()
        return np.asarray(A), np.asarray(B)


def levitation_gain(plant: FlexShaftPlant, zero_currents: bool = True) -> np.ndarray:
    """Flex_Damp.m's levitation feedback ``KF`` (Eq. 5.101), (4, 4 nm + 4).

    Flex_Damp.m mirrors the unstable eigenvalues of the model without internal damping
    (``a1``, Eq. 5.97) into the left half plane and places them with MATLAB's ``place`` on
    ``(a1, b1)``; then it zeroes the current-state columns (``Kc(1:4, 4nm+1:4nm+4) = 0``).
    With four inputs many gains place those poles, and they come in near-repeated pairs
    (-32.150 +- 0.013j 1/s under ``fe``), so ``place``'s iteration (KNV) ends on a gain that
    follows the rounding of the linear algebra: 5.7 % apart between two BLAS kernels of one CPU.
    ``KF`` here places the same poles with the unique minimum-energy gain
    (:func:`rotorjax.controllers.min_energy_mirror_design`), then zeroes the current columns
    as the listing does. Designed at ``plant.omega``, on the rotor's ``4 nm + 4`` states (with
    hysteretic damping without the loss and the arms: ``KF`` acts on the rotor's states).
    """
    from ..controllers import min_energy_mirror_design

    A, B = plant._viscous().bare_matrices(zeta=0.0)  # the rotor's 4 nm + 4 states
    K = min_energy_mirror_design(A, B)
    if zero_currents:
        K[:, 4 * plant.n_modes:] = 0.0
    return K


def with_levitation(plant: FlexShaftPlant) -> FlexShaftPlant:
    """``plant`` with ``KF`` designed at its own speed by :func:`levitation_gain`."""
    return eqx.tree_at(lambda p: p.KF, plant, jnp.asarray(levitation_gain(plant)))
