"""``rotorjax stability MODEL``: eigenvalues of the non-adaptive loop over speed (and a second parameter).

A plant whose time-domain form approximates another model (``AbstractPlant.exact_eigenvalues()``
not None, e.g. ``jeffcott --set internal_damping=hysteretic``: the complex stiffness, fitted by
Maxwell arms) reports that model's spectrum and onsets (continuous loop, one speed axis), and
beside them the time-domain model's (``time_domain`` in the JSON); ``--sensitivity`` refers to
the time-domain onsets. ``--vary`` and ``--mode sampled`` analyse the time-domain model.

A time-periodic plant (``AbstractPlant.period()`` not None, e.g. ``flexhub --set form=anisotropic``)
is analysed where it is time-invariant, with no flag (:func:`rotorjax.analysis.stability_method`,
the JSON's ``analysis``): in the plant's invariant frame by the eigenvalues there
(``frame_eigenvalues``: ``--set aniso_frame=rotating``), otherwise by Floquet theory
(``floquet``: ``aniso_frame=thesis``): the Floquet multipliers ``mu`` (eigenvalues of the
monodromy matrix over one period T) and the growth rate ``ln max|mu| / T``, 1/s; onsets where
``max |mu| = 1`` (:mod:`rotorjax.floquet`). Onsets come with their directions: +1 where the loop
becomes unstable with rising speed, -1 where it recovers (the end of an unstable band)."""

from __future__ import annotations

import numpy as np

from ._output import check_output_file, emit
from ._common import add_mode, plant_of, sampled_settings, save_system_of
from ._parsing import add_common, parse_range, parse_sets


def add_parser(sub) -> None:
    """Register ``stability`` on the CLI's subparsers."""
    sp = sub.add_parser("stability", help="eigenvalues of the non-adaptive loop over speed")
    add_common(sp)
    sp.add_argument("--omega", required=True, help="speeds, rad/s: START:STOP:N or A,B,C")
    sp.add_argument("--vary", metavar="NAME=START:STOP:M", help="second axis: a plant parameter, START:STOP:M or A,B,C "
                    "(heat map + onset curve)")
    sp.add_argument("--sensitivity", action="append", metavar="NAME",
                    help="d(onset speed)/d(NAME) by the implicit function theorem (repeatable)")
    sp.add_argument("--out", metavar="FILE.npz", help="write the arrays")
    sp.add_argument("--plot", metavar="FILE", help="write a PNG of max real part vs speed (or the map)")
    add_mode(sp)
    sp.set_defaults(func=run)


_LINEAR_ONLY = ("forcing", "sensor_bits", "noise", "seed", "current_limit")


def _sampled(args):
    """``--mode sampled``: the :class:`rotorjax.Sampled` of the discrete loop (fs, velocity, delay)."""
    for name in _LINEAR_ONLY:
        if getattr(args, name, None) is not None:
            raise ValueError(f"--{name.replace('_', '-')} does not apply to stability (the linear, unforced loop)")
    return sampled_settings(args, True, False)


