"""Touchdown on the retainer bearing (rotorjax.Retainer, rotorjax.touchdown_report) against
independent references: a scipy event-driven impact, energy conservation, the whirl direction
from the displacement series, and each plant's station force matrix derived another way."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rotorjax as rj
from rotorjax.cli import main

C_R = 0.5e-3  # retainer clearance, m


def _impact_loop(k=1e6, c=200.0, law="linear"):
    """Jeffcott rotor without internal damping, at rest speed: x and y uncouple; a radial impact."""
    plant = rj.JeffcottPlant(ci=0.0, omega=0.0)
    return plant, rj.ClosedLoop(rj.Retainer(plant, retainer_clearance=C_R, contact_stiffness=k, contact_damping=c,
                                            law=law), rj.NoControl())


def _reference_impact(plant, k, c, v0, t_end):
    """scipy: free flight under the AMB's PD force, a switch to the spring-damper contact at
    x = c_r, back to free flight where the contact force k delta + c delta' returns to zero
    (no adhesion). Returns the event times, the peak penetration and force, and a dense x(t)."""
    m = float(plant.m)
    ks = float(plant.Kx + plant.Ki * plant.Kp)  # N/m (negative: restoring)
    cs = float(plant.Ki * plant.Kd)  # N s/m (negative: damping)

    def free(t, s):
        return [s[1], (ks * s[0] + cs * s[1]) / m]

    def contact(t, s):
        return [s[1], (ks * s[0] + cs * s[1] - k * (s[0] - C_R) - c * s[1]) / m]

    hit = lambda t, s: s[0] - C_R  # noqa: E731
    hit.terminal, hit.direction = True, 1
    release = lambda t, s: k * (s[0] - C_R) + c * s[1]  # noqa: E731
    release.terminal, release.direction = True, -1
    leave = lambda t, s: s[0] - C_R  # noqa: E731
    leave.direction = -1
    tol = dict(rtol=1e-12, atol=1e-15, dense_output=True, method="DOP853")
    a = solve_ivp(free, (0, t_end), [0.0, v0], events=hit, **tol)
    t_in = a.t_events[0][0]
    b = solve_ivp(contact, (t_in, t_end), a.y_events[0][0], events=release, **tol)
    t_rel = b.t_events[0][0]
    cc = solve_ivp(free, (t_rel, t_end), b.y_events[0][0], events=leave, **tol)
    t_out = cc.t_events[0][0]
    tt = np.linspace(t_in, t_rel, 20001)
    xs, vs = b.sol(tt)
    pen = xs - C_R

    def x_of(t):
        t = np.asarray(t)
        return np.where(t < t_in, a.sol(np.minimum(t, t_in))[0],
                        np.where(t < t_rel, b.sol(np.clip(t, t_in, t_rel))[0], cc.sol(np.maximum(t, t_rel))[0]))

    return dict(t_in=t_in, t_release=t_rel, t_out=t_out, peak_penetration=pen.max(),
                peak_force=np.max(k * pen + c * vs), x=x_of)


def test_impact_against_scipy_event_reference():
    """The fixed-step report of a radial impact: contact time, peak penetration and force, and the
    contact's duration against the scipy event-driven reference."""
    k, c, v0, t_end = 1e6, 200.0, 0.03, 0.05
    plant, loop = _impact_loop(k, c)
    loop = rj.set_params(loop, {"contact_stiffness": k})  # the leaf types of the stiff loop below: one compile
    ref = _reference_impact(plant, k, c, v0, t_end)
    assert ref["t_out"] < t_end
    x0 = jnp.array([0.0, 0.0, v0, 0.0])
    dt = 1e-5
    rep = rj.touchdown_report(loop, x0, t_end, rj.ETDRK4(dt=dt, allow_short=True))
    assert bool(rep.contact) and rep.verdict == "touchdown" and not bool(rep.backward_whirl)
    assert bool(rep.metrics.touched) and rep.metrics.verdict == "touchdown"  # the run's own verdict knows
    assert abs(float(rep.first_contact_time) - ref["t_in"]) < 1e-3 * dt
    assert float(rep.peak_penetration) == pytest.approx(ref["peak_penetration"], rel=1e-4)
    assert float(rep.peak_force) == pytest.approx(ref["peak_force"], rel=1e-3)
    # contact duration (delta > 0) from the share of samples in contact, to a sample either side
    duration = float(rep.contact_share) * int(rep.samples) * dt
    assert abs(duration - (ref["t_out"] - ref["t_in"])) < 2 * dt
    assert float(rep.contact_speed) == 0.0
    # a ring far too stiff for the step (h sqrt(k/m) = 10): refused by the step guard, no report
    stiff = rj.set_params(loop, {"contact_stiffness": 1e13})
    bad = rj.touchdown_report(stiff, x0, t_end, rj.ETDRK4(dt=dt, allow_short=True))
    assert bad.metrics.status_name == "step_unstable" and bad.verdict == "undetermined"
    assert np.isnan(float(bad.peak_penetration)) and np.isnan(float(bad.first_contact_time))
    assert not bool(bad.contact) and bad.metrics.verdict == "undetermined"


