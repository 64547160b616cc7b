"""Robust tuning (:func:`tune_robust`): the objective J over a fixed Monte Carlo sample of uncertain
plant parameters, vmapped, reduced by a risk measure; and a held-out report (:func:`holdout_report`).

Objective
---------
With ``p_s`` (s = 1..S) the training samples of the uncertain parameters (drawn once, seeded) and
``J(theta; p)`` the tuning objective of :mod:`rotorjax.tuning` (mean over the operating points) at
log-gains ``theta`` with the plant's parameters ``p``, the per-sample losses are
``L_s(theta) = J(theta; p_s)``, evaluated in one ``jax.vmap`` over the samples, and the robust loss is

    mean          R = (1/S) sum_s L_s
    worst         R = max_s L_s                       (the plain maximum; its gradient is that of
                                                       the worst sample, a subgradient at ties)
    cvar:ALPHA    R = CVaR_alpha(L) = (1/m) [sum_{j<=floor(m)} L_(j) + (m - floor(m)) L_(floor(m)+1)],
                  m = (1 - alpha) S, L_(1) >= L_(2) >= ... the losses sorted in decreasing order:
                  the mean of the worst (1 - alpha) fraction, the boundary sample weighted by the
                  fraction of it inside (by sorting; the value equals the Rockafellar-Uryasev form
                  min_t t + sum_s max(L_s - t, 0) / ((1 - alpha) S)).

``alpha`` in [0, 1): ``cvar:0`` is the mean; ``alpha -> 1`` approaches the worst case (CVaR with
m < 1 is the worst sample). The constraints on current and touchdown are J's own terms (the
current penalty and the touchdown term), so each sample pays for its own excess current and touchdown.

Samples replace plant parameters through :func:`rotorjax.set_params` (traced under ``vmap``; the
concrete samples are validated first with the plant's parameter table: a sample outside it, e.g. a
negative damping drawn from N(mu, sigma), is refused with a one-line ``ValueError``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import etd
from ..params import get_param, set_params
from ._distributions import Distribution, Risk, draw_samples
from ._objective import Objective, _mean_terms
from ._optimise import _check_loops, _start, tune
from ._parameters import OBSERVER_POLES, _check_name, _log_layout, _values, set_tunable

def _check_uncertain(loops, uncertain, tuned):
    if not uncertain:
        raise ValueError("robust tuning needs at least one uncertain parameter")
    for name, dist in uncertain.items():
        _check_name(loops[0], name, "uncertain")
        if name in tuned:
            raise ValueError(f"uncertain: {name} is tuned; an uncertain parameter cannot be tuned")
        if name == OBSERVER_POLES or np.ndim(get_param(loops[0], name)) != 0:
            raise ValueError(f"uncertain: {name} is not a scalar parameter")
        if not isinstance(dist, Distribution):
            raise ValueError(f"uncertain: {name} needs a Distribution, got {dist!r}")


def _validate_samples(loops, names, samples):
    """Every sample through the plant's parameter table (concrete values): one line on the first bad one."""
    for k, row in enumerate(np.asarray(samples)):
        values = dict(zip(names, row.tolist()))
        try:
            set_params(loops[0], values)
        except ValueError as exc:
            shown = ", ".join(f"{n} = {v:.6g}" for n, v in values.items())
            raise ValueError(f"uncertain: sample {k} ({shown}) is outside the plant's parameters: {exc}") from None


# ---- the sampled losses, vmapped ----------------------------------------------------------------------
def sample_terms(theta, loops, layout, x0, t_end, settings, objective, names, samples):
    """J's terms (mean over ``loops``) at log-gains ``theta`` for each row of ``samples`` (S, P), the
    P parameters ``names`` set with :func:`rotorjax.set_params`: dict of (S,) arrays, one ``jax.vmap``."""

    def one(row):
        lps = [set_params(lp, {n: row[j] for j, n in enumerate(names)}) for lp in loops]
        return _mean_terms(theta, lps, layout, x0, t_end, settings, objective)

    return jax.vmap(one)(jnp.asarray(samples, float))


def robust_loss(theta, loops, layout, x0, t_end, settings, objective, names, samples, risk: Risk):
    """``(risk of the per-sample losses, per-sample terms)`` at log-gains ``theta`` (module docstring)."""
    terms = sample_terms(theta, loops, layout, x0, t_end, settings, objective, names, samples)
    return risk.reduce(terms["total"]), terms


