"""Pole placement (KNV0) and the listings' fixed-gain design.

References: numpy eigenvalues of the closed loop, the closed-form gain of a single-input system
(and scipy.signal.place_poles, whose single-input gain is unique), Eq. 5.10 typed in, and
jeff_fixed.m's mirror rule written out by hand.
"""

import numpy as np
import pytest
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
