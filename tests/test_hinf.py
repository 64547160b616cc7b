"""H-infinity beside ADR (rotorjax.controllers._hinf): the weighted norm the design claims, evaluated in
numpy on a frequency grid from the weights written out here; the synchronous steady state of a run
against the phasor solution of the loop; refusals; the CLI."""

import json
import sys

import numpy as np
import pytest

from rotorjax.cli import main
from rotorjax.models import get_model

control = pytest.importorskip("control")
pytest.importorskip("slycot")

from rotorjax import ClosedLoop, HInf, hinf, simulate  # noqa: E402


def _plant(omega, u=0.0):
    return get_model("jeffcott").make_plant(None, {"omega": omega, "u": u})


def _numpy_loop(plant, ctrl):
    """(A, B, C) of the plant, the controller's realisation and the loop's state matrix
    ``[[A + B Dk C, B Ck], [Bk C, Ak]]`` (u = Ck xk + Dk y), all numpy."""
    A, B = (np.asarray(M) for M in plant.linearise())
    C = np.asarray(plant.displacement_matrix())
    Ak, Bk, Ck, Dk = (np.asarray(M) for M in (ctrl.Ak, ctrl.Bk, ctrl.Ck, ctrl.Dk))
    loop = np.block([[A + B @ Dk @ C, B @ Ck], [Bk @ C, Ak]])
    return A, B, C, (Ak, Bk, Ck, Dk), loop


@pytest.mark.parametrize("omega", [30.0, 60.0])
def test_weighted_norm_on_a_frequency_grid(omega):
    """The loop is stable (numpy eigenvalues of the block matrix), and the largest singular value of
    ``[W1 S; W2 K S]`` over a dense grid, with ``S = (I - G K)^-1``, ``G = C (jw - A)^-1 B``,
    ``K = Ck (jw - Ak)^-1 Bk + Dk``, ``W1 = (1/M)(s^2 + 2 Omega s + Omega^2)/(s^2 + 2 (r/M) Omega s +
    Omega^2)`` with ``M = 2``, ``r = 0.01`` and ``W2 = 0.1 c / u_ref`` (0.1 on the command in units of
    ``u_ref = c / sigma_max(C (-A)^-1 B)`` per displacement in units of the clearance ``c``; the
    documented defaults written out here), lies within 3 % below the returned gamma and not above
    it. Hence ``|S| <= gamma M`` everywhere and ``|S(j Omega)| <= gamma r``. At 60 rad/s the plant's own
    loop is unstable (ci = 60 N s/m above its onset)."""
    plant = _plant(omega)
    ctrl = hinf(plant)
    A, B, C, (Ak, Bk, Ck, Dk), loop = _numpy_loop(plant, ctrl)
    assert np.max(np.linalg.eigvals(loop).real) < 0
    c = float(plant.clearance)
    u_ref = c / np.linalg.svd(C @ np.linalg.solve(-A, B), compute_uv=False)[0]
    assert float(ctrl.u_ref) == pytest.approx(u_ref, rel=1e-12)
    M, r, e = 2.0, 0.01, 0.1
    grid = np.unique(np.concatenate([np.logspace(-1, 4, 3000), omega * np.linspace(0.9, 1.1, 2001)]))
    worst, s_peak = 0.0, 0.0
    for w in grid:
        s = 1j * w
        G = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B)
        K = Ck @ np.linalg.solve(s * np.eye(Ak.shape[0]) - Ak, Bk) + Dk
        S = np.linalg.inv(np.eye(2) - G @ K)
        w1 = (s**2 + 2 * omega * s + omega**2) / M / (s**2 + 2 * (r / M) * omega * s + omega**2)
        T = np.vstack([w1 * S, (e * c / u_ref) * K @ S])
        worst = max(worst, np.linalg.svd(T, compute_uv=False)[0])
        s_peak = max(s_peak, np.linalg.svd(S, compute_uv=False)[0])
    gamma = float(ctrl.gamma)
    assert 0.97 * gamma <= worst <= gamma * (1 + 1e-9)
    assert s_peak <= gamma * M
    G = C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, B)
    K = Ck @ np.linalg.solve(1j * omega * np.eye(Ak.shape[0]) - Ak, Bk) + Dk
    assert np.linalg.svd(np.linalg.inv(np.eye(2) - G @ K), compute_uv=False)[0] <= gamma * r


