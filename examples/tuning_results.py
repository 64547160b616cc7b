"""Tuned ADR gains (and hub observer poles) against the thesis' gains on the thesis' own scenarios.

For each case: tune with :func:`rotorjax.tuning.tune` (reverse mode through ETDRK4,
objective of :mod:`rotorjax.tuning` with its default weights) over the case's
operating points, starting from the thesis' gains; then check the thesis' and
the tuned settings with a plain forward diffrax simulation
(:func:`rotorjax.simulate`, Tsit5, rtol 1e-8) over the scenario's 5 s, and
print one markdown table: the objective J recomputed from the diffrax samples
over the tuning horizon and over the full 5 s, settling time
(:mod:`rotorjax.metrics`), the peak control current and the verdict.

Cases and presets (why):

- Jeffcott fig6.4 under ``thesis_code`` (the listings' 2 pi Omega forcing; under
  ``thesis`` the 5 mm eccentricity at Omega reaches the gap at 17 ms), with the
  default 1 A bound on the ADR current and without a bound (the thesis' Hp
  needs ~9 A to cancel the listings' imbalance).
- hub fig6.16 and fig6.17 under ``thesis_code`` (the plant flexhub10.m runs;
  under ``thesis`` the linear forced response alone exceeds the 2 mm gap before
  ADR can act) with the ``imbalance_aware`` observer (docs/flexhub_notes.md),
  starting from the thesis' dG = 1500, dH = 100 and that observer's poles
  -100..-450; dG, dH and all eight observer poles are tuned, no guard. The
  preset's printed observer (cond [C; T] ~ 2e9, z(0) = 0) reaches the gap within
  0.1 ms whatever the gains; the ``conditioned`` observer (thesis_code_conditioned)
  reads the imbalance as hub force: tuning its four poles and the gains lowers
  J 200x over 1.5-3 s but every optimum still reaches the gap later (1.9 s at
  80 rad/s), measured with this script's machinery.
  6.17 is tuned by a horizon continuation (0.5 s, 1.5 s, then the full 5 s):
  tuned on 3 s from the thesis' gains it stays in the early-gap basin.
- shaft fig6.30 under ``fe_listing`` (our FE modes with the listing's readings;
  under ``fe`` the imbalance at Omega reaches the 1.25 mm gap at 19 ms), once
  with the default objective and once with the growth term (growth_weight 10),
  started from the lowest loss of a vmapped 23-point dG scan
  (:func:`rotorjax.tuning.grid_start`): from the thesis' dG = 50 the growth rate
  rises with dG up to ~500, so a local method started there walks away from
  the stable region.

Every tune() ends with its discretisation check (the tuned loss at dt/2;
refinement where they differ by > 5 %), and every row is checked by diffrax.

Run: ``python examples/tuning_results.py [--steps N]`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

import rotorjax
from rotorjax import scenarios
from rotorjax.models import get_model
from rotorjax.metrics import steady_state_settling
from rotorjax.tuning import Objective, control_current, grid_start, set_tunable, terms_from_series, tune

SIM = jax.jit(rotorjax.simulate, static_argnums=(2, 3))

CASES = (
    # label, model, preset, observer (hub), scenarios tuned together, parameters, tuning horizon (s),
    # learning rate, objective options
    ("Jeffcott 6.4", "jeffcott", "thesis_code", None, ("fig6.4",), ("dG", "dH"), 2.0, 0.2, {}),
    ("Jeffcott 6.4, no current bound", "jeffcott", "thesis_code", None, ("fig6.4",), ("dG", "dH"), 2.0, 0.2,
     {"current_max": math.inf}),
    ("hub 6.16", "flexhub", "thesis_code", "imbalance_aware", ("fig6.16",), ("dG", "dH", "observer_poles"), 3.0,
     0.3, {}),
    # 6.17: a horizon continuation (15 steps on each of 0.5, 1.5 and 5 s): tuned on 3 s from the thesis'
    # gains the run stays in the early-gap basin (measured: J 12.6 -> 3.9, still reaching the gap)
    ("hub 6.17", "flexhub", "thesis_code", "imbalance_aware", ("fig6.17",), ("dG", "dH", "observer_poles"),
     ((0.5, 15), (1.5, 15), (5.0, 15)), 0.3, {}),
    ("shaft 6.30", "flexshaft", "fe_listing", None, ("fig6.30",), ("dG", "dH"), 5.0, 0.3, {}),
    # 6.30 with stability asked for: the growth term on, started from the lowest loss of a vmapped dG scan
    # (from the thesis' dG = 50 the growth rises with dG up to ~500)
    ("shaft 6.30, growth term", "flexshaft", "fe_listing", None, ("fig6.30",), ("dG", "dH"), 5.0, 0.1,
     {"growth_weight": 10.0}),
)

SCAN = {"shaft 6.30, growth term": np.geomspace(50.0, 1e5, 23)}
"""Cases whose start is the lowest loss of one vmapped scan over dG (tuning.grid_start; the CLI's
``--scan dG=50:1e5:23``); the rest start from the thesis' gains."""


