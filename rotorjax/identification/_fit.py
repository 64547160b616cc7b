"""Identification of named parameters from measured displacement records (:func:`identify`).

The model, the residual and the covariance are defined in :mod:`rotorjax.identification`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..loop import ClosedLoop
from ..params import get_param, parameter_names, set_params
from ..plants._base import AbstractPlant
from ._records import Records

SPEED = "omega"
"""The parameter each record sets (its rotor speed, rad/s): never fitted."""
LOG_CONSTRAINTS = ("positive", "nonnegative", "positive_or_inf")
"""Plant-table constraints whose parameters are fitted in log scale (``value = exp(theta)``)."""
RANK_TOL = 1e-6
"""Default relative tolerance of the rank: a singular value of the scaled Jacobian below
``RANK_TOL`` times the largest is a direction the records do not determine."""
NULL_COMPONENT = 1e-3
"""A parameter whose share of an unidentifiable direction (its component in the unit singular
vector) exceeds this has no standard error (None): its variance is unbounded."""


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` found (numpy, SI units of each parameter's table).

    Parameters
    ----------
    names : the fitted parameters, in the order given.
    estimates : {name: value}, the least-squares estimate.
    std_errors : {name: standard error}, from the Gauss-Newton covariance; None for a parameter
        in an unidentifiable direction (its variance is unbounded).
    covariance : (p, p) Gauss-Newton covariance ``s^2 (J^T J)^-1`` of ``names`` (each in its
        own unit); NaN in the rows and columns of parameters without a standard error.
    correlation : (p, p) ``cov_ij / (se_i se_j)``; NaN where a standard error is None.
    scale : {name: "log" or "linear"}: the coordinate the optimiser moved (module docstring).
    residual_rms : m, ``sqrt(RSS / n)`` over the ``n`` residuals at the estimates.
    noise_std : m, ``s = sqrt(RSS / (n - p))``: the noise level the covariance assumes (None
        where ``n <= p``).
    n_residuals, n_fitted : ``n`` (samples x signals) and ``p`` (the named parameters plus the
        estimated initial displacements).
    rank : rank of the scaled Jacobian (singular values above ``rank_tol`` times the largest).
    condition_number : largest over smallest singular value of the scaled Jacobian (inf where
        the smallest is 0).
    singular_values : (p,) of the scaled Jacobian, descending.
    unidentifiable : one dict per direction the records do not determine: ``relative_singular_value``
        and ``direction`` ({fitted coordinate: component of the unit singular vector}, the
        coordinates named as in ``coordinates``).
    coordinates : the names of the p fitted coordinates: ``names`` then, where the initial
        displacements are estimated, ``x0[RECORD].SIGNAL``.
    initial_displacements : (R, k) m, the initial displacements used (estimated or given).
    initial_std_errors : (R, k) m, their standard errors where estimated (None where given).
    converged, steps, message : the optimiser's outcome (message: "converged", or optimistix's reason).
    record_ids, labels, t, residuals : the records' names, the signals' names, the sample times
        (R arrays (N_r,), s) and the residuals, simulated minus measured (R arrays (N_r, k), m).
    """

    names: tuple
    estimates: dict
    std_errors: dict
    covariance: np.ndarray
    correlation: np.ndarray
    scale: dict
    residual_rms: float
    noise_std: float | None
    n_residuals: int
    n_fitted: int
    rank: int
    condition_number: float
    singular_values: np.ndarray
    unidentifiable: tuple
    coordinates: tuple
    initial_displacements: np.ndarray
    initial_std_errors: np.ndarray | None
    converged: bool
    steps: int
    message: str
    record_ids: tuple = ()
    labels: tuple = ()
    t: tuple = field(default=(), repr=False)
    residuals: tuple = field(default=(), repr=False)

    def interval(self, name: str, level: float = 0.95):
        """``(low, high)``: the Wald interval ``estimate +- z se`` of ``name`` at ``level``
        (normal quantile ``z``; 1.96 at 95 %), None without a standard error."""
        from scipy.stats import norm

        se = self.std_errors[name]
        if se is None:
            return None
        z = float(norm.ppf(0.5 + level / 2))
        return self.estimates[name] - z * se, self.estimates[name] + z * se

    def as_dict(self) -> dict:
        """JSON-ready summary: estimates, std_errors, correlation ({name: {name: value}}),
        covariance, residual_rms (m) and the identifiability report."""
        p = len(self.names)

        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "estimates": dict(self.estimates), "std_errors": dict(self.std_errors),
            "correlation": {a: {b: num(self.correlation[i, j]) for j, b in enumerate(self.names)}
                            for i, a in enumerate(self.names)},
            "covariance": [[num(self.covariance[i, j]) for j in range(p)] for i in range(p)],
            "scale": dict(self.scale), "residual_rms": self.residual_rms, "noise_std": self.noise_std,
            "n_residuals": self.n_residuals, "n_fitted": self.n_fitted, "rank": self.rank,
            "condition_number": num(self.condition_number),
            "singular_values": [float(s) for s in self.singular_values],
            "unidentifiable": [dict(u) for u in self.unidentifiable],
            "initial_displacements": {rid: dict(zip(self.labels, map(float, d)))
                                      for rid, d in zip(self.record_ids, self.initial_displacements)},
            "initial_std_errors": None if self.initial_std_errors is None else
            {rid: dict(zip(self.labels, (num(v) for v in d)))
             for rid, d in zip(self.record_ids, self.initial_std_errors)},
            "converged": self.converged, "steps": self.steps, "message": self.message,
            "residual_rms_per_record": {rid: float(np.sqrt(np.mean(r**2))) for rid, r in zip(self.record_ids,
                                                                                           self.residuals)},
        }


