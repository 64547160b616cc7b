"""Metrics and the verdict of one run, computed from the sampled displacements.

Definitions (the only place they are defined; docs/reproduce.md, "What the verdicts mean", repeats them)
---------------------------------------------------------------------------
Let ``T`` be the end of the integrated interval (``t_end``, or the time the
run was stopped: it reached the clearance, or its next step was not finite or
not resolved), ``r(t)`` the largest
absolute displacement over the plant's displacement signals (per axis, m),
and ``W = 0.5 s``.

- ``max_displacement``: max of r over the run, m.
- ``final_amplitude``: max of r over ``(T - W, T]``, m.
- ``growth_rate``: ``ln(E2/E1)/W`` with E1, E2 the max of r over
  ``(T - 2W, T - W]`` and ``(T - W, T]``, 1/s (envelope growth over the final second).
  Undefined (NaN) where ``E2 <= AMPLITUDE_FLOOR``: a rotor at rest has no envelope, and the
  ratio of two sub-nanometre maxima is one of roundoff (e.g. 0.5 1/s at 4e-15 m).
- ``sync_amplitude``: for each displacement signal, least-squares fit of
  ``a sin(w t) + b cos(w t) + c`` over ``(T - 2W, T]`` (the last second),
  w the synchronous frequency; the largest ``hypot(a, b)``, m.
- ``settling_time``: the last sample time at which r exceeds the settling
  band ``SETTLE_FRACTION * r(0)`` (5 % of the initial displacement; of the
  clearance when the run starts at rest), s; 0 if it never does. Defined only
  where ``settled``: the verdict is stable and r stayed inside the band over
  the final window (``settling_time <= T - W``).
- ``steady_settling_time`` (:func:`steady_state_settling`, from saved samples
  only): the settling time to the run's own synchronous steady state, for
  imbalance runs whose synchronous residual never enters the band above. With
  ``s_j(t) = a_j sin(w t) + b_j cos(w t) + c_j`` the ``sync_amplitude`` fit of
  signal j over the last second and ``e(t) = max_j |d_j(t) - s_j(t)|`` the
  deviation from that orbit, it is the last sample time at which ``e``
  exceeds ``SETTLE_FRACTION * max_t e(t)`` (5 % of the largest deviation), s.
  ``steady_settled``: the run is stable and ``e`` stayed in that band over the
  final window.
- ``verdict``: **unstable** when the status is ``ok`` or ``reached_gap`` and
  ``max_displacement >= clearance`` (the rotor touches the air gap), or when
  the envelope still grows over the final second: ``growth_rate > GROWTH_TOL``
  while ``final_amplitude > AMPLITUDE_FLOOR``.
  **stable** only when the run's ``status`` is ``ok`` and every metric it
  defines is finite. Otherwise **undetermined**. A determined run whose rotor
  touched a touchdown (retainer) bearing (``touched``: some sample with
  :meth:`~rotorjax.HasTouchdownBearing.touchdown_penetration` > 0; only plants with one,
  :class:`rotorjax.Retainer`) reads **touchdown** instead of stable or unstable. GROWTH_TOL = 0.1 1/s (10 % per
  second; slower growth cannot be told from sampling error and slow transients
  in a 5 s run); AMPLITUDE_FLOOR = 1e-9 m (motion below a nanometre is rest).

Status of a run (``Metrics.status``, codes in :data:`STATUS_NAMES`)
------------------------------------------------------------------
Highest precedence first:

- ``step_unstable`` (3): the fixed step of :mod:`rotorjax.etd` did not resolve
  the loop (its embedded error estimate; see that module). Not physics.
- ``nonfinite`` (2): a state, a parameter the metrics use (clearance,
  synchronous frequency) or a metric is NaN or inf, e.g. a NaN set through
  :func:`rotorjax.set_params` (which does not validate).
- ``max_steps`` (4): the adaptive solver gave up before ``t_end``.
- ``reached_gap`` (1): the rotor reached the clearance (verdict unstable).
- ``too_short`` (5): the run ended before ``T = 2 W = 1 s`` without reaching
  the gap, so the final second the verdict needs is not there; pass
  ``allow_short=True`` to accept such a run: its status is then ``ok`` with
  ``short = True``, and its verdict rests on the gap alone.
- ``ok`` (0).

``determined`` is ``status in (ok, reached_gap)``; ``unstable`` means "the
physics is unstable" and is False for every undetermined run, so a consumer
that counts ``unstable`` must also read ``determined``.

Metrics a run cannot define are absent: NaN in the arrays, ``None`` in
:meth:`Metrics.as_dict`. ``final_amplitude``, ``growth_rate`` and
``sync_amplitude`` need the full final second inside the run (``T >= 2 W``;
``sync_amplitude`` also a synchronous frequency > 0); ``settling_time`` is
defined only where ``settled``; for ``nonfinite`` and ``step_unstable`` runs
no amplitude is defined (``t_final`` still says where the run ended).

The verdict depends only on the run itself, never on the grid it is part of.

Smooth metrics, for gradients (:mod:`rotorjax.tuning`'s objective):

- ``smooth_growth_rate`` (:func:`smooth_growth_rate`): ``ln(R2/R1)/(2 W)`` with R1, R2
  the mean of ``sum_j d_j^2`` over ``(T - 2W, T - W]`` and ``(T - W, T]``, 1/s: the rms
  envelope's growth rate, differentiable where ``growth_rate`` (envelope maxima) is not;
  0 for a run at rest.

Two ways to get them: :func:`compute_metrics` from saved samples (the diffrax
path), and :class:`MetricsAccumulator`, updated sample by sample inside a
fixed-step run (:mod:`rotorjax.etd`) so that a sweep never stores time series.
The accumulator keeps the envelope maximum and the least-squares normal
equations per bin of ``BIN = 0.05 s`` in a ring of ``2 W / BIN = 20`` bins.
For a run that reaches ``t_end`` the windows are whole bins and both ways give
the same numbers; for a run stopped at the clearance (verdict unstable either
way) the accumulator's windows end at the stop sample's bin, i.e. they are
rounded to 0.05 s.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

WINDOW = 0.5
"""Half of the final second over which envelopes are compared, s."""
GROWTH_TOL = 0.1
"""Envelope growth rate above which a run is called unstable, 1/s."""
AMPLITUDE_FLOOR = 1e-9
"""Displacement below which a run is at rest, m."""
SETTLE_FRACTION = 0.05
"""Settling band as a fraction of the initial displacement (of the clearance from rest)."""
BIN = 0.05
"""Bin of the streaming accumulator, s (WINDOW is a whole number of bins)."""
_BINS_PER_WINDOW = int(round(WINDOW / BIN))
_N_BINS = 2 * _BINS_PER_WINDOW

STATUS_NAMES = ("ok", "reached_gap", "nonfinite", "step_unstable", "max_steps", "too_short")
"""Names of the status codes: ``STATUS_NAMES[code]`` (module docstring, "Status of a run")."""
STATUS = {name: code for code, name in enumerate(STATUS_NAMES)}
"""Status code of each name, e.g. ``STATUS["step_unstable"] == 3``."""
OK, REACHED_GAP, NONFINITE, STEP_UNSTABLE, MAX_STEPS, TOO_SHORT = range(len(STATUS_NAMES))
_FULL_WINDOW = 2 * WINDOW * (1 - 1e-9)  # T >= 2 W, with room for T = k dt rounding


def _python(a):
    """A float array as Python floats (nested lists for arrays), NaN and inf as None."""
    arr = np.asarray(a, dtype=float)
    out = np.where(np.isfinite(arr), arr, None)
    return out.item() if out.ndim == 0 else out.tolist()


def _python_bool(a):
    arr = np.asarray(a, dtype=bool)
    return bool(arr) if arr.ndim == 0 else arr.tolist()


def _has_tracer(tree) -> bool:
    """True when a leaf of ``tree`` is a JAX tracer (inside ``jit``/``vmap``/``grad``: no values to print)."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(tree))