def run(args) -> int:
    """Print the largest real part per speed and the onset speeds (``--vary``: per parameter value)."""
    from ..analysis import (exact_growth_rate, exact_onset_speeds, growth_rate, onset_sensitivity, onset_speeds,
                            spectral_radius, stability_method)
    from ..loop import ClosedLoop

    if args.out is not None:
        check_output_file(args.out, "--out", ".npz")
    omegas = parse_range(args.omega)
    spec, plant, system = plant_of(args, parse_sets(args.set))  # MODEL's, or the --system file's
    save_system_of(args, system)  # the analysis changes nothing of it: written now
    loop = ClosedLoop(plant)
    for name in args.sensitivity or []:
        if name not in spec.parameter_names() or name == "omega":
            raise ValueError(f"--sensitivity: unknown parameter {name!r} for model {spec.name}")
    preset = args.preset or spec.default_preset
    sampled = _sampled(args)
    if sampled is not None and args.sensitivity:
        raise ValueError("--sensitivity differentiates the continuous loop's eigenvalues; give --mode sampled "
                         "without --sensitivity")
    periodic = plant.period() is not None
    if periodic and sampled is not None:
        raise ValueError("--mode sampled: this plant is time-periodic; its stability is analysed by Floquet "
                         "theory for the continuous loop only (give --mode continuous)")
    method = "eigenvalues" if sampled is not None else stability_method(loop, omegas)
    if method == "floquet" and args.sensitivity:
        raise ValueError("--sensitivity differentiates eigenvalues; this plant is time-periodic (Floquet "
                         "analysis), give no --sensitivity")
    if args.vary:
        return _run_map(args, spec, preset, loop, omegas, sampled)
    if method == "floquet":
        return _run_floquet(args, spec, preset, loop, omegas)
    mr = growth_rate(loop, omegas, sampled)
    onset = onset_speeds(loop, omegas, settings=sampled) if len(omegas) > 1 else None
    speeds = list(onset.speeds) if onset else []
    sens = {name: [onset_sensitivity(loop, name, s) for s in speeds] for name in args.sensitivity or []}
    # a plant whose time-domain form approximates another model: that model's spectrum is the answer
    exact = exact_growth_rate(loop, omegas) if sampled is None else None
    time_domain = None
    if exact is not None:
        time_domain = {"max_real": [float(v) for v in mr], "onset_speeds": speeds,
                       "onset_directions": list(onset.directions) if onset else [], "onset_sensitivity": sens}
        exact_onset = exact_onset_speeds(loop, omegas) if len(omegas) > 1 else None
        mr, onset, sens = exact, exact_onset, {}
        speeds = list(onset.speeds) if onset else []
    payload = {
        "model": spec.name,
        "preset": preset,
        "mode": args.mode,
        "analysis": method,
        "omega": [float(w) for w in omegas],
        "max_real" if sampled is None else "growth_rate": [float(v) for v in mr],
        "onset_speeds": speeds,
        "onset_directions": list(onset.directions) if onset else [],
        "onset_sensitivity": sens,
    }
    if time_domain is not None:
        payload["spectrum"] = "exact"
        payload["time_domain"] = time_domain
    elif sampled is not None and not periodic and plant.exact_eigenvalues() is not None:
        payload["spectrum"] = "time_domain"  # the sampled loop of the time-domain model
    if time_domain is not None:
        lines = [f"{spec.name} ({preset}): max real part of the non-adaptive loop, exact spectrum "
                 "(and of the time-domain model that simulations integrate)"]
        for w, v, t in zip(omegas, mr, time_domain["max_real"]):
            lines.append(f"  Omega = {w:10.4f} rad/s   max Re = {v: .6g} 1/s   time domain {t: .6g} 1/s")
    elif sampled is None:
        frame = " (in the plant's invariant frame)" if method == "frame_eigenvalues" else ""
        lines = [f"{spec.name} ({preset}): max real part of the non-adaptive loop{frame}"]
        for w, v in zip(omegas, mr):
            lines.append(f"  Omega = {w:10.4f} rad/s   max Re = {v: .6g} 1/s")
    else:
        rho = spectral_radius(loop, omegas, sampled)
        payload["fs"] = float(sampled.fs)
        payload["solver"] = sampled.describe()
        payload["spectral_radius"] = [float(v) for v in rho]
        lines = [f"{spec.name} ({preset}): spectral radius of the non-adaptive loop, {sampled.describe()}"]
        for w, r, v in zip(omegas, rho, mr):
            lines.append(f"  Omega = {w:10.4f} rad/s   max |z| = {r:.9f}   fs ln|z| = {v: .6g} 1/s")
    lines.append("onset speeds (rad/s): " + _onsets_text(onset))
    for name, vals in sens.items():
        lines.append(f"d(onset)/d({name}): " + ", ".join(f"{v:.6g}" for v in vals))
    if time_domain is not None:
        td = time_domain["onset_speeds"]
        lines.append("time-domain onset speeds (rad/s): " + (", ".join(f"{s:.10g}" for s in td) if td else
                                                              "none in range"))
        for name, vals in time_domain["onset_sensitivity"].items():
            lines.append(f"d(time-domain onset)/d({name}): " + ", ".join(f"{v:.6g}" for v in vals))
    emit(args, payload, "\n".join(lines))
    if args.out:
        np.savez(args.out, omega=omegas, max_real=mr, onset_speeds=np.asarray(speeds))
    if args.plot:
        from ..plotting import plot_stability

        plot_stability(omegas, mr, speeds, f"{spec.name} ({preset})", args.plot,
                       **({} if sampled is None else {"ylabel": "growth rate fs ln max|z| [1/s]"}))
    return 0


