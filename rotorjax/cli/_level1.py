"""``rotorjax level1`` (``--rotor`` or ``--system``): API 684 level-1 stability of an FE rotor (log
decrement of the first forward mode against cross-coupled stiffness at a station;
:func:`rotorjax.fem.level1`)."""

from __future__ import annotations

import math

import numpy as np

from ._common import save_system_of
from ._modes import add_rotor_options
from ._output import emit
from ._parsing import finite_float, parse_range
from ._ucs import parse_node, rotor_of

_MACHINE = (("power", "--power"), ("impeller_diameter", "--impeller-diameter"),
            ("discharge_width", "--discharge-width"))


def add_parser(sub) -> None:
    """Register ``level1`` on the CLI's subparsers."""
    sp = sub.add_parser("level1", help="API 684 level-1 stability of an FE rotor (log decrement of the first "
                                       "forward mode vs cross-coupled stiffness Q, Q0, Q_A, the screening verdict)")
    add_rotor_options(sp)
    sp.add_argument("--speed", type=finite_float, required=True, help="rated speed, rad/s")
    sp.add_argument("--q", default="0:2e5:11", help="cross-coupled stiffness Q, N/m (>= 0, ascending): START:STOP:N "
                                                   "or A,B,C (default 0:2e5:11)")
    sp.add_argument("--station", required=True, metavar="NODE",
                    help="node where Q acts (name or index): mid-span, or the impeller of an overhung rotor")
    sp.add_argument("--qa", type=finite_float, help="anticipated cross coupling Q_A, N/m, in place of the machine data")
    sp.add_argument("--power", type=finite_float, help="stage power, W (Q_A by API 684, with --impeller-diameter "
                                                       "and --discharge-width)")
    sp.add_argument("--impeller-diameter", dest="impeller_diameter", type=finite_float, help="D_c, m")
    sp.add_argument("--discharge-width", dest="discharge_width", type=finite_float,
                    help="H_c, the smaller of the diffuser and impeller discharge widths, m")
    sp.add_argument("--density-ratio", dest="density_ratio", type=finite_float, default=1.0,
                    help="rho_d/rho_s, discharge over suction gas density (default 1)")
    sp.add_argument("--bc", type=finite_float, default=3.0, help="API 684's stage factor B_c (default 3)")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--plot", metavar="FILE", help="write the log decrement vs Q (Q0, Q_A and the 0.1 limit marked)")
    sp.set_defaults(func=run)


def qa_of(args):
    """``Q_A`` (N/m) of ``--qa`` or of the machine data (:func:`rotorjax.fem.api_cross_coupling`), None without."""
    from ..fem import api_cross_coupling

    given = [opt for dest, opt in _MACHINE if getattr(args, dest) is not None]
    if args.qa is not None:
        if given:
            raise ValueError(f"give --qa or the machine data ({', '.join(given)}), not both")
        return float(args.qa)
    if not given:
        return None
    if len(given) < len(_MACHINE):
        missing = [opt for dest, opt in _MACHINE if getattr(args, dest) is None]
        raise ValueError(f"Q_A from the machine data needs {', '.join(missing)} as well")
    return api_cross_coupling(args.power, args.speed, args.impeller_diameter, args.discharge_width,
                              args.density_ratio, args.bc)


def verdict_of(meets):
    """The screening verdict of :attr:`rotorjax.fem.Level1.meets_level1` (None: not decided)."""
    return None if meets is None else ("meets level 1" if meets else "level 2 required")


def run(args) -> int:
    """Print the log decrement per Q, Q0, Q_A, their ratio and the verdict; ``--plot`` writes the curve."""
    from ..fem import level1

    qs = parse_range(args.q, "--q")
    if np.any(qs < 0):
        raise ValueError(f"--q {args.q}: cross-coupled stiffness must be >= 0 (N/m)")
    if not args.speed > 0:
        raise ValueError(f"--speed must be > 0 (rad/s), got {args.speed:g}")
    rotor, name, system = rotor_of(args)
    station = parse_node(rotor, args.station)
    qa = qa_of(args)
    r = level1(rotor, args.speed, qs, station, qa)
    payload = {
        "rotor": name, "speed": r.speed, "station": r.station,
        "q": r.q.tolist(), "log_dec": r.log_decrement.tolist(), "frequency": r.frequency.tolist(),
        "q0": r.q0, "qa": r.qa, "log_dec_at_qa": r.log_decrement_at_qa, "ratio": r.ratio,
        "ratio_at_least": r.ratio_at_least, "verdict": verdict_of(r.meets_level1),
        "units": {"speed": "rad/s", "q": "N/m", "frequency": "rad/s", "q0": "N/m", "qa": "N/m"},
    }
    lines = [f"API 684 level-1 stability, {name}: first forward mode at {r.speed:g} rad/s with cross-coupled "
             f"stiffness Q at node {r.station}",
             "         Q (N/m)   log dec   frequency (rad/s)"]
    for q, d, f in zip(r.q, r.log_decrement, r.frequency):
        lines.append(f"  {q:14.6g}  {d:8.4f}   {f:12.4f}")
    lines.append(f"Q0 = {r.q0:.6g} N/m (log dec 0)" if r.q0 is not None else
                 f"Q0: the log decrement does not reach 0 up to Q = {r.q[-1]:.6g} N/m")
    if qa is not None:
        la = "-" if r.log_decrement_at_qa is None else f"{r.log_decrement_at_qa:.4f}"
        lines.append(f"Q_A = {qa:.6g} N/m, log dec at Q_A = {la}")
        if r.ratio is not None:
            lines.append(f"Q0/Q_A = {r.ratio:.4g}")
        elif r.ratio_at_least is not None:
            lines.append(f"Q0/Q_A >= {r.ratio_at_least:.4g}")
        lines.append(f"verdict: {verdict_of(r.meets_level1) or 'undetermined (Q0 beyond a grid ending below 2 Q_A)'}"
                     " (API 617 2.6.5.6.2 a, b: log dec at Q_A >= 0.1 and Q0/Q_A >= 2; criterion c not evaluated)")
    else:
        lines.append("no Q_A (give --qa or --power, --impeller-diameter, --discharge-width): no verdict")
    emit(args, payload, "\n".join(lines))
    save_system_of(args, system)
    if args.plot:
        _plot(r, name, args.plot)
    return 0


def _plot(r, name: str, path: str) -> None:
    """Log decrement against Q with Q0, Q_A and the 0.1 limit (draws ``r``, computes nothing)."""
    from ..plotting import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    ax.plot(r.q, r.log_decrement, "o-", lw=1.5, ms=4, label="first forward mode")
    ax.axhline(0.1, color="tab:orange", ls="--", lw=1.0, label="log dec 0.1 (criterion a)")
    ax.axhline(0.0, color="k", lw=0.8)
    if r.q0 is not None:
        ax.axvline(r.q0, color="tab:red", ls=":", lw=1.2, label=f"Q0 = {r.q0:.4g} N/m")
    if r.qa is not None:
        ax.axvline(r.qa, color="tab:green", ls="-.", lw=1.2, label=f"Q_A = {r.qa:.4g} N/m")
        if r.log_decrement_at_qa is not None and math.isfinite(r.log_decrement_at_qa):
            ax.plot([r.qa], [r.log_decrement_at_qa], "s", color="tab:green")
    ax.set_xlabel("cross-coupled stiffness Q (N/m)")
    ax.set_ylabel("log decrement (1)")
    ax.set_title(f"API 684 level-1 stability, {name}\nnode {r.station}, {r.speed:g} rad/s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
