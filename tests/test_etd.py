"""ETDRK4 (fixed-step exponential integrator) and streaming metrics vs independent references."""

import json
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import rotorjax
from rotorjax import etd, get_model, scenarios
from rotorjax.cli import main
from rotorjax.metrics import compute_metrics
from rotorjax.sweep_io import run_sweep_to_disk

RUN = jax.jit(etd.run, static_argnums=(2, 3, 4))


def test_phi_functions_vs_scipy_expm_and_series():
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(5, 5)) * 3.0 - 4.0 * np.eye(5)
    E, p1, p2, p3 = (np.asarray(a) for a in etd.phi_functions(Z))
    Ez = scipy.linalg.expm(Z)
    Zi = np.linalg.inv(Z)
    I = np.eye(5)
    np.testing.assert_allclose(E, Ez, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(p1, Zi @ (Ez - I), rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(p2, Zi @ Zi @ (Ez - I - Z), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p3, Zi @ Zi @ Zi @ (Ez - I - Z - Z @ Z / 2), rtol=1e-8, atol=1e-12)
    # stiff entries like the shaft's amplifier poles (-1.8e4 1/s x 5e-4 s)
    E9 = np.asarray(etd.phi_functions(np.array([[-9.0]]))[0])
    np.testing.assert_allclose(E9, np.exp(-9.0), rtol=1e-12)


@pytest.mark.parametrize("name,preset", [("fig6.4", "thesis_code"), ("fig6.3", "thesis")])
def test_etd_matches_tight_diffrax(sim, name, preset):
    loop = scenarios.get(name).build(preset)
    x0 = rotorjax.default_initial_state(loop.plant)
    ref = sim(loop, x0, 5.0, rotorjax.SolverSettings(rtol=1e-10, atol=1e-14))
    r = RUN(loop, x0, 5.0, etd.ETDRK4(), True)
    scale = float(np.max(np.abs(ref.displacements)))
    assert np.max(np.abs(np.asarray(r.displacements) - np.asarray(ref.displacements))) < 2e-5 * scale
    for key in ("max_displacement", "final_amplitude", "sync_amplitude"):
        np.testing.assert_allclose(getattr(r.metrics, key), getattr(ref.metrics, key), rtol=1e-3)
    assert r.metrics.verdict == ref.metrics.verdict


def test_activation_at_step_boundary_keeps_fourth_order():
    """fig6.4 switches Hp on at t = 1 s; halving dt must cut the error ~16x (not 2x)."""
    loop = scenarios.get("fig6.4").build("thesis_code")
    x0 = rotorjax.default_initial_state(loop.plant)
    fine = np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=1.25e-4), True).displacements)[::8]
    e1 = np.max(np.abs(np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=1e-3), True).displacements) - fine))
    e2 = np.max(np.abs(np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=5e-4), True).displacements)[::2] - fine))
    assert e1 / e2 > 8.0


def test_streaming_metrics_equal_sample_metrics():
    loop = scenarios.get("fig6.4").build("thesis_code")
    x0 = rotorjax.default_initial_state(loop.plant)
    r = RUN(loop, x0, 3.0, etd.ETDRK4(), True)
    ts = np.arange(r.displacements.shape[0]) * 5e-4
    ref = compute_metrics(ts, r.displacements, np.ones(len(ts), bool), loop.plant.synchronous_frequency, loop.plant.clearance)
    for key in ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate", "settling_time"):
        np.testing.assert_allclose(getattr(r.metrics, key), getattr(ref, key), rtol=1e-9, atol=1e-15)
    assert bool(r.metrics.settled) == bool(ref.settled)


def test_stopped_run_is_frozen_without_nan():
    loop = scenarios.get("fig6.1").build("thesis")
    r = RUN(loop, rotorjax.default_initial_state(loop.plant), 5.0, etd.ETDRK4(), True)
    assert bool(r.stopped) and r.metrics.verdict == "unstable"
    d = np.asarray(r.displacements)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(np.asarray(r.final_state)))
    k = int(r.steps)
    assert 0 < k < 10_000 and np.all(d[k:] == d[k])
    assert np.max(np.abs(d[k])) >= loop.plant.clearance


