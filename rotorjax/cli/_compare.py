"""``rotorjax compare MODEL --controllers adr,ufrc,...``: controllers side by side over a grid of speeds
and imbalances (amplitude, current, growth, margin); and the baselines' options of ``simulate`` and
``sweep`` (``--controller ufrc|notch|compensate``, and ``lqg`` and ``hinf`` on ``simulate``)."""

from __future__ import annotations

import argparse

from ._output import emit
from ._parsing import add_common, finite_float, parse_list

BASELINE_NAMES = ("ufrc", "notch", "compensate")
"""The synchronous baselines (:mod:`rotorjax.controllers._synchronous`): force-free rotation (unbalance
force rejection), a notch on the control current, unbalance compensation."""
LQG_NAME = "lqg"
"""LQG (:mod:`rotorjax.controllers._lqg`): LQR on a Kalman-filter estimate, designed at the run's speed."""
HINF_NAME = "hinf"
"""H-infinity (:mod:`rotorjax.controllers._hinf`): mixed sensitivity with the synchronous frequency weighted,
designed at the run's speed."""
DESIGNED_NAMES = (LQG_NAME, HINF_NAME)
"""The linear output feedbacks designed once for the run's plant at its speed."""
CONTROLLERS = ("adr", "fixed", "none") + BASELINE_NAMES + DESIGNED_NAMES
"""Every ``--controller`` choice."""
CONTROLLER_HELP = ("controller (default: the scenario's, or adr): adr, fixed (fixed gain + ADR), none, or a synchronous "
                   "baseline: ufrc (unbalance force rejection: zero synchronous bearing force), notch (zero synchronous "
                   "current; the negative stiffness still acts), compensate (zero synchronous displacement); "
                   "or lqg (LQR + Kalman filter) or hinf (mixed-sensitivity H-infinity rejecting the synchronous "
                   "frequency), designed at the run's speed, needs python-control (hinf: and slycot); docs/baselines.md")


def add_baseline_options(sp) -> None:
    """``--sync-gain`` and ``--learning`` (the synchronous baselines' gain and learning direction)."""
    sp.add_argument("--sync-gain", dest="sync_gain", type=finite_float,
                    help="gain g of ufrc/notch/compensate, 1/s: the decay rate of the synchronous error (default 1)")
    sp.add_argument("--learning", choices=("sensitivity", "plain"),
                    help="learning direction of ufrc/notch/compensate: sensitivity (the inverse synchronous sensitivity "
                    "of the linear loop, default; stable at every speed for small g) or plain (none: the classic law, "
                    "unstable below the critical speed for ufrc/notch, above it for compensate)")
    sp.add_argument("--stability-margin", dest="stability_margin", type=finite_float,
                    help="hinf only: design with every loop pole left of Re s = -A, 1/s (default 0); needed where the "
                    "plant has undamped modes (docs/baselines.md)")


def build_any_loop(args, build_loop, prepare: bool):
    """``build_loop(args)`` (:func:`rotorjax.cli._common.build_loop`) with the synchronous baselines: for
    ``--controller ufrc|notch|compensate`` the loop of controller ``none`` with the baseline as its
    controller (``prepare``: its learning direction computed once for the loop's plant, for a single
    run; a sweep leaves it to each point). Returns what ``build_loop`` returns."""
    kind = getattr(args, "controller", None)
    if kind != HINF_NAME and getattr(args, "stability_margin", None) is not None:
        raise ValueError("--stability-margin applies to --controller hinf only")
    if kind in DESIGNED_NAMES:
        return build_designed_loop(args, build_loop, prepare)
    if kind not in BASELINE_NAMES:
        for opt in ("sync_gain", "learning"):
            if getattr(args, opt, None) is not None:
                raise ValueError(f"--{opt.replace('_', '-')} applies to --controller ufrc, notch or compensate only")
        return build_loop(args)
    from ..controllers import make_baseline
    from ..loop import ClosedLoop

    for opt in ("dG", "dH", "t_on_G", "t_on_H"):
        if getattr(args, opt, None) is not None:
            raise ValueError(f"--{opt.replace('_', '-')} is an ADR setting; --controller {kind} has none (its gain: "
                             "--sync-gain)")
    if getattr(args, "save_system", None) is not None:
        raise ValueError(f"--save-system does not record --controller {kind}; run it without --save-system")
    spec, scenario, loop, _info, system = build_loop(argparse.Namespace(**{**vars(args), "controller": "none"}))
    gain = 1.0 if getattr(args, "sync_gain", None) is None else float(args.sync_gain)
    learning = getattr(args, "learning", None) or "sensitivity"
    ctrl = make_baseline(kind, gain, learning)
    ctrl.init_state(loop.plant)  # refuses a plant it cannot act on, before anything runs
    if prepare:
        ctrl = ctrl.prepare(loop.plant)
    info = {"controller": kind, "sync_gain": gain, "learning": learning}
    return spec, scenario, ClosedLoop(loop.plant, ctrl), info, system


