"""Active magnetic bearing physics (thesis Chapter 3, Eq. 3.1-3.10).

One radial axis of a bearing is a pair of opposed electromagnets with bias
current ``IB`` and control current ``ic`` (Eq. 3.2). Its linearisation about the
centre gives the position stiffness ``Kx`` (Eq. 3.4-3.6) and the current
stiffness ``Ki`` (Eq. 3.7-3.9), so that ``F = Kx x + Ki ic`` (Eq. 3.10).

The factor-4 question (decided here, see also the README)
---------------------------------------------------------
Eq. 3.2 is printed as ``F = mu0 Ag N^2 [(IB+ic)^2/(d-x)^2 - (IB-ic)^2/(d+x)^2]``
and its derivatives at the centre are then, correctly, Eq. 3.6
``Kx = 4 mu0 Ag N^2 IB^2/d^3`` and Eq. 3.9 ``Ki = 4 mu0 Ag N^2 IB/d^2``.
Every listing, however, computes ``Kx = Ag N^2 IB^2 mu0/d^3`` (5508.1 N/m) and
``Ki = Ag N^2 IB mu0/d^2`` (11.02 N/A), and Table 5.2 prints those numbers.

We follow the listings and Table 5.2, and put the factor where the magnetic
circuit puts it: a horseshoe magnet whose flux crosses two air gaps of length
``s`` in series has ``B = mu0 N i/(2 s)`` and pulls with
``2 * B^2 Ag/(2 mu0) = mu0 Ag N^2 i^2/(4 s^2)`` (Ag the area of one pole face,
N the turns of the whole magnet). So the default force law is Eq. 3.2 with the
prefactor ``mu0 Ag N^2 / 4``, whose derivatives are exactly the listings'
Kx and Ki, and every published simulation number stays reproducible. The
printed prefactor (Eq. 3.2 as typeset, four times stiffer) is kept reachable
as ``AMBCoil(..., convention="eq3.2")``.

Table 5.2 prints ``Ag = 3.28e-4 m^2`` while the listings use ``3.22e-4``; the
default here is the listings' value (it gives the 5508.1 N/m that Table 5.2
itself prints).
"""

from __future__ import annotations

import equinox as eqx

from ._amb_law import CONVENTIONS as _CONVENTIONS
from ._amb_law import MU0, THESIS_AG, THESIS_D, THESIS_IB, THESIS_N, force_constant, linear_stiffness, pair_force
from ._validate import check_positive


class AMBCoil(eqx.Module):
    """Coil and gap data of one radial AMB axis (two opposed magnets).

    Parameters
    ----------
    N : float
        Number of turns of one magnet, dimensionless (thesis: 330).
    Ag : float
        Pole-face area, m^2 (listings: 3.22e-4; Table 5.2 prints 3.28e-4).
    d : float
        Nominal air gap, m (2e-3).
    IB : float
        Bias current, A (1.0).
    mu0 : float
        Permeability, H/m.
    convention : str
        ``"listings"`` (default, prefactor mu0 Ag N^2/4, the Kx, Ki of every
        listing and Table 5.2) or ``"eq3.2"`` (prefactor as printed, 4x stiffer).
    """

    N: float = THESIS_N
    Ag: float = THESIS_AG
    d: float = THESIS_D
    IB: float = THESIS_IB
    mu0: float = MU0
    convention: str = eqx.field(static=True, default="listings")

    def __check_init__(self):
        for name in ("N", "Ag", "d", "mu0"):
            check_positive(f"AMBCoil.{name}", getattr(self, name))
        check_positive("AMBCoil.IB", self.IB, allow_zero=True)
        if self.convention not in _CONVENTIONS:
            raise ValueError(
                f"AMBCoil.convention must be one of {sorted(_CONVENTIONS)}, got {self.convention!r}"
            )

    @property
    def force_constant(self):
        """Prefactor k of Eq. 3.2, N m^2/A^2: ``F = k [(IB+ic)^2/(d-x)^2 - ...]``."""
        return force_constant(self.N, self.Ag, self.mu0, self.convention)


def amb_force(coil: AMBCoil, x, ic):
    """Nonlinear net force of two opposed magnets, Eq. 3.2.

    Parameters
    ----------
    coil : AMBCoil
    x : array_like
        Rotor displacement towards the first magnet, m. Must satisfy |x| < d.
    ic : array_like
        Control current, A (added to the bias of the first magnet, subtracted
        from the second).

    Returns
    -------
    Force along x, N (same shape as the broadcast of x and ic). Positive x
    increases the force (the open-loop negative stiffness of an AMB).
    """
    return pair_force(coil.force_constant, coil.IB, coil.d, x, ic)


