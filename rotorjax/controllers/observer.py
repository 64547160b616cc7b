"""Reduced-order Luenberger observer and observer-based ADR (Section 5.2, Eq. 5.47-5.58).

For ``dx/dt = A x + B u``, ``y = C x`` (p outputs, n states) choose a stable
``F = diag(f_1 .. f_r)`` (r = n - p) and ``L`` (r x p), and solve the Sylvester
equation ``T A - F T = L C`` (Eq. 5.55 text, listing ``lyap(-F, AA, -L C)``).
Then ``z`` with

    dz/dt = F z + T B u + L y                               (Eq. 5.57)

tracks ``T x``: the error ``e = z - T x`` obeys ``de/dt = F e`` exactly, and

    x_hat = [C; T]^-1 [y; z]                                 (Eq. 5.55).

Because F is diagonal, each row of T solves its own linear system
``T_i (A - f_i I) = L_i C``; ``jnp.linalg.solve`` has a derivative, so T and
everything downstream are differentiable with respect to the poles ``f_i``
(jax.scipy's Sylvester solver is not). F must not share an eigenvalue with A.

:class:`ObservedADR` is the ADR law of Eq. 5.59-5.62 acting on the estimate
``x_hat`` instead of the true state: its controller state holds ``z`` and the
adaptive gains ``Gp``, ``Hp``, and it reads only the measured outputs
``y = C x`` of the true plant state.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.scipy.linalg
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from .._validate import check_finite
from ..plants._capabilities import HasLevitationCommand, HasSpeedProfile, HasStateGuess
from ._base import AbstractController
from .adr import ADR, ADRState

_FEEDS = ("adr", "total")
_Z0 = ("zero", "shaft", "true")


class ReducedOrderObserver(eqx.Module):
    """Reduced-order observer data: poles of F, the gain L and the measured-output matrix C.

    Parameters
    ----------
    poles : (r,) real, negative: the diagonal of F (Eq. 5.54), 1/s.
    L : (r, p) observer input gain (Eq. 5.53).
    C : (p, n) measured-output matrix (Eq. 5.50), with r = n - p.
    """

    poles: Float[Array, " r"]
    L: Float[Array, "r p"]
    C: Float[Array, "p n"]

    def __check_init__(self):
        if jnp.ndim(self.poles) != 1 or jnp.ndim(self.L) != 2 or jnp.ndim(self.C) != 2:
            raise ValueError("ReducedOrderObserver: poles must be 1-d, L and C 2-d")
        r, (p, n) = jnp.shape(self.poles)[0], jnp.shape(self.C)
        if r != n - p or jnp.shape(self.L) != (r, p):
            raise ValueError(
                f"ReducedOrderObserver: with C of shape ({p}, {n}) need {n - p} poles and L of shape "
                f"({n - p}, {p}); got {r} poles and L {jnp.shape(self.L)}"
            )
        for name in ("poles", "L", "C"):
            check_finite(f"ReducedOrderObserver.{name}", getattr(self, name))
        if not isinstance(self.poles, Tracer) and np.any(np.asarray(self.poles) >= 0):
            raise ValueError(f"observer_poles must be negative (ReducedOrderObserver.poles), got {np.asarray(self.poles)}")

    @property
    def F(self):
        """``diag(poles)``, shape (r, r), 1/s."""
        return jnp.diag(jnp.asarray(self.poles, dtype=float))

    def solve_T(self, A):
        """``T`` (r, n) with ``T A - F T = L C``, row by row: ``T_i = L_i C (A - f_i I)^-1``."""
        A = jnp.asarray(A)
        n = A.shape[0]
        LC = jnp.asarray(self.L) @ jnp.asarray(self.C)

        def row(f, lc):
            return jnp.linalg.solve((A - f * jnp.eye(n)).T, lc)

        return jnp.stack([row(self.poles[i], LC[i]) for i in range(LC.shape[0])])

    def estimator_matrix(self, T):
        """``[C; T]``, shape (n, n). Its condition number measures how errors in z reach x_hat."""
        return jnp.concatenate([jnp.asarray(self.C), T], axis=0)

    def estimate(self, T, y, z):
        """``x_hat = [C; T]^-1 [y; z]`` (Eq. 5.55), shape (n,)."""
        return jnp.linalg.solve(self.estimator_matrix(T), jnp.concatenate([y, z]))

    def rates(self, T, B, z, u, y):
        """``dz/dt = F z + T B u + L y`` (Eq. 5.57), shape (r,)."""
        return jnp.asarray(self.poles) * z + T @ (B @ u) + jnp.asarray(self.L) @ y

    def step(self, T, B, z, u, y, h):
        """``z`` after ``h`` s of Eq. 5.57 with ``u`` and ``y`` held (the zero-order-hold
        discretisation): ``z + h phi_1(F h) (F z + T B u + L y)``, ``phi_1(s) = (e^s - 1)/s``
        elementwise (F is diagonal), shape (r,). Euler ``z + h dz`` (flexhub10.m's
        ``z = z+(dz*dt)``) is its first-order approximation: an observer pole ``f`` maps to
        ``1 + f h`` instead of ``e^{f h}`` (marginal at ``f h = -2``)."""
        s = jnp.asarray(self.poles, dtype=jnp.result_type(z, float)) * h
        return z + h * (jnp.expm1(s) / s) * self.rates(T, B, z, u, y)


def printed_observer(C):
    """The observer of Eq. 5.53/5.54 and flexhub10.m: ``F = diag(-1000, -2000, -3000, -4000)``, ``L = I``."""
    C = np.asarray(C, dtype=float)
    r = C.shape[1] - C.shape[0]
    return ReducedOrderObserver(poles=-1000.0 * np.arange(1, r + 1), L=np.eye(r, C.shape[0]), C=C)


class ObservedADRState(eqx.Module):
    """Observer state ``z`` (r,) and the ADR gains."""

    z: Float[Array, " r"]
    adr: ADRState


class ObservedADR(AbstractController):
    """ADR (Eq. 5.59-5.62) on the reduced-order observer's estimate (Eq. 5.55-5.57).

    The observer is built on the plant's linear part ``(A, B) = plant.linearise()``
    (the PD-levitated loop, flexhub10.m's ``A + B KK``), recomputed from the plant
    at every evaluation, so it follows sweeps of Omega and is differentiable in
    the poles. Under a speed run-up (:class:`rotorjax.RunUp`) that model is the
    frozen-speed plant at t = 0 (the start speed); the ``harmonic`` model, whose
    oscillator runs at one speed, is refused.

    Parameters
    ----------
    adr : :class:`ADR` whose ``CG``/``CH`` act on the full estimate ``x_hat`` (n,).
    observer : :class:`ReducedOrderObserver`.
    feed : what the observer's ``T B u`` term receives (static):
        ``"adr"``: the ADR command only (consistent with the model ``A``, which
        already contains the PD loop); ``"total"``: the whole coil current in
        input units, ADR + PD (as flexhub10.m does, ``TB*[i_cx; i_cy]``), which
        needs ``plant.levitation_command(x)``.
    z0 : observer initial state (static): ``"zero"`` (flexhub10.m), ``"shaft"``
        (``z0 = T x_guess`` with the rim guessed at the shaft's position and
        velocity, so ``x_hat(0) = x_guess``) or ``"true"`` (``z0 = T x0``, a
        converged observer).
    harmonic : static. False: the observer's model is the plant's ``(A, B)``
        (n states; the thesis). True: the model is augmented with a harmonic
        disturbance at the synchronous frequency w entering through the input
        matrix (a matched disturbance, as the imbalance on the hub's shaft):
        per input k an oscillator ``(c_k, s_k)' = w (s_k, -c_k)`` adding
        ``B[:, k] c_k`` to dx/dt (n + 2m states; ``observer.C`` is then
        ``[C, 0]`` with n + 2m columns). Without it an unmodelled imbalance
        force is read as hub force and biases the rim estimate.
    """

    adr: ADR
    observer: ReducedOrderObserver
    feed: str = eqx.field(static=True, default="adr")
    z0: str = eqx.field(static=True, default="zero")
    harmonic: bool = eqx.field(static=True, default=False)
    cache: tuple | None = None
    """Set by :meth:`prepare` only: ``(T, B, lu, P)`` of one plant (T, the model's B, the LU
    factors of ``[C; T]`` and their row permutation as a 0/1 matrix), so that a run does not
    re-solve them at every evaluation. ``None``: recomputed from the plant each time."""

    def __check_init__(self):
        if self.feed not in _FEEDS:
            raise ValueError(f"ObservedADR.feed must be one of {', '.join(_FEEDS)}, got {self.feed!r}")
        if self.z0 not in _Z0:
            raise ValueError(f"ObservedADR.z0 must be one of {', '.join(_Z0)}, got {self.z0!r}")

    def model(self, plant):
        """The observer's model ``(A, B)``: the plant's linear part, augmented if ``harmonic``."""
        A, B = plant.linearise()
        if self.harmonic:
            if isinstance(plant, HasSpeedProfile):
                raise ValueError("ObservedADR(harmonic=True): the observer's oscillator runs at one fixed speed and "
                                 "cannot follow a speed profile (RunUp); use harmonic=False")
            n, m = B.shape
            w = plant.synchronous_frequency
            osc = jnp.array([[0.0, 1.0], [-1.0, 0.0]]) * w
            W = jnp.kron(jnp.eye(m), osc)
            E = jnp.zeros((n, 2 * m)).at[:, 0::2].set(B)
            A = jnp.block([[A, E], [jnp.zeros((2 * m, n)), W]])
            B = jnp.concatenate([B, jnp.zeros((2 * m, m))], axis=0)
        return A, B

    def _matrices(self, plant):
        if self.cache is not None:
            return self.cache[0], self.cache[1]
        A, B = self.model(plant)
        if jnp.shape(self.observer.C)[1] != A.shape[0]:
            raise ValueError(
                f"observer C has {jnp.shape(self.observer.C)[1]} columns, its model {A.shape[0]} states"
            )
        return self.observer.solve_T(A), B

    def prepare(self, plant):
        """The observer's T, B and the LU factors of ``[C; T]`` for ``plant``, computed once
        (differentiable in the poles like the uncached path; same outputs to round-off)."""
        T, B = self._matrices(plant)
        lu, piv = jax.scipy.linalg.lu_factor(self.observer.estimator_matrix(T))
        n = lu.shape[0]
        P = jnp.eye(n, dtype=lu.dtype)[jax.lax.linalg.lu_pivots_to_permutation(piv, n)]
        return eqx.tree_at(lambda c: c.cache, self, (T, B, lu, P), is_leaf=lambda v: v is None)

    def _x_hat(self, T, y, z, plant):
        if self.cache is not None:
            # lu_solve with the permutation as a product (exact: one 1.0 per row) and the two
            # triangular solves: no gather of the right-hand side in the loop (a batch of runs
            # evaluated as rows, rotorjax._rows, has no rule for a gather)
            _, _, lu, P = self.cache
            rhs = P @ jnp.concatenate([y, z])
            w = jax.scipy.linalg.solve_triangular(lu, rhs, lower=True, unit_diagonal=True)
            return jax.scipy.linalg.solve_triangular(lu, w, lower=False)[: plant.n_states]
        return self.observer.estimate(T, y, z)[: plant.n_states]

    def _y(self, x):
        return jnp.asarray(self.observer.C)[:, : x.shape[0]] @ x

    def estimate(self, t, state, x, plant):
        """``x_hat`` (n,) of the plant state from the measured ``y = C x`` and the observer state."""
        T, _ = self._matrices(plant)
        return self._x_hat(T, self._y(x), state.z, plant)

    def _pad(self, x, T):
        return jnp.concatenate([x, jnp.zeros(T.shape[1] - x.shape[0], dtype=x.dtype)])

    def init_state(self, plant):
        return self.init_state_from(plant, jnp.zeros(plant.n_states))

    def init_state_from(self, plant, x0):
        """Observer state from ``z0`` mode and the measured ``y0 = C x0``; zero ADR gains."""
        T, _ = self._matrices(plant)
        r = T.shape[0]
        if self.z0 == "zero":
            z = jnp.zeros(r)
        elif self.z0 == "true":
            z = T @ self._pad(jnp.asarray(x0, dtype=float), T)
        else:
            z = T @ self._pad(shaft_guess(plant, self._y(x0)), T)
        return ObservedADRState(z=z, adr=self.adr.init_state(plant))

    def _fed_input(self, u, x, plant):
        if self.feed == "adr":
            return u
        if not isinstance(plant, HasLevitationCommand):
            raise ValueError(f"{type(plant).__name__} has no levitation command in input units "
                             "(an observer fed the total coil current needs one)")
        return u + plant.levitation_command(x)

    def output(self, t, state, x, plant):
        return self.adr.output(t, state.adr, self.estimate(t, state, x, plant), plant)

    def rates(self, t, state, x, plant):
        T, B = self._matrices(plant)
        y = self._y(x)
        x_hat = self._x_hat(T, y, state.z, plant)
        u = self.adr.output(t, state.adr, x_hat, plant)
        dz = self.observer.rates(T, B, state.z, self._fed_input(u, x, plant), y)
        return ObservedADRState(z=dz, adr=self.adr.rates(t, state.adr, x_hat, plant))

    def step(self, t, state, x, plant, h):
        """One sample of ``h`` s with the measurement ``y = C x`` and the command held: the
        observer by its exact zero-order-hold step (:meth:`ReducedOrderObserver.step`), the
        gains by :meth:`ADR.step` on the sample's estimate ``x_hat``."""
        T, B = self._matrices(plant)
        y = self._y(x)
        x_hat = self._x_hat(T, y, state.z, plant)
        u = self.adr.output(t, state.adr, x_hat, plant)
        z = self.observer.step(T, B, state.z, self._fed_input(u, x, plant), y, h)
        return ObservedADRState(z=z, adr=self.adr.step(t, state.adr, x_hat, plant, h))

    def named_parameters(self) -> dict:
        """The ADR's parameters (``dG``, ``dH``, ``t_on_G``, ``t_on_H``) and ``observer_poles``
        (the diagonal of F, (r,), 1/s, all negative)."""
        table = {name: (lambda c, g=g: g(c.adr)) for name, g in self.adr.named_parameters().items()}
        table["observer_poles"] = lambda c: c.observer.poles
        return table

    def feedback_matrix(self, plant):
        """With zero initial gains the ADR command is zero whatever the estimate: no static feedback."""
        return jnp.zeros((plant.n_inputs, plant.n_states))


def shaft_guess(plant, y):
    """State guess (n,) from the measured outputs ``y``: ``plant.state_guess(y)``
    (for the hub: the rim at the shaft's position and velocity; plants without a
    guess raise ``ValueError``)."""
    if not isinstance(plant, HasStateGuess):
        raise ValueError(f"{type(plant).__name__} gives no state guess from measured outputs")
    return plant.state_guess(y)
