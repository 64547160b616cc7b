"""The nonlinear bearings of the Jeffcott rotor and the hub (bearing="nonlinear"): coil pairs with
bias currents and current limits. References: numpy central differences of the force law (the linearisation at the
bias point is Kx, Ki), the small-motion limit against the linear model's trajectory (the pair's
force is odd, so the difference falls as the square of the amplitude), the limits on every sample."""

import numpy as np
import pytest

import rotorjax
from rotorjax import ClosedLoop, ETDRK4, JeffcottPlant
from rotorjax.amb import coil_current_report

MU0 = 4e-7 * np.pi


def _force(x, i, d, k, ib=1.0):
    return k * ((ib + i) ** 2 / (d - x) ** 2 - (ib - i) ** 2 / (d + x) ** 2)


def test_coil_pair_of_the_thesis_coil_and_its_derivatives():
    """The pair behind Kx, Ki: the thesis coil (N = 330, Ag = 3.22e-4 m^2, d = 2 mm, Table 5.1) gives
    the same gap and force constant mu0 Ag N^2 / 4 up to the listings' rounding; central differences
    of the force at the centre are Kx and Ki."""
    p = JeffcottPlant(bearing="nonlinear")
    d, k = (float(v) for v in p.coil_pair())
    assert d == pytest.approx(2e-3, rel=1e-3)
    assert k == pytest.approx(MU0 * 3.22e-4 * 330**2 / 4, rel=2e-3)
    h = 1e-7
    np.testing.assert_allclose((_force(h, 0, d, k) - _force(-h, 0, d, k)) / (2 * h), float(p.Kx), rtol=1e-8)
    np.testing.assert_allclose((_force(0, h, d, k) - _force(0, -h, d, k)) / (2 * h), float(p.Ki), rtol=1e-8)
    # the plant's own vector field: its Jacobian at the origin is the linear plant's A and B
    lin = JeffcottPlant()
    A_n, B_n = (np.asarray(M) for M in p.linearise())
    A_l, B_l = (np.asarray(M) for M in lin.linearise())
    np.testing.assert_allclose(A_n, A_l, rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(B_n, B_l, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_small_motions_converge_to_the_linear_model():
    settings = ETDRK4(dt=2e-4, allow_short=True)
    diffs = []
    for s in (1e-2, 1e-1):
        x0 = s * np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
        runs = [settings.run(ClosedLoop(JeffcottPlant(omega=30.0, bearing=b)), x0, 0.5, save_series=True)
                for b in ("linear", "nonlinear")]
        d_lin, d_non = (np.asarray(r.displacements) for r in runs)
        diffs.append(np.max(np.abs(d_non - d_lin)) / np.max(np.abs(d_lin)))
    # relative difference ~ amplitude^2: 10x smaller motion, ~100x smaller relative difference
    assert diffs[0] < 2e-3 and diffs[1] / diffs[0] == pytest.approx(100.0, rel=0.3)


def test_coil_currents_stay_within_the_limits():
    """Omega = 30 rad/s (stable levitation), u = 1e-3 kg m: the PD loop asks for more than the
    0.3 A a 1.3 A coil limit leaves at the 1 A bias; the report's peak is the limit, never above,
    and the rotor stays levitated. Requested currents from numpy on the saved states exceed it."""
    plant = JeffcottPlant(omega=30.0, u=1e-3, bearing="nonlinear", i_max=1.3)
    x0 = np.array([1e-4, -1e-4, 0.0, 0.0])
    settings = ETDRK4(dt=1e-4, allow_short=True)
    rep = coil_current_report(ClosedLoop(plant), x0, 2.0, settings)
    assert rep.status == 0  # ok: levitated to the end
    assert float(rep.peak_current) <= 1.3 + 1e-12
    assert 0.01 < float(rep.saturated_share) < 1.0
    res = rotorjax.simulate(ClosedLoop(plant), x0=x0, t_end=2.0)
    s = np.asarray(res.states)[np.asarray(res.valid)]
    requested = float(plant.Kp) * s[:, :2] + float(plant.Kd) * s[:, 2:4]
    assert np.max(np.abs(requested)) > 0.3 and np.max(np.abs(s[:, :2])) < float(plant.clearance)


def test_options_and_bad_input():
    with pytest.raises(ValueError, match="i_max"):
        JeffcottPlant(i_max=2.0)  # the linear bearing has no coils
    with pytest.raises(ValueError, match="bearing"):
        JeffcottPlant(bearing="magnetic")
    with pytest.raises(ValueError, match="i_max"):
        JeffcottPlant(bearing="nonlinear", i_max=-1.0)
    assert not JeffcottPlant(bearing="nonlinear").is_linear and JeffcottPlant().is_linear


def test_hub_nonlinear_bearings_linearise_to_eq_5_44_and_respect_the_limits():
    """The hub's two bearings as coil pairs: the Jacobian of the vector field at the origin is the
    linear plant's (A, B) of Eq. 5.44-5.49; central differences of the pair force (numpy, written
    here) at the centre are Kx and Ki; along a run the coil currents stay within [0, i_max]."""
    hub = rotorjax.FlexHubPlant(omega=60.0, bearing="nonlinear", i_max=1.2)
    A_n, B_n = (np.asarray(M) for M in hub.linearise())
    A_l, B_l = (np.asarray(M) for M in rotorjax.FlexHubPlant(omega=60.0).linearise())
    np.testing.assert_allclose(A_n, A_l, rtol=1e-10, atol=1e-7)
    np.testing.assert_allclose(B_n, B_l, rtol=1e-10, atol=1e-10)
    d, k = float(hub.Ki) / float(hub.Kx), float(hub.Ki) ** 3 / float(hub.Kx) ** 2 / 4.0
    h = 1e-7
    np.testing.assert_allclose((_force(h, 0, d, k) - _force(-h, 0, d, k)) / (2 * h), float(hub.Kx), rtol=1e-8)
    np.testing.assert_allclose((_force(0, h, d, k) - _force(0, -h, d, k)) / (2 * h), float(hub.Ki), rtol=1e-8)
    with pytest.raises(ValueError, match="i_max"):
        rotorjax.FlexHubPlant(i_max=2.0)


@pytest.mark.slow
def test_hub_coil_currents_stay_within_the_limits():
    hub = rotorjax.FlexHubPlant(omega=60.0, bearing="nonlinear", i_max=1.2)
    rep = coil_current_report(ClosedLoop(hub), np.asarray(hub.default_state()), 1.0, ETDRK4(dt=1e-4, allow_short=True))
    assert float(rep.peak_current) <= 1.2 + 1e-12 and float(rep.saturated_share) > 0.0


def test_a_clearance_beyond_the_air_gap_is_refused(capsys):
    """One air gap: with bearing=nonlinear the verdict's clearance may not lie beyond the coil
    pair's pole face (d = IB Ki / Kx, 2 mm from the thesis coil's N, Ag, d); equal to it is the
    default. One line in the library and exit 2 from the CLI."""
    from rotorjax.cli import main

    d = 1.0 * float(JeffcottPlant().Ki) / float(JeffcottPlant().Kx)
    assert d == pytest.approx(2.0e-3, rel=1e-12)  # the thesis coil's 2 mm (Table 5.1)
    JeffcottPlant(bearing="nonlinear", clearance=d)
    JeffcottPlant(bearing="nonlinear", clearance=1.5e-3)  # a retainer inside the gap
    JeffcottPlant(clearance=3e-3)  # the linear bearing has no pole face
    with pytest.raises(ValueError, match="clearance = 0.003 m is beyond the nonlinear bearing's air gap"):
        JeffcottPlant(bearing="nonlinear", clearance=3e-3)
    with pytest.raises(ValueError, match="flexhub parameter clearance"):
        rotorjax.FlexHubPlant(bearing="nonlinear", clearance=2.1e-3)
    # the shaft's: tests/test_amb_limits.py::test_bad_limits_and_options
    assert main(["simulate", "jeffcott", "--set", "bearing=nonlinear", "--set", "clearance=0.003"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "beyond the nonlinear bearing's air gap" in err[0]


def _pull_in_reference(u, i_max, x0, t_end, omega=30.0, m=10.0, ci=60.0, kp=-1000.0, kd=-5.0):
    """Time at which the Jeffcott rotor on the thesis coil's pairs (N = 330, Ag = 3.22e-4 m^2,
    d = 2 mm, IB = 1 A, force mu0 Ag N^2 / 4 per Eq. 3.2 in the listings' convention) reaches
    1 - 1e-6 of the gap: scipy DOP853 on the equations written here (Eq. 5.3/5.4 with the pair's
    force, PD current clipped to keep both coils in [0, i_max], imbalance force Omega^2 u)."""
    from scipy.integrate import solve_ivp

    d, k, ib = 2e-3, MU0 * 3.22e-4 * 330**2 / 4, 1.0
    hi = min(ib, i_max - ib)

    def rhs(t, q):
        x, y, vx, vy = q
        ix, iy = np.clip(kp * x + kd * vx, -hi, hi), np.clip(kp * y + kd * vy, -hi, hi)
        fx, fy = _force(x, ix, d, k), _force(y, iy, d, k)
        ax = (fx - ci * vx - omega * ci * y + omega**2 * u * np.cos(omega * t)) / m
        ay = (fy - ci * vy + omega * ci * x + omega**2 * u * np.sin(omega * t)) / m
        return [vx, vy, ax, ay]

    def near_gap(t, q):
        return max(abs(q[0]), abs(q[1])) - (1 - 1e-6) * d

    near_gap.terminal = True
    sol = solve_ivp(rhs, (0.0, t_end), [*x0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-15,
                    events=near_gap)
    return float(sol.t_events[0][0]) if sol.t_events[0].size else None


def test_pull_in_onto_the_pole_face_reaches_the_gap_on_every_solver():
    """Omega = 30 rad/s, u = 1e-3 kg m, i_max = 1.25 A from (0.1, -0.1) mm: the 0.25 A left above the
    bias cannot hold the rotor, which is pulled onto the pole face, where the force is singular.
    The adaptive solver's steps collapse a few picometres short of the gap; the run is read as
    reaching it (status reached_gap, verdict unstable) at the time of an independent scipy solution's
    crossing of 1 - 1e-6 of the gap; ETDRK4 crosses it too. A solver that gives up far from the gap
    keeps max_steps."""
    x0 = np.array([1e-4, -1e-4, 0.0, 0.0])
    t_ref = _pull_in_reference(1e-3, 1.25, x0[:2], 1.0)
    assert t_ref is not None and 0.5 < t_ref < 0.6
    loop = ClosedLoop(JeffcottPlant(omega=30.0, u=1e-3, bearing="nonlinear", i_max=1.25))
    adaptive = rotorjax.simulate(loop, x0, 1.0, rotorjax.SolverSettings(max_steps=20_000))
    fixed = ETDRK4(dt=1e-4).run(loop, x0, 1.0, save_series=False)
    for run in (adaptive, fixed):
        assert rotorjax.metrics.STATUS_NAMES[int(run.metrics.status)] == "reached_gap"
        assert bool(run.metrics.unstable) and bool(run.stopped)
    assert float(adaptive.metrics.t_final) == pytest.approx(t_ref, abs=1e-5)
    assert float(fixed.metrics.t_final) == pytest.approx(t_ref, abs=2e-4)
    far = rotorjax.simulate(loop, x0, 1.0, rotorjax.SolverSettings(max_steps=20))
    assert rotorjax.metrics.STATUS_NAMES[int(far.metrics.status)] == "max_steps"
