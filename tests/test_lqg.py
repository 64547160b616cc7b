"""LQG beside ADR (rotorjax.controllers._lqg): the separation principle, the Riccati gains against
scipy, a run above the Jeffcott rotor's onset speed, and the CLI."""

import json
import sys

import numpy as np
import pytest
import scipy.linalg

from rotorjax.cli import main
from rotorjax.models import get_model

control = pytest.importorskip("control")

from rotorjax import ClosedLoop, LQG, lqg, simulate  # noqa: E402


def _plant(omega=60.0, u=0.0):
    return get_model("jeffcott").make_plant(None, {"omega": omega, "u": u})


def _matrices(plant):
    A, B = (np.asarray(M) for M in plant.linearise())
    return A, B, np.asarray(plant.displacement_matrix())


def test_separation_principle_and_stability():
    """The loop of plant and LQG, ``[[A, -B K], [L C, A - B K - L C]]`` formed here from the returned
    K and L, has exactly the eigenvalues of ``A - B K`` and ``A - L C`` (separation principle), all
    in the left half plane, although the PD loop alone is unstable at 60 rad/s (ci = 60)."""
    plant = _plant()
    A, B, C = _matrices(plant)
    assert np.max(np.linalg.eigvals(A).real) > 0  # above the onset speed without LQG
    ctrl = LQG.design(plant)
    K, L = np.asarray(ctrl.K), np.asarray(ctrl.L)
    aug = np.block([[A, -B @ K], [L @ C, A - B @ K - L @ C]])
    eig = np.sort_complex(np.linalg.eigvals(aug))
    union = np.sort_complex(np.concatenate([np.linalg.eigvals(A - B @ K), np.linalg.eigvals(A - L @ C)]))
    scale = np.max(np.abs(union))
    np.testing.assert_allclose(eig, union, rtol=0, atol=1e-8 * scale)
    assert np.max(eig.real) < 0
    np.testing.assert_allclose(np.asarray(ctrl.augmented_matrix(plant)), aug, rtol=0, atol=1e-12 * np.abs(aug).max())


def test_gains_against_scipy_riccati():
    """``K = R^-1 B^T P`` and ``L = S C^T V^-1`` from scipy's continuous algebraic Riccati solver with
    the documented defaults ``Q = C^T C / c^2``, ``R = I``, ``W = I`` (G = B), ``V = (c/100)^2 I``;
    and explicit weights passed through."""
    plant = _plant()
    A, B, C = _matrices(plant)
    c = float(plant.clearance)
    Q, R = C.T @ C / c**2, np.eye(B.shape[1])
    W, V = np.eye(B.shape[1]), (0.01 * c) ** 2 * np.eye(C.shape[0])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    S = scipy.linalg.solve_continuous_are(A.T, C.T, B @ W @ B.T, V)
    ctrl = lqg(plant)
    np.testing.assert_allclose(np.asarray(ctrl.K), np.linalg.solve(R, B.T @ P), rtol=1e-8)
    np.testing.assert_allclose(np.asarray(ctrl.L), S @ C.T @ np.linalg.inv(V), rtol=1e-8)
    R2 = np.diag([2.0, 0.5])
    P2 = scipy.linalg.solve_continuous_are(A, B, 3.0 * Q, R2)
    ctrl2 = lqg(plant, q=3.0, r=R2)
    np.testing.assert_allclose(np.asarray(ctrl2.K), np.linalg.solve(R2, B.T @ P2), rtol=1e-8)


def test_run_above_onset_decays_at_the_linear_rate():
    """At 60 rad/s (above the PD loop's onset), without imbalance: the run with LQG is stable and the
    envelope's growth rate over the final second equals max Re of the separation eigenvalues
    (the slowest regulator pair) within 3 %."""
    plant = _plant()
    ctrl = lqg(plant)
    rate = float(np.max(np.concatenate([ctrl.regulator_poles(), ctrl.observer_poles()]).real))
    result = simulate(ClosedLoop(plant, ctrl), None, 1.5)
    m = result.metrics.as_dict()
    assert m["status"] == "ok" and m["verdict"] == "stable"
    assert np.isfinite(m["growth_rate"]) and m["final_amplitude"] > 1e-9
    assert m["growth_rate"] == pytest.approx(rate, rel=0.03)


def test_bad_weights_and_missing_control(monkeypatch):
    plant = _plant()
    with pytest.raises(ValueError, match="weight r must be"):
        lqg(plant, r=-1.0)
    with pytest.raises(ValueError, match=r"weight q must be a scalar or a \(4, 4\)"):
        lqg(plant, q=np.eye(3))
    with pytest.raises(ValueError, match="positive definite"):
        lqg(plant, v=np.zeros((2, 2)))
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ValueError, match=r"LQG design needs python-control \(pip install rotorjax\[control\]\)"):
        lqg(plant)


def _cli(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_simulate_lqg_stable(capsys):
    code, out, _ = _cli(capsys, ["simulate", "jeffcott", "--controller", "lqg", "--omega", "60", "--t-end", "2",
                                 "--json"])
    assert code == 0
    d = json.loads(out)
    assert d["verdict"] == "stable" and d["controller"]["controller"] == "lqg"
    assert d["controller"]["regulator_max_re"] < 0 and d["controller"]["observer_max_re"] < 0


def test_cli_refusals(capsys, monkeypatch):
    """Exit 2 with one line: an ADR weight with lqg, a sweep (one design per run), a failed design."""
    for argv, words in ((["simulate", "jeffcott", "--controller", "lqg", "--dG", "5"], "ADR setting"),
                        (["sweep", "jeffcott", "--controller", "lqg", "--omega", "40,60"], "designed at one speed")):
        code, _, err = _cli(capsys, argv)
        assert code == 2 and len(err.strip().splitlines()) == 1 and words in err, err
    monkeypatch.setitem(sys.modules, "control", None)
    code, _, err = _cli(capsys, ["simulate", "jeffcott", "--controller", "lqg", "--omega", "60"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "python-control" in err, err


def test_sampled_step_is_the_held_input_solution():
    """``LQG.step`` over h = 1 ms with ``y`` and ``u = -K xhat(t)`` held equals scipy's solve_ivp of
    ``dxhat/dt = A xhat + B u + L (y - C xhat)`` with those held values (1e-9 relative)."""
    from scipy.integrate import solve_ivp

    plant = _plant()
    A, B, C = _matrices(plant)
    ctrl = lqg(plant)
    K, L = np.asarray(ctrl.K), np.asarray(ctrl.L)
    x = np.array([0.5e-3, -1.2e-3, 0.01, 0.02])
    xhat = np.array([0.4e-3, -1.0e-3, 0.0, 0.03])
    h = 1e-3
    u, y = -K @ xhat, C @ x
    ref = solve_ivp(lambda t, z: A @ z + B @ u + L @ (y - C @ z), (0.0, h), xhat, rtol=1e-12, atol=1e-16).y[:, -1]
    got = np.asarray(ctrl.step(0.0, xhat, x, plant, h))
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
