"""``rotorjax campbell``: the Campbell diagram of a thesis plant in closed loop (MODEL), of a system
file (``--system``: closed loop, or its FE rotor) or of an FE rotor (``--rotor``).

``--loop`` names the case: ``closed`` (rotor + AMBs + levitation + controller,
:func:`rotorjax.campbell.closed_loop_campbell`; the default for MODEL), ``springs`` (the FE rotor
on its bearing elements as springs, :func:`rotorjax.fem.campbell`) or ``free`` (the free-free FE
rotor). The default for ``--rotor`` and ``--system`` is ``springs`` where the rotor has bearing
elements and ``free`` where it has none. The text, the JSON's ``case`` and the plot's title say
which."""

from __future__ import annotations

import numpy as np

from ._common import save_system_of
from ._modes import add_rotor_options, system_of
from ._output import emit
from ._parsing import model_help, parse_list, parse_range, parse_sets

CONTROLLERS = ("none", "fixed", "adr")


def add_parser(sub) -> None:
    """Register ``campbell`` on the CLI's subparsers."""
    sp = sub.add_parser("campbell", help="Campbell diagram (natural frequencies vs spin speed, whirl, damping, "
                                         "critical speeds): a model in closed loop, or an FE rotor")
    sp.add_argument("model", nargs="?", metavar="MODEL", help=model_help() + " (closed loop; or --rotor/--system)")
    add_rotor_options(sp)
    sp.add_argument("--speed", "--omega", dest="speed", required=True,
                    help="spin speeds, rad/s: START:STOP:N or A,B,C")
    sp.add_argument("--loop", metavar="CASE", help="closed (rotor, AMBs and controller; default for MODEL), "
                    "springs (the FE rotor on its bearings as springs) or free (free-free FE rotor); default for "
                    "--rotor/--system: springs, or free for a rotor without bearings")
    sp.add_argument("--preset", help="MODEL's parameter set (see `rotorjax params MODEL`)")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override a plant parameter of MODEL or of the --system file (closed loop)")
    sp.add_argument("--controller", metavar="KIND", help="closed loop: none (the plant's levitation alone; default "
                    "for MODEL), fixed (plus the fixed gain) or adr (plus ADR frozen at --gp); default for --system: "
                    "the file's")
    sp.add_argument("--gp", metavar="G or G1,G2,...", help="closed loop: ADR's gain Gp frozen at G times identity "
                    "or at diag(G1, G2, ...), in the controller's units (default 0; Hp moves no eigenvalue)")
    sp.add_argument("--n", type=int, default=8, help="modes tracked (the lowest at the first speed)")
    sp.add_argument("--harmonics", default="1", metavar="H1,H2,...",
                    help="orders h of the excitation lines omega = h*Omega whose crossings are the critical "
                         "speeds (default 1: synchronous; closed loop: forward-whirl crossings)")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--plot", metavar="FILE", help="write the diagram (log decrement as colour where it varies)")
    sp.set_defaults(func=run)


def _case(args, system) -> str:
    """The case of ``--loop`` (checked), or its default."""
    fe = args.model is None
    if args.loop is None:
        if not fe:
            return "closed"
        return None  # springs or free, decided by the rotor's bearings
    from ..campbell import CAMPBELL_CASES

    if args.loop not in CAMPBELL_CASES:
        raise ValueError(f"--loop must be one of {', '.join(CAMPBELL_CASES)}, got {args.loop!r}")
    if args.loop == "closed" and fe and system is None:
        raise ValueError("--loop closed needs MODEL or --system FILE.toml (a rotor file has no AMBs or controller)")
    if args.loop != "closed" and not fe:
        raise ValueError(f"--loop {args.loop} needs an FE rotor (--rotor or --system); MODEL {args.model} is "
                         "analysed in closed loop")
    return args.loop


def _check_closed_options(args, case) -> None:
    if case == "closed":
        if args.controller is not None and args.controller not in CONTROLLERS:
            raise ValueError(f"--controller must be one of {', '.join(CONTROLLERS)}, got {args.controller!r}")
        if args.gp is not None and args.controller == "none":
            raise ValueError("--gp freezes ADR's gain; it needs --controller adr or fixed")
        return
    for option, value in (("--controller", args.controller), ("--gp", args.gp), ("--set", args.set),
                          ("--preset", args.preset)):
        if value is not None:
            raise ValueError(f"{option} applies to the closed loop (--loop closed), not to --loop {case}")


def _crit_rows(cd):
    return [{"speed_rad_s": c.speed, "frequency_rad_s": c.frequency, "harmonic": c.harmonic, "mode": c.mode,
             "whirl": c.whirl, "damping_ratio": c.damping_ratio, "log_decrement": c.log_decrement}
            for c in cd.critical_speeds]


