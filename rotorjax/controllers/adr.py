"""Adaptive Disturbance Rejection (Fuentes & Balas; thesis Chapter 4 and Eq. 5.12-5.19).

With a zero reference model (Eq. 4.19) the ADR law reduces to

    u     = Gp eyG + Hp phi_d                         (Eq. 4.20, 5.12)
    eyG   = CG q,         eyH = CH q                  (Eq. 5.13, 5.16)
    dGp/dt = -eyG eyG^T dG                            (Eq. 4.17, 4.23, 5.14)
    dHp/dt = -eyH phi_d^T dH                          (Eq. 4.18, 4.24, 5.17)
    phi_d = [sin(w t), cos(w t), 1]^T                 (Eq. 4.25, 5.19)

``dG`` (p x p) and ``dH`` (nd x nd) are positive (semi)definite weights, given as
scalars (times identity) or matrices; 0 switches that law off. Each law has its
own activation time: before it, its gain is frozen at its initial value (zero).

phi_d with nd terms (nd odd) follows the listings (jeff1.m, Flex_Damp.m): the
(nd-1)/2 frequencies ``w_n = w (1 - (n-1)/(nd-1))``, n = 1..(nd-1)/2, each as a
sin/cos pair, then the constant 1. For nd = 3 this is Eq. 5.19 exactly. (The
listings put all cosines before all sines; that only permutes the columns of
Hp and changes nothing in the closed loop.) ``w`` is the plant's synchronous
frequency (Omega, or 2 pi Omega in the listings' reading).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from .._linalg import mv
from .._validate import check_finite, check_positive
from ._base import AbstractController


class AbstractGuard(eqx.Module):
    """Robust modification of the adaptation rates (off unless given to :class:`ADR`).

    ``apply(state, dGp, dHp)`` returns the modified ``(dGp, dHp)``; ``state`` is the
    current :class:`ADRState`. Plain adaptive laws (Eq. 4.17/4.18) let Gp drift
    under persistent excitation that they cannot cancel (Ioannou & Sun,
    *Robust Adaptive Control*, Ch. 8); a guard bounds the gains.
    """

    def apply(self, state, dGp, dHp):
        raise NotImplementedError

    def step(self, state, dGp, dHp, h):
        """``(Gp, Hp)`` after one sample of ``h`` s with the unmodified rates ``dGp``, ``dHp``
        held (the sampled-data loop's exact controller step). Default: one Euler step of
        the modified rates (exact only where the modification is constant over the sample)."""
        gG, gH = self.apply(state, dGp, dHp)
        return state.Gp + h * gG, state.Hp + h * gH


class SigmaModification(AbstractGuard):
    """Leakage (sigma-modification): ``dGp/dt = -eyG eyG^T dG - sigma_G Gp``, likewise Hp.

    Parameters
    ----------
    sigma_G, sigma_H : leakage rates, 1/s (>= 0; 0 leaves that law unchanged).
    """

    sigma_G: Float[Array, ""] = 0.0
    sigma_H: Float[Array, ""] = 0.0

    def __check_init__(self):
        check_positive("SigmaModification.sigma_G", self.sigma_G, allow_zero=True)
        check_positive("SigmaModification.sigma_H", self.sigma_H, allow_zero=True)

    def apply(self, state, dGp, dHp):
        return dGp - self.sigma_G * state.Gp, dHp - self.sigma_H * state.Hp

    def step(self, state, dGp, dHp, h):
        """Exact: ``G(t + h) = e^{-sigma h} G + h phi_1(-sigma h) dG``, ``phi_1(z) = (e^z - 1)/z``."""
        return _leak(state.Gp, dGp, self.sigma_G, h), _leak(state.Hp, dHp, self.sigma_H, h)


def _leak(gain, rate, sigma, h):
    """Solution at ``h`` of ``g' = rate - sigma g`` from ``g`` (``rate`` constant), exact."""
    z = -jnp.asarray(sigma, dtype=jnp.result_type(gain, float)) * h
    safe = jnp.where(z != 0, z, 1.0)
    phi1 = jnp.where(z != 0, jnp.expm1(safe) / safe, 1.0)
    return jnp.exp(z) * gain + h * phi1 * rate


def _project(gain, rate, bound):
    """Remove the outward component of ``rate`` when ``||gain||_F >= bound`` (continuous projection)."""
    norm2 = jnp.sum(gain * gain)
    outward = jnp.sum(gain * rate)
    active = (norm2 >= bound**2) & (outward > 0)
    return jnp.where(active, rate - outward / jnp.maximum(norm2, 1e-300) * gain, rate)


class Projection(AbstractGuard):
    """Projection of Gp and Hp onto Frobenius-norm balls ``||Gp|| <= G_max``, ``||Hp|| <= H_max``.

    On the boundary the outward component of the rate is removed, so the gain
    slides along the ball (parameter projection, Ioannou & Sun Sec. 4.4).

    Parameters
    ----------
    G_max, H_max : bounds in the gains' units (A/m for the hub's Gp); ``inf`` leaves a law unbounded.
    """

    G_max: Float[Array, ""] = float("inf")
    H_max: Float[Array, ""] = float("inf")

    def __check_init__(self):
        for name in ("G_max", "H_max"):
            v = getattr(self, name)
            if not isinstance(v, Tracer) and not float(np.asarray(v)) > 0:
                raise ValueError(f"Projection.{name} must be > 0, got {float(np.asarray(v))!r}")

    def apply(self, state, dGp, dHp):
        return _project(state.Gp, dGp, self.G_max), _project(state.Hp, dHp, self.H_max)


class ADRState(eqx.Module):
    """Adaptive gains: ``Gp`` (n_inputs, p_G) and ``Hp`` (n_inputs, nd)."""

    Gp: Float[Array, "m pg"]
    Hp: Float[Array, "m nd"]


def phi_d(t, w, nd: int, harmonics: tuple | None = None):
    """Disturbance basis of Eq. 5.19 generalised to ``nd`` (odd) terms, shape ``(nd,)``.

    ``t`` in s, ``w`` in rad/s. Order: ``[sin(w1 t), cos(w1 t), sin(w2 t), cos(w2 t), ..., 1]``.
    ``harmonics`` None: the listings' frequencies ``w_n = w (1 - (n-1)/(nd-1))`` (module
    docstring). Otherwise the multiples of ``w`` to include, e.g. ``(1, 2)`` for the
    synchronous and the twice-synchronous term or ``(0.5, 1, 2)`` with a half-synchronous one
    (``nd = 2 len(harmonics) + 1``). At constant speed this is :func:`phi_d_of_angle` at the
    angle ``w t``.
    """
    return phi_d_of_angle(w * t, nd, harmonics)


def phi_d_of_angle(angle, nd: int, harmonics: tuple | None = None):
    """:func:`phi_d` at the rotor angle ``angle`` (rad) instead of ``w t``, shape ``(nd,)``:
    ``[sin(a1 angle), cos(a1 angle), ..., 1]`` with the factors ``a_n = 1 - (n-1)/(nd-1)``
    (``harmonics`` None) or ``a = harmonics``. The ADR laws evaluate it at
    :meth:`rotorjax.AbstractPlant.rotor_angle`, so phi_d follows the true angle when the speed
    changes (:class:`rotorjax.RunUp`)."""
    k = (nd - 1) // 2
    if k == 0:
        return jnp.ones((1,), dtype=jnp.result_type(angle, float))
    if harmonics is None:
        n = jnp.arange(k)
        factors = 1.0 - n / (nd - 1)
    else:
        factors = jnp.asarray(harmonics, dtype=jnp.result_type(angle, float))
    arg = factors * angle
    pairs = jnp.stack([jnp.sin(arg), jnp.cos(arg)], axis=-1).reshape(-1)
    return jnp.concatenate([pairs, jnp.ones((1,), dtype=pairs.dtype)])


def _harmonics(value):
    """``ADR.harmonics`` as a tuple of floats (a static, hashable field), or None."""
    if value is None:
        return None
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"ADR.harmonics must be a sequence of multiples of the speed, got {value!r}") from None


