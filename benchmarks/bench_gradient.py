"""Cost of one gradient of the tuning objective vs one forward run, and peak memory, per plant.

For each plant (Jeffcott 6.4 thesis_code, hub 6.16 thesis_code_conditioned, shaft 6.30
fe_listing) and horizon: median wall time of

- forward: the objective J of :mod:`rotorjax.tuning` (one ETDRK4 run, jitted),
- gradient: ``jax.value_and_grad`` of J w.r.t. the log of the tuned parameters
  (dG, dH; the hub also its four observer poles), plain reverse mode and with
  ``checkpoint=True`` (``jax.checkpoint`` per 0.05 s block),

their ratio (target < 4), and the peak temporary memory XLA allocates for each
compiled program (``compiled.memory_analysis().temp_size_in_bytes``), which is
where reverse mode keeps its residuals. Times exclude compilation.

Run: ``python benchmarks/bench_gradient.py [--t-end 5] [--repeat 3] [--only hub]``.
"""

from __future__ import annotations

import argparse
import os
import platform

import jax
import jax.numpy as jnp

from _timing import median_time
import rotorjax
from rotorjax import scenarios
from rotorjax.models import get_model
from rotorjax.tuning import Objective, _loss

CASES = (
    ("jeffcott", "fig6.4", "thesis_code", (("dG", 0, 1), ("dH", 1, 1)), [5000.0, 500.0]),
    ("flexhub", "fig6.16", "thesis_code_conditioned", (("dG", 0, 1), ("dH", 1, 1), ("observer_poles", 2, 4)),
     [1.5e8, 100.0, 100.0, 200.0, 300.0, 400.0]),
    ("flexshaft", "fig6.30", "fe_listing", (("dG", 0, 1), ("dH", 1, 1)), [50.0, 25.0]),
)


def _median_time(fn, repeat):
    return median_time(fn, repeat)


def _temp_mib(compiled):
    try:
        return compiled.memory_analysis().temp_size_in_bytes / 2**20
    except Exception:  # noqa: BLE001  (backend without memory analysis)
        return float("nan")


def bench(model, name, preset, layout, start, t_end, repeat):
    # the stored dG of the hub is in listing units (x 1e6); start holds stored values
    loop = scenarios.get(name).build(preset)
    x0 = get_model(model).default_x0(loop.plant)
    theta = jnp.log(jnp.asarray(start))
    settings = rotorjax.ETDRK4()
    out = {}
    for ckpt in (False, True):
        obj = Objective(checkpoint=ckpt)

        def f(th):
            return _loss(th, [loop], layout, x0, t_end, settings, obj)

        fwd = jax.jit(f).lower(theta).compile()
        vg = jax.jit(jax.value_and_grad(f)).lower(theta).compile()
        if not ckpt:
            out["forward_s"] = _median_time(lambda: fwd(theta), repeat)
            out["forward_mib"] = _temp_mib(fwd)
        key = "grad_ckpt" if ckpt else "grad"
        out[key + "_s"] = _median_time(lambda: vg(theta), repeat)
        out[key + "_mib"] = _temp_mib(vg)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-end", type=float, nargs="+", default=[2.0], help="horizons, s (multiples of 0.05)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--only", help="run only this model")
    args = p.parse_args(argv)
    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} CPU cores, "
          f"{jax.devices()[0].device_kind}, jax {jax.__version__}, float64; medians of {args.repeat}")
    print()
    print("| plant | horizon [s] | params | forward [s] | value_and_grad [s] | ratio | with checkpoint [s] | ratio | "
          "temp memory fwd / grad / grad+ckpt [MiB] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for model, name, preset, layout, start in CASES:
        if args.only and args.only != model:
            continue
        for t_end in args.t_end:
            r = bench(model, name, preset, layout, start, t_end, args.repeat)
            n = sum(k for _, _, k in layout)
            print(f"| {model} ({name}, {preset}) | {t_end:g} | {n} | {r['forward_s']:.3f} | {r['grad_s']:.3f} | "
                  f"{r['grad_s'] / r['forward_s']:.2f} | {r['grad_ckpt_s']:.3f} | "
                  f"{r['grad_ckpt_s'] / r['forward_s']:.2f} | {r['forward_mib']:.1f} / {r['grad_mib']:.1f} / "
                  f"{r['grad_ckpt_mib']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
