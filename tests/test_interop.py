"""python-control export (rotorjax.to_statespace) against independent references: the Jeffcott
matrices of Eq. 5.8/5.10 typed in numpy, numpy eigenvalues, scipy's Rosenbrock-pencil zeros."""

import math
import sys

import numpy as np
import pytest
import scipy.linalg

import rotorjax
from rotorjax import scenarios

control = pytest.importorskip("control")


def test_jeffcott_plant_matrices_and_names():
    """A, B of the PD-levitated Jeffcott rotor at Omega = 80 rad/s as Eq. 5.8/5.10 give them."""
    p = rotorjax.JeffcottPlant()
    m, ci, Kx, Ki, Kp, Kd = (float(getattr(p, k)) for k in ("m", "ci", "Kx", "Ki", "Kp", "Kd"))
    W = 80.0
    k, d = (Kx + Ki * Kp) / m, (Ki * Kd - ci) / m
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -W * ci / m, d, 0], [W * ci / m, k, 0, d]])
    sys_ = rotorjax.to_statespace(p, omega=W)
    np.testing.assert_allclose(sys_.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sys_.B, [[0, 0], [0, 0], [1, 0], [0, 1]])
    np.testing.assert_allclose(sys_.C, [[1, 0, 0, 0], [0, 1, 0, 0]])
    assert sys_.input_labels == ["u0", "u1"] and sys_.output_labels == ["x", "y"]
    np.testing.assert_allclose(np.sort_complex(sys_.poles()), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-10)


def test_hub_loop_poles_and_zeros():
    """The hub's non-adaptive loop: python-control's poles vs numpy eigenvalues of rotorjax's A - B K;
    its transmission zeros from the shaft outputs (square: 2 inputs, 2 outputs) vs the finite
    generalized eigenvalues of the Rosenbrock pencil computed here with scipy."""
    loop = scenarios.get("fig6.9").build("thesis")
    full = rotorjax.to_statespace(loop)
    A = np.asarray(loop.linear_matrix())
    np.testing.assert_allclose(np.sort_complex(full.poles()), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-9)
    shaft = control.ss(full.A, full.B, full.C[:2], np.zeros((2, 2)))
    n, m = 8, 2
    P = np.block([[full.A, full.B], [full.C[:2], np.zeros((2, m))]])
    Q = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((2, n + m))]])
    w = scipy.linalg.eigvals(P, Q)
    ref = np.sort_complex(w[np.isfinite(w) & (np.abs(w) < 1e12)])
    got = np.sort_complex(shaft.zeros())
    assert len(got) == len(ref)
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-7)


def test_bad_input_and_missing_extra(monkeypatch):
    with pytest.raises(ValueError, match="plant or a ClosedLoop"):
        rotorjax.to_statespace("jeffcott")
    with pytest.raises(ValueError, match="omega"):
        rotorjax.to_statespace(rotorjax.JeffcottPlant(), omega=math.nan)
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ValueError, match=r"rotorjax\[control\]"):
        rotorjax.to_statespace(rotorjax.JeffcottPlant())
