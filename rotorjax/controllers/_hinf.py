"""H-infinity beside ADR: a mixed-sensitivity output feedback that rejects the synchronous disturbance.

The design model is the plant's linear part at its speed ``Omega`` (rad/s), ``(A, B) =
plant.linearise()`` with its own levitation loop closed, measured through the displacement signals
``y = C x``, ``C = plant.displacement_matrix()``; the controller commands the input ADR commands,
added to that loop. The design is made on the scaled plant

    Gs(s) = C (s I - A)^-1 B u_ref / c,      u_ref = c / sigma_max(C (-A)^-1 B)

(``c`` the clearance: a displacement of one clearance is 1; ``u_ref`` the input whose static
response is one clearance in the most responsive direction), for the output sensitivity
``S = (I - Gs Ks)^-1`` of the loop closed by ``u = Ks y`` (positive-feedback form), and minimises
``gamma`` in

    || [ W1 S ; W2 Ks S ] ||_inf < gamma

with the performance weight (the same on every displacement signal) and the effort weight

    W1(s) = (1 / M) (s^2 + 2 zn Omega s + Omega^2) / (s^2 + 2 zd Omega s + Omega^2),   zd = zn r / M
    W2    = e I

``|W1|`` is ``1/M`` away from ``Omega`` and ``1/r`` at ``Omega``, so ``gamma <= 1`` guarantees an
output-sensitivity peak ``|S| <= M`` at every frequency (ISO 14839-3's measure of robustness; zone A
is below 9.5 dB, ``M < 3``) and a synchronous sensitivity ``|S(j Omega)| <= r``: the imbalance
response reduced to the fraction ``r`` of the plant's own. In general ``|S| <= gamma M`` and
``|S(j Omega)| <= gamma r``. At ``Omega = 0`` the weight is the constant ``1 / M``.

The generalized plant is python-control's ``augw`` (``control.mixsyn``'s); the suboptimal central
controller at a given ``gamma`` comes from SLICOT's SB10AD (slycot, ``job=4``), and ``gamma`` is
bisected down to ``tol`` (relative) above the smallest value for which a controller exists *and*
the loop it closes is stable: SB10AD's own gamma iteration can return a loop that is not.
SB10AD's controller ``(As, Bs, Cs, Ds)`` acts on augw's error ``-y``; it is returned in the
positive-feedback form and the plant's units, ``Ak = As``, ``Bk = Bs / c``, ``Ck = -u_ref Cs``,
``Dk = -u_ref Ds / c``.

The design holds at the speed it was made for (``W1`` is tuned to it and ``A`` depends on it).
"""

from __future__ import annotations

import warnings

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._validate import check_positive
from ._linear import AbstractLinearController, design_model

PEAK = 2.0
"""Default sensitivity bound ``M`` (6 dB; ISO 14839-3 zone A ends at 9.5 dB)."""
REJECTION = 0.01
"""Default synchronous sensitivity target ``r`` (-40 dB)."""
EFFORT = 0.1
"""Default effort weight ``e`` on the scaled command ``u / u_ref``."""
NUMERATOR_DAMPING = 1.0
"""``zn`` of the performance weight: the width of the band around ``Omega`` where it rises."""


class HInf(AbstractLinearController):
    """Mixed-sensitivity H-infinity controller (module docstring), realisation ``(Ak, Bk, Ck, Dk)``
    in the form of :class:`rotorjax.controllers._linear.AbstractLinearController` (``u = Ck xk +
    Dk y``, y in m). Build it with :meth:`design` (or :func:`hinf`).

    Parameters
    ----------
    Ak, Bk, Ck, Dk : (nk, nk), (nk, p), (n_inputs, nk), (n_inputs, p).
    gamma : the achieved bound ``gamma`` of the weighted norm (dimensionless).
    u_ref : the input scale of the design (plant input units), ``c / sigma_max(C (-A)^-1 B)``.
    omega : the design speed ``Omega``, rad/s.
    """

    Ak: Float[Array, "k k"]
    Bk: Float[Array, "k p"]
    Ck: Float[Array, "m k"]
    Dk: Float[Array, "m p"]
    gamma: Float[Array, ""]
    u_ref: Float[Array, ""]
    omega: Float[Array, ""]

    @classmethod
    def design(cls, plant, peak=PEAK, rejection=REJECTION, effort=EFFORT, margin=0.0, tol=0.01) -> "HInf":
        """:func:`hinf`."""
        return hinf(plant, peak=peak, rejection=rejection, effort=effort, margin=margin, tol=tol)

    def realisation(self):
        """``(Ak, Bk, Ck, Dk)``."""
        return self.Ak, self.Bk, self.Ck, self.Dk


def performance_weight(omega: float, peak: float, rejection: float):
    """``W1`` of the module docstring as ``(num, den)`` polynomial coefficients in ``s`` (highest power
    first): a second-order bump to ``1 / rejection`` at ``omega`` (rad/s) over the floor
    ``1 / peak``; ``([1 / peak], [1])`` at ``omega = 0``."""
    if omega == 0.0:
        return [1.0 / peak], [1.0]
    zn = NUMERATOR_DAMPING
    zd = zn * rejection / peak
    return [1.0 / peak, 2 * zn * omega / peak, omega**2 / peak], [1.0, 2 * zd * omega, omega**2]