def _onsets_text(onset) -> str:
    """``"53.9 (unstable above), 56.6 (stable above)"``, or ``"none in range"``."""
    if not onset or not onset.speeds:
        return "none in range"
    return ", ".join(f"{s:.10g} ({'unstable' if d > 0 else 'stable'} above)"
                     for s, d in zip(onset.speeds, onset.directions))


def _steps_text(counts) -> str:
    """``"64"`` or ``"64-4096"``: the Magnus step counts of a grid."""
    if counts.size == 0:
        return "no"
    lo, hi = int(counts.min()), int(counts.max())
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def _none_if_nan(v):
    return float(v) if np.isfinite(v) else None


def _run_floquet(args, spec, preset, loop, omegas) -> int:
    """A time-periodic plant: Floquet multipliers and exponents per speed, onsets at ``max |mu| = 1``."""
    from ..analysis import onset_speeds
    from ..floquet import floquet_exponents, floquet_multipliers, periods, step_counts

    counts = step_counts(loop, omegas)
    steps = None  # step_counts per speed
    mu = floquet_multipliers(loop, omegas, steps)
    T = periods(loop, omegas)
    mod = np.abs(mu)
    exponents = floquet_exponents(loop, omegas, steps)  # at 0 rad/s (no period): Re of the eigenvalues
    growth = exponents[:, 0]
    onset = onset_speeds(loop, omegas) if len(omegas) > 1 else None
    speeds = list(onset.speeds) if onset else []
    payload = {
        "model": spec.name,
        "preset": preset,
        "mode": args.mode,
        "analysis": "floquet",
        "magnus_steps_per_period": [int(n) if w > 0 else None for w, n in zip(omegas, counts)],
        "omega": [float(w) for w in omegas],
        "period": [_none_if_nan(t) for t in T],
        "max_multiplier": [_none_if_nan(m) for m in mod[:, 0]],
        "floquet_exponent": [float(g) for g in growth],
        "multipliers": [None if not np.all(np.isfinite(row)) else [[float(z.real), float(z.imag)] for z in row]
                        for row in mu],
        "exponents": [[float(e) if np.isfinite(e) else None for e in row] for row in exponents],
        "onset_speeds": speeds,
        "onset_directions": list(onset.directions) if onset else [],
    }
    lines = [f"{spec.name} ({preset}): Floquet multipliers mu of the time-periodic non-adaptive loop "
             f"({_steps_text(counts[omegas > 0])} Magnus steps per period T)"]
    for w, t, m, g in zip(omegas, T, mod[:, 0], growth):
        if w == 0:
            lines.append(f"  Omega = {w:10.4f} rad/s   (no period: constant coefficients)   max Re = {g: .6g} 1/s")
        else:
            lines.append(f"  Omega = {w:10.4f} rad/s   T = {t:.6g} s   max |mu| = {m:.9f}   ln max|mu| / T = {g: .6g} 1/s")
    lines.append("onset speeds (rad/s, max |mu| = 1): " + _onsets_text(onset))
    emit(args, payload, "\n".join(lines))
    if args.out:
        np.savez(args.out, omega=omegas, period=T, max_multiplier=mod[:, 0], floquet_exponent=growth,
                 multipliers=mu, onset_speeds=np.asarray(speeds))
    if args.plot:
        from ..plotting import plot_stability

        plot_stability(omegas, growth, speeds, f"{spec.name} ({preset}): Floquet exponent ln max|mu| / T, 1/s",
                       args.plot, ylabel="largest Floquet exponent [1/s]")
    return 0


