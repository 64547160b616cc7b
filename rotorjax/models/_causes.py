"""Checks of a documented disagreement's cause: each compares an independent computation
(numpy/scipy closed forms of the scenario's loop) with a reference, and optionally with what
our own run of the loop measured.

A scenario that disagrees with its source under a preset records a
:class:`rotorjax.models.Disagreement` (our verdict, the cause in words, and one check from
this module). ``check.evaluate(loop, run)`` returns a :class:`CauseCheck`:

- ``loop``: the scenario's closed loop under the preset (``scenario.build(preset)``);
- ``run``: our simulation of it: anything with a ``metrics`` attribute
  (:class:`rotorjax.SimulationResult`, :class:`rotorjax.etd.ETDResult`, a report's run) or a
  :class:`rotorjax.Metrics` itself. Its ``stopped`` flag is used where present, else
  ``max_displacement >= clearance``.

The checks use only generic plant and loop methods (``loop.linear_matrix()``,
``plant.forcing(t)``, ``plant.displacement_matrix()``, ``plant.clearance``,
``plant.synchronous_frequency``, ``plant.default_state()``) and the named controller
parameters (``dG``, ``dH``, ``t_on_G``, ``t_on_H``, :func:`rotorjax.get_param`); none names a
model. Every computation is numpy/scipy: the matrix exponential (``scipy.linalg.expm``),
linear solves of the harmonic steady state, numpy eigenvalues and condition numbers, and
scipy's Sylvester solver. Units: SI unless a result's ``unit`` says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

__all__ = [
    "AdaptationTooSlow",
    "CauseCheck",
    "GapBeforeControl",
    "IllConditionedObserver",
    "ImbalanceBiasedObserver",
    "OnsetMovedByParameters",
    "Subcritical",
    "activation_time",
    "forcing_phasor",
    "linear_gap_time",
    "linear_trajectory",
    "max_real_part",
]


@dataclass(frozen=True)
class CauseCheck:
    """The outcome of one cause check.

    Attributes
    ----------
    name : the check's kind (``"gap_before_control"`` etc.).
    measured : the independently computed quantity, in ``unit``.
    reference : what it is compared with, in ``unit`` (``inf``/``nan`` where the
        reference does not exist, e.g. a run that did not stop).
    holds : whether the stated relation holds.
    relation : the relation in words, with its tolerances.
    unit : unit of ``measured`` and ``reference`` (``""``: dimensionless).
    values : further quantities the check computed, ``{name: float}`` (names carry their
        unit as a suffix: ``_s``, ``_mm``, ``_m``, ``_per_s``, ``_rad_s``).
    """

    name: str
    measured: float
    reference: float
    holds: bool
    relation: str
    unit: str
    values: dict = field(default_factory=dict)

    def quantity(self, key: str) -> float:
        """``measured``, ``reference`` or one of ``values`` by name (KeyError otherwise)."""
        if key == "measured":
            return self.measured
        if key == "reference":
            return self.reference
        return self.values[key]

    def as_dict(self) -> dict:
        """Plain JSON-serialisable dict (non-finite numbers as None)."""
        return {
            "name": self.name,
            "measured": _json_float(self.measured),
            "reference": _json_float(self.reference),
            "holds": bool(self.holds),
            "relation": self.relation,
            "unit": self.unit,
            "values": {k: _json_float(v) for k, v in self.values.items()},
        }

    def text(self) -> str:
        """One line: ``name: measured M unit vs reference R unit (relation): holds``."""
        held = "holds" if self.holds else "DOES NOT HOLD"
        unit = f" {self.unit}" if self.unit else ""
        return (f"{self.name}: measured {_fmt(self.measured)}{unit} vs reference "
                f"{_fmt(self.reference)}{unit} ({self.relation}): {held}")


def _json_float(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt(v) -> str:
    if v is None or not math.isfinite(float(v)):
        return "none"
    return f"{float(v):.4g}"


# ---- what a run measured ----------------------------------------------------------------
def _metrics(run):
    return getattr(run, "metrics", run)


def _stopped(run, clearance: float) -> bool:
    """Whether the run reached the air gap: its ``stopped`` flag, else max|d| >= clearance."""
    flag = getattr(run, "stopped", None)
    if flag is not None:
        return bool(np.asarray(flag))
    return float(np.asarray(_metrics(run).max_displacement)) >= clearance * (1.0 - 1e-9)


def _run_float(run, name: str) -> float:
    return float(np.asarray(getattr(_metrics(run), name)))


# ---- shared closed forms ----------------------------------------------------------------
def _param(loop, name: str, default: float) -> float:
    from ..params import get_param, parameter_names

    if name not in parameter_names(loop):
        return default
    return float(np.asarray(get_param(loop, name)))


def activation_time(loop) -> float:
    """When the loop's adaptation first acts, s: the smallest ``t_on_G`` (if ``dG != 0``) and
    ``t_on_H`` (if ``dH != 0``); ``inf`` for a loop without adaptive weights."""
    times = []
    if _param(loop, "dG", 0.0) != 0.0:
        times.append(_param(loop, "t_on_G", 0.0))
    if _param(loop, "dH", 0.0) != 0.0:
        times.append(_param(loop, "t_on_H", 0.0))
    return min(times) if times else math.inf


def max_real_part(loop) -> float:
    """Largest real part of the eigenvalues of the non-adaptive loop ``A - B K``
    (``loop.linear_matrix()``, numpy ``eigvals``), 1/s."""
    return float(np.max(np.linalg.eigvals(np.asarray(loop.linear_matrix(), dtype=float)).real))


def forcing_phasor(plant) -> tuple[np.ndarray, float]:
    """``(F, w)``: the imbalance forcing as ``forcing(t) = Re(F e^{i w t})`` (n_states,) complex,
    with ``w = plant.synchronous_frequency`` (rad/s); ``F = forcing(0) - i forcing(pi / (2 w))``.
    For ``w = 0`` the forcing is constant: ``F = forcing(0)``."""
    w = float(np.asarray(plant.synchronous_frequency))
    f0 = np.asarray(plant.forcing(0.0), dtype=float)
    if w <= 0.0:
        return f0.astype(complex), 0.0
    return f0 - 1j * np.asarray(plant.forcing(math.pi / (2.0 * w)), dtype=float), w


def _steady_state(A, F, w) -> np.ndarray:
    """Harmonic particular solution ``X`` of ``x' = A x + Re(F e^{i w t})``: ``(i w I - A) X = F``."""
    if not np.any(F):
        return np.zeros(A.shape[0], dtype=complex)
    return np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)


