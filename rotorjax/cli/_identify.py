"""``rotorjax identify MODEL --records F.csv --param NAME[,NAME...]``: fit parameters to measured records."""

from __future__ import annotations

from ._common import initial_state, plant_of
from ._output import emit
from ._parsing import X0_HELP, add_common, parse_names, parse_sets

RECORDS_HELP = ("measured records, CSV (a header line) or .npz: columns record, t (s), omega (rad/s) and one per "
                "displacement signal of the model (m; `rotorjax params MODEL` lists them)")


def add_parser(sub) -> None:
    """Register ``identify`` on the CLI's subparsers."""
    sp = sub.add_parser("identify", help="fit model parameters to measured displacement records")
    add_common(sp)
    sp.add_argument("--records", required=True, metavar="FILE", help=RECORDS_HELP)
    sp.add_argument("--param", required=True, metavar="NAME[,NAME...]",
                    help="parameters to fit (`rotorjax params MODEL`; their --set values or defaults are the start)")
    sp.add_argument("--x0", help=X0_HELP.replace("default: the model's start", "default: estimated per record"))
    sp.add_argument("--solver", choices=("lm", "gn"), default="lm",
                    help="Levenberg-Marquardt (default) or Gauss-Newton (optimistix)")
    sp.add_argument("--max-steps", dest="max_steps", type=int, default=100, help="most optimiser steps (default 100)")
    sp.add_argument("--rank-tol", dest="rank_tol", type=float, default=1e-6,
                    help="relative singular value below which a direction is unidentifiable (default 1e-6)")
    sp.add_argument("--plot", metavar="FILE", help="PNG of the residuals against time per record and signal")
    sp.set_defaults(func=run)


def run(args) -> int:
    """Fit, then print the estimates with standard errors, the residual rms and the identifiability."""
    import optimistix as optx

    from ..identification import identify, load_records, plot_residuals

    spec, plant, system = plant_of(args, parse_sets(args.set))
    names = parse_names(args.param)
    records = load_records(args.records, plant.displacement_labels)
    x0 = initial_state(args, plant, spec) if args.x0 is not None else None
    solver = (optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8) if args.solver == "lm"
              else optx.GaussNewton(rtol=1e-8, atol=1e-8))
    res = identify(plant, records, names, x0=x0, solver=solver, max_steps=args.max_steps, rank_tol=args.rank_tol)
    units = {p.name: p.unit for p in plant.PARAMETERS}
    payload = {"model": spec.name, "preset": None if system is not None else (args.preset or spec.default_preset),
               "system": args.system, "records": args.records, "n_records": len(records.ids),
               "omega": [float(w) for w in records.omega], "solver": args.solver, "units": {n: units.get(n, "")
                                                                                         for n in names},
               "x0": "given" if x0 is not None else "estimated", **res.as_dict()}
    lines = [f"{spec.name}: {len(names)} parameters from {len(records.ids)} records ({records.n_samples} samples x "
             f"{len(records.labels)} signals), x0 {payload['x0']}, "
             f"{'converged' if res.converged else 'not converged'} after {res.steps} optimiser steps"]
    lines.append(f"  {'name':<12} {'estimate':>14} {'std error':>12}   {'95 % interval':<29}  scale")
    for n in names:
        se = res.std_errors[n]
        ci = res.interval(n)
        shown_se = f"{se:12.3g}" if se is not None else f"{'undefined':>12}"
        lines.append(f"  {n:<12} {res.estimates[n]:14.6g} " + shown_se
                     + (f"  [{ci[0]:.6g}, {ci[1]:.6g}]".ljust(31) if ci else " " * 31) + f"  {res.scale[n]}"
                     + (f"  {units[n]}" if units.get(n) else ""))
    lines.append(f"  residual rms {res.residual_rms * 1e6:.4g} um (noise estimate s = "
                 + (f"{res.noise_std * 1e6:.4g} um" if res.noise_std is not None else "undefined")
                 + f", {res.n_residuals} residuals, {res.n_fitted} fitted coordinates)")
    if len(names) > 1:
        pairs = [(a, b, res.correlation[i, j]) for i, a in enumerate(names) for j, b in enumerate(names) if j > i]
        lines.append("  correlation: " + ", ".join(f"{a}-{b} " + (f"{c:.3f}" if c == c else "undefined")
                                                   for a, b, c in pairs))
    if res.initial_std_errors is not None:
        lines.append("  initial displacements, estimated (um): " + "; ".join(
            f"{rid} " + ", ".join(f"{lab} {d * 1e6:.4g} +- {se * 1e6:.2g}" for lab, d, se in zip(res.labels, ds, ses))
            for rid, ds, ses in zip(res.record_ids, res.initial_displacements, res.initial_std_errors)))
    lines.append(f"  Jacobian rank {res.rank} of {res.n_fitted}, condition number {res.condition_number:.3g}")
    for u in res.unidentifiable:
        direction = " ".join(f"{v:+.3f} {c}" for c, v in u["direction"].items())
        lines.append(f"  unidentifiable direction (relative singular value {u['relative_singular_value']:.2g}): "
                     f"{direction}")
    if not res.converged:
        lines.append(f"  note: the optimiser stopped before convergence ({res.message}); the standard errors hold "
                     "at a minimum only: raise --max-steps or start closer")
    emit(args, payload, "\n".join(lines))
    if args.save_system is not None and system is not None:  # the file's system with the estimates
        from ..models import save_system
        from ._output import notice

        save_system(system.replace(dict(res.estimates)), args.save_system)
        notice(args, args.save_system, "the system with the estimates")
    if args.plot:
        plot_residuals(res, args.plot, f"rotorjax identify {spec.name}: residuals, simulated - measured")
    return 0
