"""API 684 / API 617 level-1 stability: log decrement against added cross-coupled stiffness.

At the rated speed ``Omega`` a destabilising cross-coupled stiffness ``Q`` (N/m) is added at one
station (mid-span of a between-bearing rotor, the impeller(s) of an overhung one):

    ``f_x = -Q y,  f_y = +Q x``   (``kxy = Q, kyx = -Q``, as ROSS' ``run_level1``)    (L1.1)

a tangential force in the sense of forward whirl. The log decrement of the first forward mode,

    ``delta(Q) = 2 pi zeta / sqrt(1 - zeta^2)``,  ``zeta = -Re s / |s|``                (L1.2)

falls with ``Q``; ``Q0`` is where it crosses zero. API 684's anticipated cross coupling of a
compressor stage (Wachel's formula) is

    ``Q_A = B_c T / (D_c H_c) * (rho_d / rho_s)``,  ``T = P / Omega``                  (L1.3)

(``P`` the stage power, ``B_c = 3``, ``D_c`` the impeller diameter, ``H_c`` the smaller of the
diffuser and the impeller discharge width; SI base units here. API writes it
``Q_A = P B_c C rho_d / (D_c H_c N rho_s)`` with ``C = 63`` for hp, in, rpm and klbf/in, ``63 HP/N``
being the torque in klbf in). The level-1 screening
asks for a level-2 analysis when ``Q0 / Q_A < 2`` or ``delta(Q_A) < 0.1`` (API 617 7th ed.
2.6.5.6.2 a and b); its third criterion (``2 <= Q0/Q_A < 10`` with the critical speed ratio in
region B of the CSR-density chart) needs the gas density and is not evaluated here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Union

import numpy as np

from ._campbell import log_decrement
from ._modal import complex_modes
from ._rotor import Bearing, Rotor

__all__ = ["Level1", "api_cross_coupling", "level1"]

#: API 684's stage factor ``B_c`` of (L1.3).
API_BC = 3.0


def api_cross_coupling(power: float, speed: float, impeller_diameter: float, discharge_width: float,
                       density_ratio: float = 1.0, bc: float = API_BC) -> float:
    """API 684 anticipated cross-coupled stiffness ``Q_A`` of one stage, (L1.3), N/m.

    Parameters
    ----------
    power : float
        Rated power of the stage, W (> 0).
    speed : float
        Rated speed, rad/s (> 0).
    impeller_diameter : float
        ``D_c``, m (> 0).
    discharge_width : float
        ``H_c``, the smaller of the diffuser and impeller discharge widths, m (> 0).
    density_ratio : float
        ``rho_d / rho_s``, discharge over suction gas density (> 0; 1 for a pump or turbine).
    bc : float
        ``B_c`` (default 3, API 684).

    Returns
    -------
    float
        ``Q_A``, N/m. Sum the stages' values for a multi-stage machine.
    """
    vals = dict(power=power, speed=speed, impeller_diameter=impeller_diameter, discharge_width=discharge_width,
                density_ratio=density_ratio, bc=bc)
    for k, v in vals.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(v)) or not float(v) > 0:
            raise ValueError(f"{k} must be a finite number > 0, got {v!r}")
    return float(bc) * float(power) / float(speed) / (float(impeller_diameter) * float(discharge_width)) \
        * float(density_ratio)


@dataclasses.dataclass(frozen=True)
class Level1:
    """Level-1 stability result (see :func:`level1`).

    Attributes
    ----------
    speed : float
        Rated speed, rad/s.
    station : int
        Node where ``Q`` acts.
    q : (n_q,) float
        Added cross-coupled stiffness, N/m.
    log_decrement : (n_q,) float
        ``delta(Q)`` of the first forward mode, (L1.2) (NaN where the rotor has no forward mode).
    frequency : (n_q,) float
        Its damped natural frequency, rad/s.
    q0 : float or None
        ``Q`` where ``delta`` crosses zero (the first crossing on the grid, solved exactly), N/m;
        None if it does not cross in the grid.
    qa : float or None
        Anticipated cross coupling ``Q_A``, N/m (given by the user, e.g. :func:`api_cross_coupling`).
    log_decrement_at_qa : float or None
        ``delta(Q_A)`` (computed at ``Q_A``, not interpolated).
    ratio : float or None
        ``Q0 / Q_A`` (None without ``Q_A`` or ``Q0``).
    ratio_at_least : float or None
        ``max(q) / Q_A`` where ``Q0`` is beyond the grid (the ratio is at least this).
    meets_level1 : bool or None
        ``delta(Q_A) >= 0.1`` and ``Q0 / Q_A >= 2`` (criteria a, b of API 617 2.6.5.6.2); None
        without ``Q_A``, or where ``Q0`` is beyond a grid that ends below ``2 Q_A``.
    """

    speed: float
    station: int
    q: np.ndarray
    log_decrement: np.ndarray
    frequency: np.ndarray
    q0: Optional[float]
    qa: Optional[float]
    log_decrement_at_qa: Optional[float]
    ratio: Optional[float]
    ratio_at_least: Optional[float]
    meets_level1: Optional[bool]


def _first_forward(rotor: Rotor, speed: float):
    """``(log decrement, frequency)`` of the lowest oscillating, non-backward, non-rigid mode."""
    cm = complex_modes(rotor, speed)
    for k in range(cm.eigenvalues.size):
        if cm.rigid[k] or cm.whirl[k] in ("backward", "rigid") or not cm.frequencies[k] > 0:
            continue
        return float(log_decrement(cm.damping_ratios[k])), float(cm.frequencies[k])
    return math.nan, math.nan


def level1(rotor: Rotor, speed: float, q, station: Union[int, str], qa: Optional[float] = None) -> Level1:
    """Log decrement of the first forward mode against cross-coupled stiffness at a station.

    Parameters
    ----------
    rotor : Rotor
        With its bearings (speed-dependent ones are evaluated at ``speed``).
    speed : float
        Rated speed ``Omega``, rad/s.
    q : (n_q,) array
        Cross-coupled stiffness ``Q`` (N/m, finite, >= 0, increasing) of (L1.1).
    station : int or str
        Node where ``Q`` acts (index or name).
    qa : float, optional
        Anticipated cross coupling ``Q_A``, N/m (> 0), e.g. from :func:`api_cross_coupling`.

    Returns
    -------
    Level1
        ``delta(Q)`` (L1.2) on the grid; ``Q0`` refined by Brent's method on ``delta(Q)`` between the
        two grid points around the first sign change; ``delta(Q_A)`` and the screening criteria.

    Notes
    -----
    The first forward mode is the lowest-frequency oscillating mode whose whirl is not backward,
    as in ROSS' ``run_level1`` (which takes the first mode not classified ``"Backward"``); the
    whirl is :func:`rotorjax.fem.complex_modes`' classification.
    """
    from scipy.optimize import brentq

    if not isinstance(rotor, Rotor):
        raise ValueError(f"rotor must be a rotorjax.fem.Rotor, got {type(rotor).__name__}")
    speed = float(speed)
    if not math.isfinite(speed):
        raise ValueError(f"speed must be finite, got {speed!r}")
    qs = np.atleast_1d(np.asarray(q, dtype=float))
    if qs.ndim != 1 or qs.size == 0 or not np.all(np.isfinite(qs)) or np.any(qs < 0):
        raise ValueError("q must be a 1-D array of finite cross-coupled stiffnesses >= 0 (N/m)")
    if np.any(np.diff(qs) <= 0):
        raise ValueError("q must be increasing")
    if qa is not None:
        qa = float(qa)
        if not (math.isfinite(qa) and qa > 0):
            raise ValueError(f"qa must be finite and > 0 (N/m), got {qa!r}")
    node = rotor.node_index(station)
    base = rotor.at_speed(speed)

    def at(Q: float):
        r = dataclasses.replace(base, bearings=tuple(base.bearings) + (
            Bearing(node=node, kxx=0.0, kyy=0.0, kxy=float(Q), kyx=-float(Q), name="level-1 cross coupling"),))
        return _first_forward(r, speed)

    res = np.array([at(Q) for Q in qs])
    ld, freq = res[:, 0], res[:, 1]
    q0 = None
    for j in range(qs.size - 1):
        a, b = ld[j], ld[j + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == 0:
            q0 = float(qs[j])
            break
        if a * b < 0 or b == 0:
            try:
                q0 = float(brentq(lambda Q: at(Q)[0], qs[j], qs[j + 1], xtol=1e-10 * qs[j + 1], rtol=1e-13))
            except ValueError:  # the mode followed changes inside the bracket: keep the grid's estimate
                q0 = float(qs[j] - a * (qs[j + 1] - qs[j]) / (b - a))
            break
    if q0 is None and ld.size and np.isfinite(ld[-1]) and ld[-1] == 0:
        q0 = float(qs[-1])
    ld_a = ratio = at_least = meets = None
    if qa is not None:
        ld_a = at(qa)[0]
        ld_a = None if not math.isfinite(ld_a) else float(ld_a)
        if q0 is not None:
            ratio = q0 / qa
            meets = bool(ld_a is not None and ld_a >= 0.1 and ratio >= 2.0)
        else:
            at_least = float(qs[-1] / qa)
            if ld_a is not None and ld_a < 0.1:
                meets = False
            elif ld_a is not None and at_least >= 2.0 and np.all(np.isfinite(ld)):
                meets = True
    return Level1(speed=speed, station=node, q=qs, log_decrement=ld, frequency=freq, q0=q0, qa=qa,
                  log_decrement_at_qa=ld_a, ratio=ratio, ratio_at_least=at_least, meets_level1=meets)