def test_stiff_shaft_matches_diffrax(sim):
    """Flexible shaft (amplifier poles ~ -1.8e4 1/s): ETDRK4 at 0.5 ms vs adaptive Tsit5."""
    loop = scenarios.get("fig6.23").build("fe")
    x0 = get_model("flexshaft").default_x0(loop.plant)
    ref = sim(loop, x0, 1.0, rotorjax.SolverSettings())
    r = RUN(loop, x0, 1.0, etd.ETDRK4(), True)
    scale = float(np.max(np.abs(ref.displacements)))
    assert np.max(np.abs(np.asarray(r.displacements) - np.asarray(ref.displacements))) < 1e-6 * scale


def test_etd_sweep_point_equals_single_run():
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [40.0, 60.0], "dG": [0.0, 5000.0]}
    res = rotorjax.sweep(base, grid, t_end=1.0, settings=etd.ETDRK4())
    x0 = rotorjax.default_initial_state(base.plant)
    for i, w in enumerate(grid["omega"]):
        for j, g in enumerate(grid["dG"]):
            one = RUN(rotorjax.set_params(base, {"omega": w, "dG": g}), x0, 1.0, etd.ETDRK4(), False)
            np.testing.assert_allclose(res.final_state[i, j], one.final_state, rtol=1e-12, atol=1e-18)
            assert res.metrics.verdict[i, j] == one.metrics.verdict


def test_bad_settings():
    with pytest.raises(ValueError, match="dt must divide"):
        etd.ETDRK4(dt=3e-4)
    with pytest.raises(ValueError, match="whole multiple"):
        etd.run(scenarios.get("fig6.3").build("thesis"), np.zeros(4), 1.0001, etd.ETDRK4())


class _Kill(Exception):
    pass


def test_chunked_sweep_resume_equals_uninterrupted(tmp_path):
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": np.linspace(30, 70, 5), "dG": [0.0, 5000.0]}
    x0 = np.asarray(rotorjax.default_initial_state(base.plant))
    kw = dict(x0=x0, t_end=1.0, settings=etd.ETDRK4(), meta={"model": "jeffcott"}, chunk=3)
    full = run_sweep_to_disk(base, grid, str(tmp_path / "a.npz"), **kw)

    def die(done, total, elapsed):
        if done >= 6:
            raise _Kill()

    out = str(tmp_path / "b.npz")
    with pytest.raises(_Kill):
        run_sweep_to_disk(base, grid, out, progress=die, **kw)
    assert sorted(os.listdir(out + ".parts")) == ["chunk_00000.npz", "chunk_00001.npz"]
    assert json.load(open(tmp_path / "b.json"))["status"] == "running"
    assert not os.path.exists(out + ".lock")  # released on the exception
    calls = []
    resumed = run_sweep_to_disk(base, grid, out, resume=True, progress=lambda *a: calls.append(a), **kw)
    assert len(calls) == 2  # only the two missing chunks ran
    for k in full:
        np.testing.assert_array_equal(full[k], resumed[k])
    assert json.load(open(tmp_path / "b.json"))["status"] == "complete"
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep_to_disk(base, {**grid, "dG": [0.0, 1.0]}, out, resume=True, **kw)