def _particular(loop):
    """``(A, X, w)``: ``A = loop.linear_matrix()`` and the particular solution of the imbalance
    forcing, ``x_p(t) = Re(X e^{i w t})`` (constant ``X`` for ``w = 0``)."""
    A = np.asarray(loop.linear_matrix(), dtype=float)
    F, w = forcing_phasor(loop.plant)
    if not np.any(F):
        return A, np.zeros(A.shape[0], dtype=complex), w
    if w > 0:
        return A, _steady_state(A, F, w), w
    return A, np.linalg.solve(-A, F.real).astype(complex), w


def linear_trajectory(loop, ts, x0=None) -> np.ndarray:
    """Exact trajectory (len(ts), n_states) of the non-adaptive linear loop on the ascending
    grid ``ts`` (s): ``x(t) = e^{A t} (x0 - Re X) + Re(X e^{i w t})`` (see
    :func:`linear_gap_time`), the homogeneous part propagated with ``scipy.linalg.expm`` of
    ``A`` times each grid interval (one matrix exponential for a uniform grid)."""
    import scipy.linalg

    A, X, w = _particular(loop)
    ts = np.asarray(ts, dtype=float)
    x0 = np.asarray(loop.plant.default_state() if x0 is None else x0, dtype=float)
    h = scipy.linalg.expm(A * ts[0]) @ (x0 - np.real(X))
    steps = np.diff(ts)
    uniform = steps.size and np.allclose(steps, steps[0], rtol=1e-9, atol=0.0)
    Phi = scipy.linalg.expm(A * steps[0]) if uniform else None
    out = np.empty((ts.size, A.shape[0]))
    for k in range(ts.size):
        out[k] = h
        if k + 1 < ts.size:
            h = (Phi if uniform else scipy.linalg.expm(A * steps[k])) @ h
    return out + np.real(np.exp(1j * w * ts)[:, None] * X[None, :])


