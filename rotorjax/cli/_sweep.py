"""``rotorjax sweep MODEL``: the adaptive loop over a grid of speeds, gains and imbalances (ETDRK4, batched)."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile

import numpy as np

from .. import __version__
from ._common import (MAX_STEPS, RETAINER_HELP, RUNUP_HELP, add_allow_short, add_mode, build_loop, initial_state,
                      refuse_set_and_option, sampled_settings, save_system_of, shown, status_notes, step_text,
                      t_end_or_default)
from ._compare import CONTROLLER_HELP, CONTROLLERS, add_baseline_options, build_any_loop
from ._output import Progress, emit
from ._parsing import X0_HELP, add_common, finite_float, parse_range, parse_sets


def add_parser(sub) -> None:
    """Register ``sweep`` on the CLI's subparsers."""
    sp = sub.add_parser("sweep", help="adaptive closed loop over a grid of speeds, gains and imbalances")
    add_common(sp)
    sp.add_argument("--scenario", help="base scenario (its controller and parameters), e.g. fig6.4")
    sp.add_argument("--omega", help="rotor speed(s), rad/s: VALUE, A,B,C or START:STOP:N (required without --runup)")
    sp.add_argument("--runup", metavar="START:END:TIME[:T_START]", help=RUNUP_HELP)
    sp.add_argument("--ramp-time", dest="ramp_time", help="with --runup: ramp duration(s), s (the grid axis "
                    "ramp_time): VALUE, A,B,C or START:STOP:N")
    sp.add_argument("--dG", help="Gp weight(s), thesis units: VALUE, A,B,C or START:STOP:N")
    sp.add_argument("--dH", help="Hp weight(s): VALUE, A,B,C or START:STOP:N")
    sp.add_argument("--imbalance", help="imbalance u (model units): VALUE, A,B,C or START:STOP:N")
    sp.add_argument("--retainer", metavar="CLEARANCE", type=finite_float,
                    help=RETAINER_HELP + "; a point whose rotor touched it reads touchdown")
    sp.add_argument("--t-on-G", dest="t_on_G", type=finite_float, help="Gp activation time, s")
    sp.add_argument("--t-on-H", dest="t_on_H", type=finite_float, help="Hp activation time, s")
    sp.add_argument("--controller", choices=CONTROLLERS, help=CONTROLLER_HELP)
    add_baseline_options(sp)
    sp.add_argument("--t-end", dest="t_end", type=finite_float, help="end time, s (default 5)")
    sp.add_argument("--x0", help=X0_HELP)
    sp.add_argument("--dt", type=finite_float, default=5e-4, help="ETDRK4 step = sample interval, s (default 5e-4)")
    sp.add_argument("--no-stop", action="store_true", help="keep integrating after the air gap is reached")
    add_allow_short(sp)
    add_mode(sp)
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
    sp.set_defaults(func=run)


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
        sys.stdout.flush()
        self.saved = os.dup(1)
        os.dup2(2, 1)
        return self

    def __exit__(self, *exc):
        sys.stdout.flush()
        os.dup2(self.saved, 1)
        os.close(self.saved)
        return False


def _grid(args, spec, loop, ctrl_info) -> dict:
    """The grid in the library's units: ``omega`` (or, with ``--runup``, ``ramp_time``) always; ``dG``,
    ``dH`` and ``u`` where given."""
    from ..params import parameter_names

    refuse_set_and_option(parse_sets(args.set), {"omega": args.omega, "u": args.imbalance})
    if args.runup is not None:
        if args.omega is not None:
            raise ValueError("--runup sets the speed; give it without --omega")
        grid = {"ramp_time": (np.array([float(loop.plant.profile.ramp_time)]) if args.ramp_time is None
                              else parse_range(args.ramp_time, "--ramp-time"))}
        if "ramp_time" in grid and not np.all(grid["ramp_time"] > 0):
            raise ValueError(f"--ramp-time must be > 0 s, got {args.ramp_time}")
    elif args.omega is None:
        raise ValueError("give --omega (the speed grid, rad/s) or --runup START:END:TIME")
    elif args.ramp_time is not None:
        raise ValueError("--ramp-time applies to --runup only")
    else:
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
    return grid


def sweep(*args, **kwargs):
    """:func:`rotorjax.sweep`, imported when a sweep runs (building the parser imports no JAX)."""
    from ..sweep import sweep as run_sweep

    return run_sweep(*args, **kwargs)


def _run_with_series(args, loop, grid, x0, t_end, settings, meta, quiet):
    """``--save-series``: one in-memory sweep keeping every displacement series; ``None`` off process 0.

    With ``--out`` the path is checked and the sweep's lock taken (process 0) before anything is
    computed, as for the chunked sweep."""
    import jax

    from .. import sweep_io
    from ..sweep_io import atomic_json, atomic_savez, chunk_arrays, sidecar_path

    lead = jax.process_index() == 0
    holder = None
    if args.out and lead:
        sweep_io.check_output_path(args.out)
        holder = sweep_io.acquire_lock(args.out)
    try:
        with quiet:
            res = sweep(loop, grid, x0, t_end, settings, save_series=True, sync_current=True)
        arrays = chunk_arrays(res)
        arrays["series_displacements"] = np.asarray(res.displacements)
        for k, v in grid.items():
            arrays[f"grid_{k}"] = np.asarray(v)
        if not lead:
            return None
        if args.out:
            atomic_savez(args.out, **arrays)
            atomic_json(sidecar_path(args.out), {**meta, "grid": {k: list(map(float, v)) for k, v in grid.items()},
                                                  "t_end": t_end, "status": "complete", "series": True})
        return arrays
    finally:
        if holder is not None:
            sweep_io.release_lock(args.out, holder)


