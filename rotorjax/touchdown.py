"""What a run on the retainer (back-up) bearing did: first contact, peak penetration and force, backward whirl.

The contact itself is :class:`rotorjax.Retainer` (its module gives the force law). This module
reports a run of a loop whose plant is a retainer:

- :func:`touchdown_report`: a fixed-step run (:class:`rotorjax.ETDRK4`) sampled once per step
  (traceable, ``jax.vmap`` over loops: a grid of frictions or speeds in one program);
- :func:`touchdown_from_solution`: the same report from the saved states of an adaptive run
  (:func:`rotorjax.simulate` with :class:`rotorjax.SolverSettings`), sampled at its
  ``sample_rate``.

Definitions (samples ``t_k`` of the run, up to the last step taken; per retainer station the
penetration ``delta = r - c_r``, the normal force ``F_n`` and the whirl rate
``w = s (x y' - y x') / r^2``, positive along the spin ``s``):

- in contact: some station has ``delta > 0`` at the sample;
- ``first_contact_time``: the first crossing of ``delta = 0``, linearly interpolated between
  the two samples around it, s;
- ``contact_speed``: the rotor speed Omega at that time, rad/s (``Omega(t)`` under a run-up:
  wrap ``rotorjax.RunUp(rotorjax.Retainer(plant), profile)``, so that the friction's ``Omega R``
  follows the speed too);
- ``peak_penetration``: the largest sampled ``delta``, m (0 without contact); ``peak_force``: the
  largest sampled ``F_n``, N;
- ``contact_share``: the share of samples in contact, 0..1;
- the final window: the samples of the final 20 % of the run (``t_k >= 0.8 t_final``);
  ``final_contact_share``: the share of its samples in contact, 0..1;
- ``whirl_rate``: the mean of ``w`` over the (sample, station) pairs in contact in the final
  window, rad/s (NaN where none is in contact);
- ``backward_whirl``: the rotor stays on the ring (``final_contact_share >= 0.5``) and whirls
  against its spin there (``whirl_rate < 0``, with ``Omega > 0`` at the run's end): friction-driven backward whirl.
  A rotor that bounces on the ring (intermittent contact, ``final_contact_share < 0.5``) does not
  count, whatever the sign of its few contact samples' mean.

A run the integrator could not resolve (status ``step_unstable`` or ``nonfinite``) has no report:
every number NaN, ``contact`` and ``backward_whirl`` False, its verdict ``undetermined``.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

FINAL_SHARE = 0.2
"""The final share of a run over which ``whirl_rate`` and ``backward_whirl`` are taken."""
HELD_SHARE = 0.5
"""The least ``final_contact_share`` of a rotor held on the ring (``backward_whirl``)."""


class TouchdownReport(eqx.Module):
    """A run's contact with the retainer (module docstring: the definitions).

    Attributes (arrays: a grid's shape under ``vmap``)
    ----------
    contact : bool. first_contact_time : s. contact_speed : rad/s. peak_penetration : m.
    peak_force : N. contact_share : 0..1. final_contact_share : 0..1. whirl_rate : rad/s.
    backward_whirl : bool.
    samples : int, the samples counted. metrics : the run's :class:`rotorjax.Metrics`.
    """

    contact: object
    first_contact_time: object
    contact_speed: object
    peak_penetration: object
    peak_force: object
    contact_share: object
    final_contact_share: object
    whirl_rate: object
    backward_whirl: object
    samples: object
    metrics: object

    @property
    def verdict(self):
        """``"touchdown"`` where the rotor touched the retainer, else the run's verdict
        (``stable``/``unstable``/``undetermined``); a str, or a numpy array of str for grids."""
        v = np.where(np.asarray(self.contact), "touchdown", np.asarray(self.metrics.verdict))
        return str(v) if v.ndim == 0 else v

    def as_dict(self) -> dict:
        """The report as plain Python values (one run): None for NaN."""
        def num(v):
            v = float(np.asarray(v))
            return v if np.isfinite(v) else None

        return {"verdict": self.verdict, "contact": bool(self.contact),
                "first_contact_time": num(self.first_contact_time), "contact_speed": num(self.contact_speed),
                "peak_penetration": num(self.peak_penetration), "peak_force": num(self.peak_force),
                "contact_share": num(self.contact_share), "final_contact_share": num(self.final_contact_share),
                "whirl_rate": num(self.whirl_rate),
                "backward_whirl": bool(self.backward_whirl)}


def _retainer_of(loop):
    from .plants._capabilities import HasTouchdownBearing

    plant = loop.plant
    if not isinstance(plant, HasTouchdownBearing):
        raise ValueError(f"the loop's plant ({type(plant).__name__}) has no retainer: wrap it in rotorjax.Retainer")
    return plant


def _sample(plant, t, x):
    """Per sample: ``(t, max delta, max F_n, sum of w in contact, stations in contact)``."""
    _, delta, fn, whirl = plant.contact(x)
    inside = delta > 0
    return (jnp.asarray(t, dtype=delta.dtype), jnp.max(delta), jnp.max(fn),
            jnp.sum(jnp.where(inside, whirl, 0.0)), jnp.sum(inside))


def _speed_at(plant, t):
    """Rotor speed at time ``t`` (s), rad/s: the rate of :meth:`~rotorjax.AbstractPlant.rotor_angle`
    over ``synchronous_frequency / omega`` (``omega`` itself at constant speed; ``Omega(t)`` for a
    run-up, :class:`rotorjax.RunUp`)."""
    rate = jax.jvp(plant.rotor_angle, (t,), (jnp.ones_like(t),))[1]
    sync, omega = plant.synchronous_frequency, plant.omega
    return jnp.where(sync != 0, rate * omega / jnp.where(sync != 0, sync, 1.0), omega)


def _summarise(plant, samples, taken, metrics):
    t, dmax, fmax, wsum, n_in = samples
    inside = (n_in > 0) & taken
    n = jnp.sum(taken)
    contact = jnp.any(inside)
    k = jnp.argmax(inside)  # first sample in contact (0 where none)
    km = jnp.maximum(k - 1, 0)
    d0, d1 = dmax[km], dmax[k]
    frac = jnp.where((k > 0) & (d1 > d0), -d0 / jnp.where(d1 > d0, d1 - d0, 1.0), 0.0)
    t_first = t[km] + frac * (t[k] - t[km])
    nan = jnp.full((), jnp.nan, dtype=dmax.dtype)
    t_last = jnp.max(jnp.where(taken, t, -jnp.inf))
    final = taken & (t >= (1.0 - FINAL_SHARE) * t_last)
    w_n = jnp.sum(jnp.where(final, n_in, 0))
    w_mean = jnp.where(w_n > 0, jnp.sum(jnp.where(final, wsum, 0.0)) / jnp.maximum(w_n, 1), nan)
    final_share = jnp.sum(final & inside) / jnp.maximum(jnp.sum(final), 1)
    omega = jnp.asarray(_speed_at(plant, t_last), dtype=dmax.dtype)
    backward = (final_share >= HELD_SHARE) & (omega > 0) & (w_mean < 0)

    from .metrics import NONFINITE, STEP_UNSTABLE

    undefined = (metrics.status == STEP_UNSTABLE) | (metrics.status == NONFINITE)

    def defined(v):
        return jnp.where(undefined, nan, v)

    return TouchdownReport(
        contact=contact & ~undefined,
        first_contact_time=defined(jnp.where(contact, t_first, nan)),
        contact_speed=defined(jnp.where(contact, _speed_at(plant, t_first), nan)),
        peak_penetration=defined(jnp.maximum(0.0, jnp.max(jnp.where(taken, dmax, -jnp.inf)))),
        peak_force=defined(jnp.max(jnp.where(taken, fmax, 0.0))),
        contact_share=defined(jnp.sum(inside) / n),
        final_contact_share=defined(final_share),
        whirl_rate=defined(w_mean),
        backward_whirl=backward & ~undefined,
        samples=n, metrics=metrics)


@eqx.filter_jit
def touchdown_report(loop, x0, t_end: float, settings) -> TouchdownReport:
    """Run ``loop`` with a fixed-step integrator and report its contact with the retainer.

    Parameters
    ----------
    loop : :class:`rotorjax.ClosedLoop` whose plant is a :class:`rotorjax.Retainer`.
    x0 : (n_states,) initial plant state, SI units. t_end : s (a whole multiple of 0.05 s).
    settings : :class:`rotorjax.ETDRK4` (an integrator that samples ``outputs`` once per step).
        A stiff contact needs a step that resolves it (module docstring of
        :mod:`rotorjax.plants._retainer`); an unresolved step gives status ``step_unstable``
        and an undefined report.

    Returns
    -------
    :class:`TouchdownReport` (module docstring: the definitions); compiled once per loop
    structure (``equinox.filter_jit``; ``t_end`` and ``settings`` static) and traceable
    (``jax.vmap`` over loops).
    """
    plant = _retainer_of(loop)

    def sample(t, x, c):
        return _sample(plant, t, x)

    sol = settings.run(loop, x0, t_end, outputs=sample)
    k = jnp.arange(sol.outputs[0].shape[0])
    taken = (k < sol.steps) | ((k == sol.steps) & ~sol.stopped)
    return _summarise(plant, sol.outputs, taken, sol.metrics)


def touchdown_from_solution(loop, solution) -> TouchdownReport:
    """The :class:`TouchdownReport` of an adaptive run of ``loop`` (its saved states).

    Parameters
    ----------
    loop : the :class:`rotorjax.ClosedLoop` that was run (plant: a :class:`rotorjax.Retainer`).
    solution : its :class:`rotorjax.Solution` from :func:`rotorjax.simulate` with
        :class:`rotorjax.SolverSettings` (``states`` (N, n_states) at ``ts`` (N,), s).

    The samples are the saved series' (``sample_rate``, default 2 kHz): peaks between samples
    are not seen (a fixed-step run with a small step, :func:`touchdown_report`, sees them).
    """
    plant = _retainer_of(loop)
    if solution.states is None or solution.ts is None:
        raise ValueError("touchdown_from_solution needs a solution with saved states (an adaptive run of "
                         "rotorjax.simulate); use touchdown_report for a fixed-step run")
    samples = jax.vmap(lambda t, x: _sample(plant, t, x))(solution.ts, solution.states)
    taken = solution.valid if solution.valid is not None else jnp.ones(solution.ts.shape, bool)
    return _summarise(plant, samples, taken, solution.metrics)
