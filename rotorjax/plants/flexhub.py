"""Rigid shaft on two AMBs carrying a rim on a flexible hub (Section 5.2, Eq. 5.21-5.49).

Coordinates (fixed frame, m): shaft ``xS, yS``, rim ``xR, yR``; state
``q = (xS, yS, xR, yR, xS', yS', xR', yR')`` (Eq. 5.47/5.48 ordering, m and m/s).

Hub. The hub stiffness acts between rim and shaft (Eq. 5.22, 5.28-5.31); its
damping acts in the frame rotating with the rotor (Eq. 5.23), which, expressed
in the fixed frame (Eq. 5.25/5.26), gives the force on the rim

    f_R = -R(t)^T diag(cHX, cHY) R(t) (d' + Omega J d),   d = r_R - r_S,
    R(t) = [[cos Omega t, sin Omega t], [-sin Omega t, cos Omega t]],  J = [[0, 1], [-1, 0]],

and ``-f_R`` on the shaft: Eq. 5.32-5.36 (the general anisotropic hub,
time-periodic coefficients at 2 Omega; ``form="anisotropic"``). With
``cHX = cHY = cH`` and ``kHX = kHY = kH`` this reduces to the isotropic
Eq. 5.37-5.40 (``form="isotropic"``, the model the thesis simulates), whose
cross-coupled ``Omega cH`` terms destabilise the rotor at supercritical speed
(Figure 5.5). Anisotropy is given as half-differences:
``kHX = kH + dkH``, ``kHY = kH - dkH``, ``cHX = cH + dcH``, ``cHY = cH - dcH``.

Frame of the anisotropy (``aniso_frame``, form="anisotropic"). With ``K = diag(kHX, kHY)``,
``C = diag(cHX, cHY)`` the force on the rim is

    thesis   (Eq. 5.22, 5.23 as printed):  f_R = -K d - R^T C R (d' + Omega J d)
    rotating (a hub anisotropic in itself): f_R = -R^T K R d - R^T C R (d' + Omega J d)
    fixed    (anisotropy fixed in space):   f_R = -K d - C (d' + Omega J d)

``d' + Omega J d = R^T d/dt (R d)`` is the hub's deformation rate in the rotating frame written in
fixed axes, so the damping stays internal (rotating) damping in every frame and each reduces to
Eq. 5.37-5.40 when the hub is isotropic. ``fixed`` has constant coefficients. ``rotating`` has
coefficients periodic at 2 Omega in the fixed frame, but in the frame of the rotor, ``rho = R r``
for shaft and rim (positions and velocities alike, ``z = P(t) x``, ``P = diag(R, R, R, R)
= expm(S t)``, ``S = Omega diag(J, J, J, J)``), it is time-invariant:

    mR (rho_R'' - 2 Omega J rho_R' - Omega^2 rho_R) = -K delta - C delta',   delta = rho_R - rho_S,
    mS (rho_S'' - 2 Omega J rho_S' - Omega^2 rho_S) = 2 (Kx rho_S + Ki (Kp rho_S + Kd (rho_S'
        - Omega J rho_S) - R u)) + K delta + C delta',

(the isotropic bearings' damping becomes circulatory there); its matrix in ``z`` is ``A(0) + S``
(:meth:`invariant_frame`). ``thesis`` mixes the frames and is periodic in both (Floquet theory,
:mod:`rotorjax.floquet`).

Hysteretic hub (``internal_damping="hysteretic"``, loss factor ``eta``; default ``"viscous"``, the
thesis' model exactly; isotropic hub). The hub's stiffness ``kH`` with its rotating damping ``cH``
is a real rotating elastic element, so the loss factor belongs to it: beside ``cH`` (set ``cH = 0``
for a purely hysteretic hub) the hub has the complex stiffness ``kH (1 + i eta sign(w_rel))`` in the
rotating frame, ``w_rel = w - Omega`` the whirl frequency of the deformation ``d`` relative to the
rotation; its elastic part is ``kH`` itself, so the element adds the loss ``h = eta kH`` and no
storage. In ``z = x + i y`` (shaft ``zS``, rim ``zR``, ``d = zR - zS``) a free whirl
``(zS, zR) e^{lambda t}`` solves, per branch ``s = sign(Im lambda - Omega) = +-1``,

    mS lambda^2 zS + (cb lambda + kb) zS - (cH lambda + kc) d = 0,
    mR lambda^2 zR + (cH lambda + kc) d = 0,     kc = kH - i Omega cH + i h s,

``kb = -2 (Kx + Ki Kp)``, ``cb = -2 Ki Kd`` (both bearings): a quadratic eigenproblem of size 2
per branch, of whose 4 roots those whose whirl has that sign relative to the rotation are kept
(:meth:`FlexHubPlant.exact_eigenvalues`, what ``rotorjax stability`` reports).

In the time domain the element is the causal approximation of :mod:`rotorjax.plants._maxwell`
(as the Jeffcott rotor's): a relaxed spring ``k0 = eta kH g0 < 0`` and ``maxwell_elements``
Maxwell arms ``k_j = eta kH g_j`` on ``d``, fitted to the loss ``h`` over ``band`` x ``omega_H`` of
relative frequency with no storage at ``omega_H``, the lower natural frequency of the undamped hub
at rest (:attr:`FlexHubPlant.hub_frequency`, 54.35 rad/s at Table 5.2's values: the whirl at rest
of the mode the hub's internal damping destabilises). The arms' fixed-frame forces obey the
time-invariant ``F_j' = k_j (d' - i Omega d) - F_j / tau_j + i Omega F_j`` and the rim feels
``-k0 d - sum_j F_j`` (the shaft the opposite); the states ``(F_jx, F_jy)``, N, follow the 8 of the
rotor. In the anisotropic forms the arms would not be time-invariant in any one frame with the
hub's own anisotropy: ``eta != 0`` needs ``form="isotropic"``.

Bearings. Two identical AMBs (rigid shaft, imbalance at midspan), each with
the linear force law of Eq. 3.1/5.44 in the sign convention of Eq. 5.6/5.7 and
5.45: force on the shaft ``Kx xS + Ki i`` per bearing (``Kx > 0`` is the
negative stiffness of an AMB), PD levitation current ``ic = Kp xS + Kd xS'``.

Nonlinear bearings (``bearing="nonlinear"``; default ``"linear"``, Eq. 5.44). Each bearing axis is
a differential pair of electromagnets with the bias ``IB`` (:data:`BIAS_CURRENT`) pulling with
Eq. 3.2, ``F = k ((IB + i)^2 / (d - x)^2 - (IB - i)^2 / (d + x)^2)``, the pair whose derivatives at
the centre are the plant's ``Kx``, ``Ki`` (``d = IB Ki / Kx``, ``k = Ki d^2 / (4 IB)``:
:func:`rotorjax._amb_law.pair_from_stiffness`; 2.0000 mm at Table 5.2's values). The coil current
``i = ic - u`` is limited so that both coil currents ``IB +- i`` stay in ``[0, i_max]``
(:func:`rotorjax.amb.limit_current`). No amplifier dynamics (no slew limit). The ``clearance`` may
not exceed ``d``, where the force is singular (``ValueError``). With the
``thesis_code`` preset's Kx = 10 N/m the derived gap is 1.1 m: that preset's Kx is not a coil's.

Controller input. ``u`` (shape (2,), A) is the ADR command current, entering as
the thesis' input matrix Eq. 5.49, ``B = [0; -2 Ki/mS I; 0]``: coil current
``i = ic - u``. flexhub10.m computes ``i_cx = PD + Gp e + Hp phi`` and applies
``-2 (Kd x + Kc i_cx)`` (its own force sign), which is exactly this input
matrix. With it, Eq. 5.63 holds as printed: ``Cx B = 2 Ki/mS I = 92.57 I``.

Imbalance (Eq. 5.41/5.42): force ``u_scale u Omega^2 (cos, sin)(w_s t + phase)``
on the shaft, ``u`` in kg m, ``w_s = freq_factor Omega``. The thesis preset:
``u_scale = 1``, ``freq_factor = 1`` (Eq. 5.41 swaps sin/cos against Eq. 5.5;
only a phase). flexhub10.m adds ``w^2 imb cos(2 pi wd t)`` to the force of each
of the two bearings and applies it with the bearings' sign: ``u_scale = 2``,
``freq_factor = 2 pi``, ``phase = pi``.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from .._amb_law import check_clearance, pair_force, pair_from_stiffness
from ..amb import limit_current
from . import _maxwell
from ._base import AbstractPlant
from ._capabilities import (HasCoils, HasImbalance, HasLevitationCommand, HasLevitationLoop, HasRetainerStations,
                            HasStateGuess)
from ._flexhub_table import DISPLACEMENT_LABELS as _DISPLACEMENT_LABELS
from ._flexhub_table import OPTIONS as _OPTIONS
from ._flexhub_table import PARAMETERS as _PARAMETERS
from ._params import ParamSpec, defaults, with_parameters

_DEFAULTS = defaults(_PARAMETERS)

BIAS_CURRENT = 1.0
"""Bias current ib at which Kx, Ki are linearised, A (Table 5.2, the listings)."""
MAXWELL_ELEMENTS = 6
"""Maxwell arms of the hysteretic hub's time-domain approximation (default)."""
MAXWELL_BAND = (0.1, 10.0)
"""Band of relative (rotating-frame) frequency, in units of ``omega_H``
(:attr:`FlexHubPlant.hub_frequency`), where the arms hold the loss ``eta kH`` (default)."""