def test_adaptive_run_verdict_reads_touchdown():
    """The metrics of an adaptive run: ``touched`` where the saved states penetrate the ring (the
    penetration recomputed here in numpy from the states), so the verdict is ``touchdown``; a
    run that stays clear of it keeps the plain plant's verdict and metrics."""
    plant, loop = _impact_loop()
    settings = rj.SolverSettings(allow_short=True, sample_rate=20000.0)
    sol = rj.simulate(loop, jnp.array([0.0, 0.0, 0.03, 0.0]), 0.02, settings)
    r = np.hypot(np.asarray(sol.states[:, 0]), np.asarray(sol.states[:, 1]))
    assert np.any(np.asarray(sol.valid) & (r > C_R))
    assert bool(sol.metrics.touched) and sol.metrics.verdict == "touchdown"
    assert sol.metrics.as_dict()["touched"] is True
    clear = rj.simulate(loop, jnp.array([0.0, 0.0, 0.003, 0.0]), 0.02, settings)
    plain = rj.simulate(rj.ClosedLoop(plant, loop.controller), jnp.array([0.0, 0.0, 0.003, 0.0]), 0.02, settings)
    assert np.max(np.hypot(np.asarray(clear.states[:, 0]), np.asarray(clear.states[:, 1]))) < C_R
    assert not bool(clear.metrics.touched) and clear.metrics.verdict == plain.metrics.verdict == "stable"
    assert float(clear.metrics.max_displacement) == pytest.approx(float(plain.metrics.max_displacement), rel=1e-9)


@pytest.mark.slow
def test_adaptive_run_through_the_impact_against_scipy():
    """diffrax (rotorjax.simulate's default) runs through the contact: its x(t) against the scipy
    reference, and the report from its saved states."""
    k, c, v0, t_end = 1e6, 200.0, 0.03, 0.05
    plant, loop = _impact_loop(k, c)
    ref = _reference_impact(plant, k, c, v0, t_end)
    x0 = jnp.array([0.0, 0.0, v0, 0.0])
    sol = rj.simulate(loop, x0, t_end, rj.SolverSettings(rtol=1e-10, atol=1e-14, allow_short=True,
                                                         sample_rate=20000.0))
    assert not bool(sol.stopped)
    err = np.max(np.abs(np.asarray(sol.displacements[:, 0]) - ref["x"](np.asarray(sol.ts))))
    assert err < 1e-9  # m, of a 0.57 mm excursion
    rep = rj.touchdown_from_solution(loop, sol)
    assert abs(float(rep.first_contact_time) - ref["t_in"]) < 1e-6
    assert float(rep.peak_penetration) == pytest.approx(ref["peak_penetration"], rel=1e-3)


@pytest.mark.parametrize("law", ["linear", pytest.param("hertz", marks=pytest.mark.slow)])
def test_energy_is_conserved_through_impacts_without_friction(law):
    """ci = 0, Kd = 0: the AMB is a pure spring; with an undamped, frictionless retainer the total
    energy (kinetic + AMB potential + contact potential) is conserved through oblique impacts."""
    plant = rj.JeffcottPlant(ci=0.0, Kd=0.0, omega=100.0)
    k = 1e6 if law == "linear" else 3e7  # N/m, N/m^1.5
    loop = rj.ClosedLoop(rj.Retainer(plant, retainer_clearance=C_R, contact_stiffness=k, friction=0.0,
                                     law=law), rj.NoControl())
    x0 = jnp.array([0.2e-3, 0.0, 0.01, 0.02])
    sol = rj.simulate(loop, x0, 0.3, rj.SolverSettings(rtol=1e-11, atol=1e-15, allow_short=True))
    X = np.asarray(sol.states)
    m, ks = float(plant.m), -float(plant.Kx + plant.Ki * plant.Kp)
    r = np.hypot(X[:, 0], X[:, 1])
    delta = np.maximum(r - C_R, 0.0)
    contact = 0.5 * k * delta**2 if law == "linear" else 0.4 * k * delta**2.5
    E = 0.5 * m * (X[:, 2] ** 2 + X[:, 3] ** 2) + 0.5 * ks * r**2 + contact
    assert np.sum(delta > 0) > 20  # it did hit the ring, several samples deep
    assert np.max(np.abs(E - E[0])) < 1e-7 * E[0]