def test_cli_sweep_json_and_errors(tmp_path, capsys):
    out = str(tmp_path / "s.npz")
    rc = main(["sweep", "jeffcott", "--scenario", "fig6.3", "--omega", "40:60:2", "--dG", "0:5000:2",
               "--t-end", "1", "--out", out, "--json"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["shape"] == [2, 2] and payload["grid"]["dG"] == [0.0, 5000.0]
    data = np.load(out)
    # defined where the run holds the final second; absent (NaN) where it reached the gap before 1 s
    full = data["t_final"] >= 1.0 - 1e-9
    assert data["final_amplitude"].shape == (2, 2) and full.any()
    assert np.all(np.isfinite(data["final_amplitude"][full])) and np.all(np.isnan(data["final_amplitude"][~full]))
    assert np.all(data["unstable"][~full])
    for argv, msg in (
        (["sweep", "jeffcott", "--omega", "10:5:3"], "reversed"),
        (["sweep", "jeffcott", "--omega", "0:1:0"], "empty"),
        (["sweep", "jeffcott", "--omega", "50", "--resume"], "--resume needs --out"),
        (["sweep", "jeffcott", "--omega", "50", "--dt", "3e-4"], "dt must divide"),
        (["sweep", "jeffcott", "--omega", "50", "--out", str(tmp_path / "x.npz"), "--resume"], "no sidecar"),
    ):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err


def test_sharded_sweep_over_two_cpu_devices():
    """The grid is sharded over 2 forced host devices; results equal the 1-device run."""
    code = (
        "import numpy as np, jax, rotorjax\n"
        "from rotorjax import scenarios, etd\n"
        "assert len(jax.local_devices()) == 2\n"
        "base = scenarios.get('fig6.3').build('thesis')\n"
        "r = rotorjax.sweep(base, {'omega': [35.0, 45.0, 55.0]}, t_end=0.5, settings=etd.ETDRK4())\n"
        "print(repr(np.asarray(r.final_state).tolist()))\n"
    )
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    outp = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert outp.returncode == 0, outp.stderr[-2000:]
    sharded = np.array(eval(outp.stdout.strip().splitlines()[-1]))
    base = scenarios.get("fig6.3").build("thesis")
    one = rotorjax.sweep(base, {"omega": [35.0, 45.0, 55.0]}, t_end=0.5, settings=etd.ETDRK4())
    np.testing.assert_allclose(sharded, np.asarray(one.final_state), rtol=1e-12, atol=1e-18)


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_distributed_sweep(tmp_path):
    """`rotorjax sweep --distributed` as 2 jax.distributed processes (1 CPU device each, gloo):
    the grid is sharded over both processes, process 0 writes the file, and the
    result equals the same sweep in one process."""
    port = _free_port()
    out = tmp_path / "dist.npz"
    argv = ["sweep", "jeffcott", "--scenario", "fig6.3", "--omega", "35:65:5", "--t-end", "0.2", "--chunk", "3"]
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": ""}
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "rotorjax", *argv, "--out", str(out), "--distributed",
             "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        for i in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (o, e) in zip(procs, outs):
        assert p.returncode == 0, e[-2000:]
    # process 0 reports, process 1 does not; gloo's "[Gloo] Rank i is connected" goes to stderr
    assert "5 runs" in outs[0][0] and "Gloo" not in outs[0][0] and outs[1][0].strip() == ""
    from rotorjax.cli import main

    single = tmp_path / "single.npz"
    assert main([*argv, "--out", str(single)]) == 0
    a, b = np.load(out), np.load(single)
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0, err_msg=k)


@pytest.mark.parametrize("model", ["jeffcott", "flexhub", "flexshaft"])
def test_plants_claiming_linearity_are_linear(model):
    """`is_linear` lets ETDRK4 skip the plant's linear part: free_dynamics must equal
    A x + B u at random states, inputs and times (numpy), for every preset."""
    spec = rotorjax.get_model(model)
    rng = np.random.default_rng(3)
    for preset in spec.presets:
        p = spec.make_plant(preset, {"omega": 73.0})
        assert p.is_linear
        A, B = (np.asarray(M) for M in p.linearise())
        for _ in range(3):
            x = rng.normal(size=p.n_states) * 1e-3
            u = rng.normal(size=p.n_inputs)
            t = rng.uniform(0, 5)
            np.testing.assert_allclose(np.asarray(p.free_dynamics(t, x, u)), A @ x + B @ u, rtol=1e-11,
                                       atol=1e-11 * np.abs(A @ x + B @ u).max())


def test_anisotropic_hub_is_not_claimed_linear():
    """The anisotropic hub's damping rotates with the shaft (A depends on t): no shortcut."""
    p = rotorjax.FlexHubPlant(omega=70.0, dcH=1.3, form="anisotropic")
    assert not p.is_linear
    x = np.array([1.0, -0.5, 0.3, 0.8, 2.0, -1.0, 0.5, 1.5]) * 1e-3
    A, B = (np.asarray(M) for M in p.linearise())
    assert not np.allclose(np.asarray(p.free_dynamics(0.3, x, np.zeros(2))), A @ x, rtol=1e-6)


@pytest.mark.parametrize("preset", ["thesis_code", "thesis_code_conditioned"])
def test_prepared_observer_gives_the_same_vector_field(preset):
    """ObservedADR.prepare caches T, B and the LU factors of [C; T]: the loop's vector field
    (and its gradient in an observer pole) equals the uncached one."""
    loop = scenarios.get("fig6.16").build(preset)
    prep = loop.prepared()
    assert prep.controller.cache is not None and loop.controller.cache is None
    x0 = np.array([1.5e-3, -1.0e-3, 0.2e-3, 0.1e-3, 0.01, -0.02, 0.0, 0.03])
    y = loop.initial_state(x0)
    y = (y[0], jax.tree.map(lambda a: a + 0.3 * jnp.ones_like(a), y[1]))
    f0 = loop.vector_field(0.37, y)
    f1 = prep.vector_field(0.37, y)
    for a, b in zip(jax.tree.leaves(f0), jax.tree.leaves(f1)):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-7, atol=1e-9 * (np.abs(np.asarray(a)).max() + 1e-30))

    def z_rate(pole, prepared):
        lp = eqx.tree_at(lambda l: l.controller.observer.poles, loop, jnp.asarray(loop.controller.observer.poles).at[0].set(pole))
        lp = lp.prepared() if prepared else lp
        return jnp.sum(lp.vector_field(0.37, y)[1].z)

    p0 = jnp.asarray(loop.controller.observer.poles)[0]
    np.testing.assert_allclose(jax.grad(z_rate)(p0, True), jax.grad(z_rate)(p0, False), rtol=1e-6)