def linear_gap_time(loop, x0=None, t_max: float = 0.25, dt: float = 1e-5) -> tuple[float, float]:
    """First time the exact trajectory of the non-adaptive linear loop reaches the clearance.

    ``x(t) = e^{A t} (x0 - Re X) + Re(X e^{i w t})`` with ``A = loop.linear_matrix()``
    (``A - B K``: the loop with every adaptive gain at its zero initial value),
    ``X = (i w I - A)^-1 F`` the closed-form harmonic particular solution of the imbalance
    forcing (:func:`forcing_phasor`) and ``x0`` the plant's default initial state
    (``plant.default_state()``). The homogeneous part is propagated with
    ``scipy.linalg.expm(A dt)`` on a ``dt`` grid (exact up to round-off); the first grid time
    at which ``max_k |D x(t)|_k >= clearance`` (``D = plant.displacement_matrix()``) is returned.

    Returns ``(t_lin, forced)``: the time, s (``inf`` if not reached by ``t_max``), and the
    forced amplitude ``max_k |D X|_k``, m.
    """
    import scipy.linalg

    p = loop.plant
    A, X, w = _particular(loop)
    D = np.asarray(p.displacement_matrix(), dtype=float)
    gap = float(np.asarray(p.clearance))
    x0 = np.asarray(p.default_state() if x0 is None else x0, dtype=float)
    forced = float(np.max(np.abs(D @ X)))
    Phi = scipy.linalg.expm(A * dt)
    h = x0 - np.real(X)
    DX = D @ X
    n = int(math.ceil(t_max / dt))
    for k in range(n + 1):
        t = k * dt
        d = D @ h + np.real(DX * np.exp(1j * w * t))
        if np.max(np.abs(d)) >= gap:
            return t, forced
        h = Phi @ h
    return math.inf, forced


def _find_observed(controller):
    """The :class:`~rotorjax.ObservedADR` controller (or member of a :class:`~rotorjax.Parallel`)."""
    from ..controllers import ObservedADR, Parallel

    if isinstance(controller, ObservedADR):
        return controller
    for c in controller.members if isinstance(controller, Parallel) else ():
        found = _find_observed(c)
        if found is not None:
            return found
    return None


def _observer_matrices(loop):
    """``(obs, A_m, B_m, C, F, L, T, M)`` of the loop's observer-based controller: its model
    ``(A_m, B_m)``, C, ``F = diag(poles)``, L, ``T`` from scipy's Sylvester solver
    (``-F T + T A_m = L C``) and ``M = [C; T]``. ValueError for a loop without observer."""
    import scipy.linalg

    obs = _find_observed(loop.controller)
    if obs is None:
        raise ValueError(f"{type(loop.controller).__name__}: this check needs an observer-based controller")
    A_m, B_m = (np.asarray(m, dtype=float) for m in obs.model(loop.plant))
    C = np.asarray(obs.observer.C, dtype=float)
    F = np.diag(np.asarray(obs.observer.poles, dtype=float))
    L = np.asarray(obs.observer.L, dtype=float)
    T = scipy.linalg.solve_sylvester(-F, A_m, L @ C)
    return obs, A_m, B_m, C, F, L, T, np.vstack([C, T])