def robust_value_and_grad(theta, loops, layout, x0, t_end, settings, objective, names, samples, risk: Risk):
    """``((R, per-sample terms), dR/dtheta)`` as ``jax.value_and_grad(robust_loss, has_aux=True)`` gives them.

    Computed as ``vmap`` over the samples of each sample's ``value_and_grad`` (reverse mode through its
    ETDRK4 run, :func:`rotorjax.tuning.trajectory`), then the chain rule ``dR/dtheta = sum_s (dR/dL_s)
    dL_s/dtheta`` with ``dR/dL_s`` the gradient of the reduction (:meth:`Risk.reduce`: 1/S for the mean,
    1 at the worst sample, the CVaR weights / m): the same derivative; reverse mode through a ``vmap``
    of the run, the other order, does not trace (JAX's batching of the metrics' update)."""

    def one(row):
        lps = [set_params(lp, {n: row[j] for j, n in enumerate(names)}) for lp in loops]

        def J(th):
            terms = _mean_terms(th, lps, layout, x0, t_end, settings, objective)
            return terms["total"], terms

        (_, terms), g = jax.value_and_grad(J, has_aux=True)(theta)
        return terms, g

    terms, grads = jax.vmap(one)(jnp.asarray(samples, float))
    value, weights = jax.value_and_grad(risk.reduce)(terms["total"])
    return (value, terms), weights @ grads


_STATIC = (2, 4, 5, 6, 7, 9)
_ROBUST_VALUE_AND_GRAD = jax.jit(robust_value_and_grad, static_argnums=_STATIC)
_ROBUST_VALUE = jax.jit(robust_loss, static_argnums=_STATIC)


@dataclass(frozen=True)
class RobustResult:
    """Outcome of :func:`tune_robust`.

    initial, tuned : {name: value} as stored on the loop (the start and the robust gains).
    loss_initial, loss_tuned : the risk R of the training losses at those gains.
    history : (steps + 1,) R per Adam step. risk : the :class:`Risk`. objective : :class:`Objective`.
    names, samples : the uncertain parameters and the (S, P) training samples.
    losses_initial, losses_tuned : (S,) per-sample J at the start and at the robust gains.
    loss_check : R at the robust gains with half the step (a discretisation check; None for a
        sampled-data loop, whose step is its controller's).
    """

    initial: dict
    tuned: dict
    loss_initial: float
    loss_tuned: float
    history: np.ndarray
    risk: Risk
    objective: Objective
    names: tuple
    samples: np.ndarray
    losses_initial: np.ndarray
    losses_tuned: np.ndarray
    loss_check: float | None = None


