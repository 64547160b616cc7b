"""Pole placement (KNV0) and the listings' fixed-gain design.

References: numpy eigenvalues of the closed loop, the closed-form gain of a single-input system
(and scipy.signal.place_poles, whose single-input gain is unique), Eq. 5.10 typed in, and
jeff_fixed.m's mirror rule written out by hand.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant, mirror_unstable_poles, place_poles


@pytest.mark.parametrize("seed", range(6))
def test_place_poles_random(seed):
    """Reference: numpy eigenvalues of A - B K equal the requested poles (random 6 x 6, 2 inputs)."""
    rng = np.random.default_rng(seed)
    n, m = 6, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    p = np.array([-1.0, -2.0, -3 + 1j, -3 - 1j, -0.5 + 4j, -0.5 - 4j])
    K = place_poles(A, B, p)
    assert K.shape == (m, n) and np.isrealobj(K)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)), np.sort_complex(p), atol=1e-8)


def test_single_input():
    """Reference: closed form of the characteristic polynomial, and scipy.signal.place_poles (a
    single-input gain is unique, so the two must be equal)."""
    A = np.array([[0, 1.0], [2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    K = place_poles(A, B, [-2.0, -3.0])
    # closed form: A - B K has char. poly s^2 + (1 + k2) s + (k1 - 2) = s^2 + 5 s + 6
    np.testing.assert_allclose(K, [[8.0, 4.0]], atol=1e-10)
    rng = np.random.default_rng(7)
    A3, B3 = rng.normal(size=(4, 4)), rng.normal(size=(4, 1))
    poles = [-1.0, -2.0, -1.5 + 2j, -1.5 - 2j]
    np.testing.assert_allclose(place_poles(A3, B3, poles), scipy.signal.place_poles(A3, B3, poles).gain_matrix,
                               rtol=1e-7, atol=1e-9)


def test_mirror_rule_of_jeff_fixed():
    """Reference: jeff_fixed.m's rule applied by hand (p -> -p where Re p > 0, then |Re p| < 1e-5 -> 0)."""
    p = mirror_unstable_poles([0.6 + 23j, 0.6 - 23j, -12 + 23j, -12 - 23j, 1e-7 + 5j])
    np.testing.assert_allclose(p, [-0.6 - 23j, -0.6 + 23j, -12 + 23j, -12 - 23j, -5j])


def eq_5_10(p):
    """Eq. 5.10 typed in from the thesis."""
    k, c = (p.Kx + p.Ki * p.Kp) / p.m, (p.Ki * p.Kd - p.ci) / p.m
    g = p.omega * p.ci / p.m
    return np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -g, c, 0], [g, k, 0, c]])


def test_jeffcott_fixed_gain_design_point():
    """Reference: numpy eigenvalues of Eq. 5.10 typed in, mirrored by hand (Re -> -|Re|), equal
    numpy's eigenvalues of A - B K with the model's fixed gain (B = [0; I], Eq. 5.11), all stable."""
    p = JeffcottPlant()
    spec = rotorjax.get_model("jeffcott")
    fb = spec.make_fixed_gain("thesis", p)
    A = eq_5_10(p)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    ev = np.linalg.eigvals(A - B @ np.asarray(fb.K))
    open_loop = np.linalg.eigvals(A)
    assert np.max(open_loop.real) > 0.1  # supercritical: there is something to mirror
    target = -np.abs(open_loop.real) + 1j * open_loop.imag
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(target), atol=1e-8)
    assert np.max(ev.real) < 0
    assert rotorjax.max_real_part(ClosedLoop(p, fb), [50.0])[0] == pytest.approx(np.max(ev.real), abs=1e-9)


def test_uncontrollable_pole_raises():
    """Input validation (no numerical reference): an uncontrollable mode cannot be moved."""
    A = np.diag([1.0, 2.0])
    B = np.array([[1.0], [0.0]])
    with pytest.raises(ValueError, match="place_poles"):
        place_poles(A, B, [-1.0, -3.0])


