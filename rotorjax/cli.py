"""Command-line interface ``rotorjax``. It parses, calls the Python API and prints; no physics here.

Every error a user can cause ends in one line ``rotorjax: error: ...`` on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def parse_range(text: str, what: str = "--omega") -> np.ndarray:
    """``START:STOP:N`` -> N points from START to STOP (ascending); a single number -> one point."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            values = np.array([float(parts[0])])
        elif len(parts) == 3:
            start, stop = float(parts[0]), float(parts[1])
            n = int(parts[2])
            if n < 1:
                raise ValueError(f"{what} {text}: empty grid (N must be >= 1)")
            if n > 1 and not stop > start:
                raise ValueError(f"{what} {text}: reversed or empty range (STOP must be > START)")
            values = np.linspace(start, stop, n)
        else:
            raise ValueError(f"{what} must be a number or START:STOP:N, got {text!r}")
    except ValueError as exc:
        if str(exc).startswith(what):
            raise
        raise ValueError(f"{what} must be a number or START:STOP:N, got {text!r}") from None
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what} {text}: values must be finite")
    return values


def parse_sets(items) -> dict:
    """``["m=10", "ci=60"]`` -> ``{"m": 10.0, "ci": 60.0}``."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        name, _, value = item.partition("=")
        name = name.strip()
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"--set {name}: not a number: {value!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"--set {name}: must be finite, got {value!r}")
        out[name] = v
    return out


def _emit(args, payload: dict, text: str) -> None:
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=2))
    else:
        print(text)


# ---- commands -------------------------------------------------------------------------
def cmd_params(args) -> int:
    from .models import get_model

    spec = get_model(args.model)
    preset = spec.presets[spec.default_preset]
    rows = []
    for p in spec.plant_cls.PARAMETERS:
        default = preset.overrides.get(p.name, p.default)
        rows.append({"name": p.name, "unit": p.unit, "default": default, "meaning": p.meaning})
    presets = {name: pr.description for name, pr in spec.presets.items()}
    text = [f"{spec.name}: {spec.description}", f"default preset: {spec.default_preset}", ""]
    text.append(f"{'name':<12} {'unit':<8} {'default':>14}  meaning")
    for r in rows:
        text.append(f"{r['name']:<12} {r['unit']:<8} {r['default']:>14.6g}  {r['meaning']}")
    text.append("")
    text.append("presets:")
    for name, desc in presets.items():
        text.append(f"  {name}: {desc}")
    _emit(args, {"model": spec.name, "parameters": rows, "presets": presets}, "\n".join(text))
    return 0


def _build_loop(args):
    from . import scenarios
    from .models import get_model
    from .scenarios import Scenario

    spec = get_model(args.model)
    overrides = parse_sets(args.set)
    if args.omega is not None:
        overrides["omega"] = args.omega
    if args.imbalance is not None:
        overrides["u"] = args.imbalance
    if args.scenario:
        scenario = scenarios.get(args.scenario)
        if scenario.model != spec.name:
            raise ValueError(f"scenario {scenario.name} belongs to model {scenario.model}, not {spec.name}")
        base = scenario
    else:
        scenario = None
        base = Scenario(name="custom", model=spec.name, statement="", thesis_verdict="", controller="adr")
    kind = args.controller or base.controller
    settings = {
        "dG": base.dG if args.dG is None else args.dG,
        "dH": base.dH if args.dH is None else args.dH,
        "t_on_G": base.t_on_G if args.t_on_G is None else args.t_on_G,
        "t_on_H": base.t_on_H if args.t_on_H is None else args.t_on_H,
    }
    observer = getattr(args, "observer", None)
    loop = base.build(args.preset, overrides, controller=kind, observer=observer, **settings)
    return spec, scenario, loop, {**settings, "controller": kind, **({"observer": observer} if observer else {})}


def _x0(args, plant):
    from .models import get_model

    x0 = np.array(get_model(args.model).default_x0(plant), dtype=float)
    if args.x0:
        parts = args.x0.split(",")
        if len(parts) != 2:
            raise ValueError(f"--x0 expects X,Y in metres, got {args.x0!r}")
        try:
            xy = [float(p) for p in parts]
        except ValueError:
            raise ValueError(f"--x0 expects X,Y in metres, got {args.x0!r}") from None
        if not all(math.isfinite(v) for v in xy):
            raise ValueError(f"--x0 values must be finite, got {args.x0!r}")
        x0[:] = 0.0
        x0[:2] = xy
    return x0


def cmd_simulate(args) -> int:
    import jax

    from .simulate import SolverSettings, simulate

    spec, scenario, loop, ctrl_info = _build_loop(args)
    if getattr(args, "observer_poles", None):  # e.g. from `rotorjax tune ... --param observer_poles --json`
        from .tuning import set_tunable

        poles = _parse_list(args.observer_poles, "--observer-poles")
        loop = set_tunable(loop, {"observer_poles": poles})
        ctrl_info["observer_poles"] = poles
    t_end = args.t_end if args.t_end is not None else (scenario.t_end if scenario else 5.0)
    if not t_end > 0:
        raise ValueError(f"--t-end must be > 0, got {t_end}")
    x0 = _x0(args, loop.plant)
    settings = SolverSettings(stop_at_clearance=not args.no_stop)
    result = jax.jit(simulate, static_argnums=(2, 3))(loop, x0, float(t_end), settings)
    if not bool(result.success):
        raise RuntimeError("the solver did not finish (max_steps reached); try a shorter --t-end")
    metrics = result.metrics.as_dict()
    plant_values = {p.name: float(getattr(loop.plant, p.name)) for p in type(loop.plant).PARAMETERS}
    payload = {
        "model": spec.name,
        "preset": args.preset or spec.default_preset,
        "scenario": scenario.name if scenario else None,
        "parameters": plant_values,
        "controller": ctrl_info,
        "t_end": t_end,
        "x0": [float(v) for v in x0],
        "stopped_at_clearance": bool(result.stopped),
        "solver_steps": int(result.steps),
        **metrics,
    }
    if scenario is not None:
        payload["thesis_statement"] = scenario.statement
        payload["thesis_verdict"] = scenario.thesis_verdict
        payload["agrees_with_thesis"] = metrics["verdict"] == scenario.thesis_verdict
    lines = [f"{spec.name} ({payload['preset']})" + (f", scenario {scenario.name}" if scenario else "")]
    lines.append(f"  Omega = {plant_values['omega']:g} rad/s, u = {plant_values.get('u', 0):g}, "
                 f"dG = {ctrl_info['dG']:g}, dH = {ctrl_info['dH']:g}, controller = {ctrl_info['controller']}")
    for key in ("max_displacement", "final_amplitude", "sync_amplitude"):
        lines.append(f"  {key:<18} {metrics[key] * 1e3:12.6g} mm")
    lines.append(f"  {'growth_rate':<18} {metrics['growth_rate']:12.6g} 1/s")
    lines.append(f"  {'verdict':<18} {metrics['verdict']}" + (" (reached the air gap)" if result.stopped else ""))
    if scenario is not None:
        lines.append(f"  thesis: {scenario.thesis_verdict} -- {scenario.statement}")
    _emit(args, payload, "\n".join(lines))
    if args.plot:
        from .plotting import plot_time_series

        title = (f"{scenario.name}: " if scenario else "") + (
            f"{spec.name}, Omega={plant_values['omega']:g} rad/s, u={plant_values.get('u', 0):g}, "
            f"dG={ctrl_info['dG']:g}, dH={ctrl_info['dH']:g} ({payload['preset']})"
        )
        plot_time_series(result, title, args.plot, float(loop.plant.clearance), type(loop.plant).plot_labels)
    return 0


def cmd_stability(args) -> int:
    from .analysis import max_real_part, onset_sensitivity, onset_speeds
    from .loop import ClosedLoop
    from .models import get_model
    from .params import set_params

    spec = get_model(args.model)
    omegas = parse_range(args.omega)
    plant = spec.make_plant(args.preset, parse_sets(args.set))
    loop = ClosedLoop(plant)
    for name in args.sensitivity or []:
        if name not in spec.parameter_names() or name == "omega":
            raise ValueError(f"--sensitivity: unknown parameter {name!r} for model {spec.name}")
    preset = args.preset or spec.default_preset
    if args.vary:
        name, sep, rng = args.vary.partition("=")
        name = name.strip()
        if not sep or name not in spec.parameter_names() or name == "omega":
            raise ValueError(f"--vary expects NAME=START:STOP:M with a parameter of {spec.name}, got {args.vary!r}")
        values = parse_range(rng, f"--vary {name}")
        loops = [set_params(loop, {name: v}) for v in values]
        for v in (values.min(), values.max()):
            spec.make_plant(args.preset, {**parse_sets(args.set), name: v})  # validates
        mr = np.stack([max_real_part(lp, omegas) for lp in loops], axis=1)  # (n_omega, M)
        onsets = [list(onset_speeds(lp, omegas).speeds) if len(omegas) > 1 else [] for lp in loops]
        payload = {"model": spec.name, "preset": preset, "omega": omegas.tolist(),
                   "vary": {"name": name, "values": values.tolist()},
                   "max_real": mr.tolist(), "onset_speeds": onsets}
        lines = [f"{spec.name} ({preset}): onset speeds over {name}"]
        for v, o in zip(values, onsets):
            lines.append(f"  {name} = {v:12.6g}   onset (rad/s): " + (", ".join(f"{s:.10g}" for s in o) or "none in range"))
        _emit(args, payload, "\n".join(lines))
        if args.out:
            np.savez(args.out, omega=omegas, **{name: values}, max_real=mr)
        if args.plot:
            from .plotting import plot_stability_map

            plot_stability_map(omegas, values, mr, onsets, name, f"{spec.name} ({preset})", args.plot)
        return 0
    mr = max_real_part(loop, omegas)
    onset = onset_speeds(loop, omegas) if len(omegas) > 1 else None
    speeds = list(onset.speeds) if onset else []
    sens = {name: [onset_sensitivity(loop, name, s) for s in speeds] for name in args.sensitivity or []}
    payload = {
        "model": spec.name,
        "preset": preset,
        "omega": [float(w) for w in omegas],
        "max_real": [float(v) for v in mr],
        "onset_speeds": speeds,
        "onset_directions": list(onset.directions) if onset else [],
        "onset_sensitivity": sens,
    }
    lines = [f"{spec.name} ({preset}): max real part of the non-adaptive loop"]
    for w, v in zip(omegas, mr):
        lines.append(f"  Omega = {w:10.4f} rad/s   max Re = {v: .6g} 1/s")
    lines.append("onset speeds (rad/s): " + (", ".join(f"{s:.10g}" for s in speeds) if speeds else "none in range"))
    for name, vals in sens.items():
        lines.append(f"d(onset)/d({name}): " + ", ".join(f"{v:.6g}" for v in vals))
    _emit(args, payload, "\n".join(lines))
    if args.out:
        np.savez(args.out, omega=omegas, max_real=mr, onset_speeds=np.asarray(speeds))
    if args.plot:
        from .plotting import plot_stability

        plot_stability(omegas, mr, speeds, f"{spec.name} ({preset})", args.plot)
    return 0


_TUNE_SCENARIO = {"jeffcott": "fig6.4", "flexhub": "fig6.16", "flexshaft": "fig6.30"}


def _parse_list(text: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{what} expects comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} expects finite comma-separated numbers, got {text!r}")
    return values


_OBSERVER_HELP = ("observer variant of the hub's ADR (flexhub only): printed, printed_listing, conditioned, "
                  "imbalance_aware (default: the preset's; docs/flexhub_notes.md)")


def _parse_scan(text: str):
    """``"dG=50:1e5:23"`` -> ``("dG", 23 geometrically spaced values)``."""
    name, eq, spec = text.partition("=")
    parts = spec.split(":")
    if not eq or len(parts) != 3:
        raise ValueError(f"--scan expects NAME=START:STOP:N (geometric), got {text!r}")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"--scan expects NAME=START:STOP:N (geometric), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a < b and n >= 2):
        raise ValueError(f"--scan needs 0 < START < STOP and N >= 2, got {text!r}")
    return name.strip(), np.geomspace(a, b, n).tolist()


def cmd_tune(args) -> int:
    import math

    from . import scenarios
    from .models import get_model
    from .params import set_params
    from .etd import ETDRK4
    import dataclasses

    from .tuning import (OBSERVER_POLES, Objective, bias_current, grid_start, set_tunable, summarize, tunable_names,
                         tune)

    spec = get_model(args.model)
    scenario = scenarios.get(args.scenario or _TUNE_SCENARIO[spec.name])
    if scenario.model != spec.name:
        raise ValueError(f"scenario {scenario.name} belongs to model {scenario.model}, not {spec.name}")
    names = tuple(n.strip() for n in args.param.split(",") if n.strip())
    if not names:
        raise ValueError("--param: give at least one parameter")
    omegas = _parse_list(args.omega, "--omega")
    imbalances = _parse_list(args.imbalance, "--imbalance") if args.imbalance else [None]
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    for opt, v in (("--effort-weight", args.effort_weight), ("--current-penalty", args.current_penalty),
                   ("--growth-weight", args.growth_weight), ("--touchdown-weight", args.touchdown_weight)):
        if v < 0:
            raise ValueError(f"{opt} must be >= 0, got {v}")
    current_max = None
    if args.current_max is not None:
        text = args.current_max.strip().lower()
        current_max = math.inf if text == "inf" else _parse_list(text, "--current-max")[0]
        if not current_max > 0:
            raise ValueError(f"--current-max must be > 0 (A; 'inf' for no bound), got {args.current_max}")
    base = scenario.build(args.preset, parse_sets(args.set), observer=args.observer)
    tunable = tunable_names(base)
    for n in names:
        if n not in ("dG", "dH", OBSERVER_POLES) or n not in tunable:
            avail = ", ".join(k for k in ("dG", "dH", OBSERVER_POLES) if k in tunable)
            raise ValueError(f"--param: can tune {avail} for {spec.name}, got {n!r}")
    loops = []
    for w in omegas:
        for u in imbalances:
            over = {"omega": w, **({} if u is None else {"u": u})}
            spec.make_plant(args.preset, {**scenario.params, **parse_sets(args.set), **over})  # validates
            loops.append(set_params(base, over))
    horizons = _parse_list(args.t_end, "--t-end")  # one horizon, or a continuation
    t_end = horizons[-1]
    x0 = _x0(args, base.plant)
    objective = Objective(effort_weight=args.effort_weight, current_max=current_max,
                          current_penalty=args.current_penalty, checkpoint=args.checkpoint,
                          growth_weight=args.growth_weight, touchdown_weight=args.touchdown_weight)
    scan = None
    if args.scan:
        name, grid = _parse_scan(args.scan)
        if name not in names:
            raise ValueError(f"--scan: {name} is not among the tuned parameters ({', '.join(names)})")
        scan = grid_start(loops, name, np.asarray(grid) * spec.adr_scale(name), x0, t_end, objective=objective)
    res = tune(loops, names, x0=x0, t_end=tuple(horizons) if len(horizons) > 1 else t_end, steps=args.steps,
               learning_rate=args.learning_rate, start=None if scan is None else {scan.name: scan.best},
               **dataclasses.asdict(objective))
    points = [(w, u) for w in omegas for u in imbalances]  # the order of `loops`
    fine = ETDRK4(dt=res.dt)  # the step tuning ended with (after its discretisation check)
    checks = [(summarize(lp, x0, t_end, fine, res.objective),
               summarize(set_tunable(lp, res.tuned), x0, t_end, fine, res.objective)) for lp in loops]

    def cli_units(values):
        return {n: (v if n == OBSERVER_POLES else v / spec.adr_scale(n)) for n, v in values.items()}

    cli, tuned = cli_units(res.initial), cli_units(res.tuned)
    obj = res.objective
    payload = {"model": spec.name, "preset": args.preset or spec.default_preset, "scenario": scenario.name,
               "omega": omegas, "imbalance": [u for u in imbalances if u is not None], "t_end": t_end,
               "horizons": horizons,
               "objective": "mean over operating points of: mean |displacement|^2/(1 mm)^2 + effort_weight * "
                            "mean |i|^2/(1 A)^2 + current_penalty * mean sum max(|i| - current_max, 0)^2/(1 A)^2, "
                            "i = controller command as coil current per axis (rotorjax.tuning), ETDRK4 runs",
               "effort_weight": obj.effort_weight,  # current_max: A (default the bias current); null: no bound
               "current_max": float(bias_current(base.plant)) if obj.current_max is None
               else (None if math.isinf(obj.current_max) else obj.current_max),
               "current_penalty": obj.current_penalty, "growth_weight": obj.growth_weight,
               "touchdown_weight": obj.touchdown_weight,
               "initial": cli, "tuned": tuned, "loss_initial": res.loss_initial, "loss_tuned": res.loss_tuned,
               "terms_initial": res.terms_initial, "terms_tuned": res.terms_tuned,
               "scan": None if scan is None else {"param": scan.name, "best": scan.best / spec.adr_scale(scan.name),
                                                   "values": (scan.values / spec.adr_scale(scan.name)).tolist(),
                                                   "losses": [v if np.isfinite(v) else None for v in scan.losses.tolist()]},
               "loss_history": res.history.tolist(), "dt": res.dt, "loss_check_half_dt": res.loss_check,
               # forward ETDRK4 runs over t_end per operating point (omega-major, as in the lists above)
               "check": [{"omega": w, **({} if u is None else {"imbalance": u}),
                          "initial": a.as_dict(), "tuned": b.as_dict()}
                         for (w, u), (a, b) in zip(points, checks)]}
    shown = " -> ".join(f"{h:g}" for h in horizons)
    lines = [f"{spec.name} ({payload['preset']}), from {scenario.name}, {len(loops)} operating points, {shown} s:"]
    if scan is not None:
        lines.append(f"  start: {scan.name} = {scan.best / spec.adr_scale(scan.name):.6g}, the lowest loss of a "
                     f"{scan.values.size}-point scan ({np.min(scan.losses):.6g}); 'initial' = the thesis' gains")
    lines.append(f"  {'':<16} {'initial':>14} {'tuned':>14}")
    for n in names:
        if n == OBSERVER_POLES:
            for k, (a, b) in enumerate(zip(cli[n], tuned[n])):
                lines.append(f"  {f'pole {k + 1} [1/s]':<16} {a:14.6g} {b:14.6g}")
        else:
            lines.append(f"  {n:<16} {cli[n]:14.6g} {tuned[n]:14.6g}")
    for key in ("displacement", "effort", "penalty", "touchdown") + (("growth",) if obj.growth_weight > 0 else ()):
        lines.append(f"  {'J ' + key:<16} {res.terms_initial[key]:14.6g} {res.terms_tuned[key]:14.6g}")
    lines.append(f"  {'loss J':<16} {res.loss_initial:14.6g} {res.loss_tuned:14.6g}")
    lines.append(f"  (ETDRK4 step {res.dt * 1e3:g} ms; the tuned loss at half that step: {res.loss_check:.6g})")
    lines.append(f"forward check (ETDRK4, {t_end:g} s) per operating point, thesis -> tuned:")
    for (w, u), (a, b) in zip(points, checks):
        def settle(r):
            return f"{r.steady_settling_time:.3g} s" + ("" if r.steady_settled else " (not settled)")
        gap = lambda r: "" if r.verdict == "stable" or r.t_final >= t_end - 1e-9 else f" (gap at {r.t_final:.3g} s)"  # noqa: E731
        lines.append(f"  omega {w:g}" + ("" if u is None else f", imbalance {u:g}") + f": {a.verdict}{gap(a)} -> "
                     f"{b.verdict}{gap(b)}; settling to the synchronous orbit {settle(a)} -> {settle(b)}; "
                     f"peak current {a.peak_current:.3g} -> {b.peak_current:.3g} A")
    if OBSERVER_POLES in names:
        poles = ",".join(f"{p:.10g}" for p in tuned[OBSERVER_POLES])
        lines.append(f"  (feed back with: rotorjax simulate ... --observer-poles={poles})")
    _emit(args, payload, "\n".join(lines))
    if args.plot:
        from .plotting import _pyplot

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.semilogy(res.history, "o-")
        ax.set_xlabel("Adam step")
        ax.set_ylabel("loss J")
        ax.set_title(f"rotorjax tune {spec.name}: " + ", ".join(names), fontsize=10)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        plt.close(fig)
    return 0


def cmd_sensitivity(args) -> int:
    from .tuning import METRICS, sensitivity, tunable_names

    spec, scenario, loop, ctrl_info = _build_loop(args)
    names = tuple(n.strip() for n in args.param.split(",") if n.strip())
    if not names:
        raise ValueError("--param: give at least one parameter")
    if args.metric not in METRICS:
        raise ValueError(f"--metric: unknown metric {args.metric!r}; known: {', '.join(METRICS)}")
    for n in names:
        if n not in tunable_names(loop) or n == "observer_poles":
            raise ValueError(f"--param: unknown parameter {n!r} for this {spec.name} loop; known: "
                             + ", ".join(k for k in tunable_names(loop) if k != "observer_poles"))
    t_end = args.t_end if args.t_end is not None else (scenario.t_end if scenario else 5.0)
    omegas = parse_range(args.speeds, "--speeds") if args.speeds else None
    x0 = _x0(args, loop.plant)
    from .etd import ETDRK4

    res = sensitivity(loop, args.metric, names, x0=x0, t_end=float(t_end),
                      settings=ETDRK4(stop_at_clearance=not args.no_stop), omegas=omegas)
    units = {p.name: p.unit for p in type(loop.plant).PARAMETERS}
    scale = {n: (spec.adr_scale(n) if n in ("dG", "dH") else 1.0) for n in names}
    # d metric / d (value in CLI units) = d metric / d (stored value) * scale
    deriv = {n: ([v * scale[n] for v in d] if isinstance(d, list) else d * scale[n]) for n, d in res.derivatives.items()}
    payload = {"model": spec.name, "preset": args.preset or spec.default_preset,
               "scenario": scenario.name if scenario else None, "metric": args.metric,
               "metric_definition": METRICS[args.metric], "t_end": t_end, "value": res.value,
               "derivatives": deriv, "parameter_units": {n: units.get(n, "thesis units (as simulate)") for n in names}}
    lines = [f"{spec.name} ({payload['preset']})" + (f", scenario {scenario.name}" if scenario else "")
             + f": {args.metric} = {res.value}"]
    for n, d in deriv.items():
        shown = ", ".join(f"{v:.6g}" for v in d) if isinstance(d, list) else f"{d:.6g}"
        lines.append(f"  d({args.metric})/d({n}) = {shown}   [per {units.get(n, f'unit of simulate --{n}')}]")
    _emit(args, payload, "\n".join(lines))
    return 0


def cmd_campbell(args) -> int:
    import os

    from .fem import campbell, load_rotor, thesis_shaft

    if args.rotor is not None and not os.path.isfile(args.rotor):
        raise FileNotFoundError(f"rotor file not found: {args.rotor}")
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
        lines.append(f"  {w:10.3f}: " + "  ".join(f"{f:9.3f}{(wh or ' ')[0]}" for f, wh in zip(cd.frequencies[i], cd.whirl[i])))
    _emit(args, payload, "\n".join(lines))
    if args.plot:
        from .plotting import plot_campbell

        plot_campbell(cd, payload["rotor"], args.plot)
    return 0


def _progress_printer():
    """Progress bar with ETA on stderr when it is a terminal (nothing otherwise)."""
    if not sys.stderr.isatty():
        return None

    def show(done, total, elapsed):
        frac = done / total
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {done}/{total} points  {elapsed:6.1f} s  ETA {eta:6.1f} s")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _init_distributed(args) -> None:
    """``jax.distributed.initialize`` from --coordinator/--num-processes/--process-id, or
    from the cluster's environment (SLURM, Open MPI, ...) where they are not given."""
    import jax

    if args.num_processes is not None and args.num_processes < 1:
        raise ValueError(f"--num-processes must be >= 1, got {args.num_processes}")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")  # how CPU devices of processes talk
    try:
        jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    except (ValueError, RuntimeError) as err:
        raise ValueError(f"--distributed: jax.distributed.initialize failed: {str(err).splitlines()[0]}") from None