# ---- the checks ---------------------------------------------------------------------------
class Check:
    """Base of the cause checks: ``evaluate(loop, run) -> CauseCheck``."""

    name: ClassVar[str] = ""

    def evaluate(self, loop, run) -> CauseCheck:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class GapBeforeControl(Check):
    """The loop without adaptation reaches the air gap before the adaptation can act.

    Computes ``t_lin`` (:func:`linear_gap_time`: the exact trajectory of the non-adaptive
    linear loop ``A - B K`` with the closed-form harmonic response to the imbalance, from
    ``plant.default_state()``) and compares it with the time our run stopped at the gap.

    Holds when the run stopped at the gap, ``|t_run - t_lin| <= atol + rtol t_lin`` (the run
    followed the non-adaptive loop up to the touchdown: whatever adaptation there was had no
    effect), and ``t_lin`` is before the adaptation's activation time
    (:func:`activation_time`; an adaptation active from t = 0 only needs the first two).

    ``measured = t_lin``, ``reference = t_run`` (s; ``inf`` if the run did not stop).
    ``values``: ``activation_s`` (s), ``forced_amplitude_mm`` (closed-form steady amplitude
    ``max_k |D X|_k``, mm).
    ``atol`` defaults to one 0.5 ms sample of the fixed-step runs (a stop is dated to the
    first sample at or after the crossing); ``t_max``, ``dt``: search horizon and grid, s.
    """

    rtol: float = 0.05
    atol: float = 5e-4
    t_max: float = 0.25
    dt: float = 1e-5
    name: ClassVar[str] = "gap_before_control"

    def evaluate(self, loop, run) -> CauseCheck:
        t_lin, forced = linear_gap_time(loop, t_max=self.t_max, dt=self.dt)
        gap = float(np.asarray(loop.plant.clearance))
        stopped = _stopped(run, gap)
        t_run = _run_float(run, "t_final") if stopped else math.inf
        t_act = activation_time(loop)
        same = stopped and math.isfinite(t_lin) and abs(t_run - t_lin) <= self.atol + self.rtol * t_lin
        before = t_act <= 0.0 or t_lin < t_act
        if not math.isfinite(t_act):
            when = "; the loop has no adaptation"
        elif t_act <= 0.0:
            when = "; adaptation active from t = 0"
        else:
            when = f", and t_lin < the adaptation's start at {t_act:g} s"
        relation = (f"t_lin of the exact linear loop without adaptation = the run's gap time within "
                    f"{self.rtol:.0%} + {self.atol * 1e3:g} ms" + when)
        return CauseCheck(self.name, t_lin, t_run, bool(same and before), relation, "s",
                          {"activation_s": t_act, "forced_amplitude_mm": forced * 1e3})


@dataclass(frozen=True)
class Subcritical(Check):
    """The non-adaptive loop is asymptotically stable at the scenario's speed.

    ``measured`` = the largest real part of the eigenvalues of ``A - B K``
    (:func:`max_real_part`, numpy), 1/s; ``reference`` = 0. Holds when ``measured < 0``.
    With ``onset_search = (lo, hi)`` (rad/s), ``values["onset_rad_s"]`` is the first speed in
    ``[lo, hi]`` at which that real part crosses zero: numpy eigenvalues of the loop with
    ``omega`` set (:func:`rotorjax.set_params`) on a 201-point grid, the bracketing interval
    regridded twice (1e-5 of the range), then linear interpolation (nan if there is none).
    """

    onset_search: tuple | None = None
    name: ClassVar[str] = "subcritical"

    def evaluate(self, loop, run) -> CauseCheck:
        re = max_real_part(loop)
        values = {}
        if self.onset_search is not None:
            values["onset_rad_s"] = _onset(loop, *self.onset_search)
        return CauseCheck(self.name, re, 0.0, bool(re < 0.0),
                          "max Re eig(A - B K) of the loop without adaptation < 0", "1/s", values)