def _format_value(a, unit: str = "") -> str:
    """One number for a repr: ``%.6g`` with its unit, ``None`` where it is NaN (undefined)."""
    x = float(np.asarray(a))
    if np.isnan(x):
        return "None"
    return f"{x:.6g}" + (f" {unit}" if unit else "")


def _format_range(a, unit: str = "") -> str:
    """The range of a grid's values for a repr: ``min ... max unit`` over the defined (non-NaN) entries."""
    arr = np.asarray(a, dtype=float)
    defined = arr[~np.isnan(arr)]
    if defined.size == 0:
        return "None"
    text = f"{defined.min():.6g} ... {defined.max():.6g}" + (f" {unit}" if unit else "")
    missing = arr.size - defined.size
    return text + (f" ({missing} undefined)" if missing else "")


_METRIC_UNITS = (("max_displacement", "m"), ("final_amplitude", "m"), ("sync_amplitude", "m"),
                 ("growth_rate", "1/s"), ("t_final", "s"), ("settling_time", "s"))


class Metrics(eqx.Module):
    """Per-run metrics (scalars, or arrays with the grid's shape); definitions in the module docstring.

    Attributes
    ----------
    max_displacement, final_amplitude, sync_amplitude : m (NaN where the run cannot define them).
    growth_rate : 1/s (NaN where undefined: a short run, a final amplitude at rest).
    unstable : bool, the physics is unstable (reached the gap, or the envelope grows); False when undetermined.
    t_final : s, where the run ended (``t_end``, the gap stop, or the last resolved / finite step).
    settling_time : s (NaN unless ``settled``).
    settled : bool.
    status : int32 code, :data:`STATUS_NAMES` (``status_name`` gives the names).
    determined : bool, the verdict is stable or unstable (status ``ok`` or ``reached_gap``).
    short : bool, status ``ok`` from a run shorter than the final second (``allow_short=True``):
        its verdict rests on the gap alone.
    touched : bool, the rotor touched a touchdown (retainer) bearing in the run (False for a
        plant without one); the verdict of a determined run is then ``touchdown``.
    """

    max_displacement: Float[Array, "..."]
    final_amplitude: Float[Array, "..."]
    sync_amplitude: Float[Array, "..."]
    growth_rate: Float[Array, "..."]
    unstable: Bool[Array, "..."]
    t_final: Float[Array, "..."]
    settling_time: Float[Array, "..."]
    settled: Bool[Array, "..."]
    status: Int[Array, "..."]
    determined: Bool[Array, "..."]
    short: Bool[Array, "..."]
    touched: Bool[Array, "..."] = False

    @property
    def verdict(self):
        """``"stable"``/``"unstable"``/``"touchdown"``/``"undetermined"`` (a str, or a numpy array
        of str for grids)."""
        v = verdict_names(self.unstable, self.determined, self.touched)
        return str(v) if v.ndim == 0 else v

    @property
    def status_name(self):
        """The status as a name of :data:`STATUS_NAMES` (a str, or a numpy array of str for grids)."""
        v = np.asarray(STATUS_NAMES)[np.asarray(self.status)]
        return str(v) if v.ndim == 0 else v

    def __repr__(self) -> str:
        """The verdict, the status and each metric with its unit (None where undefined); for a grid,
        its shape, the verdict counts and each metric's range. Traced metrics print as array shapes."""
        if _has_tracer(self):
            return eqx.tree_pformat(self)
        shape = np.shape(self.status)
        if shape == ():
            fields = [f"verdict={self.verdict!r}", f"status={self.status_name!r}"]
            fields += [f"{name}={_format_value(getattr(self, name), unit)}" for name, unit in _METRIC_UNITS]
            fields += [f"{name}={bool(np.asarray(getattr(self, name)))}" for name in ("settled", "short")]
            return "Metrics(" + ", ".join(fields) + ")"
        verdicts = np.asarray(self.verdict)
        counts = ", ".join(f"{int(np.sum(verdicts == v))} {v}" for v in ("stable", "unstable", "undetermined"))
        if np.any(verdicts == "touchdown"):
            counts += f", {int(np.sum(verdicts == 'touchdown'))} touchdown"
        lines = [f"Metrics over a grid of shape {shape}: {counts}"]
        lines += [f"  {name}: {_format_range(getattr(self, name), unit)}" for name, unit in _METRIC_UNITS]
        lines.append(f"  settled: {int(np.sum(np.asarray(self.settled)))} of {verdicts.size}")
        return "\n".join(lines)

    def as_dict(self):
        """Plain-Python dict for JSON: floats (nested lists for grids), ``None`` where a metric is undefined."""
        return {
            "max_displacement": _python(self.max_displacement),
            "final_amplitude": _python(self.final_amplitude),
            "sync_amplitude": _python(self.sync_amplitude),
            "growth_rate": _python(self.growth_rate),
            "t_final": _python(self.t_final),
            "settling_time": _python(self.settling_time),
            "settled": _python_bool(self.settled),
            "status": self.status_name if np.ndim(self.status) == 0 else self.status_name.tolist(),
            "determined": _python_bool(self.determined),
            "short": _python_bool(self.short),
            "touched": _python_bool(self.touched),
            "verdict": self.verdict if np.ndim(self.unstable) == 0 else self.verdict.tolist(),
        }