def hinf(plant, peak=PEAK, rejection=REJECTION, effort=EFFORT, margin=0.0, tol=0.01) -> HInf:
    """Design the mixed-sensitivity H-infinity controller of the module docstring for ``plant`` at
    its speed.

    Parameters
    ----------
    plant : a time-invariant plant (its ``linearise()``, ``displacement_matrix()``, ``clearance``,
        ``synchronous_frequency``); ``A`` must be invertible (it is when the levitation loop
        holds the rotor at rest).
    peak : ``M``, the sensitivity bound away from the speed (> 0; 2 = 6 dB).
    rejection : ``r``, the synchronous sensitivity target at the speed (0 < r < peak).
    effort : ``e``, the weight on the scaled command ``u / u_ref`` (> 0): larger keeps the command
        smaller at the cost of a larger ``gamma``.
    margin : stability margin ``a`` >= 0, 1/s: the design is made on the generalized plant shifted
        to ``A + a I`` and the controller shifted back (``Ak - a I``), so every pole of the loop has
        ``Re < -a`` and the norm is that along ``Re s = -a``. Needed where the plant has modes on
        the imaginary axis (undamped modes, which SB10AD's rank conditions exclude: the flexible
        shaft's); 0 (the default) designs on the imaginary axis itself.
    tol : relative accuracy of the bisection on ``gamma`` (0 < tol < 0.5).

    Returns an :class:`HInf`; its ``gamma`` says how far the specification was met (``<= 1``: both
    bounds hold). ValueError (one line) when python-control or slycot is missing, an argument is
    out of range, or no stabilising controller exists.
    """
    try:
        import control
        from slycot import sb10ad
    except ImportError:
        raise ValueError("H-infinity design needs python-control and slycot (pip install rotorjax[control])") from None
    for name, value in (("peak", peak), ("rejection", rejection), ("effort", effort), ("tol", tol)):
        check_positive(f"H-infinity {name}", value)
    check_positive("H-infinity margin (1/s)", margin, allow_zero=True)
    peak, rejection, effort, tol, margin = (float(v) for v in (peak, rejection, effort, tol, margin))
    if not rejection < peak:
        raise ValueError(f"H-infinity rejection ({rejection:g}) must be smaller than peak ({peak:g})")
    if not tol < 0.5:
        raise ValueError(f"H-infinity tol must be below 0.5, got {tol:g}")
    A, B, C, c = design_model(plant, "H-infinity")
    m, p = B.shape[1], C.shape[0]
    omega = float(np.asarray(plant.synchronous_frequency))
    if not (np.isfinite(omega) and omega >= 0):
        raise ValueError(f"H-infinity design needs a finite speed >= 0, got {omega:g} rad/s")
    try:
        static = C @ np.linalg.solve(-A, B)
    except np.linalg.LinAlgError:
        raise ValueError("H-infinity design needs an invertible A (a plant its own loop holds at rest)") from None
    gain = np.linalg.svd(static, compute_uv=False)[0]
    if not (np.isfinite(gain) and gain > 0):
        raise ValueError("H-infinity design: the plant's static gain is not finite and positive")
    u_ref = c / gain
    num, den = performance_weight(omega, peak, rejection)
    w1 = control.ss(control.tf(num, den))
    W1 = control.append(*([w1] * p)) if p > 1 else w1
    W2 = control.ss([], [], [], effort * np.eye(m))
    G = control.ss(A, B * u_ref, C / c, np.zeros((p, m)))
    with warnings.catch_warnings():  # augw calls python-control's deprecated connect()
        warnings.simplefilter("ignore", FutureWarning)
        P = control.augw(G, W1, W2, None)
    n, nw, nz = P.A.shape[0], P.B.shape[1], P.C.shape[0]

    PA = P.A + margin * np.eye(n)

    def attempt(g):
        try:
            out = sb10ad(n, nw, nz, m, p, g, PA, P.B, P.C, P.D, job=4)
        except Exception:  # slycot raises when no stabilising controller exists at this gamma
            return None
        Ak, Bk, Ck, Dk = (np.asarray(M, dtype=float) for M in out[1:5])
        Ak = Ak - margin * np.eye(Ak.shape[0])
        # SB10AD's controller acts on augw's error v = -y (reference zero): u = K v = -K y; here
        # in positive-feedback form and the plant's units, u = Ck xk + Dk y
        Ck, Dk, Bk = -u_ref * Ck, -u_ref * Dk / c, Bk / c
        loop = np.block([[A + B @ Dk @ C, B @ Ck], [Bk @ C, Ak]])
        if not (np.all(np.isfinite(loop)) and np.max(np.linalg.eigvals(loop).real) < -margin * (1 - 1e-6)):
            return None
        return Ak, Bk, Ck, Dk

    hi = 1.0
    found = attempt(hi)
    while found is None and hi < 1e6:
        hi *= 4.0
        found = attempt(hi)
    if found is None:
        hint = "" if margin > 0 else " (modes on the imaginary axis? design with a stability margin, margin > 0)"
        raise ValueError(f"H-infinity design failed: no stabilising controller for gamma up to 1e6{hint}")
    lo = 0.0
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        trial = attempt(mid)
        if trial is None:
            lo = mid
        else:
            hi, found = mid, trial
    Ak, Bk, Ck, Dk = found
    return HInf(Ak=jnp.asarray(Ak), Bk=jnp.asarray(Bk), Ck=jnp.asarray(Ck), Dk=jnp.asarray(Dk),
                gamma=jnp.asarray(hi), u_ref=jnp.asarray(u_ref), omega=jnp.asarray(omega))