# ---- the minimum-energy mirror design (the shaft's levitation gain) ------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_min_energy_mirror_vs_scipy_riccati(seed):
    """Reference: scipy.linalg.solve_continuous_are with Q = 0, R = I (its stabilising solution P,
    K = B^T P) on random 6 x 6, 2-input systems, and numpy eigenvalues of A - B K: the stable
    eigenvalues of A stay, the unstable ones are mirrored (-p)."""
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(6, 6)), rng.normal(size=(6, 2))
    w = np.linalg.eigvals(A)
    assert np.min(np.abs(w.real)) > 1e-3 and np.any(w.real > 0)
    K = rotorjax.min_energy_mirror_design(A, B)
    P = scipy.linalg.solve_continuous_are(A, B, np.zeros((6, 6)), np.eye(2))
    np.testing.assert_allclose(K, B.T @ P, atol=1e-10 * np.abs(K).max())
    target = np.where(w.real > 0, -w, w)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)), np.sort_complex(target), atol=1e-8)


def test_min_energy_mirror_keeps_axis_modes_and_is_basis_free():
    """Reference: numpy eigenvalues. Undamped modes (Re = 0) stay where they are; a change of
    state basis T gives K T (the gain is a function of the system, not of its coordinates)."""
    rng = np.random.default_rng(3)
    # two undamped oscillators (+-2j, +-5j), one unstable real pair (+-1.5), one stable pole
    A0 = scipy.linalg.block_diag([[0, 2.0], [-2.0, 0]], [[0, 5.0], [-5.0, 0]], [[0, 1.0], [2.25, 0]], [[-3.0]])
    B0 = rng.normal(size=(7, 2))
    K0 = rotorjax.min_energy_mirror_design(A0, B0)
    got = np.sort_complex(np.linalg.eigvals(A0 - B0 @ K0))
    np.testing.assert_allclose(got, np.sort_complex([2j, -2j, 5j, -5j, -1.5, -1.5, -3.0]), atol=1e-8)
    T = rng.normal(size=(7, 7))
    A1, B1 = np.linalg.solve(T, A0 @ T), np.linalg.solve(T, B0)
    np.testing.assert_allclose(rotorjax.min_energy_mirror_design(A1, B1), K0 @ T, atol=1e-8 * np.abs(K0 @ T).max())
    assert np.all(rotorjax.min_energy_mirror_design(-np.eye(3), np.ones((3, 1))) == 0.0)


def test_min_energy_mirror_bad_input():
    with pytest.raises(ValueError, match="not controllable"):
        rotorjax.min_energy_mirror_design(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]))
    with pytest.raises(ValueError, match="finite"):
        rotorjax.min_energy_mirror_design(np.array([[np.nan]]), np.ones((1, 1)))
    with pytest.raises(ValueError, match=r"\(n, n\)"):
        rotorjax.min_energy_mirror_design(np.ones((2, 3)), np.ones((2, 1)))


_KERNEL_CHILD = """
import sys, numpy as np
from rotorjax.controllers import min_energy_mirror_design, mirror_design
d = np.load(sys.argv[1])
np.savez(sys.argv[2], me=min_energy_mirror_design(d["A"], d["B"]), knv=mirror_design(d["A"], d["B"]))
"""


def test_shaft_levitation_gain_does_not_follow_the_blas_kernel(tmp_path):
    """The shaft's bare model (fe preset, 150 rad/s) designed in two processes with numpy's
    OpenBLAS forced to different kernels (OPENBLAS_CORETYPE): the KNV placement (MATLAB's
    ``place``) lands on gains that differ by percent, the minimum-energy design KF uses agrees
    to 1e-8 (where the kernel cannot be switched, the KNV gains agree too and only the
    agreement of the minimum-energy gains is checked)."""
    import os
    import subprocess
    import sys

    from rotorjax.models.flexshaft import thesis_plant

    A, B = thesis_plant("fe").bare_matrices(zeta=0.0)
    np.savez(tmp_path / "ab.npz", A=A, B=B)
    out = {}
    for kernel in ("Haswell", "Sandybridge"):
        env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
        subprocess.run([sys.executable, "-c", _KERNEL_CHILD, str(tmp_path / "ab.npz"), str(tmp_path / f"{kernel}.npz")],
                       check=True, env=env, timeout=120)
        out[kernel] = np.load(tmp_path / f"{kernel}.npz")
    scale = np.abs(out["Haswell"]["me"]).max()
    knv_spread = np.abs(out["Haswell"]["knv"] - out["Sandybridge"]["knv"]).max() / scale
    assert np.abs(out["Haswell"]["me"] - out["Sandybridge"]["me"]).max() <= 1e-8 * scale
    assert knv_spread < 1e-12 or knv_spread > 1e-3  # switched kernels: KNV's gains move by percent
