"""Flexible-hub scenarios (Figures 6.8-6.20) under each preset, observer and guard: a markdown table.

Usage: ``python examples/flexhub_scenarios.py [--figures DIR] [--quick]``

Prints (stdout) the markdown tables that docs/flexhub_notes.md embeds:

1. every scenario under ``thesis`` and ``thesis_code`` (the presets' own
   observers), with the thesis' statement, our verdict and the metrics;
2. the ADR scenarios (6.10, 6.11, 6.14-6.17) under variants: the
   better-conditioned observer, the imbalance-aware observer, and a guard
   (sigma-modification / projection), one row per variant;
3. the onset speeds of both presets (Fig. 5.5).

Nothing in this script computes physics: it builds loops through the public
API and prints their metrics.
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import numpy as np

import rotorjax
from rotorjax import ClosedLoop, SolverSettings, scenarios, simulate
from rotorjax.controllers import Projection, SigmaModification
from rotorjax.models import get_model

SIM = jax.jit(simulate, static_argnums=(2, 3))
PRESETS = ("thesis", "thesis_code")
SPEC = get_model("flexhub")


def run(loop, t_end=5.0, stop=True):
    r = SIM(loop, SPEC.default_x0(loop.plant), float(t_end), SolverSettings(stop_at_clearance=stop))
    return r


FIGURES = ("fig6.9", "fig6.11", "fig6.12", "fig6.14", "fig6.15", "fig6.16", "fig6.19")
VARIANT_FIGURES = {
    ("fig6.11", "thesis_code", "conditioned"),
    ("fig6.16", "thesis_code", "imbalance_aware + projection(G_max=100)"),
    ("fig6.17", "thesis_code", "imbalance_aware, Gp from 0.2 s"),
}


def fmt_verdict(r):
    v = r.metrics.verdict
    if bool(r.stopped):
        v += f" (gap at {float(r.metrics.t_final):.3g} s)"
    return v


def row(name, s, preset, variant, r):
    m = r.metrics
    agrees = "yes" if m.verdict == s.thesis_verdict else "**no**"
    # the synchronous fit needs a second of run; shorter (stopped) runs have none
    sync = f"{float(m.sync_amplitude) * 1e3:.4f}" if float(m.t_final) >= 1.0 else "-"
    return (f"| {name} | {s.thesis_verdict} | {preset} | {variant} | {fmt_verdict(r)} | {agrees} | "
            f"{float(m.max_displacement) * 1e3:.3f} | {sync} | "
            f"{float(m.growth_rate):.3f} |")


def variant_loop(s, preset, observer=None, guard=None, t_on_G=None):
    """The scenario's loop with another observer, an ADR guard and/or a later Gp start."""
    plant = s.build(preset).plant
    t_on_G = s.t_on_G if t_on_G is None else t_on_G
    adr = SPEC.make_adr(preset, plant, s.dG, s.dH, t_on_G, s.t_on_H, observer=observer, guard=guard)
    return ClosedLoop(plant, adr)


