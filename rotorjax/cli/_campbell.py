"""``rotorjax campbell``: the Campbell diagram of a finite-element rotor."""

from __future__ import annotations

import numpy as np

from ..fem import campbell, load_rotor, thesis_shaft
from ._modes import check_rotor_file
from ._output import emit
from ._parsing import parse_range


def add_parser(sub) -> None:
    """Register ``campbell`` on the CLI's subparsers."""
    sp = sub.add_parser("campbell", help="Campbell diagram of an FE rotor (natural frequencies vs spin speed)")
    sp.add_argument("--rotor", metavar="FILE.toml", help="rotor description (default: the thesis shaft)")
    sp.add_argument("--speed", required=True, help="spin speeds START:STOP:N, rad/s")
    sp.add_argument("--n", type=int, default=8, help="modes per speed")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--plot", metavar="FILE")
    sp.set_defaults(func=run)


def run(args) -> int:
    """Print the natural frequencies (and whirl) per spin speed; ``--plot`` writes the diagram."""
    check_rotor_file(args.rotor)
    if args.n < 1:
        raise ValueError(f"--n must be >= 1, got {args.n}")
    speeds = parse_range(args.speed, "--speed")
    rotor = load_rotor(args.rotor) if args.rotor else thesis_shaft()
    cd = campbell(rotor, speeds, n_modes=args.n)
    payload = {"rotor": args.rotor or "thesis shaft", "speeds_rad_s": speeds.tolist(),
               "frequencies_rad_s": np.where(np.isnan(cd.frequencies), None, cd.frequencies).tolist(),
               "whirl": cd.whirl.tolist()}
    lines = [f"Campbell diagram, {payload['rotor']}: natural frequencies (rad/s) per speed"]
    for i, w in enumerate(speeds):
        lines.append(f"  {w:10.3f}: " + "  ".join(f"{f:9.3f}{(wh or ' ')[0]}"
                                                  for f, wh in zip(cd.frequencies[i], cd.whirl[i])))
    emit(args, payload, "\n".join(lines))
    if args.plot:
        from ..plotting import plot_campbell

        plot_campbell(cd, payload["rotor"], args.plot)
    return 0
