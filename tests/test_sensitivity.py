"""Sensitivities d(metric)/d(parameter) through ETDRK4: against central differences, the closed-form
harmonic response of a linear loop (numpy), and the closed-form Jeffcott onset speed."""

import json

import jax
import numpy as np
import pytest

import rotorjax
from rotorjax import ClosedLoop, scenarios
from rotorjax.models import get_model
from rotorjax.tuning import metric_values, sensitivity


def _linear_jeffcott():
    # heavier PD damping (Kd = -20): transients decay at ~14 1/s, gone after the first 4 s
    plant = get_model("jeffcott").make_plant("thesis", {"omega": 30.0, "u": 1e-4, "Kd": -20.0})
    return ClosedLoop(plant)


def _harmonic_amplitude(plant, name, value):
    """Closed-form synchronous amplitude max_j |X_j|, X = (i w I - A)^-1 F, numpy, with Eq. 5.10's A
    typed in (the plant's parameters, ``name`` set to ``value``)."""
    q = {n: float(getattr(plant, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega", "u")}
    q[name] = float(value)
    k = (q["Kx"] + q["Ki"] * q["Kp"]) / q["m"]
    c = (q["Ki"] * q["Kd"] - q["ci"]) / q["m"]
    g = q["omega"] * q["ci"] / q["m"]
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -g, c, 0], [g, k, 0, c]])
    w = q["omega"]  # preset thesis: the forcing at Omega
    a = q["omega"] ** 2 * q["u"] / q["m"]  # force Omega^2 u, u in kg m
    F = np.array([0, 0, a, -1j * a])  # Re(F e^{iwt}) = (0, 0, a cos wt, a sin wt), Eq. 5.5
    X = np.linalg.solve(1j * w * np.eye(4) - A, F)
    return np.max(np.abs(X[:2]))


def test_sync_amplitude_and_its_derivative_match_the_harmonic_response():
    """Reference: the closed-form harmonic amplitude max |X|, X = (i w I - A)^-1 F (numpy), and its
    central differences in Kd and m; d/d ci = 0 in closed form (forward synchronous whirl)."""
    loop = _linear_jeffcott()
    assert rotorjax.max_real_part(loop, [30.0])[0] < -5.0
    names = ("Kd", "m", "ci")
    res = sensitivity(loop, "sync_amplitude", names, x0=np.zeros(4), t_end=5.0)
    amp = _harmonic_amplitude(loop.plant, "m", float(loop.plant.m))
    np.testing.assert_allclose(res.value, amp, rtol=1e-6)
    for n in ("Kd", "m"):
        v = float(getattr(loop.plant, n))
        h = 1e-4 * abs(v)  # the closed form is smooth: its central difference is exact to ~1e-8 here
        d_closed = (_harmonic_amplitude(loop.plant, n, v + h) - _harmonic_amplitude(loop.plant, n, v - h)) / (2 * h)
        np.testing.assert_allclose(res.derivatives[n], d_closed, rtol=1e-4, err_msg=n)
    # the forward synchronous whirl does not deform the rotating damper: d amplitude / d ci = 0 (closed form too)
    assert abs(res.derivatives["ci"]) < 1e-9 * amp


def test_metric_derivatives_vs_central_difference():
    """ADR loop of Figure 6.4 (thesis_code, Hp from 0): d metric / d(ci, Kd, dH) of final_amplitude,
    mean_square and objective (one run, one jitted Jacobian). Reference: central differences."""
    loop = scenarios.get("fig6.4").build("thesis_code", t_on_H=0.0)
    x0 = rotorjax.default_initial_state(loop.plant)
    names, metrics, t_end = ("ci", "Kd", "dH"), ("final_amplitude", "mean_square", "objective"), 0.5
    p0 = np.array([float(rotorjax.get_param(loop, n)) for n in names])

    def f(p):
        lp = rotorjax.set_params(loop, dict(zip(names, p)))
        return metric_values(lp, metrics, x0, t_end)

    jac = np.asarray(jax.jit(jax.jacrev(f))(p0))
    fj = jax.jit(f)
    for j, n in enumerate(names):
        h = 1e-5 * abs(p0[j])
        e = np.zeros(3)
        e[j] = h
        fd = (np.asarray(fj(p0 + e)) - np.asarray(fj(p0 - e))) / (2 * h)
        np.testing.assert_allclose(jac[:, j], fd, rtol=1e-4, err_msg=n)


def test_onset_speed_sensitivity_matches_the_closed_form():
    """Reference: Omega_th = omega_n (1 + ce/ci) and d Omega_th/d ci = -omega_n ce/ci^2 (closed form)."""
    loop = scenarios.get("fig6.4").build("thesis")
    res = sensitivity(loop, "onset_speed", "ci", omegas=np.linspace(20, 80, 13))
    p = loop.plant
    wn, ce, ci = float(p.natural_frequency), float(p.external_damping), float(p.ci)
    np.testing.assert_allclose(res.value, [wn * (1 + ce / ci)], rtol=1e-7)
    np.testing.assert_allclose(res.derivatives["ci"], [-wn * ce / ci**2], rtol=1e-5)


def test_sensitivity_bad_input():
    """Input validation (no numerical reference): each bad argument is named in the error."""
    loop = _linear_jeffcott()
    with pytest.raises(ValueError, match="unknown metric"):
        sensitivity(loop, "nope", "ci")
    with pytest.raises(ValueError, match="unknown parameter"):
        sensitivity(loop, "mean_square", "nope")
    with pytest.raises(ValueError, match="speed grid"):
        sensitivity(loop, "onset_speed", "ci")
    with pytest.raises(ValueError, match="t_end >= 1 s"):
        sensitivity(loop, "sync_amplitude", "ci", t_end=0.5)
    with pytest.raises(ValueError, match="not a scalar|unknown parameter"):
        sensitivity(loop, "mean_square", "observer_poles")


def test_cli_sensitivity(capsys):
    """Reference: the closed-form onset and d Omega_th/d ci = -omega_n ce/ci^2 for --metric onset_speed;
    the mean_square call is plumbing (names and units reach the JSON), the bad-input cases input
    validation."""
    from rotorjax.cli import main

    assert main(["sensitivity", "jeffcott", "--scenario", "fig6.4", "--preset", "thesis_code", "--param", "ci,dG",
                 "--metric", "mean_square", "--t-end", "0.1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["derivatives"]) == {"ci", "dG"} and out["value"] > 0
    assert out["parameter_units"]["ci"] == "N s/m" and out["t_end"] == 0.1
    assert main(["sensitivity", "jeffcott", "--param", "ci", "--metric", "onset_speed", "--speeds", "20:80:13",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    p = get_model("jeffcott").make_plant()
    wn, ce, ci = float(p.natural_frequency), float(p.external_damping), float(p.ci)
    np.testing.assert_allclose(out["value"], [wn * (1 + ce / ci)], rtol=1e-8)
    np.testing.assert_allclose(out["derivatives"]["ci"], [-wn * ce / ci**2], rtol=1e-6)
    assert main(["sensitivity", "jeffcott", "--param", "ci", "--metric", "onset_speed", "--speeds", "20:80:13"]) == 0
    assert "d(onset_speed)/d(ci)" in capsys.readouterr().out
    for argv, msg in ((["sensitivity", "jeffcott", "--param", "nope"], "--param"),
                      (["sensitivity", "jeffcott", "--param", "ci", "--metric", "bad"], "--metric"),
                      (["sensitivity", "jeffcott", "--param", "ci", "--metric", "onset_speed"], "speed grid")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err
