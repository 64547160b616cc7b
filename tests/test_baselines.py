"""The synchronous baselines (unbalance force rejection, the notch on the current, unbalance compensation)
against closed forms of their steady states, their low-speed instability and its fix, and the CLI.

References (independent of the code under test):
- steady states from the Jeffcott rotor's equations (Eq. 5.3-5.7) on paper: in ``z = x + i y`` the
  synchronous forward whirl ``z = Z e^{i w t}`` makes the internal damping vanish
  (``z' - i w z = 0``), so ``-m w^2 Z = F + u w^2`` with ``F`` the bearing force phasor.
  Force-free ``F = 0``: ``|Z| = u / m``, current ``Kx |Z| / Ki``. Notch ``I = 0``: ``F = Kx Z``,
  ``|Z| = u w^2 / (m w^2 + Kx)``. Compensation ``Z = 0``: ``F = Ki I = -u w^2``, ``|I| = u w^2 / Ki``.
- stability from this file's own numpy state matrix of the plant (Eq. 5.10) and of the law written
  as a filter, compared with the time domain.
"""

import json

import numpy as np
import pytest

import rotorjax as rj
from rotorjax.cli import main
from rotorjax.controllers import make_baseline
from rotorjax.controllers._synchronous import total_control_current
from rotorjax.metrics import synchronous_amplitude

U = 2e-3  # kg m: eccentricity 0.2 mm at m = 10 kg, inside the 2 mm gap


def _closed_forms(p, w):
    m, Kx, Ki = float(p.m), float(p.Kx), float(p.Ki)
    e = U / m
    return {"ufrc": (e, Kx * e / Ki), "notch": (U * w**2 / (m * w**2 + Kx), 0.0), "compensate": (0.0, U * w**2 / Ki)}


def _run(name, w, gain=1.0, learning="sensitivity", t_end=12.0):
    p = rj.JeffcottPlant(omega=w, u=U)
    loop = rj.ClosedLoop(p, make_baseline(name, gain, learning))
    c = loop.controller.prepare(p)

    def current(t, x, cs):
        return total_control_current(p, x, c.output(t, cs, x, p))

    sol = rj.ETDRK4(dt=2.5e-4, stop_at_clearance=False).run(loop, np.zeros(4), t_end, save_series=True,
                                                              outputs=current)
    ts = np.arange(np.asarray(sol.outputs).shape[0]) * 2.5e-4
    valid = np.ones(ts.shape, bool)
    return p, sol, synchronous_amplitude(ts, sol.outputs, valid, w, t_end)


@pytest.mark.parametrize("name", ["ufrc", "notch", "compensate"])
def test_steady_state_vs_closed_form(name):
    """Time domain to steady state (12 s at g = 1/s: the synchronous error decays as exp(-g t)) against
    the closed forms of the module docstring, 1e-3 relative."""
    w = 30.0
    p, sol, current = _run(name, w)
    x_ref, i_ref = _closed_forms(p, w)[name]
    scale_x, scale_i = U / float(p.m), float(p.Kx) * U / float(p.m) / float(p.Ki)
    assert sol.metrics.verdict == "stable"
    np.testing.assert_allclose(float(sol.metrics.sync_amplitude), x_ref, rtol=1e-3, atol=1e-3 * scale_x)
    np.testing.assert_allclose(current, i_ref, rtol=1e-3, atol=1e-3 * scale_i)


def _jeffcott_A(p):
    """Eq. 5.10 written out: q = (x, y, x', y'), PD inside, B = [0; I] (acceleration input)."""
    m, ci, Kx, Ki, Kp, Kd, W = (float(getattr(p, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega"))
    k, c = (Kx + Ki * Kp) / m, (Ki * Kd - ci) / m
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -W * ci / m, c, 0], [W * ci / m, k, 0, c]])
    return A, np.vstack([np.zeros((2, 2)), np.eye(2)])


def _signal(p, name):
    """``s = Cs q + Ds u`` from the equations: current i = Kp x + Kd x' + m u / Ki; force / Ki = i + Kx x / Ki."""
    m, Kx, Ki, Kp, Kd = (float(getattr(p, n)) for n in ("m", "Kx", "Ki", "Kp", "Kd"))
    I = np.eye(2)
    Ci, Di = np.hstack([Kp * I, Kd * I]), m / Ki * I
    if name == "notch":
        return Ci, Di
    if name == "ufrc":
        return Ci + np.hstack([Kx / Ki * I, 0 * I]), Di
    return np.hstack([I, 0 * I]), 0 * I


def _max_real_part(p, name, gain, learning):
    """Spectral abscissa of the loop with the law as its filter ``u = -2 g (Mr v - w Mi w_f)``,
    ``w_f'' + w^2 w_f = s`` (numpy, from the equations)."""
    A, B = _jeffcott_A(p)
    Cs, Ds = _signal(p, name)
    w = float(p.omega)
    T = Cs @ np.linalg.solve(1j * w * np.eye(4) - A, B) + Ds
    M = np.linalg.inv(T) if learning == "sensitivity" else np.eye(2) / np.linalg.norm(T, 2)
    Kw, Kv = 2 * gain * w * M.imag, -2 * gain * M.real
    Z2, I2 = np.zeros((2, 2)), np.eye(2)
    big = np.block([[A, B @ Kw, B @ Kv], [np.zeros((2, 4)), Z2, I2], [Cs, -w**2 * I2 + Ds @ Kw, Ds @ Kv]])
    return np.linalg.eigvals(big).real.max()