def verdict_names(unstable, determined, touched=False) -> np.ndarray:
    """The verdicts (numpy array of str, the flags' shape) of :attr:`Metrics.verdict` from its
    flags ``unstable``, ``determined`` and ``touched`` (bool arrays; ``unstable`` and
    ``touched`` count only where ``determined``)."""
    d = np.asarray(determined).astype(bool)
    v = np.where(np.asarray(unstable).astype(bool), "unstable", np.where(d, "stable", "undetermined"))
    return np.where(d & np.asarray(touched).astype(bool), "touchdown", v)


def _band(r0, clearance):
    return SETTLE_FRACTION * jnp.where(r0 > AMPLITUDE_FLOOR, r0, clearance)


def _basis(sync_freq, t):
    return jnp.stack([jnp.sin(sync_freq * t), jnp.cos(sync_freq * t), jnp.ones_like(t)], axis=-1)


def _assemble(max_disp, e1, e2, normal, rhs, sync_freq, clearance, T, settling_time, band, *,
              allow_short=False, nonfinite=False, step_unstable=False, max_steps=False, touched=False) -> Metrics:
    """Metrics and status from the envelope maxima, the fit's normal equations and the integrator's flags.

    ``nonfinite``, ``step_unstable``, ``max_steps``: bool (arrays of the run's shape), what the
    integrator saw; the status adds what the numbers show (module docstring, "Status of a run").
    """
    tiny = 1e-300
    growth = jnp.where(
        (e1 > 0) & (e2 > 0), jnp.log(jnp.maximum(e2, tiny) / jnp.maximum(e1, tiny)) / WINDOW, 0.0
    )
    coef = jnp.linalg.solve(normal + 1e-30 * jnp.eye(3), rhs)  # (3, k)
    sync = jnp.max(jnp.hypot(coef[0], coef[1]))
    rotating = sync_freq > 0  # a zero synchronous frequency makes sin == 0: no fit

    reached = max_disp >= clearance
    window = T >= _FULL_WINDOW
    finite = (jnp.isfinite(clearance) & jnp.isfinite(sync_freq) & jnp.isfinite(T) & jnp.isfinite(max_disp)
              & jnp.isfinite(settling_time) & jnp.isfinite(band))
    finite_window = jnp.isfinite(e1) & jnp.isfinite(e2) & (jnp.isfinite(sync) | ~rotating)
    bad = jnp.asarray(nonfinite) | ~finite | (window & ~finite_window)

    status = jnp.where(~reached & ~window & (not bool(allow_short)), TOO_SHORT, OK)
    status = jnp.where(reached, REACHED_GAP, status)
    status = jnp.where(max_steps, MAX_STEPS, status)
    status = jnp.where(bad, NONFINITE, status)
    status = jnp.where(step_unstable, STEP_UNSTABLE, status).astype(jnp.int32)

    determined = (status == OK) | (status == REACHED_GAP)
    grows = window & (growth > GROWTH_TOL) & (e2 > AMPLITUDE_FLOOR)
    unstable = determined & (reached | grows)
    stable = determined & ~unstable
    settled = stable & (settling_time <= T - WINDOW)
    numbers = (status != NONFINITE) & (status != STEP_UNSTABLE)
    nan = jnp.nan
    return Metrics(
        max_displacement=jnp.where(numbers, max_disp, nan),
        final_amplitude=jnp.where(numbers & window, e2, nan),
        sync_amplitude=jnp.where(numbers & window & rotating, sync, nan),
        growth_rate=jnp.where(numbers & window & (e2 > AMPLITUDE_FLOOR), growth, nan),
        unstable=unstable,
        t_final=T,
        settling_time=jnp.where(settled, settling_time, nan),
        settled=settled,
        status=status,
        determined=determined,
        short=(status == OK) & ~window,
        touched=jnp.asarray(touched, dtype=bool),
    )