def tune_robust(
    loops,
    uncertain: dict,
    names=("dG", "dH"),
    x0=None,
    t_end: float = 2.0,
    steps: int = 30,
    learning_rate: float = 0.2,
    settings: etd.ETDRK4 = etd.ETDRK4(),
    *,
    risk: Risk = Risk("mean"),
    samples: int = 16,
    seed: int = 0,
    objective: Objective = Objective(),
    start: dict | None = None,
) -> RobustResult:
    """Minimise the risk of J over Monte Carlo samples of uncertain plant parameters (module docstring).

    Parameters
    ----------
    loops : a closed loop or a list (the operating points, as :func:`rotorjax.tuning.tune`).
    uncertain : {name: :class:`Distribution`}, scalar plant (or controller) parameters not tuned,
        e.g. ``{"ci": parse_distribution("U(40,80)")}`` (values in the parameter's units, N s/m).
    names : the tuned parameters (as :func:`tune`; log-parametrised).
    x0, t_end, learning_rate, settings : as :func:`tune` (one horizon, s).
    steps : Adam steps (>= 1); the best iterate seen is returned.
    risk : :class:`Risk` (mean, worst, cvar:ALPHA). samples : S, training samples (>= 1).
    seed : seed of the training samples (``numpy.random.default_rng``).
    objective : J's weights (:class:`Objective`: the current bound and penalty, the touchdown term).
    start : {name: value} to start from instead of the loops' own values.
    """
    loops = _check_loops(loops)
    names = tuple(names)
    if not names or len(set(names)) != len(names):
        raise ValueError(f"tune_robust: give distinct parameter names to tune, got {names}")
    _check_uncertain(loops, uncertain, names)
    if not isinstance(risk, Risk):
        raise ValueError(f"tune_robust: risk must be a Risk, got {risk!r}")
    if isinstance(steps, bool) or int(steps) != steps or int(steps) < 1:
        raise ValueError(f"tune_robust: steps must be >= 1, got {steps}")
    for what, v in (("t_end", t_end), ("learning_rate", learning_rate)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"tune_robust: {what} must be a finite number > 0, got {v!r}")
    unames = tuple(uncertain)
    train = draw_samples(uncertain, samples, seed)
    _validate_samples(loops, unames, train)
    initial = _start(loops[0], names)
    begin = initial if start is None else {**initial, **_start(set_tunable(loops[0], start), tuple(start))}
    if x0 is None:
        from ..simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    x0 = jnp.asarray(x0, float)
    layout, theta0 = _log_layout(initial)
    _, theta = _log_layout(begin)
    args = (loops, layout, x0, float(t_end), settings, objective, unames, jnp.asarray(train), risk)

    opt = optax.adam(learning_rate)
    state = opt.init(theta)
    history, best = [], (math.inf, theta, None)
    for k in range(int(steps) + 1):
        (loss, terms), g = _ROBUST_VALUE_AND_GRAD(theta, *args)
        loss = float(loss)
        history.append(loss)
        if not math.isfinite(loss) or not bool(jnp.all(jnp.isfinite(g))):
            break
        if loss < best[0]:
            best = (loss, theta, np.asarray(terms["total"]))
        if k == int(steps):
            break
        updates, state = opt.update(g, state)
        theta = optax.apply_updates(theta, updates)
    if best[2] is None:
        raise ValueError("tune_robust: the robust loss is not finite at the start")
    loss0, terms0 = _ROBUST_VALUE(theta0, *args)
    finer = settings.refined()
    check = None
    if finer is not None:
        check = float(_ROBUST_VALUE(best[1], loops, layout, x0, float(t_end), finer, objective, unames,
                                    jnp.asarray(train), risk)[0])
    lay = {n: (s, k) for n, s, k in layout}
    tuned = {n: (np.asarray(v).tolist() if n == OBSERVER_POLES else float(v)) for n, v in _values(best[1], lay).items()}
    return RobustResult(initial, tuned, float(loss0), best[0], np.asarray(history), risk, objective, unames, train,
                        np.asarray(terms0["total"]), best[2], check)


def training_risk(loops, values: dict, result: RobustResult, x0=None, t_end: float = 2.0,
                  settings: etd.ETDRK4 = etd.ETDRK4()) -> float:
    """The risk R of other gains ``values`` ({name: value}, stored units; e.g. the nominal design's) on
    ``result``'s training samples, with its risk and objective: the number ``result.loss_tuned`` is
    compared with (same horizon ``t_end``, s, and ``settings``)."""
    loops = _check_loops(loops)
    start = _start(set_tunable(loops[0], values), tuple(values))
    if x0 is None:
        from ..simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    layout, theta = _log_layout(start)
    return float(_ROBUST_VALUE(theta, loops, layout, jnp.asarray(x0, float), float(t_end), settings, result.objective,
                               result.names, jnp.asarray(result.samples), result.risk)[0])


def tune_nominal(loops, uncertain: dict, names=("dG", "dH"), x0=None, t_end: float = 2.0, steps: int = 30,
                 learning_rate: float = 0.2, settings: etd.ETDRK4 = etd.ETDRK4(), *,
                 objective: Objective = Objective(), start: dict | None = None):
    """:func:`rotorjax.tuning.tune` at the distributions' centres (:attr:`Distribution.nominal`), the
    same steps and objective, no refinement: the design a robust one is compared with. Returns its
    :class:`TuneResult`."""
    loops = _check_loops(loops)
    _check_uncertain(loops, uncertain, tuple(names))
    centre = {n: d.nominal for n, d in uncertain.items()}
    nominal = [set_params(lp, centre) for lp in loops]
    return tune(nominal, names, x0=x0, t_end=float(t_end), steps=steps, learning_rate=learning_rate,
                settings=settings, effort_weight=objective.effort_weight, current_max=objective.current_max,
                current_penalty=objective.current_penalty, checkpoint=objective.checkpoint,
                growth_weight=objective.growth_weight, touchdown_weight=objective.touchdown_weight,
                max_refinements=0, start=start)


