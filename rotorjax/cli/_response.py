"""``rotorjax response MODEL``: the steady-state unbalance response of the non-adaptive loop over speed
(amplitude and phase per displacement signal, the critical speeds, amplification factors and
separation margins in the API 684 style; :mod:`rotorjax.response`)."""

from __future__ import annotations

import math

from ._common import plant_of, refuse_set_and_option, save_system_of
from ._output import emit
from ._parsing import add_common, finite_float, parse_range, parse_sets


def add_parser(sub) -> None:
    """Register ``response`` on the CLI's subparsers."""
    sp = sub.add_parser("response", help="steady-state unbalance response over speed (Bode, critical speeds, "
                        "API 684 amplification factor and separation margin)")
    add_common(sp)
    sp.add_argument("--omega", required=True, help="speeds, rad/s (> 0): START:STOP:N or A,B,C")
    sp.add_argument("--imbalance", type=finite_float,
                    help="static imbalance u (the model's parameter u; `rotorjax params MODEL` gives its unit; "
                         "default: the preset's)")
    sp.add_argument("--operating", metavar="LO:HI", help="operating speed range, rad/s, for the separation margins")
    sp.add_argument("--plot", metavar="FILE", help="write a PNG: Bode (amplitude, phase vs speed) and polar plots")
    sp.set_defaults(func=run)


def parse_operating(text: str):
    """``--operating LO:HI`` -> ``(LO, HI)`` rad/s with ``0 < LO <= HI``."""
    form = f"--operating must be LO:HI (rad/s, 0 < LO <= HI), got {text!r}"
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(form)
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(form) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(form)
    return lo, hi


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def run(args) -> int:
    """Print the amplitude and phase per speed and signal, and the critical speeds."""
    from ..loop import ClosedLoop
    from ..response import critical_speeds, unbalance_response

    omegas = parse_range(args.omega)
    operating = parse_operating(args.operating) if args.operating is not None else None
    overrides = parse_sets(args.set)
    refuse_set_and_option(overrides, {"u": args.imbalance})
    if args.imbalance is not None:
        overrides["u"] = args.imbalance
    spec, plant, system = plant_of(args, overrides)
    save_system_of(args, system)
    preset = getattr(args, "preset", None) or spec.default_preset
    resp = unbalance_response(ClosedLoop(plant), omegas)
    peaks = critical_speeds(resp, operating)
    amp, ph, st = resp.amplitude, resp.phase, resp.stable
    payload = {
        "model": spec.name,
        "preset": preset,
        "omega": [float(w) for w in resp.omegas],
        "frequency": [float(f) for f in resp.frequencies],
        "signals": list(resp.labels),
        "amplitude": [[float(a) for a in row] if s else None for row, s in zip(amp, st)],
        "phase": [[float(p) for p in row] if s else None for row, s in zip(ph, st)],
        "stable": [bool(s) for s in st],
        "max_real": [float(v) for v in resp.max_real],
        "operating": list(operating) if operating else None,
        "critical_speeds": [{k: (_num(v) if isinstance(v, float) else v) for k, v in c.as_dict().items()}
                            for c in peaks],
    }
    labels = resp.labels
    lines = [f"{spec.name} ({preset}): steady-state unbalance response of the non-adaptive loop "
             "(amplitude um, phase deg; '-' where the loop is unstable: no steady state)"]
    lines.append("  Omega rad/s  " + "  ".join(f"{lab:>20s}" for lab in labels))
    for w, row_a, row_p, s in zip(resp.omegas, amp, ph, st):
        cells = [f"{a * 1e6:11.5g} {math.degrees(p):8.2f}" if s else f"{'-':>20s}" for a, p in zip(row_a, row_p)]
        lines.append(f"  {w:11.4f}  " + "  ".join(cells))
    if not peaks:
        lines.append("critical speeds: no resonance peak at the stable speeds of the grid")
    for c in peaks:
        af = "n/a (half-power points outside the stable grid)" if c.amplification_factor is None \
            else f"{c.amplification_factor:.4g} (N1 {c.n1:.6g}, N2 {c.n2:.6g} rad/s)"
        line = f"critical speed {c.signal}: {c.speed:.6g} rad/s, peak {c.amplitude * 1e6:.6g} um, AF {af}"
        if c.margin_required is not None:
            line += (f"; separation margin required {c.margin_required:.3g} %, actual {c.margin_actual:.3g} % "
                     f"({'meets' if c.meets else 'FAILS'})")
        lines.append(line)
    emit(args, payload, "\n".join(lines))
    if args.plot:
        from ..response_plots import plot_unbalance_response

        plot_unbalance_response(resp, peaks, operating, f"{spec.name} ({preset}): unbalance response", args.plot)
    return 0