OMEGA_WHIRL, U_WHIRL = 30.0, 1.5e-2  # rad/s, kg m (1.5 mm eccentricity): the imbalance alone would whirl at 3.5 mm, beyond the gap
K_WHIRL, C_WHIRL, R_WHIRL, V_EPS_WHIRL = 1e7, 200.0, 0.005, 0.01
MU_BELOW, MU_ABOVE = 0.1, 0.5
T_WHIRL, DT_WHIRL = 1.0, 1e-4


def _whirl_loop(mu):
    """Jeffcott rotor above its critical speed with a large imbalance, held by the retainer: a
    synchronous forward rub at low friction, dry-friction backward whirl at high friction."""
    plant = rj.JeffcottPlant(omega=OMEGA_WHIRL, u=U_WHIRL)
    ret = rj.Retainer(plant, retainer_clearance=C_R, contact_stiffness=K_WHIRL, contact_damping=C_WHIRL,
                      friction=mu, journal_radius=R_WHIRL, slip_velocity=V_EPS_WHIRL)
    return rj.ClosedLoop(ret, rj.NoControl())


@pytest.mark.slow
def test_friction_drives_backward_whirl():
    """Below a friction coefficient the rotor rides the ring forward (synchronously), above it
    backward, rolling on the ring (whirl rate -Omega R / r); the report runs vmapped over the
    friction, the independent check is a sweep's displacement series (numpy: x y' - y x')."""
    x0 = jnp.zeros(4)
    settings = rj.ETDRK4(dt=DT_WHIRL)
    loop = _whirl_loop(0.0)
    mus = jnp.array([MU_BELOW, MU_ABOVE])
    loops = eqx.filter_vmap(lambda mu: rj.set_params(loop, {"friction": mu}, validate=False))(mus)
    reps = eqx.filter_jit(eqx.filter_vmap(lambda l: rj.touchdown_report(l, x0, T_WHIRL, settings)))(loops)
    assert np.asarray(reps.backward_whirl).tolist() == [False, True]
    assert reps.verdict.tolist() == ["touchdown", "touchdown"]
    sol = rj.sweep(loop, {"friction": [MU_BELOW, MU_ABOVE]}, x0, T_WHIRL, settings, save_series=True)
    assert not np.any(np.asarray(sol.stopped))
    np.testing.assert_allclose(np.asarray(sol.metrics.max_displacement),
                               np.asarray(reps.metrics.max_displacement), rtol=1e-12)
    for i, backward in enumerate((False, True)):
        d = np.asarray(sol.displacements[i])
        v = np.gradient(d, DT_WHIRL, axis=0)
        tail, v = d[int(0.8 * len(d)):], v[int(0.8 * len(d)):]
        r = np.hypot(tail[:, 0], tail[:, 1])
        on = r > C_R
        w = (tail[on, 0] * v[on, 1] - tail[on, 1] * v[on, 0]) / r[on] ** 2  # rad/s, spin about +z
        assert w.size > 0.5 * len(tail) and bool(np.mean(w) < 0) is backward
        assert float(reps.final_contact_share[i]) == pytest.approx(np.mean(on), abs=1e-3)
        assert float(reps.whirl_rate[i]) == pytest.approx(np.mean(w), rel=0.01)
        if backward:  # rolling without slip on the ring: w = -Omega R / r
            assert np.mean(w) == pytest.approx(-OMEGA_WHIRL * R_WHIRL / np.mean(r[on]), rel=0.02)
        else:  # the synchronous forward rub
            assert np.mean(w) == pytest.approx(OMEGA_WHIRL, rel=0.02)