@dataclass(frozen=True)
class OnsetMovedByParameters(Check):
    """The loop's first onset of instability lies outside the source's bracket because of
    parameter values: with ``parameters`` (``((name, value), ...)``, set with
    :func:`rotorjax.set_params`) it moves into ``bracket``.

    ``measured`` = the first onset (rad/s) of the loop with ``parameters``, ``reference`` = the
    first onset of the loop as given, both from numpy eigenvalues over ``search`` (rad/s; see
    :class:`Subcritical` for the grid and refinement). ``evaluate(loop, onsets)`` takes our
    onset speeds (rad/s, ascending). Holds when the reference lies outside ``bracket``, agrees
    with our first onset to ``rtol``, and ``measured`` lies inside ``bracket``.
    ``values``: ``onset_ours_rad_s``, ``bracket_lo_rad_s``, ``bracket_hi_rad_s``.
    """

    parameters: tuple
    bracket: tuple
    search: tuple = (0.0, 200.0)
    rtol: float = 1e-4
    name: ClassVar[str] = "onset_moved_by_parameters"

    def evaluate(self, loop, run) -> CauseCheck:
        from ..params import set_params

        lo, hi = (float(v) for v in self.bracket)
        as_is = _onset(loop, *self.search)
        moved = _onset(set_params(loop, dict(self.parameters)), *self.search)
        ours = float(run[0]) if len(run) else math.nan
        holds = (math.isfinite(as_is) and not lo <= as_is <= hi and abs(as_is - ours) <= self.rtol * as_is
                 and math.isfinite(moved) and lo <= moved <= hi)
        names = ", ".join(f"{k} = {v:g}" for k, v in self.parameters)
        return CauseCheck(self.name, moved, as_is, bool(holds),
                          f"onset with {names} in [{lo:g}, {hi:g}] rad/s; onset as given outside it and "
                          f"within {self.rtol:g} of ours", "rad/s",
                          {"onset_ours_rad_s": ours, "bracket_lo_rad_s": lo, "bracket_hi_rad_s": hi})


def _onset(loop, lo: float, hi: float, points: int = 201, refinements: int = 2) -> float:
    """First zero crossing (rad/s) of the largest real part over ``omega`` in ``[lo, hi]``:
    numpy eigenvalues of ``A - B K`` on a grid of ``points`` speeds, the bracketing interval
    regridded ``refinements`` times, then linear interpolation (nan if the sign never goes
    from negative to non-negative)."""
    import jax

    from ..params import set_params

    matrices = jax.jit(jax.vmap(lambda w: set_params(loop, {"omega": w}, validate=False).linear_matrix()))

    def g(ws):
        return np.max(np.linalg.eigvals(np.asarray(matrices(ws))).real, axis=1)

    a, b = float(lo), float(hi)
    for k in range(refinements + 1):
        ws = np.linspace(a, b, points)
        vals = g(ws)
        up = np.nonzero((vals[:-1] < 0.0) & (vals[1:] >= 0.0))[0]
        if up.size == 0:
            return math.nan
        i = int(up[0])
        a, b = ws[i], ws[i + 1]
        ga, gb = vals[i], vals[i + 1]
    return float(a - ga * (b - a) / (gb - ga))


@dataclass(frozen=True)
class IllConditionedObserver(Check):
    """The observer's estimate ``x_hat = [C; T]^-1 [y; z]`` amplifies errors in ``z`` so much
    that the adaptation, fed the first estimates, drives the rotor into the air gap at once.

    ``measured`` = numpy's 2-norm condition number of ``[C; T]``, with ``T`` solved by
    ``scipy.linalg.solve_sylvester`` from the observer's model ``A_m`` (``T A_m - F T = L C``,
    Eq. 5.55); ``reference`` = ``bound``. Holds when ``cond > bound`` and the run reached the
    air gap within ``early`` s.
    ``values``: ``gap_time_s`` (the run's, inf if it did not stop) and
    ``first_estimate_error_m``: ``max_k |D (x_hat(0) - x0)|_k`` with
    ``x_hat(0) = [C; T]^-1 [C x0; z0]`` (numpy solve; ``x0 = plant.default_state()``, ``z0``
    the controller's initial observer state), m.
    """

    bound: float = 1e8
    early: float = 1e-3
    name: ClassVar[str] = "ill_conditioned_observer"

    def evaluate(self, loop, run) -> CauseCheck:
        p = loop.plant
        obs, A_m, _, C, _, _, T, M = _observer_matrices(loop)
        cond = float(np.linalg.cond(M))
        x0 = np.asarray(p.default_state(), dtype=float)
        x0m = np.concatenate([x0, np.zeros(A_m.shape[0] - x0.size)])
        z0 = np.asarray(obs.init_state_from(p, x0).z, dtype=float)
        x_hat = np.linalg.solve(M, np.concatenate([C @ x0m, z0]))[: x0.size]
        D = np.asarray(p.displacement_matrix(), dtype=float)
        err0 = float(np.max(np.abs(D @ (x_hat - x0))))
        gap = float(np.asarray(p.clearance))
        stopped = _stopped(run, gap)
        t_run = _run_float(run, "t_final") if stopped else math.inf
        holds = cond > self.bound and t_run <= self.early
        return CauseCheck(self.name, cond, self.bound, bool(holds),
                          f"cond[C; T] > {self.bound:g} and the run reaches the gap within {self.early * 1e3:g} ms",
                          "", {"gap_time_s": t_run, "first_estimate_error_m": err0})


