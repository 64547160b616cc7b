"""Onset of instability of the Jeffcott rotor with hysteretic against viscous internal damping.

Thesis values (Section 5.1, PD levitation, no ADR): external damping ce = -Ki Kd = 55.1 N s/m,
critical speed omega_n = 23.47 rad/s. The two internal damping laws are compared at the same
equivalent damping at the critical speed, c_eq (N s/m):

- viscous: ci = c_eq (Eq. 5.3/5.4); onset omega_n (1 + ce / ci), closed form and
  rotorjax.onset_speeds;
- hysteretic, complex-stiffness model: loss factor eta = c_eq omega_n / kr (ci = 0); unstable from
  where the forward whirl falls behind the rotation when c_eq > ce, never otherwise
  (JeffcottPlant.onset_speed_closed_form);
- hysteretic, time domain: the same loss eta kr as a relaxed spring and 6 Maxwell arms fitted over
  [0.1, 10] omega_n of relative frequency, no storage at omega_n (internal_damping="hysteretic"),
  onsets from its eigenvalues (rotorjax.onset_map over eta).

Figure: onset speed against c_eq (left), growth rate against speed at c_eq = 60 N s/m (middle),
the element's loss and storage against relative frequency (right). Numbers are printed and
written as JSON beside the figure.

Usage: python examples/hysteretic_damping.py [OUT_DIR]   (default out/hysteretic_damping)
"""

import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotorjax import ClosedLoop, JeffcottPlant
from rotorjax.analysis import growth_rate, onset_map
from rotorjax.plants._maxwell import fit_error

OUT = sys.argv[1] if len(sys.argv) > 1 else "out/hysteretic_damping"
os.makedirs(OUT, exist_ok=True)

base = JeffcottPlant()
WN, CE, KR = float(base.natural_frequency), float(base.external_damping), float(base.kr)
OMEGAS = np.linspace(1.0, 12.0 * WN, 564)
C_EQ = np.linspace(10.0, 85.0, 16)  # N s/m; eta = c_eq omega_n / kr up to 0.36 (static stiffness: < 0.371)
ETA = C_EQ * WN / KR


def first_onset(onsets):
    up = [s for s, d in zip(*onsets) if d > 0]
    return up[0] if up else float("nan")


visc = onset_map(ClosedLoop(JeffcottPlant()), "ci", C_EQ, OMEGAS)
hyst_loop = ClosedLoop(JeffcottPlant(internal_damping="hysteretic", eta=0.1, ci=0.0))
hyst = onset_map(hyst_loop, "eta", ETA, OMEGAS)
rows = []
for j, (c, eta) in enumerate(zip(C_EQ, ETA)):
    v = first_onset((visc.onsets[j], visc.directions[j]))
    h = first_onset((hyst.onsets[j], hyst.directions[j]))
    cs = float(JeffcottPlant(internal_damping="hysteretic", eta=eta, ci=0.0).onset_speed_closed_form())
    rows.append({"c_eq": float(c), "eta": float(eta), "viscous_onset": v,
                 "viscous_closed_form": WN * (1 + CE / c), "complex_stiffness_onset": cs,
                 "maxwell_onset": h, "maxwell_onsets_all": list(hyst.onsets[j]),
                 "loss_fit_error": fit_error(6, (0.1, 10.0))[1]})
for r in rows[::3]:
    print(f"c_eq = {r['c_eq']:6.1f} N s/m (eta = {r['eta']:.3f}): viscous onset {r['viscous_onset']:8.3f} rad/s "
          f"(closed form {r['viscous_closed_form']:.3f}); hysteretic complex stiffness {r['complex_stiffness_onset']:.3f}, "
          f"Maxwell fit {r['maxwell_onset']:.3f} (onsets {', '.join(f'{s:.2f}' for s in r['maxwell_onsets_all'])}); "
          f"loss fit error {100 * r['loss_fit_error']:.2f} %")

fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4.4))
c = np.array([r["c_eq"] for r in rows])
ax1.plot(c, [r["viscous_closed_form"] for r in rows], "b-", lw=1, label="viscous, omega_n (1 + ce/ci)")
ax1.plot(c, [r["viscous_onset"] for r in rows], "bo", ms=4, label="viscous, eigenvalues")
cs = np.array([r["complex_stiffness_onset"] for r in rows])
ax1.plot(c[np.isfinite(cs)], cs[np.isfinite(cs)], "r-", lw=1.5, label="hysteretic, complex stiffness")
ax1.plot(c, [r["maxwell_onset"] for r in rows], "rs", ms=4, label="hysteretic, 6 Maxwell arms")
ax1.axvline(CE, color="k", ls=":", lw=1, label=f"c_eq = ce = {CE:.1f} N s/m")
ax1.axhline(WN, color="g", ls="--", lw=1, label=f"critical speed {WN:.2f} rad/s")
ax1.set_xlabel("equivalent internal damping at omega_n, c_eq, N s/m")
ax1.set_ylabel("onset speed, rad/s")
ax1.set_ylim(0, OMEGAS[-1])
ax1.set_title("onset of whirl instability (no ADR)", fontsize=10)
ax1.legend(fontsize=7)
ax1.grid(alpha=0.3)

c60, eta60 = 60.0, 60.0 * WN / KR
ax2.plot(OMEGAS, growth_rate(ClosedLoop(JeffcottPlant(ci=c60)), OMEGAS), "b-", label="viscous ci = 60")
cs_growth = [JeffcottPlant(internal_damping="hysteretic", eta=eta60, ci=0.0, omega=w).complex_stiffness_eigenvalues()
             .real.max() for w in OMEGAS]
ax2.plot(OMEGAS, cs_growth, "r-", label=f"complex stiffness eta = {eta60:.3f}")
ax2.plot(OMEGAS, growth_rate(ClosedLoop(JeffcottPlant(internal_damping="hysteretic", eta=eta60, ci=0.0)), OMEGAS),
         "r--", label="6 Maxwell arms, same eta")
ax2.axhline(0.0, color="k", lw=0.6)
ax2.set_xlabel("Omega, rad/s")
ax2.set_ylabel("max Re(eigenvalue), 1/s")
ax2.set_title("growth rate at c_eq = 60 N s/m", fontsize=10)
ax2.legend(fontsize=7)
ax2.grid(alpha=0.3)

w = np.geomspace(0.01, 100.0, 800)  # relative frequency / omega_n
for eta in (0.05, 0.25):
    p = JeffcottPlant(internal_damping="hysteretic", eta=eta)
    k, tau = (np.asarray(a) for a in p.maxwell_arms())
    s = 1j * w[:, None] * WN
    K = float(p.relaxed_stiffness) + np.sum(k * tau * s / (1 + tau * s), axis=1)  # added to the rotor
    ax3.semilogx(w, K.imag / (eta * KR), lw=1.2, label=f"loss Im K_add / (eta kr), eta = {eta}")
    ax3.semilogx(w, K.real / (eta * KR), ls="--", lw=1, label=f"storage Re K_add / (eta kr), eta = {eta}")
ax3.axvspan(0.1, 10.0, color="0.9", label="fitted band")
ax3.axhline(1.0, color="k", lw=0.6)
ax3.set_xlabel("relative (rotating-frame) frequency / omega_n")
ax3.set_title("the causal element (relaxed spring + 6 Maxwell arms)", fontsize=10)
ax3.legend(fontsize=7)
ax3.grid(alpha=0.3)
fig.tight_layout()
png = os.path.join(OUT, "hysteretic_damping.png")
fig.savefig(png, dpi=110)
with open(os.path.join(OUT, "hysteretic_damping.json"), "w") as f:
    json.dump({"omega_n": WN, "ce": CE, "kr": KR, "rows": rows}, f, indent=1)
print(f"wrote {png} and hysteretic_damping.json")
