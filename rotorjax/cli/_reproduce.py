"""``rotorjax reproduce``: the command-line side of :mod:`rotorjax.reproduce` (parse, call, print)."""

from __future__ import annotations

import os

from ._common import add_mode, sampled_settings
from ._output import Progress, emit


def add_parser(sub) -> None:
    """Register the ``reproduce`` subcommand on the CLI's subparsers."""
    sp = sub.add_parser(
        "reproduce",
        help="rerun Figure 5.5 and Figures 6.1-6.33 under each preset; report the thesis' verdicts against ours",
    )
    sp.add_argument("--out", default="reproduce_out", metavar="DIR",
                    help="folder for figures/, verdicts.json, index.md, index.html (default reproduce_out)")
    sp.add_argument("--preset", action="append", metavar="NAME[,NAME...]",
                    help="presets to run (repeatable or comma list; default every preset of each model)")
    sp.add_argument("--only", action="append", metavar="PATTERN",
                    help="scenarios: exact name (fig6.3), glob (fig6.1*) or substring (6.2); repeatable or comma list")
    sp.add_argument("--solver", choices=["etdrk4", "diffrax"], default="etdrk4",
                    help="etdrk4: batched fixed-step runs (default); diffrax: adaptive reference, one run at a time")
    sp.add_argument("--readings", action="store_true",
                    help="also run, for every row that disagrees with the thesis, the other readings of the source "
                         "its model declares (imbalance unit, forcing frequency, air gap stop, ...); "
                         "verdicts.json['readings'], a readings table in index.html")
    sp.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    add_mode(sp, both=True)
    sp.set_defaults(func=run)


def run(args) -> int:
    """Run the study, write the report into ``--out``, print a summary (text or ``--json``)."""
    from ..etd import ETDRK4
    from ..reproduce import reproduce
    from ..reproduce import write_modes
    from ..simulate import SolverSettings

    sampled = sampled_settings(args, True, False)
    if args.mode == "sampled" and args.solver != "etdrk4":
        raise ValueError("--solver chooses the continuous integrator; --mode sampled has its own")
    continuous = ETDRK4() if args.solver == "etdrk4" else SolverSettings()
    settings = sampled if args.mode == "sampled" else continuous
    with Progress("reproduce", "runs") as progress:
        report = reproduce(args.out, presets=args.preset, only=args.only, settings=settings, progress=progress,
                           readings=args.readings)
    files = {k: os.path.join(args.out, k) for k in ("index.html", "index.md", "verdicts.json")}
    modes = None
    if args.mode == "both":
        with Progress("reproduce (sampled)", "runs") as progress:
            other = reproduce(os.path.join(args.out, "sampled"), presets=args.preset, only=args.only,
                              settings=sampled, progress=progress)
        modes = write_modes(args.out, report, other)
        files.update({"sampled/index.html": os.path.join(args.out, "sampled", "index.html"),
                      "modes.md": os.path.join(args.out, "modes.md"), "modes.html": os.path.join(args.out, "modes.html"),
                      "modes.json": os.path.join(args.out, "modes.json")})
    rows = list(report.onsets) + list(report.rows)
    payload = {
        "out": args.out,
        "files": files,
        "run_time_s": report.run_time_s,
        "solver": report.solver,
        "rows": report.n_total,
        "agree": report.n_agree,
        "verdicts": [{"scenario": r.scenario, "model": r.model, "preset": r.preset,
                      "thesis_verdict": r.thesis_verdict, "verdict": r.verdict, "agree": r.agree,
                      "matches_documented": getattr(r, "matches_documented", r.agree)} for r in rows],
    }
    lines = [f"{'scenario':<8} {'preset':<24} {'thesis':<20} {'rotorjax':<34} agrees"]
    for r in rows:
        ours = r.verdict + (f" (gap at {r.gap_time:.4g} s)" if getattr(r, "gap_time", None) is not None else "")
        lines.append(f"{r.scenario:<8} {r.preset:<24} {r.thesis_verdict:<20} {ours:<34} {'yes' if r.agree else 'NO'}")
    lines.append(f"{report.n_agree} of {report.n_total} rows agree with the thesis; run time {report.run_time_s:.0f} s")
    figs, done = report.figures(), report.figures_reproduced()
    payload["figures_reproduced"] = done
    if report.readings is not None:
        payload["readings"] = {"runs": len(report.readings), "agree": sum(e["agree"] for e in report.readings),
                               "figures_by_readings_only": report.figures_by_readings_only()}
        lines.append(f"readings: {len(report.readings)} runs for the disagreeing rows, "
                     f"{payload['readings']['agree']} give the thesis' verdict")
    lines.append(f"{len(done)} of {len(figs)} figures come out as the thesis reports under at least one reading"
                 + (f" (by an alternative reading only: {', '.join(report.figures_by_readings_only())})"
                    if report.readings and report.figures_by_readings_only() else ""))
    if modes is not None:
        changed = [c for c in modes if c["changes"]]
        payload["modes"] = {"sampled_solver": other.solver, "agree_sampled": other.n_agree,
                            "changed": [{k: c[k] for k in ("scenario", "model", "preset")} | {
                                "continuous": c["continuous"]["verdict"], "sampled": c["sampled"]["verdict"]}
                                for c in changed]}
        lines.append(f"sampled loop ({other.solver.split(';')[0]}): {other.n_agree} of {other.n_total} rows agree; "
                     f"{len(changed)} rows change verdict (modes.md)")
        for c in changed:
            lines.append(f"  {c['scenario']:<8} {c['preset']:<24} {c['continuous']['verdict']} -> {c['sampled']['verdict']}")
    lines.append("written: " + ", ".join(files.values()))
    emit(args, payload, "\n".join(lines))
    return 0