def build(name, preset, observer):
    """The scenario's loop; for the hub with ``observer`` (a name in ``rotorjax.models.flexhub.OBSERVERS``)."""
    return scenarios.get(name).build(preset, observer=observer)


def check(loop, x0, t_end, t_tune, objective):
    """Plain forward diffrax run: metrics, J over [0, t_tune] and over [0, t_end], peak current."""
    r = SIM(loop, x0, float(t_end), rotorjax.SolverSettings())
    valid = np.asarray(r.valid)
    ts = np.asarray(r.ts)
    plant = loop.plant

    def cur(t, x, c):
        return control_current(plant, loop.controller.output(t, c, x, plant))

    cs = np.array(jax.vmap(cur)(r.ts, r.states, r.controller_states))
    disp = np.array(r.displacements)
    # hold the stop sample after a stop at the clearance (as the ETDRK4 objective does)
    last = int(np.max(np.nonzero(valid)[0]))
    disp[last + 1:] = disp[last]
    cs[last + 1:] = cs[last]
    k_tune = int(round(t_tune * 2000.0)) + 1
    t_stop = float(ts[last]) if bool(r.stopped) else None  # the last sample before the event (within 0.5 ms)
    j_tune = float(terms_from_series(jnp.asarray(disp[:k_tune]), jnp.asarray(cs[:k_tune]), plant, objective,
                                     5e-4, t_stop)["total"])
    full = terms_from_series(jnp.asarray(disp), jnp.asarray(cs), plant, objective, 5e-4, t_stop)
    j_full, j_disp = float(full["total"]), float(full["displacement"])
    m = r.metrics
    st = steady_state_settling(r.ts, r.displacements, r.valid, plant.synchronous_frequency, plant.clearance)
    verdict = m.verdict + (f" (gap at {float(ts[last]):.3g} s)" if bool(r.stopped) else "")
    return {"J_tune": j_tune, "J_full": j_full, "J_disp": j_disp, "settling": float(st.time),
            "settled": bool(st.settled), "growth": float(m.growth_rate),
            "max": float(m.max_displacement) * 1e3, "sync": float(m.sync_amplitude) * 1e3,
            "i_peak": float(np.max(np.abs(cs[: last + 1]))), "verdict": verdict}


