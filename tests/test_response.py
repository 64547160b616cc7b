"""The steady-state unbalance response (rotorjax.response, `rotorjax response`) against the Jeffcott
rotor's closed form, time-domain runs to steady state, finite differences and the API 684 formulas."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from rotorjax.cli import main
from rotorjax.models import get_model
from rotorjax.response import critical_speeds, required_separation_margin, unbalance_phasors, unbalance_response

U = 1.0e-5  # imbalance in the plant's own unit


def _imbalance_force_per_u(plant):
    """Force per unit ``u`` over Omega^2, from the plant's own parameter table (Eq. 5.5): ``m`` for an
    eccentricity (unit m: force m Omega^2 u), 1 for an imbalance in kg m (force Omega^2 u)."""
    unit = next(p.unit for p in plant.PARAMETERS if p.name == "u").replace(" ", "")
    if unit == "m":
        return float(plant.m)
    assert unit in ("kgm", "kg*m"), unit
    return 1.0


def _jeffcott_closed_form(plant, omegas):
    """Forward whirl of Eq. 5.3-5.7 in z = x + i y at the forcing frequency ws = freq_factor Omega:
    with z = Z e^{i ws t}, m z'' + (ce + ci) z' - i Omega ci z + k z = F Omega^2 u e^{i ws t} gives
    Z = F Omega^2 u / (k - m ws^2 + i (ce + ci) ws - i Omega ci) (at ws = Omega the internal damping
    cancels: k - m Omega^2 + i ce Omega); x = Re(Z e^{i ws t}), y = Re(-i Z e^{i ws t})."""
    m, k, ce = float(plant.m), float(-(plant.Kx + plant.Ki * plant.Kp)), float(-plant.Ki * plant.Kd)
    ci = float(plant.ci)
    W = np.asarray(omegas)
    ws = float(plant.freq_factor) * W
    Z = _imbalance_force_per_u(plant) * W**2 * float(plant.u) / (k - m * ws**2 + 1j * (ce + ci) * ws - 1j * W * ci)
    return np.stack([Z, -1j * Z], axis=1)


def test_jeffcott_amplitude_and_phase_vs_closed_form():
    plant = rotorjax.JeffcottPlant(u=U)
    w = np.linspace(5.0, 120.0, 24)
    r = unbalance_response(rotorjax.ClosedLoop(plant), w)
    ref = _jeffcott_closed_form(plant, w)
    assert r.labels == ("x", "y")
    np.testing.assert_allclose(r.amplitude, np.abs(ref), rtol=1e-10)
    np.testing.assert_allclose(np.exp(1j * r.phase), np.exp(1j * np.angle(ref)), atol=1e-10)
    # a steady state exists below the closed-form onset omega_n (1 + ce/ci) only
    onset = float(plant.onset_speed_closed_form())
    np.testing.assert_array_equal(r.stable, w < onset)
    np.testing.assert_allclose(r.frequencies, w)


def test_response_is_linear_in_the_imbalance_and_follows_freq_factor():
    """Ratio to u (independent of u's unit); with freq_factor = 2 pi the forcing runs at 2 pi Omega with
    the amplitude Omega^2 u, and the internal damping no longer cancels (closed form's docstring)."""
    base = rotorjax.JeffcottPlant(u=U, freq_factor=2 * np.pi)
    w = np.array([2.0, 3.0, 3.7, 5.0])
    r1 = unbalance_response(rotorjax.ClosedLoop(base), w)
    r2 = unbalance_response(rotorjax.ClosedLoop(rotorjax.JeffcottPlant(u=3 * U, freq_factor=2 * np.pi)), w)
    np.testing.assert_allclose(r2.phasors, 3 * r1.phasors, rtol=1e-12)
    np.testing.assert_allclose(r1.phasors, _jeffcott_closed_form(base, w), rtol=1e-10)
    np.testing.assert_allclose(r1.frequencies, 2 * np.pi * w)


def test_an_added_static_feedback_is_part_of_the_loop():
    """A StateFeedback u = -(c/m) x' (an acceleration, Eq. 5.11) adds the damping c: the closed form
    with ce + c."""
    c = 40.0
    plant = rotorjax.JeffcottPlant(u=U)
    K = np.zeros((2, 4))
    K[0, 2] = K[1, 3] = c / 10.0
    w = np.linspace(10.0, 60.0, 11)
    r = unbalance_response(rotorjax.ClosedLoop(plant, rotorjax.StateFeedback(K=K)), w)
    m, k, ce = 10.0, float(-(plant.Kx + plant.Ki * plant.Kp)), float(-plant.Ki * plant.Kd)
    Z = _imbalance_force_per_u(plant) * w**2 * U / (k - m * w**2 + 1j * (ce + c) * w)
    np.testing.assert_allclose(r.phasors[:, 0], Z, rtol=1e-10)


def _final_synchronous_phasor(sol, w, span):
    """Least-squares fit d(t) = Re(D e^{i w t}) + c over the last ``span`` seconds of a run."""
    ts = np.asarray(sol.ts)
    d = np.asarray(sol.displacements)
    sel = ts >= ts[-1] - span
    t = ts[sel]
    M = np.stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)], axis=1)
    coef, *_ = np.linalg.lstsq(M, d[sel], rcond=None)
    return coef[0] + 1j * coef[1]