@pytest.mark.parametrize("name", ["ufrc", "notch"])
def test_low_speed_instability_and_its_fix(name):
    """Below the critical speed (omega_n = 23.5 rad/s) the plain law (no phase correction) is unstable
    for force rejection and the notch whatever the gain; the inverse-sensitivity direction is stable.
    The numpy spectral abscissa agrees with the controller's own linear form and with the time domain."""
    w, g = 10.0, 0.3
    p = rj.JeffcottPlant(omega=w, u=U)
    for learning, sign in (("plain", 1), ("sensitivity", -1)):
        ref = _max_real_part(p, name, g, learning)
        assert sign * ref > 0.05
        own = np.linalg.eigvals(np.asarray(make_baseline(name, g, learning).augmented_matrix(p))).real.max()
        np.testing.assert_allclose(own, ref, rtol=1e-6)
    for learning in ("plain", 0.1), ("sensitivity", 0.3):
        assert _max_real_part(p, name, learning[1], learning[0]) * (1 if learning[0] == "plain" else -1) > 0
    _, plain, _ = _run(name, w, g, "plain", t_end=12.0)
    _, fixed, _ = _run(name, w, g, "sensitivity", t_end=12.0)
    assert plain.metrics.verdict == "unstable" and float(plain.metrics.growth_rate) > 0.1
    assert fixed.metrics.verdict == "stable"


def test_compensation_plain_is_unstable_above_the_critical_speed():
    p = rj.JeffcottPlant(omega=35.0, u=U)
    assert _max_real_part(p, "compensate", 0.3, "plain") > 0.05
    assert _max_real_part(p, "compensate", 0.3, "sensitivity") < -0.05


def test_synchronous_amplitude_of_a_sinusoid_over_whole_revolutions():
    w, T = 7.3, 3.0
    ts = np.linspace(0, T, 6001)
    sig = np.stack([0.4 * np.cos(w * ts + 0.3) + 0.1, 0.25 * np.sin(w * ts)], axis=1)
    assert synchronous_amplitude(ts, sig, np.ones_like(ts, bool), w, T) == pytest.approx(0.4, rel=1e-12)
    assert synchronous_amplitude(ts, sig, np.ones_like(ts, bool), 0.0, T) is None
    assert synchronous_amplitude(ts[:10], sig[:10], np.ones(10, bool), w, ts[9]) is None  # under one revolution


def test_bad_names_and_gains():
    with pytest.raises(ValueError, match="did you mean 'ufrc'"):
        make_baseline("ufr")
    with pytest.raises(ValueError, match="gain"):
        make_baseline("notch", -1.0)
    with pytest.raises(ValueError, match="learning"):
        make_baseline("notch", 1.0, "phase")
    with pytest.raises(ValueError, match="synchronous frequency > 0"):
        rj.ClosedLoop(rj.JeffcottPlant(omega=0.0), make_baseline("ufrc")).initial_state(np.zeros(4))
    with pytest.raises(ValueError, match="negative stiffness"):
        rj.ClosedLoop(rj.get_model("flexhub").make_plant(), make_baseline("ufrc")).initial_state(
            np.zeros(rj.get_model("flexhub").make_plant().n_states))


def _cli(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_simulate_sync_current_and_refusals(capsys):
    """``sync_current`` in the JSON of a baseline run (the force-free closed form) and of an ADR run; null
    for a run stopped at the gap; exit 2 for an ADR weight given to a baseline."""
    code, out, _ = _cli(capsys, ["simulate", "jeffcott", "--controller", "ufrc", "--omega", "30", "--imbalance", "2e-3",
                                 "--x0", "0,0", "--t-end", "10", "--json"])
    assert code == 0
    d = json.loads(out)
    p = rj.JeffcottPlant()
    assert d["controller"] == {"controller": "ufrc", "sync_gain": 1.0, "learning": "sensitivity"}
    np.testing.assert_allclose(d["sync_current"], float(p.Kx) * U / 10.0 / float(p.Ki), rtol=1e-3)
    code, out, _ = _cli(capsys, ["simulate", "jeffcott", "--omega", "30", "--imbalance", "2e-3", "--t-end", "2",
                                 "--json"])
    d = json.loads(out)
    assert code == 0 and d["controller"]["controller"] == "adr" and d["sync_current"] > 0
    code, out, _ = _cli(capsys, ["simulate", "jeffcott", "--controller", "ufrc", "--omega", "30", "--imbalance", "0.05",
                                 "--t-end", "3", "--json"])  # eccentricity 5 mm: force-free rotation reaches the gap
    d = json.loads(out)
    assert code == 0 and d["status"] == "reached_gap" and d["sync_current"] is None
    code, _, err = _cli(capsys, ["simulate", "jeffcott", "--controller", "notch", "--dG", "5"])
    assert code == 2 and "ADR setting" in err and "Traceback" not in err


def test_cli_compare_grid_and_unknown_controller(capsys):
    code, out, _ = _cli(capsys, ["compare", "jeffcott", "--controllers", "notch,compensate,none", "--omega", "20,30",
                                 "--imbalance", "2e-3", "--t-end", "2", "--json"])
    assert code == 0
    d = json.loads(out)
    assert [(r["controller"], r["omega"]) for r in d["rows"]] == [
        (c, w) for c in ("notch", "compensate", "none") for w in (20.0, 30.0)]
    for r in d["rows"]:
        assert set(r) >= {"sync_amplitude", "sync_current", "growth_rate", "margin", "verdict"}
        assert r["margin"] > 0  # all these loops are linear and stable at 20 and 30 rad/s
    code, _, err = _cli(capsys, ["compare", "jeffcott", "--controllers", "adr,ufcr"])
    assert code == 2 and "did you mean 'ufrc'" in err