def fmt_values(spec, values):
    out = []
    for n, v in values.items():
        if n == "observer_poles":
            out.append("poles " + "/".join(f"{p:.3g}" for p in v))
        else:
            out.append(f"{n}={v / spec.adr_scale(n):.4g}")
    return ", ".join(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20, help="Adam steps per case")
    p.add_argument("--only", help="run only cases whose label contains this text")
    args = p.parse_args(argv)
    rows = []
    for label, model, preset, observer, names, params, t_tune, lr, opts in CASES:
        if args.only and args.only not in label:
            continue
        spec = get_model(model)
        objective = Objective(**opts)
        loops = [build(n, preset, observer) for n in names]
        x0 = spec.default_x0(loops[0].plant)
        t0 = time.perf_counter()
        begin = None
        if label in SCAN:
            dG0 = grid_start(loops, "dG", SCAN[label], x0, t_tune, objective=objective).best
            print(f"# {label}: start dG = {dG0:.4g}, the lowest loss of a scan of {len(SCAN[label])} values", flush=True)
            begin = {"dG": dG0}  # the optimiser starts there; initial/loss_initial stay the thesis' gains
        # a tuple of (horizon, steps): a continuation (tune's list of horizons, the same steps on each)
        horizons, n_steps = ((tuple(h for h, _ in t_tune), t_tune[0][1]) if isinstance(t_tune, tuple)
                             else (t_tune, args.steps))
        res = tune(loops, params, x0=x0, t_end=horizons, steps=n_steps, learning_rate=lr, start=begin, **opts)
        t_tune = horizons[-1] if isinstance(horizons, tuple) else horizons
        wall = time.perf_counter() - t0
        for name, loop in zip(names, loops):
            t_end = scenarios.get(name).t_end
            before = check(loop, x0, t_end, t_tune, objective)
            after = check(set_tunable(loop, res.tuned), x0, t_end, t_tune, objective)
            shown = preset + (f", observer {observer}" if observer else "")
            rows.append((label, name, shown, fmt_values(spec, res.initial), fmt_values(spec, res.tuned),
                         res.loss_initial, res.loss_tuned, before, after, wall, t_tune))
        how = ", then ".join(f"{n_steps} Adam steps on {h:g} s" for h in np.atleast_1d(horizons))
        how += f"; final ETDRK4 step {res.dt * 1e3:g} ms, tuned loss at half of it {res.loss_check:.4g}"
        print(f"# {label}: tuned in {wall:.0f} s ({how}); "
              f"tuned values (stored units): {res.tuned}", flush=True)
    print()
    print("| case | scenario (preset) | thesis gains | tuned | J, ETDRK4, tuning horizon | J, diffrax, tuning horizon | "
          "J, diffrax, 5 s | displacement term of J, diffrax, 5 s | settling to the synchronous orbit [s] | "
          "growth [1/s] | max disp. [mm] | sync amp. [mm] | peak ADR current [A] | verdict (diffrax, 5 s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (label, name, preset, ini, tun, l0, l1, b, a, wall, t_tune) in rows:
        settle = lambda m: f"{m['settling']:.3g}" + ("" if m["settled"] else " (not settled)")  # noqa: E731
        print(f"| {label} | {name} ({preset}) | {ini} | {tun} | {l0:.4g} -> {l1:.4g} ({t_tune:g} s) | "
              f"{b['J_tune']:.4g} -> {a['J_tune']:.4g} | {b['J_full']:.4g} -> {a['J_full']:.4g} | "
              f"{b['J_disp']:.4g} -> {a['J_disp']:.4g} | "
              f"{settle(b)} -> {settle(a)} | {b['growth']:.2g} -> {a['growth']:.2g} | {b['max']:.3g} -> {a['max']:.3g} | {b['sync']:.3g} -> {a['sync']:.3g} | "
              f"{b['i_peak']:.3g} -> {a['i_peak']:.3g} | {b['verdict']} -> {a['verdict']} |")
    print()
    print("Objective J: rotorjax.tuning (defaults: effort_weight 1e-3, current_max = bias current 1 A (Jeffcott, "
          "hub) / 0.225 A (shaft), current_penalty 1, touchdown_weight 100; the 'no current bound' row: current_max "
          "= inf; the 'growth term' row: growth_weight 10); J over 5 s is the same functional over the scenario's "
          "whole run. Settling: metrics.steady_state_settling (last time the deviation from the run's own final "
          "synchronous orbit exceeds 5 % of its largest value; 'not settled': unstable, or still outside the band "
          "in the last 0.5 s). Growth: metrics' envelope growth over the last second (unstable above 0.1 1/s).")


if __name__ == "__main__":
    main()
