"""Stored programs (rotorjax._programs): a sweep run from a program stored on disk gives the numbers
of the traced sweep, without tracing; the key changes with everything the trace depends on."""

import hashlib
import importlib
import os
import pickle

import equinox as eqx
import jax
import numpy as np
import pytest

import rotorjax
from rotorjax import _programs, scenarios

sweep_mod = importlib.import_module("rotorjax.sweep")


@pytest.fixture
def store(monkeypatch, tmp_path):
    """Programs stored in ``tmp_path/programs``; returns (folder, list of traces of the batch)."""
    folder = tmp_path / "programs"
    monkeypatch.setattr(_programs, "_folder", lambda: str(folder))
    monkeypatch.setattr(_programs, "_LOADED", {})
    traces = []
    original = sweep_mod._batch_program

    def counted(*args):
        traces.append(1)
        return original(*args)

    monkeypatch.setattr(sweep_mod, "_batch_program", counted)
    return folder, traces


def _sweep(loop):
    return rotorjax.sweep(loop, {"omega": [40.0, 60.0], "u": [0.0, 1e-3]}, t_end=0.2,
                          settings=rotorjax.ETDRK4(dt=5e-4))


class _Stored(Exception):
    pass


def _store_without_running(monkeypatch, call):
    """``call()`` up to the point where its program is traced and stored: stopped there, before it
    compiles (a compilation less per test)."""
    real = _programs.stored

    def store_only(*args, **kwargs):
        real(*args, **kwargs)
        raise _Stored

    monkeypatch.setattr(_programs, "stored", store_only)
    with pytest.raises(_Stored):
        call()
    monkeypatch.setattr(_programs, "stored", real)


