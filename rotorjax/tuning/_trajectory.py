"""The differentiable run: ETDRK4 steps as one ``lax.scan`` with per-sample displacements and currents."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import etd
from ._currents import control_current


def trajectory(loop, x0, t_end: float, settings: etd.ETDRK4 = etd.ETDRK4(), checkpoint: bool = False):
    """Displacements and control currents of an ETDRK4 run, sampled at ``k dt``, k = 0..N, and its stop time.

    The same steps as :func:`rotorjax.etd.run` (and its stop at the clearance
    when ``settings.stop_at_clearance``: the crossing step ended on the gap by
    ``etd._onto_gap``, state and outputs held after it), as one ``lax.scan`` that
    reverse mode differentiates.

    Parameters
    ----------
    loop, x0 : closed loop and (n_states,) plant initial state, SI units.
    t_end : s, a whole multiple of 0.05 s (static). settings : :class:`rotorjax.ETDRK4`.
    checkpoint : wrap each 0.05 s block in ``jax.checkpoint`` (memory O(blocks) instead of O(steps)).

    Returns
    -------
    ``(displacements (N + 1, k) m, currents (N + 1, m) A, t_stop s)``; ``t_stop`` is the
    time the run reached the clearance, interpolated inside the crossing step
    (differentiable), or ``t_end`` for a run that did not.
    """
    h = float(settings.dt)
    n_steps = int(round(float(t_end) / h))
    spb = settings.steps_per_bin
    if not float(t_end) > 0 or abs(n_steps * h - float(t_end)) > 1e-9 * float(t_end) or n_steps % spb:
        raise ValueError(f"t_end = {t_end} s must be a positive whole multiple of {etd.BIN} s")
    loop = loop.prepared()
    plant = loop.plant
    x, c = loop.initial_state(x0)
    guarded = etd._guarded(loop, settings)

    def current(t, x, c):
        return control_current(plant, loop.controller.output(t, c, x, plant))

    def advance(carry, _):
        k, x, c, i_prev, stopped, t_stop = carry
        x1, c1, active, hit, frac = guarded(k, x, c, stopped)
        kf = k.astype(x.dtype)
        i1 = jnp.where(active, current((kf + 1.0) * h, x1, c1), i_prev)
        t_stop1 = jnp.where(active & hit, (kf + frac) * h, t_stop)
        stopped1 = stopped | (active & hit)
        return (k + 1, x1, c1, i1, stopped1, t_stop1), (plant.displacements(x1), i1)

    def block(carry, _):
        return jax.lax.scan(advance, carry, None, length=spb)

    if checkpoint:
        block = jax.checkpoint(block)
    i0 = current(jnp.asarray(0.0), x, c)
    carry0 = (jnp.asarray(0), x, c, i0, jnp.asarray(False), jnp.asarray(n_steps * h, dtype=x.dtype))
    carry, (ds, cs) = jax.lax.scan(block, carry0, None, length=n_steps // spb)
    disp = jnp.concatenate([plant.displacements(x)[None], ds.reshape(-1, ds.shape[-1])], axis=0)
    cur = jnp.concatenate([i0[None], cs.reshape(-1, cs.shape[-1])], axis=0)
    return disp, cur, carry[5]
