"""Grids of runs in one compiled program: the same :func:`simulate` under ``jax.vmap``."""

from __future__ import annotations

import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _devices, _programs, _rows
from ._devices import _default_batch_size, _gather, _map_points, _over_devices, _shard
from .loop import ClosedLoop
from .params import set_params, validated
from .simulate import SolverSettings, default_initial_state


HOISTING_OPTION = "xla_cpu_small_while_loop_byte_threshold=1000000000"
"""XLA:CPU backend option: run every while loop whose iteration moves less than 1 GB as one
compiled kernel instead of one dispatched kernel per fused operation (XLA's small-while-loop
hoisting; its default bound is 1 KB)."""
LOOP_FLAGS = (f"--xla_backend_extra_options={HOISTING_OPTION},{_rows.MULTI_OUTPUT_OPTION}",
              "--xla_disable_hlo_passes=cpu_multi_output_fusion")
"""XLA:CPU options for the batched fixed-step loops (:func:`use_cpu_cores`). The numbers do not
change; the time of a sweep does (benchmarks/bench_sweep.py):

- :data:`HOISTING_OPTION`. With it, the sweep's program is compiled without YNNPACK fusions
  (:data:`_HOISTED_OPTIONS`): those are library calls that the hoisting cannot take in.
- :data:`rotorjax._rows.MULTI_OUTPUT_OPTION`: XLA's instruction fusion no longer duplicates a
  value into each of its consumers, under which a batch of runs is evaluated as rows over the
  runs (:mod:`rotorjax._rows`), the step fused into loops vectorised across the runs.
- XLA:CPU's separate multi-output fusion pass stays off (``--xla_disable_hlo_passes``): it
  makes the row-evaluated step slower, and in jaxlib 0.10.2 it merges sibling scatters (the FE
  assembly's) into a fusion that XLA then cannot emit (a failed CHECK in symbolic_map.cc
  aborts the process).
"""
_HOISTED_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}
"""XLA compile options of the sweep's program where :data:`HOISTING_OPTION` is in effect (small
dots and reductions as XLA's own loops, not YNNPACK calls)."""
_XLA_OPTIONS_JAXLIB = ((0, 10), (0, 11))
"""jaxlib versions (from, below) whose XLA knows these options (an unknown flag aborts XLA)."""


def _known_jaxlib() -> bool:
    try:
        import jaxlib

        version = tuple(int(p) for p in jaxlib.__version__.split(".")[:2])
    except (ImportError, AttributeError, ValueError):
        return False
    return _XLA_OPTIONS_JAXLIB[0] <= version < _XLA_OPTIONS_JAXLIB[1]


def use_cpu_cores() -> None:
    """:func:`rotorjax._devices.use_cpu_cores` (each CPU core a JAX device) and :data:`LOOP_FLAGS`.

    Only before JAX starts its backend (as ``rotorjax sweep`` calls it), only for jaxlib
    versions known to accept the option, and an option already named in ``XLA_FLAGS`` is left
    as given. The numbers do not depend on it; the time of a sweep does.
    """
    _devices.use_cpu_cores()
    try:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            return
    except (ImportError, AttributeError):  # private API moved: leave XLA's defaults
        return
    if not _known_jaxlib():
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "--xla_backend_extra_options" in flags:
        return
    if "--xla_disable_hlo_passes" in flags:  # the fusion option only with its pass off
        extra = [f"--xla_backend_extra_options={HOISTING_OPTION}"]
    else:
        extra = list(LOOP_FLAGS)
    os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()


def grid_points(grid: dict) -> tuple[dict, tuple[int, ...]]:
    """Outer product of 1-d value lists: ``({name: (P,) array}, shape)`` with P = prod(shape)."""
    if not grid:
        raise ValueError("the grid is empty: give at least one parameter with values")
    axes = []
    for name, values in grid.items():
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.size == 0:
            raise ValueError(f"grid values for {name!r} are empty")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"grid values for {name!r} contain NaN or inf")
        axes.append(v)
    mesh = np.meshgrid(*axes, indexing="ij")
    shape = mesh[0].shape
    return {name: m.reshape(-1) for name, m in zip(grid, mesh)}, shape


