"""Metrics and the verdict of one run, computed from the sampled displacements.

Definitions (the only place they are defined; README "Verdict" repeats them)
---------------------------------------------------------------------------
Let ``T`` be the end of the integrated interval (``t_end``, or the time the
run was stopped because it reached the clearance), ``r(t)`` the largest
absolute displacement over the plant's displacement signals (per axis, m),
and ``W = 0.5 s``.

- ``max_displacement``: max of r over the run, m.
- ``final_amplitude``: max of r over ``(T - W, T]``, m.
- ``growth_rate``: ``ln(E2/E1)/W`` with E1, E2 the max of r over
  ``(T - 2W, T - W]`` and ``(T - W, T]``, 1/s (envelope growth over the final second).
- ``sync_amplitude``: for each displacement signal, least-squares fit of
  ``a sin(w t) + b cos(w t) + c`` over ``(T - 2W, T]`` (the last second),
  w the synchronous frequency; the largest ``hypot(a, b)``, m.
- ``verdict``: **unstable** when ``max_displacement >= clearance`` (the rotor
  touches the air gap), or when the envelope still grows over the final
  second: ``growth_rate > GROWTH_TOL`` while ``final_amplitude > AMPLITUDE_FLOOR``.
  Otherwise **stable**. GROWTH_TOL = 0.1 1/s (10 % per second; slower growth
  cannot be told from sampling error and slow transients in a 5 s run);
  AMPLITUDE_FLOOR = 1e-9 m (motion below a nanometre is rest).

The verdict depends only on the run itself, never on the grid it is part of.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

WINDOW = 0.5
"""Half of the final second over which envelopes are compared, s."""
GROWTH_TOL = 0.1
"""Envelope growth rate above which a run is called unstable, 1/s."""
AMPLITUDE_FLOOR = 1e-9
"""Displacement below which a run is at rest, m."""


class Metrics(eqx.Module):
    """Per-run metrics (scalars, or arrays with the grid's shape)."""

    max_displacement: Float[Array, "..."]
    final_amplitude: Float[Array, "..."]
    sync_amplitude: Float[Array, "..."]
    growth_rate: Float[Array, "..."]
    unstable: Bool[Array, "..."]
    t_final: Float[Array, "..."]

    @property
    def verdict(self):
        """``"stable"``/``"unstable"`` (a str, or a numpy array of str for grids)."""
        import numpy as np

        u = np.asarray(self.unstable)
        if u.ndim == 0:
            return "unstable" if bool(u) else "stable"
        return np.where(u, "unstable", "stable")

    def as_dict(self):
        """Plain-Python dict for JSON (scalar runs)."""
        return {
            "max_displacement": float(self.max_displacement),
            "final_amplitude": float(self.final_amplitude),
            "sync_amplitude": float(self.sync_amplitude),
            "growth_rate": float(self.growth_rate),
            "t_final": float(self.t_final),
            "verdict": self.verdict,
        }


def compute_metrics(ts, disp, valid, sync_freq, clearance) -> Metrics:
    """Metrics of one run.

    Parameters
    ----------
    ts : (N,) sample times, s (ascending).
    disp : (N, k) displacement signals, m (entries where ``valid`` is False are ignored).
    valid : (N,) bool, samples inside the integrated interval.
    sync_freq : synchronous angular frequency, rad/s.
    clearance : m.
    """
    disp = jnp.where(valid[:, None], disp, 0.0)
    r = jnp.max(jnp.abs(disp), axis=1)
    T = jnp.max(jnp.where(valid, ts, -jnp.inf))
    last = valid & (ts > T - WINDOW)
    prev = valid & (ts > T - 2 * WINDOW) & (ts <= T - WINDOW)
    e2 = jnp.max(jnp.where(last, r, 0.0))
    e1 = jnp.max(jnp.where(prev, r, 0.0))
    tiny = 1e-300
    growth = jnp.where(
        (e1 > 0) & (e2 > 0), jnp.log(jnp.maximum(e2, tiny) / jnp.maximum(e1, tiny)) / WINDOW, 0.0
    )
    max_disp = jnp.max(r)

    fit = valid & (ts > T - 2 * WINDOW)
    w = fit.astype(disp.dtype)
    basis = jnp.stack([jnp.sin(sync_freq * ts), jnp.cos(sync_freq * ts), jnp.ones_like(ts)], axis=1)
    normal = (basis * w[:, None]).T @ basis + 1e-30 * jnp.eye(3)
    rhs = (basis * w[:, None]).T @ disp
    coef = jnp.linalg.solve(normal, rhs)  # (3, k)
    sync = jnp.max(jnp.hypot(coef[0], coef[1]))
    # A zero synchronous frequency makes sin == 0: the fit is then meaningless.
    sync = jnp.where(sync_freq > 0, sync, 0.0)

    unstable = (max_disp >= clearance) | ((growth > GROWTH_TOL) & (e2 > AMPLITUDE_FLOOR))
    return Metrics(
        max_displacement=max_disp,
        final_amplitude=e2,
        sync_amplitude=sync,
        growth_rate=growth,
        unstable=unstable,
        t_final=T,
    )
