"""``rotorjax ucs`` (``--rotor`` or ``--system``): the undamped critical-speed map of an FE rotor
(critical speeds against support stiffness, the bearings' lines and their crossings;
:func:`rotorjax.fem.ucs_map`)."""

from __future__ import annotations

import math

import numpy as np

from ._common import save_system_of
from ._modes import add_rotor_options, system_of
from ._output import emit
from ._parsing import max_grid_points, parse_list


def add_parser(sub) -> None:
    """Register ``ucs`` on the CLI's subparsers."""
    sp = sub.add_parser("ucs", help="undamped critical-speed map of an FE rotor (critical speeds vs support "
                                    "stiffness, the bearings' lines and their crossings)")
    add_rotor_options(sp)
    sp.add_argument("--stiffness", required=True,
                    help="support stiffness, N/m (> 0): START:STOP:N (N points, geometrically spaced) or A,B,C")
    sp.add_argument("--modes", type=int, default=4, help="critical-speed curves (the lowest; default 4)")
    sp.add_argument("--nodes", metavar="A,B,...",
                    help="nodes carrying a spring (names or indices; default: one per bearing of the rotor)")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--plot", metavar="FILE", help="write the map (log-log, bearing lines, crossings marked)")
    sp.set_defaults(func=run)


def parse_log_range(text: str, what: str) -> np.ndarray:
    """A positive grid: ``START:STOP:N`` -> N geometrically spaced points from START to STOP (both ends,
    ``0 < START < STOP``, ``N >= 2``), a list ``A,B,C`` (strictly ascending) or one number; each > 0."""
    form = f"{what} must be a number, a list A,B,C or START:STOP:N (geometric), got {text!r}"
    parts = text.split(":")
    if len(parts) == 3:
        try:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ValueError(form) from None
        if n < 1:
            raise ValueError(f"{what} {text}: empty grid (N must be >= 1)")
        if not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0):
            raise ValueError(f"{what} {text}: START and STOP must be finite and > 0")
        if n > max_grid_points():
            raise ValueError(f"{what} {text}: {n} points exceed the limit of {max_grid_points()} "
                             "(set ROTORJAX_MAX_POINTS to raise it)")
        if n == 1:
            return np.array([a])
        if not b > a:
            raise ValueError(f"{what} {text}: reversed or empty range (STOP must be > START)")
        return np.geomspace(a, b, n)
    if len(parts) != 1:
        raise ValueError(form)
    try:
        values = np.asarray(parse_list(text, what), dtype=float)
    except ValueError:
        raise ValueError(form) from None
    if np.any(values <= 0):
        raise ValueError(f"{what} {text}: values must be > 0")
    if np.any(np.diff(values) <= 0):
        raise ValueError(f"{what} {text}: the values of a list must be strictly ascending")
    return values


def parse_node(rotor, text: str):
    """A node of ``rotor`` named on the command line: its name, else its index (ValueError if neither)."""
    text = text.strip()
    if text in rotor.names():
        return text
    try:
        return rotor.node_index(int(text))
    except ValueError:
        raise ValueError(f"no node {text!r} on the rotor (give a node name or an index 0..{rotor.n_nodes - 1})") \
            from None


def rotor_of(args):
    """``(rotor, its name, system or None)`` of ``--rotor`` / ``--system`` (default: the thesis shaft)."""
    from ..fem import load_rotor, thesis_shaft

    system = system_of(args)
    if system is not None:
        return system.rotor, f"{system.rotor.name} of {args.system}", system
    if args.rotor:
        return load_rotor(args.rotor), args.rotor, None
    return thesis_shaft(), "thesis shaft", None


