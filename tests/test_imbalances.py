"""Several imbalances with phases: the hub's shaft and rim imbalances (FlexHubPlant u, phase, uR,
phaseR). Reference: the steady state of the linear plant against its closed-form frequency response
(numpy solve of (i w I - A) X = F, the forcing written out here from the masses)."""

import numpy as np

import rotorjax
from rotorjax import ClosedLoop, FlexHubPlant


def test_hub_shaft_and_rim_imbalances_steady_state():
    w = 20.0  # well below the hub's onset (91.4 rad/s): the levitated plant decays fast
    plant = FlexHubPlant(omega=w, u=2e-6, phase=0.4, uR=3e-6, phaseR=-1.1)
    A = np.asarray(plant.linearise()[0])
    rate = -np.max(np.real(np.linalg.eigvals(A)))
    assert rate > 4.0
    mS, mR = float(plant.mS), float(plant.mR)
    F = np.zeros(8, complex)
    F[4:6] = 2e-6 * w**2 / mS * np.exp(0.4j) * np.array([1.0, -1.0j])
    F[6:8] = 3e-6 * w**2 / mR * np.exp(-1.1j) * np.array([1.0, -1.0j])
    X = np.linalg.solve(1j * w * np.eye(8) - A, F)
    t_end = 16.0 / rate
    res = rotorjax.simulate(ClosedLoop(plant), x0=np.zeros(8), t_end=t_end,
                            settings=rotorjax.SolverSettings(sample_rate=1000.0))
    ts, d = np.asarray(res.ts), np.asarray(res.displacements)
    late = ts > t_end - 0.5
    ref = np.real(X[None, :4] * np.exp(1j * w * ts[late])[:, None])
    np.testing.assert_allclose(d[late], ref, atol=1e-6 * np.max(np.abs(ref)))
    # the rim's imbalance alone moves the rim more than the shaft's alone would at these sizes
    assert np.max(np.abs(ref[:, 2:])) > 1e-7


def test_rim_imbalance_is_a_named_parameter():
    loop = ClosedLoop(FlexHubPlant())
    assert {"uR", "phaseR"} <= set(rotorjax.parameter_names(loop))
    moved = rotorjax.set_params(loop, {"uR": 1e-5})
    assert float(moved.plant.uR) == 1e-5
    try:
        rotorjax.set_params(loop, {"uR": -1.0})
    except ValueError as e:
        assert "uR" in str(e)
    else:
        raise AssertionError("a negative rim imbalance was accepted")