@dataclass(frozen=True)
class AdaptationTooSlow(Check):
    """The adaptation does not change the loop's growth: the run grows at the rate of the
    loop without adaptation.

    ``measured`` = the run's envelope growth rate over its last second
    (:class:`rotorjax.Metrics` ``growth_rate``), 1/s; ``reference`` = the largest real part of
    the eigenvalues of ``A - B K`` (:func:`max_real_part`, numpy), 1/s. Holds when the
    reference is positive (the loop without adaptation is unstable), the run lasted at least
    one second after the adaptation switched on (its growth rate is then measured over a
    second of adapting; the run may end at the gap) and
    ``|measured - reference| <= rtol * reference``.

    ``values["gain_linear"]``: how far the stabilising gain gets, in closed form: the largest
    entry of ``|Gp(t_final)|`` with ``dGp/dt = -eyG eyG^T dG`` (Eq. 4.17/5.14) integrated
    along the exact trajectory of the loop without adaptation (:func:`linear_trajectory`,
    trapezoid rule on a ``dt`` grid from ``t_on_G`` to the run's ``t_final``), ``eyG = CG x``
    with the controller's ``CG`` and ``dG`` (units of Gp; nan for a controller without ``CG``).
    """

    rtol: float = 0.25
    dt: float = 2e-4
    name: ClassVar[str] = "adaptation_too_slow"

    def evaluate(self, loop, run) -> CauseCheck:
        re = max_real_part(loop)
        g = _run_float(run, "growth_rate")
        t_end = _run_float(run, "t_final")
        adr = _find_adr(loop.controller)
        t_on = 0.0 if adr is None else float(np.asarray(adr.t_on_G))
        holds = re > 0.0 and t_end >= t_on + 1.0 and abs(g - re) <= self.rtol * re
        return CauseCheck(self.name, g, re, bool(holds),
                          f"the run's growth rate = max Re eig(A - B K) of the loop without adaptation "
                          f"within {self.rtol:.0%} (and > 0)", "1/s",
                          {"gain_linear": _gain_along_linear_trajectory(loop, t_end, self.dt)})


def _find_adr(controller):
    """The :class:`~rotorjax.ADR` law: the controller, a member of a :class:`~rotorjax.Parallel`, or
    the law of an :class:`~rotorjax.ObservedADR`."""
    from ..controllers import ADR, ObservedADR, Parallel

    if isinstance(controller, ADR):
        return controller
    inner = controller.members if isinstance(controller, Parallel) else ()
    for c in tuple(inner) + ((controller.adr,) if isinstance(controller, ObservedADR) else ()):
        found = _find_adr(c)
        if found is not None:
            return found
    return None