def test_station_force_matrices():
    # Jeffcott: the imbalance force Omega^2 u (cos, sin) (u in kg m) on the disk through G is its forcing
    for plant in (rj.JeffcottPlant(u=1e-4, omega=70.0),
                  rj.JeffcottPlant(u=1e-4, omega=70.0, internal_damping="hysteretic", eta=0.1)):
        G = np.asarray(plant.station_force_matrix())
        t = 0.013
        F = float(plant.omega**2 * plant.u) * np.array([np.cos(70.0 * t), np.sin(70.0 * t)])
        np.testing.assert_allclose(G @ F, np.asarray(plant.forcing(t)), rtol=1e-12, atol=1e-15)
        assert G.shape == (plant.n_states, 2)
    # hub: the shaft columns are the bearing input matrix (Eq. 5.49, force -2 Ki u) per newton; the rim
    # columns change the rim's momentum by the force
    hub = rj.FlexHubPlant()
    G = np.asarray(hub.station_force_matrix())
    B = np.asarray(jax.jit(lambda p: p.linearise()[1])(hub))
    np.testing.assert_allclose(G[:, :2], B / (-2.0 * float(hub.Ki)), rtol=1e-12)
    M = np.diag([hub.mS, hub.mS, hub.mR, hub.mR])
    np.testing.assert_allclose(M @ G[4:8], np.eye(4), atol=1e-12)
    assert hub.retainer_pairs() == ((0, 1),)
    # shaft: with the sensor shapes set to the bearing shapes, a force at the sensor signals enters as
    # the AMB current forces do (d f / d z = Ki per newton), in the signal order (x_p1, x_p2, y_p1, y_p2)
    nm = 3
    rng = np.random.default_rng(0)
    phi = rng.normal(size=(2, nm))
    shaft = rj.FlexShaftPlant(frequencies=np.array([0.0, 0.0, 900.0]), gamma=np.zeros((nm, nm)), phi_bearing=phi,
                              phi_sensor=phi, phi_imbalance=phi[:1], imbalance_u=np.zeros(1),
                              imbalance_phase=np.zeros(1), modal_damping=np.zeros((nm, nm)),
                              KF=np.zeros((4, 4 * nm + 4)))
    J = np.asarray(jax.jit(jax.jacfwd(lambda x: shaft.free_dynamics(0.0, x, jnp.zeros(4))))(jnp.zeros(shaft.n_states)))
    Jz = J[: 4 * nm, 4 * nm:] / float(shaft.Ki)  # columns z = (x1, y1, x2, y2)
    G = np.asarray(shaft.station_force_matrix())[: 4 * nm]
    np.testing.assert_allclose(G[:, [0, 2, 1, 3]], Jz, rtol=1e-12, atol=1e-12)
    assert shaft.retainer_pairs() == ((0, 2), (1, 3)) and shaft.spin_sense() == -1.0


def test_bad_input():
    plant = rj.JeffcottPlant()
    with pytest.raises(ValueError, match="retainer_clearance must be smaller than the air gap"):
        rj.Retainer(plant, retainer_clearance=2e-3)
    with pytest.raises(ValueError, match="contact_stiffness must be >= 0"):
        rj.Retainer(plant, contact_stiffness=-1.0)
    with pytest.raises(ValueError, match="friction must be >= 0"):
        rj.Retainer(plant, friction=-0.1)
    with pytest.raises(ValueError, match="law must be one of"):
        rj.Retainer(plant, law="plastic")
    with pytest.raises(ValueError, match="has no retainer"):
        rj.touchdown_report(rj.ClosedLoop(plant), plant.default_state(), 0.05, rj.ETDRK4(allow_short=True))


def _cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv, needle", [
    (("--retainer", "3e-3"), "retainer_clearance must be smaller than the air gap"),
    (("--retainer", "1e-3", "--set", "contact_stiffness=-5"), "contact_stiffness must be >= 0"),
    (("--set", "friction=0.2"), "needs --retainer"),
])
def test_cli_bad_retainer_values(capsys, argv, needle):
    code, _, err = _cli(capsys, "simulate", "jeffcott", "--t-end", "0.1", "--allow-short", *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_cli_simulate_reports_touchdown(capsys):
    import json

    code, out, _ = _cli(capsys, "simulate", "jeffcott", "--omega", "60", "--dG", "0", "--t-end", "0.5", "--allow-short",
                        "--retainer", "1e-3", "--set", "friction=0.1", "--set", "contact_damping=100", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["verdict"] == "touchdown" and d["touchdown"]["contact"] and not d["stopped_at_clearance"]
    assert d["max_displacement"] < 2e-3 and d["parameters"]["friction"] == 0.1


def test_cli_sweep_reads_touchdown_per_point(capsys):
    """``rotorjax sweep --retainer``: per point the verdict ``touchdown`` exactly where the fixed-step
    touchdown report of the same loop (rotorjax.touchdown_report, its own per-step penetration)
    finds contact, and the plain verdict elsewhere."""
    import json

    code, out, _ = _cli(capsys, "sweep", "jeffcott", "--omega", "40,60", "--dG", "0", "--t-end", "0.5",
                        "--allow-short", "--retainer", "1.3e-3", "--set", "friction=0.1", "--set",
                        "contact_damping=100", "--json")
    assert code == 0
    d = json.loads(out)
    verdicts = np.asarray(d["verdict"]).reshape(-1)
    base = rj.scenarios.Scenario(name="custom", model="jeffcott", statement="", thesis_verdict=None,
                                 controller="adr", dG=0.0).build("thesis")
    for omega, v in zip((40.0, 60.0), verdicts):
        plant = rj.Retainer(rj.set_params(base, {"omega": omega}).plant, retainer_clearance=1.3e-3, friction=0.1,
                            contact_damping=100.0)
        rep = rj.touchdown_report(rj.ClosedLoop(plant, base.controller), plant.default_state(), 0.5,
                                  rj.ETDRK4(allow_short=True))
        assert (v == "touchdown") == bool(rep.contact), (omega, v)
    assert list(verdicts) == ["stable", "touchdown"]