FOLD_MAX_NUMBERS = 4096
"""Largest count of array entries of a loop that a sweep whose loops run as rows
(:func:`rotorjax._rows.enabled`) compiles into its program as constants (:class:`_Constants`)."""


class _Constants:
    """A loop held as compile-time constants of the sweep's program (a static argument of its
    ``jit``: equal, and hashed, by its structure and its leaves' values).

    The row evaluation of the step loop (:mod:`rotorjax._rows`) then sees them as numbers, and
    so what the integrator computes from them alone as the program is traced (``ETDRK4``: the
    input matrix, the start of the controller state): a weight switched off, a zero imbalance or
    a zero entry of an output matrix costs no operation per run. The grid's parameters stay
    traced.
    """

    __slots__ = ("loop", "_key")

    def __init__(self, loop):
        leaves, tree = jax.tree.flatten(loop)
        self.loop = loop
        self._key = (tree, tuple((np.shape(a), np.asarray(a).dtype.str, np.asarray(a).tobytes()) if eqx.is_array(a)
                                 else a for a in leaves))

    def __hash__(self):
        return hash(self._key)

    def __eq__(self, other):
        return isinstance(other, _Constants) and self._key == other._key


def _as_constants(loop, settings):
    """``loop`` as :class:`_Constants` where its loops run as rows (:func:`rotorjax._rows.enabled`
    and the integrator's ``rows``) and the loop is small enough (:data:`FOLD_MAX_NUMBERS`);
    otherwise ``loop`` (its arrays traced arguments)."""
    if not (_rows.enabled() and getattr(settings, "rows", False)):
        return loop
    leaves = [a for a in jax.tree.leaves(loop) if eqx.is_array(a)]
    if sum(int(np.size(a)) for a in leaves) > FOLD_MAX_NUMBERS:
        return loop
    try:
        held = _Constants(loop)
        hash(held)
    except TypeError:  # a leaf that cannot be hashed: traced as usual
        return loop
    return held


def _run_with_sync_current(loop, x0, t_end, settings, save_series):
    """One run with its ``sync_current`` (A, NaN where undefined; :func:`rotorjax.metrics.sync_current`)
    computed in the run's program: the total control current per axis
    (:meth:`rotorjax.ClosedLoop.control_current`) sampled at every step of a fixed-step integrator
    (``outputs``; the integrators that batch take them) or evaluated on the saved states of an
    adaptive one, its synchronous amplitude over the last whole revolutions
    (:func:`rotorjax.metrics.synchronous_amplitude_traced`), NaN unless the status is ``ok``.
    The samples are reduced here: the solution's ``outputs`` holds ``{"sync_current": value}``."""
    from .metrics import OK, synchronous_amplitude_traced
    from .plants._capabilities import HasLevitationLoop

    if not isinstance(loop.plant, HasLevitationLoop):  # no control current defined: NaN at every point
        sol = settings.run(loop, x0, t_end, save_series)
        nan = jnp.full((), jnp.nan, dtype=jnp.result_type(float))
        return eqx.tree_at(lambda s: s.outputs, sol, {"sync_current": nan}, is_leaf=lambda v: v is None)
    if settings.batched:
        prepared = loop.prepared()
        sol = settings.run(loop, x0, t_end, save_series,
                           outputs=lambda t, x, c: (jnp.asarray(t, float), prepared.control_current(t, x, c)))
        ts, currents = sol.outputs
        valid = jnp.arange(ts.shape[0]) <= sol.steps
    else:
        sol = settings.run(loop, x0, t_end, save_series)
        ts, valid = sol.ts, sol.valid
        currents = jax.vmap(loop.control_current)(sol.ts, sol.states, sol.controller_states)
    amp = synchronous_amplitude_traced(ts, currents, valid, loop.plant.synchronous_frequency, sol.metrics.t_final)
    amp = jnp.where(sol.metrics.status == OK, amp, jnp.nan)
    return eqx.tree_at(lambda s: s.outputs, sol, {"sync_current": amp}, is_leaf=lambda v: v is None)