def _refuse_options(args, kind: str) -> None:
    """ValueError for an ADR, baseline or ``--save-system`` option given with ``--controller kind``."""
    for opt in ("dG", "dH", "t_on_G", "t_on_H"):
        if getattr(args, opt, None) is not None:
            raise ValueError(f"--{opt.replace('_', '-')} is an ADR setting; --controller {kind} has none")
    for opt in ("sync_gain", "learning"):
        if getattr(args, opt, None) is not None:
            raise ValueError(f"--{opt.replace('_', '-')} applies to --controller ufrc, notch or compensate only")
    if getattr(args, "save_system", None) is not None:
        raise ValueError(f"--save-system does not record --controller {kind}; run it without --save-system")


def build_designed_loop(args, build_loop, prepare: bool):
    """``--controller lqg|hinf``: the loop of controller ``none`` with the default design of
    :func:`rotorjax.controllers.lqg` or :func:`rotorjax.controllers.hinf` for its plant at its speed
    as the controller. ``prepare`` False (a sweep, whose points change the plant) is refused: the
    design would stay that of the base speed."""
    import numpy as np

    from ..controllers import hinf, lqg
    from ..loop import ClosedLoop

    kind = args.controller
    if not prepare:
        raise ValueError(f"--controller {kind} is designed at one speed and is not redesigned per point; "
                         "use simulate or compare (one design per run)")
    _refuse_options(args, kind)
    spec, scenario, loop, _info, system = build_loop(argparse.Namespace(**{**vars(args), "controller": "none"}))
    if kind == LQG_NAME:
        ctrl = lqg(loop.plant)
        ctrl.init_state(loop.plant)
        info = {"controller": kind, "weights": "default",
                "regulator_max_re": float(np.max(ctrl.regulator_poles().real)),
                "observer_max_re": float(np.max(ctrl.observer_poles().real))}
    else:
        margin = 0.0 if getattr(args, "stability_margin", None) is None else float(args.stability_margin)
        ctrl = hinf(loop.plant, margin=margin)
        ctrl.init_state(loop.plant)
        info = {"controller": kind, "weights": "default", "stability_margin": margin, "gamma": float(ctrl.gamma),
                "loop_max_re": float(np.max(np.linalg.eigvals(np.asarray(ctrl.augmented_matrix(loop.plant))).real))}
    return spec, scenario, ClosedLoop(loop.plant, ctrl), info, system


