"""``rotorjax simulate MODEL`` (or ``--system FILE.toml``): one closed-loop run (adaptive solver), its metrics."""

from __future__ import annotations

from ._common import (RETAINER_HELP, RUNUP_HELP, add_allow_short, add_mode, build_loop, initial_state, sampled_settings,
                      save_system_of, shown, speed_text, status_notes, t_end_or_default)
from ._compare import CONTROLLER_HELP, CONTROLLERS, add_baseline_options, build_any_loop
from ._output import emit
from ._parsing import OBSERVER_HELP, X0_HELP, add_common, finite_float, parse_list


def add_parser(sub) -> None:
    """Register ``simulate`` on the CLI's subparsers."""
    sp = sub.add_parser("simulate", help="simulate one scenario")
    add_common(sp)
    sp.add_argument("--scenario", help="named scenario, e.g. fig6.3")
    sp.add_argument("--omega", type=finite_float, help="rotor speed, rad/s")
    sp.add_argument("--runup", metavar="START:END:TIME[:T_START]", help=RUNUP_HELP)
    sp.add_argument("--retainer", metavar="CLEARANCE", type=finite_float, help=RETAINER_HELP)
    sp.add_argument("--dG", type=finite_float, help="Gp adaptation weight (0: off)")
    sp.add_argument("--dH", type=finite_float, help="Hp adaptation weight (0: off)")
    sp.add_argument("--t-on-G", dest="t_on_G", type=finite_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=finite_float, help="Hp activation time, s")
    sp.add_argument("--imbalance", type=finite_float, help="static imbalance u (the model's parameter u; `rotorjax params MODEL` gives its unit)")
    sp.add_argument("--t-end", dest="t_end", type=finite_float, help="end time, s (default 5)")
    sp.add_argument("--x0", help=X0_HELP)
    sp.add_argument("--controller", choices=CONTROLLERS, help=CONTROLLER_HELP)
    add_baseline_options(sp)
    sp.add_argument("--no-stop", action="store_true", help="keep integrating after the air gap is reached")
    add_allow_short(sp)
    add_mode(sp)
    sp.add_argument("--plot", metavar="FILE", help="write a PNG of the displacements")
    sp.add_argument("--observer", metavar="NAME", help=OBSERVER_HELP)
    sp.add_argument("--observer-poles", dest="observer_poles", metavar="P1,P2,...",
                    help="negative observer poles, 1/s, written --observer-poles=P1,P2,... (observer-based ADR; "
                    "as `tune --param observer_poles` prints them)")
    sp.set_defaults(func=run)