class _StdoutToStderr:
    """Point file descriptor 1 at stderr for a while (C libraries such as gloo print on it
    while a distributed sweep computes; the command's own output comes after)."""

    def __enter__(self):
        import os

        sys.stdout.flush()
        self.saved = os.dup(1)
        os.dup2(2, 1)
        return self

    def __exit__(self, *exc):
        import os

        sys.stdout.flush()
        os.dup2(self.saved, 1)
        os.close(self.saved)
        return False


def cmd_sweep(args) -> int:
    from .etd import ETDRK4
    from .params import parameter_names
    from .sweep import sweep
    from .sweep import grid_points
    from .sweep_io import METRIC_KEYS, _chunk_arrays, run_sweep_to_disk

    if args.resume and not args.out:
        raise ValueError("--resume needs --out FILE.npz (the sweep to continue)")
    if args.distributed:
        _init_distributed(args)
    spec, scenario, loop, ctrl_info = _build_loop(
        argparse.Namespace(**{**vars(args), "omega": None, "imbalance": None, "dG": None, "dH": None})
    )
    grid = {"omega": parse_range(args.omega, "--omega")}
    for opt, name in (("dG", "dG"), ("dH", "dH"), ("imbalance", "u")):
        text = getattr(args, opt)
        if text is not None:
            values = parse_range(text, f"--{opt}")
            if name in ("dG", "dH"):
                if name not in parameter_names(loop):
                    raise ValueError(f"--{opt}: the {ctrl_info['controller']} controller has no ADR weight {name}")
                values = values * spec.adr_scale(name)
            grid[name] = values
    t_end = args.t_end if args.t_end is not None else (scenario.t_end if scenario else 5.0)
    if not t_end > 0:
        raise ValueError(f"--t-end must be > 0, got {t_end}")
    settings = ETDRK4(dt=args.dt, stop_at_clearance=not args.no_stop)
    x0 = _x0(args, loop.plant)
    from . import __version__
    import jax

    meta = {
        "model": spec.name,
        "preset": args.preset or spec.default_preset,
        "scenario": scenario.name if scenario else None,
        "parameters": {p.name: float(getattr(loop.plant, p.name)) for p in type(loop.plant).PARAMETERS
                       if np.ndim(getattr(loop.plant, p.name)) == 0},
        "controller": ctrl_info,
        "grid_units": {"omega": "rad/s", "dG": "thesis units (as simulate --dG)", "dH": "thesis units", "u": "model units"},
        "rotorjax_version": __version__,
        "jax_version": jax.__version__,
    }
    import contextlib

    quiet = _StdoutToStderr() if args.distributed else contextlib.nullcontext()
    if args.save_series:
        with quiet:
            res = sweep(loop, grid, x0, t_end, settings, save_series=True)
        arrays = _chunk_arrays(res)
        arrays["series_displacements"] = np.asarray(res.displacements)
        for k, v in grid.items():
            arrays[f"grid_{k}"] = np.asarray(v)
        if jax.process_index() != 0:
            return 0
        if args.out:
            from .sweep_io import _atomic_json, _atomic_savez, sidecar_path

            _atomic_savez(args.out, **arrays)
            _atomic_json(sidecar_path(args.out), {**meta, "grid": {k: list(map(float, v)) for k, v in grid.items()},
                                                  "t_end": t_end, "status": "complete", "series": True})
    else:
        import os
        import tempfile

        out = args.out
        tmpdir = None
        if out is None:
            tmpdir = tempfile.mkdtemp(prefix="rotorjax-sweep-")
            out = os.path.join(tmpdir, "sweep.npz")
        with quiet:
            arrays = run_sweep_to_disk(loop, grid, out, x0=x0, t_end=t_end, settings=settings, meta=meta,
                                       chunk=args.chunk, resume=args.resume, progress=_progress_printer())
        if tmpdir is not None:
            import shutil

            shutil.rmtree(tmpdir, ignore_errors=True)
        if arrays is None:  # not process 0 of a distributed job: it writes and reports
            return 0
    # report in CLI units
    grid_cli = {k: (v / spec.adr_scale(k) if k in ("dG", "dH") else v) for k, v in grid.items()}
    unstable = np.asarray(arrays["unstable"]).astype(bool)
    payload = {
        **meta,
        "grid": {k: [float(x) for x in v] for k, v in grid_cli.items()},
        "shape": list(unstable.shape),
        "t_end": t_end,
        "verdict": np.where(unstable, "unstable", "stable").tolist(),
        **{k: np.asarray(arrays[k]).tolist() for k in METRIC_KEYS if k not in ("unstable",)},
        "out": args.out,
    }
    n_st = int((~unstable).sum())
    lines = [f"{spec.name} ({payload['preset']}): {unstable.size} runs of {t_end:g} s, grid "
             + " x ".join(f"{k}[{len(v)}]" for k, v in grid_cli.items()),
             f"  stable: {n_st}, unstable: {unstable.size - n_st}"]
    if unstable.size <= 50:
        flatgrid, _ = grid_points(grid_cli)
        fm = np.asarray(arrays["final_amplitude"]).reshape(-1)
        st = np.asarray(arrays["settling_time"]).reshape(-1)
        for i, u in enumerate(unstable.reshape(-1)):
            pt = ", ".join(f"{k}={flatgrid[k][i]:g}" for k in grid_cli)
            lines.append(f"  {pt:<40} {'unstable' if u else 'stable':<9} final {fm[i] * 1e3:.4g} mm  settling {st[i]:.3g} s")
    if args.out:
        lines.append(f"  written: {args.out} (+ sidecar .json)")
    _emit(args, payload, "\n".join(lines))
    if args.plot:
        from .analysis import onset_speeds
        from .loop import ClosedLoop
        from .plotting import plot_sweep

        onset = None
        try:
            omegas = grid["omega"]
            if len(omegas) > 1:
                onset = onset_speeds(ClosedLoop(loop.plant), omegas).speeds
        except ValueError:
            onset = None
        plot_sweep(grid_cli, arrays, onset, f"{spec.name} ({payload['preset']})", args.plot)
    return 0


