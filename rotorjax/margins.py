"""Stability margins of the levitation loop by ISO 14839-3: the peak of the sensitivity function.

The loop is broken at the plant's own levitation controller
(:meth:`rotorjax.HasLevitationLoop.levitation_loop`): with the plant's linear part split as
``A = A_P - B_P K_P`` (the controller's output ``-K_P x``, one signal per bearing axis, in the
plant's current units) and the added controller's static feedback ``K_c``
(:meth:`~rotorjax.controllers.AbstractController.feedback_matrix`, zero for the default
:class:`~rotorjax.NoControl`) kept closed in the rest of the loop, ``A_R = A_P - B K_c``, the loop
gain at the controller is

    L(s) = K_P (s I - A_R)^-1 B_P,         S(s) = (I + L(s))^-1,

the sensitivity of a negative-feedback loop: an excitation ``d`` added to the controller's output
``e = d - K_P x`` comes back as ``e = S d``. (The thesis' laws are written as positive feedback,
``ic = Kp x + Kd x'`` with ``Kp, Kd < 0``; ``K_P`` carries the sign, so for the Jeffcott rotor at rest
``K(s) = -(Kp + Kd s)`` and ``P(s) = Ki / (m s^2 - Kx)``: ``S = 1 / (1 + P K) = 1 / (1 - P (Kp + Kd s))``.)
ISO 14839-3 excites one axis at a time with the others closed: its sensitivity is the diagonal
entry ``S_jj(i w)``; where the levitation law is the same on every axis and commutes with the
plant (the Jeffcott rotor, the hub), this is also the output sensitivity ``(I + P K)^-1`` at the
sensor.

A plant whose levitation law feeds back its whole state (the flexible shaft's ``KF``) gives the
margins of full-state feedback, with every state measured and no sensor or filter dynamics: an
idealised loop; a machine's, which ISO 14839-3 measures, has those dynamics too.

The peak ``max_w |S_jj(i w)|`` in dB over a frequency grid sets the zone of ISO 14839-3:
A below 9.5 dB (3), B below 12 dB (4), C below 14 dB (5), D above. A loop that is not
asymptotically stable (largest real part of ``A_R - B_P K_P`` >= 0) has no sensitivity to speak
of: its peak is None (NaN in arrays) and its zone ``"unstable"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .analysis import _at_speed, _check_speeds, _frequency_response_plant
from .loop import ClosedLoop
from .plants._capabilities import HasLevitationLoop

ZONE_LIMITS_DB = (("A", 9.5), ("B", 12.0), ("C", 14.0))
"""ISO 14839-3 upper limits of the sensitivity peak per zone, dB (3, 4, 5 as ratios); above: D."""

DEFAULT_FREQUENCIES = (1.0, 1.0e4, 1000)
"""Default frequency grid: 1000 log-spaced points from 1 to 10^4 rad/s."""


def iso_zone(peak_db) -> str:
    """ISO 14839-3 zone of a sensitivity peak ``peak_db`` (dB): ``"A"``, ``"B"``, ``"C"``, ``"D"``,
    or ``"unstable"`` for None/NaN (no stable loop, no peak)."""
    if peak_db is None or not np.isfinite(peak_db):
        return "unstable"
    for zone, limit in ZONE_LIMITS_DB:
        if peak_db < limit:
            return zone
    return "D"


def _check_frequencies(frequencies):
    f = np.asarray(frequencies, dtype=float).reshape(-1)
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("the frequency grid must be non-empty, finite and > 0 rad/s")
    if f.size > 1 and np.any(np.diff(f) <= 0):
        raise ValueError("the frequency grid must be strictly ascending")
    return f


def _split(loop: ClosedLoop):
    """``(A_R, B_P, K_P)`` of the loop at its own speed (module docstring)."""
    plant = loop.plant
    A_P, B_P, K_P, _ = plant.levitation_loop()
    K_c = loop.controller.feedback_matrix(plant)
    if K_c is None:
        raise ValueError(f"{type(loop.controller).__name__} has no static linear feedback to analyse")
    _, B = plant.linearise()
    return A_P - B @ K_c, B_P, K_P


def _at(loop, omega, freqs):
    A_R, B_P, K_P = _split(_at_speed(loop, omega))
    n, m = B_P.shape

    def one(w):
        L = K_P @ jnp.linalg.solve(1j * w * jnp.eye(n) - A_R, B_P.astype(complex))
        return jnp.diagonal(jnp.linalg.inv(jnp.eye(m) + L))

    lam = jnp.linalg.eigvals(A_R - B_P @ K_P)
    return jax.vmap(one)(freqs), jnp.max(jnp.real(lam))


def sensitivity(loop: ClosedLoop, omegas, frequencies):
    """Diagonal ``S_jj(i w)`` of the sensitivity at the levitation controller (module docstring),
    complex (len(omegas), len(frequencies), m), at each speed ``omegas`` (rad/s) and frequency
    ``frequencies`` (rad/s): vmapped and traceable (``jax.grad`` of ``|S|`` works); no checks."""
    w = jnp.asarray(omegas, dtype=float)
    f = jnp.asarray(frequencies, dtype=float)
    return jax.vmap(lambda om: _at(loop, om, f)[0])(w)


@eqx.filter_jit
def _batch(loop, w, f):
    return jax.vmap(lambda om: _at(loop, om, f))(w)


@dataclass(frozen=True)
class SensitivityMargins:
    """Sensitivity peaks per speed and bearing axis (:func:`sensitivity_margins`).

    ``omegas`` (n,) rad/s; ``frequencies`` (f,) rad/s; ``labels`` the m bearing axes;
    ``magnitude_db`` (n, f, m): ``20 log10 |S_jj(i w)|``; ``stable`` (n,), ``max_real`` (n,) 1/s of
    the closed loop.
    """

    omegas: np.ndarray
    frequencies: np.ndarray
    labels: tuple
    magnitude_db: np.ndarray
    stable: np.ndarray
    max_real: np.ndarray

    @property
    def peak_db(self) -> np.ndarray:
        """Largest ``|S_jj|`` over the frequency grid, dB (n, m); NaN where the loop is unstable."""
        peak = self.magnitude_db.max(axis=1)
        return np.where(self.stable[:, None], peak, np.nan)

    @property
    def peak_frequency(self) -> np.ndarray:
        """Grid frequency of the peak, rad/s (n, m); NaN where the loop is unstable."""
        f = self.frequencies[np.argmax(self.magnitude_db, axis=1)]
        return np.where(self.stable[:, None], f, np.nan)

    @property
    def zone(self) -> list:
        """ISO 14839-3 zone per speed and axis (n lists of m strings, :func:`iso_zone`)."""
        return [[iso_zone(v) for v in row] for row in self.peak_db]


def sensitivity_margins(loop: ClosedLoop, omegas, frequencies=None) -> SensitivityMargins:
    """ISO 14839-3 sensitivity peaks of the levitation loop at each speed.

    Parameters
    ----------
    loop : the loop; its plant must have a levitation loop inside it
        (:meth:`rotorjax.HasLevitationLoop.levitation_loop`, ``ValueError`` otherwise), its controller
        a static linear part (kept closed). ``plant.omega`` is replaced by each speed.
    omegas : (n,) ascending speeds, rad/s.
    frequencies : (f,) ascending frequencies > 0, rad/s; default :data:`DEFAULT_FREQUENCIES`
        (log-spaced). The peak is the grid's largest value: its resolution is the grid's.

    Returns a :class:`SensitivityMargins` (one compiled, vmapped evaluation). Time-periodic plants
    (no frequency response) and speed profiles are refused.
    """
    _frequency_response_plant(loop, "sensitivity_margins")
    w = _check_speeds(omegas)
    if frequencies is None:
        lo, hi, n = DEFAULT_FREQUENCIES
        frequencies = np.geomspace(lo, hi, n)
    f = _check_frequencies(frequencies)
    if not isinstance(loop.plant, HasLevitationLoop):
        raise ValueError(f"sensitivity_margins: {type(loop.plant).__name__} has no levitation loop inside it to "
                         "break at the controller")
    labels = tuple(loop.plant.levitation_loop()[3])
    S, mr = (np.asarray(a) for a in _batch(loop, jnp.asarray(w), jnp.asarray(f)))
    mr = np.asarray(mr)
    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(np.abs(S))
    stable = mr < 0.0
    if not np.all(np.isfinite(db[stable])):
        raise ValueError("sensitivity_margins: |S| is not finite at a stable speed (the plant has a pole on the "
                         "frequency grid)")
    return SensitivityMargins(w, f, labels, db, stable, mr)