def _check_weight(name, value, size):
    if isinstance(value, Tracer):
        return
    arr = np.asarray(value, dtype=float)
    check_finite(name, arr)
    if arr.ndim == 0:
        check_positive(name, arr, allow_zero=True)
        return
    if arr.shape != (size, size):
        raise ValueError(f"{name} must be a scalar or a {size}x{size} matrix, got shape {arr.shape}")
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=0.0):
        raise ValueError(f"{name} must be symmetric")
    if np.min(np.linalg.eigvalsh(arr)) < -1e-12 * max(1.0, np.max(np.abs(arr))):
        raise ValueError(f"{name} must be positive semidefinite")


def _weighted(weight, left, right):
    """``left right^T weight`` for a scalar or matrix weight (outer product times weight)."""
    outer = jnp.outer(left, right)
    if jnp.ndim(weight) == 0:
        return outer * weight
    return outer @ weight


class ADR(AbstractController):
    """ADR controller with separate output matrices for the two laws.

    Parameters
    ----------
    CG : (p_G, n_states) array. Pseudo-output driving Gp (Eq. 5.13); p_G must
        equal the plant's number of inputs (Gp is square, Eq. 4.17).
    CH : (p_H, n_states) array. Output driving Hp (Eq. 5.16); p_H = n_inputs.
    dG : scalar or (p_G, p_G). Adaptation weight of Gp (Delta_G), units
        (input units)/(output units)^2/s; 0 switches Gp off.
    dH : scalar or (nd, nd). Adaptation weight of Hp (Delta_H); 0 switches Hp off.
    nd : odd int, number of terms of phi_d (default 3).
    harmonics : static; None (the listings' phi_d frequencies) or the multiples of the
        synchronous frequency in phi_d, e.g. ``(1.0, 2.0)``: sub- and super-synchronous
        disturbances (``nd`` must be ``2 len(harmonics) + 1``).
    t_on_G, t_on_H : activation times of the two laws, s (default 0).
    guard : optional :class:`AbstractGuard` (:class:`SigmaModification`,
        :class:`Projection`) applied to the rates of the active laws; ``None``
        (default) is the plain law of Eq. 4.17/4.18.
    """

    CG: Float[Array, "pg n"]
    CH: Float[Array, "ph n"]
    dG: Float[Array, "..."] = 0.0
    dH: Float[Array, "..."] = 0.0
    nd: int = eqx.field(static=True, default=3)
    harmonics: tuple | None = eqx.field(static=True, default=None, converter=lambda v: _harmonics(v))
    t_on_G: Float[Array, ""] = 0.0
    t_on_H: Float[Array, ""] = 0.0
    guard: AbstractGuard | None = None

    def __check_init__(self):
        if not isinstance(self.nd, int) or self.nd < 1 or self.nd % 2 == 0:
            raise ValueError(f"ADR.nd must be an odd positive integer, got {self.nd!r}")
        if self.harmonics is not None:
            h = tuple(self.harmonics)
            if not h or not all(isinstance(v, (int, float)) and np.isfinite(v) and v > 0 for v in h):
                raise ValueError(f"ADR.harmonics must be positive finite multiples of the speed, got {self.harmonics!r}")
            if self.nd != 2 * len(h) + 1:
                raise ValueError(f"ADR.nd must be 2 len(harmonics) + 1 = {2 * len(h) + 1} for harmonics {h}, got {self.nd}")
        for name in ("CG", "CH"):
            c = getattr(self, name)
            if jnp.ndim(c) != 2:
                raise ValueError(f"ADR.{name} must be a 2-d matrix, got shape {jnp.shape(c)}")
            check_finite(f"ADR.{name}", c)
        _check_weight("ADR.dG", self.dG, jnp.shape(self.CG)[0])
        _check_weight("ADR.dH", self.dH, self.nd)
        check_positive("ADR.t_on_G", self.t_on_G, allow_zero=True)
        check_positive("ADR.t_on_H", self.t_on_H, allow_zero=True)
        if self.guard is not None and not isinstance(self.guard, AbstractGuard):
            raise ValueError(f"ADR.guard must be a SigmaModification, Projection or None, got {type(self.guard).__name__}")

    def named_parameters(self) -> dict:
        """``dG``, ``dH`` (adaptation weights, as stored) and ``t_on_G``, ``t_on_H`` (s)."""
        return {
            "dG": lambda c: c.dG,
            "dH": lambda c: c.dH,
            "t_on_G": lambda c: c.t_on_G,
            "t_on_H": lambda c: c.t_on_H,
        }

    def _check_plant(self, plant):
        for name in ("CG", "CH"):
            rows, cols = jnp.shape(getattr(self, name))
            if rows != plant.n_inputs or cols != plant.n_states:
                raise ValueError(
                    f"ADR.{name} must have shape ({plant.n_inputs}, {plant.n_states}) for this plant,"
                    f" got ({rows}, {cols})"
                )

    def init_state(self, plant):
        self._check_plant(plant)
        m = plant.n_inputs
        return ADRState(Gp=jnp.zeros((m, jnp.shape(self.CG)[0])), Hp=jnp.zeros((m, self.nd)))

    def output(self, t, state, x, plant):
        eyG = mv(self.CG, x)
        phi = phi_d_of_angle(plant.rotor_angle(t), self.nd, self.harmonics)
        return mv(state.Gp, eyG) + mv(state.Hp, phi)

    def _plain_rates(self, t, x, plant):
        """The laws' rates before any guard (Eq. 4.17/4.18) and the two activation flags."""
        eyG = mv(self.CG, x)
        eyH = mv(self.CH, x)
        phi = phi_d_of_angle(plant.rotor_angle(t), self.nd, self.harmonics)
        onG = jnp.where(t >= self.t_on_G, 1.0, 0.0)
        onH = jnp.where(t >= self.t_on_H, 1.0, 0.0)
        # the switch folded into the weight (one product per gain entry fewer; the same values:
        # onG is exactly 0 or 1)
        return _weighted(-onG * self.dG, eyG, eyG), _weighted(-onH * self.dH, eyH, phi), onG, onH

    def rates(self, t, state, x, plant):
        dGp, dHp, onG, onH = self._plain_rates(t, x, plant)
        if self.guard is not None:
            gG, gH = self.guard.apply(state, dGp, dHp)
            dGp = jnp.where(onG > 0, gG, dGp)
            dHp = jnp.where(onH > 0, gH, dHp)
        return ADRState(Gp=dGp, Hp=dHp)

    def step(self, t, state, x, plant, h):
        """Gains after one sample of ``h`` s with ``x`` (hence ``eyG``, ``eyH``) and ``phi_d``
        held: the plain laws' rates are then constant, so ``G + h dG/dt`` is exact (the
        listings' Euler update, jeff1.m ``Gp = Gp+(-ey*(ey')*dt*DG)``); a guard's own
        :meth:`AbstractGuard.step` (exact for :class:`SigmaModification`)."""
        dGp, dHp, onG, onH = self._plain_rates(t, x, plant)
        Gp, Hp = state.Gp + h * dGp, state.Hp + h * dHp
        if self.guard is not None:
            gG, gH = self.guard.step(state, dGp, dHp, h)
            Gp = jnp.where(onG > 0, gG, Gp)
            Hp = jnp.where(onH > 0, gH, Hp)
        return ADRState(Gp=Gp, Hp=Hp)

    def feedback_matrix(self, plant):
        """ADR with frozen zero gains adds nothing to the linear loop."""
        return jnp.zeros((plant.n_inputs, plant.n_states))
