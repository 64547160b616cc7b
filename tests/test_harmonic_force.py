"""HarmonicForce: a rotating force at order x the rotor angle, on any plant (rotorjax.plants._harmonic).

References: the steady state of the linear loop under the force against its closed-form frequency
response (numpy solve of (i w I - A) X = G F), and a force on the hub's shaft against the plant's
equations of motion divided by the shaft mass."""

import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from rotorjax import ADR, ClosedLoop, HarmonicForce, JeffcottPlant
from rotorjax.sampled import Sampled


def _steady_state(plant, F, order, phase, ts):
    """Closed form: x(t) = Re(X e^{i w t}), w = order Omega, (i w I - A) X = G F e^{i phase} (1, -i)."""
    A = np.asarray(plant.linearise()[0])
    G = np.asarray(plant.station_force_matrix())
    w = order * float(plant.omega)
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, G @ (F * np.exp(1j * phase) * np.array([1.0, -1.0j])))
    return np.real(X[None, :2] * np.exp(1j * w * ts)[:, None])


@pytest.mark.parametrize("order", [2.0, pytest.param(0.5, marks=pytest.mark.slow)])
def test_steady_state_equals_the_frequency_response(order):
    plant = JeffcottPlant(omega=12.0)  # well below the onset (45 rad/s): the loop decays fast
    rate = -np.max(np.real(np.linalg.eigvals(np.asarray(plant.linearise()[0]))))
    assert rate > 3.0
    t_end = 18.0 / rate
    wrapped = HarmonicForce(plant, disturbance_force=0.5, disturbance_phase=0.3, order=order)
    res = rotorjax.simulate(ClosedLoop(wrapped), x0=np.zeros(4), t_end=t_end,
                           settings=rotorjax.SolverSettings(sample_rate=500.0))
    ts, d = np.asarray(res.ts), np.asarray(res.displacements)
    late = ts > t_end - 1.0
    ref = _steady_state(plant, 0.5, order, 0.3, ts[late])
    np.testing.assert_allclose(d[late], ref, atol=1e-6 * np.max(np.abs(ref)))
    assert np.max(np.abs(ref)) > 1e-6  # a response of measurable size (m)


def test_force_enters_through_the_station_force_matrix_of_the_hub():
    """The hub's shaft station: a force f (N) on the shaft adds f / mS to its accelerations
    (Eq. 5.37-5.40 divided by the masses)."""
    hub = rotorjax.FlexHubPlant(omega=60.0)
    wrapped = HarmonicForce(hub, disturbance_force=2.0, disturbance_phase=0.0, order=3.0)
    t = 0.0123
    extra = np.asarray(wrapped.forcing(t) - hub.forcing(t))
    a = 3.0 * 60.0 * t
    expected = np.zeros(8)
    expected[4:6] = 2.0 * np.array([np.cos(a), np.sin(a)]) / float(hub.mS)
    np.testing.assert_allclose(extra, expected, rtol=1e-14, atol=1e-14)


def test_parameters_are_set_by_name_and_checked():
    loop = ClosedLoop(HarmonicForce(JeffcottPlant()))
    names = rotorjax.parameter_names(loop)
    assert "disturbance_force" in names and "omega" in names
    moved = rotorjax.set_params(loop, {"disturbance_force": 1.5, "omega": 40.0})
    assert float(moved.plant.disturbance_force) == 1.5 and float(moved.plant.plant.omega) == 40.0
    with pytest.raises(ValueError, match="disturbance_force"):
        rotorjax.set_params(loop, {"disturbance_force": -1.0})
    with pytest.raises(ValueError, match="order"):
        HarmonicForce(JeffcottPlant(), order=-2.0)
    with pytest.raises(ValueError, match="station"):
        HarmonicForce(JeffcottPlant(), station=(0, 5))


def test_sampled_mode_refuses_the_second_frequency():
    C = jnp.asarray(np.hstack([np.eye(2), np.eye(2)]))
    loop = ClosedLoop(HarmonicForce(JeffcottPlant(), disturbance_force=1.0), ADR(CG=C, CH=C, dG=1.0))
    with pytest.raises(ValueError):
        Sampled().run(loop, np.zeros(4), 1.0)