@pytest.mark.parametrize("model,omega,overrides,t_end", [
    ("jeffcott", 20.0, {"u": U}, 8.0),
    ("flexhub", 50.0, {"u": 1e-6}, 8.0),
])
def test_phasor_equals_the_time_run_at_steady_state(model, omega, overrides, t_end):
    plant = get_model(model).make_plant(None, {**overrides, "omega": omega})
    loop = rotorjax.ClosedLoop(plant)
    r = unbalance_response(loop, [omega])
    assert r.stable[0] and r.max_real[0] * t_end < -15  # the transient has died out
    sol = rotorjax.simulate(loop, x0=np.zeros(plant.n_states), t_end=t_end,
                            settings=rotorjax.SolverSettings(rtol=1e-10, atol=1e-14, sample_rate=400.0))
    D = _final_synchronous_phasor(sol, float(plant.synchronous_frequency), 1.0)
    np.testing.assert_allclose(D, r.phasors[0], rtol=1e-5, atol=1e-6 * np.abs(r.phasors[0]).max())


def test_gradient_matches_finite_difference_of_the_closed_form():
    plant = rotorjax.JeffcottPlant(u=U)
    loop = rotorjax.ClosedLoop(plant)
    g = jax.jit(jax.grad(lambda om: jnp.abs(unbalance_phasors(loop, om[None])[0, 0])))(jnp.asarray(21.0))
    h = 1e-5
    fd = (np.abs(_jeffcott_closed_form(plant, [21.0 + h])[0, 0])
          - np.abs(_jeffcott_closed_form(plant, [21.0 - h])[0, 0])) / (2 * h)
    np.testing.assert_allclose(float(g), fd, rtol=1e-6)


def _dense_reference(plant, lo, hi):
    """Peak and half-power points of the closed form on a dense grid (numpy, brute force)."""
    w = np.linspace(lo, hi, 400_001)
    a = np.abs(_jeffcott_closed_form(plant, w)[:, 0])
    i = int(np.argmax(a))
    level = a[i] / np.sqrt(2)
    n1 = w[:i][a[:i] <= level][-1]
    n2 = w[i:][a[i:] <= level][0]
    return w[i], a[i], n1, n2


def test_critical_speed_and_amplification_factor_vs_dense_closed_form():
    plant = rotorjax.JeffcottPlant(u=U)
    r = unbalance_response(rotorjax.ClosedLoop(plant), np.linspace(10.0, 200.0, 191))
    peaks = critical_speeds(r, operating=(30.0, 40.0))
    assert [c.signal for c in peaks] == ["x", "y"]
    nc, peak, n1, n2 = _dense_reference(plant, 10.0, 45.0)
    c = peaks[0]
    assert abs(c.speed - nc) < 0.1  # a tenth of the 1 rad/s grid step
    assert abs(c.amplitude / peak - 1) < 2e-3
    assert abs(c.n1 - n1) < 0.05 and abs(c.n2 - n2) < 0.05
    af = nc / (n2 - n1)
    assert abs(c.amplification_factor / af - 1) < 0.01
    # API 684: below the operating range, SM required 17 (1 - 1/(AF - 1.5)), actual (N_min - N_c)/N_min
    assert c.margin_required == pytest.approx(min(16.0, 17.0 * (1 - 1 / (c.amplification_factor - 1.5))))
    assert c.margin_actual == pytest.approx(100 * (30.0 - c.speed) / 30.0)
    assert c.meets is True
    # the unstable speeds above the onset carry no peak
    assert all(p.speed < float(plant.onset_speed_closed_form()) for p in peaks)


