"""Touchdown on the retainer bearing and the onset of friction-driven backward whirl.

A Jeffcott rotor on its PD-levitated AMB (thesis values, no ADR) runs at Omega = 30 rad/s, above
its critical speed 23.5 rad/s, with an imbalance (u = 0.015 kg m, 1.5 mm eccentricity) that alone would whirl it at 3.5 mm,
beyond the 2 mm air gap. A retainer bearing of radial clearance 0.5 mm (rotorjax.Retainer:
contact stiffness 1e7 N/m, damping 200 N s/m, journal radius 5 mm) catches it. Over a grid of the
friction coefficient mu (one vmapped program of rotorjax.touchdown_report) the rotor either rides
the ring forward at the rotor speed (synchronous rub) or, from some mu on, rolls on it backwards
at about -Omega R / c_r (dry-friction backward whirl). The onset is checked at half the step.

Usage: python examples/touchdown.py [OUT_DIR]   (default out/touchdown; writes touchdown.png and
touchdown.json there)
"""

import json
import os
import sys
import time

import equinox as eqx
import jax.numpy as jnp
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import rotorjax as rj  # noqa: E402

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "touchdown")
os.makedirs(out, exist_ok=True)

OMEGA, U, C_R, R = 30.0, 1.5e-2, 0.5e-3, 5e-3  # rad/s, kg m, m, m
T, DT = 2.0, 1e-4  # s
plant = rj.JeffcottPlant(omega=OMEGA, u=U)
retainer = rj.Retainer(plant, retainer_clearance=C_R, contact_stiffness=1e7, contact_damping=200.0,
                       friction=0.0, journal_radius=R, slip_velocity=0.01)
loop = rj.ClosedLoop(retainer, rj.NoControl())
x0 = jnp.zeros(4)  # centred, at rest


def reports(mus, dt):
    loops = eqx.filter_vmap(lambda mu: rj.set_params(loop, {"friction": mu}, validate=False))(jnp.asarray(mus))
    return eqx.filter_jit(eqx.filter_vmap(lambda l: rj.touchdown_report(l, x0, T, rj.ETDRK4(dt=dt))))(loops)


mus = np.round(np.linspace(0.0, 0.5, 51), 4)
t0 = time.perf_counter()
rep = reports(mus, DT)
wall = time.perf_counter() - t0
whirl = np.asarray(rep.whirl_rate)
backward = np.asarray(rep.backward_whirl)
status = np.asarray(rj.metrics.STATUS_NAMES)[np.asarray(rep.metrics.status)]
assert np.all(status == "ok"), status
# onset: the smallest mu of the grid from which every larger one whirls backward
after = np.flatnonzero(~backward)
onset_index = 0 if after.size == 0 else after[-1] + 1
onset = float(mus[onset_index]) if onset_index < mus.size else None
# the grid again at half the step: the boundary between bouncing on the ring and rolling on it is
# sensitive, so its place is given at both steps
half = reports(mus, DT / 2)
after_half = np.flatnonzero(~np.asarray(half.backward_whirl))
onset_half = None if after_half.size and after_half[-1] == mus.size - 1 else \
    float(mus[0 if after_half.size == 0 else after_half[-1] + 1])
rolling = -OMEGA * R / (C_R + float(np.asarray(rep.peak_penetration)[-1]))

# orbits below and above the onset (the displacement series of two runs)
series = rj.sweep(loop, {"friction": [0.1, 0.5]}, x0, T, rj.ETDRK4(dt=DT), save_series=True)
d = np.asarray(series.displacements)

fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
ts = np.arange(d.shape[1]) * DT
for i, (mu, colour) in enumerate(((0.1, "C0"), (0.5, "C3"))):
    kind = "backward" if bool(backward[np.argmin(abs(mus - mu))]) else "forward"
    r = np.hypot(d[i, :, 0], d[i, :, 1])
    ax[0].plot(ts, r * 1e3, colour, lw=0.7, label=f"mu = {mu:g} ({kind} whirl)")
    tail = slice(int(0.9 * d.shape[1]), None)
    angle = np.unwrap(np.arctan2(d[i, tail, 1], d[i, tail, 0]))
    ax[1].plot(ts[tail], angle - angle[0], colour, lw=1.0, label=f"mu = {mu:g} ({kind} whirl)")
ax[0].axhline(C_R * 1e3, color="k", ls="--", lw=0.8, label="retainer clearance")
ax[0].axhline(2.0, color="k", ls=":", lw=0.8, label="air gap")
ax[0].set_xlabel("t, s")
ax[0].set_ylabel("radial displacement r, mm")
ax[0].set_title("touchdown: r(t)")
ax[0].legend(fontsize=8)
ax[1].set_xlabel("t, s")
ax[1].set_ylabel("whirl angle atan2(y, x), rad")
ax[1].set_title("whirl direction over the last 0.2 s")
ax[1].legend(fontsize=8)
ax = ax[1:]
ax[1].plot(mus, whirl, "o-", ms=3, label="mean whirl rate in contact (final 20 %)")
ax[1].axhline(OMEGA, color="C2", lw=0.8, ls="--", label="+Omega (synchronous rub)")
ax[1].axhline(rolling, color="C3", lw=0.8, ls="--", label="-Omega R / r (rolling)")
if onset is not None:
    ax[1].axvline(onset, color="k", lw=0.8, ls=":", label=f"backward from mu = {onset:g}")
ax[1].set_xlabel("friction coefficient mu")
ax[1].set_ylabel("whirl rate, rad/s")
ax[1].set_title("whirl rate in contact vs friction")
fig.suptitle(f"Jeffcott rotor (no ADR), Omega = {OMEGA:g} rad/s, u = {U:g} kg m, retainer c_r = {C_R * 1e3:g} mm, "
             f"R = {R * 1e3:g} mm, k = 1e7 N/m", fontsize=10)
ax[1].legend(fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(out, "touchdown.png"), dpi=120)

table = {
    "omega": OMEGA, "u_kg_m": U, "retainer_clearance": C_R, "journal_radius": R, "t_end": T, "dt": DT,
    "friction": mus.tolist(), "whirl_rate": whirl.tolist(), "backward_whirl": backward.tolist(),
    "contact_share": np.asarray(rep.contact_share).tolist(),
    "peak_penetration": np.asarray(rep.peak_penetration).tolist(), "peak_force": np.asarray(rep.peak_force).tolist(),
    "first_contact_time": float(np.asarray(rep.first_contact_time)[0]),
    "backward_whirl_onset_friction": onset, "rolling_whirl_rate": rolling,
    "final_contact_share": np.asarray(rep.final_contact_share).tolist(),
    "half_step": {"dt": DT / 2, "backward_whirl_onset_friction": onset_half,
                  "backward_whirl": np.asarray(half.backward_whirl).tolist(),
                  "whirl_rate": np.asarray(half.whirl_rate).tolist()},
    "grid_wall_s": wall,
}
with open(os.path.join(out, "touchdown.json"), "w") as f:
    json.dump(table, f, indent=1)
print(f"first contact at {table['first_contact_time']:.4f} s; backward whirl from mu = {onset} at dt = {DT:g} s, "
      f"from mu = {onset_half} at dt = {DT / 2:g} s (grid step 0.01); "
      f"whirl rate {whirl[0]:.2f} rad/s at mu = 0, {whirl[-1]:.1f} rad/s at mu = 0.5 (rolling: {rolling:.1f}); "
      f"{mus.size} runs in {wall:.1f} s")
print(f"wrote {os.path.join(out, 'touchdown.png')} and touchdown.json")