def compute_metrics(ts, disp, valid, sync_freq, clearance, *, allow_short: bool = False,
                    max_steps=False, nonfinite=False, touched=False) -> Metrics:
    """Metrics of one run.

    Parameters
    ----------
    ts : (N,) sample times, s (ascending).
    disp : (N, k) displacement signals, m (entries where ``valid`` is False are ignored).
    valid : (N,) bool, samples inside the integrated interval.
    sync_freq : synchronous angular frequency, rad/s.
    clearance : m.
    allow_short : accept a run shorter than the final second (status ``ok``, ``short``) instead of ``too_short``.
    max_steps : bool, the solver stopped before ``t_end`` (status ``max_steps``).
    nonfinite : bool, the integrator saw a NaN or inf (status ``nonfinite``); NaN/inf in the
        valid samples count as well.
    touched : bool, the rotor touched a touchdown bearing (``Metrics.touched``).
    """
    ts = jnp.asarray(ts)
    disp = jnp.asarray(disp)
    valid = jnp.asarray(valid)
    bad = jnp.any(valid[:, None] & ~jnp.isfinite(disp)) | jnp.asarray(nonfinite)
    disp = jnp.where(valid[:, None], disp, 0.0)
    r = jnp.max(jnp.abs(disp), axis=1)
    T = jnp.max(jnp.where(valid, ts, -jnp.inf))
    last = valid & (ts > T - WINDOW)
    prev = valid & (ts > T - 2 * WINDOW) & (ts <= T - WINDOW)
    e2 = jnp.max(jnp.where(last, r, 0.0))
    e1 = jnp.max(jnp.where(prev, r, 0.0))
    max_disp = jnp.max(r)

    fit = valid & (ts > T - 2 * WINDOW)
    w = fit.astype(disp.dtype)
    basis = _basis(sync_freq, ts)
    normal = (basis * w[:, None]).T @ basis
    rhs = (basis * w[:, None]).T @ disp

    band = _band(r[0], clearance)
    exceed = valid & (r > band)
    settling = jnp.max(jnp.where(exceed, ts, 0.0))
    return _assemble(max_disp, e1, e2, normal, rhs, sync_freq, clearance, T, settling, band,
                     allow_short=allow_short, nonfinite=bad, max_steps=max_steps, touched=touched)


def smooth_growth_rate(disp, dt: float):
    """Smooth envelope growth rate of sampled displacements, 1/s (module docstring).

    ``disp`` (N, k) m sampled at interval ``dt`` s; its last ``2 W`` (1 s) are used:
    ``0.5 ln(R2/R1) / W`` with ``R1, R2`` the mean of ``sum_j d_j^2`` over the last two
    windows of ``W`` = :data:`WINDOW`. 0 when either is 0. Differentiable in ``disp``.
    ``ValueError`` if there is less than 1 s of samples.
    """
    n = int(round(WINDOW / float(dt)))
    if disp.shape[0] < 2 * n:
        raise ValueError(f"the smooth growth rate needs at least {2 * WINDOW:g} s of samples, got "
                         f"{disp.shape[0]} samples at {dt} s")
    scale = jnp.maximum(jnp.max(jnp.abs(jax.lax.stop_gradient(disp))), AMPLITUDE_FLOOR)  # no underflow
    r2 = jnp.sum((disp / scale) ** 2, axis=-1)
    m1, m2 = jnp.mean(r2[-2 * n:-n]), jnp.mean(r2[-n:])
    tiny = 1e-300
    safe1, safe2 = jnp.where(m1 > tiny, m1, 1.0), jnp.where(m2 > tiny, m2, 1.0)
    return jnp.where((m1 > tiny) & (m2 > tiny), 0.5 * jnp.log(safe2 / safe1) / WINDOW, 0.0)