def _as_loop(model) -> ClosedLoop:
    if isinstance(model, ClosedLoop):
        return model
    if isinstance(model, AbstractPlant):
        from ..controllers import NoControl

        return ClosedLoop(model, NoControl())
    raise ValueError(f"identify: expects a plant or a closed loop, got {type(model).__name__}")


def _coordinates(loop, params):
    """``(names, starts, log flags, scales)`` of the named parameters; ValueError for a bad name
    or start."""
    names = (params,) if isinstance(params, str) else tuple(params)
    if not names:
        raise ValueError("identify: give at least one parameter to fit")
    if len(set(names)) != len(names):
        raise ValueError(f"identify: repeated parameter names in {', '.join(names)}")
    known = parameter_names(loop)
    table = {p.name: p for p in loop.plant.PARAMETERS}
    starts, logs, scales = [], [], []
    for n in names:
        if n == SPEED:
            raise ValueError("identify: omega is each record's speed; it cannot be fitted")
        if n not in known:
            raise ValueError(f"identify: unknown parameter {n!r}; known: {', '.join(k for k in known if k != SPEED)}")
        v = np.asarray(get_param(loop, n), dtype=float)
        if v.shape != ():
            raise ValueError(f"identify: {n} is not a scalar parameter (shape {v.shape})")
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"identify: the start of {n} must be finite, got {v}")
        log = n in table and table[n].constraint in LOG_CONSTRAINTS
        if log and not v > 0:
            raise ValueError(f"identify: {n} must be >= 0 and is fitted in log scale: give a positive start "
                             f"(--set {n}=...), got {v:g}")
        starts.append(v)
        logs.append(log)
        scales.append(1.0 if log else (abs(v) if v != 0 else 1.0))
    return names, np.asarray(starts), np.asarray(logs), np.asarray(scales)


def _rest_map(plant, k):
    """(n_states, k): the linear map from displacements (m) to the plant's state at rest
    (:meth:`~rotorjax.AbstractPlant.state_from_displacements` of each unit displacement)."""
    return np.stack([np.asarray(plant.state_from_displacements(np.eye(k)[j] * 1e-6), float) / 1e-6
                     for j in range(k)], axis=1)


