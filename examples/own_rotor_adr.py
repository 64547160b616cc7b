"""Your own rotor: FE model from TOML, two AMBs, two imbalances, ADR, stability and a sweep.

    python examples/own_rotor_adr.py [examples/two_disk_rotor.toml]

Prints the onset speed of the non-adaptive loop with internal damping, then the verdicts of
ADR runs (ETDRK4, 3 s) over a few speeds with and without the adaptive laws.
"""

import sys

import jax.numpy as jnp
import numpy as np

import rotorjax
from rotorjax import ADR, ETDRK4, ClosedLoop
from rotorjax.fem import load_rotor
from rotorjax.plants.flexshaft import FlexShaftPlant

path = sys.argv[1] if len(sys.argv) > 1 else "examples/two_disk_rotor.toml"
rotor = load_rotor(path)
plant = FlexShaftPlant.from_rotor(
    rotor,
    ("amb_left", "amb_right"),  # AMB nodes (names from the TOML)
    ("sensor_left", "sensor_right"),  # sensor nodes
    imbalances=(("disk_1", 1e-5, 0.0), ("disk_2", 5e-6, np.pi / 2)),  # (node, u kg m, phase rad)
    n_modes=6,
    omega=100.0,
    zeta=0.01,
)
loop = ClosedLoop(plant)
onset = rotorjax.onset_speeds(loop, np.linspace(1.0, 600.0, 61))
print(f"{path}: {plant.n_states} states; onset of instability (no ADR): {list(np.round(onset.speeds, 3))} rad/s")

adr = ADR(CG=jnp.asarray(plant.CG()), CH=jnp.asarray(plant.CH()), dG=500.0, dH=100.0, nd=3)
x0 = np.zeros(plant.n_states)
x0[0] = 1e-4
speeds = {"omega": np.linspace(50.0, 300.0, 6)}
for name, ctrl in (("no ADR", rotorjax.NoControl()), ("ADR dG=500 dH=100", adr)):
    res = rotorjax.sweep(ClosedLoop(plant, ctrl), speeds, x0=x0, t_end=3.0, settings=ETDRK4())
    for w, v, a in zip(speeds["omega"], res.metrics.verdict, np.asarray(res.metrics.final_amplitude)):
        print(f"  {name:<20} Omega = {w:6.1f} rad/s: {v:<9} final amplitude {a * 1e6:10.3f} um")