# ---- the held-out report --------------------------------------------------------------------------------
QUANTILES = (0.05, 0.5, 0.95)
"""The quantiles of the held-out report."""


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 6))
def _holdout_runs(values, loops, x0, t_end, settings, objective, names, samples):
    from ._summary import _forward

    def one(row):
        out = []
        for lp in loops:
            lp = set_params(set_tunable(lp, values), {n: row[j] for j, n in enumerate(names)})
            res, _, peak, terms = _forward(lp, x0, t_end, settings, objective)
            m = res.metrics
            out.append((m.final_amplitude, m.max_displacement, peak, m.growth_rate, m.unstable, m.determined,
                        m.status, m.touched, terms["total"]))
        return tuple(jnp.stack(v) for v in zip(*out))  # each (P_loops,)

    return jax.vmap(one)(samples)


def holdout_report(loops, values: dict, uncertain: dict, samples, x0=None, t_end: float = 2.0,
                   settings: etd.ETDRK4 = etd.ETDRK4(), objective: Objective = Objective()) -> dict:
    """Forward runs of every operating point at every held-out sample with the gains ``values``
    ({name: value}, stored units), vmapped; the distribution over all (sample, operating point) runs.

    ``samples`` : (M, P) values of the parameters ``uncertain`` (its keys, in order; e.g.
    :func:`draw_samples` with a seed other than the training one).

    Returns a dict: ``runs`` (M x operating points), and for ``amplitude`` (the metrics'
    ``final_amplitude``: the largest displacement over the run's last 0.5 s, m), ``peak_current``
    (the largest control current of any axis, A) and ``growth_rate`` (envelope growth over the last
    second, 1/s) a dict of ``q5``, ``q50``, ``q95``, ``max`` and ``defined`` (the number of runs that
    define the metric; the statistics are over those, None where none does); ``loss`` (J) likewise;
    ``unstable`` (fraction of runs whose verdict is unstable, of the determined runs),
    ``touchdown`` (fraction that reached the air gap or touched a retainer), ``undetermined``
    (fraction whose verdict is undetermined: a numerical failure, not physics), ``amplitude_runs``
    and ``peak_current_runs`` (every run's amplitude, m, and peak current, A, sample-major; None
    where undefined).
    """
    from ..metrics import REACHED_GAP

    loops = _check_loops(loops)
    names = tuple(uncertain)
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(names) or samples.shape[0] < 1:
        raise ValueError(f"holdout_report: samples must be (M, {len(names)}), got {samples.shape}")
    _validate_samples(loops, names, samples)
    if x0 is None:
        from ..simulate import default_initial_state

        x0 = default_initial_state(loops[0].plant)
    values = {n: jnp.asarray(v, float) for n, v in values.items()}
    amp, maxd, peak, growth, unstable, determined, status, touched, loss = (
        np.asarray(a).reshape(-1) for a in _holdout_runs(values, list(loops), jnp.asarray(x0, float), float(t_end),
                                                         settings, objective, names, jnp.asarray(samples)))

    def stats(a):
        a = a[np.isfinite(a)]
        if a.size == 0:
            return {"q5": None, "q50": None, "q95": None, "max": None, "defined": 0}
        q = np.quantile(a, QUANTILES)
        return {"q5": float(q[0]), "q50": float(q[1]), "q95": float(q[2]), "max": float(np.max(a)),
                "defined": int(a.size)}

    n = amp.size
    determined = determined.astype(bool)
    return {"runs": int(n), "amplitude": stats(amp), "max_displacement": stats(maxd), "peak_current": stats(peak),
            "growth_rate": stats(growth), "loss": stats(loss),
            "unstable": float(np.mean(unstable.astype(bool) & determined)),
            "touchdown": float(np.mean(determined & ((status == REACHED_GAP) | touched.astype(bool)))),
            "undetermined": float(np.mean(~determined)),
            "amplitude_runs": [float(a) if np.isfinite(a) else None for a in amp],
            "peak_current_runs": [float(a) if np.isfinite(a) else None for a in peak]}
