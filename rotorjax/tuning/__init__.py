"""Gradient-based tuning of ADR weights and observer poles, and parameter sensitivities.

Objective (documented once; units)
----------------------------------
For a list of closed loops (operating points: speeds, imbalances) the loss is
the mean over the points of

    J = (1/(N+1)) sum_k |d(t_k)|^2 / d_ref^2                       (displacement)
      + effort_weight  (1/(N+1)) sum_k |i(t_k)|^2 / i_ref^2          (control effort)
      + current_penalty (1/(N+1)) sum_k sum_j max(|i_j(t_k)| - current_max, 0)^2 / i_ref^2
      + growth_weight  (max(g, 0) / GROWTH_TOL)^2                    (envelope growth)
      + touchdown_weight (t_end - t_stop) / t_end                    (touchdown)

over the ``N + 1`` samples ``t_k = k dt`` (dt = 0.5 ms) of a fixed-step ETDRK4
run (:mod:`rotorjax.etd`) over ``[0, t_end]``, with ``d(t)`` all of the plant's
displacement signals (m; the hub's shaft and rim, the shaft's four sensors),
``d_ref = 1 mm`` (:data:`D_REF`) and ``i_ref = 1 A`` (:data:`I_REF`), so every
term is dimensionless and O(1) for millimetre motion and ampere currents.
The first term is the time mean of the squared displacement (the time integral
divided by ``t_end``). :func:`terms_from_series` returns the five terms
unweighted (``displacement``, ``effort``, ``penalty``, ``growth`` -- only where
``growth_weight > 0`` -- and ``touchdown``) with their weighted sum ``total`` = J.
``i(t)`` is the controller's command converted to coil current, A, per axis
(:func:`control_current`):

- Jeffcott (Eq. 5.11: the command is an acceleration ``u``, m/s^2, added to
  ``(Kx x + Ki ic)/m``): ``i = m u / Ki``, the current that produces the force
  ``m u`` through the current stiffness ``Ki`` (N/A).
- hub (Eq. 5.49: the command is a current, ``i = ic - u`` per bearing):
  ``i = -u``, the controller's share of each bearing's coil current.
- shaft (Eq. 5.85-5.93: the command ``u`` is the commanded control current of
  each axis, ``z' = (2 IB (u - KF x) - z)/tau``): ``i = u``, the current added
  to the coil pair around the bias ``IB``.

The plant's own levitation (the PD loop of the Jeffcott rotor and the hub,
the shaft's ``KF``) is not part of ``i``: it is not tuned. The penalty is a
squared hinge (continuous first derivative) on each axis' current beyond
``current_max``; its default is the bias current (:func:`bias_current`: 1 A for
the Jeffcott rotor and the hub, whose Kx, Ki are linearised at ib = 1 A, and the
shaft's ``IB`` = 0.225 A), the largest control current a differential coil pair
``IB +- i`` can carry without a coil current changing sign. ``current_max =
inf`` switches the penalty off; ``effort_weight = 0`` the effort. Defaults:
``effort_weight = 1e-3``, ``current_penalty = 1`` (a 1 A excess held over the
whole run costs as much as 1 mm rms displacement).

The touchdown term charges a run that reaches the air gap (``t_stop``: the
crossing time, interpolated inside the step, so the term is differentiable;
``t_stop = t_end`` for a run that stays inside) for the share of the horizon
after touchdown. The held samples after the stop already count in the
displacement term, but only at ``(gap / 1 mm)^2`` (4 for the hub's 2 mm): less
than a current excess of 2 A. With the default ``touchdown_weight = 100`` a
touchdown at t = 0 costs as much as 10 mm rms displacement over the whole run,
so the optimiser never prefers touching down to staying inside unless the
latter's current excess is about 10 A rms.

The growth term sees what a mean square over a short horizon barely does: a
slow instability (the shaft's internal damping grows at ~0.3 1/s, a factor 4
in amplitude over 5 s). ``g = ln(R2/R1) / W`` with R1, R2 the rms of ``|d|``
over the horizon's last two windows of ``W = 0.5 s``
(:func:`rotorjax.metrics.smooth_growth_rate`, the smooth analogue of the metrics'
``growth_rate``, which uses envelope maxima), scaled
by the verdict's threshold ``GROWTH_TOL = 0.1 1/s``: a run growing at the
threshold costs ``growth_weight``. Default ``growth_weight = 0`` (off); it
needs a horizon of at least 1 s.

Parameters are log-parametrised (``value = exp(theta)``; observer poles
``f_i = -exp(theta_i)``), which keeps weights positive and poles stable, and
optimised with ``optax.adam`` (step ``learning_rate`` in log space).

Gradients (which adjoint, and why)
----------------------------------
Gradients are reverse mode through the ``lax.scan`` of the ETDRK4 run
(:func:`trajectory`), not through diffrax: "discretise, then differentiate",
the exact derivative of the discrete scheme, so ``jax.grad`` agrees with
central differences of the same discrete loss to round-off (tests: 1e-4
relative on every tuned parameter). With a fixed step there is no step-size
controller to differentiate (diffrax's ``RecursiveCheckpointAdjoint`` would
differentiate an adaptive Tsit5 run whose step is set by the stiffest pole:
~70,000 steps for the shaft; ``BacksolveAdjoint`` is approximate and
integrates the unstable loops backwards). Memory vs time for a 5 s horizon
(10,000 steps): plain reverse mode stores each step's residuals (the four
ETDRK4 stages of state and controller state) -- O(steps); with
``checkpoint=True`` each 0.05 s block of 100 steps is wrapped in
``jax.checkpoint``, so only the 100 block-boundary carries plus one block's
residuals are stored and each block is recomputed once in the backward pass
(about one extra forward run of time). ``benchmarks/bench_gradient.py``
measures both (time of one gradient vs one forward run, peak memory).

Gradients through diffrax work as well (:func:`rotorjax.simulate` is
differentiable with its ``SolverSettings.adjoint``, default
``RecursiveCheckpointAdjoint``; tests/test_tuning.py compares the two gradients,
1e-4); tuning does not use them for cost. Because the optimiser sees only the
discrete loss, it can walk into gains whose closed loop the step resolves badly
(measured on the hub: J 0.27 at dt = 0.5 ms, 0.47 converged), so :func:`tune`
ends with a discretisation check: the tuned loss at ``dt / 2``, and more steps at
``dt / 2`` where the two differ by more than ``refine_tol``.

Sensitivities
-------------
:func:`sensitivity` differentiates a metric of one run (:data:`METRICS`) with
respect to any plant or controller parameter by the same machinery; the onset
speed dispatches to :func:`rotorjax.analysis.onset_sensitivity` (implicit
function theorem on the eigenvalues, no time integration).

Modules
-------
``_parameters`` (tunable names, get/set, observer poles, log parametrisation),
``_currents`` (command to coil current, bias current), ``_trajectory`` (the
differentiable ETDRK4 run), ``_objective`` (:class:`Objective`, J's terms, the
loss), ``_optimise`` (:func:`tune`, :func:`evaluate`), ``_robust`` (:func:`tune_robust` over
distributions of uncertain parameters, :func:`holdout_report`), ``_grid``
(:func:`grid_start`), ``_summary`` (:func:`summarize`), ``_sensitivity``
(:func:`sensitivity`, :data:`METRICS`); every public name is importable from
``rotorjax.tuning``.
"""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "_currents": ("bias_current", "control_current"),
    "_grid": ("GridStart", "grid_start"),
    "_weights": ("D_REF", "DEFAULT_CURRENT_PENALTY", "DEFAULT_EFFORT_WEIGHT", "DEFAULT_TOUCHDOWN_WEIGHT", "I_REF"),
    "_objective": ("Objective", "displacement_cost", "objective_terms", "terms_from_series",
                   "_loss", "_mean_terms"),  # the private two: tests and benchmarks import them
    "_optimise": ("TuneResult", "evaluate", "tune"),
    "_distributions": ("Distribution", "KINDS", "Risk", "draw_samples", "parse_distribution", "parse_risk"),
    "_robust": ("QUANTILES", "RobustResult", "holdout_report", "robust_loss", "robust_value_and_grad",
                "sample_terms", "training_risk", "tune_nominal", "tune_robust"),
    "_parameters": ("OBSERVER_POLES", "get_tunable", "set_tunable", "tunable_names"),
    "_sensitivity": ("METRICS", "P_SMOOTH", "SensitivityResult", "metric_value", "metric_values", "sensitivity"),
    "_summary": ("RunSummary", "summarize"),
    "_trajectory": ("trajectory",),
})