def _gain_along_linear_trajectory(loop, t_end: float, dt: float) -> float:
    adr = _find_adr(loop.controller)
    if adr is None:
        return math.nan
    t_on = float(np.asarray(adr.t_on_G))
    if t_end <= t_on:
        return 0.0
    ts = np.linspace(t_on, t_end, int(math.ceil((t_end - t_on) / dt)) + 1)
    CG = np.asarray(adr.CG, dtype=float)
    e = linear_trajectory(loop, ts)[:, : CG.shape[1]] @ CG.T  # (N, p)
    integral = np.trapezoid(e[:, :, None] * e[:, None, :], ts, axis=0)
    dG = np.asarray(adr.dG, dtype=float)
    G = integral * dG if dG.ndim == 0 else integral @ dG
    return float(np.max(np.abs(G)))


@dataclass(frozen=True)
class ImbalanceBiasedObserver(Check):
    """An imbalance force the observer does not model biases the estimate that the adaptation
    uses by more than the motion it estimates, and the rotor reaches the gap before the
    disturbance rejection (Hp) starts.

    Closed-form steady harmonic state of the loop with zero adaptive gains under the imbalance
    forcing ``Re(F e^{i w t})`` (:func:`forcing_phasor`): plant ``X = (i w I - A)^-1 F``,
    observer ``Z = (i w I - F_obs)^-1 (L C X + T B_m u_fed)`` (``u_fed``: zero, or the
    levitation command for an observer fed the total current; ``T`` from scipy's Sylvester
    solver on the observer's model), estimate ``X_hat = ([C; T]^-1 [C X; Z])[:n]``. With the
    ADR error output ``CG`` of the controller:

    ``measured`` = ``max_k |CG (X_hat - X)|_k`` (steady amplitude of the estimate's error),
    mm; ``reference`` = ``max_k |CG X|_k`` (steady amplitude of the true output), mm.
    Holds when ``measured > reference`` and the run reached the gap before ``t_on_H``
    (inf if ``dH = 0``).
    ``values``: ``gap_time_s`` (the run's), ``t_on_H_s``, ``linear_gap_time_s``
    (:func:`linear_gap_time` of the loop without adaptation, for comparison).
    """

    name: ClassVar[str] = "imbalance_biased_observer"

    def evaluate(self, loop, run) -> CauseCheck:
        import jax
        import jax.numpy as jnp

        from ..plants._capabilities import HasLevitationCommand

        p = loop.plant
        obs, A_m, B_m, C, Fo, L, T, M = _observer_matrices(loop)
        n = p.n_states
        A = np.asarray(loop.linear_matrix(), dtype=float)
        F, w = forcing_phasor(p)
        X = _steady_state(A, F, w)
        Xm = np.concatenate([X, np.zeros(A_m.shape[0] - n)])
        y = C @ Xm
        rhs = L @ y
        if obs.feed == "total":
            if not isinstance(p, HasLevitationCommand):
                raise ValueError(f"{type(p).__name__} has no levitation command in input units "
                                 "(an observer fed the total coil current needs one)")
            K_lev = np.asarray(jax.jacfwd(p.levitation_command)(jnp.zeros(n)), dtype=float)
            rhs = rhs + T @ (B_m @ (K_lev @ X))
        Z = np.linalg.solve(1j * w * np.eye(Fo.shape[0]) - Fo, rhs)
        X_hat = np.linalg.solve(M, np.concatenate([y, Z]))[:n]
        CG = np.asarray(obs.adr.CG, dtype=float)
        err = float(np.max(np.abs(CG @ (X_hat - X))))
        true = float(np.max(np.abs(CG @ X)))
        gap = float(np.asarray(p.clearance))
        stopped = _stopped(run, gap)
        t_run = _run_float(run, "t_final") if stopped else math.inf
        t_h = _param(loop, "t_on_H", 0.0) if _param(loop, "dH", 0.0) != 0.0 else math.inf
        t_lin, _ = linear_gap_time(loop)
        holds = err > true and t_run < t_h
        return CauseCheck(self.name, err * 1e3, true * 1e3, bool(holds),
                          "steady imbalance error of the estimated CG output > the true CG output's amplitude, "
                          "and the run reaches the gap before Hp starts", "mm",
                          {"gap_time_s": t_run, "t_on_H_s": t_h, "linear_gap_time_s": t_lin})
