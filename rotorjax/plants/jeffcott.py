"""Jeffcott rotor on AMBs with internal damping and static imbalance (Section 5.1).

Equations of motion (Eq. 5.3-5.7)::

    m x'' + ci x' + Omega ci y = Kx x + Ki icx + Omega^2 u cos(w_s t + phase)
    m y'' + ci y' - Omega ci x = Kx y + Ki icy + Omega^2 u sin(w_s t + phase)
    icx = Kp x + Kd x',   icy = Kp y + Kd y'

State ``q = (x, y, x', y')`` (Eq. 5.9, m and m/s). With the PD levitation
inside, the linear part is Eq. 5.10 and the controller input enters through
``B = [0; I]`` (Eq. 5.11): the ADR command is an acceleration (m/s^2, force per
unit rotor mass), exactly as in jeff1_ode.m, where ``b*u`` is added to the
state derivative.

Imbalance: ``u`` is the static imbalance in kg m (mass times eccentricity, as ISO 21940 quotes
it, and as Table 5.1 prints it: "u 0.05 kgm"), the force ``Omega^2 u``, so the acceleration is
``Omega^2 u / m``. Eq. 5.5 writes ``m Omega^2 u`` with ``u`` an eccentricity, and the listings add
``w^2 imb`` to the acceleration (``imb`` an eccentricity, m): that eccentricity is ``u / m``, so the
captions' and listings' ``0.005`` is ``u = 0.05`` kg m at m = 10 kg, Table 5.1's number
(:mod:`rotorjax.models.jeffcott`). The forcing runs at the rotor speed,
``w_s = Omega`` (``freq_factor = 1``). The listings evaluate
``cos(wd*2*pi*dt*k)`` with ``wd`` in rad/s, i.e. ``w_s = 2 pi Omega``, with the
acceleration still ``Omega^2 u / m``; that reading is ``freq_factor = 2 pi`` (preset
``thesis_code``).

Closed-form onset of instability of this plant (no ADR): with the external
damping ``ce = -Ki Kd`` and net stiffness ``k = -(Kx + Ki Kp)``, whirl at
``omega_n = sqrt(k/m)`` becomes unstable above ``Omega_th = omega_n (1 + ce/ci)``.

Hysteretic internal damping (``internal_damping="hysteretic"``, loss factor ``eta``; default
``"viscous"``, the thesis' model exactly). Beside the viscous ``ci`` (set ``ci = 0`` for a
purely hysteretic rotor), the rotating structure's elastic element has the complex stiffness
``kr (1 + i eta sign(w_rel))`` in the rotating frame, ``w_rel = w - Omega`` the whirl frequency
relative to the rotation. Its elastic part is the model's restoring stiffness: Eq. 5.3/5.4 put
``ci`` on the whole disk deflection, as if the rotor's elasticity were the whole restoring
stiffness, and an isotropic spring ``k z`` has the same form in the rotating and the fixed
frame; so ``kr`` (default 5508.1 N/m, ``m omega_n^2`` at the thesis values, a property of the
rotor that the controller's gains do not change) only sets the size of the loss, and the element
adds the loss ``i eta kr sign(w_rel)`` and no storage.

Stability is the complex-stiffness model's (:meth:`JeffcottPlant.exact_eigenvalues`,
:meth:`JeffcottPlant.complex_stiffness_eigenvalues`, :meth:`JeffcottPlant.onset_speed_closed_form`;
what ``rotorjax stability`` reports). In ``z = x + i y`` a free whirl ``z = e^{lambda t}`` solves
``m lambda^2 + (ce + ci) lambda + k - i Omega ci + i h s = 0``, ``h = eta kr``,
``s = sign(Im lambda - Omega)``. With the margin ``ce omega_n - h > 0`` the forward whirl turns
unstable at ``Omega_th = omega_n (1 + (ce - h / omega_n) / ci)`` (a root ``lambda = i omega_n`` of
the ``s = -1`` branch; inf for ``ci = 0``). With margin ``<= 0`` the ``s = -1`` forward root already
grows, and the onset is the speed where it becomes a whirl slower than the rotation,
``Omega = Im lambda(Omega)``: with ``lambda = sigma + i Omega``, ``sigma = (h - ce Omega) / (2 m Omega)``
and ``-4 m^2 Omega^4 + (4 m k - ce^2 - 2 ce ci) Omega^2 + 2 ci h Omega + h^2 = 0`` (one positive
root; for ``ci = 0`` the damped frequency of ``m lambda^2 + ce lambda + k - i h = 0``).

In the time domain (what ``free_dynamics``, the linear part and so every integrator use) the
element is the causal approximation of :mod:`rotorjax.plants._maxwell`: a relaxed spring
``k0 = eta kr g0 < 0`` and ``maxwell_elements`` Maxwell arms ``k_j = eta kr g_j``, fitted to the loss
``eta kr`` over ``band`` x ``omega_n`` of relative frequency, with no storage at ``omega_n`` (the
whirl at rest). Default 6 arms over [0.1, 10]: loss within 0.49 %; storage within
0.067 eta kr over [0.9, 1.1] omega_n, and by Kramers-Kronig ``~ (2/pi) eta kr ln(|w_rel|/omega_n)``
across the band; below it the loss falls to 0 (a causal element has none at ``w_rel = 0``,
where the complex-stiffness onset with margin ``<= 0`` lies). In complex coordinates the
rotating-frame arm force ``f_j`` obeys ``f_j' = k_j xi' - f_j / tau_j``, ``xi = z e^{-i Omega t}``;
its fixed-frame force ``F_j = f_j e^{i Omega t}`` obeys the time-invariant

    F_j' = k_j (z' - i Omega z) - F_j / tau_j + i Omega F_j,

and the rotor feels ``-k0 z - sum_j F_j``. The states ``(F_jx, F_jy)``, N, follow ``(x, y, x', y')``.

Nonlinear bearing (``bearing="nonlinear"``; default ``"linear"``, the thesis' Eq. 5.6/5.7). Each
axis is a differential pair of electromagnets with the bias current ``IB`` (:data:`BIAS_CURRENT`)
and the control current ``i``, pulling with Eq. 3.2 per coil (Eq. 5.72-5.75 for the pair):

    F = k ((IB + i)^2 / (d - x)^2 - (IB - i)^2 / (d + x)^2),

whose derivatives at the centre are ``dF/dx = 4 k IB^2 / d^3`` and ``dF/di = 4 k IB / d^2``. The
pair is the one whose linearisation is the plant's ``Kx``, ``Ki``: ``d = IB Ki / Kx`` (2.0000 mm
at the thesis values, the 2 mm gap of Table 5.1) and ``k = Ki d^2 / (4 IB)``. The control current
is the PD levitation current plus the ADR command's current, ``i = Kp x + Kd x' + m u / Ki``
(:meth:`JeffcottPlant.control_current`), clipped so that both coil currents ``IB +- i`` stay in
``[0, i_max]`` (unipolar coils; ``i_max`` inf: ``|i| <= IB``). The model has no amplifier
dynamics, so it has no slew limit (the flexible shaft's amplifiers have one). The force is
singular at the pole face ``|x| = d``: the ``clearance`` may not exceed ``d`` (``ValueError``; one
air gap), and a run pulled onto the face stops there with status ``reached_gap``
(:mod:`rotorjax.simulate`).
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
from ._capabilities import HasCoils, HasImbalance, HasLevitationLoop, HasNegativeStiffness, HasRetainerStations
from ._jeffcott_table import DISPLACEMENT_LABELS as _DISPLACEMENT_LABELS
from ._jeffcott_table import OPTIONS as _OPTIONS
from ._jeffcott_table import PARAMETERS as _PARAMETERS
from ._params import ParamSpec, defaults, with_parameters

_DEFAULTS = defaults(_PARAMETERS)

BIAS_CURRENT = 1.0
"""Bias current ib at which Kx, Ki are linearised, A (Table 5.2, the listings)."""
MAXWELL_ELEMENTS = 6
"""Maxwell arms of the hysteretic time-domain approximation (default)."""
MAXWELL_BAND = (0.1, 10.0)
"""Band of relative (rotating-frame) frequency, in units of ``omega_n``, where the arms hold the
loss ``eta kr`` (default)."""
_DAMPING = _OPTIONS["internal_damping"]
_BEARINGS = _OPTIONS["bearing"]


class JeffcottPlant(AbstractPlant, HasImbalance, HasRetainerStations, HasCoils, HasLevitationLoop,
                    HasNegativeStiffness):
    """Jeffcott rotor with internal damping on a PD-levitated linear AMB (Eq. 5.3-5.11).

    All fields are floats (or 0-d arrays, so a grid can be vmapped over any of them).

    The scalar fields are the rows of ``PARAMETERS`` (``rotorjax params jeffcott``; the parameter
    tables of the API page): each default is written there once (m, ci: Table 5.1; Kx, Ki:
    :func:`rotorjax.linearise` of the thesis coil). ``kr`` is the model's restoring
    stiffness ``m omega_n^2`` at the thesis values read as the rotor's elasticity (module docstring);
    it does not follow Kx, Kp. ``eta`` needs ``internal_damping="hysteretic"``, ``i_max``
    ``bearing="nonlinear"``.

    Parameters
    ----------
    bearing : ``"linear"`` (Eq. 5.6/5.7, the thesis) or ``"nonlinear"`` (the coil pairs' force law
        with bias currents and current limits, module docstring). Static.
    internal_damping : ``"viscous"`` (``ci`` alone, Eq. 5.3/5.4; 4 states) or ``"hysteretic"``
        (``ci`` and the loss ``eta kr``: a relaxed spring and Maxwell arms in the time domain,
        ``4 + 2 maxwell_elements`` states; the complex stiffness for stability). Static.
    maxwell_elements : number of Maxwell arms (6). Static.
    band : ``(lo, hi)`` relative frequency band of the fit, units of ``omega_n`` ((0.1, 10)). Static.
    """
    __doc__ = with_parameters(__doc__, _PARAMETERS)

    m: Float[Array, ""] = _DEFAULTS["m"]
    ci: Float[Array, ""] = _DEFAULTS["ci"]
    Kx: Float[Array, ""] = _DEFAULTS["Kx"]
    Ki: Float[Array, ""] = _DEFAULTS["Ki"]
    Kp: Float[Array, ""] = _DEFAULTS["Kp"]
    Kd: Float[Array, ""] = _DEFAULTS["Kd"]
    omega: Float[Array, ""] = _DEFAULTS["omega"]
    u: Float[Array, ""] = _DEFAULTS["u"]
    phase: Float[Array, ""] = _DEFAULTS["phase"]
    freq_factor: Float[Array, ""] = _DEFAULTS["freq_factor"]
    clearance: Float[Array, ""] = _DEFAULTS["clearance"]
    eta: Float[Array, ""] = _DEFAULTS["eta"]
    kr: Float[Array, ""] = _DEFAULTS["kr"]
    i_max: Float[Array, ""] = _DEFAULTS["i_max"]
    bearing: str = eqx.field(static=True, default=_OPTIONS["bearing"][0])
    internal_damping: str = eqx.field(static=True, default=_OPTIONS["internal_damping"][0])
    maxwell_elements: int = eqx.field(static=True, default=MAXWELL_ELEMENTS)
    band: tuple[float, float] = eqx.field(static=True, default=MAXWELL_BAND)

    PARAMETER_LABEL: ClassVar[str] = "jeffcott"
    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = _OPTIONS
    n_inputs: ClassVar[int] = 2
    displacement_labels: ClassVar[tuple[str, ...]] = _DISPLACEMENT_LABELS
    PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = _PARAMETERS

    def __check_init__(self):
        if self.bearing not in _BEARINGS:
            raise ValueError(f"jeffcott bearing must be one of {', '.join(_BEARINGS)}, got {self.bearing!r}")
        if self.bearing == "linear" and not isinstance(self.i_max, Tracer) \
                and np.isfinite(float(np.asarray(self.i_max))):
            raise ValueError("jeffcott parameter i_max needs bearing='nonlinear' (the linear bearing has no coils)")
        if self.internal_damping not in _DAMPING:
            raise ValueError(f"jeffcott internal_damping must be one of {', '.join(_DAMPING)}, "
                             f"got {self.internal_damping!r}")
        _maxwell.check_arms("jeffcott", self.maxwell_elements, self.band)
        self.check_parameters()
        if self.bearing == "nonlinear" and not any(isinstance(v, Tracer) for v in (self.clearance, self.Kx, self.Ki)):
            check_clearance("jeffcott", self.clearance, self.coil_pair()[0], "d = IB Ki / Kx")
        if isinstance(self.eta, Tracer):
            return
        eta = float(np.asarray(self.eta))
        if self.internal_damping == "viscous" and eta != 0.0:
            raise ValueError("jeffcott parameter eta != 0 needs internal_damping='hysteretic'")
        if self.internal_damping == "hysteretic":
            g0 = _maxwell.passive_relaxed_weight("jeffcott", self.maxwell_elements, self.band, "omega_n")
            vals = [self.kr, self.Kx, self.Ki, self.Kp]
            if eta > 0.0 and not any(isinstance(v, Tracer) for v in vals):
                kr, Kx, Ki, Kp = (float(np.asarray(v)) for v in vals)
                if -(Kx + Ki * Kp) + eta * kr * g0 <= 0.0:
                    raise ValueError(f"jeffcott: with eta = {eta:g} the hysteretic element's relaxed spring "
                                     f"({eta * kr * g0:.6g} N/m) leaves the rotor no static stiffness; lower eta or "
                                     "narrow the band")

    @property
    def n_states(self) -> int:
        """4 (``x, y, x', y'``), plus two per Maxwell arm with ``internal_damping="hysteretic"``."""
        return 4 + (2 * self.maxwell_elements if self.internal_damping == "hysteretic" else 0)

    def maxwell_arms(self):
        """``(k_j, tau_j)`` of the hysteretic element's Maxwell arms, N/m and s, shapes
        (maxwell_elements,): ``eta kr g_j`` and ``tau_hat_j / omega_n`` of
        :func:`rotorjax.plants._maxwell.fit_weights` (loss ``eta kr`` over ``band`` x ``omega_n``).
        Traceable in eta, kr, m, Kx, Ki, Kp."""
        tau_hat, _, g = _maxwell.fit_weights(self.maxwell_elements, self.band)
        return self.eta * self.kr * jnp.asarray(g), jnp.asarray(tau_hat) / self.natural_frequency

    @property
    def relaxed_stiffness(self):
        """``k0 = eta kr g0``, N/m (negative): the hysteretic element's relaxed spring, which makes
        its storage zero at the relative frequency ``omega_n`` (:mod:`rotorjax.plants._maxwell`)."""
        return self.eta * self.kr * _maxwell.fit_weights(self.maxwell_elements, self.band)[1]

    @property
    def is_linear(self) -> bool:
        """True with the linear bearing (Eq. 5.10/5.11), False with ``bearing="nonlinear"``."""
        return self.bearing == "linear"

    def coil_pair(self):
        """``(d, k)`` of the nonlinear bearing's coil pair whose linearisation at the bias is
        ``Kx``, ``Ki`` (module docstring): the nominal gap ``IB Ki / Kx``, m, and the force
        constant ``Ki d^2 / (4 IB)``, N m^2 / A^2."""
        return pair_from_stiffness(self.Kx, self.Ki, BIAS_CURRENT)

    def _control_currents(self, x, u):
        """Per axis the requested control current ``Kp x + Kd x' + m u / Ki`` (A, shape (2,)), the
        current after the coil limits and whether it was clipped."""
        return limit_current(self.Kp * x[0:2] + self.Kd * x[2:4] + self.control_current(u), BIAS_CURRENT, self.i_max)

    def coil_currents(self, x, u):
        """With ``bearing="nonlinear"``: the coil currents ``(IB + i, IB - i)`` per axis, A, shape
        (2, 2), and per axis whether the limit clipped the control current (shape (2,), bool).
        ``ValueError`` with the linear bearing (it has no coils)."""
        if self.bearing != "nonlinear":
            raise ValueError("jeffcott: coil currents need bearing='nonlinear' (the linear bearing has no coils)")
        i, clipped = self._control_currents(x, u)
        return jnp.stack([BIAS_CURRENT + i, BIAS_CURRENT - i]), clipped

    def free_dynamics(self, t, x, u):
        """Eq. 5.8 with Eq. 5.10/5.11: ``dq/dt = A q + B u`` (written out, not via A); with
        hysteretic damping also the relaxed spring's and the Maxwell arms' forces, with
        ``bearing="nonlinear"`` the coil pairs' force instead of ``Kx x + Ki i`` (module docstring)."""
        px, py, vx, vy = x[0], x[1], x[2], x[3]
        if self.bearing == "linear":
            icx = self.Kp * px + self.Kd * vx
            icy = self.Kp * py + self.Kd * vy
            fx = self.Kx * px + self.Ki * icx
            fy = self.Kx * py + self.Ki * icy
            ux, uy = u[0], u[1]
        else:
            i, _ = self._control_currents(x, u)
            d, k = self.coil_pair()
            fx, fy = pair_force(k, BIAS_CURRENT, d, x[0:2], i)
            ux = uy = 0.0  # the command acts through the coil current
        ax = (fx - self.ci * vx - self.omega * self.ci * py) / self.m + ux
        ay = (fy - self.ci * vy + self.omega * self.ci * px) / self.m + uy
        if self.internal_damping == "viscous":
            return jnp.stack([vx, vy, ax, ay])
        k, tau = self.maxwell_arms()
        k0 = self.relaxed_stiffness
        F = x[4:].reshape(self.maxwell_elements, 2)
        w = self.omega
        dFx = k * (vx + w * py) - F[:, 0] / tau - w * F[:, 1]
        dFy = k * (vy - w * px) - F[:, 1] / tau + w * F[:, 0]
        ax = ax - (k0 * px + jnp.sum(F[:, 0])) / self.m
        ay = ay - (k0 * py + jnp.sum(F[:, 1])) / self.m
        return jnp.concatenate([jnp.stack([vx, vy, ax, ay]), jnp.stack([dFx, dFy], axis=1).reshape(-1)])

    def forcing(self, t):
        """Imbalance acceleration, m/s^2: the force ``Omega^2 u`` (u in kg m; Eq. 5.5 with its
        eccentricity ``u / m``) divided by ``m``, ``Omega^2 u / m (cos, sin)(w_s t + phase)``
        (zero on the Maxwell arms' states)."""
        arg = self.synchronous_frequency * t + self.phase
        amp = self.omega**2 * self.u / self.m
        zero = jnp.zeros_like(arg)
        f = jnp.stack([zero, zero, amp * jnp.cos(arg), amp * jnp.sin(arg)])
        if self.n_states == 4:
            return f
        return jnp.concatenate([f, jnp.zeros(self.n_states - 4, dtype=f.dtype)])

    def imbalance_forcing(self, angle, speed, acceleration):
        """Imbalance acceleration at the rotor angle ``angle`` (rad), speed ``speed`` (rad/s) and
        angular acceleration ``acceleration`` (rad/s^2), m/s^2: the force of the imbalance ``u``
        (kg m) with its tangential term, divided by ``m``,
        ``u / m (speed^2 cos + acceleration sin, speed^2 sin - acceleration cos)(angle + phase)``,
        shape (n_states,) (zero on the Maxwell arms' states). :meth:`forcing` is this at
        ``(w_s t, omega, 0)``."""
        arg = angle + self.phase
        c, s = jnp.cos(arg), jnp.sin(arg)
        w2 = speed**2
        e = self.u / self.m  # eccentricity, m
        zero = jnp.zeros_like(arg)
        f = jnp.stack([zero, zero, e * (w2 * c + acceleration * s), e * (w2 * s - acceleration * c)])
        if self.n_states == 4:
            return f
        return jnp.concatenate([f, jnp.zeros(self.n_states - 4, dtype=f.dtype)])

    def levitation_loop(self, t=0.0):
        """The PD loop of Eq. 5.7 split at the controller: the coil control current ``ic`` per axis
        ``(x, y)`` (A) enters ``(x'', y'')`` as ``Ki ic / m`` (Eq. 5.3/5.4), and ``ic = Kp x + Kd x'``
        is ``-K_P q`` with ``K_P = -[Kp I, Kd I]`` (zero on the Maxwell arms' states); ``A_P`` is the
        linear part with ``Kp = Kd = 0`` (:meth:`rotorjax.HasLevitationLoop.levitation_loop`)."""
        n = self.n_states
        A, _ = self.linearise(t)
        dtype = jnp.result_type(A)
        B = jnp.zeros((n, 2), dtype=dtype).at[2, 0].set(self.Ki / self.m).at[3, 1].set(self.Ki / self.m)
        K = jnp.zeros((2, n), dtype=dtype).at[0, 0].set(-self.Kp).at[1, 1].set(-self.Kp)
        K = K.at[0, 2].set(-self.Kd).at[1, 3].set(-self.Kd)
        return A + B @ K, B, K, ("x", "y")

    def negative_stiffness_current(self):
        """``N`` (2, n_states), A/m: the bearing force ``Kx x + Ki i`` (Eq. 5.3/5.4) is
        ``Ki (i + N q)`` with ``N = (Kx / Ki) [I, 0]`` (zero on the velocities and the Maxwell arms'
        states); ``i = -(Kx / Ki) x`` cancels the negative stiffness ``Kx``
        (:meth:`rotorjax.HasNegativeStiffness.negative_stiffness_current`)."""
        k = self.Kx / self.Ki
        N = jnp.zeros((2, self.n_states), dtype=jnp.result_type(k, float))
        return N.at[0, 0].set(k).at[1, 1].set(k)

    def kinematic_pairs(self):
        """Positions ``(x, y)`` = state 0, 1; their velocities = state 2, 3."""
        return (0, 1), (2, 3)

    def displacements(self, x):
        """``(x, y)`` of the disk, m."""
        return x[:2]

    def retainer_pairs(self):
        """The disk ``(x, y)``: displacement signals 0, 1 (:class:`rotorjax.Retainer`)."""
        return ((0, 1),)

    def station_force_matrix(self):
        """``G`` (n_states, 2): a force (N) on the disk adds ``f / m`` to ``(x'', y'')`` (Eq. 5.3/5.4
        divided by m); zero on the Maxwell arms' states."""
        G = jnp.zeros((self.n_states, 2), dtype=jnp.result_type(self.m, float))
        return G.at[2, 0].set(1.0 / self.m).at[3, 1].set(1.0 / self.m)

    def spin_sense(self):
        """+1: Eq. 5.3/5.4's internal damping ``-ci (x' + Omega y, y' - Omega x)`` is that of a spin
        about +z."""
        return 1.0

    @property
    def synchronous_frequency(self):
        return self.freq_factor * self.omega

    def control_current(self, u):
        """Eq. 5.11: the command is an acceleration (m/s^2) added to ``(Kx x + Ki ic)/m``; the
        current that produces the force ``m u`` through ``Ki`` is ``m u / Ki``, A, shape (2,)."""
        return u * self.m / self.Ki

    @property
    def bias_current(self):
        """1 A: the bias ib at which Kx, Ki are linearised (:data:`BIAS_CURRENT`)."""
        return jnp.asarray(BIAS_CURRENT)

    # ---- closed forms used by tests and docs --------------------------------
    @property
    def external_damping(self):
        """PD damping ``ce = -Ki Kd``, N s/m."""
        return -self.Ki * self.Kd

    @property
    def natural_frequency(self):
        """``omega_n = sqrt(-(Kx + Ki Kp)/m)``, rad/s (NaN if the PD loop does not levitate)."""
        return jnp.sqrt(-(self.Kx + self.Ki * self.Kp) / self.m)

    def onset_speed_closed_form(self):
        """Onset speed of the whirl instability, rad/s (module docstring). Viscous: ``omega_n (1 + ce/ci)``
        (inf when ci = 0; traceable). Hysteretic: the complex-stiffness model's onset (numpy, concrete
        values), ``omega_n (1 + (ce - eta kr / omega_n) / ci)`` while ``ce omega_n > eta kr`` (inf when
        ci = 0), else the positive root of ``-4 m^2 W^4 + (4 m k - ce^2 - 2 ce ci) W^2 + 2 ci h W + h^2``,
        ``h = eta kr``, where the growing ``s = -1`` forward root becomes valid (``W = Im lambda``).
        The time-domain onset of the Maxwell approximation: :func:`rotorjax.onset_speeds`."""
        wn = self.natural_frequency
        if self.internal_damping == "viscous":
            return wn * (1.0 + self.external_damping / self.ci)
        m, ce, ci, k, h, wn = (float(np.asarray(v)) for v in (self.m, self.external_damping, self.ci,
                                                               -(self.Kx + self.Ki * self.Kp), self.eta * self.kr, wn))
        if not np.isfinite(wn):  # the PD loop does not levitate
            return np.float64(np.nan)
        margin = ce * wn - h  # N/m: damping of the forward whirl at omega_n, s = -1 branch
        if margin > 0.0:
            return np.float64(np.inf) if ci == 0.0 else np.float64(wn * (1.0 + margin / (wn * ci)))
        roots = np.roots([-4.0 * m**2, 0.0, 4.0 * m * k - ce**2 - 2.0 * ce * ci, 2.0 * ci * h, h**2])
        real = roots[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0.0)].real
        return np.float64(real.max())

    def complex_stiffness_eigenvalues(self) -> np.ndarray:
        """Eigenvalues (1/s) of the complex-stiffness model: the rotor with ``ci`` and the loss
        ``i eta kr sign(w - Omega)`` (rotating frame), without Maxwell states. Numpy, concrete values.

        In ``z = x + i y`` a free whirl ``z = e^{lambda t}`` solves
        ``m lambda^2 + (ce + ci) lambda + k - i Omega ci + i eta kr s = 0`` with
        ``s = sign(Im lambda - Omega)``; each branch ``s = +-1`` is a quadratic, and its roots
        whose whirl has that sign relative to the rotation are kept (with their conjugates,
        the modes of ``z-bar``). A root with ``Im lambda = Omega`` (no relative motion) is kept
        in either branch. Shape ``(4,)`` for every speed except near the forward root's change of
        branch, where it may be ``(2,)`` (no consistent forward root) or ``(6,)``."""
        m, ce, ci, k = (float(np.asarray(v)) for v in (self.m, self.external_damping, self.ci,
                                                          -(self.Kx + self.Ki * self.Kp)))
        W, h = float(np.asarray(self.omega)), float(np.asarray(self.eta * self.kr))
        return _maxwell.branch_roots(lambda s: np.roots([m, ce + ci, k - 1j * W * ci + 1j * h * s]), W, h)

    def exact_eigenvalues(self):
        """With hysteretic damping: :meth:`complex_stiffness_eigenvalues`, the model the time-domain
        form (the Maxwell arms) approximates; None with viscous damping (the linear part is exact)."""
        if self.internal_damping == "viscous":
            return None
        return self.complex_stiffness_eigenvalues()
