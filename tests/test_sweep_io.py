"""Sweeps on disk (rotorjax.sweep_io): chunk records and verification, the lock, umask, paths."""

import dataclasses
import json
import os
import shutil
import socket
import stat
import subprocess
import sys
import warnings

import numpy as np
import pytest

import rotorjax
from rotorjax import etd, scenarios, sweep_io
from rotorjax.sweep_io import ChunkWarning, run_sweep_to_disk

GRID = {"omega": np.linspace(30, 70, 5), "dG": [0.0, 5000.0]}  # 10 points, 4 chunks of 3


@pytest.fixture(scope="module")
def job():
    base = scenarios.get("fig6.3").build("thesis")
    x0 = np.asarray(rotorjax.default_initial_state(base.plant))
    kw = dict(x0=x0, t_end=1.0, settings=etd.ETDRK4(), meta={"model": "jeffcott"}, chunk=3)
    return base, kw


@pytest.fixture(scope="module")
def reference(job, tmp_path_factory):
    """An uninterrupted sweep: (its directory, its arrays)."""
    base, kw = job
    d = tmp_path_factory.mktemp("ref")
    return d, run_sweep_to_disk(base, GRID, str(d / "ref.npz"), **kw)


@pytest.fixture
def runs(monkeypatch):
    """Counts the chunks computed (calls of run_points inside sweep_io)."""
    calls = []
    real = sweep_io.run_points

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(sweep_io, "run_points", counting)
    return calls


def _copy_of_reference(reference, tmp_path, name="out"):
    """The reference's chunks and sidecar under a new output name (ready for resume)."""
    ref_dir, _ = reference
    out = str(tmp_path / f"{name}.npz")
    shutil.copytree(ref_dir / "ref.npz.parts", out + ".parts")
    shutil.copy(ref_dir / "ref.json", tmp_path / f"{name}.json")
    return out


def _json(path):
    with open(path) as fh:
        return json.load(fh)