class SteadySettling(eqx.Module):
    """Settling to the synchronous steady state (module docstring): scalars, or arrays of a grid's shape.

    time : s, the last sample time outside the band (0 if none).
    settled : bool, the verdict is stable and e stayed inside the band over the final window.
    band : the band's half-width, m (``SETTLE_FRACTION`` times the largest deviation).
    """

    time: Float[Array, "..."]
    settled: Bool[Array, "..."]
    band: Float[Array, "..."]


def steady_state_settling(ts, disp, valid, sync_freq, clearance, *, allow_short: bool = False) -> SteadySettling:
    """Settling time of one run to its own final synchronous orbit (``steady_settling_time``).

    Parameters
    ----------
    ts : (N,) sample times, s (ascending; at least one valid sample in the last second).
    disp : (N, k) displacement signals, m (entries where ``valid`` is False are ignored).
    valid : (N,) bool, samples inside the integrated interval.
    sync_freq : synchronous angular frequency, rad/s (> 0 for a meaningful fit;
        0 fits only the constant ``c_j``, i.e. settling to rest or an offset).
    clearance : m (for the verdict that ``settled`` requires).
    allow_short : as :func:`compute_metrics` (the verdict ``settled`` requires).

    For a :class:`rotorjax.SimulationResult` ``r`` of loop ``l``:
    ``steady_state_settling(r.ts, r.displacements, r.valid, l.plant.synchronous_frequency, l.plant.clearance)``.
    """
    ts = jnp.asarray(ts)
    disp = jnp.asarray(disp)
    valid = jnp.asarray(valid)
    if ts.ndim != 1 or disp.ndim != 2 or disp.shape[0] != ts.shape[0] or valid.shape != ts.shape:
        raise ValueError(f"steady_state_settling: need ts (N,), disp (N, k), valid (N,); got {ts.shape}, "
                         f"{disp.shape}, {valid.shape}")
    m = compute_metrics(ts, disp, valid, sync_freq, clearance, allow_short=allow_short)
    T = m.t_final
    fit = valid & (ts > T - 2 * WINDOW)
    w = fit.astype(disp.dtype)[:, None]
    basis = _basis(sync_freq, ts)
    coef = jnp.linalg.lstsq(basis * w, disp * w)[0]  # (3, k); minimum norm where w == 0 makes it singular
    e = jnp.max(jnp.abs(disp - basis @ coef), axis=1)
    e = jnp.where(valid, e, 0.0)
    band = SETTLE_FRACTION * jnp.max(e)
    exceed = valid & (e > band) & (band > AMPLITUDE_FLOOR * SETTLE_FRACTION)
    time = jnp.max(jnp.where(exceed, ts, 0.0))
    return SteadySettling(time=time, settled=m.determined & (~m.unstable) & (time <= T - WINDOW), band=band)


