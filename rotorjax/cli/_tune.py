"""``rotorjax tune MODEL``: ADR weights (and observer poles) by gradient descent over operating points."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import scenarios
from ..models import get_model
from ..tuning._weights import DEFAULT_CURRENT_PENALTY, DEFAULT_EFFORT_WEIGHT, DEFAULT_TOUCHDOWN_WEIGHT
from ._common import (add_allow_short, add_mode, check_t_end, initial_state, load_system_of, refuse_set_and_option,
                      sampled_settings, save_system_of, shown, status_notes)
from ._output import emit
from ._parsing import (OBSERVER_HELP, X0_HELP, add_common, finite_float, parse_list, parse_names, parse_scan, parse_sets,
                       parse_uncertain, parse_values)


OBJECTIVE_TEXT = ("mean over operating points of: mean |displacement|^2/(1 mm)^2 + effort_weight * "
                  "mean |i|^2/(1 A)^2 + current_penalty * mean sum max(|i| - current_max, 0)^2/(1 A)^2, "
                  "i = controller command as coil current per axis (rotorjax.tuning), ETDRK4 runs")


def add_parser(sub) -> None:
    """Register ``tune`` on the CLI's subparsers."""
    sp = sub.add_parser("tune", help="tune ADR weights by gradient descent over several operating points")
    add_common(sp)
    sp.add_argument("--scenario", help="starting scenario (default: the model's tuning scenario, `rotorjax scenarios MODEL`)")
    sp.add_argument("--omega", required=True, help="speeds, rad/s: A,B,C or START:STOP:N")
    sp.add_argument("--imbalance", help="imbalances (model units): A,B,C or START:STOP:N")
    sp.add_argument("--param", default="dG,dH", help="parameters to tune: dG, dH, observer_poles (default dG,dH)")
    sp.add_argument("--steps", type=int, default=20, help="Adam steps")
    sp.add_argument("--learning-rate", dest="learning_rate", type=finite_float, default=0.2,
                    help="Adam step in log space")
    sp.add_argument("--t-end", dest="t_end", default="2",
                    help="horizon, s (multiple of 0.05), or a comma list: a continuation, --steps Adam steps on "
                         "each horizon in turn (e.g. 0.5,1.5,5; default 2)")
    sp.add_argument("--effort-weight", dest="effort_weight", type=finite_float, default=DEFAULT_EFFORT_WEIGHT,
                    help=f"weight of the mean squared control current, per A^2 (default {DEFAULT_EFFORT_WEIGHT:g})")
    sp.add_argument("--current-max", dest="current_max", metavar="A",
                    help="bound on each axis' control current, A, or 'inf' (default: the bias current)")
    sp.add_argument("--current-penalty", dest="current_penalty", type=finite_float, default=DEFAULT_CURRENT_PENALTY,
                    help=f"weight of the squared excess over --current-max, per A^2 (default {DEFAULT_CURRENT_PENALTY:g})")
    sp.add_argument("--growth-weight", dest="growth_weight", type=finite_float, default=0.0,
                    help="weight of the squared envelope growth over the horizon's last second, per (0.1 1/s)^2 "
                         "(default 0: off; needs --t-end >= 1)")
    sp.add_argument("--touchdown-weight", dest="touchdown_weight", type=finite_float, default=DEFAULT_TOUCHDOWN_WEIGHT,
                    help="weight of the share of the horizon after the run reached the air gap "
                         f"(default {DEFAULT_TOUCHDOWN_WEIGHT:g})")
    sp.add_argument("--checkpoint", action="store_true", help="jax.checkpoint per 0.05 s block (less memory)")
    sp.add_argument("--observer", metavar="NAME", help=OBSERVER_HELP)
    sp.add_argument("--scan", metavar="NAME=START:STOP:N",
                    help="start NAME (dG or dH, simulate's units) at the lowest loss of N geometrically spaced "
                         "values, evaluated in one vmapped program, instead of the thesis' value")
    sp.add_argument("--x0", help=X0_HELP)
    add_allow_short(sp)
    add_mode(sp)
    g = sp.add_argument_group("robust tuning (rotorjax.tuning.tune_robust; docs/tuning.md, Robust tuning)")
    g.add_argument("--robust", action="store_true",
                   help="tune over Monte Carlo samples of --uncertain parameters, reduced by --risk; compare with "
                        "gains tuned at the distributions' centres on --holdout new samples")
    g.add_argument("--uncertain", action="append", metavar="NAME=DIST",
                   help="an uncertain plant parameter and its distribution (its units): U(a,b), N(mu,sigma) or "
                        "LogU(a,b), e.g. ci=U(40,80); repeat for several")
    g.add_argument("--risk", default="mean", metavar="mean|worst|cvar[:ALPHA]",
                   help="reduction of the per-sample losses: mean, worst (max) or cvar:ALPHA (mean of the worst "
                        "1-ALPHA fraction; cvar = cvar:0.9); default mean")
    g.add_argument("--samples", type=int, default=16, help="training samples (default 16)")
    g.add_argument("--holdout", type=int, default=64, help="held-out samples of the report (default 64)")
    g.add_argument("--sample-seed", dest="sample_seed", type=int, default=0, metavar="S",
                   help="seed of the training samples; the held-out samples use S + 1 (default 0)")
    sp.add_argument("--plot", metavar="FILE", help="PNG of the loss curve (with --robust: held-out amplitudes)")
    sp.set_defaults(func=run)