def _assert_equal(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_every_metrics_field_is_stored(job, reference):
    _, full = reference
    names = [f.name for f in dataclasses.fields(rotorjax.Metrics)]
    assert sweep_io.METRIC_KEYS == tuple(names)
    assert set(names) | {"stopped", "steps", "dt_suggested", "step_error"} <= set(full)
    assert sweep_io.RESULT_KEYS == ("stopped", "steps", "dt_suggested", "step_error")

    @dataclasses.dataclass
    class NewMetrics:  # a Metrics with a field added later is saved whole
        final_amplitude: np.ndarray
        status: np.ndarray

    @dataclasses.dataclass
    class Result:  # a result without a step guard (the adaptive solver's): NaN there
        metrics: NewMetrics
        stopped: np.ndarray
        steps: np.ndarray

    arrays = sweep_io.chunk_arrays(Result(NewMetrics(np.ones(2), np.array([0, 3])), np.zeros(2, bool), np.ones(2)))
    assert sorted(arrays) == ["dt_suggested", "final_amplitude", "status", "step_error", "steps", "stopped"]
    assert arrays["dt_suggested"].shape == arrays["step_error"].shape == (2,)
    assert np.all(np.isnan(arrays["dt_suggested"])) and np.all(np.isnan(arrays["step_error"]))
    # the step guard's fields: an error estimate for every run, a suggestion only where it refused a step
    assert np.all(np.isfinite(full["step_error"])) and np.all(full["step_error"] < etd.STEP_ERROR_TOL)
    assert np.all(np.isnan(full["dt_suggested"][full["status"] != 3]))
    assert sweep_io._chunk_arrays is sweep_io.chunk_arrays


def test_chunks_record_grid_hash_index_range_and_checksum(reference):
    ref_dir, _ = reference
    side = _json(ref_dir / "ref.json")
    assert side["status"] == "complete" and len(side["grid_sha256"]) == 64 and len(side["loop_sha256"]) == 64
    with np.load(ref_dir / "ref.npz.parts" / "chunk_00003.npz") as z:
        assert str(z["__grid_sha256"]) == side["grid_sha256"]
        assert int(z["__chunk_index"]) == 3 and z["__chunk_range"].tolist() == [9, 10]
        arrays = {k: z[k] for k in z.files if not k.startswith("__")}
        assert str(z["__sha256"]) == sweep_io.arrays_sha256(arrays)
    assert not os.path.exists(ref_dir / "ref.npz.lock")


def test_concurrent_writer_refused(job, reference, tmp_path, runs):
    base, kw = job
    out = str(tmp_path / "s.npz")
    refused = []

    def second_writer(done, total, elapsed):
        if not refused:
            n = len(runs)
            with pytest.raises(ValueError, match="another sweep holds .*s.npz.lock") as err:
                run_sweep_to_disk(base, {"omega": [40.0, 50.0], "dG": [1.0]}, out, **kw)
            assert len(runs) == n  # refused before computing
            refused.append(str(err.value))

    first = run_sweep_to_disk(base, GRID, out, progress=second_writer, **kw)
    assert refused and f"pid {os.getpid()}" in refused[0] and "delete" in refused[0]
    _assert_equal(first, reference[1])  # the first sweep's results under its own grid
    assert _json(tmp_path / "s.json")["grid"]["dG"] == [0.0, 5000.0]
    assert not os.path.exists(out + ".lock")


def test_lock_held_by_live_process_or_other_host_refused_stale_taken_over(job, reference, tmp_path, runs):
    base, kw = job
    out = _copy_of_reference(reference, tmp_path)
    lock = out + ".lock"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        for holder in ({"pid": sleeper.pid, "host": socket.gethostname()},
                       {"pid": 1 << 30, "host": "elsewhere.example"}):
            with open(lock, "w") as fh:
                json.dump(holder, fh)
            with pytest.raises(ValueError, match="another sweep holds"):
                run_sweep_to_disk(base, GRID, out, resume=True, **kw)
            assert os.path.exists(lock) and not runs
    finally:
        sleeper.kill()
        sleeper.wait()
    with open(lock, "w") as fh:  # the sleeper is gone: a stale lock (as after kill -9)
        json.dump({"pid": sleeper.pid, "host": socket.gethostname()}, fh)
    with pytest.warns(ChunkWarning, match="stale sweep lock"):
        resumed = run_sweep_to_disk(base, GRID, out, resume=True, **kw)
    _assert_equal(resumed, reference[1])
    assert not runs and not os.path.exists(lock)


def test_lock_released_on_exception(job, tmp_path):
    base, kw = job
    out = str(tmp_path / "k.npz")

    class Interrupt(BaseException):
        pass

    def die(done, total, elapsed):
        raise Interrupt

    with pytest.raises(Interrupt):
        run_sweep_to_disk(base, GRID, out, progress=die, **kw)
    assert not os.path.exists(out + ".lock")
    assert os.listdir(out + ".parts") == ["chunk_00000.npz"]


def test_chunk_copied_over_another_detected(job, reference, tmp_path, runs):
    base, kw = job
    out = _copy_of_reference(reference, tmp_path)
    parts = out + ".parts"
    shutil.copy(os.path.join(parts, "chunk_00000.npz"), os.path.join(parts, "chunk_00001.npz"))
    with pytest.raises(ValueError, match=r"chunk .*chunk_00001\.npz cannot be used: holds chunk 0"):
        run_sweep_to_disk(base, GRID, out, resume=True, on_bad_chunk="raise", **kw)
    assert not runs
    with pytest.warns(ChunkWarning, match=r"chunk_00001\.npz \(holds chunk 0"):
        resumed = run_sweep_to_disk(base, GRID, out, resume=True, **kw)
    assert len(runs) == 1
    _assert_equal(resumed, reference[1])


def test_chunk_of_another_grid_or_bad_checksum_detected(job, reference, tmp_path, runs):
    base, kw = job
    out = _copy_of_reference(reference, tmp_path)
    parts = out + ".parts"
    other = str(tmp_path / "other.npz")
    run_sweep_to_disk(base, {"omega": np.linspace(31, 71, 5), "dG": [0.0, 5000.0]}, other, **kw)  # same layout
    shutil.copy(os.path.join(other + ".parts", "chunk_00002.npz"), os.path.join(parts, "chunk_00002.npz"))
    path = os.path.join(parts, "chunk_00003.npz")  # altered values, record kept
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data["max_displacement"] = data["max_displacement"] * 2  # defined at every point (final_amplitude is not)
    assert np.all(np.isfinite(data["max_displacement"]))
    np.savez(path, **data)
    runs.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resumed = run_sweep_to_disk(base, GRID, out, resume=True, **kw)
    (msg,) = [str(w.message) for w in caught if issubclass(w.category, ChunkWarning)]
    assert "chunk_00002.npz (from another sweep" in msg and "chunk_00003.npz (checksum mismatch)" in msg
    assert len(runs) == 2
    _assert_equal(resumed, reference[1])


def test_empty_or_truncated_chunk_detected_before_computing(job, reference, tmp_path, monkeypatch):
    base, kw = job
    out = _copy_of_reference(reference, tmp_path)
    parts = out + ".parts"
    open(os.path.join(parts, "chunk_00001.npz"), "wb").close()
    with open(os.path.join(parts, "chunk_00002.npz"), "r+b") as fh:
        fh.truncate(os.path.getsize(fh.name) // 2)
    os.remove(os.path.join(parts, "chunk_00003.npz"))  # a missing chunk: computed, no warning
    seen, caught = [], []  # seen: how many warnings were issued when each chunk was computed
    real = sweep_io.run_points
    monkeypatch.setattr(sweep_io, "run_points", lambda *a, **k: (seen.append(len(caught)), real(*a, **k))[1])
    with pytest.raises(ValueError, match=r"chunk_00001\.npz cannot be used: unreadable"):
        run_sweep_to_disk(base, GRID, out, resume=True, on_bad_chunk="raise", **kw)
    assert not seen
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resumed = run_sweep_to_disk(base, GRID, out, resume=True, **kw)
    (msg,) = [str(w.message) for w in caught if issubclass(w.category, ChunkWarning)]
    assert "chunk_00001.npz (unreadable" in msg and "chunk_00002.npz (unreadable" in msg and "00003" not in msg
    assert seen == [1, 1, 1]  # the warning came before the first of the three chunks computed
    _assert_equal(resumed, reference[1])


def test_files_respect_umask(job, reference, tmp_path):
    base, kw = job
    old = os.umask(0o022)
    try:
        out = str(tmp_path / "u.npz")
        run_sweep_to_disk(base, GRID, out, **kw)
        mode = lambda p: stat.S_IMODE(os.stat(p).st_mode)  # noqa: E731
        assert mode(out) == 0o644 and mode(tmp_path / "u.json") == 0o644
        assert mode(out + ".parts") == 0o755
        assert {mode(os.path.join(out + ".parts", n)) for n in os.listdir(out + ".parts")} == {0o644}
        os.umask(0o027)
        sweep_io.atomic_savez(str(tmp_path / "v.npz"), a=np.zeros(2))
        sweep_io.atomic_json(str(tmp_path / "v.json"), {"a": 1})
        assert mode(tmp_path / "v.npz") == 0o640 and mode(tmp_path / "v.json") == 0o640
        assert sorted(os.listdir(tmp_path)) == ["u.json", "u.npz", "u.npz.parts", "v.json", "v.npz"]
    finally:
        os.umask(old)


def test_bad_out_path_refused_before_computing(job, tmp_path, runs):
    base, kw = job
    (tmp_path / "afile").write_text("")
    (tmp_path / "adir.npz").mkdir()
    (tmp_path / "side.json").mkdir()
    (tmp_path / "p.npz.parts").write_text("")
    cases = [
        (tmp_path / "missing" / "s.npz", "output directory does not exist"),
        (tmp_path / "afile" / "s.npz", "output directory is not a directory"),
        (tmp_path / "adir.npz", "adir.npz is a directory"),
        (tmp_path / "side.npz", "sidecar .*side.json is a directory"),
        (tmp_path / "p.npz", "p.npz.parts exists and is not a directory"),
        (tmp_path / "s.txt", "must be a .npz file"),
    ]
    for out, msg in cases:
        with pytest.raises(ValueError, match=msg) as err:
            run_sweep_to_disk(base, GRID, str(out), **kw)
        assert "\n" not in str(err.value)
    assert not runs
    assert sorted(os.listdir(tmp_path)) == ["adir.npz", "afile", "p.npz.parts", "side.json"]  # nothing written
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(ValueError, match="not writable"):
                run_sweep_to_disk(base, GRID, str(ro / "s.npz"), **kw)
        finally:
            ro.chmod(0o755)
        assert not runs


def test_cli_bad_out_is_an_error_line(tmp_path, capsys, runs):
    from rotorjax.cli import main

    (tmp_path / "d.npz").mkdir()
    rc = main(["sweep", "jeffcott", "--scenario", "fig6.3", "--omega", "40:60:2", "--t-end", "1",
               "--out", str(tmp_path / "d.npz")])
    assert rc == 2 and not runs
    err = capsys.readouterr().err
    assert err.startswith("rotorjax: error: ") and "is a directory" in err
    assert not os.path.exists(tmp_path / "d.json")
