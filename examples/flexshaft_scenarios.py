"""Run the flexible-shaft scenarios (Figures 6.21-6.33) under every preset and print a Markdown table.

Usage: python examples/flexshaft_scenarios.py [--presets fe,listing] [--figures OUTDIR] [--explore]

Columns: our verdict (and when the run reached the 1.25 mm air gap), max displacement and
synchronous amplitude at the sensors, envelope growth over the last second, the largest real
part of the non-adaptive linear loop (1/s), and for the claims on the synchronous response the
same run without ADR (``reference_loop``). Takes a few minutes on 2 CPU cores (about 3 s per run:
the amplifier pole makes Tsit5 take 25k-60k steps per 5 s).
"""

import argparse
from pathlib import Path

import jax
import numpy as np

import rotorjax
from rotorjax import scenarios
from rotorjax.models import get_model

ap = argparse.ArgumentParser()
ap.add_argument("--presets", default="fe,thesis_table,listing,fe_listing")
ap.add_argument("--figures", default=None, help="write one PNG per scenario and preset to this folder")
ap.add_argument("--explore", action="store_true", help="also print the imbalance-sense and dG tables")
ap.add_argument("--no-scenarios", action="store_true", help="skip the scenario table")
args = ap.parse_args()
presets = args.presets.split(",")
spec = get_model("flexshaft")
sim = jax.jit(rotorjax.simulate, static_argnums=(2, 3))
settings = rotorjax.SolverSettings()

if not args.no_scenarios:
    print("| scenario | thesis says | preset | our verdict | agrees | max disp. [mm] | final amp. [um] | "
          "sync amp. [mm] | growth [1/s] | max Re, no ADR [1/s] | sync amp. without ADR [mm] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
for name in () if args.no_scenarios else scenarios.names("flexshaft"):
    s = scenarios.get(name)
    for preset in presets:
        loop = s.build(preset)
        x0 = spec.default_x0(loop.plant)
        r = sim(loop, x0, s.t_end, settings)
        m = r.metrics
        ref = s.reference_loop(preset)
        max_re = float(np.max(np.linalg.eigvals(np.asarray(ref.linear_matrix())).real))
        ref_sync = ""
        if s.claim is not None and s.controller != "none":
            ref_sync = f"{float(sim(ref, x0, s.t_end, settings).metrics.sync_amplitude) * 1e3:.4f}"
        stop = f" (gap at {float(m.t_final):.3f} s)" if bool(r.stopped) else ""
        agrees = "yes" if m.verdict == s.thesis_verdict else "**no**"
        print(f"| {name} | {s.thesis_verdict} | {preset} | {m.verdict}{stop} | {agrees} | "
              f"{float(m.max_displacement) * 1e3:.3f} | {float(m.final_amplitude) * 1e6:.3g} | "
              f"{float(m.sync_amplitude) * 1e3:.4f} | "
              f"{float(m.growth_rate):.3f} | {max_re:.3f} | {ref_sync} |", flush=True)
        if args.figures:
            from rotorjax.plotting import plot_time_series

            out = Path(args.figures)
            out.mkdir(parents=True, exist_ok=True)
            p = loop.plant
            title = (f"{name} ({preset}): Omega={float(p.omega):g} rad/s, zeta={float(p.zeta):g}, "
                     f"u={float(p.u):g}, dG={s.dG:g}, dH={s.dH:g}, {s.controller}")
            plot_time_series(r, title, str(out / f"{name}_{preset}.png"), float(p.clearance))

if args.explore:
    import math


    def forced_amplitude(loop):
        """Closed-form steady imbalance response at the sensors of the non-adaptive loop, m."""
        p = loop.plant
        A = np.asarray(loop.linear_matrix())
        w = float(p.synchronous_frequency)
        F = np.asarray(p.forcing(0.0)) - 1j * np.asarray(p.forcing(math.pi / (2 * w)))
        X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
        return float(np.max(np.abs(np.asarray(p.sensor_matrix()) @ X)))

    print("\nForced imbalance amplitude at the sensors, u = 0.001 kg m at node 44, Omega = 150 rad/s, "
          "zeta = 0 (closed form) [mm]:\n")
    print("| preset | imbalance_sense = +1 (Eq. 5.68/5.69) | -1 (turning with the modelled spin) |")
    print("|---|---|---|")
    for preset in presets:
        amps = []
        for sense in (1.0, -1.0):
            loop = rotorjax.ClosedLoop(spec.make_plant(preset, {"u": 0.001, "imbalance_sense": sense}))
            amps.append(forced_amplitude(loop) * 1e3)
        print(f"| {preset} | {amps[0]:.4f} | {amps[1]:.4f} |")

    print("\nfig6.24 (zeta = 0.01, u = 0, Gp from t = 1 s) with larger dG, 5 s runs:\n")
    print("| preset | dG | verdict | growth [1/s] | max abs Gp |")
    print("|---|---|---|---|---|")
    s = scenarios.get("fig6.24")
    for preset in presets:
        for dG in (50.0, 2e3, 5e3, 5e5, 5e7):
            loop = s.build(preset, dG=dG)
            r = sim(loop, spec.default_x0(loop.plant), s.t_end, settings)
            gp = float(np.max(np.abs(np.asarray(r.controller_states.Gp[-1]))))
            print(f"| {preset} | {dG:g} | {r.metrics.verdict} | {float(r.metrics.growth_rate):.3f} | {gp:.3g} |",
                  flush=True)

    print("\nLinear loop with a frozen Gp = -g I on CG (max real part, 1/s; zeta = 0.01, Omega = 150 rad/s):\n")
    gs = (0.0, 0.1, 1.0, 10.0, 100.0, 1000.0)
    print("| preset | " + " | ".join(f"g = {g:g}" for g in gs) + " |")
    print("|---|" + "---|" * len(gs))
    for preset in presets:
        p = spec.make_plant(preset, {"zeta": 0.01})
        A, B = (np.asarray(M) for M in p.linearise())
        CG = np.asarray(p.CG(spec.cg_reading(preset)))
        row = [float(np.max(np.linalg.eigvals(A - g * B @ CG).real)) for g in gs]
        print(f"| {preset} | " + " | ".join(f"{v:.3f}" for v in row) + " |")
