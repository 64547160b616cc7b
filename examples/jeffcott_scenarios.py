"""Run the Jeffcott scenarios (Figures 6.1-6.7) under both presets; print a Markdown table
and write the figures to OUTDIR (default out/jeffcott_scenarios; give docs/figures to refresh
the docs' figures). Usage: python examples/jeffcott_scenarios.py [OUTDIR]"""

import sys
from pathlib import Path

import jax

import rotorjax
from rotorjax import scenarios
from rotorjax.plotting import plot_time_series

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/jeffcott_scenarios")
out.mkdir(parents=True, exist_ok=True)
sim = jax.jit(rotorjax.simulate, static_argnums=(2, 3))
settings = rotorjax.SolverSettings()
free = rotorjax.SolverSettings(stop_at_clearance=False)

print("| scenario | thesis says | preset | our verdict | agrees | max disp. [mm] | sync amp. [mm] | growth [1/s] | peak without the gap stop [mm] |")
print("|---|---|---|---|---|---|---|---|---|")
for name in scenarios.names("jeffcott"):
    s = scenarios.get(name)
    for preset in ("thesis", "thesis_code"):
        loop = s.build(preset)
        r = sim(loop, None, s.t_end, settings)
        m = r.metrics
        unbounded = sim(loop, None, s.t_end, free).metrics.max_displacement
        stop = f" (gap at {float(m.t_final):.3f} s)" if bool(r.stopped) else ""
        print(f"| {name} | {s.thesis_verdict} | {preset} | {m.verdict}{stop} | "
              f"{'yes' if m.verdict == s.thesis_verdict else '**no**'} | {float(m.max_displacement)*1e3:.3f} | "
              f"{float(m.sync_amplitude)*1e3:.4f} | {float(m.growth_rate):.3f} | {float(unbounded)*1e3:.3g} |")
        p = loop.plant
        title = (f"{name} ({preset}): Omega={float(p.omega):g} rad/s, u={float(p.u):g} kg m, "
                 f"ci={float(p.ci):g}, dG={s.dG:g}, dH={s.dH:g}, {s.controller}")
        plot_time_series(r, title, str(out / f"{name}_{preset}.png"), float(p.clearance))
