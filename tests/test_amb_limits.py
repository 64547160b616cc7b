"""The flexible shaft's nonlinear AMBs and amplifier limits (``bearing="nonlinear"``) against
independent references: central differences of Eq. 5.72-5.75 typed in numpy, the linear model's
trajectory as the small-motion limit, and the limits as bounds on every sample of a run."""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from rotorjax import ETDRK4, scenarios
from rotorjax.amb import coil_current_report

MU0 = 4e-7 * math.pi


@functools.lru_cache(maxsize=1)
def _base_loop():
    return scenarios.get("fig6.24").build("fe")


def _shaft(**changes):
    loop = _base_loop()
    plant = dataclasses.replace(loop.plant, **changes)
    return rotorjax.ClosedLoop(plant), rotorjax.get_model("flexshaft").default_x0(plant)


def test_linearisation_at_the_bias_point():
    """Eq. 5.72 in numpy, F(x, delta) = mu0 Ag N^2 ((IB + delta)^2/(d - x)^2 - (IB - delta)^2/(d + x)^2):
    its central differences at the centre are Kx and 2 IB Ki (the linear model's force per metre
    and per ampere of control current), and the nonlinear plant's Jacobian at rest is the linear
    plant's A, B."""
    loop, _ = _shaft(bearing="nonlinear")
    p = loop.plant
    Ag, N, d, IB = (float(getattr(p, k)) for k in ("Ag", "N", "d", "IB"))

    def F(x, delta):
        return MU0 * Ag * N**2 * ((IB + delta) ** 2 / (d - x) ** 2 - (IB - delta) ** 2 / (d + x) ** 2)

    hx, hi = 1e-7, 1e-6
    np.testing.assert_allclose((F(hx, 0) - F(-hx, 0)) / (2 * hx), float(p.Kx), rtol=1e-7)
    np.testing.assert_allclose((F(0, hi) - F(0, -hi)) / (2 * hi), 2 * IB * float(p.Ki), rtol=1e-7)
    lin, _ = _shaft()
    A, B = (np.asarray(m) for m in lin.plant.linearise())
    An, Bn = (np.asarray(m) for m in p.linearise())
    np.testing.assert_allclose(An, A, rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(Bn, B, rtol=0, atol=1e-12 * np.abs(B).max())
    assert lin.plant.is_linear and not p.is_linear


def test_small_motions_approach_the_linear_model():
    """From the default start scaled by s, the nonlinear bearings' sensor displacements differ from
    the linear model's by a share of the motion that falls as s^2: the differential pair's force is
    odd in (x, delta), so its first neglected term is cubic (ratios near 100 per decade of s)."""
    lin, x0 = _shaft()
    non, _ = _shaft(bearing="nonlinear")
    run = jax.jit(lambda l, x: ETDRK4(allow_short=True).run(l, x, 0.05, True).displacements)
    errs = []
    for s in (1e-1, 1e-2, 1e-3):
        a, b = np.asarray(run(lin, s * x0)), np.asarray(run(non, s * x0))
        errs.append(np.max(np.abs(b - a)) / np.max(np.abs(a)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert errs[0] > 1e-6  # the nonlinearity shows at the largest start
    assert all(80.0 < r < 120.0 for r in ratios), (errs, ratios)


def test_limits_hold_on_every_sample():
    """i_max = 0.3 A (coil currents in [0, 0.3] A, so |delta| <= 0.075 A) and a slew limit of 200 A/s
    under a large imbalance: every sample's coil currents stay in [0, i_max] and every step's change
    of the control current within slew * dt; the report's peak is the samples' maximum and the
    amplifiers saturate for part of the run."""
    loop, x0 = _shaft(bearing="nonlinear", i_max=0.3, slew=200.0, u=2e-5)
    p = loop.plant
    dt = 1e-4
    settings = ETDRK4(dt=dt, allow_short=True, stop_at_clearance=False)
    nm = p.n_modes

    def sample(t, x, c):
        i, sat = p.coil_currents(x, jnp.zeros(4))
        return i, x[4 * nm:] / (2 * p.IB)

    sol = jax.jit(lambda l, x: settings.run(l, x, 0.2, outputs=sample))(loop, x0)
    currents, delta = (np.asarray(a) for a in sol.outputs)
    # within 1e-8 relative: the fixed step's error where the amplifier's target is clipped (a kink)
    assert currents.min() >= -1e-9 and currents.max() <= 0.3 * (1 + 1e-8)
    assert currents.max() > 0.3 * (1 - 1e-6)  # the ceiling is reached
    assert np.max(np.abs(np.diff(delta, axis=0))) <= 200.0 * dt * (1 + 1e-8)
    rep = jax.jit(lambda l, x: coil_current_report(l, x, 0.2, settings))(loop, x0)
    np.testing.assert_allclose(float(rep.peak_current), currents.max(), rtol=1e-12)
    assert 0.0 < float(rep.saturated_share) <= 1.0 and int(rep.samples) == currents.shape[0]
    free = jax.jit(lambda l, x: coil_current_report(l, x, 0.2, settings))(*_shaft(bearing="nonlinear", u=2e-5))
    assert float(free.saturated_share) == 0.0 and float(free.peak_current) > 0.3  # the limits bite


def test_bad_limits_and_options():
    with pytest.raises(ValueError, match="i_max"):
        _shaft(bearing="nonlinear", i_max=-1.0)
    with pytest.raises(ValueError, match="slew"):
        _shaft(slew=float("nan"))
    with pytest.raises(ValueError, match="bearing"):
        _shaft(bearing="magic")
    gap = float(_base_loop().plant.d)  # one air gap: the verdict's clearance not beyond the pole face
    _shaft(bearing="nonlinear", clearance=gap)
    with pytest.raises(ValueError, match="flexshaft parameter clearance .* beyond the nonlinear bearing's air gap d"):
        _shaft(bearing="nonlinear", clearance=1.1 * gap)
    for plant in (rotorjax.JeffcottPlant(), rotorjax.FlexHubPlant()):  # their linear bearings have no coils
        with pytest.raises(ValueError, match="bearing='nonlinear'"):
            coil_current_report(rotorjax.ClosedLoop(plant), np.zeros(plant.n_states), 0.1, ETDRK4())


def test_cli_sets_the_bearing_option(capsys):
    """`--set bearing=nonlinear` reaches the plant through the CLI (the non-adaptive loop's
    spectrum, taken from the nonlinear plant's Jacobian at rest, equals the linear plant's to the
    Jacobian's round-off, 1e-7 of the spectrum's scale); a negative limit is one line and exit 2."""
    import json

    from rotorjax.cli import main

    out = []
    for extra in ([], ["--set", "bearing=nonlinear", "--set", "i_max=0.45"]):
        assert main(["stability", "flexshaft", "--omega", "100:200:3", "--json", *extra]) == 0
        out.append(json.loads(capsys.readouterr().out)["max_real"])
    lin, _ = _shaft()
    scale = np.max(np.abs(np.asarray(rotorjax.eigenvalues(lin, [150.0]))))
    np.testing.assert_allclose(out[1], out[0], rtol=0, atol=1e-7 * scale)
    assert main(["stability", "flexshaft", "--omega", "100:200:3", "--set", "i_max=-1"]) == 2
    assert "i_max must be > 0" in capsys.readouterr().err