def _run_chunked(args, loop, grid, x0, t_end, settings, meta, quiet):
    """The sweep chunk by chunk into ``--out`` (or a temporary file); ``None`` off process 0."""
    from ..sweep_io import run_sweep_to_disk

    out = args.out
    tmpdir = None
    if out is None:
        tmpdir = tempfile.mkdtemp(prefix="rotorjax-sweep-")
        out = os.path.join(tmpdir, "sweep.npz")
    try:
        with quiet, Progress("sweep", "points", lines=False) as progress:
            return run_sweep_to_disk(loop, grid, out, x0=x0, t_end=t_end, settings=settings, meta=meta,
                                     chunk=_chunk_size(args.chunk, grid), resume=args.resume, sync_current=True,
                                     progress=lambda done, total, _elapsed: progress(done, total))
    finally:
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)


def _chunk_size(chunk: int, grid: dict) -> int:
    """``--chunk``, at most the grid's size (a small grid is not padded to a large chunk)."""
    return max(1, min(int(chunk), int(np.prod([len(v) for v in grid.values()]))))


def _check_horizon(t_end: float, dt: float) -> None:
    """ValueError unless ``t_end`` is a whole number of the metrics' bins (``--dt`` divides them)
    and the run takes at most :data:`MAX_STEPS` steps."""
    from ..metrics import BIN

    n = round(t_end / BIN)
    if n < 1 or abs(n * BIN - t_end) > 1e-9 * t_end:
        raise ValueError(f"--t-end {t_end:g}: must be a whole multiple of {BIN} s (the metrics' bins)")
    if t_end / dt > MAX_STEPS:
        raise ValueError(f"--t-end {t_end:g} with --dt {step_text(dt)}: {t_end / dt:.3g} steps per run exceed "
                         f"the limit of {MAX_STEPS:.0e}")


def _verdicts(arrays) -> np.ndarray:
    """stable / unstable / touchdown / undetermined per point, as :attr:`rotorjax.Metrics.verdict`
    (``unstable`` and ``touched`` count only where ``determined``)."""
    from ..metrics import verdict_names

    return verdict_names(arrays["unstable"], arrays["determined"], arrays.get("touched", False))


def _point_text(verdict, status, short, t_final, dt_suggested, peak, final, settling, current=np.nan) -> str:
    """One grid point as the text table shows it."""
    text = f"{verdict:<12}"
    if status != "ok":
        text += f" {status} at {shown(t_final, 1.0, 's', '.4g')}"
        if status == "step_unstable" and np.isfinite(dt_suggested):
            text += f" (rerun with --dt {step_text(dt_suggested)})"
    elif short:
        text += " (short run: judged by the air gap alone)"
    return text + (f"  max {shown(peak, 1e3, 'mm', '.4g')}  final {shown(final, 1e3, 'mm', '.4g')}"
                   f"  settling {shown(settling, 1.0, 's', '.3g')}"
                   + (f"  sync current {shown(current, 1.0, 'A', '.4g')}" if np.isfinite(current) else ""))


