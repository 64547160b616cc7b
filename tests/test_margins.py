"""ISO 14839-3 sensitivity margins (rotorjax.margins, `rotorjax margins`) against the Jeffcott rotor's
closed-form S = 1 / (1 + P K) and python-control's feedback of the plants' bare models."""

import json

import numpy as np
import pytest

import rotorjax
from rotorjax.cli import main
from rotorjax.margins import iso_zone, sensitivity_margins
from rotorjax.models import get_model
from rotorjax.params import set_params

FREQS = np.geomspace(1.0, 1.0e4, 400)


def _jeffcott_S(plant, omega, w):
    """Diagonal of the 2 x 2 sensitivity of the PD-levitated rotor (Eq. 5.3-5.7), written in z = x + i y.

    m z'' + ci z' - i Omega ci z = Kx z + Ki ic: the forward (z) and backward (z-bar) plants are
    P+-(s) = Ki / (m s^2 + ci s -+ i Omega ci - Kx); the levitation law ic = Kp z + Kd z' is, as negative
    feedback, K(s) = -(Kp + Kd s). S+- = 1 / (1 + P+- K), and for the real x axis S_xx = (S+ + S-) / 2."""
    m, ci, Kx, Ki, Kp, Kd = (float(getattr(plant, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd"))
    s = 1j * np.asarray(w)
    K = -(Kp + Kd * s)
    Pf = Ki / (m * s**2 + ci * s - 1j * omega * ci - Kx)
    Pb = Ki / (m * s**2 + ci * s + 1j * omega * ci - Kx)
    return 0.5 * (1.0 / (1.0 + Pf * K) + 1.0 / (1.0 + Pb * K))


def test_jeffcott_sensitivity_vs_closed_form():
    plant = rotorjax.JeffcottPlant()
    speeds = np.array([0.0, 20.0, 40.0, 60.0])
    r = sensitivity_margins(rotorjax.ClosedLoop(plant), speeds, FREQS)
    assert r.labels == ("x", "y")
    for i, om in enumerate(speeds):
        ref = 20 * np.log10(np.abs(_jeffcott_S(plant, om, FREQS)))
        np.testing.assert_allclose(r.magnitude_db[i, :, 0], ref, atol=1e-9)
        np.testing.assert_allclose(r.magnitude_db[i, :, 1], ref, atol=1e-9)
    onset = float(plant.onset_speed_closed_form())
    np.testing.assert_array_equal(r.stable, speeds < onset)
    # the peak and its zone where stable; none (NaN, "unstable") above the onset
    ref0 = 20 * np.log10(np.abs(_jeffcott_S(plant, 0.0, FREQS)))
    assert r.peak_db[0, 0] == pytest.approx(ref0.max(), abs=1e-9)
    assert r.peak_frequency[0, 0] == FREQS[np.argmax(ref0)]
    assert r.zone[0] == [iso_zone(ref0.max())] * 2
    assert np.all(np.isnan(r.peak_db[3])) and r.zone[3] == ["unstable", "unstable"]


def test_jeffcott_at_rest_is_the_siso_loop():
    """At Omega = 0 the axes decouple: S = 1 / (1 + P K), P = Ki / (m s^2 + ci s - Kx) (ci acts as damping
    on the whirl alone, not at rest: at Omega = 0 both P+- reduce to this)."""
    plant = rotorjax.JeffcottPlant()
    r = sensitivity_margins(rotorjax.ClosedLoop(plant), [0.0], FREQS)
    s = 1j * FREQS
    S = 1.0 / (1.0 - float(plant.Ki) * (plant.Kp + plant.Kd * s) / (10.0 * s**2 + 60.0 * s - float(plant.Kx)))
    np.testing.assert_allclose(10 ** (r.magnitude_db[0, :, 0] / 20), np.abs(S), rtol=1e-9)


def _control_diag(A, B, K, w):
    """Diagonal of (I + L)^-1, L = K (sI - A)^-1 B, by python-control's feedback."""
    control = pytest.importorskip("control")
    L = control.ss(A, B, K, np.zeros((K.shape[0], B.shape[1])))
    eye = control.ss([], [], [], np.eye(K.shape[0]))
    S = control.feedback(eye, L, sign=-1)
    return np.array([np.diag(np.asarray(S(1j * wk)).reshape(K.shape[0], K.shape[0])) for wk in w])


def test_flexshaft_per_bearing_axis_vs_python_control():
    plant = get_model("flexshaft").make_plant(None, {"zeta": 0.002})
    A0, B0 = plant.bare_matrices()  # the plant without its levitation feedback (its own method)
    A_P, B_P, K_P, _ = (np.asarray(v) if i < 3 else v for i, v in enumerate(plant.levitation_loop()))
    scale = np.abs(A0).max()
    np.testing.assert_allclose(A_P, A0, atol=1e-12 * scale)
    np.testing.assert_allclose(A_P - B_P @ K_P, np.asarray(plant.linearise()[0]), atol=1e-12 * scale)
    w = np.geomspace(5.0, 5.0e3, 60)
    ref = _control_diag(A0, B0, np.asarray(plant.KF), w)
    r = sensitivity_margins(rotorjax.ClosedLoop(plant), [float(plant.omega)], w)
    assert r.labels == ("x_b1", "y_b1", "x_b2", "y_b2")
    np.testing.assert_allclose(r.magnitude_db[0], 20 * np.log10(np.abs(ref)), atol=1e-6)


def test_flexhub_vs_python_control():
    plant = get_model("flexhub").make_plant(None, {})
    omega = 40.0
    bare = set_params(rotorjax.ClosedLoop(plant), {"Kp": 0.0, "Kd": 0.0, "omega": omega}).plant
    A0, B_u = (np.asarray(M) for M in bare.linearise())
    B_i = -B_u  # the coil current is ic - u (Eq. 5.49): the PD current enters as -B_u
    K = np.zeros((2, 8))
    K[0, 0] = K[1, 1] = -float(plant.Kp)
    K[0, 4] = K[1, 5] = -float(plant.Kd)
    w = np.geomspace(2.0, 2.0e3, 50)
    ref = _control_diag(A0, B_i, K, w)
    r = sensitivity_margins(rotorjax.ClosedLoop(plant), [omega], w)
    np.testing.assert_allclose(r.magnitude_db[0], 20 * np.log10(np.abs(ref)), atol=1e-8)


def test_iso_zone_boundaries():
    assert [iso_zone(v) for v in (0.0, 9.49, 9.5, 11.99, 12.0, 13.99, 14.0, 30.0)] == \
        ["A", "A", "B", "B", "C", "C", "D", "D"]
    assert iso_zone(float("nan")) == "unstable" and iso_zone(None) == "unstable"


def test_bad_inputs_are_refused():
    loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant())
    with pytest.raises(ValueError, match="frequency grid"):
        sensitivity_margins(loop, [10.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="ascending"):
        sensitivity_margins(loop, [10.0], [2.0, 1.0])
    hub = get_model("flexhub").make_plant(None, {"form": "anisotropic", "dkH": 100.0})
    with pytest.raises(ValueError, match="time-periodic"):
        sensitivity_margins(rotorjax.ClosedLoop(hub), [10.0])
    # a retainer clear of the rotor at rest leaves the levitation loop as it is (the capability is forwarded)
    wrapped = rotorjax.Retainer(rotorjax.JeffcottPlant())
    np.testing.assert_array_equal(sensitivity_margins(rotorjax.ClosedLoop(wrapped), [10.0]).peak_db,
                                  sensitivity_margins(loop, [10.0]).peak_db)


def _cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_and_plot(capsys, tmp_path):
    png = tmp_path / "s.png"
    code, out, _ = _cli(capsys, "margins", "jeffcott", "--omega", "0,20,60", "--freq", "1:1e4:400", "--json",
                        "--plot", str(png))
    assert code == 0
    d = json.loads(out)
    assert d["axes"] == ["x", "y"] and d["stable"] == [True, True, False]
    ref = 20 * np.log10(np.abs(_jeffcott_S(rotorjax.JeffcottPlant(), 20.0, FREQS)))
    assert d["sensitivity_peak"][1][0] == pytest.approx(ref.max(), abs=1e-9)
    assert d["peak_frequency"][1][0] == pytest.approx(FREQS[np.argmax(ref)])
    assert d["zone"][1] == [iso_zone(ref.max())] * 2
    assert d["sensitivity_peak"][2] is None and d["peak_frequency"][2] is None and d["zone"][2] == ["unstable"] * 2
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv,needle", [
    (["margins", "jeffcott", "--omega", "10", "--freq", "0:10:5"], "--freq"),
    (["margins", "jeffcott", "--omega", "10", "--freq", "1:10"], "--freq"),
    (["margins", "jeffcott", "--omega", "10", "--set", "form=anisotropic"], "form"),
])
def test_cli_errors_are_one_line(capsys, argv, needle):
    code, _, err = _cli(capsys, *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_an_added_static_feedback_stays_closed():
    """A StateFeedback adding the damping c (u = -(c/m) x', an acceleration, Eq. 5.11) is part of the
    rest of the loop: the closed form with ci + c in place of ci in the plants' s-term."""
    c = 40.0
    plant = rotorjax.JeffcottPlant()
    K = np.zeros((2, 4))
    K[0, 2] = K[1, 3] = c / 10.0
    loop = rotorjax.ClosedLoop(plant, rotorjax.StateFeedback(K=K))
    om = 30.0
    r = sensitivity_margins(loop, [om], FREQS)
    m, ci, Kx, Ki, Kp, Kd = (float(getattr(plant, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd"))
    s = 1j * FREQS
    Kpd = -(Kp + Kd * s)
    S = 0.5 * sum(1.0 / (1.0 + Ki / (m * s**2 + (ci + c) * s - sign * 1j * om * ci - Kx) * Kpd) for sign in (1, -1))
    np.testing.assert_allclose(r.magnitude_db[0, :, 0], 20 * np.log10(np.abs(S)), atol=1e-9)


@pytest.mark.parametrize("overrides", [{}, {"internal_damping": "hysteretic", "eta": 0.05},
                                       {"bearing": "nonlinear"}])
def test_levitation_split_rebuilds_the_linear_part(overrides):
    """A_P - B_P K_P is the plant's linear part, and A_P is the plant linearised with Kp = Kd = 0 (where the
    rotor's model does not itself depend on Kp: the hysteretic arms are fitted at omega_n)."""
    for model in ("jeffcott", "flexhub"):
        if model == "flexhub" and "internal_damping" in overrides:
            continue
        plant = get_model(model).make_plant(None, overrides)
        A_P, B_P, K_P, labels = (np.asarray(v) if i < 3 else v for i, v in enumerate(plant.levitation_loop()))
        A = np.asarray(plant.linearise()[0])
        np.testing.assert_allclose(A_P - B_P @ K_P, A, atol=1e-9 * np.abs(A).max())
        if "internal_damping" not in overrides:  # the Maxwell arms are fitted at omega_n, which needs Kp
            bare = set_params(rotorjax.ClosedLoop(plant), {"Kp": 0.0, "Kd": 0.0}, validate=False).plant
            np.testing.assert_allclose(A_P, np.asarray(bare.linearise()[0]), atol=1e-9 * np.abs(A).max())
        assert len(labels) == B_P.shape[1] == K_P.shape[0]