def test_stored_sweep_equals_the_traced_sweep_without_tracing(store, monkeypatch):
    """Reference: the same sweep traced by ``eqx.filter_jit`` with no store. A first sweep traces
    and stores its program (stopped before it compiles, to keep the test short); the second reads
    it from disk without tracing, and its results are bitwise those of the reference. A damaged
    file is not read."""
    folder, traces = store
    loop = rotorjax.ClosedLoop(scenarios.get("fig6.3").build("thesis").plant)  # PD only: quick to compile
    _store_without_running(monkeypatch, lambda: _sweep(loop))
    files = os.listdir(folder)
    assert len(traces) == 1 and len(files) == 1 and files[0].endswith(".rjp")
    monkeypatch.setattr(_programs, "_LOADED", {})
    stored = _sweep(loop)
    assert len(traces) == 1  # from disk
    monkeypatch.setattr(_programs, "_folder", lambda: None)
    reference = _sweep(loop)
    assert jax.tree.structure(reference) == jax.tree.structure(stored)
    for a, b in zip(jax.tree.leaves(reference), jax.tree.leaves(stored)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.all(np.isfinite(np.asarray(stored.metrics.max_displacement)))
    path = folder / files[0]
    assert _programs._read(str(path)) is not None
    path.write_bytes(path.read_bytes()[:100])
    assert _programs._read(str(path)) is None


def test_result_memory_is_checked_before_a_stored_program_compiles(store, monkeypatch):
    folder, _ = store
    monkeypatch.setattr(sweep_mod, "RESULT_MEMORY_SHARE", 1e-15)
    with pytest.raises(ValueError, match=r"results of 4 points would take"):
        _sweep(scenarios.get("fig6.3").build("thesis"))
    assert not folder.exists()


def _key(loop, x0=np.zeros(4), t_end=0.2):
    arrays = {"omega": jax.numpy.asarray([40.0, 50.0])}
    return _programs.key("test", (sweep_mod._Constants(loop), arrays, jax.numpy.asarray(x0), t_end,
                                  rotorjax.ETDRK4(dt=5e-4), False, 64))


class _UsersPlant(eqx.Module):
    m: float = 1.0


def test_key_follows_what_the_trace_depends_on(monkeypatch):
    loop = scenarios.get("fig6.3").build("thesis")
    same = scenarios.get("fig6.3").build("thesis")
    base = _key(loop)
    assert base is not None and _key(same) == base
    assert _key(rotorjax.set_params(loop, {"u": 1e-3})) != base  # a static parameter's value
    assert _key(loop, x0=np.zeros(5)) != base  # an argument's shape
    assert _key(loop, t_end=0.4) != base
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_fast_math=false")
    assert _key(loop) != base
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", "").replace(" --xla_cpu_enable_fast_math=false", ""))
    assert _key(loop) == base
    monkeypatch.setattr(_programs, "_SOURCE", ["an edited rotorjax"])
    assert _key(loop) != base


def test_arguments_the_key_cannot_describe_are_not_stored():
    h = hashlib.sha256()
    for value in (lambda x: x, _UsersPlant(), object(), {1: 2.0}):
        with pytest.raises(_programs._Incomplete):
            _programs._describe(h, (1.0, value), False)
    scale = 2.0

    def closure(x):
        return scale * x

    with pytest.raises(_programs._Incomplete):
        _programs._describe(h, closure, False)
    assert _programs.key("test", (np.ones(2), _UsersPlant())) is None


def test_a_stored_file_with_a_foreign_class_is_not_loaded(tmp_path):
    path = tmp_path / "x.rjp"
    path.write_bytes(pickle.dumps({"format": _programs.FORMAT, "exported": b"", "skeleton": os.getcwd}))
    assert _programs._read(str(path)) is None


def test_a_program_with_array_arguments_is_read_back(store, monkeypatch, tmp_path):
    """Reference: the function called directly. Array arguments are traced (keyed by shape), the
    plant's floats static."""
    folder, _ = store
    plant = rotorjax.JeffcottPlant(omega=40.0)
    x = jax.numpy.asarray([1e-4, -2e-4, 3e-3, 1e-3])

    def fn(plant, x):
        return {"d": plant.displacements(x) * plant.m, "v": x[2:] ** 2}

    first = _programs.stored("test.displacements", fn, (plant, x))(plant, x)
    monkeypatch.setattr(_programs, "_LOADED", {})
    program = _programs.stored("test.displacements", fn, (plant, 2 * x))
    assert len(os.listdir(folder)) == 1  # the same key: x's shape, not its values
    second = program(plant, 2 * x)
    direct = fn(plant, 2 * x)
    np.testing.assert_array_equal(np.asarray(first["d"]), np.asarray(fn(plant, x)["d"]))
    for k in direct:
        np.testing.assert_array_equal(np.asarray(second[k]), np.asarray(direct[k]))
    assert _programs.key("test.displacements", (rotorjax.JeffcottPlant(omega=41.0), x)) != \
        _programs.key("test.displacements", (plant, x))


def test_stored_simulate_equals_jax_jit_of_simulate(store, monkeypatch):
    """Reference: ``jax.jit(simulate)`` (the loop's numbers traced, as the stored program traces
    them); a second call reads the stored program from disk."""
    from rotorjax.simulate import _SIMULATE, simulate_compiled

    folder, _ = store
    loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant(omega=40.0))
    x0 = np.array([5e-4, -1.2e-3, 0.0, 0.0])
    settings = rotorjax.ETDRK4(dt=5e-4, allow_short=True)
    _store_without_running(monkeypatch, lambda: simulate_compiled(loop, x0, 0.2, settings))
    monkeypatch.setattr(_programs, "_LOADED", {})
    stored = simulate_compiled(rotorjax.set_params(loop, {"omega": 45.0}), x0, 0.2, settings)
    assert len(os.listdir(folder)) == 1  # omega traced: one program for both speeds
    reference = _SIMULATE(rotorjax.set_params(loop, {"omega": 45.0}), jax.numpy.asarray(x0), 0.2, settings)
    for a, b in zip(jax.tree.leaves(reference), jax.tree.leaves(stored)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_diffrax_programs_hold_host_callbacks_unless_checks_give_nan(tmp_path):
    """Reference: jax.export, which refuses host callbacks. In this process (equinox's default
    ``EQX_ON_ERROR=raise``) the adaptive run's program holds diffrax's callbacks; in a process
    that the command line's :func:`rotorjax._config.checks_without_callbacks` set up, it exports."""
    import subprocess
    import sys

    from jax import export

    from rotorjax.simulate import _SIMULATE

    loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant(omega=40.0))
    x0 = jax.numpy.asarray([5e-4, -1.2e-3, 0.0, 0.0])
    settings = rotorjax.SolverSettings(allow_short=True)
    with pytest.raises(Exception, match="host_callbacks"):
        export.export(_SIMULATE)(loop, x0, 0.2, settings)
    code = ("from rotorjax import _config; _config.checks_without_callbacks()\n"
            "import jax, rotorjax; from jax import export; from rotorjax.simulate import _SIMULATE\n"
            "loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant(omega=40.0))\n"
            "x0 = jax.numpy.asarray([5e-4, -1.2e-3, 0.0, 0.0])\n"
            "done = export.export(_SIMULATE)(loop, x0, 0.2, rotorjax.SolverSettings(allow_short=True))\n"
            "import os; print(os.environ['EQX_ON_ERROR'], len(done.out_avals) > 0)")
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["nan", "True"]