def _run_map(args, spec, preset, loop, omegas, sampled=None) -> int:
    """``--vary NAME=START:STOP:M``: the growth rate over speed x NAME (the largest real part, or
    ``fs ln max|z|`` in sampled mode), onset speeds per value."""
    from ..analysis import onset_map, onset_sensitivity
    from ..params import set_params

    name, sep, rng = args.vary.partition("=")
    name = name.strip()
    if not sep or name not in spec.parameter_names() or name == "omega":
        raise ValueError(f"--vary expects NAME=START:STOP:M with a parameter of {spec.name}, got {args.vary!r}")
    values = parse_range(rng, f"--vary {name}")
    for v in (values.min(), values.max()):
        spec.make_plant(args.preset, {**parse_sets(args.set), name: v})  # validates
    m = onset_map(loop, name, values, omegas, settings=sampled)  # every row's onsets refined at once
    mr = m.max_real
    periodic = m.method == "floquet"  # mr: the largest Floquet exponent, 1/s
    onsets = [list(o) for o in m.onsets] if len(omegas) > 1 else [[] for _ in values]
    sens = {p: [[onset_sensitivity(set_params(loop, {name: v}), p, s) for s in o] for v, o in zip(values, onsets)]
            for p in args.sensitivity or []}
    payload = {"model": spec.name, "preset": preset, "mode": args.mode, "omega": omegas.tolist(),
               "vary": {"name": name, "values": values.tolist()},
               ("floquet_exponent" if periodic else "max_real") if sampled is None else "growth_rate": mr.tolist(),
               "onset_speeds": onsets, "onset_directions": [list(d) for d in m.directions] if len(omegas) > 1
               else [[] for _ in values], "onset_sensitivity": sens, "analysis": m.method}
    if sampled is not None:
        payload["fs"], payload["solver"] = float(sampled.fs), sampled.describe()
    approximated = not periodic and loop.plant.exact_eigenvalues() is not None
    if approximated:  # the map is the time-domain model's; the exact spectrum has no map here
        payload["spectrum"] = "time_domain"
    lines = [f"{spec.name} ({preset}): onset speeds over {name}"
             + ("" if sampled is None else f" ({sampled.describe()})")
             + (" (Floquet: max |mu| = 1)" if periodic else "")
             + (" (time-domain model; its exact spectrum: without --vary)" if approximated else "")]
    for k, (v, o) in enumerate(zip(values, onsets)):
        lines.append(f"  {name} = {v:12.6g}   onset (rad/s): " + (", ".join(f"{s:.10g}" for s in o) or "none in range")
                     + "".join(f"   d/d{p}: " + ", ".join(f"{x:.6g}" for x in sens[p][k]) for p in sens))
    emit(args, payload, "\n".join(lines))
    if args.out:
        np.savez(args.out, omega=omegas, **{name: values}, **{"floquet_exponent" if periodic else "max_real": mr})
    if args.plot:
        from ..plotting import plot_stability_map

        title = f"{spec.name} ({preset})" + (": Floquet exponent ln max|mu| / T, 1/s" if periodic else "")
        unit = next((p.unit for p in loop.plant.PARAMETERS if p.name == name), "")
        plot_stability_map(omegas, values, mr, onsets, name, title, args.plot, unit)
    return 0
