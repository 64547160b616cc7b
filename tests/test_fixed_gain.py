"""Pole placement (KNV0) against numpy eigenvalues and scipy.signal.place_poles."""

import numpy as np
import pytest
import scipy.signal

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant, mirror_unstable_poles, place_poles


@pytest.mark.parametrize("seed", range(6))
def test_place_poles_random(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    p = np.array([-1.0, -2.0, -3 + 1j, -3 - 1j, -0.5 + 4j, -0.5 - 4j])
    K = place_poles(A, B, p)
    assert K.shape == (m, n) and np.isrealobj(K)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)), np.sort_complex(p), atol=1e-8)
    # scipy places the same poles (a different but equally valid gain)
    Ks = scipy.signal.place_poles(A, B, p).gain_matrix
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ Ks)), np.sort_complex(p), atol=1e-8)


def test_single_input():
    A = np.array([[0, 1.0], [2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    K = place_poles(A, B, [-2.0, -3.0])
    # closed form: A - B K has char. poly s^2 + (1 + k2) s + (k1 - 2) = s^2 + 5 s + 6
    np.testing.assert_allclose(K, [[8.0, 4.0]], atol=1e-10)


def test_mirror_rule_of_jeff_fixed():
    p = mirror_unstable_poles([0.6 + 23j, 0.6 - 23j, -12 + 23j, -12 - 23j, 1e-7 + 5j])
    # listing order: first p -> -p (Re > 0), then tiny real parts -> 0, so 1e-7 + 5j -> -5j
    np.testing.assert_allclose(p, [-0.6 - 23j, -0.6 + 23j, -12 + 23j, -12 - 23j, -5j])


def test_jeffcott_fixed_gain_design_point():
    p = JeffcottPlant()
    A, B = p.linearise()
    spec = rotorjax.get_model("jeffcott")
    fb = spec.make_fixed_gain("thesis", p)
    ev = np.linalg.eigvals(np.asarray(A) - np.asarray(B) @ np.asarray(fb.K))
    target = mirror_unstable_poles(np.linalg.eigvals(np.asarray(A)))
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(target), atol=1e-8)
    assert rotorjax.max_real_part(ClosedLoop(p, fb), [50.0])[0] < 0


def test_uncontrollable_pole_raises():
    A = np.diag([1.0, 2.0])
    B = np.array([[1.0], [0.0]])
    with pytest.raises(ValueError):
        place_poles(A, B, [-1.0, -3.0])