ROBUST_OPTIONS = (("--uncertain", "uncertain", None), ("--risk", "risk", "mean"), ("--samples", "samples", 16),
                  ("--holdout", "holdout", 64), ("--sample-seed", "sample_seed", 0))


def _current_max(text):
    """``--current-max``: ``None`` (the bias current), ``inf`` (no bound) or a positive number, A."""
    if text is None:
        return None
    value = text.strip().lower()
    current_max = math.inf if value == "inf" else parse_list(value, "--current-max")[0]
    if not current_max > 0:
        raise ValueError(f"--current-max must be > 0 (A; 'inf' for no bound), got {text}")
    return current_max


def run(args) -> int:
    """Tune, then print initial vs tuned values, loss terms and a forward check per operating point."""
    from ..etd import ETDRK4
    from ..params import set_params
    from ..plotting import plot_loss_history
    from ..tuning import OBSERVER_POLES, Objective, bias_current, grid_start, set_tunable, summarize, tunable_names, tune

    if not args.robust:
        given = [opt for opt, dest, default in ROBUST_OPTIONS if getattr(args, dest) != default]
        if given:
            raise ValueError(f"{', '.join(given)} need --robust")
    else:
        from ..tuning._distributions import parse_risk

        uncertain = parse_uncertain(args.uncertain)
        try:
            risk = parse_risk(args.risk)
        except ValueError as exc:
            raise ValueError(f"--risk: {exc}") from None
        if not uncertain:
            raise ValueError("--robust needs at least one --uncertain NAME=DIST")
        for opt, v in (("--samples", args.samples), ("--holdout", args.holdout)):
            if v < 1:
                raise ValueError(f"{opt} must be >= 1, got {v}")
        if args.scan:
            raise ValueError("--robust does not take --scan")
    system = load_system_of(args)
    if system is None:
        spec = get_model(args.model)
        scenario = scenarios.get(args.scenario or spec.default_tune_scenario())
        if scenario.model != spec.name:
            raise ValueError(f"scenario {scenario.name} belongs to model {scenario.model}, not {spec.name}")
    names = parse_names(args.param)
    omegas = parse_values(args.omega, "--omega")
    imbalances = parse_values(args.imbalance, "--imbalance") if args.imbalance else [None]
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    for opt, v in (("--effort-weight", args.effort_weight), ("--current-penalty", args.current_penalty),
                   ("--growth-weight", args.growth_weight), ("--touchdown-weight", args.touchdown_weight)):
        if v < 0:
            raise ValueError(f"{opt} must be >= 0, got {v}")
    current_max = _current_max(args.current_max)
    refuse_set_and_option(parse_sets(args.set), {"omega": args.omega, "u": args.imbalance})
    if system is None:
        base = scenario.build(args.preset, parse_sets(args.set), observer=args.observer)
        start, params = scenario.name, scenario.params
    else:  # the system file's loop with --set; its controller settings are the start
        system = system.replace(parse_sets(args.set))
        spec = system.model()
        base = system.loop(spec)
        start, params = f"system {args.system}", {}
    tunable = tunable_names(base)
    for n in names:
        if n not in ("dG", "dH", OBSERVER_POLES) or n not in tunable:
            avail = ", ".join(k for k in ("dG", "dH", OBSERVER_POLES) if k in tunable)
            raise ValueError(f"--param: can tune {avail} for {spec.name}, got {n!r}")
    loops = []
    for w in omegas:
        for u in imbalances:
            over = {"omega": w, **({} if u is None else {"u": u})}
            spec.make_plant(args.preset, {**params, **parse_sets(args.set), **over})  # validates
            loops.append(set_params(base, over))
    horizons = parse_list(args.t_end, "--t-end")  # one horizon, or a continuation
    for h in horizons:
        check_t_end(h)
    t_end = horizons[-1]
    x0 = initial_state(args, base.plant, spec)
    objective = Objective(effort_weight=args.effort_weight, current_max=current_max,
                          current_penalty=args.current_penalty, checkpoint=args.checkpoint,
                          growth_weight=args.growth_weight, touchdown_weight=args.touchdown_weight)
    sampled = sampled_settings(args, True, False)
    settings = ETDRK4() if sampled is None else sampled
    if args.robust:
        if len(horizons) > 1:
            raise ValueError("--robust takes one --t-end horizon, not a continuation")
        for name in uncertain:
            if name not in tunable:
                raise ValueError(f"--uncertain: unknown parameter {name!r} for {spec.name}; known: {', '.join(tunable)}")
            if name in ("omega", "u") or name in parse_sets(args.set):
                raise ValueError(f"--uncertain {name}: also given by --omega/--imbalance/--set; give it once")
        return _run_robust(args, spec, loops, names, x0, t_end, settings, objective, uncertain, risk,
                           omegas, imbalances, start)
    scan = None
    if args.scan:
        name, grid = parse_scan(args.scan)
        if name not in names:
            raise ValueError(f"--scan: {name} is not among the tuned parameters ({', '.join(names)})")
        scan = grid_start(loops, name, np.asarray(grid) * spec.adr_scale(name), x0, t_end, settings=settings,
                          objective=objective)
    res = tune(loops, names, x0=x0, t_end=tuple(horizons) if len(horizons) > 1 else t_end, steps=args.steps,
               learning_rate=args.learning_rate, settings=settings,
               start=None if scan is None else {scan.name: scan.best},
               **dataclasses.asdict(objective))
    points = [(w, u) for w in omegas for u in imbalances]  # the order of `loops`
    # the step tuning ended with (after its discretisation check)
    fine = (ETDRK4(dt=res.dt, allow_short=args.allow_short) if sampled is None
            else sampled_settings(args, True, args.allow_short))
    checks = [(summarize(lp, x0, t_end, fine, res.objective),
               summarize(set_tunable(lp, res.tuned), x0, t_end, fine, res.objective)) for lp in loops]

    def cli_units(values):
        """Tuned values in the units of ``simulate`` (dG, dH unscaled; poles as they are)."""
        return {n: (v if n == OBSERVER_POLES else v / spec.adr_scale(n)) for n, v in values.items()}

    cli, tuned = cli_units(res.initial), cli_units(res.tuned)
    obj = res.objective
    payload = {"model": spec.name, "preset": args.preset or spec.default_preset,
               "scenario": None if system is not None else start, "system": args.system,
               "omega": omegas, "imbalance": [u for u in imbalances if u is not None], "t_end": t_end,
               "horizons": horizons,
               "objective": OBJECTIVE_TEXT,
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
               "solver": fine.describe(),
               # forward ETDRK4 runs over t_end per operating point (omega-major, as in the lists above)
               "check": [{"omega": w, **({} if u is None else {"imbalance": u}),
                          "initial": a.as_dict(), "tuned": b.as_dict()}
                         for (w, u), (a, b) in zip(points, checks)]}
    horizons_text = " -> ".join(f"{h:g}" for h in horizons)
    lines = [f"{spec.name} ({payload['preset']}), from {start}, {len(loops)} operating points, {horizons_text} s:"]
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
    if res.loss_check is not None:
        lines.append(f"  (ETDRK4 step {res.dt * 1e3:g} ms; the tuned loss at half that step: {res.loss_check:.6g})")
    else:
        lines.append(f"  ({fine.describe()})")
    origin = "the file's" if system is not None else "thesis"
    lines.append(f"forward check ({fine.describe()}, {t_end:g} s) per operating point, {origin} -> tuned:")

    def settle(r):
        """Settling time to the synchronous orbit, as shown."""
        return shown(r.steady_settling_time, 1.0, "s", ".3g") + ("" if r.steady_settled else " (not settled)")

    def gap(r):
        """The run's status where it is not plainly ok, as shown."""
        if r.status == "reached_gap":
            return f" (gap at {r.t_final:.3g} s)"
        if r.status == "ok":
            return " (short run: judged by the air gap alone)" if r.short else ""
        return f" ({r.status} at {shown(r.t_final, 1.0, 's', '.3g')})"

    for (w, u), (a, b) in zip(points, checks):
        lines.append(f"  omega {w:g}" + ("" if u is None else f", imbalance {u:g}") + f": {a.verdict}{gap(a)} -> "
                     f"{b.verdict}{gap(b)}; settling to the synchronous orbit {settle(a)} -> {settle(b)}; "
                     f"peak current {shown(a.peak_current, 1.0, 'A', '.3g')} -> {shown(b.peak_current, 1.0, 'A', '.3g')}")
    lines.extend(f"  note: {n}" for n in status_notes([r.status for pair in checks for r in pair],
                                                      [r.dt_suggested for pair in checks for r in pair]))
    payload["bias_current"] = float(bias_current(base.plant))  # A
    lines.extend(f"  note: {n}" for n in _bias_notes(points, checks, payload["bias_current"]))
    if OBSERVER_POLES in names:
        poles = ",".join(f"{p:.10g}" for p in tuned[OBSERVER_POLES])
        lines.append(f"  (feed back with: rotorjax simulate ... --observer-poles={poles})")
    emit(args, payload, "\n".join(lines))
    # what the forward check ran: the tuned weights (in simulate's units)
    save_system_of(args, system, **{n: float(tuned[n]) for n in names if n in ("dG", "dH")})
    if args.plot:
        plot_loss_history(res.history, f"rotorjax tune {spec.name}: loss J per Adam step, tuning " + ", ".join(names),
                          args.plot)
    return 0


