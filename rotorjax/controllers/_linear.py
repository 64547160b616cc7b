"""Linear time-invariant output feedback on the displacement signals: the shared form of LQG and H-infinity.

A controller of this kind has a realisation ``(Ak, Bk, Ck, Dk)`` acting on the measured displacement
signals ``y = plant.displacements(x)`` (m), in positive-feedback form:

    dxk/dt = Ak xk + Bk y
    u      = Ck xk + Dk y

with ``xk`` (nk,) its state and ``u`` (n_inputs,) the command added to the plant's own loop (the
input ADR commands). With the plant's linear part ``(Ap, Bp) = plant.linearise()`` and
``Cp = plant.displacement_matrix()`` the loop of plant and controller, state ``(x, xk)``, has the
state matrix

    [[Ap + Bp Dk Cp, Bp Ck],
     [Bk Cp,         Ak   ]]

(:meth:`AbstractLinearController.augmented_matrix`).
"""

from __future__ import annotations

import abc

import jax
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer

from .._linalg import mv
from ._base import AbstractController


class AbstractLinearController(AbstractController):
    """LTI output feedback on the displacement signals (module docstring). A subclass gives its
    realisation by :meth:`realisation`; this base provides the law, its exact sampled step and the
    loop's state matrix."""

    @abc.abstractmethod
    def realisation(self):
        """``(Ak, Bk, Ck, Dk)``: shapes (nk, nk), (nk, p), (n_inputs, nk), (n_inputs, p); ``y`` in m,
        ``u`` in the plant's input units."""

    def _check_plant(self, plant):
        _, Bk, Ck, _ = self.realisation()
        p, m = Bk.shape[1], Ck.shape[0]
        if plant.n_inputs != m or plant.displacement_matrix().shape[0] != p:
            raise ValueError(f"{type(self).__name__} was designed for {m} inputs and {p} displacement signals; "
                             f"this plant has {plant.n_inputs} and {plant.displacement_matrix().shape[0]}")

    def init_state(self, plant):
        """``xk(0) = 0`` (nk,): the controller starts at rest."""
        self._check_plant(plant)
        return jnp.zeros(self.realisation()[0].shape[0])

    def output(self, t, state, x, plant):
        """``u = Ck xk + Dk y``, shape (n_inputs,)."""
        _, _, Ck, Dk = self.realisation()
        return mv(Ck, state) + mv(Dk, plant.displacements(x))

    def rates(self, t, state, x, plant):
        """``Ak xk + Bk y``, shape (nk,)."""
        Ak, Bk, _, _ = self.realisation()
        return mv(Ak, state) + mv(Bk, plant.displacements(x))

    def step(self, t, state, x, plant, h):
        """``xk`` after ``h`` s with ``y`` held (zero-order hold): the exact solution of
        ``dxk/dt = Ak xk + Bk y`` over the sample, from the matrix exponential of
        ``[[Ak, Bk y], [0, 0]] h``."""
        Ak, Bk, _, _ = self.realisation()
        g = mv(Bk, plant.displacements(x))
        n = Ak.shape[0]
        M = jnp.zeros((n + 1, n + 1), dtype=jnp.result_type(Ak, g, h))
        M = M.at[:n, :n].set(Ak * h).at[:n, n].set(g * h)
        E = jax.scipy.linalg.expm(M)
        return E[:n, :n] @ state + E[:n, n]

    def feedback_matrix(self, plant):
        """None: the law is dynamic (:meth:`augmented_matrix` is its linear form)."""
        return None

    def augmented_matrix(self, plant):
        """State matrix (n + nk, n + nk) of plant and controller, state ``(x, xk)``
        (module docstring), 1/s."""
        Ak, Bk, Ck, Dk = self.realisation()
        Ap, Bp = plant.linearise()
        Cp = plant.displacement_matrix()
        top = jnp.concatenate([Ap + Bp @ Dk @ Cp, Bp @ Ck], axis=1)
        bot = jnp.concatenate([Bk @ Cp, Ak], axis=1)
        return jnp.concatenate([top, bot], axis=0)


def design_model(plant, what: str):
    """``(A, B, C, c)`` as numpy arrays for a controller design on ``plant`` at its speed:
    ``(A, B) = plant.linearise()``, ``C = plant.displacement_matrix()`` and the clearance ``c`` (m).
    ValueError (one line, ``what`` names the design) for a traced plant, a periodic one (its linear
    part at t = 0 is not its dynamics) or a non-finite linear part."""
    if any(isinstance(leaf, Tracer) for leaf in jax.tree.leaves(plant)):
        raise ValueError(f"{what} design needs a concrete plant (not inside jit or vmap)")
    if plant.period() is not None:
        raise ValueError(f"{what} design needs a time-invariant plant; this one's coefficients are periodic in time "
                         "(its linear part at t = 0 is not its dynamics)")
    A, B = (np.asarray(M, dtype=float) for M in plant.linearise())
    C = np.asarray(plant.displacement_matrix(), dtype=float)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError(f"{what} design: the plant's linear part is not finite")
    return A, B, C, float(np.asarray(plant.clearance))
