"""The batch evaluated as rows over the runs (rotorjax._rows) against jax.vmap of lax.scan.

The row evaluation is on in a process whose XLA:CPU runs with multi-output fusion
(rotorjax.sweep.use_cpu_cores); here it is switched on directly (``_rows.enabled``), which
changes the program, not its meaning: the reference is XLA's own batching of the same scan.
"""

import os
import subprocess
import sys
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from rotorjax import _rows, etd, get_model, scenarios


@pytest.fixture
def rows_on(monkeypatch):
    """The row evaluation on; jit's caches cleared before and after (a program traced with the rows
    must not be reused by a later test of the same worker, and vice versa)."""
    jax.clear_caches()
    monkeypatch.setattr(_rows, "enabled", lambda: True)
    yield
    monkeypatch.undo()
    jax.clear_caches()


def _body(M, w, no_rule=False):
    """A step that exercises the interpreter's rules: products with a per-run matrix and a shared
    vector, reductions, a select, bool and int carries, transposes, slices, concatenations and a
    scanned input; ``no_rule``: also a primitive without a row rule (cumsum)."""

    def body(carry, x):
        v, k, flag, acc = carry
        u = M @ v + w * x[0]
        s = jnp.sum(M * v[None, :], axis=1) - jnp.max(jnp.abs(u))
        z = jnp.concatenate([u[:2], s[2:]]) + (jnp.cumsum(v) if no_rule else v)
        z = jnp.where(jnp.all(jnp.isfinite(z)) & (k % 2 == 0), z, 0.5 * z)
        t = (jnp.outer(z, u) @ M.T)[:, ::-1].T
        v1 = 0.1 * jnp.tanh(t[0] + z)
        return (v1, k + 1, flag | (s[0] > 0), acc + jnp.max(v1)), (v1[1:3], flag)

    return body


def _run(M, v0, w, xs, scan, no_rule=False):
    init = (v0, jnp.asarray(0), jnp.asarray(False), jnp.asarray(0.0))
    return scan(_body(M, w, no_rule), init, xs, length=xs.shape[0])


@pytest.mark.parametrize("no_rule", [False, True])
def test_rows_equal_vmap_of_scan(no_rule, rows_on):
    """Reference: jax.vmap of jax.lax.scan of the same body (XLA's batching). With a primitive that
    has no row rule the batch is left to vmap (its batched products remain in the program)."""
    rng = np.random.default_rng(0)
    n, runs, steps = 4, 5, 7
    M = jnp.asarray(rng.normal(size=(runs, n, n)))
    v0 = jnp.asarray(rng.normal(size=(runs, n)))
    w = jnp.asarray(rng.normal(size=n))  # shared by all runs
    xs = jnp.asarray(rng.normal(size=(runs, steps, 2)))
    rows = jax.vmap(lambda M, v, x: _run(M, v, w, x, _rows.scan, no_rule))
    assert ("dot_general" in str(jax.make_jaxpr(rows)(M, v0, xs))) == no_rule
    got = jax.jit(rows)(M, v0, xs)
    ref = jax.jit(jax.vmap(lambda M, v, x: _run(M, v, w, x, jax.lax.scan, no_rule)))(M, v0, xs)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(ref)):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("lower,transpose,unit", [(True, False, True), (False, False, False), (True, True, False)])
def test_rows_triangular_solve_equals_vmap(lower, transpose, unit, rows_on):
    """Reference: jax.vmap of the scan with XLA's own triangular solves, per-run matrices (the
    hub observer's LU solve, rotorjax.controllers.observer); and numpy's solve of one step."""
    rng = np.random.default_rng(2)
    runs, n = 3, 5
    A = jnp.asarray(rng.normal(size=(runs, n, n)) + 4 * np.eye(n))
    b0 = jnp.asarray(rng.normal(size=(runs, n)))

    def run(A, b, scan):
        def body(b, _):
            x = jax.scipy.linalg.solve_triangular(A, b, lower=lower, trans=1 if transpose else 0, unit_diagonal=unit)
            return 0.5 * x + 0.1 * b, x
        return scan(body, b, None, length=3)

    got = jax.jit(jax.vmap(lambda A, b: run(A, b, _rows.scan)))(A, b0)
    ref = jax.jit(jax.vmap(lambda A, b: run(A, b, jax.lax.scan)))(A, b0)
    assert "triangular_solve" not in str(jax.make_jaxpr(jax.vmap(lambda A, b: run(A, b, _rows.scan)))(A, b0))
    for a, r in zip(jax.tree.leaves(got), jax.tree.leaves(ref)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(r), rtol=1e-13, atol=1e-15)
    tri = np.tril(np.asarray(A[0])) if lower else np.triu(np.asarray(A[0]))
    if unit:
        np.fill_diagonal(tri, 1.0)
    np.testing.assert_allclose(np.asarray(got[1][0, 0]), np.linalg.solve(tri.T if transpose else tri, np.asarray(b0[0])),
                               rtol=1e-12)