def limit_current(i, IB, i_max):
    """The control current ``i`` (A) of differential pairs with the bias ``IB`` (A), limited so
    that both coil currents ``IB +- i`` stay in ``[0, i_max]`` (unipolar coils; ``i_max`` inf:
    ``|i| <= IB``): ``(clipped, limited)`` with ``limited`` True where the limit acted. Arrays of
    ``i``'s shape."""
    import jax.numpy as jnp

    hi = jnp.minimum(IB, i_max - IB)
    return jnp.clip(i, -hi, hi), (i > hi) | (i < -hi)


def linearise(coil: AMBCoil):
    """Position and current stiffness at the centre, Eq. 3.4-3.9.

    Returns
    -------
    (Kx, Ki) : Kx in N/m, Ki in N/A (Python floats for a coil of floats, arrays for array or
    traced fields: plain arithmetic, so a plant module that calls it at import starts no JAX
    backend). With the default ``"listings"`` convention ``Kx = mu0 Ag N^2 IB^2/d^3`` and ``Ki = mu0 Ag N^2 IB/d^2``; with
    ``"eq3.2"`` both are four times larger (Eq. 3.6, 3.9 as printed). These are
    the exact derivatives of :func:`amb_force` at ``x = ic = 0`` in either case.
    """
    return linear_stiffness(coil.force_constant, coil.IB, coil.d)


def linear_force(Kx, Ki, x, ic):
    """Linear AMB force law, Eq. 3.10 / 5.6: ``F = Kx x + Ki ic`` (N)."""
    return Kx * x + Ki * ic


class CoilCurrentReport(eqx.Module):
    """What the amplifiers did over one run (:func:`coil_current_report`).

    ``peak_current``: the largest coil current, A; ``saturated_share``: the share of the
    run's samples (up to the last full step before a stop at the gap) at which at least one amplifier saturates (its
    target clipped to keep the coils in ``[0, i_max]`` or its slew limit active), 0..1;
    ``samples``: how many samples that share counts; ``status``: the run's status code
    (:data:`rotorjax.metrics.STATUS_NAMES`). For a ``step_unstable`` or ``nonfinite`` run
    (the fixed step did not resolve it) both figures are NaN: undefined, not a number of the
    physics. Arrays (a grid's shape under ``vmap``).
    """

    peak_current: object
    saturated_share: object
    samples: object
    status: object


def coil_current_report(loop, x0, t_end: float, settings) -> CoilCurrentReport:
    """Run ``loop`` with a fixed-step integrator and report its coil currents.

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop` whose plant has a coil model
        (:class:`rotorjax.HasCoils`, e.g. the flexible shaft with ``bearing="nonlinear"``).
    x0 : (n_states,) initial plant state. t_end : s.
    settings : :class:`rotorjax.ETDRK4` or :class:`rotorjax.Sampled` (integrators that sample
        ``outputs`` once per step).

    Returns
    -------
    :class:`CoilCurrentReport`; traceable (``jax.vmap`` over loops).
    """
    import jax.numpy as jnp

    from .plants._capabilities import HasCoils

    plant = loop.plant
    if not isinstance(plant, HasCoils):
        raise ValueError(f"{type(plant).__name__} has no coil current model")

    def sample(t, x, c):
        u = loop.controller.output(t, c, x, plant)
        i, sat = plant.coil_currents(x, u)
        return jnp.max(i), jnp.any(sat)

    sol = settings.run(loop, x0, t_end, outputs=sample)
    peaks, sat = sol.outputs
    # samples 0..steps; after a stop at the gap, not its last one: that state is interpolated onto
    # the gap inside the crossing step, which near the gap's singular force (Eq. 5.72, x -> d) can
    # carry a current no sample reached
    k = jnp.arange(peaks.shape[0])
    taken = (k < sol.steps) | ((k == sol.steps) & ~sol.stopped)
    n = jnp.sum(taken)
    # a run the integrator could not resolve (step guard) or that is not finite has no report
    from .metrics import NONFINITE, STEP_UNSTABLE

    undefined = (sol.metrics.status == STEP_UNSTABLE) | (sol.metrics.status == NONFINITE)
    nan = jnp.full((), jnp.nan, dtype=peaks.dtype)
    return CoilCurrentReport(
        peak_current=jnp.where(undefined, nan, jnp.max(jnp.where(taken, peaks, -jnp.inf))),
        saturated_share=jnp.where(undefined, nan, jnp.sum(jnp.where(taken, sat, False)) / n),
        samples=n, status=sol.metrics.status)
