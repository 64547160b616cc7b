"""Your own rotor as a model: register the two-disk TOML rotor and run every tool on it.

    python examples/own_model.py [examples/two_disk_rotor.toml]

Builds a model from an FE rotor in TOML (two AMBs, two sensors, two imbalances),
registers it with :func:`rotorjax.register_model` and then uses it exactly like the
built-in models: a scenario, :func:`rotorjax.simulate`, :func:`rotorjax.sweep` over
speeds, the onset speed of the non-adaptive loop, and :func:`rotorjax.tune` of the
ADR weights. To make the model visible to the ``rotorjax`` command line, publish the
same ``ModelSpec`` under a ``rotorjax.models`` entry point of your package (see
:mod:`rotorjax.models._registry`).
"""

import sys

import numpy as np

import rotorjax
from rotorjax import ETDRK4, Preset, Scenario
from rotorjax.fem import load_rotor
from rotorjax.models import fe_rotor_model


def build_model(path: str = "examples/two_disk_rotor.toml"):
    """The two-disk rotor as a ``ModelSpec`` named ``two_disk`` with one ADR scenario."""
    return fe_rotor_model(
        "two_disk",
        load_rotor(path),
        ("amb_left", "amb_right"),  # AMB nodes (names from the TOML)
        ("sensor_left", "sensor_right"),  # sensor nodes
        imbalances=(("disk_1", 1e-5, 0.0), ("disk_2", 5e-6, np.pi / 2)),  # (node, u kg m, phase rad)
        n_modes=6,
        presets={"default": Preset("default", "steel shaft, zeta = 0.01 internal damping", {"zeta": 0.01})},
        scenarios=(
            Scenario("two_disk_adr", "two_disk", "ADR with dG = 500, dH = 100 at 100 rad/s", "stable",
                     params={"omega": 100.0}, controller="adr", dG=500.0, dH=100.0),
        ),
    )


def main(path: str = "examples/two_disk_rotor.toml") -> dict:
    """Register the model, run the tools, return their headline numbers."""
    spec = build_model(path)
    if "two_disk" in rotorjax.model_names():
        rotorjax.unregister_model("two_disk")
    rotorjax.register_model(spec)
    loop = rotorjax.scenarios.get("two_disk_adr").build()
    x0 = loop.plant.state_from_displacements([1e-4, 1e-4, 0.0, 0.0])  # metres at the sensors
    out = {}

    run = rotorjax.simulate(loop, x0, t_end=2.0)
    out["simulate"] = run.metrics.verdict
    speeds = np.linspace(50.0, 300.0, 6)
    grid = rotorjax.sweep(loop, {"omega": speeds}, x0=x0, t_end=2.0, settings=ETDRK4())
    out["sweep"] = dict(zip(speeds.tolist(), np.asarray(grid.metrics.verdict).tolist()))
    bare = rotorjax.ClosedLoop(loop.plant)
    out["onset"] = list(np.round(rotorjax.onset_speeds(bare, np.linspace(1.0, 600.0, 61)).speeds, 3))
    tuned = rotorjax.tune(loop, ("dG", "dH"), x0=x0, t_end=1.0, steps=5)
    out["tune"] = {"initial": tuned.loss_initial, "tuned": tuned.loss_tuned, "values": tuned.tuned}
    return out


if __name__ == "__main__":
    result = main(sys.argv[1] if len(sys.argv) > 1 else "examples/two_disk_rotor.toml")
    print(f"simulate (diffrax, 2 s): {result['simulate']}")
    for w, v in result["sweep"].items():
        print(f"sweep (ETDRK4, 2 s) Omega = {w:6.1f} rad/s: {v}")
    print(f"onset of instability without ADR: {result['onset']} rad/s")
    t = result["tune"]
    print(f"tune dG, dH (5 steps, 1 s): J {t['initial']:.4g} -> {t['tuned']:.4g} at {t['values']}")