def test_rows_shared_scanned_input_and_derivative(rows_on):
    """A scanned input shared by all runs, and a derivative (taken through the plain scan) against
    central differences."""
    rng = np.random.default_rng(1)
    M = jnp.asarray(rng.normal(size=(3, 4, 4))) * 0.5
    v0 = jnp.asarray(rng.normal(size=(3, 4)))
    xs = jnp.asarray(rng.normal(size=(6, 2)))
    w = jnp.ones(4)

    def loss(scale):
        out = jax.vmap(lambda M, v: _run(M * scale, v, w, xs, _rows.scan))(M, v0)
        return jnp.sum(out[0][0] ** 2)

    ref = jax.vmap(lambda M, v: _run(M, v, w, xs, jax.lax.scan))(M, v0)
    got = jax.vmap(lambda M, v: _run(M, v, w, xs, _rows.scan))(M, v0)
    np.testing.assert_allclose(np.asarray(got[0][0]), np.asarray(ref[0][0]), rtol=1e-13, atol=1e-15)
    g = float(jax.grad(loss)(1.0))
    e = 1e-6
    fd = (float(loss(1.0 + e)) - float(loss(1.0 - e))) / (2 * e)
    assert g == pytest.approx(fd, rel=1e-6)


def _law_off_run(v0, C, weight, scan):
    """A loop with an output matrix ``C`` and an adaptive gain ``g`` whose law has the weight
    ``weight`` (0: switched off, so ``g`` keeps its zero start)."""
    def body(carry, _):
        v, g = carry
        y = C @ v
        v1 = 0.9 * v + 0.1 * jnp.tanh(jnp.concatenate([g @ y, y]))
        return (v1, g - weight * jnp.outer(y, y)), y
    with jax.ensure_compile_time_eval():  # the gain's start and the loop's numbers known when traced
        return scan(body, (v0, jnp.zeros((2, 2))), None, length=5)