def run(args) -> int:
    """Run the grid, print the verdict and metrics per point (or totals); ``--out`` files, ``--plot`` maps."""
    import jax

    from ..etd import ETDRK4
    from ..metrics import STATUS_NAMES
    from ..sweep import grid_points, use_cpu_cores
    from ..sweep_io import METRIC_KEYS, RESULT_KEYS

    use_cpu_cores()
    if args.resume and not args.out:
        raise ValueError("--resume needs --out FILE.npz (the sweep to continue)")
    if args.distributed:
        _init_distributed(args)
    spec, scenario, loop, ctrl_info, system = build_any_loop(
        argparse.Namespace(**{**vars(args), "omega": None, "imbalance": None, "dG": None, "dH": None}), build_loop,
        prepare=False)  # each point's learning direction from its own plant
    grid = _grid(args, spec, loop, ctrl_info)
    t_end = t_end_or_default(args, scenario, system)
    settings = sampled_settings(args, not args.no_stop, args.allow_short)
    if settings is None:
        try:
            settings = ETDRK4(dt=args.dt, stop_at_clearance=not args.no_stop, allow_short=args.allow_short)
        except ValueError as err:
            raise ValueError(f"--dt {args.dt:g}: {err}") from None
        _check_horizon(t_end, args.dt)
    else:
        _check_horizon(t_end, settings.h)
    if args.chunk < 1:
        raise ValueError(f"--chunk must be >= 1, got {args.chunk}")
    if args.save_series and args.resume:
        raise ValueError("--resume continues a chunked sweep; it does not apply to --save-series")
    x0 = initial_state(args, loop.plant, spec)
    meta = {
        "model": spec.name,
        "preset": args.preset or spec.default_preset,
        "scenario": scenario.name if scenario else None,
        "system": args.system,
        "parameters": {p.name: float(v) for p in loop.plant.PARAMETERS
                       if np.ndim(v := loop.plant.parameter_where(p.name)(loop.plant)) == 0},
        "controller": ctrl_info,
        "grid_units": {"omega": "rad/s", "ramp_time": "s", "dG": "thesis units (as simulate --dG)", "dH": "thesis units", "u": "model units"},
        "rotorjax_version": __version__,
        "jax_version": jax.__version__,
    }
    quiet = _StdoutToStderr() if args.distributed else contextlib.nullcontext()
    runner = _run_with_series if args.save_series else _run_chunked
    arrays = runner(args, loop, grid, x0, t_end, settings, meta, quiet)
    if arrays is None:  # not process 0 of a distributed job: it writes and reports
        return 0
    # report in CLI units
    grid_cli = {k: (v / spec.adr_scale(k) if k in ("dG", "dH") else v) for k, v in grid.items()}
    verdict = _verdicts(arrays)
    status = np.asarray(STATUS_NAMES)[np.asarray(arrays["status"]).astype(int)]
    dt_suggested = np.asarray(arrays["dt_suggested"], dtype=float)
    payload = {
        **meta,
        "grid": {k: [float(x) for x in v] for k, v in grid_cli.items()},
        "shape": list(verdict.shape),
        "t_end": t_end,
        "dt": settings.h if args.mode == "sampled" else args.dt,
        "solver": settings.describe(),
        "allow_short": args.allow_short,
        "verdict": verdict.tolist(),
        **{k: np.asarray(arrays[k]).tolist() for k in METRIC_KEYS + RESULT_KEYS if k not in ("unstable",)},
        # A per point, the synchronous control current over the last whole revolutions; null where undefined
        "sync_current": np.asarray(arrays["sync_current"], dtype=float).tolist() if "sync_current" in arrays
        else np.full(verdict.shape, np.nan).tolist(),
        "status": status.tolist(),  # names (STATUS_NAMES), not codes
        "out": args.out,
    }
    counts = {v: int((verdict == v).sum()) for v in ("stable", "unstable", "undetermined", "touchdown")}
    why = ", ".join(f"{name}: {int((status == name).sum())}" for name in STATUS_NAMES
                    if name not in ("ok", "reached_gap") and (status == name).any())
    lines = [f"{spec.name} ({payload['preset']}): {verdict.size} runs of {t_end:g} s, grid "
             + " x ".join(f"{k}[{len(v)}]" for k, v in grid_cli.items()),
             f"  stable: {counts['stable']}, unstable: {counts['unstable']}, undetermined: {counts['undetermined']}"
             + (f" ({why})" if why else "") + (f", touchdown: {counts['touchdown']}" if counts["touchdown"] else "")]
    if verdict.size <= 50:
        flatgrid, _ = grid_points(grid_cli)
        flat = {k: np.asarray(arrays[k]).reshape(-1)
                for k in ("short", "t_final", "dt_suggested", "max_displacement", "final_amplitude", "settling_time")}
        flat["sync_current"] = np.asarray(payload["sync_current"], dtype=float).reshape(-1)
        for i, (v, st) in enumerate(zip(verdict.reshape(-1), status.reshape(-1))):
            pt = ", ".join(f"{k}={flatgrid[k][i]:g}" for k in grid_cli)
            lines.append(f"  {pt:<40} " + _point_text(v, st, *(flat[k][i] for k in flat)))
    lines.extend(f"  note: {n}" for n in status_notes(status, dt_suggested))
    if args.out:
        lines.append(f"  written: {args.out} (+ sidecar .json)")
    emit(args, payload, "\n".join(lines))
    # the grid's axes stay on the command line; the file keeps the point they are built around
    save_system_of(args, system, t_end=float(t_end))
    if args.plot:
        _plot(args, spec, loop, grid, grid_cli, arrays, payload["preset"])
    return 0


def _plot(args, spec, loop, grid, grid_cli, arrays, preset) -> None:
    """``--plot``: verdict / final amplitude / settling maps, with the non-adaptive onset speeds."""
    from ..analysis import onset_speeds
    from ..loop import ClosedLoop
    from ..plotting import plot_sweep

    onset = None
    try:
        omegas = grid.get("omega", ())
        if len(omegas) > 1:
            onset = onset_speeds(ClosedLoop(loop.plant), omegas).speeds
    except ValueError:
        onset = None
    shown_arrays = {**arrays, "verdict": _verdicts(arrays)}  # the verdicts as the command prints them
    units = {"u": next((p.unit for p in loop.plant.PARAMETERS if p.name == "u"), "")}
    units.update({n: f"x {spec.adr_scale(n):g}" for n in ("dG", "dH") if spec.adr_scale(n) != 1})
    plot_sweep(grid_cli, shown_arrays, onset, f"{spec.name} ({preset})", args.plot, units)