def test_required_separation_margin_formulas():
    assert required_separation_margin(2.4, True) == 0.0 and required_separation_margin(2.4, False) == 0.0
    assert required_separation_margin(4.0, True) == pytest.approx(10.2)
    assert required_separation_margin(4.0, False) == pytest.approx(20.2)
    assert required_separation_margin(1e6, True) == 16.0 and required_separation_margin(1e6, False) == 26.0


def test_peak_inside_the_operating_range_fails():
    plant = rotorjax.JeffcottPlant(u=U)
    r = unbalance_response(rotorjax.ClosedLoop(plant), np.linspace(10.0, 44.0, 69))
    c = critical_speeds(r, operating=(20.0, 30.0))[0]
    assert c.margin_actual < 0 and c.meets is False


def test_bad_inputs_are_refused():
    loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant(u=U))
    with pytest.raises(ValueError, match="> 0"):
        unbalance_response(loop, [0.0, 10.0])
    with pytest.raises(ValueError, match="imbalance forcing is zero"):
        unbalance_response(rotorjax.ClosedLoop(rotorjax.JeffcottPlant()), [10.0, 20.0])
    hub = get_model("flexhub").make_plant(None, {"form": "anisotropic", "dkH": 100.0, "u": 1e-6})
    with pytest.raises(ValueError, match="time-periodic"):
        unbalance_response(rotorjax.ClosedLoop(hub), [10.0, 20.0])
    r = unbalance_response(loop, [10.0, 20.0])
    with pytest.raises(ValueError, match="operating"):
        critical_speeds(r, operating=(30.0, 20.0))