_FORMS = _OPTIONS["form"]
_BEARINGS = _OPTIONS["bearing"]
_FRAMES = _OPTIONS["aniso_frame"]
_DAMPING = _OPTIONS["internal_damping"]


class FlexHubPlant(AbstractPlant, HasImbalance, HasRetainerStations, HasCoils, HasLevitationCommand,
                   HasStateGuess, HasLevitationLoop):
    """Shaft + rim on a flexible hub, two PD-levitated linear AMBs (Eq. 5.21-5.49).

    All numeric fields are floats or 0-d arrays (vmappable), SI units.

    The scalar fields are the rows of ``PARAMETERS`` (``rotorjax params flexhub``; the parameter
    tables of the API page): each default is written there once. ``uR`` (not in the thesis) puts the
    force ``uR Omega^2 (cos, sin)(w_s t + phaseR)`` on the rim. ``dkH``, ``dcH`` need
    ``form="anisotropic"``; ``eta`` needs ``internal_damping="hysteretic"`` and, when nonzero,
    ``form="isotropic"``; ``i_max`` ``bearing="nonlinear"``.

    Parameters
    ----------
    bearing : ``"linear"`` (Eq. 5.44, the thesis) or ``"nonlinear"`` (coil pairs with bias
        currents and current limits, module docstring). Static.
    form : ``"isotropic"`` (Eq. 5.37-5.40; requires dkH = dcH = 0) or
        ``"anisotropic"`` (Eq. 5.32-5.36, time-periodic). Static.
    aniso_frame : frame of the hub's anisotropy with ``form="anisotropic"`` (module docstring):
        ``"thesis"`` (Eq. 5.22/5.23 as printed, the default), ``"rotating"`` (stiffness and
        damping anisotropy in the hub) or ``"fixed"`` (both in the fixed frame). Static.
    internal_damping : ``"viscous"`` (``cH`` alone, Eq. 5.23; 8 states) or ``"hysteretic"`` (``cH``
        and the loss ``eta kH``: a relaxed spring and Maxwell arms in the time domain,
        ``8 + 2 maxwell_elements`` states; the complex stiffness for stability). Static.
    maxwell_elements : number of Maxwell arms (6). Static.
    band : ``(lo, hi)`` relative frequency band of the fit, units of ``omega_H`` ((0.1, 10)). Static.
    """
    __doc__ = with_parameters(__doc__, _PARAMETERS)

    mS: Float[Array, ""] = _DEFAULTS["mS"]
    mR: Float[Array, ""] = _DEFAULTS["mR"]
    kH: Float[Array, ""] = _DEFAULTS["kH"]
    cH: Float[Array, ""] = _DEFAULTS["cH"]
    dkH: Float[Array, ""] = _DEFAULTS["dkH"]
    dcH: Float[Array, ""] = _DEFAULTS["dcH"]
    eta: Float[Array, ""] = _DEFAULTS["eta"]
    Kx: Float[Array, ""] = _DEFAULTS["Kx"]
    Ki: Float[Array, ""] = _DEFAULTS["Ki"]
    Kp: Float[Array, ""] = _DEFAULTS["Kp"]
    Kd: Float[Array, ""] = _DEFAULTS["Kd"]
    omega: Float[Array, ""] = _DEFAULTS["omega"]
    u: Float[Array, ""] = _DEFAULTS["u"]
    u_scale: Float[Array, ""] = _DEFAULTS["u_scale"]
    phase: Float[Array, ""] = _DEFAULTS["phase"]
    freq_factor: Float[Array, ""] = _DEFAULTS["freq_factor"]
    uR: Float[Array, ""] = _DEFAULTS["uR"]
    phaseR: Float[Array, ""] = _DEFAULTS["phaseR"]
    clearance: Float[Array, ""] = _DEFAULTS["clearance"]
    i_max: Float[Array, ""] = _DEFAULTS["i_max"]
    form: str = eqx.field(static=True, default=_OPTIONS["form"][0])
    bearing: str = eqx.field(static=True, default=_OPTIONS["bearing"][0])
    aniso_frame: str = eqx.field(static=True, default=_OPTIONS["aniso_frame"][0])
    internal_damping: str = eqx.field(static=True, default=_OPTIONS["internal_damping"][0])
    maxwell_elements: int = eqx.field(static=True, default=MAXWELL_ELEMENTS)
    band: tuple[float, float] = eqx.field(static=True, default=MAXWELL_BAND)

    PARAMETER_LABEL: ClassVar[str] = "flexhub"
    n_inputs: ClassVar[int] = 2
    displacement_labels: ClassVar[tuple[str, ...]] = _DISPLACEMENT_LABELS
    plot_labels: ClassVar[tuple[str, ...]] = ("shaft X", "rim X")  # Figures 6.8-6.20
    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = _PARAMETERS
    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = _OPTIONS

    def __check_init__(self):
        if self.bearing not in _BEARINGS:
            raise ValueError(f"flexhub bearing must be one of {', '.join(_BEARINGS)}, got {self.bearing!r}")
        if self.bearing == "linear" and not isinstance(self.i_max, Tracer) \
                and np.isfinite(float(np.asarray(self.i_max))):
            raise ValueError("flexhub parameter i_max needs bearing='nonlinear' (the linear bearing has no coils)")
        if self.form not in _FORMS:
            raise ValueError(f"flexhub form must be one of {', '.join(_FORMS)}, got {self.form!r}")
        if self.aniso_frame not in _FRAMES:
            raise ValueError(f"flexhub aniso_frame must be one of {', '.join(_FRAMES)}, got {self.aniso_frame!r}")
        if self.form == "isotropic" and self.aniso_frame != _FRAMES[0]:
            raise ValueError(f"flexhub aniso_frame={self.aniso_frame!r} needs form='anisotropic' (the isotropic hub "
                             "has no frame of anisotropy)")
        self.check_parameters()
        if self.bearing == "nonlinear" and not any(isinstance(v, Tracer) for v in (self.clearance, self.Kx, self.Ki)):
            check_clearance("flexhub", self.clearance, pair_from_stiffness(self.Kx, self.Ki, BIAS_CURRENT)[0],
                            "d = IB Ki / Kx")
        if self.form == "isotropic":
            for name in ("dkH", "dcH"):
                v = getattr(self, name)
                if not isinstance(v, Tracer) and float(np.asarray(v)) != 0.0:
                    raise ValueError(f"flexhub parameter {name} != 0 needs form='anisotropic' (Eq. 5.32-5.36)")
        self._check_internal_damping()

    def _check_internal_damping(self):
        """The hysteretic hub's options and parameters (module docstring); ValueError naming the problem."""
        if self.internal_damping not in _DAMPING:
            raise ValueError(f"flexhub internal_damping must be one of {', '.join(_DAMPING)}, "
                             f"got {self.internal_damping!r}")
        _maxwell.check_arms("flexhub", self.maxwell_elements, self.band)
        if isinstance(self.eta, Tracer):
            return
        eta = float(np.asarray(self.eta))
        if self.internal_damping == "viscous":
            if eta != 0.0:
                raise ValueError("flexhub parameter eta != 0 needs internal_damping='hysteretic'")
            return
        if self.form != "isotropic" and eta != 0.0:
            raise ValueError("flexhub: internal_damping='hysteretic' with eta != 0 needs form='isotropic' (the "
                             "Maxwell arms are time-invariant only in the isotropic hub)")
        g0 = _maxwell.passive_relaxed_weight("flexhub", self.maxwell_elements, self.band, "omega_H")
        vals = [self.kH, self.Kx, self.Ki, self.Kp]
        if not any(isinstance(v, Tracer) for v in vals):
            kH, Kx, Ki, Kp = (float(np.asarray(v)) for v in vals)
            if -2.0 * (Kx + Ki * Kp) <= 0.0:
                raise ValueError("flexhub: internal_damping='hysteretic' needs levitating bearings, -2 (Kx + Ki Kp) "
                                 "> 0 (the Maxwell arms are fitted around the hub's natural frequency)")
            if eta > 0.0 and kH * (1.0 + eta * g0) <= 0.0:
                raise ValueError(f"flexhub: with eta = {eta:g} the hysteretic hub's relaxed spring "
                                 f"({eta * kH * g0:.6g} N/m) leaves the hub no static stiffness; lower eta or "
                                 "narrow the band")

    @property
    def n_states(self) -> int:
        """8 (shaft and rim positions and velocities), plus two per Maxwell arm with
        ``internal_damping="hysteretic"``."""
        return 8 + (2 * self.maxwell_elements if self.internal_damping == "hysteretic" else 0)

    def _pad(self, v):
        """``v`` (8,) followed by zeros on the Maxwell arms' states, shape (n_states,)."""
        if self.n_states == 8:
            return v
        return jnp.concatenate([v, jnp.zeros(self.n_states - 8, dtype=v.dtype)])

    @property
    def hub_frequency(self):
        """``omega_H``, rad/s: the lower natural frequency of the undamped, non-rotating hub on the
        levitated shaft, the root of ``mS mR w^4 - (mS kH + mR (kb + kH)) w^2 + kb kH = 0``,
        ``kb = -2 (Kx + Ki Kp)`` (NaN if the bearings do not levitate): the reference frequency of
        the hysteretic hub's Maxwell fit (module docstring). Traceable."""
        kb = self.bearing_stiffness
        a = (kb + self.kH) / self.mS + self.kH / self.mR
        b = kb * self.kH / (self.mS * self.mR)
        return jnp.sqrt(2.0 * b / (a + jnp.sqrt(a * a - 4.0 * b)))

    def maxwell_arms(self):
        """``(k_j, tau_j)`` of the hysteretic hub's Maxwell arms, N/m and s, shapes
        (maxwell_elements,): ``eta kH g_j`` and ``tau_hat_j / omega_H`` of
        :func:`rotorjax.plants._maxwell.fit_weights` (loss ``eta kH`` over ``band`` x ``omega_H``).
        Traceable."""
        tau_hat, _, g = _maxwell.fit_weights(self.maxwell_elements, self.band)
        return self.eta * self.kH * jnp.asarray(g), jnp.asarray(tau_hat) / self.hub_frequency

    @property
    def relaxed_stiffness(self):
        """``k0 = eta kH g0``, N/m (negative): the hysteretic hub's relaxed spring, which makes the
        element's storage zero at the relative frequency ``omega_H`` (:mod:`rotorjax.plants._maxwell`)."""
        return self.eta * self.kH * _maxwell.fit_weights(self.maxwell_elements, self.band)[1]

    # ---- pieces ---------------------------------------------------------------
    def pd_current(self, x):
        """PD levitation current ``ic = Kp xS + Kd xS'`` (Eq. 5.45), shape (2,), A."""
        return self.Kp * x[0:2] + self.Kd * x[4:6]

    def bearing_force(self, x, u):
        """Total force of the two AMBs on the shaft, shape (2,), N: ``2 (Kx r_S + Ki (ic - u))``
        (Eq. 5.44), with ``bearing="nonlinear"`` twice the coil pairs' force at the limited current
        ``ic - u`` (module docstring)."""
        i = self.pd_current(x) - u
        if self.bearing == "linear":
            return 2.0 * (self.Kx * x[0:2] + self.Ki * i)
        d, k = pair_from_stiffness(self.Kx, self.Ki, BIAS_CURRENT)
        return 2.0 * pair_force(k, BIAS_CURRENT, d, x[0:2], limit_current(i, BIAS_CURRENT, self.i_max)[0])

    def coil_currents(self, x, u):
        """With ``bearing="nonlinear"``: the coil currents ``(IB + i, IB - i)`` per axis of each of
        the two identical bearings, A, shape (2, 2), and per axis whether the limit clipped ``i``
        (shape (2,), bool). ``ValueError`` with the linear bearing."""
        if self.bearing != "nonlinear":
            raise ValueError("flexhub: coil currents need bearing='nonlinear' (the linear bearing has no coils)")
        i, limited = limit_current(self.pd_current(x) - u, BIAS_CURRENT, self.i_max)
        return jnp.stack([BIAS_CURRENT + i, BIAS_CURRENT - i]), limited

    def hub_force_on_rim(self, t, x):
        """Hub spring + damper force on the rim (fixed frame), shape (2,), N.

        Isotropic: Eq. 5.39/5.40. Anisotropic, ``aniso_frame="thesis"``: Eq. 5.30/5.31 with Q3, Q4
        of Eq. 5.35/5.36; ``"rotating"``: stiffness ``R^T K R`` as well; ``"fixed"``: damping ``C``
        without the rotation as well (module docstring). With ``internal_damping="hysteretic"`` also
        the relaxed spring's and the Maxwell arms' force ``-(k0 d + sum_j F_j)``.
        """
        f = self._hub_viscoelastic_force(t, x)
        if self.internal_damping == "viscous":
            return f
        F = x[8:].reshape(self.maxwell_elements, 2)
        return f - self.relaxed_stiffness * (x[2:4] - x[0:2]) - jnp.sum(F, axis=0)

    def _hub_viscoelastic_force(self, t, x):
        """The hub's spring and viscous damper force on the rim (Eq. 5.30-5.40), shape (2,), N."""
        d = x[2:4] - x[0:2]
        dv = x[6:8] - x[4:6]
        w = self.omega
        jd = jnp.stack([d[1], -d[0]])  # J d
        if self.form == "isotropic":
            return -self.kH * d - self.cH * (dv + w * jd)
        cX, cY = self.cH + self.dcH, self.cH - self.dcH
        kX, kY = self.kH + self.dkH, self.kH - self.dkH
        rate = dv + w * jd
        if self.aniso_frame == "fixed":
            return -jnp.stack([kX * d[0], kY * d[1]]) - jnp.stack([cX * rate[0], cY * rate[1]])
        c, s = jnp.cos(w * t), jnp.sin(w * t)

        def turned(aX, aY):  # R^T diag(aX, aY) R
            return jnp.array([[aX * c**2 + aY * s**2, (aX - aY) * s * c], [(aX - aY) * s * c, aX * s**2 + aY * c**2]])

        stiff = turned(kX, kY) @ d if self.aniso_frame == "rotating" else jnp.stack([kX * d[0], kY * d[1]])
        return -stiff - turned(cX, cY) @ rate

    # ---- AbstractPlant ----------------------------------------------------------
    def default_state(self):
        """flexhub10.m: shaft at (1.5e-3, -1.0e-3) m, rim at the origin, at rest, shape (n_states,)
        (the Maxwell arms unloaded)."""
        return jnp.zeros(self.n_states).at[0].set(1.5e-3).at[1].set(-1.0e-3)

    def _time_invariant(self) -> bool:
        return self.form == "isotropic" or self.aniso_frame == "fixed"

    @property
    def is_linear(self) -> bool:
        """Linear time-invariant in the isotropic form and with ``aniso_frame="fixed"`` (linear
        bearings); otherwise the anisotropy rotates with the shaft (Eq. 5.35/5.36) and A depends on t."""
        return self._time_invariant() and self.bearing == "linear"

    def period(self):
        """``pi / Omega`` (s) with ``aniso_frame`` ``"thesis"`` or ``"rotating"``: the rotating
        anisotropy's coefficients (Eq. 5.35/5.36) vary as ``cos 2 Omega t``, ``sin 2 Omega t``
        (infinite at Omega = 0, where they are constant); None (time-invariant) in the isotropic
        form and with ``"fixed"``. In ``"thesis"`` the stiffness anisotropy (Eq. 5.22, 5.28-5.31:
        kHX, kHY in the fixed frame) alone keeps the coefficients constant."""
        return None if self._time_invariant() else jnp.pi / self.omega

    def invariant_frame(self):
        """With ``aniso_frame="rotating"``: ``S = Omega diag(J, ..., J)`` (n_states, n_states), 1/s,
        the generator of the rotor's frame ``z = expm(S t) x`` (``R(t)`` on each of the shaft's and
        rim's position and velocity pairs, and on the Maxwell arms' forces), where the loop matrix is
        the constant ``A(0) + S`` (module docstring). None in the other forms (``"thesis"`` has no
        such frame)."""
        if self.form == "isotropic" or self.aniso_frame != "rotating":
            return None
        J = jnp.array([[0.0, 1.0], [-1.0, 0.0]])
        return jnp.kron(jnp.eye(self.n_states // 2), J) * self.omega

    def free_dynamics(self, t, x, u):
        """Eq. 5.37-5.40 (or 5.28-5.36) with Eq. 5.44/5.45 and the input of Eq. 5.49; with
        hysteretic damping also the Maxwell arms' forces and their rates (module docstring)."""
        fR = self.hub_force_on_rim(t, x)
        aS = (self.bearing_force(x, u) - fR) / self.mS
        aR = fR / self.mR
        rotor = jnp.concatenate([x[4:8], aS, aR])
        if self.internal_damping == "viscous":
            return rotor
        k, tau = self.maxwell_arms()
        F = x[8:].reshape(self.maxwell_elements, 2)
        d, dv, w = x[2:4] - x[0:2], x[6:8] - x[4:6], self.omega
        dFx = k * (dv[0] + w * d[1]) - F[:, 0] / tau - w * F[:, 1]
        dFy = k * (dv[1] - w * d[0]) - F[:, 1] / tau + w * F[:, 0]
        return jnp.concatenate([rotor, jnp.stack([dFx, dFy], axis=1).reshape(-1)])

    def forcing(self, t):
        """Imbalance acceleration of the shaft, Eq. 5.41/5.42 divided by mS, and of the rim's own
        imbalance ``uR`` divided by mR, shape (n_states,) (zero on the Maxwell arms' states), m/s^2."""
        arg = self.synchronous_frequency * t + self.phase
        amp = self.u_scale * self.u * self.omega**2 / self.mS
        argR = self.synchronous_frequency * t + self.phaseR
        ampR = self.uR * self.omega**2 / self.mR
        z = jnp.zeros_like(arg)
        return self._pad(jnp.stack([z, z, z, z, amp * jnp.cos(arg), amp * jnp.sin(arg), ampR * jnp.cos(argR),
                                    ampR * jnp.sin(argR)]))

    def imbalance_forcing(self, angle, speed, acceleration):
        """Imbalance acceleration of the shaft at the rotor angle ``angle`` (rad), speed ``speed``
        (rad/s) and angular acceleration ``acceleration`` (rad/s^2): Eq. 5.41/5.42 / mS with the
        tangential term, ``u_scale u / mS (speed^2 cos + acceleration sin, speed^2 sin -
        acceleration cos)(angle + phase)``, and the rim's ``uR / mR (...)(angle + phaseR)`` likewise,
        shape (n_states,) (zero on the Maxwell arms' states). :meth:`forcing` is this at ``(w_s t, omega, 0)``."""
        arg = angle + self.phase
        c, s = jnp.cos(arg), jnp.sin(arg)
        cR, sR = jnp.cos(angle + self.phaseR), jnp.sin(angle + self.phaseR)
        w2 = speed**2
        k = self.u_scale * self.u / self.mS
        kR = self.uR / self.mR
        z = jnp.zeros_like(arg)
        return self._pad(jnp.stack([z, z, z, z, k * (w2 * c + acceleration * s), k * (w2 * s - acceleration * c),
                                    kR * (w2 * cR + acceleration * sR), kR * (w2 * sR - acceleration * cR)]))

    def levitation_loop(self, t=0.0):
        """The PD loop of Eq. 5.45 split at the controller: the PD current ``ic`` per axis ``(x, y)``
        (A, the same in both bearings) enters ``(xS'', yS'')`` as ``2 Ki ic / mS`` (Eq. 5.44), and
        ``ic = Kp xS + Kd xS'`` is ``-K_P q`` with ``K_P = -[Kp I, 0, Kd I, 0]`` (zero on the Maxwell arms'
        states); ``A_P`` is the
        linear part with ``Kp = Kd = 0`` (:meth:`rotorjax.HasLevitationLoop.levitation_loop`)."""
        n = self.n_states
        A, _ = self.linearise(t)
        dtype = jnp.result_type(A)
        b = 2.0 * self.Ki / self.mS
        B = jnp.zeros((n, 2), dtype=dtype).at[4, 0].set(b).at[5, 1].set(b)
        K = jnp.zeros((2, n), dtype=dtype).at[0, 0].set(-self.Kp).at[1, 1].set(-self.Kp)
        K = K.at[0, 4].set(-self.Kd).at[1, 5].set(-self.Kd)
        return A + B @ K, B, K, ("x", "y")

    def kinematic_pairs(self):
        """Positions ``(xS, yS, xR, yR)`` = state 0..3; their velocities = state 4..7."""
        return (0, 1, 2, 3), (4, 5, 6, 7)

    def displacements(self, x):
        """``(xS, yS, xR, yR)``, m."""
        return x[0:4]

    def retainer_pairs(self):
        """The shaft ``(xS, yS)``: displacement signals 0, 1 (the retainer sits at the bearings of
        the rigid shaft; :class:`rotorjax.Retainer`)."""
        return ((0, 1),)

    def station_force_matrix(self):
        """``G`` (n_states, 4): a force (N) on the shaft adds ``f / mS`` to ``(xS'', yS'')``, on the rim
        ``f / mR`` to ``(xR'', yR'')`` (Eq. 5.37-5.40 divided by the masses); zero on the Maxwell arms' states."""
        dtype = jnp.result_type(self.mS, self.mR, float)
        G = jnp.zeros((self.n_states, 4), dtype=dtype)
        G = G.at[4, 0].set(1.0 / self.mS).at[5, 1].set(1.0 / self.mS)
        return G.at[6, 2].set(1.0 / self.mR).at[7, 3].set(1.0 / self.mR)

    def spin_sense(self):
        """+1: the hub damping ``-cH (d' + Omega J d)`` (Eq. 5.39/5.40) is that of a spin about +z."""
        return 1.0

    @property
    def synchronous_frequency(self):
        return self.freq_factor * self.omega

    # ---- outputs used by the observer and the ADR ---------------------------------
    @staticmethod
    def measured_output_matrix():
        """``C`` of Eq. 5.50: shaft positions and velocities, shape (4, 8) (the rotor's 8 states; the
        hysteretic hub's Maxwell arms' states follow them)."""
        C = np.zeros((4, 8))
        C[0, 0] = C[1, 1] = C[2, 4] = C[3, 5] = 1.0
        return C

    def levitation_command(self, x):
        """The PD current in input units (``B`` of Eq. 5.49), ``-ic``, shape (2,), A.

        flexhub10.m feeds its observer the whole coil current, PD part included;
        in input units that is ``u + levitation_command(x)``.
        """
        return -self.pd_current(x)

    def control_current(self, u):
        """Eq. 5.49: the command is a current, coil current ``i = ic - u`` per bearing; the
        controller's share is ``-u``, A, shape (2,)."""
        return -u

    @property
    def bias_current(self):
        """1 A: the bias ib at which Kx, Ki are linearised (:data:`BIAS_CURRENT`)."""
        return jnp.asarray(BIAS_CURRENT)

    def state_guess(self, y):
        """State with the rim at the shaft's position and velocity, from ``y = (xS, yS, xS', yS')``,
        shape (n_states,) (the Maxwell arms unloaded)."""
        return self._pad(jnp.concatenate([y[0:2], y[0:2], y[2:4], y[2:4]]))

    # ---- closed forms used by tests and docs -------------------------------------
    @property
    def bearing_stiffness(self):
        """Net levitation stiffness of both bearings, ``-2 (Kx + Ki Kp)``, N/m."""
        return -2.0 * (self.Kx + self.Ki * self.Kp)

    @property
    def bearing_damping(self):
        """Levitation damping of both bearings, ``-2 Ki Kd``, N s/m."""
        return -2.0 * self.Ki * self.Kd

    def complex_stiffness_eigenvalues(self) -> np.ndarray:
        """Eigenvalues (1/s) of the complex-stiffness hub: the isotropic rotor with ``cH`` and the loss
        ``i eta kH sign(w - Omega)`` (rotating frame), without Maxwell states (module docstring).
        Numpy, concrete values.

        Per branch ``s = +-1`` the 4 roots of the quadratic eigenproblem
        ``(M lambda^2 + C lambda + K_s) (zS, zR) = 0`` in complex coordinates, with
        ``M = diag(mS, mR)``, ``C = [[cb + cH, -cH], [-cH, cH]]``, ``K_s = [[kb + kc, -kc], [-kc, kc]]``,
        ``kc = kH - i Omega cH + i eta kH s``; the roots whose whirl has that sign relative to the
        rotation (``(Im lambda - Omega) s > 0``) are kept, with their conjugates (the modes of the
        conjugate coordinates). A root with ``Im lambda = Omega`` is kept in either branch. Shape
        ``(8,)`` except near a root's change of branch, where a root may be missing or doubled."""
        mS, mR, kH, cH, kb, cb, W, eta = (float(np.asarray(v)) for v in (
            self.mS, self.mR, self.kH, self.cH, self.bearing_stiffness, self.bearing_damping, self.omega, self.eta))
        h = eta * kH
        Minv = np.diag([1.0 / mS, 1.0 / mR])
        C = np.array([[cb + cH, -cH], [-cH, cH]], dtype=complex)

        def branch(s):
            kc = kH - 1j * W * cH + 1j * h * s
            K = np.array([[kb + kc, -kc], [-kc, kc]])
            return np.linalg.eigvals(np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ C]]))

        return _maxwell.branch_roots(branch, W, h)

    def exact_eigenvalues(self):
        """With hysteretic damping in the isotropic hub: :meth:`complex_stiffness_eigenvalues`, the
        model the time-domain form (the Maxwell arms) approximates; None otherwise (viscous damping:
        the linear part is exact; the anisotropic forms, where ``eta = 0``)."""
        if self.internal_damping == "viscous" or self.form != "isotropic":
            return None
        return self.complex_stiffness_eigenvalues()