class MetricsAccumulator(eqx.Module):
    """Streaming form of :func:`compute_metrics` for fixed-step runs (samples at ``k dt``).

    Memory: the current bin's sums plus the last 20 closed bins of 0.05 s (slot
    0 = the most recent), each with the envelope max and the 3 x 3 + 3 x k
    least-squares sums; O(k) numbers, independent of the run length.
    :meth:`update` per sample touches only the current bin; :meth:`close_bin`
    (once per bin, from the integrator's outer loop) shifts it into the
    history, static slices only. Times are formed as ``float(k) * dt`` with an
    explicit conversion: multiplying the int64 counter by a Python float
    inside the vmapped scan deadlocked XLA:CPU (jax 0.10.2) for some batch
    sizes. Use :meth:`start`, :meth:`update` (or :meth:`update_bin` for a bin's samples at
    once), :meth:`close_bin`, :meth:`finish`.
    """

    steps_per_bin: int = eqx.field(static=True)
    dt: float = eqx.field(static=True)
    sync_freq: Float[Array, ""]
    r_max: Float[Array, ""]
    band: Float[Array, ""]
    last_exceed: Float[Array, ""]
    k_last: Array
    n_closed: Array
    cur_count: Array
    cur_max: Float[Array, ""]
    cur_normal: Float[Array, "3 3"]
    cur_rhs: Float[Array, "3 k"]
    bin_max: Float[Array, " nb"]
    bin_normal: Float[Array, "nb 3 3"]
    bin_rhs: Float[Array, "nb 3 k"]

    @classmethod
    def start(cls, disp0, steps_per_bin: int, dt: float, sync_freq=0.0, clearance=1.0):
        """Accumulator holding the sample at t = 0 (``disp0`` (k,), m), counted in bin 0."""
        k = disp0.shape[0]
        z = jnp.zeros((), dtype=disp0.dtype)
        acc = cls(
            steps_per_bin=int(steps_per_bin),
            dt=float(dt),
            sync_freq=jnp.asarray(sync_freq, dtype=disp0.dtype),
            r_max=z,
            band=_band(jnp.max(jnp.abs(disp0)), clearance),
            last_exceed=z,
            k_last=jnp.asarray(0),
            n_closed=jnp.asarray(0),
            cur_count=jnp.asarray(0),
            cur_max=z,
            cur_normal=jnp.zeros((3, 3), dtype=disp0.dtype),
            cur_rhs=jnp.zeros((3, k), dtype=disp0.dtype),
            bin_max=jnp.zeros((_N_BINS,), dtype=disp0.dtype),
            bin_normal=jnp.zeros((_N_BINS, 3, 3), dtype=disp0.dtype),
            bin_rhs=jnp.zeros((_N_BINS, 3, k), dtype=disp0.dtype),
        )
        return acc.update(jnp.asarray(0), disp0)

    def update(self, k, disp):
        """Add the sample ``disp`` (k,) at time ``k dt`` to the current bin."""
        t = jnp.asarray(k).astype(disp.dtype) * self.dt
        r = jnp.max(jnp.abs(disp))
        phi = _basis(self.sync_freq, t)
        return eqx.tree_at(
            lambda a: (a.r_max, a.last_exceed, a.k_last, a.cur_count, a.cur_max, a.cur_normal, a.cur_rhs),
            self,
            (
                jnp.maximum(self.r_max, r),
                jnp.where(r > self.band, t, self.last_exceed),
                jnp.asarray(k),
                self.cur_count + 1,
                jnp.maximum(self.cur_max, r),
                self.cur_normal + jnp.outer(phi, phi),
                self.cur_rhs + jnp.outer(phi, disp),
            ),
        )

    def update_bin(self, ks, disps, take, phi=None):
        """Add the samples ``disps`` (m, k) at times ``ks dt`` (``ks`` (m,) increasing) where
        ``take`` (m,) bool is True, at once: the same sums as :meth:`update` per taken sample,
        in one vectorised pass (the fixed-step integrators call it once per bin).

        ``phi`` (m, 3): the fit's basis ``(sin, cos, 1)(sync_freq ks dt)`` at those samples if
        the caller has it (:mod:`rotorjax.etd` forms it by exact rotations); computed here
        otherwise.
        """
        dtype = disps.dtype
        t = jnp.asarray(ks).astype(dtype) * self.dt
        if phi is None:
            phi = _basis(self.sync_freq, t)
        r = jnp.max(jnp.abs(disps), axis=-1)
        w = take.astype(dtype)
        r_taken = jnp.where(take, r, 0.0)
        exceed = take & (r > self.band)
        return eqx.tree_at(
            lambda a: (a.r_max, a.last_exceed, a.k_last, a.cur_count, a.cur_max, a.cur_normal, a.cur_rhs),
            self,
            (
                jnp.maximum(self.r_max, jnp.max(r_taken)),
                jnp.where(jnp.any(exceed), jnp.max(jnp.where(exceed, t, -jnp.inf)), self.last_exceed),
                jnp.where(jnp.any(take), jnp.max(jnp.where(take, ks, 0)), self.k_last).astype(self.k_last.dtype),
                self.cur_count + jnp.sum(take).astype(self.cur_count.dtype),
                jnp.maximum(self.cur_max, jnp.max(r_taken)),
                self.cur_normal + jnp.sum((w[:, None] * phi)[:, :, None] * phi[:, None, :], axis=0),
                self.cur_rhs + jnp.sum((w[:, None] * phi)[:, :, None] * disps[:, None, :], axis=0),
            ),
        )

    def close_bin(self):
        """Shift the current bin into the history (a no-op if it received no sample)."""
        has = self.cur_count > 0

        def push(hist, cur):
            pushed = jnp.concatenate([cur[None], hist[:-1]])
            return jnp.where(has, pushed, hist)

        return eqx.tree_at(
            lambda a: (a.n_closed, a.cur_count, a.cur_max, a.cur_normal, a.cur_rhs, a.bin_max, a.bin_normal, a.bin_rhs),
            self,
            (
                self.n_closed + has.astype(self.n_closed.dtype),
                jnp.zeros_like(self.cur_count),
                jnp.zeros_like(self.cur_max),
                jnp.zeros_like(self.cur_normal),
                jnp.zeros_like(self.cur_rhs),
                push(self.bin_max, self.cur_max),
                push(self.bin_normal, self.cur_normal),
                push(self.bin_rhs, self.cur_rhs),
            ),
        )

    def finish(self, clearance, *, allow_short: bool = False, nonfinite=False, step_unstable=False,
               touched=False) -> Metrics:
        """The :class:`Metrics` of the samples added so far.

        ``clearance`` in m; ``allow_short`` as :func:`compute_metrics`; ``nonfinite``,
        ``step_unstable``: bool, what the integrator saw (the run's status); ``touched``: bool,
        the rotor touched a touchdown bearing (``Metrics.touched``).
        """
        acc = self.close_bin()
        T = acc.k_last.astype(acc.bin_max.dtype) * acc.dt
        exists = jnp.arange(_N_BINS) < acc.n_closed
        n = _BINS_PER_WINDOW
        e2 = jnp.max(jnp.where(exists[:n], acc.bin_max[:n], 0.0))
        e1 = jnp.max(jnp.where(exists[n:], acc.bin_max[n:], 0.0))
        normal = jnp.sum(jnp.where(exists[:, None, None], acc.bin_normal, 0.0), axis=0)
        rhs = jnp.sum(jnp.where(exists[:, None, None], acc.bin_rhs, 0.0), axis=0)
        return _assemble(acc.r_max, e1, e2, normal, rhs, acc.sync_freq, clearance, T, acc.last_exceed, acc.band,
                         allow_short=allow_short, nonfinite=nonfinite, step_unstable=step_unstable, touched=touched)