def test_known_numbers_fold_and_a_switched_off_law_stays_fixed(rows_on):
    """Reference: jax.vmap of jax.lax.scan of the same loop. With the output matrix's zeros and
    ones and a zero weight known when traced, the rows fold them: the gain keeps its zero start
    (not carried), and the row program has fewer products than with the numbers traced."""
    rng = np.random.default_rng(3)
    v0 = jnp.asarray(rng.normal(size=(6, 4)))
    C = np.array([[1.0, 0.0, 2.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    known = jax.vmap(lambda v: _law_off_run(v, C, 0.0, _rows.scan))
    got = jax.jit(known)(v0)
    ref = jax.jit(jax.vmap(lambda v: _law_off_run(v, C, 0.0, jax.lax.scan)))(v0)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(ref)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-15)
    assert not np.any(np.asarray(got[0][1]))
    traced = jax.vmap(lambda v, C, w: _law_off_run(v, C, w, _rows.scan), in_axes=(0, None, None))
    text_known = str(jax.make_jaxpr(known)(v0))
    text_traced = str(jax.make_jaxpr(traced)(v0, jnp.asarray(C), jnp.asarray(0.0)))
    assert text_known.count("mul ") < text_traced.count("mul ")
    # with the law on, the gain is carried and the rows still equal the reference
    on = jax.jit(jax.vmap(lambda v: _law_off_run(v, C, 0.3, _rows.scan)))(v0)
    on_ref = jax.jit(jax.vmap(lambda v: _law_off_run(v, C, 0.3, jax.lax.scan)))(v0)
    for a, b in zip(jax.tree.leaves(on), jax.tree.leaves(on_ref)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-15)
    assert np.any(np.asarray(on[0][1]))
    # the fixed carries as found from the loop's jaxpr: the gain with the law off, not with it on
    for weight, fixed in ((0.0, {1}), (0.3, set())):
        body_jaxpr = jax.make_jaxpr(lambda v, g: (0.9 * v + 0.1 * jnp.tanh(jnp.concatenate([g @ (C @ v), C @ v])),
                                                  g - weight * jnp.outer(C @ v, C @ v)))(np.zeros(4), np.zeros((2, 2)))
        assert _rows._fixed_carries(body_jaxpr.jaxpr, [np.asarray(c) for c in body_jaxpr.consts],
                                    [None, np.zeros((2, 2))], 0) == fixed


def test_known_values_by_numpy_equal_jax(rows_on):
    """Reference: JAX's own evaluation. ``_rows.known`` computes what depends on known numbers
    alone with numpy (iota, stack, split, pad, broadcasts, products, reductions, selects,
    reverse-mode derivatives); a value that depends on a traced one stays traced."""
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(3, 4)), rng.normal(size=(4,))

    def fn(a, b):
        e = jnp.eye(4) + jnp.stack([b, -b, b ** 2, jnp.abs(b)])
        x, y = jnp.split(e, [1], axis=0)
        z = jnp.pad(a, ((1, 0), (0, 2)), constant_values=0.5)
        j = jax.jacrev(lambda u: jnp.tanh(a @ u) * 2.0 + jnp.sum(u))(b)
        return (e @ b, jnp.sum(x) - jnp.max(y, axis=0), z, jnp.where(b > 0, b, 0.0).astype(jnp.float32),
                j, jnp.concatenate([b, b[::-1]]).reshape(2, 4).T)

    got = _rows.known(fn, a, b)
    ref = fn(jnp.asarray(a), jnp.asarray(b))
    for g, r in zip(got, ref):
        assert isinstance(g, np.ndarray)
        np.testing.assert_allclose(g, np.asarray(r), rtol=1e-12, atol=1e-15)
        assert g.dtype == np.asarray(r).dtype
    traced = jax.jit(lambda b: _rows.known(fn, a, b)[0])(b)  # depends on a traced argument
    np.testing.assert_allclose(np.asarray(traced), np.asarray(ref[0]), rtol=1e-13)


@pytest.mark.parametrize("name,preset,grid", [
    ("fig6.3", "thesis", {"omega": [35.0, 60.0], "dG": [0.0, 5000.0]}),
    ("fig6.4", "thesis", {"omega": [40.0, 55.0], "u": [0.02, 0.05]}),
    ("fig6.14", "thesis_code", {"omega": [60.0, 80.0]}),
])
def test_sweep_as_rows_equals_vmap_sweep(name, preset, grid, rows_on, monkeypatch):
    """Reference: the same ETDRK4 sweep under jax.vmap (the row evaluation switched off); the
    Jeffcott loop with and without imbalance and Hp, and the hub's observer-based ADR."""
    loop = scenarios.get(name).build(preset)
    x0 = rotorjax.default_initial_state(loop.plant)
    settings = etd.ETDRK4()
    got = rotorjax.sweep(loop, grid, x0=x0, t_end=1.0, settings=settings, save_series=True)
    monkeypatch.setattr(_rows, "enabled", lambda: False)
    ref = rotorjax.sweep(loop, grid, x0=x0, t_end=1.0, settings=settings, save_series=True)
    np.testing.assert_array_equal(np.asarray(got.metrics.status), np.asarray(ref.metrics.status))
    for field in ("final_state", "displacements", "t_stop"):
        np.testing.assert_allclose(np.asarray(getattr(got, field)), np.asarray(getattr(ref, field)),
                                   rtol=1e-10, atol=1e-16, err_msg=field)
    # the step guard's estimate is a difference of two nearly equal values (~1e-9 of the clearance)
    np.testing.assert_allclose(np.asarray(got.step_error), np.asarray(ref.step_error), rtol=1e-6, atol=1e-15)
    for field in ("growth_rate", "final_amplitude", "max_displacement"):
        np.testing.assert_allclose(np.asarray(getattr(got.metrics, field)), np.asarray(getattr(ref.metrics, field)),
                                   rtol=1e-9, atol=1e-16, err_msg=field)


def test_adaptive_sweep_with_rows_on_equals_it_off(rows_on, monkeypatch):
    """The adaptive (diffrax) sweep is not traced with the loop's numbers known (its integrator
    does not run as rows: ``AbstractIntegrator.rows``); with the rows on it equals the sweep with them off."""
    loop = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [40.0, 60.0]}
    settings = rotorjax.SolverSettings(allow_short=True)
    got = rotorjax.sweep(loop, grid, t_end=0.2, settings=settings)
    monkeypatch.setattr(_rows, "enabled", lambda: False)
    ref = rotorjax.sweep(loop, grid, t_end=0.2, settings=settings)
    np.testing.assert_array_equal(np.asarray(got.final_state), np.asarray(ref.final_state))