def test_synchronous_steady_state_equals_the_phasor_solution():
    """From rest with an imbalance u = 1e-5 kg m at 30 rad/s: the displacements of the last 0.4 s of an
    8 s run equal ``Re(X e^{j Omega t})`` with ``X = (j Omega I - A_loop)^-1 F`` from the numpy loop
    matrix and the forcing ``Omega^2 u / m (cos, sin)(Omega t)`` on the velocity states written out
    here (within 1e-4 of the amplitude), and the amplitude is below the plant's own by the factor
    of the synchronous sensitivity bound gamma r."""
    omega, u = 30.0, 1e-5
    plant = _plant(omega, u)
    ctrl = hinf(plant)
    A, B, C, _, loop = _numpy_loop(plant, ctrl)
    n = loop.shape[0]
    a = omega**2 * u / float(plant.m)
    F = np.zeros(n, complex)
    F[2], F[3] = a, -1j * a
    X = np.linalg.solve(1j * omega * np.eye(n) - loop, F)
    result = simulate(ClosedLoop(plant, ctrl), np.zeros(4), 8.0)
    ts, ys = np.asarray(result.ts), np.asarray(result.displacements)
    tail = ts > 7.6
    ref = np.real(X[None, :2] * np.exp(1j * omega * ts[tail])[:, None])
    amp = np.max(np.abs(X[:2]))
    np.testing.assert_allclose(ys[tail], ref, rtol=0, atol=1e-4 * amp)
    own = np.linalg.solve(1j * omega * np.eye(4) - A, F[:4])
    assert amp <= float(ctrl.gamma) * 0.01 * np.max(np.abs(own[:2])) * 1.01


def test_refusals():
    """Out-of-range weights, a missing slycot, and a periodic plant each give one ValueError."""
    plant = _plant(30.0)
    for kwargs, words in (({"peak": -1.0}, "peak"), ({"rejection": 3.0}, "smaller than peak"),
                          ({"effort": float("nan")}, "effort"), ({"tol": 0.7}, "tol")):
        with pytest.raises(ValueError, match=words):
            hinf(plant, **kwargs)
    aniso = get_model("flexhub").make_plant(None, {"omega": 100.0, "form": "anisotropic"})
    if aniso.period() is not None:
        with pytest.raises(ValueError, match="time-invariant"):
            HInf.design(aniso)


def test_missing_slycot(monkeypatch):
    monkeypatch.setitem(sys.modules, "slycot", None)
    with pytest.raises(ValueError, match="slycot"):
        hinf(_plant(30.0))


def test_cli_simulate_and_sweep_refusal(capsys):
    """``simulate --controller hinf --json`` above the onset: stable, with gamma and the loop's max Re
    eig in the controller block; ``sweep --controller hinf`` is refused in one line (exit 2)."""
    code = main(["simulate", "jeffcott", "--controller", "hinf", "--omega", "60", "--t-end", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["verdict"] == "stable"
    assert out["controller"]["controller"] == "hinf" and out["controller"]["loop_max_re"] < 0
    assert out["controller"]["gamma"] > 0
    assert main(["sweep", "jeffcott", "--controller", "hinf", "--omega", "30,60", "--t-end", "1"]) == 2
    assert "designed at one speed" in capsys.readouterr().err


def test_sampled_step_is_the_zero_order_hold_discretisation():
    """``step`` over h = 1 ms with the measurement held equals ``Ad xk + Bd y`` of scipy's
    ``cont2discrete`` (zero-order hold) of ``(Ak, Bk)``."""
    import jax.numpy as jnp
    import scipy.signal

    plant = _plant(60.0)
    ctrl = hinf(plant)
    Ak, Bk = np.asarray(ctrl.Ak), np.asarray(ctrl.Bk)
    h = 1e-3
    Ad, Bd, *_ = scipy.signal.cont2discrete((Ak, Bk, np.eye(Ak.shape[0]), np.zeros_like(Bk)), h, method="zoh")
    rng = np.random.default_rng(3)
    xk = rng.normal(size=Ak.shape[0]) * 1e-4
    x = np.concatenate([rng.normal(size=2) * 1e-4, np.zeros(2)])
    got = np.asarray(ctrl.step(0.0, jnp.asarray(xk), jnp.asarray(x), plant, h))
    ref = Ad @ xk + Bd @ x[:2]
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_stability_margin_on_the_flexible_shaft(capsys):
    """The flexible shaft at 300 rad/s has modes on the imaginary axis (numpy: max |Re eig(A)| < 1e-9 of
    them): without a margin the design is refused with a hint; with ``margin = 0.5`` every pole of
    the loop (numpy eigenvalues of the block matrix) lies left of -0.5 1/s. The CLI refuses
    ``--stability-margin`` with a controller other than hinf."""
    plant = get_model("flexshaft").make_plant(None, {"omega": 300.0})
    A = np.asarray(plant.linearise()[0])
    assert np.min(np.abs(np.linalg.eigvals(A).real)) < 1e-9 * np.max(np.abs(np.linalg.eigvals(A)))
    with pytest.raises(ValueError, match="stability margin"):
        hinf(plant)
    ctrl = hinf(plant, margin=0.5)
    *_, loop = _numpy_loop(plant, ctrl)
    assert np.max(np.linalg.eigvals(loop).real) < -0.5
    with pytest.raises(ValueError, match="margin"):
        hinf(plant, margin=-1.0)
    assert main(["simulate", "jeffcott", "--controller", "lqg", "--stability-margin", "1", "--t-end", "1"]) == 2
    assert "--stability-margin applies to --controller hinf only" in capsys.readouterr().err