def _cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_nulls_where_unstable_and_plot(capsys, tmp_path):
    png = tmp_path / "r.png"
    code, out, _ = _cli(capsys, "response", "jeffcott", "--omega", "10:60:11", "--imbalance", str(U),
                        "--operating", "30:40", "--json", "--plot", str(png))
    assert code == 0
    d = json.loads(out)
    onset = float(rotorjax.JeffcottPlant().onset_speed_closed_form())
    for w, a, p, s in zip(d["omega"], d["amplitude"], d["phase"], d["stable"]):
        assert s == (w < onset)
        assert (a is None) == (not s) and (p is None) == (not s)
    ref = np.abs(_jeffcott_closed_form(rotorjax.JeffcottPlant(u=U), [10.0])[0])
    np.testing.assert_allclose(d["amplitude"][0], ref, rtol=1e-10)
    assert d["critical_speeds"] and d["critical_speeds"][0]["amplification_factor"] > 2.5
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv,needle", [
    (["response", "jeffcott", "--omega", "0:10:3", "--imbalance", "1e-5"], "> 0"),
    (["response", "jeffcott", "--omega", "10:20:3"], "imbalance forcing is zero"),
    (["response", "jeffcott", "--omega", "10:20:3", "--imbalance", "1e-5", "--operating", "5"], "LO:HI"),
    (["response", "jeffcott", "--omega", "10:20:3", "--imbalance", "1e-5", "--set", "u=1"], "given twice"),
])
def test_cli_errors_are_one_line(capsys, argv, needle):
    code, _, err = _cli(capsys, *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ FE rotor on its bearings (rotorjax.fem)
def _fe_jeffcott(E=2.0e11, kb=2.0e5, cb=40.0):
    """A 10 kg disk (with Id, Ip) at the middle of a massless Euler-Bernoulli shaft (d = 20 mm, L = 0.6 m)
    on two equal isotropic springs kb with dampers cb."""
    from rotorjax.fem import Bearing, Disk, Material, Rotor, ShaftSection

    mat = Material(E=E, G=E / 2.6, rho=0.0)
    return Rotor([ShaftSection(0.6, 0.02, n_elements=4)], material=mat, beam="euler-bernoulli",
                 disks=[Disk(2, 10.0, Ip=0.05, Id=0.03)],
                 bearings=[Bearing(0, kb, kb, cb, cb), Bearing(4, kb, kb, cb, cb)])


def _fe_jeffcott_closed_form(E, kb, cb, u, phi, W):
    """x phasor at the disk: the shaft's midspan stiffness ks = 48 E I / L^3 in series with the two
    supports 2 (kb + i W cb), k(W) = 1 / (1/ks + 1 / (2 (kb + i W cb))), X = u W^2 e^{i phi} / (k - m W^2)
    (the disk's tilt is uncoupled from its translation by symmetry, so Ip, Id do not enter). For a
    rigid shaft (ks -> inf) |X| = u W^2 / sqrt((k - m W^2)^2 + (c W)^2) with k = 2 kb, c = 2 cb."""
    ks = 48.0 * E * (np.pi * 0.02**4 / 64) / 0.6**3
    k = 1.0 / (1.0 / ks + 1.0 / (2.0 * (kb + 1j * W * cb)))
    return u * W**2 * np.exp(1j * phi) / (k - 10.0 * W**2)


def test_fe_unbalance_response_vs_jeffcott_closed_form():
    """Reference: the closed form above. Amplitude and phase of x and y (y = -i x, forward whirl) at the
    disk over 5..400 rad/s (through the resonance at ~141 rad/s) to 1e-10; with a nearly rigid shaft
    (E = 2e17 Pa: ks / 2 kb ~ 1e6) the textbook |x| = u W^2 / sqrt((k - m W^2)^2 + (c W)^2) to 1e-4 (the
    shaft's compliance, amplified at the resonance); the response is
    linear in u and two unbalances add; the critical speed read by critical_speeds is the closed form's
    peak to the grid's resolution."""
    from rotorjax.fem import rotor_unbalance_response

    W = np.linspace(5.0, 400.0, 80)
    u, phi = 2.0e-4, 0.7
    r = _fe_jeffcott()
    resp = rotor_unbalance_response(r, W, [(2, u, phi)], probes=[(2, "x"), (2, "y")])
    X = _fe_jeffcott_closed_form(2.0e11, 2.0e5, 40.0, u, phi, W)
    np.testing.assert_allclose(resp.phasors[:, 0], X, rtol=1e-10)
    np.testing.assert_allclose(resp.phasors[:, 1], -1j * X, rtol=1e-10)
    np.testing.assert_allclose(resp.amplitude[:, 0], np.abs(X), rtol=1e-10)
    assert np.max(np.abs(np.angle(resp.phasors[:, 0] / X))) < 1e-10
    assert resp.stable.all() and np.all(resp.max_real < 0)
    rigid = rotor_unbalance_response(_fe_jeffcott(E=2.0e17), W, [(2, u, phi)], probes=[(2, "x")],
                                     check_stability=False)
    text = u * W**2 / np.sqrt((4.0e5 - 10.0 * W**2) ** 2 + (80.0 * W) ** 2)
    np.testing.assert_allclose(rigid.amplitude[:, 0], text, rtol=1e-4)
    two = rotor_unbalance_response(r, W, [(2, u, phi), (2, 3 * u, phi)], probes=[(2, "x")], check_stability=False)
    np.testing.assert_allclose(two.phasors[:, 0], 4 * X, rtol=1e-10)
    dense = np.linspace(5.0, 400.0, 400001)
    peak = dense[np.argmax(np.abs(_fe_jeffcott_closed_form(2.0e11, 2.0e5, 40.0, u, phi, dense)))]
    (c,) = [c for c in critical_speeds(resp) if c.signal == "2.x"]
    assert abs(c.speed - peak) < W[1] - W[0]


def test_fe_unbalance_gradient_vs_finite_difference_of_the_closed_form():
    """jax.grad of |x| at the disk with respect to the bearing damping cb (through rotor_unbalance_phasors)
    equals a central difference of the closed form (1e-6)."""
    from rotorjax.fem import rotor_unbalance_phasors

    W0, u = 150.0, 2.0e-4

    def amp(cb):
        q = rotor_unbalance_phasors(_fe_jeffcott(cb=cb), jnp.array([W0]), [(2, u, 0.0)])
        return jnp.abs(q[0, 8])

    g = float(jax.grad(amp)(40.0))
    h = 1e-3
    fd = (abs(_fe_jeffcott_closed_form(2e11, 2e5, 40.0 + h, u, 0.0, W0))
          - abs(_fe_jeffcott_closed_form(2e11, 2e5, 40.0 - h, u, 0.0, W0))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-6)


def test_fe_unbalance_bad_inputs_are_refused():
    """Non-positive speeds, a bad node, a negative magnitude and a bad probe are ValueErrors naming them."""
    from rotorjax.fem import rotor_unbalance_response

    r = _fe_jeffcott()
    for speeds, unb, probes, match in (([0.0, 10.0], [(2, 1e-4, 0.0)], None, "> 0"),
                                       ([10.0], [(9, 1e-4, 0.0)], None, "out of range"),
                                       ([10.0], [(2, -1e-4, 0.0)], None, "magnitude"),
                                       ([10.0], [(2, 1e-4, float("nan"))], None, "phase"),
                                       ([10.0], [], None, "at least one"),
                                       ([10.0], [(2, 1e-4, 0.0)], [(2, "z")], "which")):
        with pytest.raises(ValueError, match=match):
            rotor_unbalance_response(r, speeds, unb, probes=probes)
