"""Back end of the ``rotorjax modes`` command."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ._elements import check_beam
from ._sparse import lowest_modes
from ._thesis_shaft import thesis_shaft
from ._toml import load_rotor

__all__ = ["modes_command"]


def modes_command(
    rotor_file: Optional[str] = None,
    speed: float = 0.0,
    beam: Optional[str] = None,
    n: int = 8,
    rotor=None,
) -> dict:
    """Natural frequencies and whirl of a rotor at one spin speed.

    The lowest ``n`` modes by a sparse shift-invert solve (:func:`lowest_modes`):
    time and memory linear in the element count.

    Parameters
    ----------
    rotor_file : str or None
        TOML rotor description; ``None`` uses the thesis shaft
        (:func:`thesis_shaft`).
    speed : float
        Spin speed ``Omega``, rad/s.
    beam : str or None
        ``"timoshenko"``, ``"euler-bernoulli"`` or ``"rayleigh"``; ``None``
        keeps the rotor's own (thesis shaft: Euler-Bernoulli, TOML: its ``beam``
        key, default Timoshenko).
    n : int
        Number of (non-rigid) natural frequencies to report.
    rotor : :class:`Rotor` or None
        A rotor object instead of ``rotor_file`` (e.g. a system file's, ``rotorjax modes --system``);
        give one of the two at most.

    Returns
    -------
    dict
        JSON-serialisable:

        * ``"natural_frequencies_rad_s"``: the lowest ``n`` damped natural
          frequencies ``|Im s|`` (rad/s), ascending; at ``speed = 0`` each
          whirl pair of an isotropic rotor is listed twice (backward, forward);
        * ``"whirl"``: ``"forward"``, ``"backward"`` or ``"planar"`` per entry;
        * ``"damping_ratios"``: per entry;
        * ``"rigid_body_modes"``: frequencies of the modes with
          ``|s| < 1e-6 omega_max`` (zero-frequency rigid-body motion of a
          free-free rotor, two per plane; computed values, zero to about
          ``1e-9 omega_max``), left out of the list above;
        * ``"beam"``, ``"rotor"`` (name), ``"rotor_file"``, ``"speed_rad_s"``,
          ``"boundary"`` (``"free-free"`` or ``"bearings"``), ``"n_nodes"``.
        The analysis is free-free unless the rotor has bearings. At
        ``speed > 0`` the rigid tilt of a free-free rotor becomes a forward
        nutation mode at about ``speed * Ip / Id`` (total polar over diametral
        inertia about the centre of mass); it is a genuine natural frequency and
        is listed as such.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    speed = float(speed)
    if not math.isfinite(speed):
        raise ValueError(f"speed must be finite, got {speed!r}")
    if rotor is not None:
        if rotor_file is not None:
            raise ValueError("give rotor_file or rotor, not both")
        if beam is not None:
            rotor = rotor.with_beam(beam)
    elif rotor_file is None:
        rotor = thesis_shaft(check_beam(beam) if beam is not None else "euler-bernoulli")
    else:
        rotor = load_rotor(rotor_file)
        if beam is not None:
            rotor = rotor.with_beam(beam)
    cm = lowest_modes(rotor, speed, int(n))
    keep = np.nonzero(~cm.rigid)[0][: int(n)]
    rigid = np.nonzero(cm.rigid)[0]
    return {
        "rotor": rotor.name,
        "rotor_file": None if rotor_file is None else str(rotor_file),
        "beam": rotor.beam,
        "speed_rad_s": speed,
        "boundary": "bearings" if rotor.bearings or rotor.bearing_tables else "free-free",
        "n_nodes": rotor.n_nodes,
        "natural_frequencies_rad_s": [float(cm.frequencies[k]) for k in keep],
        "whirl": [cm.whirl[k] for k in keep],
        "damping_ratios": [float(cm.damping_ratios[k]) for k in keep],
        "rigid_body_modes": [float(cm.frequencies[k]) for k in rigid],
    }
