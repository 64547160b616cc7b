"""``rotorjax sensitivity MODEL``: d(metric)/d(parameter) of one run, by reverse mode through ETDRK4."""

from __future__ import annotations

from ._common import add_mode, build_loop, initial_state, sampled_settings, save_system_of, shown, t_end_or_default
from ._output import emit
from ._parsing import X0_HELP, add_common, finite_float, parse_names, parse_range


def add_parser(sub) -> None:
    """Register ``sensitivity`` on the CLI's subparsers."""
    sp = sub.add_parser("sensitivity", help="d(metric)/d(parameter) of one run (reverse mode through ETDRK4)")
    add_common(sp)
    sp.add_argument("--scenario", help="named scenario, e.g. fig6.16")
    sp.add_argument("--param", required=True, help="parameter name(s), comma-separated, e.g. cH or ci,dG")
    sp.add_argument("--metric", default="sync_amplitude",
                    help="sync_amplitude (default), final_amplitude, mean_square, objective, onset_speed")
    sp.add_argument("--omega", type=finite_float, help="rotor speed, rad/s")
    sp.add_argument("--imbalance", type=finite_float, help="static imbalance u (model units)")
    sp.add_argument("--dG", type=finite_float, help="Gp adaptation weight")
    sp.add_argument("--dH", type=finite_float, help="Hp adaptation weight")
    sp.add_argument("--t-on-G", dest="t_on_G", type=finite_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=finite_float, help="Hp activation time, s")
    sp.add_argument("--controller", choices=["adr", "fixed", "none"], help="controller (default: the scenario's)")
    sp.add_argument("--t-end", dest="t_end", type=finite_float,
                    help="horizon, s (multiple of 0.05; default the scenario's)")
    sp.add_argument("--speeds", metavar="START:STOP:N", help="speed grid bracketing the onset (metric onset_speed)")
    sp.add_argument("--x0", help=X0_HELP)
    sp.add_argument("--no-stop", action="store_true", help="do not freeze the run at the air gap")
    add_mode(sp)
    sp.set_defaults(func=run)


def run(args) -> int:
    """Print the metric and its derivatives, per unit of each parameter as the CLI takes it."""
    from ..etd import ETDRK4
    from ..tuning import METRICS, sensitivity, tunable_names

    spec, scenario, loop, ctrl_info, system = build_loop(args)
    names = parse_names(args.param)
    if args.metric not in METRICS:
        raise ValueError(f"--metric: unknown metric {args.metric!r}; known: {', '.join(METRICS)}")
    for n in names:
        if n not in tunable_names(loop) or n == "observer_poles":
            raise ValueError(f"--param: unknown parameter {n!r} for this {spec.name} loop; known: "
                             + ", ".join(k for k in tunable_names(loop) if k != "observer_poles"))
    t_end = t_end_or_default(args, scenario, system)
    omegas = parse_range(args.speeds, "--speeds") if args.speeds else None
    x0 = initial_state(args, loop.plant, spec)
    settings = sampled_settings(args, not args.no_stop, False)
    if settings is None:
        settings = ETDRK4(stop_at_clearance=not args.no_stop)
    res = sensitivity(loop, args.metric, names, x0=x0, t_end=float(t_end), settings=settings, omegas=omegas)
    units = {p.name: p.unit for p in loop.plant.PARAMETERS}
    scale = {n: (spec.adr_scale(n) if n in ("dG", "dH") else 1.0) for n in names}
    # d metric / d (value in CLI units) = d metric / d (stored value) * scale
    deriv = {n: ([v * scale[n] for v in d] if isinstance(d, list) else d * scale[n]) for n, d in res.derivatives.items()}
    payload = {"model": spec.name, "preset": args.preset or spec.default_preset,
               "scenario": scenario.name if scenario else None, "metric": args.metric, "solver": settings.describe(),
               "metric_definition": METRICS[args.metric], "t_end": t_end, "value": res.value,
               "derivatives": deriv, "parameter_units": {n: units.get(n, "thesis units (as simulate)") for n in names}}

    def text(v):
        return ", ".join(shown(x) for x in v) if isinstance(v, (list, tuple)) else shown(v)

    lines = [f"{spec.name} ({payload['preset']})" + (f", scenario {scenario.name}" if scenario else "")
             + f": {args.metric} = {text(res.value)}"]
    for n, d in deriv.items():
        lines.append(f"  d({args.metric})/d({n}) = {text(d)}   [per {units.get(n, f'unit of simulate --{n}')}]")
    emit(args, payload, "\n".join(lines))
    save_system_of(args, system, t_end=float(t_end))
    return 0
