"""LQG beside ADR: an LQR state feedback on a Kalman-filter estimate, designed with python-control.

The design model is the plant's linear part at its speed, ``(A, B) = plant.linearise()`` (the
plant's own levitation loop already closed, Eq. 5.10/5.11 for the Jeffcott rotor), with the
measured outputs ``y = C x``, ``C = plant.displacement_matrix()`` (the displacement signals).
The controller commands the same input ADR commands, added to the levitation loop:

    u        = -K xhat
    dxhat/dt = A xhat + B u + L (y - C xhat)

``K = R^-1 B^T P`` with ``P`` the stabilising solution of ``A^T P + P A - P B R^-1 B^T P + Q = 0``
(``control.lqr``), and ``L = S C^T V^-1`` with ``S`` that of the dual equation
``A S + S A^T - S C^T V^-1 C S + G W G^T = 0`` (``control.lqe``, ``G = B``: process noise
enters where the command does). By the separation principle the loop of plant and controller,
state ``(x, xhat)``, has the eigenvalues of ``A - B K`` and of ``A - L C`` together.

Defaults (:func:`lqg`):

- ``Q = Cd^T Cd / c^2``: the displacement signals weighted by the inverse square clearance ``c``
  (each signal's full air gap costs 1);
- ``R = I`` (n_inputs, n_inputs), in the plant's input units squared;
- ``W = I`` (n_inputs, n_inputs): process-noise intensity on the inputs' channel ``G = B``;
- ``V = (c / 100)^2 I`` (p, p): measurement noise of one hundredth of the clearance on each
  displacement signal, m^2.

The design holds at the speed it was made for: the gains do not follow a speed run-up or a sweep
of the speed (the gyroscopic and internal-damping terms of ``A`` depend on it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._linalg import mv
from ._linear import AbstractLinearController, design_model

NOISE_FRACTION = 0.01
"""Default measurement noise standard deviation as a fraction of the clearance (``V = (0.01 c)^2 I``)."""


class LQG(AbstractLinearController):
    """LQG controller (module docstring): Kalman-filter estimate ``xhat`` (n_states,) and
    ``u = -K xhat``. Build it with :meth:`design` (or :func:`lqg`).

    Parameters
    ----------
    K : (n_inputs, n_states) LQR gain.
    L : (n_states, p) Kalman gain.
    A, B, C : the design model, (n, n), (n, n_inputs), (p, n): the plant's linear part at the
        design speed and its displacement matrix. The observer runs on this model.
    """

    K: Float[Array, "m n"]
    L: Float[Array, "n p"]
    A: Float[Array, "n n"]
    B: Float[Array, "n m"]
    C: Float[Array, "p n"]

    @classmethod
    def design(cls, plant, q=None, r=None, w=None, v=None) -> "LQG":
        """:func:`lqg`."""
        return lqg(plant, q=q, r=r, w=w, v=v)

    def _check_plant(self, plant):
        n, m = self.A.shape[0], self.B.shape[1]
        if plant.n_states != n or plant.n_inputs != m or plant.displacement_matrix().shape[0] != self.C.shape[0]:
            raise ValueError(f"LQG was designed for {n} states, {m} inputs and {self.C.shape[0]} displacement "
                             f"signals; this plant has {plant.n_states}, {plant.n_inputs} and "
                             f"{plant.displacement_matrix().shape[0]}")

    def realisation(self):
        """``(A - B K - L C, L, -K, 0)``: the estimator driven by ``y`` and ``u = -K xhat``, in the
        form of :class:`rotorjax.controllers._linear.AbstractLinearController`. The loop's state
        matrix (:meth:`augmented_matrix`) is then ``[[Ap, -Bp K], [L Cp, A - B K - L C]]``; at the
        design point its eigenvalues (1/s) are those of ``A - B K`` and ``A - L C`` (separation
        principle)."""
        return (self.A - self.B @ self.K - self.L @ self.C, self.L, -self.K,
                jnp.zeros((self.K.shape[0], self.C.shape[0]), dtype=self.K.dtype))

    def step(self, t, state, x, plant, h):
        """``xhat`` after ``h`` s with ``y`` and ``u = -K xhat(t)`` held (zero-order hold: the estimator
        predicts with the command the plant receives, held over the sample, not with the
        continuous-time ``-K xhat`` of :meth:`realisation`): the
        exact solution of ``dxhat/dt = (A - L C) xhat + B u + L y`` over the sample, from the matrix
        exponential of ``[[A - L C, B u + L y], [0, 0]] h``."""
        y = plant.displacements(x)
        u = -mv(self.K, state)
        F = self.A - self.L @ self.C
        g = mv(self.B, u) + mv(self.L, y)
        n = F.shape[0]
        M = jnp.zeros((n + 1, n + 1), dtype=jnp.result_type(F, g, h))
        M = M.at[:n, :n].set(F * h).at[:n, n].set(g * h)
        E = jax.scipy.linalg.expm(M)
        return E[:n, :n] @ state + E[:n, n]


    def regulator_poles(self):
        """``eig(A - B K)`` (n,), complex, 1/s."""
        return np.linalg.eigvals(np.asarray(self.A - self.B @ self.K))

    def observer_poles(self):
        """``eig(A - L C)`` (n,), complex, 1/s."""
        return np.linalg.eigvals(np.asarray(self.A - self.L @ self.C))


def _weight(name, value, default, size):
    """``value`` as a symmetric (size, size) weight: None -> ``default``; a positive scalar -> that
    multiple of ``default``; else a symmetric positive semidefinite matrix of that shape."""
    if value is None:
        return default
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"LQG weight {name} must be finite, got {arr}")
    if arr.ndim == 0:
        if not arr > 0:
            raise ValueError(f"LQG weight {name} must be positive, got {float(arr):g}")
        return float(arr) * default
    if arr.shape != (size, size):
        raise ValueError(f"LQG weight {name} must be a scalar or a ({size}, {size}) matrix, got shape {arr.shape}")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=0.0):
        raise ValueError(f"LQG weight {name} must be symmetric")
    if np.min(np.linalg.eigvalsh(arr)) < -1e-12 * max(1.0, np.max(np.abs(arr))):
        raise ValueError(f"LQG weight {name} must be positive semidefinite")
    return arr


def lqg(plant, q=None, r=None, w=None, v=None) -> LQG:
    """Design the LQG controller of the module docstring for ``plant`` at its speed.

    Parameters
    ----------
    plant : a plant (its ``linearise()`` at t = 0, ``displacement_matrix()``, ``clearance``).
    q : state weight Q (n, n); a positive scalar multiplies the default ``Cd^T Cd / c^2`` (1/m^2).
    r : input weight R (m, m), positive definite; a scalar multiplies the default ``I``.
    w : process-noise intensity W (m, m) on ``G = B``; a scalar multiplies the default ``I``.
    v : measurement-noise intensity V (p, p), m^2, positive definite; a scalar multiplies the
        default ``(c / 100)^2 I``.

    Returns an :class:`LQG`. ``ValueError`` (one line) when python-control is missing, a weight is
    malformed, or a Riccati equation has no stabilising solution (e.g. ``(A, B)`` not stabilisable).
    """
    try:
        import control
    except ImportError:
        raise ValueError("LQG design needs python-control (pip install rotorjax[control])") from None
    A, B, C, c = design_model(plant, "LQG")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    Q = _weight("q", q, C.T @ C / c**2, n)
    R = _weight("r", r, np.eye(m), m)
    W = _weight("w", w, np.eye(m), m)
    V = _weight("v", v, (NOISE_FRACTION * c) ** 2 * np.eye(p), p)
    for name, M in (("r", R), ("v", V)):
        if np.min(np.linalg.eigvalsh(M)) <= 0:
            raise ValueError(f"LQG weight {name} must be positive definite")
    try:
        # scipy's Riccati solver whether or not slycot is installed (the same gains either way)
        K, _, _ = control.lqr(A, B, Q, R, method="scipy")
        L, _, _ = control.lqe(A, B, C, W, V, method="scipy")
    except Exception as err:  # python-control raises its own types (ControlArgument, slycot/scipy errors)
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"LQG design failed: {first}") from None
    K, L = np.asarray(K, dtype=float), np.asarray(L, dtype=float)
    for name, M in (("A - B K", A - B @ K), ("A - L C", A - L @ C)):
        if not np.max(np.linalg.eigvals(M).real) < 0:
            raise ValueError(f"LQG design failed: {name} is not stable (the plant is not stabilisable or not "
                             "detectable from its displacement signals with these weights)")
    return LQG(K=jnp.asarray(K), L=jnp.asarray(L), A=jnp.asarray(A), B=jnp.asarray(B), C=jnp.asarray(C))