def _batch_program(loop, flat, x0, t_end, settings, save_series, batch_size, sync_current=False):
    if isinstance(loop, _Constants):
        loop = loop.loop

    def one(values):
        if sync_current:
            return _run_with_sync_current(set_params(loop, values), x0, t_end, settings, save_series)
        return settings.run(set_params(loop, values), x0, t_end, save_series)

    return _over_devices(lambda pts: _map_points(one, pts, batch_size), flat)


_run_batch = eqx.filter_jit(_batch_program)
_run_batch_hoisted = eqx.filter_jit(_batch_program, compiler_options=_HOISTED_OPTIONS)


def _hoisted() -> bool:
    """XLA:CPU runs with :data:`HOISTING_OPTION` (the batch program then compiles with
    :data:`_HOISTED_OPTIONS`)."""
    hoisting = HOISTING_OPTION in os.environ.get("XLA_FLAGS", "")
    return hoisting and _known_jaxlib() and jax.default_backend() == "cpu"


def _batch_runner():
    """The compiled batch program: with :data:`_HOISTED_OPTIONS` where XLA:CPU runs with
    :data:`HOISTING_OPTION`."""
    return _run_batch_hoisted if _hoisted() else _run_batch


RESULT_MEMORY_SHARE = 0.9
"""Largest share of the machine's physical memory that a CPU sweep's results may take
(:func:`run_points` refuses a larger one: such a sweep cannot finish). A sweep's peak memory is
above its results (docs/benchmarks.md, "Memory")."""
_POINT_BYTES: dict = {}


def _point_bytes(loop, flat: dict, x0, t_end: float, settings, save_series: bool) -> int:
    """Bytes of one grid point's results (``jax.eval_shape`` of one run, no computation), cached
    by the loop's structure and leaf shapes, the settings, ``t_end``, ``save_series`` (not cached
    for settings that cannot be hashed)."""
    leaves, tree = jax.tree.flatten(loop)
    key = (tree, tuple(jnp.shape(a) for a in leaves), tuple(flat), jnp.shape(x0), float(t_end), settings,
           bool(save_series))
    try:
        if key in _POINT_BYTES:
            return _POINT_BYTES[key]
    except TypeError:  # an integrator of the user's that is not hashable: no cache
        key = None
    point = {k: jnp.asarray(v[0], float) for k, v in flat.items()}
    out = jax.eval_shape(lambda values: settings.run(set_params(loop, values), x0, t_end, save_series), point)
    nbytes = sum(int(np.prod(a.shape)) * a.dtype.itemsize for a in jax.tree.leaves(out))
    if key is not None:
        if len(_POINT_BYTES) >= 256:  # bounded: a program that builds many loop structures
            _POINT_BYTES.clear()
        _POINT_BYTES[key] = nbytes
    return nbytes


def _check_result_memory(loop, flat: dict, x0, t_end: float, settings, save_series: bool, points: int,
                         point_bytes: int | None = None) -> None:
    """ValueError, before anything runs, when ``points`` results would take more than
    :data:`RESULT_MEMORY_SHARE` of the physical memory (CPU backend; elsewhere no check).
    ``point_bytes``: one point's results where known (else :func:`_point_bytes`)."""
    if _physical_memory() is None:
        return
    if point_bytes is None:
        point_bytes = _point_bytes(loop, flat, x0, t_end, settings, save_series)
    check_result_memory(point_bytes * points, f"sweep: the results of {points} points",
                        "use fewer points, a shorter t_end, or ETDRK4 without save_series "
                        "(metrics accumulated, no saved series)")