def forced_amplitudes(plant):
    """Steady harmonic response of the PD loop to the imbalance (numpy solve at the forcing frequency), m."""
    A = np.asarray(plant.linearise()[0])
    w = float(plant.synchronous_frequency)
    f = np.asarray(plant.forcing(0.0))
    rhs = np.zeros(8, complex)
    rhs[4], rhs[5] = f[4] + 0j, -1j * f[4]  # (cos, sin) at phase 0, pi -> same amplitude
    xp = np.linalg.solve(1j * w * np.eye(8) - A, rhs)
    return np.abs(xp[:2]).max(), np.abs(xp[2:4]).max()


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--figures", help="directory for thesis-style PNGs (shaft X, rim X)")
    args = ap.parse_args(argv)
    out = sys.stdout
    header = ("| scenario | thesis says | preset | observer / guard | our verdict | agrees | max disp. [mm] | "
              "sync amp. [mm] | growth [1/s] |\n|---|---|---|---|---|---|---|---|---|")

    out.write("### Onset of instability (Fig. 5.5)\n\n| preset | onset speed [rad/s] |\n|---|---|\n")
    for preset in PRESETS:
        loop = ClosedLoop(SPEC.make_plant(preset))
        on = rotorjax.onset_speeds(loop, np.linspace(0.0, 200.0, 41))
        out.write(f"| {preset} | {', '.join(f'{w:.6f}' for w in on.speeds)} |\n")

    header2 = ("| scenario | thesis says | preset | observer / guard | our verdict | agrees | max disp. [mm] | "
               "sync amp. [mm] | growth [1/s] | peak without the gap stop [mm] |\n"
               "|---|---|---|---|---|---|---|---|---|---|")
    out.write("\n### Scenarios under each preset (preset's own observer)\n\n" + header2 + "\n")
    for name in scenarios.names("flexhub"):
        s = scenarios.get(name)
        for preset in PRESETS:
            r = run(s.build(preset), s.t_end)
            free = run(s.build(preset), s.t_end, stop=False)
            if bool(free.success):
                peak = f"{float(free.metrics.max_displacement) * 1e3:.3g}"
            else:
                peak = f"diverged (solver gave up at {float(free.metrics.t_final):.3g} s)"
            out.write(row(name, s, preset, SPEC.preset_observer[preset], r) + f" {peak} |\n")
            if args.figures and name in FIGURES:
                from rotorjax.plotting import plot_time_series

                os.makedirs(args.figures, exist_ok=True)
                plot_time_series(r, f"{name} ({preset}): {s.statement[:70]}",
                                 os.path.join(args.figures, f"{name}_{preset}.png"), float(s.build(preset).plant.clearance))

    variants = [
        ("conditioned", None, "conditioned", None),
        ("imbalance_aware", None, "imbalance_aware", None),
        ("conditioned + sigma(G=15)", SigmaModification(sigma_G=15.0), "conditioned", None),
        ("conditioned + projection(G_max=100)", Projection(G_max=100.0), "conditioned", None),
        ("imbalance_aware + projection(G_max=100)", Projection(G_max=100.0), "imbalance_aware", None),
        ("imbalance_aware, Gp from 0.2 s", None, "imbalance_aware", 0.2),
    ]
    out.write("\n### ADR scenarios: observer and guard variants\n\n" + header + "\n")
    for name in ("fig6.10", "fig6.11", "fig6.14", "fig6.15", "fig6.16", "fig6.17"):
        s = scenarios.get(name)
        for preset in PRESETS:
            for label, guard, obs, t_on_G in variants:
                r = run(variant_loop(s, preset, observer=obs, guard=guard, t_on_G=t_on_G), s.t_end)
                out.write(row(name, s, preset, label, r) + "\n")
                if args.figures and (name, preset, label) in VARIANT_FIGURES:
                    from rotorjax.plotting import plot_time_series

                    tag = label.split(" ")[0].rstrip(",") + ("_guard" if guard is not None else "") + ("_late" if t_on_G else "")
                    plot_time_series(r, f"{name} ({preset}, {label})",
                                     os.path.join(args.figures, f"{name}_{preset}_{tag}.png"), 2e-3)

    out.write("\n### Forced response of the non-adaptive loop to u = 0.005 (linear steady state)\n\n"
              "| preset | Omega [rad/s] | forcing freq. [rad/s] | shaft [mm] | rim [mm] | stable loop |\n"
              "|---|---|---|---|---|---|\n")
    for preset in PRESETS:
        for omega in (70.0, 80.0, 120.0):
            plant = SPEC.make_plant(preset, {"omega": omega, "u": 0.005})
            shaft, rim = forced_amplitudes(plant)
            stable = np.max(np.linalg.eigvals(np.asarray(plant.linearise()[0])).real) < 0
            out.write(f"| {preset} | {omega:g} | {float(plant.synchronous_frequency):.1f} | {shaft * 1e3:.3f} | "
                      f"{rim * 1e3:.3f} | {'yes' if stable else 'no'} |\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