class _Problem(eqx.Module):
    """The fit's data and structure: the loop, the fitted names (static) and their coordinates,
    the padded records (R, N), the initial states' data. Arrays are traced, so that one compiled
    program serves every set of records of one shape."""

    loop: ClosedLoop
    names: tuple = eqx.field(static=True)
    logs: tuple = eqx.field(static=True)
    starts: jax.Array
    scales: jax.Array
    T: jax.Array
    Y: jax.Array
    M: jax.Array
    W: jax.Array
    y_scale: jax.Array
    d_start: jax.Array | None
    P: jax.Array | None
    X0: jax.Array | None
    settings: object

    def values(self, theta):
        """The named parameters' values (p_named,) at the coordinates ``theta``."""
        t = theta[:len(self.names)]
        return jnp.where(jnp.asarray(self.logs), jnp.exp(t), self.starts + self.scales * t)

    def initial_states(self, theta):
        """(R, n_states): each record's state at t = 0."""
        if self.X0 is not None:
            return self.X0
        R, k = self.d_start.shape
        d = self.d_start + self.y_scale * theta[len(self.names):].reshape(R, k)
        return d @ self.P.T

    def one_record(self, lp, omega, x0_r, ts):
        """Displacements (N, k) of one record's run at its times ``ts`` and whether it finished."""
        import diffrax

        st = self.settings
        lp = set_params(lp, {SPEED: omega}, validate=False)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lp.vector_field), diffrax.Tsit5() if st.solver is None else st.solver, t0=0.0,
            t1=ts[-1], dt0=None, y0=lp.initial_state(x0_r), saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.PIDController(rtol=st.rtol, atol=st.atol, pcoeff=st.pcoeff, icoeff=st.icoeff),
            max_steps=st.max_steps, adjoint=diffrax.ForwardMode(), throw=False)
        return jax.vmap(lp.plant.displacements)(sol.ys[0]), sol.result == diffrax.RESULTS.successful

    def simulated(self, theta):
        """(R, N, k) displacements of every record and (R,) whether each run finished."""
        lp = set_params(self.loop, dict(zip(self.names, self.values(theta))), validate=False)
        return jax.vmap(self.one_record, in_axes=(None, 0, 0, 0))(lp, self.W, self.initial_states(theta), self.T)

    def residual(self, theta):
        """(R, N, k), m: simulated minus measured; zero at the padding."""
        d, _ = self.simulated(theta)
        return jnp.where(self.M[:, :, None], d - self.Y, 0.0)


@eqx.filter_jit
def _fit(theta0, problem, solver, max_steps):
    import optimistix as optx

    sol = optx.least_squares(lambda th, pr: pr.residual(th) / pr.y_scale, solver, theta0, problem,
                             max_steps=max_steps, throw=False)
    return sol.value, sol.result, sol.stats["num_steps"]


@eqx.filter_jit
def _at_estimate(theta, problem):
    r = problem.residual(theta)
    J = jax.jacfwd(problem.residual)(theta)
    _, ok = problem.simulated(theta)
    return r, J, jnp.all(ok)