def _broken_rows(monkeypatch):
    """The row evaluation's interpreter raising (as it would on jaxprs of another JAX); the
    process not yet warned."""
    def broken(self, jaxpr, consts, args):
        raise TypeError("an equation the interpreter cannot read")

    monkeypatch.setattr(_rows._Interpreter, "run", broken)
    monkeypatch.setattr(_rows, "_fallback_warned", False)


def _fallback_warnings(caught):
    return [w for w in caught if issubclass(w.category, RuntimeWarning) and "row evaluation" in str(w.message)]


def test_failing_row_evaluation_falls_back_to_the_vmap_loop_with_one_warning(rows_on, monkeypatch):
    """Reference: jax.vmap of jax.lax.scan of the same body. Any failure of the row evaluation
    leaves the batch to vmap (the same numbers, bit for bit), with one RuntimeWarning for the
    process however many batches fail."""
    _broken_rows(monkeypatch)
    rng = np.random.default_rng(0)
    w = jnp.ones(4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for runs in (3, 5):
            M, v0, xs = (jnp.asarray(rng.normal(size=s)) for s in ((runs, 4, 4), (runs, 4), (runs, 6, 2)))
            got = jax.vmap(lambda M, v, x: _run(M, v, w, x, _rows.scan))(M, v0, xs)
            ref = jax.vmap(lambda M, v, x: _run(M, v, w, x, jax.lax.scan))(M, v0, xs)
            for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(ref)):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    fallback = _fallback_warnings(caught)
    assert len(fallback) == 1 and "TypeError" in str(fallback[0].message)


