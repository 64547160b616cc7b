"""``rotorjax margins MODEL``: ISO 14839-3 sensitivity peaks of the levitation loop over speed, per
bearing axis, and their zones A/B/C/D (:mod:`rotorjax.margins`)."""

from __future__ import annotations

import math

import numpy as np

from ._common import plant_of, save_system_of
from ._output import emit
from ._parsing import add_common, max_grid_points, parse_range, parse_sets


def add_parser(sub) -> None:
    """Register ``margins`` on the CLI's subparsers."""
    sp = sub.add_parser("margins", help="ISO 14839-3 sensitivity peaks and zones of the levitation loop over speed")
    add_common(sp)
    sp.add_argument("--omega", required=True, help="speeds, rad/s: START:STOP:N or A,B,C")
    sp.add_argument("--freq", metavar="START:STOP:N", default="1:1e4:1000",
                    help="frequency grid, rad/s, N log-spaced points (default 1:1e4:1000)")
    sp.add_argument("--plot", metavar="FILE", help="write a PNG of |S| against frequency with the zone limits")
    sp.set_defaults(func=run)


def parse_log_range(text: str, what: str = "--freq") -> np.ndarray:
    """``START:STOP:N`` -> N log-spaced points from START to STOP (``0 < START < STOP``, N >= 2)."""
    form = f"{what} must be START:STOP:N with 0 < START < STOP and N >= 2 (log-spaced), got {text!r}"
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(form)
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(form) from None
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a < b and n >= 2):
        raise ValueError(form)
    if n > max_grid_points():
        raise ValueError(f"{what} {text}: {n} points exceed the limit of {max_grid_points()} "
                         "(set ROTORJAX_MAX_POINTS to raise it)")
    return np.geomspace(a, b, n)


def run(args) -> int:
    """Print the sensitivity peak (dB), its frequency and the zone per speed and axis."""
    from ..loop import ClosedLoop
    from ..margins import ZONE_LIMITS_DB, sensitivity_margins

    omegas = parse_range(args.omega)
    freqs = parse_log_range(args.freq)
    spec, plant, system = plant_of(args, parse_sets(args.set))
    save_system_of(args, system)
    preset = getattr(args, "preset", None) or spec.default_preset
    res = sensitivity_margins(ClosedLoop(plant), omegas, freqs)
    peak, fpk, zone = res.peak_db, res.peak_frequency, res.zone
    payload = {
        "model": spec.name,
        "preset": preset,
        "omega": [float(w) for w in res.omegas],
        "axes": list(res.labels),
        "frequency_grid": {"start": float(freqs[0]), "stop": float(freqs[-1]), "n": int(freqs.size)},
        "sensitivity_peak": [[float(v) for v in row] if s else None for row, s in zip(peak, res.stable)],
        "peak_frequency": [[float(v) for v in row] if s else None for row, s in zip(fpk, res.stable)],
        "zone": zone,
        "stable": [bool(s) for s in res.stable],
        "max_real": [float(v) for v in res.max_real],
        "zone_limits_db": dict(ZONE_LIMITS_DB),
    }
    lines = [f"{spec.name} ({preset}): sensitivity at the levitation controller, ISO 14839-3 "
             "(peak dB at rad/s, zone; A < 9.5 dB, B < 12, C < 14, D above)"]
    lines.append("  Omega rad/s  " + "  ".join(f"{lab:>22s}" for lab in res.labels))
    for w, p_row, f_row, z_row, s in zip(res.omegas, peak, fpk, zone, res.stable):
        cells = [f"{p:6.2f} dB @ {f:8.4g} {z}" if s else f"{'unstable':>22s}" for p, f, z in zip(p_row, f_row, z_row)]
        lines.append(f"  {w:11.4f}  " + "  ".join(cells))
    emit(args, payload, "\n".join(lines))
    if args.plot:
        from ..response_plots import plot_sensitivity

        plot_sensitivity(res, f"{spec.name} ({preset}): sensitivity at the levitation controller", args.plot)
    return 0