def identify(
    model,
    records: Records,
    params,
    x0=None,
    settings=None,
    solver=None,
    max_steps: int = 100,
    rank_tol: float = RANK_TOL,
) -> IdentificationResult:
    """Fit the parameters ``params`` of ``model`` to measured displacement records (least squares
    through the simulator; the model, the residual and the covariance: :mod:`rotorjax.identification`).

    Parameters
    ----------
    model : a plant (:class:`rotorjax.AbstractPlant`: run with its own levitation loop and no
        controller, :class:`rotorjax.NoControl`) or a :class:`rotorjax.ClosedLoop` (e.g. with
        ADR). Its values are the start of the fit and hold for every parameter not fitted;
        each record replaces ``omega`` (rad/s) by its own.
    records : :class:`Records` (:func:`load_records`); their ``labels`` must be the plant's
        ``displacement_labels``.
    params : names of the scalar parameters to fit (``rotorjax params MODEL``; plant table or
        controller parameters, not ``omega``).
    x0 : the plant state at ``t = 0`` (n_states,) for every record, or (R, n_states) one per
        record, SI units; None: the initial displacements of each record are fitted too (a
        state at rest, velocities zero, starting from the record's first sample).
    settings : :class:`rotorjax.SolverSettings` (solver, rtol, atol, PID coefficients,
        max_steps of each run); None: its defaults. The runs are not stopped at the clearance.
    solver : an optimistix least-squares solver; None: ``optimistix.LevenbergMarquardt(rtol=1e-8,
        atol=1e-8)`` (``optimistix.GaussNewton`` works as well).
    max_steps : most optimiser steps (>= 1).
    rank_tol : relative tolerance of the Jacobian's rank (> 0, < 1).

    Returns
    -------
    :class:`IdentificationResult`. ``ValueError`` for bad input, or where the simulation at the
    estimates is not finite or its solver gave up (a numerical failure, not a fit).
    """
    import optimistix as optx

    from ..simulate import SolverSettings, _traced_numbers

    loop = _as_loop(model)
    plant = loop.plant
    if not isinstance(records, Records):
        raise ValueError(f"identify: records must be a Records (rotorjax.identification.load_records), "
                         f"got {type(records).__name__}")
    labels = tuple(plant.displacement_labels)
    if tuple(records.labels) != labels:
        raise ValueError(f"identify: the records' signals are {', '.join(records.labels)}; this plant's are "
                         f"{', '.join(labels)}")
    if SPEED not in parameter_names(loop):
        raise ValueError("identify: the plant has no speed parameter omega for the records' speeds")
    if isinstance(max_steps, bool) or int(max_steps) != max_steps or int(max_steps) < 1:
        raise ValueError(f"identify: max_steps must be an integer >= 1, got {max_steps!r}")
    if not (isinstance(rank_tol, (int, float)) and 0 < rank_tol < 1):
        raise ValueError(f"identify: rank_tol must be in (0, 1), got {rank_tol!r}")
    settings = SolverSettings() if settings is None else settings
    if not isinstance(settings, SolverSettings):
        raise ValueError(f"identify: settings must be a SolverSettings, got {type(settings).__name__}")
    solver = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8) if solver is None else solver
    names, starts, logs, scales = _coordinates(loop, params)
    for w in records.omega:  # the records' speeds, validated as the plant's own values are
        set_params(loop, {SPEED: float(w)})

    R, k, n = len(records.ids), len(labels), int(plant.n_states)
    T, Y, M = records.padded()
    valid = M[:, :, None] & np.ones((1, 1, k), dtype=bool)
    n_res = int(valid.sum())
    y_scale = float(np.sqrt(np.mean(Y[valid] ** 2)))
    y_scale = y_scale if y_scale > 0 else 1.0
    estimate_x0 = x0 is None
    if estimate_x0:
        P = _rest_map(plant, k)
        d_start = np.stack([d[0] for d in records.signals])  # (R, k)
        for r in range(R):
            if not np.allclose(P @ d_start[r], np.asarray(plant.state_from_displacements(d_start[r])), rtol=1e-9,
                               atol=1e-15):
                raise ValueError("identify: this plant's state at rest is not linear in its displacements; give x0")
        X0 = None
    else:
        X0 = np.asarray(x0, dtype=float)
        if X0.shape == (n,):
            X0 = np.broadcast_to(X0, (R, n)).copy()
        if X0.shape != (R, n):
            raise ValueError(f"identify: x0 must have shape ({n},) or ({R}, {n}), got {np.shape(x0)}")
        if not np.all(np.isfinite(X0)):
            raise ValueError("identify: x0 must be finite")
    p_named = len(names)
    p = p_named + (R * k if estimate_x0 else 0)
    coordinates = names + (tuple(f"x0[{rid}].{lab}" for rid in records.ids for lab in labels) if estimate_x0 else ())
    # the loop's Python numbers as arrays: one compiled program for every start of one structure
    problem = _Problem(loop=_traced_numbers(loop), names=names, logs=tuple(bool(v) for v in logs),
                       starts=jnp.asarray(starts),
                       scales=jnp.asarray(scales), T=jnp.asarray(T), Y=jnp.asarray(Y), M=jnp.asarray(M),
                       W=jnp.asarray(records.omega, dtype=float), y_scale=jnp.asarray(y_scale),
                       d_start=None if not estimate_x0 else jnp.asarray(d_start),
                       P=None if not estimate_x0 else jnp.asarray(P), X0=None if estimate_x0 else jnp.asarray(X0),
                       settings=settings)
    theta0 = np.where(logs, np.log(np.where(logs, starts, 1.0)), 0.0)
    theta0 = jnp.asarray(np.concatenate([theta0, np.zeros(p - p_named)]))
    theta, result, steps = _fit(theta0, problem, solver, int(max_steps))
    r, J, ok = _at_estimate(theta, problem)
    r, J = np.asarray(r), np.asarray(J).reshape(-1, p)
    if not bool(ok) or not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
        raise ValueError("identify: the simulation at the estimates did not finish or is not finite (its solver "
                         "gave up); check the parameters' starts and the records")
    converged = bool(result == optx.RESULTS.successful)
    message = "converged" if converged else str(optx.RESULTS[result])
    theta = np.asarray(theta)
    est = np.asarray(problem.values(jnp.asarray(theta)))
    rss = float(np.sum(r**2))
    dof = n_res - p
    s2 = rss / dof if dof > 0 else None

    # SVD of the Jacobian in the fitted coordinates (rows: valid residuals only; masked rows are zero)
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    smax = sv[0] if sv.size else 0.0
    keep = sv > rank_tol * smax if smax > 0 else np.zeros_like(sv, dtype=bool)
    rank = int(keep.sum())
    condition = float(smax / sv[-1]) if sv[-1] > 0 else math.inf
    null = Vt[~keep]
    unident = tuple({"relative_singular_value": float(s / smax) if smax > 0 else 0.0,
                     "direction": {c: float(v) for c, v in zip(coordinates, vec) if abs(v) > NULL_COMPONENT}}
                    for s, vec in zip(sv[~keep], null))
    undefined = np.any(np.abs(null) > NULL_COMPONENT, axis=0) if null.size else np.zeros(p, dtype=bool)
    # covariance in the fitted coordinates over the identifiable subspace (pseudo-inverse), then
    # to the parameters' own units: dv/dtheta = v (log) or the scale (linear); x0: y_scale
    if s2 is None:
        cov_theta = np.full((p, p), np.nan)
    else:
        Vk = Vt[keep]
        cov_theta = s2 * (Vk.T / sv[keep] ** 2) @ Vk
    jac = np.concatenate([np.where(logs, est, scales), np.full(p - p_named, y_scale)])
    cov = cov_theta * np.outer(jac, jac)
    cov[undefined, :] = np.nan
    cov[:, undefined] = np.nan
    se_all = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se_all, se_all)
    corr_named = corr[:p_named, :p_named]
    std = {nm: (float(se_all[i]) if math.isfinite(se_all[i]) else None) for i, nm in enumerate(names)}
    if estimate_x0:
        d0 = np.asarray(d_start) + y_scale * theta[p_named:].reshape(R, k)
        d0_se = se_all[p_named:].reshape(R, k)
    else:
        d0 = np.stack([np.asarray(plant.displacements(jnp.asarray(x)), float) for x in X0])
        d0_se = None
    res_list = tuple(r[i, :records.t[i].size] for i in range(R))
    return IdentificationResult(
        names=names, estimates={nm: float(v) for nm, v in zip(names, est)}, std_errors=std,
        covariance=cov[:p_named, :p_named], correlation=corr_named,
        scale={nm: ("log" if lg else "linear") for nm, lg in zip(names, logs)},
        residual_rms=float(np.sqrt(rss / n_res)), noise_std=None if s2 is None else float(np.sqrt(s2)),
        n_residuals=n_res, n_fitted=p, rank=rank, condition_number=condition, singular_values=sv,
        unidentifiable=unident, coordinates=coordinates, initial_displacements=d0, initial_std_errors=d0_se,
        converged=converged, steps=int(steps), message=message, record_ids=tuple(records.ids), labels=labels,
        t=tuple(records.t), residuals=res_list)