def cmd_spr(args) -> int:
    from .analysis import spr_check
    from .models import get_model

    spec = get_model(args.model)
    overrides = parse_sets(args.set)
    if args.omega is not None:
        overrides["omega"] = args.omega
    plant = spec.make_plant(args.preset, overrides)
    A, B = plant.linearise()
    out = {}
    for name, C in spec.spr_outputs(spec.check_preset(args.preset), plant).items():
        rep = spr_check(np.asarray(A), np.asarray(B), C)
        out[name] = {
            "CB": rep.CB.tolist(),
            "CB_positive_definite": rep.CB_positive_definite,
            "zeros": [[float(z.real), float(z.imag)] for z in rep.zeros],
            "minimum_phase": rep.minimum_phase,
            "aspr": rep.aspr,
        }
    lines = []
    for name, r in out.items():
        zs = ", ".join(f"{a:.6g}{b:+.6g}j" for a, b in r["zeros"])
        lines.append(f"{name}: C B = {r['CB']}, positive definite: {r['CB_positive_definite']}; zeros: {zs}; "
                     f"minimum phase: {r['minimum_phase']}")
    _emit(args, {"model": spec.name, "omega": float(plant.omega), **out}, "\n".join(lines))
    return 0


def cmd_modes(args) -> int:
    from .fem import modes_command

    if args.rotor is not None:
        import os

        if not os.path.isfile(args.rotor):
            raise FileNotFoundError(f"rotor file not found: {args.rotor}")
    if args.n < 1:
        raise ValueError(f"--n must be >= 1, got {args.n}")
    out = modes_command(args.rotor, args.speed, args.beam, args.n)
    lines = [f"rotor: {out.get('rotor')}, beam: {out.get('beam')}, speed: {args.speed:g} rad/s"]
    whirl = out.get("whirl", [None] * len(out["natural_frequencies_rad_s"]))
    for i, (w, wh) in enumerate(zip(out["natural_frequencies_rad_s"], whirl)):
        lines.append(f"  {i + 1:3d}  {w:14.6f} rad/s  {w / (2 * math.pi):12.5f} Hz  {wh or ''}")
    _emit(args, out, "\n".join(lines))
    return 0