def check_controller_names(text: str) -> list[str]:
    """``--controllers A,B,...`` as names of :data:`CONTROLLERS`; ValueError with the closest name
    for an unknown one."""
    import difflib

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("--controllers expects names separated by commas, e.g. adr,ufrc,notch,compensate")
    for n in names:
        if n not in CONTROLLERS:
            close = difflib.get_close_matches(n, CONTROLLERS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown controller {n!r}{hint} (known: {', '.join(CONTROLLERS)})")
    if len(set(names)) != len(names):
        raise ValueError(f"--controllers names a controller twice: {text!r}")
    return names


def linear_margin(kind: str, loop):
    """``-max Re(eig)`` (1/s) of the loop's linear form where it has one at constant speed: the
    plant's own loop (``none``) and the synchronous baselines
    (:meth:`rotorjax.controllers.AbstractSynchronousRejection.augmented_matrix`), LQG and H-infinity
    (:meth:`rotorjax.controllers.AbstractLinearController.augmented_matrix`); None for the adaptive
    ADR (``adr``, ``fixed``), whose loop is not linear. Positive: every mode decays."""
    import numpy as np

    if kind in BASELINE_NAMES + DESIGNED_NAMES:
        A = loop.controller.augmented_matrix(loop.plant)
    elif kind == "none":
        A = loop.linear_matrix()
    else:
        return None
    return float(-np.max(np.linalg.eigvals(np.asarray(A)).real))


def add_parser(sub) -> None:
    """Register ``compare`` on the CLI's subparsers."""
    sp = sub.add_parser("compare", help="controllers side by side (ADR and the synchronous baselines) over speeds "
                        "and imbalances")
    add_common(sp)
    sp.add_argument("--controllers", default="adr,ufrc,notch,compensate",
                    help="controllers to compare, comma-separated (default adr,ufrc,notch,compensate; "
                    f"known: {', '.join(CONTROLLERS)})")
    sp.add_argument("--omega", help="rotor speed(s), rad/s, comma-separated (default: the preset's)")
    sp.add_argument("--imbalance", help="imbalance(s) u in the model's unit, comma-separated (default: the preset's)")
    sp.add_argument("--dG", type=finite_float, help="ADR Gp weight (adr, fixed; default the model's scenario-free 0)")
    sp.add_argument("--dH", type=finite_float, help="ADR Hp weight (adr, fixed)")
    sp.add_argument("--t-end", dest="t_end", type=finite_float, default=10.0, help="end time of each run, s (default 10)")
    add_baseline_options(sp)
    sp.set_defaults(func=run)


def run(args) -> int:
    """One adaptive run per controller and grid point; the table (or ``--json``) of amplitude, current,
    growth rate, linear margin and verdict."""
    from ..metrics import sync_current
    from ..simulate import SolverSettings, simulate_compiled
    from ._common import build_loop, check_t_end, initial_state, shown

    names = check_controller_names(args.controllers)
    check_t_end(args.t_end)
    omegas = [None] if args.omega is None else parse_list(args.omega, "--omega")
    us = [None] if args.imbalance is None else parse_list(args.imbalance, "--imbalance")
    rows, model, preset = [], None, None
    for kind in names:
        for omega in omegas:
            for u in us:
                a = argparse.Namespace(
                    model=args.model, system=args.system, save_system=args.save_system, preset=args.preset,
                    set=args.set, scenario=None, omega=omega, imbalance=u, controller=kind, observer=None,
                    dG=args.dG if kind in ("adr", "fixed") else None, dH=args.dH if kind in ("adr", "fixed") else None,
                    t_on_G=None, t_on_H=None, runup=None, retainer=None, x0=None,
                    sync_gain=args.sync_gain if kind in BASELINE_NAMES else None,
                    learning=args.learning if kind in BASELINE_NAMES else None,
                    stability_margin=args.stability_margin if kind == HINF_NAME else None)
                spec, _, loop, info, _ = build_any_loop(a, build_loop, prepare=True)
                model, preset = spec.name, args.preset or spec.default_preset
                x0 = initial_state(a, loop.plant, spec)
                result = simulate_compiled(loop, x0, float(args.t_end), SolverSettings())
                m = result.metrics.as_dict()
                rows.append({
                    "controller": kind,
                    "omega": float(loop.plant.omega),
                    "u": float(loop.plant.parameter_where("u")(loop.plant)),
                    "sync_amplitude": m["sync_amplitude"],
                    "sync_current": sync_current(loop, result),
                    "growth_rate": m["growth_rate"],
                    "margin": linear_margin(kind, loop),
                    "verdict": m["verdict"],
                    "status": m["status"],
                    "settings": info,
                })
    payload = {"model": model, "preset": preset, "controllers": names, "t_end": args.t_end,
               "units": {"omega": "rad/s", "u": "model units", "sync_amplitude": "m", "sync_current": "A",
                         "growth_rate": "1/s", "margin": "1/s"},
               "rows": rows}
    lines = [f"{model} ({preset}): {len(rows)} runs of {args.t_end:g} s",
             f"  {'controller':<11}{'omega':>8}{'u':>10}{'sync amp':>14}{'sync current':>15}{'growth':>12}"
             f"{'margin':>12}  verdict"]
    for r in rows:
        lines.append(f"  {r['controller']:<11}{r['omega']:>8g}{r['u']:>10g}"
                     f"{shown(r['sync_amplitude'], 1e3, 'mm', '.4g'):>14}{shown(r['sync_current'], 1.0, 'A', '.4g'):>15}"
                     f"{shown(r['growth_rate'], 1.0, '1/s', '.3g'):>12}{shown(r['margin'], 1.0, '1/s', '.3g'):>12}"
                     f"  {r['verdict']}")
    lines.append("  sync amp: synchronous displacement amplitude; sync current: synchronous control current "
                 "(levitation + controller); margin: -max Re(eig) of the linear loop (adaptive ADR: undefined)")
    emit(args, payload, "\n".join(lines))
    return 0
