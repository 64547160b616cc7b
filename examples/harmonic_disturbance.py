"""ADR against a disturbance at twice the rotor speed: phi_d with the 2x pair rejects it.

Jeffcott rotor (thesis preset: Table 5.1, forcing at the rotor speed), Omega = 40 rad/s (below the
onset, 45 rad/s, so that only the disturbance rejection acts: dG = 0), imbalance u = 2e-4 kg m
(0.32 N at 40 rad/s) and a rotating force of 0.5 N at twice the rotor angle on the disk
(rotorjax.HarmonicForce, order 2: e.g. a breathing crack or an out-of-round journal). Each run
starts at rest at the centre and lasts 12 s (diffrax Tsit5):

- ADR with the thesis' phi_d (nd = 3: sin, cos of Omega t and 1), dH = 500;
- the same ADR with phi_d = (sin, cos of Omega t, sin, cos of 2 Omega t, 1): nd = 5,
  harmonics = (1, 2);
- for reference no ADR at all (the PD levitation alone).

Printed and written as JSON: the final amplitude (max |x|, |y| over the last second) and the
amplitudes of the 1x and 2x components over the last 2 s (least-squares fit of sin/cos at 1x, 2x
and a constant). Figure: x over the last 0.5 s for both ADR variants (left), the 1x and 2x
amplitudes (right).

Usage: python examples/harmonic_disturbance.py [OUT_DIR]   (default out/harmonic_disturbance)
"""

import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import rotorjax
from rotorjax import ADR, ClosedLoop, HarmonicForce, JeffcottPlant, get_model

OUT = sys.argv[1] if len(sys.argv) > 1 else "out/harmonic_disturbance"
os.makedirs(OUT, exist_ok=True)
OMEGA, U, F2, T_END = 40.0, 2e-4, 0.5, 12.0  # rad/s, kg m, N, s

spec = get_model("jeffcott")
plant = JeffcottPlant(omega=OMEGA, u=U)
thesis_adr = spec.make_adr("thesis", plant, dG=0.0, dH=500.0)
with_2x = ADR(CG=thesis_adr.CG, CH=thesis_adr.CH, dG=thesis_adr.dG, dH=thesis_adr.dH, nd=5, harmonics=(1.0, 2.0))
settings = rotorjax.SolverSettings(sample_rate=1000.0)


def components(ts, d, w):
    """Amplitudes (m) of the 1x and 2x components of the x signal over the last 2 s (least squares)."""
    late = ts > ts[-1] - 2.0
    t, x = ts[late], d[late, 0]
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t), np.ones_like(t)], axis=1)
    c = np.linalg.lstsq(basis, x, rcond=None)[0]
    return float(np.hypot(c[0], c[1])), float(np.hypot(c[2], c[3]))


results, series = {}, {}
for name, p, ctrl in [("phi_d 1x (nd=3)", HarmonicForce(plant, disturbance_force=F2), thesis_adr),
                      ("phi_d 1x+2x (nd=5)", HarmonicForce(plant, disturbance_force=F2), with_2x),
                      ("no ADR", HarmonicForce(plant, disturbance_force=F2), rotorjax.NoControl())]:
    res = rotorjax.simulate(ClosedLoop(p, ctrl), x0=np.zeros(4), t_end=T_END, settings=settings)
    ts, d = np.asarray(res.ts), np.asarray(res.displacements)
    ok = np.asarray(res.valid)
    ts, d = ts[ok], d[ok]
    a1, a2 = components(ts, d, OMEGA)
    results[name] = {"verdict": res.metrics.verdict, "final_amplitude_m": float(res.metrics.final_amplitude),
                     "amplitude_1x_m": a1, "amplitude_2x_m": a2}
    series[name] = (ts, d)
    print(f"{name:24s} verdict {res.metrics.verdict:8s} final amplitude {float(res.metrics.final_amplitude):.3e} m, "
          f"1x {a1:.3e} m, 2x {a2:.3e} m")

with open(os.path.join(OUT, "harmonic_disturbance.json"), "w") as f:
    json.dump({"omega_rad_s": OMEGA, "u_kg_m": U, "force_2x_N": F2, "t_end_s": T_END, "results": results}, f, indent=2)

fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
for name in results:
    ts, d = series[name]
    late = ts > T_END - 0.5
    ax.plot(ts[late], d[late, 0] * 1e6, label=name)
ax.set_xlabel("t (s)")
ax.set_ylabel("x (um)")
ax.set_title(f"Jeffcott, Omega = {OMEGA:g} rad/s, u = {U:g} kg m, {F2:g} N at 2x")
ax.legend()
names = list(results)
pos = np.arange(len(names))
bx.bar(pos - 0.2, [results[n]["amplitude_1x_m"] * 1e6 for n in names], 0.4, label="1x")
bx.bar(pos + 0.2, [results[n]["amplitude_2x_m"] * 1e6 for n in names], 0.4, label="2x")
bx.set_xticks(pos, names, fontsize=8)
bx.set_ylabel("amplitude over the last 2 s (um)")
bx.legend()
fig.tight_layout()
path = os.path.join(OUT, "harmonic_disturbance.png")
fig.savefig(path, dpi=120)
print(f"figure: {path}")