SYNC_SAMPLES_PER_REVOLUTION = 8
"""Fewest samples per revolution :func:`synchronous_amplitude` fits over."""


def synchronous_amplitude(ts, signals, valid, sync_freq, t_final):
    """Amplitude of the synchronous Fourier component of sampled signals over the last whole
    revolutions, in the signals' units (the largest over the signals), or None.

    The window is the ``n`` whole revolutions of period ``P = 2 pi / sync_freq`` that end at
    ``t_final`` and fit in the final second (``n = floor(2 W / P)``, at least 1 where the run holds
    one revolution); over it each signal is fitted by least squares with
    ``a cos(w t) + b sin(w t) + c`` (exact for a synchronous signal with an offset, whatever the
    samples' phase) and its amplitude is ``hypot(a, b)``. None where the frequency is not > 0,
    the run holds less than one revolution, or the window has fewer than
    :data:`SYNC_SAMPLES_PER_REVOLUTION` valid samples per revolution or a non-finite one.

    Parameters
    ----------
    ts : (N,) sample times, s. signals : (N, k) samples (e.g. currents, A).
    valid : (N,) bool, samples inside the run. sync_freq : rad/s. t_final : the run's end, s.
    """
    ts = np.asarray(ts, dtype=float)
    sig = np.asarray(signals, dtype=float).reshape(ts.shape[0], -1)
    valid = np.asarray(valid, dtype=bool)
    w, T = float(np.asarray(sync_freq)), float(np.asarray(t_final))
    if not (np.isfinite(w) and w > 0 and np.isfinite(T)):
        return None
    period = 2.0 * np.pi / w
    n = max(1, int(np.floor(2 * WINDOW / period * (1 + 1e-12))))
    start = T - n * period
    if start < -1e-12 * period:
        return None
    take = valid & (ts > start + 1e-9 * period) & (ts <= T + 1e-12 * max(T, 1.0))
    if np.sum(take) < SYNC_SAMPLES_PER_REVOLUTION * n or not np.all(np.isfinite(sig[take])):
        return None
    t = ts[take]
    basis = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)], axis=1)
    coef = np.linalg.lstsq(basis, sig[take], rcond=None)[0]
    return float(np.max(np.hypot(coef[0], coef[1])))


class ControlCurrents(eqx.Module):
    """The control current of one run per bearing axis, evaluated on its saved states
    (:func:`control_currents`); numpy arrays.

    Attributes
    ----------
    ts : (N,) sample times, s. currents : (N, m) the total control current per axis, A
        (:meth:`rotorjax.ClosedLoop.control_current`). valid : (N,) bool, samples inside the run.
    labels : the m bearing axes (:meth:`rotorjax.HasLevitationLoop.levitation_loop`).
    bias : the plant's bias current, A (:attr:`rotorjax.AbstractPlant.bias_current`).
    limit : the largest control current the coils carry, A (:func:`control_current_limit`), or
        None where the plant models no coils.
    """

    ts: np.ndarray
    currents: np.ndarray
    valid: np.ndarray
    labels: tuple = eqx.field(static=True)
    bias: float = eqx.field(static=True)
    limit: float | None = eqx.field(static=True, default=None)


def control_current_limit(plant) -> float | None:
    """The largest control current per axis the plant's coils carry, A, or None where it models
    no coils: for a plant with a coil model (:class:`rotorjax.HasCoils` whose ``coil_currents`` is
    defined; a static option that leaves the coils out raises there) both coil currents
    ``IB +- i`` stay in ``[0, i_max]``, so ``|i| <= min(IB, i_max - IB)``
    (:func:`rotorjax.amb.limit_current`), with ``IB`` the bias current and ``i_max`` the plant's
    parameter of that name (inf where it has none: then ``IB``)."""
    from .plants._capabilities import HasCoils

    if not isinstance(plant, HasCoils):
        return None
    x = jnp.zeros((plant.n_states,))
    u = jnp.zeros((plant.n_inputs,))
    try:
        jax.eval_shape(plant.coil_currents, x, u)
    except ValueError:  # the coils left out by a static option (a linear bearing)
        return None
    bias = float(np.asarray(plant.bias_current))
    names = {p.name for p in plant.PARAMETERS}
    i_max = float(np.asarray(plant.parameter_where("i_max")(plant))) if "i_max" in names else float("inf")
    return float(min(bias, i_max - bias))