@pytest.mark.parametrize("model", ["jeffcott", "flexhub", "flexshaft"])
def test_library_default_state_is_the_listings(model):
    """simulate/sweep without x0 start where the listings (and the CLI) start: jeff_fixed.m's
    (0.5, -1.2) mm, flexhub10.m's shaft at (1.5, -1.0) mm with the rim at rest at the origin,
    Model.m's q(1) = 5e-4, q(5) = -1e-4 (typed in here)."""
    p = rotorjax.get_model(model).make_plant()
    want = np.zeros(p.n_states)
    if model == "jeffcott":
        want[:2] = (0.5e-3, -1.2e-3)
    elif model == "flexhub":
        want[:2] = (1.5e-3, -1.0e-3)
    else:
        want[0], want[4] = 5e-4, -1e-4  # 4 modes: q(5) is the first y modal coordinate
    np.testing.assert_array_equal(np.asarray(rotorjax.default_initial_state(p)), want)
    np.testing.assert_array_equal(np.asarray(rotorjax.get_model(model).default_x0(p)), want)


def test_step_guard_estimate_is_third_order():
    """The guard's eps_n (ETDRK4 minus its second-order stage c, displacements) is O(h^3):
    halving dt divides the run's largest estimate by ~8."""
    loop = scenarios.get("fig6.4").build("thesis_code")
    x0 = rotorjax.default_initial_state(loop.plant)
    errs = [float(RUN(loop, x0, 1.0, etd.ETDRK4(dt=dt), False).step_error) for dt in (1e-3, 5e-4, 2.5e-4)]
    for coarse, fine in zip(errs, errs[1:]):
        assert 7.0 < coarse / fine < 9.0, errs


def test_spectral_radius_vs_numpy_eigenvalues():
    """etd.spectral_radius (repeated squaring) against numpy's eigenvalues of the same Jacobian, where a
    real eigenvalue and a complex pair have nearly equal moduli (fig6.10, printed observer, t = 0)."""
    from jax.flatten_util import ravel_pytree

    loop = scenarios.get("fig6.10").build("thesis").prepared()
    x, c = loop.initial_state(jnp.asarray(loop.plant.default_state(), float))
    N = etd._nonlinear_part(loop, etd._linear_part(loop))
    y, unravel = ravel_pytree((x, c))
    J = np.asarray(jax.jacfwd(lambda v: ravel_pytree(N(0.0, *unravel(v)))[0])(y))
    ev = np.abs(np.linalg.eigvals(J))
    assert np.sort(ev)[-3] > 0.99 * ev.max()  # the case a power iteration cannot resolve
    np.testing.assert_allclose(float(etd.spectral_radius(loop, 0.0, x, c)), ev.max(), rtol=2e-3)