def _physical_memory() -> int | None:
    """Bytes of physical memory of a CPU machine; None on other backends or where unknown."""
    if jax.default_backend() != "cpu":
        return None
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # no such sysconf names on this platform
        return None


def check_result_memory(need: int, what: str, advice: str) -> None:
    """ValueError (one line), before anything runs, when results of ``need`` bytes would take
    more than :data:`RESULT_MEMORY_SHARE` of the physical memory (CPU backend; elsewhere no
    check): ``"{what} would take ... GiB, ...; {advice}"``. Sweeps (:func:`run_points`) and
    sampled-data runs (:func:`rotorjax.sampled.run`) refuse through it."""
    memory = _physical_memory()
    if memory is not None and need > RESULT_MEMORY_SHARE * memory:
        raise ValueError(
            f"{what} would take {need / 2**30:.1f} GiB, more than {RESULT_MEMORY_SHARE:.0%} of this machine's "
            f"{memory / 2**30:.1f} GiB (a run's peak memory exceeds its results); {advice}")


def run_points(
    loop, flat: dict, x0, t_end: float, settings, save_series: bool = False, batch_size: int | None = None,
    sync_current: bool = False,
):
    """Run the flat grid ``{name: (P,) values}`` in one compiled, device-sharded program.

    Each device (of every process, after ``jax.distributed.initialize``; then every
    process must call this with the same arguments, and each gets all results)
    takes a slice of the grid and advances at most ``batch_size`` points at a time, in equal
    batches (``None``: :data:`rotorjax._devices.BATCH_SIZE_CPU` on CPUs, or
    :data:`rotorjax._devices.BATCH_SIZE_ROWS` where the loops run as rows; all of a device's points
    in one ``vmap`` on GPUs/TPUs); the results do not depend on it.
    ``ValueError`` (before anything runs) where the results would take more than
    :data:`RESULT_MEMORY_SHARE` of a CPU machine's physical memory.
    Returns the per-point :class:`rotorjax.Solution` with a leading axis P (``settings``: any
    :class:`rotorjax.AbstractIntegrator`): jax arrays, or numpy arrays where the results were
    gathered from several processes or the grid was padded to fill several devices.
    ``sync_current``: also each point's ``sync_current`` (A), computed in the program
    (``_run_with_sync_current``), in ``outputs["sync_current"]`` (P,).
    """
    n = len(next(iter(flat.values())))
    if batch_size is not None and int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1 or None, got {batch_size}")
    bs = _default_batch_size(getattr(settings, "rows", False)) if batch_size is None else int(batch_size)
    flat, bs = _equal_batches(flat, n, bs)
    x0 = jnp.asarray(x0, float)
    save = bool(save_series)
    arrays = _shard(flat, len(next(iter(flat.values()))))
    padded = len(next(iter(arrays.values())))
    args = (_as_constants(loop, settings), arrays, x0, float(t_end), settings, save, bs)
    if sync_current:
        args = args + (True,)
    program = _programs.stored(
        "sweep.batch", _batch_program, args, _HOISTED_OPTIONS if _hoisted() else None,
        check=lambda nbytes: _check_result_memory(loop, flat, x0, t_end, settings, save, n, nbytes // padded))
    if program is None:
        _check_result_memory(loop, flat, x0, t_end, settings, save, n)
        program = _batch_runner()
    res = _gather(program(*args))
    if jax.device_count() > 1 and len(next(iter(arrays.values()))) != n:
        # The padding cut off on the host. On the devices, cutting a sharded array is a program
        # with an all-gather into a copy on every device, and XLA:CPU aborts the process when a
        # device waits at that rendezvous longer than its collective timeout (a minute in jaxlib
        # 0.10.2), which cutting a diffrax sweep's gigabytes of saved series took.
        return jax.tree.map(lambda a: np.asarray(a)[:n], res)
    return jax.tree.map(lambda a: a[:n], res)


def _equal_batches(flat: dict, n: int, batch_size: int | None):
    """The grid padded (its last point repeated) so that every device gets the same number of
    batches of one size, at most ``batch_size``: ``(flat, size)``. ``jax.lax.map`` then has no
    remainder batch, which it would compile as a second copy of the whole run."""
    devices = jax.device_count()
    per = -(-n // devices)
    if batch_size is None or per <= batch_size:
        return flat, batch_size
    batches = -(-per // batch_size)
    size = -(-per // batches)
    total = devices * batches * size
    return {k: np.concatenate([np.asarray(v), np.repeat(np.asarray(v)[-1:], total - n)]) for k, v in flat.items()}, size


def _check_grid(loop, flat):
    # Validate the corners and per-axis extremes with the concrete constructors' checks.
    for idx in (0, -1):
        validated(set_params(loop, {k: v[idx] for k, v in flat.items()}))
    for k, v in flat.items():
        for value in (v.min(), v.max()):
            validated(set_params(loop, {k: value}))


def sweep(
    loop: ClosedLoop,
    grid: dict,
    x0=None,
    t_end: float = 5.0,
    settings=SolverSettings(),
    save_series: bool = False,
    batch_size: int | None = None,
    sync_current: bool = False,
):
    """Simulate ``loop`` at every point of the outer-product ``grid``.

    Parameters
    ----------
    loop : base loop; each grid point replaces the named parameters.
    grid : ``{name: 1-d values}`` over any parameter of :func:`rotorjax.parameter_names`
        (e.g. ``omega``, ``dG``, ``dH``, ``u``, ``ci``).
    x0, t_end : as :func:`simulate` (shared by all points).
    settings : :class:`SolverSettings` (adaptive diffrax; full series kept) or
        :class:`rotorjax.ETDRK4` (fixed-step exponential integrator, metrics
        accumulated during the run: memory O(points x states) unless
        ``save_series``).
    save_series : with ETDRK4, also return the sampled displacements.
    batch_size : at most this many grid points advanced together on each device (``None``: 256
        on CPUs, see :data:`rotorjax._devices.BATCH_SIZE_CPU`; 64 after :func:`use_cpu_cores`
        for integrators that run as rows (ETDRK4), :data:`rotorjax._devices.BATCH_SIZE_ROWS`; all
        of a device's points on GPUs),
        in batches of equal size; speed only, the results do not depend on it.
    sync_current : also compute each point's ``sync_current`` inside the batched program: the
        synchronous amplitude (A) of the total control current per bearing axis over the last
        whole revolutions (as :func:`rotorjax.metrics.sync_current` gives for one saved run;
        NaN where the run's status is not ``ok`` or the plant has no levitation loop). It is
        returned as ``outputs["sync_current"]`` (the grid's shape); the per-step currents are
        reduced in the program, not kept.

    Returns
    -------
    :class:`rotorjax.Solution` whose arrays have the grid's shape as leading axes (``len(grid[name])``
    per name, in the order given). The grid is sharded over all local devices.
    Every field comes along, the run status too: ``metrics.status`` / ``determined`` /
    ``short`` (:mod:`rotorjax.metrics`; count ``unstable`` only where ``determined``) and,
    for ETDRK4, ``dt_suggested`` / ``step_error`` (:mod:`rotorjax.etd`, "Step guard").

    On a CPU, call :func:`use_cpu_cores` before JAX starts (before the first computation), as
    ``rotorjax sweep`` does: every core a device, and the XLA:CPU options under which the
    fixed-step loops run several times faster (:data:`LOOP_FLAGS`; benchmarks/bench_sweep.py).
    """
    flat, shape = grid_points(grid)
    _check_grid(loop, flat)
    if x0 is None:
        x0 = default_initial_state(loop.plant)
    res = run_points(loop, flat, x0, t_end, settings, save_series, batch_size, sync_current)
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), res)
