"""The ETDRK4 step loop as it was before the fused sweep step (a baseline for bench_sweep only).

Per step: the nonlinear part as written (a float64 library sine/cosine for every phi_d and
imbalance value at each of the four stages), the metrics updated sample by sample, small
products as ``matmul``. Same scheme, guard, stop and metrics as :func:`rotorjax.etd.run`
(metrics only: no series, outputs or checkpointing). :func:`use_previous_products` restores
``matmul`` in the controllers too (call it once, before tracing).
"""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from rotorjax import etd
from rotorjax._solution import AbstractIntegrator, Solution, onto_gap
from rotorjax.etd import STEP_TARGET, _linear_part, _nice_step, phi_functions, spectral_radius
from rotorjax.metrics import MetricsAccumulator


def mv(M, v):
    return jnp.matmul(M, v[..., None])[..., 0]


def use_previous_products() -> None:
    """``matmul`` for every small product of the controllers (as before)."""
    from rotorjax.controllers import adr, fixed_gain

    adr.mv = mv
    fixed_gain.mv = mv


def _nonlinear_part(loop, L):
    plant, ctrl = loop.plant, loop.controller
    if plant.is_linear:
        B = plant.linearise()[1]
        K = ctrl.feedback_matrix(plant)

        def N(t, x, c):
            u = ctrl.output(t, c, x, plant)
            v = u if K is None else u + mv(K, x)
            return mv(B, v) + plant.forcing(t), ctrl.rates(t, c, x, plant)

        return N

    def N_general(t, x, c):
        dx, dc = loop.vector_field(t, (x, c))
        return dx - mv(L, x), dc

    return N_general


def _make_stages(loop, L, h):
    E, p1, p2, p3 = phi_functions(L * h)
    Eh, p1h, _, _ = phi_functions(L * (h / 2))
    F1, F2, F3 = p1 - 3.0 * p2 + 4.0 * p3, 2.0 * p2 - 4.0 * p3, -p2 + 4.0 * p3
    half, eps = h / 2, 1e-9 * h
    N = _nonlinear_part(loop, L)

    def add(c, *terms):
        return jax.tree.map(lambda a, *ds: a + sum(ds[1:], ds[0]), c, *terms)

    def scale(s, tree):
        return jax.tree.map(lambda a: s * a, tree)

    def step(t, x, c):
        nu_x, nu_c = N(t + eps, x, c)
        a_x = mv(Eh, x) + half * (mv(p1h, nu_x))
        a_c = add(c, scale(half, nu_c))
        na_x, na_c = N(t + half, a_x, a_c)
        b_x = mv(Eh, x) + half * (mv(p1h, na_x))
        b_c = add(c, scale(half, na_c))
        nb_x, nb_c = N(t + half, b_x, b_c)
        c_x = mv(Eh, a_x) + half * (mv(p1h, 2.0 * nb_x - nu_x))
        c_c = add(c, scale(h, nb_c))
        nc_x, nc_c = N(t + h - eps, c_x, c_c)
        x1 = mv(E, x) + h * (mv(F1, nu_x) + mv(F2, na_x + nb_x) + mv(F3, nc_x))
        c1 = add(c, scale(h / 6, nu_c), scale(h / 3, na_c), scale(h / 3, nb_c), scale(h / 6, nc_c))
        return x1, c1, c_x

    return step


def run(loop, x0, t_end, settings):
    h = float(settings.dt)
    n_steps = int(round(float(t_end) / h))
    loop = loop.prepared()
    plant = loop.plant
    x, c = loop.initial_state(x0)
    stages = _make_stages(loop, _linear_part(loop), h)
    tol = float(settings.max_step_error)
    acc0 = MetricsAccumulator.start(plant.displacements(x), settings.steps_per_bin, h,
                                    plant.synchronous_frequency, plant.clearance)

    def held(take, new, old):
        return jax.tree.map(lambda a, b: jnp.where(take, a, b), new, old)

    def advance(carry):
        k, x, c, acc, t_stop, stopped, refused, bad, err_max = carry
        x1, c1, x_low = stages(k.astype(x.dtype) * h, x, c)
        scale = jnp.maximum(plant.clearance, jnp.max(jnp.abs(plant.displacements(x))))
        err = jnp.max(jnp.abs(plant.displacements(x1) - plant.displacements(x_low))) / scale
        finite = jnp.all(jnp.isfinite(x1))
        for leaf in jax.tree.leaves(c1):
            finite = finite & jnp.all(jnp.isfinite(leaf))
        if settings.stop_at_clearance:
            x1, c1, hit, frac = onto_gap(plant, x, c, x1, c1)
        else:
            hit, frac = jnp.asarray(False), jnp.asarray(1.0, dtype=x.dtype)
        active = ~(stopped | refused | bad)
        unresolved = active & (err > tol)
        nonfinite = active & ~finite & ~unresolved
        take = active & ~unresolved & ~nonfinite
        x1, c1 = held(take, (x1, c1), (x, c))
        acc1 = held(take, acc.update(k + 1, plant.displacements(x1)), acc)
        kf = k.astype(x.dtype)
        t_stop1 = jnp.where(take & hit, (kf + frac) * h, t_stop)
        err_max1 = jnp.where(active & ~jnp.isnan(err), jnp.maximum(err_max, err), err_max)
        return (jnp.where(take, k + 1, k), x1, c1, acc1, t_stop1, stopped | (take & hit), refused | unresolved,
                bad | nonfinite, err_max1), None

    zero = jnp.zeros((), dtype=x.dtype)
    false = jnp.asarray(False)
    carry0 = (jnp.asarray(0), x, c, acc0, jnp.asarray(n_steps * h, dtype=x.dtype), false, false, false, zero)
    spb = settings.steps_per_bin

    def one_bin(cr_snap, _):
        cr, snap = cr_snap
        snap = held(cr[5] | cr[6] | cr[7], snap, cr[:3])
        cr, _ = jax.lax.scan(lambda cc, _: advance(cc), cr, None, length=spb)
        return ((*cr[:3], cr[3].close_bin(), *cr[4:]), snap), None

    (carry, snap), _ = jax.lax.scan(one_bin, (carry0, (carry0[0], x, c)), None, length=n_steps // spb)
    k, x, c, acc, t_stop, stopped, refused, bad, err_max = carry
    metrics = acc.finish(plant.clearance, allow_short=settings.allow_short, nonfinite=bad, step_unstable=refused)
    k_s, x_s, c_s = jax.lax.stop_gradient(snap)
    rho = spectral_radius(loop, k_s.astype(x.dtype) * h, x_s, c_s)
    limit = jnp.minimum(h / 2, STEP_TARGET / jnp.where(rho > 0, rho, jnp.inf))
    return Solution(metrics=metrics, final_state=x, final_controller_state=c, stopped=stopped, steps=k,
                    dt_suggested=jnp.where(refused, _nice_step(limit), jnp.nan), step_error=err_max, t_stop=t_stop,
                    labels=plant.displacement_labels)


class PreviousETDRK4(AbstractIntegrator):
    """:class:`rotorjax.ETDRK4`'s settings run by the previous step loop (:func:`run`)."""

    settings: etd.ETDRK4 = eqx.field(static=True, default=etd.ETDRK4())
    batched: ClassVar[bool] = True

    def run(self, loop, x0, t_end, save_series=False):
        return run(loop, x0, t_end, self.settings)

    def describe(self):
        return "ETDRK4 (previous step loop)"