def test_sweep_with_failing_rows_equals_the_vmap_sweep(rows_on, monkeypatch):
    """Reference: the same ETDRK4 sweep with the rows off (the vmap loop); the sweep whose row
    evaluation fails warns once and gives the same numbers."""
    _broken_rows(monkeypatch)
    loop = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [35.0, 60.0]}
    settings = etd.ETDRK4(allow_short=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = rotorjax.sweep(loop, grid, t_end=0.1, settings=settings)
    assert len(_fallback_warnings(caught)) == 1
    monkeypatch.setattr(_rows, "enabled", lambda: False)
    ref = rotorjax.sweep(loop, grid, t_end=0.1, settings=settings)
    np.testing.assert_array_equal(np.asarray(got.final_state), np.asarray(ref.final_state))
    np.testing.assert_array_equal(np.asarray(got.metrics.status), np.asarray(ref.metrics.status))


def test_large_step_keeps_the_vmap_loop(rows_on):
    """The 20-state shaft's step exceeds MAX_ELEMENT_OPS: the scan is left to jax.vmap (the
    program has no row evaluation; its lowering equals the one with the evaluation off)."""
    loop = scenarios.get("fig6.24").build("fe")
    x0 = get_model("flexshaft").default_x0(loop.plant)
    f = jax.jit(jax.vmap(lambda w: etd.run(rotorjax.set_params(loop, {"omega": w}), x0, 0.05, etd.ETDRK4(
        allow_short=True)).final_state))
    text = f.lower(jnp.asarray([120.0, 130.0])).as_text()
    assert "custom_vmap" not in text and text.count("while") >= 2


def test_use_cpu_cores_sets_the_fusion_option_with_its_pass_off():
    """The XLA flags `use_cpu_cores` adds: the loop options with XLA:CPU's multi-output fusion
    pass disabled; with a pass list of the user's, no fusion option (it needs the pass off)."""
    code = ("import os\nfrom rotorjax.sweep import use_cpu_cores\nuse_cpu_cores()\n"
            "print(os.environ.get('XLA_FLAGS', ''))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "ROTORJAX_CPU_DEVICES")}
    plain = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert plain.returncode == 0, plain.stderr[-1000:]
    flags = plain.stdout.strip().splitlines()[-1]
    assert _rows.MULTI_OUTPUT_OPTION in flags and "--xla_disable_hlo_passes=cpu_multi_output_fusion" in flags
    env["XLA_FLAGS"] = "--xla_disable_hlo_passes=foo"
    user = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    flags = user.stdout.strip().splitlines()[-1]
    assert _rows.MULTI_OUTPUT_OPTION not in flags and "xla_cpu_small_while_loop_byte_threshold" in flags


def _stopping_body(counter=None):
    """A run that doubles ``v`` until ``|v|`` passes 1, then holds: a fixed point from then on
    (the contract of ``idle``); ``counter``: a host callback counting the body's evaluations."""

    def body(carry, x):
        v, k, done = carry
        if counter is not None:
            jax.debug.callback(counter, ordered=False)
        grow = ~done
        v1 = jnp.where(grow, 2.0 * v + 1e-9 * x, v)
        done1 = done | (jnp.abs(v1) > 1.0)
        return (v1, jnp.where(grow, k + 1, k), done1), (jnp.where(grow, v1, v), done1)

    return body


def _bins(scan, v0, xs, bins, counter=None, idle=True):
    """``bins`` scans of the stopping body in a row, as a metrics-bin loop does."""
    carry = (v0, jnp.zeros((), jnp.int32), jnp.asarray(False))
    out = []
    for _ in range(bins):
        carry, ys = scan(_stopping_body(counter), carry, xs, xs.shape[0], (lambda c: c[2]) if idle else None)
        out.append(ys)
    return carry, out


@pytest.mark.parametrize("rows", [True, False])
def test_idle_batches_skip_their_scan_and_keep_the_numbers(rows, monkeypatch):
    """Reference: jax.vmap of jax.lax.scan of the same bins. Under vmap a batch whose runs have all
    stopped evaluates its body once per scan (counted); a batch with a live run, and a batch
    evaluated as rows, runs every step."""
    jax.clear_caches()
    monkeypatch.setattr(_rows, "enabled", lambda: rows)
    calls = []
    counter = (lambda: calls.append(1))
    steps, bins = 6, 3
    xs = jnp.linspace(0.0, 1.0, steps)
    lax_scan = (lambda body, init, xs, length, idle: jax.lax.scan(body, init, xs, length=length))
    ref_all = jax.jit(jax.vmap(lambda v: _bins(lax_scan, v, xs, bins)))
    counted = jax.jit(jax.vmap(lambda v: _bins(_rows.scan, v, xs, bins, counter)))
    got_all = jax.jit(jax.vmap(lambda v: _bins(_rows.scan, v, xs, bins)))
    for v0 in ([0.3, 0.6, 0.9], [0.3, 0.6, 1e-9]):  # all stop in the first bin; one never stops
        v0 = jnp.asarray(v0)
        ref, got = ref_all(v0), got_all(v0)
        for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        calls.clear()
        jax.block_until_ready(counted(v0))
        jax.effects_barrier()
        # (a debug callback under vmap is called once per evaluation of the batch)
        if float(v0[-1]) > 1e-3 and not rows:  # all stopped in the first bin: 1 evaluation per later bin
            assert len(calls) == steps + (bins - 1)
        else:
            assert len(calls) == steps * bins


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["etd", "sampled"])
def test_batch_stopped_at_the_gap_equals_the_plain_loop(integrator, monkeypatch):
    """An ETDRK4 (or sampled-data) batch of unstable Jeffcott runs (no ADR, above the onset: every
    run reaches the clearance in about a second) with the skip of stopped batches against the same
    batch with ``idle`` dropped (jax.lax.scan for every bin); series, metrics, stop times bitwise
    equal."""
    loop = scenarios.get("fig6.3").build("thesis")
    spec = get_model("jeffcott")
    loop = eqx.tree_at(lambda lp: lp.controller, loop, spec.make_adr("thesis", loop.plant, dG=0.0, dH=0.0))
    omegas = jnp.linspace(64.0, 70.0, 4)

    def batch():
        def one(w):
            lp = eqx.tree_at(lambda q: q.plant.omega, loop, w)
            settings = etd.ETDRK4() if integrator == "etd" else rotorjax.Sampled()
            return settings.run(lp, rotorjax.default_initial_state(loop.plant), 2.0, save_series=True)

        return jax.jit(jax.vmap(one))(omegas)

    with_skip = batch()
    original = _rows.scan
    monkeypatch.setattr(_rows, "scan", lambda body, init, xs, length, idle=None, rows=True:
                        original(body, init, xs, length, rows=rows))
    without = batch()
    assert bool(np.all(np.asarray(with_skip.stopped)))
    assert float(np.max(np.asarray(with_skip.t_stop))) < 1.5
    for a, b in zip(jax.tree.leaves(with_skip), jax.tree.leaves(without)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