def _bias_notes(points, checks, bias: float) -> list[str]:
    """One note per forward check whose peak control current (A) exceeds the plant's bias
    current ``bias`` (A): there a coil current ``IB - i`` of a differential pair would change
    sign, and the linearisation the model's Kx, Ki hold (Eq. 3.4-3.9) no longer does."""
    notes = []
    for (w, u), pair in zip(points, checks):
        over = [(which, r.peak_current) for which, r in zip(("initial", "tuned"), pair)
                if np.isfinite(r.peak_current) and r.peak_current > bias]
        if over:
            where = f"omega {w:g}" + ("" if u is None else f", imbalance {u:g}")
            peaks = ", ".join(f"{which} {p:.3g} A" for which, p in over)
            notes.append(f"{where}: peak control current ({peaks}) exceeds the bias current {bias:.3g} A; "
                         "a coil current IB - i changes sign there and the linearised bearing (Kx, Ki) no longer holds")
    return notes


ROBUST_TEXT = ("risk (mean, max or CVaR) over training samples of the uncertain parameters of the objective J "
               "(mean over operating points; rotorjax.tuning), one vmapped ETDRK4 run per sample")


def _run_robust(args, spec, loops, names, x0, t_end, settings, objective, uncertain, risk, omegas, imbalances,
                start) -> int:
    """``tune --robust``: gains tuned at the distributions' centres (nominal) and over the training
    samples (robust), both compared with the starting gains on ``--holdout`` new samples."""
    from ..tuning import (OBSERVER_POLES, bias_current, draw_samples, holdout_report, training_risk, tune_nominal,
                          tune_robust)

    common = dict(x0=x0, t_end=t_end, steps=args.steps, learning_rate=args.learning_rate, settings=settings,
                  objective=objective)
    nominal = tune_nominal(loops, uncertain, names, **common)
    robust = tune_robust(loops, uncertain, names, risk=risk, samples=args.samples, seed=args.sample_seed, **common)
    held = draw_samples(uncertain, args.holdout, args.sample_seed + 1)
    check = dataclasses.replace(settings, allow_short=bool(args.allow_short))  # the held-out runs' verdicts
    gains = {"initial": robust.initial, "nominal": nominal.tuned, "robust": robust.tuned}
    reports = {k: holdout_report(loops, v, uncertain, held, x0, t_end, check, objective) for k, v in gains.items()}

    def cli_units(values):
        return {n: (v if n == OBSERVER_POLES else v / spec.adr_scale(n)) for n, v in values.items()}

    shown_gains = {k: cli_units(v) for k, v in gains.items()}
    payload = {"model": spec.name, "preset": args.preset or spec.default_preset, "scenario": None if args.system else start,
               "system": args.system, "omega": omegas, "imbalance": [u for u in imbalances if u is not None], "t_end": t_end,
               "objective": ROBUST_TEXT, "risk": str(risk),
               "uncertain": {n: str(d) for n, d in uncertain.items()},
               "samples": args.samples, "holdout": args.holdout, "sample_seed": args.sample_seed,
               "holdout_seed": args.sample_seed + 1,
               "effort_weight": objective.effort_weight,
               "current_max": float(bias_current(loops[0].plant)) if objective.current_max is None
               else (None if math.isinf(objective.current_max) else objective.current_max),
               "current_penalty": objective.current_penalty, "growth_weight": objective.growth_weight,
               "touchdown_weight": objective.touchdown_weight,
               "gains": shown_gains,
               "training": {"risk_initial": robust.loss_initial, "risk_robust": robust.loss_tuned,
                            "risk_robust_half_dt": robust.loss_check,
                            "risk_nominal": training_risk(loops, nominal.tuned, robust, x0, t_end, settings),
                            "loss_nominal_at_centre": nominal.loss_tuned,
                            "history": robust.history.tolist(), "nominal_history": nominal.history.tolist()},
               "holdout_report": reports, "solver": check.describe()}
    lines = [f"{spec.name} ({payload['preset']}), from {start}, {len(loops)} operating points, {t_end:g} s; "
             f"uncertain {', '.join(f'{n} ~ {d}' for n, d in uncertain.items())}; risk {risk}, "
             f"{args.samples} training samples (seed {args.sample_seed}):"]
    lines.append(f"  {'':<16} {'initial':>12} {'nominal':>12} {'robust':>12}")
    for n in names:
        if n == OBSERVER_POLES:
            for k in range(len(shown_gains["initial"][n])):
                lines.append(f"  {f'pole {k + 1} [1/s]':<16}" + "".join(f" {shown_gains[g][n][k]:12.6g}" for g in gains))
        else:
            lines.append(f"  {n:<16}" + "".join(f" {shown_gains[g][n]:12.6g}" for g in gains))
    tr = payload["training"]
    lines.append(f"  {'training risk':<16} {tr['risk_initial']:12.6g} {tr['risk_nominal']:12.6g} {tr['risk_robust']:12.6g}")
    lines.append(f"held out: {args.holdout} samples (seed {args.sample_seed + 1}) x {len(loops)} operating points, "
                 f"{check.describe()}, {t_end:g} s; 5/50/95 % and max:")

    def q(stat, scale, fmt):
        if stat["defined"] == 0:
            return "undefined"
        text = "/".join(format(stat[k] * scale, fmt) for k in ("q5", "q50", "q95")) + f", max {stat['max'] * scale:{fmt}}"
        return text + ("" if stat["defined"] == reports["initial"]["runs"] else f" ({stat['defined']} runs define it)")

    for g in gains:
        r = reports[g]
        lines.append(f"  {g}: amplitude [mm] {q(r['amplitude'], 1e3, '.4g')}; peak current [A] "
                     f"{q(r['peak_current'], 1.0, '.4g')}; growth [1/s] {q(r['growth_rate'], 1.0, '.3g')}; "
                     f"J {q(r['loss'], 1.0, '.4g')}; unstable {r['unstable']:.0%}, touchdown {r['touchdown']:.0%}"
                     + (f", undetermined {r['undetermined']:.0%}" if r["undetermined"] else ""))
    emit(args, payload, "\n".join(lines))
    if args.plot:
        _plot_holdout(reports, f"rotorjax tune {spec.name} --robust, risk {risk}: {args.holdout} held-out samples of "
                               f"{', '.join(f'{n} ~ {d}' for n, d in uncertain.items())}", args.plot)
    return 0


def _plot_holdout(reports, title, path) -> None:
    """PNG at ``path``: box plots of the held-out amplitudes (mm) and peak control currents (A) of each gain set."""
    from ..plotting import _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    labels = list(reports)
    for ax, key, scale, label in ((axes[0], "amplitude_runs", 1e3, "amplitude over the last 0.5 s [mm]"),
                                  (axes[1], "peak_current_runs", 1.0, "peak control current [A]")):
        ax.boxplot([[a * scale for a in reports[k][key] if a is not None] for k in labels], whis=(5, 95))
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_ylabel(label)
        ax.set_xlabel("gains (box: quartiles; whiskers: 5 and 95 %)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