def run(args) -> int:
    """Simulate the loop, print its metrics (and the thesis' verdict for a scenario); ``--plot`` a PNG."""
    from ..metrics import sync_current
    from ..simulate import SolverSettings, simulate_compiled
    from ..tuning import set_tunable

    spec, scenario, loop, ctrl_info, system = build_any_loop(args, build_loop, prepare=True)
    if args.observer_poles is not None:  # e.g. from `rotorjax tune ... --param observer_poles --json`
        poles = parse_list(args.observer_poles, "--observer-poles")
        loop = set_tunable(loop, {"observer_poles": poles})
        ctrl_info["observer_poles"] = poles
    t_end = t_end_or_default(args, scenario, system)
    x0 = initial_state(args, loop.plant, spec)
    settings = sampled_settings(args, not args.no_stop, args.allow_short)
    if settings is None:
        settings = SolverSettings(stop_at_clearance=not args.no_stop, allow_short=args.allow_short)
    result = simulate_compiled(loop, x0, float(t_end), settings)
    metrics = result.metrics.as_dict()  # an unfinished run has status max_steps or nonfinite (Solution.success)
    plant_values = {p.name: float(loop.plant.parameter_where(p.name)(loop.plant)) for p in loop.plant.PARAMETERS}
    payload = {
        "model": spec.name,
        "preset": args.preset or spec.default_preset,
        "scenario": scenario.name if scenario else None,
        "system": args.system,
        "parameters": plant_values,
        "controller": ctrl_info,
        "t_end": t_end,
        "x0": [float(v) for v in x0],
        "stopped_at_clearance": bool(result.stopped),
        "solver": settings.describe(),
        "solver_steps": int(result.steps),
        **metrics,
        # A, the synchronous control current over the last whole revolutions; null where undefined
        "sync_current": sync_current(loop, result),
    }
    if scenario is not None:
        payload["thesis_statement"] = scenario.statement
        payload["thesis_verdict"] = scenario.thesis_verdict
        # null where this run has no verdict to compare
        payload["agrees_with_thesis"] = (metrics["verdict"] == scenario.thesis_verdict
                                         if metrics["determined"] else None)
    lines = [f"{spec.name} ({payload['preset']})" + (f", scenario {scenario.name}" if scenario else "")]
    u_unit = next((p.unit for p in loop.plant.PARAMETERS if p.name == "u"), "")
    if "sync_gain" in ctrl_info:
        gains = f"g = {ctrl_info['sync_gain']:g} 1/s ({ctrl_info['learning']})"
    elif "regulator_max_re" in ctrl_info:
        gains = (f"max Re eig(A - B K) = {ctrl_info['regulator_max_re']:.4g} 1/s, "
                 f"max Re eig(A - L C) = {ctrl_info['observer_max_re']:.4g} 1/s")
    elif "gamma" in ctrl_info:
        gains = f"gamma = {ctrl_info['gamma']:.4g}, loop max Re eig = {ctrl_info['loop_max_re']:.4g} 1/s"
    else:
        gains = f"dG = {ctrl_info['dG']:g}, dH = {ctrl_info['dH']:g}"
    lines.append(f"  {speed_text(loop.plant)}, u = {plant_values.get('u', 0):g} {u_unit}, "
                 f"{gains}, controller = {ctrl_info['controller']}")
    for key in ("max_displacement", "final_amplitude", "sync_amplitude"):
        lines.append(f"  {key:<18} {shown(metrics[key], 1e3, 'mm')}")
    lines.append(f"  {'sync_current':<18} {shown(payload['sync_current'], 1.0, 'A')}")
    lines.append(f"  {'growth_rate':<18} {shown(metrics['growth_rate'], 1.0, '1/s')}")
    lines.append(f"  {'settling_time':<18} {shown(metrics['settling_time'], 1.0, 's')}")
    status = metrics["status"]
    t_final = shown(metrics["t_final"], 1.0, "s")
    where = {"reached_gap": f" (reached the air gap at {t_final})", "max_steps": f" (at t = {t_final})"}.get(status, "")
    lines.append(f"  {'status':<18} {status}{where}" + (" (shorter than the final second)" if metrics["short"] else ""))
    if args.retainer is not None:
        lines.extend(touchdown_lines(loop, result, payload))
    lines.append(f"  {'verdict':<18} {payload['verdict']}")
    lines.extend(f"  note: {n}" for n in status_notes([status]))
    if scenario is not None:
        lines.append(f"  thesis: {scenario.thesis_verdict} -- {scenario.statement}")
    emit(args, payload, "\n".join(lines))
    save_system_of(args, system, t_end=float(t_end))
    if args.plot:
        from ..metrics import control_currents
        from ..plotting import plot_time_series

        try:  # the control law evaluated on the saved states; a run that saved none has no panel
            currents, note = control_currents(loop, result), None
        except ValueError as err:
            currents, note = None, str(err)
        plot_time_series(result, plot_title(spec, scenario, loop, ctrl_info, payload["preset"]), args.plot,
                         float(loop.plant.clearance), loop.plant.plot_labels, currents, note)
    return 0


def touchdown_lines(loop, result, payload) -> list[str]:
    """The retainer's report of a run (:func:`rotorjax.touchdown_from_solution`) as lines; it goes
    into ``payload["touchdown"]`` and its verdict (``touchdown`` where the rotor touched the
    retainer) into ``payload["verdict"]``."""
    from ..touchdown import touchdown_from_solution

    report = touchdown_from_solution(loop, result)
    payload["touchdown"] = report.as_dict()
    payload["verdict"] = report.verdict
    d = payload["touchdown"]
    lines = [f"  {'first_contact':<18} " + ("none" if not d["contact"] else
                                            f"{shown(d['first_contact_time'], 1.0, 's')} at "
                                            f"{shown(d['contact_speed'], 1.0, 'rad/s')}")]
    lines.append(f"  {'peak_penetration':<18} {shown(d['peak_penetration'], 1e6, 'um')}")
    lines.append(f"  {'peak_contact_force':<18} {shown(d['peak_force'], 1.0, 'N')}")
    lines.append(f"  {'contact_share':<18} {shown(d['contact_share'], 1.0, '', '.4g')}")
    lines.append(f"  {'whirl_in_contact':<18} {shown(d['whirl_rate'], 1.0, 'rad/s')}"
                 + (" (backward whirl)" if d["backward_whirl"] else ""))
    return lines


def plot_title(spec, scenario, loop, ctrl_info, preset) -> str:
    """The figure title of a run: model, speed, imbalance and ADR weights with their units."""
    units = {p.name: p.unit for p in loop.plant.PARAMETERS}
    u = float(loop.plant.parameter_where("u")(loop.plant)) if "u" in units else 0.0
    weights = (f"g = {ctrl_info['sync_gain']:g} 1/s" if "sync_gain" in ctrl_info else
               "default weights" if ctrl_info.get("weights") == "default" else
               ", ".join(f"{n} = {ctrl_info[n]:g}" + ("" if spec.adr_scale(n) == 1 else f" x {spec.adr_scale(n):g}")
                         for n in ("dG", "dH")))
    return ((f"{scenario.name}: " if scenario else "")
            + f"{spec.name} ({preset}), {speed_text(loop.plant)}, u = {u:g} {units.get('u', '')}, "
            + f"{weights} ({ctrl_info['controller']})")