def run(args) -> int:
    """Print the critical speeds per stiffness and the crossings with the bearings' lines;
    ``--plot`` writes the map."""
    from ..fem import ucs_map

    stiffness = parse_log_range(args.stiffness, "--stiffness")
    if args.modes < 1:
        raise ValueError(f"--modes must be >= 1, got {args.modes}")
    rotor, name, system = rotor_of(args)
    nodes = None
    if args.nodes is not None:
        nodes = tuple(parse_node(rotor, t) for t in args.nodes.split(",") if t.strip())
        if not nodes:
            raise ValueError(f"--nodes must name at least one node, got {args.nodes!r}")
    elif not (rotor.bearings or rotor.bearing_tables):
        raise ValueError(f"{name} has no bearings: give the spring nodes with --nodes A,B")
    m = ucs_map(rotor, stiffness, args.modes, nodes)
    wn = np.asarray(m.critical_speeds)
    payload = {
        "rotor": name,
        "nodes": [int(n) for n in m.nodes],
        "stiffness": m.stiffness.tolist(),
        "critical_speeds": wn.T.tolist(),
        "bearing_lines": [{"bearing": ln.bearing, "name": ln.name, "node": ln.node, "coefficient": ln.coefficient,
                           "speeds": np.asarray(ln.speeds).tolist(), "stiffness": np.asarray(ln.stiffness).tolist()}
                          for ln in m.lines],
        "crossings": [{"bearing": x.bearing, "name": x.name, "node": x.node, "coefficient": x.coefficient,
                       "mode": x.mode, "speed": x.speed, "speed_rpm": x.speed * 30 / math.pi,
                       "stiffness": x.stiffness} for x in m.intersections],
        "units": {"stiffness": "N/m", "critical_speeds": "rad/s", "speeds": "rad/s", "speed": "rad/s"},
    }
    lines = [f"undamped critical-speed map, {name}: critical speeds (rad/s) per support stiffness (N/m), "
             f"springs at nodes {', '.join(str(n) for n in m.nodes)}"]
    for k, row in zip(m.stiffness, wn):
        lines.append(f"  {k:11.4e}: " + "  ".join(f"{w:11.3f}" for w in row))
    if m.intersections:
        lines.append("critical speeds on the bearings' stiffness (crossings of the bearing lines):")
        for x in m.intersections:
            lines.append(f"  {x.name or 'bearing ' + str(x.bearing):>16s} (node {x.node}, {x.coefficient})  mode {x.mode}  "
                         f"{x.speed:12.4f} rad/s  {x.speed * 30 / math.pi:10.1f} rpm  at {x.stiffness:.4e} N/m")
    elif m.lines:
        lines.append("no crossing of the bearing lines with the map")
    emit(args, payload, "\n".join(lines))
    save_system_of(args, system)
    if args.plot:
        _plot(m, name, args.plot)
    return 0


def _plot(m, name: str, path: str) -> None:
    """The map on log-log axes: curves, bearing lines, crossings (draws ``m``, computes nothing)."""
    from ..plotting import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    wn = np.asarray(m.critical_speeds)
    for i in range(wn.shape[1]):
        ax.loglog(m.stiffness, wn[:, i], "-", lw=1.6, label=f"mode {i}")
    styles = ("--", ":", "-.", (0, (5, 1, 1, 1)))
    for j, ln in enumerate(m.lines):
        k, s = np.asarray(ln.stiffness), np.asarray(ln.speeds)
        pos = (k > 0) & (s > 0)  # a log axis has no speed 0 and no k <= 0
        if pos.any():
            ax.loglog(k[pos], s[pos], linestyle=styles[j % len(styles)], color="k",
                      lw=1.0, label=f"{ln.name or 'bearing ' + str(ln.bearing)} {ln.coefficient}")
    if m.intersections:
        ax.loglog([x.stiffness for x in m.intersections], [x.speed for x in m.intersections], "o", mfc="none",
                  mec="r", ms=8, mew=1.5, label="critical speeds (crossings)")
    ax.set_xlabel("support stiffness k (N/m)")
    ax.set_ylabel("critical speed (rad/s)")
    ax.set_title(f"Undamped critical-speed map, {name}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
