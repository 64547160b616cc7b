"""Touchdown on the retainer (back-up) bearing: contact force and Coulomb friction on any plant.

A retainer bearing is a ring of radial clearance ``c_r`` (smaller than the air gap) around the
rotor at a bearing station; when the rotor's radial displacement there exceeds ``c_r`` the ring
pushes it back and rubs it. :class:`Retainer` wraps a plant and adds that force, so that a run
continues through contact instead of stopping at the air gap (the stop at the air gap stays, for a
rotor that goes through the ring's clearance anyway). Without the wrapper nothing changes.

Contact law (per station, :meth:`rotorjax.HasRetainerStations.retainer_pairs`)
------------------------------------------------------------------------------
With the station's displacement ``p = (x, y)`` (m) and velocity ``p'`` (m/s)::

    r = |p|,   n = p / r,   delta = r - c_r  (penetration, m),   delta' = n . p'  (m/s)
    F_n = max(0, k delta + c delta')            law="linear"  (k in N/m)
    F_n = max(0, k delta^1.5 + c delta')        law="hertz"   (k in N/m^1.5)

while ``delta > 0`` (``F_n = 0`` otherwise), N; the ``max`` leaves out adhesion: a ring that
would pull the rotor outwards pushes nothing. With ``s`` the spin sense of the plant's equations
(:meth:`rotorjax.HasRetainerStations.spin_sense`: +1 for a spin about +z) and the tangent
``t = s (-n_y, n_x)`` (pointing along the spin), the contact point of the journal (radius ``R``)
slides over the ring at

    v_rel = p' . t + Omega R   (m/s; forward whirl and spin both add),

and Coulomb friction, regularised over the slip velocity ``v_eps`` (m/s), opposes it::

    F_t = -mu F_n tanh(v_rel / v_eps)   (N, along t).

The force on the rotor, ``f = -F_n n + F_t t`` (N), acts at the station's displacement signals;
it enters the state derivative through :meth:`rotorjax.HasRetainerStations.station_force_matrix`,
``dx/dt += G f``. The station velocity is the displacement signals' rate along the plant's
kinematic pairs (:meth:`rotorjax.AbstractPlant.kinematic_pairs`; the displacement signals depend on
the position coordinates only, as in every built-in plant).

Friction drives the whirl backwards: it pushes the rotor against ``t`` as long as ``v_rel > 0``,
and a rotor held on the ring can end rolling on it (``v_rel = 0``), whirling backwards at
``Omega R / c_r`` (dry whip). The report of a run (first contact, peak penetration and force,
whether the rotor whirls backwards) is :func:`rotorjax.touchdown_report`.

A stiff ring (``k`` of 1e6 ... 1e9 N/m against a rotor of a few kg) and a small ``v_eps`` make
the contact fast (a contact lasts about ``pi sqrt(m / k)``): a fixed-step run needs a step that
resolves it. The step guard of :class:`rotorjax.ETDRK4` refuses a step that blows up (status
``step_unstable`` with a suggested step, the report then undefined), but a step that stays
stable and is merely coarse is not refused: measured on a 10 kg rotor hitting the ring at
0.03 m/s, the peak penetration at ``k`` = 1e8 N/m is 1.3 % low at 0.5 ms, at 1e9 N/m 2.4 % high at
0.1 ms (and refused at 0.5 ms). Check a result at half the step.

The run's :class:`rotorjax.Metrics` judge the displacements against the air gap only: a rotor
rubbing on the ring at a constant radius reads ``stable`` there. The verdict of a run with a
retainer is :attr:`rotorjax.TouchdownReport.verdict`.

Under a speed run-up wrap the retainer in the run-up, ``RunUp(Retainer(plant), profile)``: the
friction's ``Omega R`` then follows ``Omega(t)``.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer
from jaxtyping import Array, Float

from ._base import AbstractPlant
from ._capabilities import HasRetainerStations, HasTouchdownBearing
from ._params import ParamSpec
from ._retainer_table import LAWS, RETAINER_PARAMETERS
from ._wrapper import AbstractPlantWrapper

class Retainer(AbstractPlantWrapper, HasTouchdownBearing):
    """``plant`` with a retainer (back-up) bearing at its retainer stations (module docstring).

    The state, inputs and displacement signals are the wrapped plant's: controllers and
    observers built for it apply unchanged.

    Parameters
    ----------
    plant : the rotor plant, with retainer stations (:class:`rotorjax.HasRetainerStations`).
    retainer_clearance : radial clearance ``c_r``, m (> 0 and smaller than ``plant.clearance``,
        the air gap).
    contact_stiffness : ``k``, N/m (``law="linear"``) or N/m^1.5 (``law="hertz"``), >= 0 (1e6).
    contact_damping : ``c``, N s/m, >= 0 (0).
    friction : Coulomb coefficient ``mu``, >= 0 (0).
    journal_radius : ``R``, m, >= 0 (0.02): the sliding speed holds ``Omega R``.
    slip_velocity : ``v_eps``, m/s, > 0 (1e-3): friction is ``mu F_n tanh(v_rel / v_eps)``.
    law : ``"linear"`` or ``"hertz"`` (static).
    """

    plant: AbstractPlant
    retainer_clearance: Float[Array, ""] = 1.0e-3
    contact_stiffness: Float[Array, ""] = 1.0e6
    contact_damping: Float[Array, ""] = 0.0
    friction: Float[Array, ""] = 0.0
    journal_radius: Float[Array, ""] = 0.02
    slip_velocity: Float[Array, ""] = 1.0e-3
    law: str = eqx.field(static=True, default="linear")

    OWN_PARAMETERS: ClassVar[tuple[ParamSpec, ...]] = RETAINER_PARAMETERS

    def __check_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"Retainer law must be one of {', '.join(LAWS)}, got {self.law!r}")
        if not isinstance(self.plant, AbstractPlant):
            return  # the wrapper's own check names it
        if not isinstance(self.plant, HasRetainerStations):
            raise ValueError(f"{type(self.plant).__name__} has no retainer stations")
        if not self.plant.kinematic_pairs()[0]:
            raise ValueError(f"{type(self.plant).__name__} has no kinematic pairs: the retainer needs the "
                             "station velocities")
        c_r, gap = self.retainer_clearance, self.plant.clearance
        if not isinstance(c_r, Tracer) and not isinstance(gap, Tracer):
            c, g = np.asarray(c_r, dtype=float), np.asarray(gap, dtype=float)
            if np.all(np.isfinite(c)) and np.any(c >= g):
                raise ValueError(f"{self.PARAMETER_LABEL} parameter retainer_clearance must be smaller than the "
                                 f"air gap clearance = {float(np.max(g)):g} m, got {float(np.max(c)):g} m")

    # ---- the contact ----------------------------------------------------------------
    def station_rates(self, x):
        """``(d, d')``: the displacement signals (m) and their rates (m/s) at state ``x``
        (the rate along the kinematic pairs, module docstring), shapes (k,)."""
        pos, vel = self.plant.kinematic_pairs()
        tangent = jnp.zeros_like(x).at[jnp.asarray(pos)].set(x[jnp.asarray(vel)])
        return jax.jvp(self.plant.displacements, (x,), (tangent,))

    def contact(self, x):
        """The retainer's force at state ``x`` (module docstring).

        Returns ``(f, delta, F_n, whirl)``: ``f`` (k,) the force on the rotor at the displacement
        signals, N; per retainer station (p,) the penetration ``delta`` (m, negative when clear),
        the normal force ``F_n`` (N) and the whirl rate ``s (x y' - y x') / r^2`` (rad/s, positive
        along the spin; 0 at the centre)."""
        d, dd = self.station_rates(x)
        pairs = self.plant.retainer_pairs()
        ix = jnp.asarray([p[0] for p in pairs])
        iy = jnp.asarray([p[1] for p in pairs])
        px, py, vx, vy = d[ix], d[iy], dd[ix], dd[iy]
        s = self.plant.spin_sense()
        c_r = self.retainer_clearance
        r2 = px**2 + py**2
        touching = r2 > c_r**2
        r = jnp.sqrt(jnp.where(touching, r2, c_r**2))  # no NaN derivative at the centre
        nx, ny = px / r, py / r
        tx, ty = -s * ny, s * nx
        delta_in = r - c_r  # 0 where clear
        rate = nx * vx + ny * vy
        spring = delta_in if self.law == "linear" else delta_in**1.5
        fn = jnp.where(touching, jnp.maximum(0.0, self.contact_stiffness * spring + self.contact_damping * rate), 0.0)
        v_rel = tx * vx + ty * vy + self.plant.omega * self.journal_radius
        ft = -self.friction * fn * jnp.tanh(v_rel / self.slip_velocity)
        fx = -fn * nx + ft * tx
        fy = -fn * ny + ft * ty
        f = jnp.zeros_like(d).at[ix].add(fx).at[iy].add(fy)
        r2_safe = jnp.where(r2 > 0, r2, 1.0)
        whirl = jnp.where(r2 > 0, s * (px * vy - py * vx) / r2_safe, 0.0)
        delta = jnp.sqrt(r2_safe) * (r2 > 0) - c_r
        return f, delta, fn, whirl

    def touchdown_penetration(self, x):
        """The largest ``delta`` over the retainer stations at state ``x``, m (negative when clear)."""
        return jnp.max(self.contact(x)[1])

    def free_dynamics(self, t, x, u):
        """The wrapped plant's ``free_dynamics`` plus ``G f`` (module docstring)."""
        f = self.contact(x)[0]
        return self.plant.free_dynamics(t, x, u) + self.plant.station_force_matrix() @ f
