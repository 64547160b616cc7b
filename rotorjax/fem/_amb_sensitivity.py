"""Exact ISO 14839-3 sensitivity of an FE rotor on PID magnetic bearings (ROSS' ``MagneticBearingElement``).

Each magnetic bearing ``j`` at node ``n_j`` measures and actuates along two sensor axes rotated by
``theta_j`` from ``x, y``: ``v = x cos(theta) + y sin(theta)``, ``w = -x sin(theta) + y cos(theta)``
(ROSS' ``sensors_axis_rotation``). On each axis the controller sees ``d = y_sensor + e`` (``e`` a test
signal added at the sensor) and the bearing pushes ``f = -H(s) d`` along the axis, with

    H(s) = k_s + g C(s),     C(s) = k_p + k_i / s + k_d s / (1 + s / n_f),            (S.1)

``k_s`` (N/m) the constant stiffness term, ``g`` (N/m per unit of ``C``) the gain from the controller's
output to force (ROSS: ``ki k_amp k_sense``, A/V V/m N/A) and ``C`` ROSS' PID with its filtered
derivative. ROSS' frequency-domain coefficients of the element are exactly ``H(i w)``
(``k_eq = Re H``, ``c_eq = Im H / w``, :meth:`AMBLaw.from_ross`).

With the rest of the rotor ``Z(w) = K(Omega) - w^2 M + i w (C(Omega) + Omega G)`` (the other bearings at
the spin speed ``Omega``, as ROSS evaluates them), ``T`` (2m, N) the sensor axes and ``P(i w) = T Z^-1 T^T``
(force along an axis to displacement along an axis, m/N), the loop at the sensors is

    d = e + P f,  f = -diag(H) d     =>     S(i w) = (I + P(i w) diag(H(i w)))^-1,      (S.2)

and ISO 14839-3 (as ROSS' ``run_amb_sensitivity``: one axis excited, the others closed) reads the
diagonal ``S_jj``. This is computed exactly at each frequency (no time integration, no FFT), batched
over frequencies (and speeds) and differentiable in the rotor's and the laws' float parameters.

Stability: the closed loop with the controllers' states (the integrator where ``k_i != 0`` and the
derivative filter) is assembled and its eigenvalues give ``max_real``; an unstable loop has no peak
(:class:`rotorjax.margins.SensitivityMargins` makes it NaN).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ._rotor import Rotor
from ._unbalance import speed_matrices

__all__ = ["AMBLaw", "ross_amb_laws", "rotor_amb_sensitivity", "rotor_sensitivity_margins"]


@dataclass(frozen=True)
class AMBLaw:
    """One PID magnetic bearing as a feedback law (S.1) on its two sensor axes.

    ``node`` shaft node; ``ks`` N/m; ``gain`` N/m per unit of ``C``; ``kp`` (1), ``ki`` (1/s), ``kd``
    (s) the PID gains; ``n_f`` rad/s the derivative filter's corner (> 0, finite);
    ``sensor_angle`` rad; ``name`` a label.
    """

    node: int
    ks: float
    gain: float
    kp: float
    ki: float
    kd: float
    n_f: float
    sensor_angle: float = np.pi / 4
    name: str = ""

    def __post_init__(self):
        for f in ("ks", "gain", "kp", "ki", "kd", "n_f", "sensor_angle"):
            v = getattr(self, f)
            if not isinstance(v, jax.core.Tracer) and not np.isfinite(float(v)):
                raise ValueError(f"AMBLaw {self.name or self.node}: {f} must be finite, got {v!r}")
        if not isinstance(self.n_f, jax.core.Tracer) and float(self.n_f) <= 0:
            raise ValueError(f"AMBLaw {self.name or self.node}: n_f must be > 0 rad/s, got {self.n_f!r}")
        if int(self.node) < 0:
            raise ValueError(f"AMBLaw {self.name}: node must be >= 0, got {self.node}")

    def H(self, s):
        """``H(s)`` of (S.1), N/m, at complex ``s`` (1/s); traceable."""
        C = self.kp + self.ki / s + self.kd * s / (1.0 + s / self.n_f)
        return self.ks + self.gain * C

    @classmethod
    def from_ross(cls, element, as_simulated: bool = False) -> "AMBLaw":
        """The law of a ROSS ``MagneticBearingElement`` with PID gains.

        ``as_simulated=False``: ROSS' frequency-domain element (its ``kxx(w) + i w cxx(w)`` is
        ``H(i w)``): ``ks`` = its ``ks`` (negative: the bias flux's negative stiffness), ``gain`` =
        ``ki k_amp k_sense``. ``as_simulated=True``: the law ROSS' time integration applies
        (``compute_pid_amb``: force ``ki u + ks d``, ``u = C (-d)``), which is ``H`` with ``-ks`` and
        without ``k_amp, k_sense``; its ``run_amb_sensitivity`` measures that loop.
        Raises ``ValueError`` for a custom controller transfer function, a per-axis (list) bias,
        gain or sensor, or an element that is not a magnetic bearing.
        """
        for a in ("ks", "ki", "kp_pid", "kd_pid", "ki_pid", "n_f"):
            if not hasattr(element, a):
                raise ValueError(f"{type(element).__name__}: not a ROSS MagneticBearingElement (no {a})")
        if getattr(element, "controller_transfer_function_num", None) is not None:
            raise ValueError(f"MagneticBearingElement {element.tag!r}: a custom controller transfer function; "
                             "only ROSS' PID law is read")
        vals = {}
        for a in ("ks", "ki", "k_amp", "k_sense"):
            v = np.unique(np.asarray(getattr(element, a), dtype=float).ravel())
            if v.size != 1:
                raise ValueError(f"MagneticBearingElement {element.tag!r}: {a} differs between the axes; "
                                 "one law for both axes is read")
            vals[a] = float(v[0])
        if getattr(element, "n_link", None) is not None:
            raise ValueError(f"MagneticBearingElement {element.tag!r}: linked to node {element.n_link}; only "
                             "grounded magnetic bearings are read")
        ks, gain = vals["ks"], vals["ki"] * vals["k_amp"] * vals["k_sense"]
        if as_simulated:
            ks, gain = -vals["ks"], vals["ki"]
        return cls(node=int(element.n), ks=ks, gain=gain, kp=float(element.kp_pid), ki=float(element.ki_pid),
                   kd=float(element.kd_pid), n_f=float(element.n_f),
                   sensor_angle=float(element.sensors_axis_rotation), name=str(element.tag or ""))


def ross_amb_laws(ross_rotor, as_simulated: bool = False):
    """``(rotor without its magnetic bearings, laws)`` of a ROSS rotor: the :func:`from_ross` import of
    its other elements (a :class:`Rotor`) and an :class:`AMBLaw` per ``MagneticBearingElement``
    (:meth:`AMBLaw.from_ross`)."""
    from ._ross import from_ross

    try:
        brg = list(ross_rotor.bearing_elements)
    except AttributeError:
        raise ValueError("not a ROSS Rotor (needs bearing_elements)") from None
    amb = [b for b in brg if type(b).__name__ == "MagneticBearingElement"]
    if not amb:
        raise ValueError("the ROSS rotor has no MagneticBearingElement")
    laws = tuple(AMBLaw.from_ross(b, as_simulated) for b in amb)

    class _View:  # the same rotor without its magnetic bearings (from_ross reads only attributes)
        pass

    view = _View()
    view.shaft_elements = list(ross_rotor.shaft_elements)
    view.disk_elements = list(ross_rotor.disk_elements)
    view.bearing_elements = [b for b in brg if b not in amb]
    view.point_mass_elements = list(getattr(ross_rotor, "point_mass_elements", ()))
    view.elements = [e for e in getattr(ross_rotor, "elements", ()) if not any(e is b for b in amb)]
    view.tag = getattr(ross_rotor, "tag", None)
    return from_ross(view), laws


def _sensor_matrix(rotor: Rotor, laws: Sequence[AMBLaw]):
    """``T`` (2m, N): rows ``v, w`` of each law's sensor axes (module docstring)."""
    rows = []
    for law in laws:
        if not 0 <= law.node < rotor.n_nodes:
            raise ValueError(f"AMBLaw {law.name or law.node}: node {law.node} is not a shaft node")
        i = rotor.lateral_index(law.node)
        c, s = jnp.cos(law.sensor_angle), jnp.sin(law.sensor_angle)
        v = jnp.zeros(rotor.n_dof).at[i].set(c).at[i + 1].set(s)
        w = jnp.zeros(rotor.n_dof).at[i].set(-s).at[i + 1].set(c)
        rows += [v, w]
    return jnp.stack(rows)


def rotor_amb_sensitivity(rotor: Rotor, laws: Sequence[AMBLaw], speeds, frequencies) -> jax.Array:
    """Diagonal ``S_jj(i w)`` of (S.2), complex, shape (len(speeds), len(frequencies), 2m).

    ``rotor``: the FE rotor without the magnetic bearings (its other bearings, tables evaluated
    at each speed); ``laws`` the m bearings (axes ``v, w`` of each in order); ``speeds`` rad/s;
    ``frequencies`` rad/s (> 0). Vmapped over both and traceable (``jax.grad`` of ``|S|``); no
    checks of stability here (:func:`rotor_sensitivity_margins` does them).
    """
    T = _sensor_matrix(rotor, laws)
    M, G, K, C = speed_matrices(rotor, speeds)
    w = jnp.asarray(speeds, dtype=float).reshape(-1)
    f = jnp.asarray(frequencies, dtype=float).reshape(-1)
    m2 = T.shape[0]

    def at(om, Kw, Cw):
        def one(fr):
            s = 1j * fr
            Z = Kw - fr**2 * M + s * (Cw + om * G)
            P = T @ jnp.linalg.solve(Z, T.T.astype(complex))
            Hd = jnp.concatenate([jnp.stack([law.H(s), law.H(s)]) for law in laws])
            return jnp.diagonal(jnp.linalg.inv(jnp.eye(m2) + P * Hd[None, :]))

        return jax.vmap(one)(f)

    return jax.vmap(at)(w, K, C)


def _closed_loop_max_real(M, G, K, C, T, laws, speeds) -> np.ndarray:
    """Largest real part of the closed loop's eigenvalues (rotor + controller states) per speed."""
    import scipy.linalg

    M, G, T = np.asarray(M), np.asarray(G), np.asarray(T)
    N = M.shape[0]
    # controller states per axis: z_f' = -n_f z_f + d (filter), z_i' = d (integrator where ki != 0);
    # H d = (ks + g (kp + kd n_f)) d + g ki z_i - g kd n_f^2 z_f
    Dd, rows_c = [], []
    for law in laws:
        for _ in range(2):
            Dd.append(law.ks + law.gain * (law.kp + law.kd * law.n_f))
            rows_c.append((law, "f"))
            if law.ki != 0:
                rows_c.append((law, "i"))
    nc = len(rows_c)
    out = np.empty(len(speeds))
    for k, om in enumerate(speeds):
        n = 2 * N + nc
        A, B = np.zeros((n, n)), np.eye(n)
        B[N:2 * N, N:2 * N] = M
        A[:N, N:2 * N] = np.eye(N)
        A[N:2 * N, :N] = -np.asarray(K[k]) - T.T @ np.diag(Dd) @ T
        A[N:2 * N, N:2 * N] = -(np.asarray(C[k]) + om * G)
        r, ax = 0, 0
        for law in laws:
            for _ in range(2):
                t = T[ax]
                A[2 * N + r, :N] = t  # z_f' = -n_f z_f + d
                A[2 * N + r, 2 * N + r] = -law.n_f
                A[N:2 * N, 2 * N + r] += t * (law.gain * law.kd * law.n_f ** 2)  # f = -H d along t
                r += 1
                if law.ki != 0:
                    A[2 * N + r, :N] = t
                    A[N:2 * N, 2 * N + r] += -t * (law.gain * law.ki)
                    r += 1
                ax += 1
        lam = scipy.linalg.eigvals(A, B)
        lam = lam[np.isfinite(lam)]
        out[k] = np.max(lam.real)
    return out


def rotor_sensitivity_margins(rotor: Rotor, laws: Sequence[AMBLaw], speeds, frequencies):
    """ISO 14839-3 sensitivity of an FE rotor on magnetic bearings at each speed.

    Parameters as :func:`rotor_amb_sensitivity` (``speeds`` ascending, >= 0; ``frequencies``
    ascending, > 0, rad/s). Returns a :class:`rotorjax.margins.SensitivityMargins`: ``labels``
    ``"NAME.v"``, ``"NAME.w"`` per bearing, ``magnitude_db`` (n, f, 2m), ``peak_db``,
    ``peak_frequency``, ``zone`` (NaN / ``"unstable"`` where the closed loop is not asymptotically
    stable), ``max_real`` (1/s).
    """
    from ..analysis import _check_speeds
    from ..margins import SensitivityMargins, _check_frequencies

    w = _check_speeds(speeds)
    f = _check_frequencies(frequencies)
    if not laws:
        raise ValueError("give at least one AMBLaw")
    S = np.asarray(rotor_amb_sensitivity(rotor, laws, w, f))
    M, G, K, C = speed_matrices(rotor, w)
    mr = _closed_loop_max_real(M, G, K, C, _sensor_matrix(rotor, laws), laws, w)
    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(np.abs(S))
    stable = mr < 0.0
    if not np.all(np.isfinite(db[stable])):
        raise ValueError("rotor_sensitivity_margins: |S| is not finite at a stable speed (a pole on the grid)")
    labels = tuple(f"{law.name or law.node}.{a}" for law in laws for a in ("v", "w"))
    return SensitivityMargins(w, f, labels, db, stable, mr)