def _closed(args, system, speeds, harmonics):
    """``(diagram, name, description, extra JSON)`` of the closed loop."""
    import equinox as eqx
    import jax.numpy as jnp

    from ..campbell import closed_loop_campbell, frozen_gain_feedback
    from ..loop import ClosedLoop
    from ..models import get_model

    overrides = parse_sets(args.set)
    if system is None:
        spec = get_model(args.model)
        preset = spec.check_preset(args.preset)
        plant = spec.make_plant(args.preset, overrides)
        kind = args.controller or ("adr" if args.gp is not None else "none")
        name = f"{spec.name} ({preset})"
    else:
        if args.preset is not None:
            raise ValueError("--preset names data of a registered model; it does not apply to --system")
        system = system.replace(overrides)
        spec, preset = system.model(), "system"
        plant = spec.make_plant()
        kind = args.controller or system.controller
        if kind == "none" and args.gp is not None:
            kind = "adr"
        name = f"system {system.name} ({args.system})"
    # adaptation switched off: ADR's gains stay where they are frozen
    ctrl = spec.make_controller(kind, preset, plant, dG=0.0, dH=0.0)
    feedback, gp = None, None
    if args.gp is not None:
        values = parse_list(args.gp, "--gp")
        m = plant.n_inputs
        if len(values) not in (1, m):
            raise ValueError(f"--gp takes one value or {m} (the diagonal of Gp), got {len(values)}")
        adr = spec.make_adr(preset, plant, 0.0, 0.0, 0.0, 0.0)
        state = adr.init_state(plant)
        Gp = np.diag(values * m if len(values) == 1 else values)
        try:
            state = eqx.tree_at(lambda s: s.Gp, state, jnp.asarray(Gp, dtype=float))
        except AttributeError:
            raise ValueError(f"--gp: the {spec.name} model's ADR ({type(adr).__name__}) has no plain gain state Gp to "
                             "freeze") from None
        feedback = frozen_gain_feedback(adr, plant, state)
        gp = [float(v) for v in np.diag(Gp)]
    cd = closed_loop_campbell(ClosedLoop(plant, ctrl), speeds, n_modes=args.n, harmonics=harmonics,
                              feedback=feedback)
    parts = ["levitation"] + (["fixed gain"] if kind == "fixed" else [])
    if gp is not None:
        parts.append("ADR frozen at Gp = " + ("diag(" + ", ".join(f"{v:g}" for v in gp) + ")"
                                              if len(set(gp)) > 1 else f"{gp[0]:g}"))
    description = " + ".join(parts)
    extra = {"model": spec.name, "preset": preset, "controller": kind, "gp": gp}
    return cd, name, description, extra, system


def run(args) -> int:
    """Print the tracked natural frequencies (and whirl) per speed and the critical speeds of the
    case; ``--plot`` writes the diagram."""
    from ..campbell import CAMPBELL_CASES

    if args.model is not None and (args.rotor is not None or args.system is not None):
        raise ValueError(f"give MODEL, --rotor or --system, not more than one (got {args.model!r} and "
                         f"{'--rotor' if args.rotor is not None else '--system'})")
    if args.model is not None and args.save_system is not None:
        raise ValueError("--save-system needs --system FILE.toml")
    system = system_of(args) if args.model is None else None
    case = _case(args, system)
    if args.n < 1:
        raise ValueError(f"--n must be >= 1, got {args.n}")
    speeds = parse_range(args.speed, "--speed")
    harmonics = parse_list(args.harmonics, "--harmonics")
    if not harmonics or any(not h > 0 for h in harmonics):
        raise ValueError(f"--harmonics must be numbers > 0, got {args.harmonics!r}")
    _check_closed_options(args, case or "springs")
    extra = {}
    if case == "closed":
        cd, name, description, extra, system = _closed(args, system, speeds, harmonics)
        title_case = f"{CAMPBELL_CASES[case]} ({description})"
    else:
        from ..fem import campbell, load_rotor, thesis_shaft

        rotor = system.rotor if system is not None else (load_rotor(args.rotor) if args.rotor else thesis_shaft())
        if case is None:
            case = "springs" if rotor.bearings or rotor.bearing_tables else "free"
        if case == "springs" and not (rotor.bearings or rotor.bearing_tables):
            raise ValueError("--loop springs: the rotor has no bearing elements (give --loop free, or --loop closed "
                             "with --system)")
        cd = campbell(rotor, speeds, n_modes=args.n, supports=case == "springs", harmonics=harmonics)
        name = args.rotor or (f"{rotor.name} of {args.system}" if system is not None else "thesis shaft")
        title_case = CAMPBELL_CASES[case]
    crit = _crit_rows(cd)
    payload = {"case": case, "title": f"{name}, {title_case}", "rotor": name, **extra,
               "omega": speeds.tolist(), "speeds_rad_s": speeds.tolist(),
               "frequency": "damped natural frequency |Im lambda|, rad/s",
               "frequencies_rad_s": cd.frequencies, "whirl": cd.whirl.tolist(),
               "damping_ratios": cd.damping_ratios, "log_decrements": cd.log_decrements,
               "tracking_mac": cd.mac, "harmonics": list(cd.harmonics), "critical_speeds": crit}
    lines = [f"Campbell diagram, {payload['title']}: tracked damped natural frequencies (rad/s; b backward, "
             f"f forward, p planar) per speed"]
    for i, w in enumerate(speeds):
        lines.append(f"  {w:10.3f}: " + "  ".join(f"{f:9.3f}{(wh or ' ')[0]}"
                                                  for f, wh in zip(cd.frequencies[i], cd.whirl[i])))
    hs = ", ".join(f"{h:g}x" for h in cd.harmonics)
    which = "forward-whirl crossings" if case == "closed" else "crossings"
    if crit:
        lines.append(f"critical speeds ({which} with {hs}):")
        for c in cd.critical_speeds:
            lines.append(f"  {c.speed:12.4f} rad/s  {c.speed * 60 / (2 * np.pi):10.1f} rpm  {c.harmonic:g}x  "
                         f"mode {c.mode}  {c.whirl:8s}  log dec {c.log_decrement:.4g}")
    else:
        lines.append(f"no critical speeds ({which} with {hs}) in the speed range")
    emit(args, payload, "\n".join(lines))
    save_system_of(args, system)
    if args.plot:
        from ..plotting import plot_campbell

        plot_campbell(cd, payload["title"], args.plot)
    return 0