@eqx.filter_jit
def _control_currents_program(loop, ts, states, controller_states):
    """``loop.control_current`` over the samples (``jax.vmap``) as one compiled program: evaluated
    eagerly, its operations compiled one by one (about 90 small programs, 2.7 s of a warm
    ``simulate``)."""
    return jax.vmap(loop.control_current)(ts, states, controller_states)


def control_currents(loop, solution) -> ControlCurrents:
    """The total control current per bearing axis of one run, A: the control law
    (:meth:`rotorjax.ClosedLoop.control_current`) evaluated on the run's saved plant and
    controller states (``jax.vmap`` over the samples), nothing stored during the run.

    ``ValueError`` (one line, the reason) where the solution has no saved states (a fixed-step
    or sampled-data run keeps none) or the plant has no levitation loop
    (:class:`rotorjax.HasLevitationLoop`) to define its control current."""
    from .plants._capabilities import HasLevitationLoop

    plant = loop.plant
    if solution.states is None or solution.controller_states is None:
        raise ValueError("the run saved no plant and controller states (a fixed-step or sampled-data run): "
                         "its control current cannot be evaluated")
    if not isinstance(plant, HasLevitationLoop):
        raise ValueError(f"{type(plant).__name__} has no levitation loop (HasLevitationLoop): its control current "
                         "is not defined")
    currents = _control_currents_program(loop, jnp.asarray(solution.ts), jnp.asarray(solution.states),
                                         solution.controller_states)
    return ControlCurrents(ts=np.asarray(solution.ts), currents=np.asarray(currents),
                           valid=np.asarray(solution.valid, dtype=bool),
                           # the labels only: the loop's matrices traced abstractly, not computed op by op
                           labels=tuple(eqx.filter_eval_shape(lambda p: p.levitation_loop()[3], plant)),
                           bias=float(np.asarray(plant.bias_current)), limit=control_current_limit(plant))


def synchronous_amplitude_traced(ts, signals, valid, sync_freq, t_final):
    """:func:`synchronous_amplitude` in JAX (traceable, for a sweep's batched program): the same
    window of whole revolutions and fit (solved by its normal equations), NaN where that function
    gives None. Shapes: ``ts`` (N,), ``signals`` (N, k), ``valid`` (N,); units as there."""
    ts = jnp.asarray(ts)
    sig = jnp.asarray(signals).reshape(ts.shape[0], -1)
    w = jnp.asarray(sync_freq, dtype=sig.dtype)
    T = jnp.asarray(t_final, dtype=sig.dtype)
    rotating = jnp.isfinite(w) & (w > 0) & jnp.isfinite(T)
    period = 2.0 * jnp.pi / jnp.where(rotating, w, 1.0)
    n = jnp.maximum(1.0, jnp.floor(2 * WINDOW / period * (1 + 1e-12)))
    start = T - n * period
    take = valid & (ts > start + 1e-9 * period) & (ts <= T + 1e-12 * jnp.maximum(T, 1.0))
    enough = jnp.sum(take) >= SYNC_SAMPLES_PER_REVOLUTION * n
    finite = jnp.all(jnp.where(take[:, None], jnp.isfinite(sig), True))
    defined = rotating & (start >= -1e-12 * period) & enough & finite
    t = jnp.where(take, ts, 0.0)
    basis = jnp.stack([jnp.cos(w * t), jnp.sin(w * t), jnp.ones_like(t)], axis=1) * take[:, None]
    y = jnp.where(take[:, None], sig, 0.0)
    normal = basis.T @ basis
    coef = jnp.linalg.solve(jnp.where(defined, normal, jnp.eye(3)), basis.T @ y)
    return jnp.where(defined, jnp.max(jnp.hypot(coef[0], coef[1])), jnp.nan)


def sync_current(loop, solution):
    """``sync_current`` of one adaptive run, A, or None: the amplitude
    (:func:`synchronous_amplitude`) of the total control current per bearing axis
    (:func:`control_currents`: the levitation current plus the controller's), over the last whole
    revolutions.

    None where the run stopped early or is undetermined (status other than ``ok``), where the
    solution has no saved states (a fixed-step run: :func:`rotorjax.sweep` with
    ``sync_current=True`` computes it inside the run's program), or where the plant has
    no levitation loop (:class:`rotorjax.HasLevitationLoop`) to define its control current."""
    if int(np.asarray(solution.metrics.status)) != OK:
        return None
    try:
        cur = control_currents(loop, solution)
    except ValueError:
        return None
    return synchronous_amplitude(cur.ts, cur.currents, cur.valid, loop.plant.synchronous_frequency,
                                 solution.metrics.t_final)
