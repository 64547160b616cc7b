"""Speed run-up through the critical speed: peak amplitude against ramp rate, ADR off and on.

The Jeffcott rotor of the thesis (``thesis`` preset: m = 10 kg, ci = 60 N s/m, PD levitation,
critical speed omega_n = sqrt(-(Kx + Ki Kp) / m) = 23.47 rad/s, non-adaptive onset 45.0 rad/s)
with a static imbalance u = 1e-3 kg m (0.1 mm eccentricity, phase 0) is run up from 10 to 40 rad/s by a
linear ramp (rotorjax.RunUp, rotorjax.SpeedRamp, starting at t = 0 from rest at the centre)
whose duration goes from 0.05 to 20 s. The imbalance, with its angular-acceleration term, and the
ADR's phi_d follow the integrated rotor angle. Two sweeps over ramp_time (rotorjax.sweep, ETDRK4,
dt = 5e-4 s): without ADR and with ADR on from t = 0 (dG = 5000, dH = 500, the weights of fig6.4).

The quasi-static reference is the steady imbalance response's maximum over the speeds of the
ramp, max_Omega m u Omega^2 / |k - m Omega^2 + i ce Omega| (k = -(Kx + Ki Kp), ce = -Ki Kd; the
internal damping does not act on a synchronous whirl): the limit of a slow ramp without ADR.

Usage: python examples/runup.py [OUT_DIR]   (default out/runup; writes runup.png and runup.json)
"""

import json
import os
import sys
import time

import matplotlib
import numpy as np

matplotlib.use("Agg")
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import rotorjax  # noqa: E402
from rotorjax import ETDRK4, scenarios  # noqa: E402

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "runup")
os.makedirs(out, exist_ok=True)

U = 1e-3  # imbalance, kg m (0.1 mm eccentricity of the 10 kg disk; peak response ~0.43 mm, well inside the 2 mm air gap)
W0, W1 = 10.0, 40.0  # rad/s
ramp_times = np.geomspace(0.05, 20.0, 13)  # s
T_END = 21.0  # s: the longest ramp and one second at 40 rad/s (the metrics' final second)

fig64 = scenarios.get("fig6.4")
adr = fig64.build("thesis", {"u": U}, controller="adr", dG=5000.0, dH=500.0, t_on_G=0.0, t_on_H=0.0)
plant = rotorjax.RunUp(adr.plant, rotorjax.SpeedRamp(W0, W1, 0.0, 1.0))
loops = {
    "without ADR": rotorjax.set_params(rotorjax.ClosedLoop(plant, adr.controller), {"dG": 0.0, "dH": 0.0}),
    "ADR on (dG = 5000, dH = 500)": rotorjax.ClosedLoop(plant, adr.controller),
}
settings = ETDRK4(dt=5e-4)
x0 = jnp.zeros(4)

p = adr.plant
k, ce, m = float(-(p.Kx + p.Ki * p.Kp)), float(-p.Ki * p.Kd), float(p.m)
w = np.linspace(W0, W1, 30001)
quasi_static = float(np.max(m * U * w**2 / np.abs(k - m * w**2 + 1j * ce * w)))

results = {}
t0 = time.perf_counter()
for name, loop in loops.items():
    res = rotorjax.sweep(loop, {"ramp_time": jnp.asarray(ramp_times)}, x0, T_END, settings)
    results[name] = {
        "peak_m": np.asarray(res.metrics.max_displacement).tolist(),
        "final_amplitude_m": np.asarray(res.metrics.final_amplitude).tolist(),
        "status": [rotorjax.metrics.STATUS_NAMES[int(s)] for s in np.asarray(res.metrics.status)],
    }
elapsed = time.perf_counter() - t0
rates = (W1 - W0) / ramp_times  # rad/s^2

with open(os.path.join(out, "runup.json"), "w") as f:
    json.dump({"u_kg_m": U, "omega_start": W0, "omega_end": W1, "t_end_s": T_END, "dt_s": settings.dt,
               "omega_n": float(np.sqrt(k / m)), "quasi_static_peak_m": quasi_static,
               "ramp_time_s": ramp_times.tolist(), "rate_rad_s2": rates.tolist(), "results": results,
               "sweep_seconds": elapsed}, f, indent=1)

fig, ax = plt.subplots(figsize=(6.4, 4.2))
for name, r in results.items():
    ax.semilogx(rates, 1e3 * np.asarray(r["peak_m"]), "o-", label=name)
ax.axhline(1e3 * quasi_static, color="k", ls="--", lw=1, label="quasi-static peak, no ADR (closed form)")
ax.set_xlabel("ramp rate (40 - 10 rad/s) / ramp time, rad/s$^2$")
ax.set_ylabel("peak displacement max |x|, |y|, mm")
ax.set_title(f"Jeffcott run-up 10 -> 40 rad/s (omega_n = {np.sqrt(k / m):.2f} rad/s), u = {U:g} kg m", fontsize=10)
ax.grid(True, which="both", alpha=0.3)
ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(out, "runup.png"), dpi=130)
print(f"quasi-static peak {1e3 * quasi_static:.4f} mm; sweeps {elapsed:.1f} s")
for i, (T, a) in enumerate(zip(ramp_times, rates)):
    print(f"ramp {T:7.3f} s ({a:7.2f} rad/s^2): " + ", ".join(
        f"{name}: {1e3 * r['peak_m'][i]:.4f} mm ({r['status'][i]})" for name, r in results.items()))
print("written:", os.path.join(out, "runup.png"))