def cmd_scenarios(args) -> int:
    from . import scenarios

    items = [scenarios.get(n) for n in scenarios.names(args.model)]
    payload = [{"name": s.name, "model": s.model, "thesis_verdict": s.thesis_verdict, "statement": s.statement}
               for s in items]
    _emit(args, {"scenarios": payload}, "\n".join(f"{s.name:<8} {s.model:<10} {s.thesis_verdict:<9} {s.statement}" for s in items))
    return 0


# ---- parser -----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from .tuning import DEFAULT_CURRENT_PENALTY, DEFAULT_EFFORT_WEIGHT, DEFAULT_TOUCHDOWN_WEIGHT

    p = _Parser(prog="rotorjax", description="Rotors on active magnetic bearings with Adaptive Disturbance Rejection.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    def common(sp, model=True):
        if model:
            sp.add_argument("model", help="model name (jeffcott)")
        sp.add_argument("--preset", help="named parameter set (see `rotorjax params MODEL`)")
        sp.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a plant parameter (SI units)")
        sp.add_argument("--json", action="store_true", help="print JSON")

    sp = sub.add_parser("params", help="list a model's parameters")
    sp.add_argument("model")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_params)

    sp = sub.add_parser("simulate", help="simulate one scenario")
    common(sp)
    sp.add_argument("--scenario", help="named scenario, e.g. fig6.3")
    sp.add_argument("--omega", type=_float, help="rotor speed, rad/s")
    sp.add_argument("--dG", type=_float, help="Gp adaptation weight (0: off)")
    sp.add_argument("--dH", type=_float, help="Hp adaptation weight (0: off)")
    sp.add_argument("--t-on-G", dest="t_on_G", type=_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=_float, help="Hp activation time, s")
    sp.add_argument("--imbalance", type=_float, help="static imbalance u (model units; jeffcott: eccentricity, m)")
    sp.add_argument("--t-end", dest="t_end", type=_float, help="end time, s (default 5)")
    sp.add_argument("--x0", help="initial displacement X,Y in m (default 0.5e-3,-1.2e-3)")
    sp.add_argument("--controller", choices=["adr", "fixed", "none"], help="controller (default: the scenario's, or adr)")
    sp.add_argument("--no-stop", action="store_true", help="keep integrating after the air gap is reached")
    sp.add_argument("--plot", metavar="FILE", help="write a PNG of the displacements")
    sp.add_argument("--observer", metavar="NAME",
                    help=_OBSERVER_HELP)
    sp.add_argument("--observer-poles", dest="observer_poles", metavar="P1,P2,...",
                    help="negative observer poles, 1/s, written --observer-poles=P1,P2,... (observer-based ADR, "
                    "e.g. flexhub; as `tune --param observer_poles` prints them)")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("sweep", help="adaptive closed loop over a grid of speeds, gains and imbalances")
    common(sp)
    sp.add_argument("--scenario", help="base scenario (its controller and parameters), e.g. fig6.4")
    sp.add_argument("--omega", required=True, help="rotor speed(s), rad/s: VALUE or START:STOP:N")
    sp.add_argument("--dG", help="Gp weight(s), thesis units: VALUE or START:STOP:N")
    sp.add_argument("--dH", help="Hp weight(s): VALUE or START:STOP:N")
    sp.add_argument("--imbalance", help="imbalance u (model units): VALUE or START:STOP:N")
    sp.add_argument("--t-on-G", dest="t_on_G", type=_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=_float, help="Hp activation time, s")
    sp.add_argument("--controller", choices=["adr", "fixed", "none"], help="controller (default: the scenario's, or adr)")
    sp.add_argument("--t-end", dest="t_end", type=_float, help="end time, s (default 5)")
    sp.add_argument("--x0", help="initial displacement X,Y in m")
    sp.add_argument("--dt", type=_float, default=5e-4, help="ETDRK4 step = sample interval, s (default 5e-4)")
    sp.add_argument("--no-stop", action="store_true", help="keep integrating after the air gap is reached")
    sp.add_argument("--chunk", type=int, default=1000, help="grid points per compiled batch / file chunk")
    sp.add_argument("--out", metavar="FILE.npz", help="write arrays (+ FILE.json sidecar), chunk by chunk")
    sp.add_argument("--resume", action="store_true", help="continue an interrupted sweep into --out")
    sp.add_argument("--save-series", action="store_true", help="also keep every run's displacement series")
    sp.add_argument("--plot", metavar="FILE", help="PNG: verdict / final amplitude / settling maps")
    sp.add_argument("--distributed", action="store_true",
                    help="one process of a multi-process job (jax.distributed); process 0 writes and reports")
    sp.add_argument("--coordinator", metavar="HOST:PORT", help="with --distributed: the coordinator (default: from the cluster)")
    sp.add_argument("--num-processes", dest="num_processes", type=int, help="with --distributed: number of processes")
    sp.add_argument("--process-id", dest="process_id", type=int, help="with --distributed: this process' index")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("stability", help="eigenvalues of the non-adaptive loop over speed")
    common(sp)
    sp.add_argument("--omega", required=True, help="START:STOP:N, rad/s")
    sp.add_argument("--vary", metavar="NAME=START:STOP:M", help="second axis: a plant parameter (heat map + onset curve)")
    sp.add_argument("--sensitivity", action="append", metavar="NAME",
                    help="d(onset speed)/d(NAME) by the implicit function theorem (repeatable)")
    sp.add_argument("--out", metavar="FILE.npz", help="write the arrays")
    sp.add_argument("--plot", metavar="FILE", help="write a PNG of max real part vs speed (or the map)")
    sp.set_defaults(func=cmd_stability)

    sp = sub.add_parser("tune", help="tune ADR weights by gradient descent over several operating points")
    common(sp)
    sp.add_argument("--scenario", help="starting scenario (default: jeffcott fig6.4, flexhub fig6.16, flexshaft fig6.30)")
    sp.add_argument("--omega", required=True, help="speeds, comma-separated, rad/s")
    sp.add_argument("--imbalance", help="imbalances, comma-separated (model units)")
    sp.add_argument("--param", default="dG,dH", help="parameters to tune: dG, dH, observer_poles (default dG,dH)")
    sp.add_argument("--steps", type=int, default=20, help="Adam steps")
    sp.add_argument("--learning-rate", dest="learning_rate", type=_float, default=0.2, help="Adam step in log space")
    sp.add_argument("--t-end", dest="t_end", default="2",
                    help="horizon, s (multiple of 0.05), or a comma list: a continuation, --steps Adam steps on "
                         "each horizon in turn (e.g. 0.5,1.5,5; default 2)")
    sp.add_argument("--effort-weight", dest="effort_weight", type=_float, default=DEFAULT_EFFORT_WEIGHT,
                    help=f"weight of the mean squared control current, per A^2 (default {DEFAULT_EFFORT_WEIGHT:g})")
    sp.add_argument("--current-max", dest="current_max", metavar="A",
                    help="bound on each axis' control current, A, or 'inf' (default: the bias current)")
    sp.add_argument("--current-penalty", dest="current_penalty", type=_float, default=DEFAULT_CURRENT_PENALTY,
                    help=f"weight of the squared excess over --current-max, per A^2 (default {DEFAULT_CURRENT_PENALTY:g})")
    sp.add_argument("--growth-weight", dest="growth_weight", type=_float, default=0.0,
                    help="weight of the squared envelope growth over the horizon's last second, per (0.1 1/s)^2 "
                         "(default 0: off; needs --t-end >= 1)")
    sp.add_argument("--touchdown-weight", dest="touchdown_weight", type=_float, default=DEFAULT_TOUCHDOWN_WEIGHT,
                    help="weight of the share of the horizon after the run reached the air gap "
                         f"(default {DEFAULT_TOUCHDOWN_WEIGHT:g})")
    sp.add_argument("--checkpoint", action="store_true", help="jax.checkpoint per 0.05 s block (less memory)")
    sp.add_argument("--observer", metavar="NAME",
                    help=_OBSERVER_HELP)
    sp.add_argument("--scan", metavar="NAME=START:STOP:N",
                    help="start NAME (dG or dH, simulate's units) at the lowest loss of N geometrically spaced "
                         "values, evaluated in one vmapped program, instead of the thesis' value")
    sp.add_argument("--x0", help="initial displacement X,Y in m")
    sp.add_argument("--plot", metavar="FILE", help="PNG of the loss curve")
    sp.set_defaults(func=cmd_tune)

    sp = sub.add_parser("sensitivity", help="d(metric)/d(parameter) of one run (reverse mode through ETDRK4)")
    common(sp)
    sp.add_argument("--scenario", help="named scenario, e.g. fig6.16")
    sp.add_argument("--param", required=True, help="parameter name(s), comma-separated, e.g. cH or ci,dG")
    sp.add_argument("--metric", default="sync_amplitude",
                    help="sync_amplitude (default), final_amplitude, mean_square, objective, onset_speed")
    sp.add_argument("--omega", type=_float, help="rotor speed, rad/s")
    sp.add_argument("--imbalance", type=_float, help="static imbalance u (model units)")
    sp.add_argument("--dG", type=_float, help="Gp adaptation weight")
    sp.add_argument("--dH", type=_float, help="Hp adaptation weight")
    sp.add_argument("--t-on-G", dest="t_on_G", type=_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=_float, help="Hp activation time, s")
    sp.add_argument("--controller", choices=["adr", "fixed", "none"], help="controller (default: the scenario's)")
    sp.add_argument("--t-end", dest="t_end", type=_float, help="horizon, s (multiple of 0.05; default the scenario's)")
    sp.add_argument("--speeds", metavar="START:STOP:N", help="speed grid bracketing the onset (metric onset_speed)")
    sp.add_argument("--x0", help="initial displacement X,Y in m")
    sp.add_argument("--no-stop", action="store_true", help="do not freeze the run at the air gap")
    sp.set_defaults(func=cmd_sensitivity)

    sp = sub.add_parser("campbell", help="Campbell diagram of an FE rotor (natural frequencies vs spin speed)")
    sp.add_argument("--rotor", metavar="FILE.toml", help="rotor description (default: the thesis shaft)")
    sp.add_argument("--speed", required=True, help="spin speeds START:STOP:N, rad/s")
    sp.add_argument("--n", type=int, default=8, help="modes per speed")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--plot", metavar="FILE")
    sp.set_defaults(func=cmd_campbell)

    sp = sub.add_parser("spr", help="ASPR conditions: C B and the zeros of (A, B, CG) and (A, B, CH)")
    common(sp)
    sp.add_argument("--omega", type=_float, help="rotor speed, rad/s")
    sp.set_defaults(func=cmd_spr)

    sp = sub.add_parser("modes", help="lowest lateral natural frequencies of an FE rotor (rad/s)")
    sp.add_argument("--rotor", metavar="FILE.toml", help="rotor description (default: the thesis shaft)")
    sp.add_argument("--speed", type=_float, default=0.0, help="spin speed, rad/s")
    sp.add_argument("--beam", choices=["timoshenko", "euler-bernoulli"], help="beam theory")
    sp.add_argument("--n", type=int, default=8, help="number of frequencies")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_modes)

    sp = sub.add_parser("scenarios", help="list the named Chapter 6 scenarios")
    sp.add_argument("model", nargs="?")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_scenarios)

    from ._cli_reproduce import add_parser as _add_reproduce

    _add_reproduce(sub)
    return p


def _use_cpu_cores() -> None:
    """Make each CPU core a JAX device (``--xla_force_host_platform_device_count``), so that
    a sweep, sharded over the devices, uses every core: XLA:CPU runs the small per-step
    kernels of a batch on one core. Used by ``rotorjax sweep`` only (eigenvalue maps stay
    on one device: see :func:`rotorjax.analysis.eigenvalues`). Only before JAX starts its
    backend; ``ROTORJAX_CPU_DEVICES=N`` overrides the count, an explicit XLA_FLAGS wins."""
    import os

    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    try:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            return
    except (ImportError, AttributeError):  # private API moved: leave JAX's default
        return
    text = os.environ.get("ROTORJAX_CPU_DEVICES", "")
    try:
        n = int(text) if text else len(os.sched_getaffinity(0))
    except (ValueError, AttributeError):
        n = os.cpu_count() or 1
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_USAGE
        if args.command == "sweep":
            _use_cpu_cores()
        return args.func(args)
    except BrokenPipeError:
        # output piped into e.g. `head`, which closed early: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, TypeError, FileNotFoundError, RuntimeError, OSError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"rotorjax: error: {msg}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
