"""ETDRK4 (fixed-step exponential integrator) and streaming metrics.

References (named per test): scipy expm and the phi-function series; scipy solve_ivp (DOP853,
rtol 1e-11) of the Jeffcott loop with ADR written out in numpy (Eq. 5.3-5.19); the closed-form
response of linear loops (scipy expm plus the harmonic particular solution); the metric
definitions of rotorjax.metrics written out in numpy; convergence orders. Chunking, sharding,
processes and batching are invariants: the numbers may not depend on them.
"""

import json
import math
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import rotorjax
from _numpy_reference import numpy_metrics
from rotorjax import etd, get_model, scenarios
from rotorjax.cli import main
from rotorjax.sweep_io import run_sweep_to_disk

RUN = jax.jit(etd.run, static_argnums=(2, 3, 4))
C_JEFF = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])
KX_LISTING = 4e-7 * math.pi * 3.22e-4 * 330**2 / 2e-3**3  # jeff1.m: mu0 Ag N^2 ib^2/d^3 (Ki = Kx d / ib)


def eq_5_10(m, ci, Kx, Ki, Kp, Kd, w):
    """Eq. 5.10 typed in from the thesis."""
    k, c, g = (Kx + Ki * Kp) / m, (Ki * Kd - ci) / m, w * ci / m
    return np.array([[0, 0, 1, 0], [0, 0, 0, 1], [k, -g, c, 0], [g, k, 0, c]])


def jeffcott_adr_rhs(p, dG, dH, t_on_H):
    """Eq. 5.3-5.19 in numpy (independent of rotorjax's modules): imbalance w^2 u / m (cos, sin)(ws t)
    and phi_d = (sin, cos, 1)(ws t) at ws = freq_factor Omega, Gp' = -eyG eyG^T dG,
    Hp' = -eyH phi^T dH for t >= t_on_H, eyG = eyH = q + q'."""
    A = eq_5_10(*(float(getattr(p, n)) for n in ("m", "ci", "Kx", "Ki", "Kp", "Kd", "omega")))
    w, ws, u = float(p.omega), float(p.freq_factor * p.omega), float(p.u) / float(p.m)  # eccentricity, m

    def rhs(t, s):
        q, Gp, Hp = s[:4], s[4:8].reshape(2, 2), s[8:].reshape(2, 3)
        phi = np.array([math.sin(ws * t), math.cos(ws * t), 1.0])
        ey = C_JEFF @ q
        dq = A @ q
        dq[2:] += Gp @ ey + Hp @ phi + w**2 * u * np.array([math.cos(ws * t), math.sin(ws * t)])
        return np.concatenate([dq, (-np.outer(ey, ey) * dG).ravel(), (-np.outer(ey, phi) * dH * (t >= t_on_H)).ravel()])

    return rhs


def test_phi_functions_vs_scipy_expm_and_series():
    """Reference: scipy expm and the closed forms phi_k(Z) = Z^-k (e^Z - sum_{j<k} Z^j/j!)."""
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
def test_etd_matches_scipy(name, preset):
    """Reference: scipy solve_ivp (DOP853, rtol 1e-11) of jeffcott_adr_rhs with the scenario's
    settings, sampled at 2 kHz, and numpy_metrics of that trajectory."""
    s = scenarios.get(name)
    loop = s.build(preset)
    x0 = np.asarray(rotorjax.default_initial_state(loop.plant))
    r = RUN(loop, x0, 5.0, etd.ETDRK4(), True)
    ts = np.arange(r.displacements.shape[0]) * 5e-4
    ref = solve_ivp(jeffcott_adr_rhs(loop.plant, s.dG, s.dH, s.t_on_H), (0, 5.0), np.concatenate([x0, np.zeros(10)]),
                    method="DOP853", rtol=1e-11, atol=1e-14, t_eval=ts, max_step=2e-3)
    assert ref.success
    d_ref = ref.y[:2].T
    scale = float(np.max(np.abs(d_ref)))
    assert np.max(np.abs(np.asarray(r.displacements) - d_ref)) < 2e-5 * scale
    m_ref = numpy_metrics(ts, d_ref, float(loop.plant.synchronous_frequency))
    for key in ("max_displacement", "final_amplitude", "sync_amplitude"):
        np.testing.assert_allclose(float(getattr(r.metrics, key)), m_ref[key], rtol=1e-3, err_msg=key)
    assert r.metrics.verdict == "stable" and m_ref["max_displacement"] < 2e-3 and m_ref["growth_rate"] < 0.1


def test_activation_at_step_boundary_keeps_fourth_order():
    """Reference: the convergence order (a run at dt/8 as the limit): fig6.4 switches Hp on at t = 1 s;
    halving dt must cut the error ~16x (not 2x)."""
    loop = scenarios.get("fig6.4").build("thesis_code")
    x0 = rotorjax.default_initial_state(loop.plant)
    fine = np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=1.25e-4), True).displacements)[::8]
    e1 = np.max(np.abs(np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=1e-3), True).displacements) - fine))
    e2 = np.max(np.abs(np.asarray(RUN(loop, x0, 1.5, etd.ETDRK4(dt=5e-4), True).displacements)[::2] - fine))
    assert e1 / e2 > 8.0


def test_streaming_metrics_equal_sample_metrics():
    """Reference: numpy_metrics (the definitions in numpy) of the run's own saved 2 kHz samples."""
    loop = scenarios.get("fig6.4").build("thesis_code")
    x0 = rotorjax.default_initial_state(loop.plant)
    r = RUN(loop, x0, 3.0, etd.ETDRK4(), True)
    d = np.asarray(r.displacements)
    ref = numpy_metrics(np.arange(d.shape[0]) * 5e-4, d, float(loop.plant.synchronous_frequency))
    for key in ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate"):
        np.testing.assert_allclose(float(getattr(r.metrics, key)), ref[key], rtol=1e-9, atol=1e-15, err_msg=key)
    # the synchronous orbit stays above 5 % of r(0): never settled, so no settling time
    assert not ref["settled"] and not bool(r.metrics.settled) and np.isnan(float(r.metrics.settling_time))


def test_stopped_run_is_frozen_without_nan():
    """Behaviour (no numerical reference; the gap time itself: test_verdict_status): a run stopped
    at the gap keeps its state from the crossing on, finite."""
    loop = scenarios.get("fig6.1").build("thesis")
    r = RUN(loop, rotorjax.default_initial_state(loop.plant), 5.0, etd.ETDRK4(), True)
    assert bool(r.stopped) and r.metrics.verdict == "unstable"
    d = np.asarray(r.displacements)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(np.asarray(r.final_state)))
    k = int(r.steps)
    assert 0 < k < 10_000 and np.all(d[k:] == d[k])
    assert np.max(np.abs(d[k])) >= loop.plant.clearance


def test_stiff_shaft_forced_response_vs_closed_form():
    """Flexible shaft (amplifier poles ~ -1.8e4 1/s, h |lambda| = 9 at 0.5 ms) with the imbalance at
    2 pi Omega = 942 rad/s (fig6.30, fe_listing, no ADR). Reference: the exact trajectory
    e^{A t} (x0 - Re X) + Re(X e^{i w t}), X = (i w I - A)^-1 F, of the linear loop (scipy expm)."""
    loop = scenarios.get("fig6.30").build("fe_listing", controller="none")
    p = loop.plant
    x0 = np.asarray(get_model("flexshaft").default_x0(p))
    r = RUN(loop, x0, 1.0, etd.ETDRK4(), True)
    A = np.asarray(loop.linear_matrix())
    w = float(p.synchronous_frequency)
    F = np.asarray(p.forcing(0.0)) - 1j * np.asarray(p.forcing(math.pi / (2 * w)))
    np.testing.assert_allclose((F * np.exp(1j * w * 0.0123)).real, np.asarray(p.forcing(0.0123)), atol=1e-12)
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
    D = np.asarray(p.displacement_matrix())
    Phi, h = scipy.linalg.expm(A * 5e-4), x0 - X.real
    ref = []
    for k in range(r.displacements.shape[0]):
        ref.append(D @ (h + (X * np.exp(1j * w * k * 5e-4)).real))
        h = Phi @ h
    ref = np.array(ref)
    scale = float(np.max(np.abs(ref)))
    assert np.max(np.abs(np.asarray(r.displacements) - ref)) < 3e-5 * scale  # 1.2e-5 measured (4th order in dt)


def test_etd_sweep_point_equals_single_run():
    """Invariant (no numerical reference; the single runs are checked against scipy above): a grid
    point of an ETDRK4 sweep equals the single run with its parameters."""
    base = scenarios.get("fig6.3").build("thesis")
    grid = {"omega": [40.0, 60.0], "dG": [0.0, 5000.0]}
    res = rotorjax.sweep(base, grid, t_end=1.0, settings=etd.ETDRK4())
    x0 = rotorjax.default_initial_state(base.plant)
    for i, w in enumerate(grid["omega"]):
        for j, g in enumerate(grid["dG"]):
            one = RUN(rotorjax.set_params(base, {"omega": w, "dG": g}), x0, 1.0, etd.ETDRK4(), False)
            # 1e-10: a sweep evaluated as rows over the runs (rotorjax._rows) orders a product's sums
            # differently (3e-12 measured)
            np.testing.assert_allclose(res.final_state[i, j], one.final_state, rtol=1e-10, atol=1e-18)
            assert res.metrics.verdict[i, j] == one.metrics.verdict


def test_bad_settings():
    """Input validation (no numerical reference)."""
    with pytest.raises(ValueError, match="dt must divide"):
        etd.ETDRK4(dt=3e-4)
    with pytest.raises(ValueError, match="whole multiple"):
        etd.run(scenarios.get("fig6.3").build("thesis"), np.zeros(4), 1.0001, etd.ETDRK4())


class _Kill(Exception):
    pass


def test_chunked_sweep_resume_equals_uninterrupted(tmp_path):
    """Invariant (no numerical reference): a sweep killed after two chunks and resumed is bitwise
    the uninterrupted one; only the missing chunks run; a different grid is refused."""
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
    """Reference: for the dG = 0 points the closed-form linear response e^{A t} x0 (scipy expm of
    Eq. 5.10 typed in) gives max_displacement and final_amplitude; the rest is plumbing (JSON, the
    file, absent metrics as NaN) and input validation."""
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
    # the dG = 0 column is the linear loop x(t) = e^{A t} x0 (Eq. 5.10 typed in, scipy expm)
    ts = np.arange(2001) * 5e-4
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    for i, w in enumerate((40.0, 60.0)):
        A = eq_5_10(10.0, 60.0, KX_LISTING, KX_LISTING * 2e-3, -1000.0, -5.0, w)
        Phi, x, r = scipy.linalg.expm(A * 5e-4), x0.copy(), []
        for _ in ts:
            r.append(np.abs(x[:2]).max())
            x = Phi @ x
        r = np.array(r)
        if r.max() < 2e-3:
            np.testing.assert_allclose(data["max_displacement"][i, 0], r.max(), rtol=1e-6)
            np.testing.assert_allclose(data["final_amplitude"][i, 0], r[ts > 0.5].max(), rtol=1e-6)
        else:  # stopped at the first sample at or beyond the gap, its displacement put on the gap
            assert data["t_final"][i, 0] == pytest.approx(ts[np.argmax(r >= 2e-3)], abs=1e-9)
            assert data["max_displacement"][i, 0] == pytest.approx(2e-3, rel=1e-9)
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
    """Invariant (no numerical reference): the grid sharded over 2 forced host devices gives the
    1-device run's numbers, for ETDRK4 and for the adaptive diffrax run with its saved series.
    Three points fill two devices with one padded point, which is cut off on the host: the
    results come back as host arrays, not as a resharded device copy (an all-gather program,
    whose rendezvous XLA:CPU aborts after a minute of waiting)."""
    code = (
        "import numpy as np, jax, rotorjax\n"
        "from rotorjax import scenarios, etd\n"
        "assert len(jax.local_devices()) == 2\n"
        "base = scenarios.get('fig6.3').build('thesis')\n"
        "r = rotorjax.sweep(base, {'omega': [35.0, 45.0, 55.0]}, t_end=0.5, settings=etd.ETDRK4())\n"
        "a = rotorjax.sweep(base, {'omega': [35.0, 45.0, 55.0]}, t_end=0.5, settings=rotorjax.SolverSettings(allow_short=True))\n"
        "assert all(isinstance(x, np.ndarray) for x in jax.tree.leaves((r, a)))\n"
        "print(repr([np.asarray(r.final_state).tolist(), np.asarray(a.displacements).tolist()]))\n"
    )
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    outp = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert outp.returncode == 0, outp.stderr[-2000:]
    sharded, series = (np.array(v) for v in eval(outp.stdout.strip().splitlines()[-1]))
    base = scenarios.get("fig6.3").build("thesis")
    one = rotorjax.sweep(base, {"omega": [35.0, 45.0, 55.0]}, t_end=0.5, settings=etd.ETDRK4())
    np.testing.assert_allclose(sharded, np.asarray(one.final_state), rtol=1e-12, atol=1e-18)
    adaptive = rotorjax.sweep(base, {"omega": [35.0, 45.0, 55.0]}, t_end=0.5,
                              settings=rotorjax.SolverSettings(allow_short=True))
    np.testing.assert_allclose(series, np.asarray(adaptive.displacements), rtol=1e-12, atol=1e-18)


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_distributed_sweep(tmp_path):
    """Invariant (no numerical reference): `rotorjax sweep --distributed` as 2 jax.distributed
    processes (1 CPU device each, gloo):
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
    # the reference in a process of its own too, under the same XLA flags (the CLI sets them before
    # JAX starts; in this process JAX may have started without them)
    single = tmp_path / "single.npz"
    one = subprocess.run([sys.executable, "-m", "rotorjax", *argv, "--out", str(single)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert one.returncode == 0, one.stderr[-2000:]
    a, b = np.load(out), np.load(single)
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0, err_msg=k)


@pytest.mark.parametrize("model", ["jeffcott", "flexhub", "flexshaft"])
def test_plants_claiming_linearity_are_linear(model):
    """`is_linear` lets ETDRK4 skip the plant's linear part: free_dynamics must equal
    A x + B u at random states, inputs and times (numpy), for every preset. Reference: linearity
    itself (the Jacobian at the origin reproduces the field everywhere)."""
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
    """The anisotropic hub's damping rotates with the shaft (A depends on t): no shortcut.
    Reference: the time-invariant A x differs from the field at t = 0.3 s."""
    p = rotorjax.FlexHubPlant(omega=70.0, dcH=1.3, form="anisotropic")
    assert not p.is_linear
    x = np.array([1.0, -0.5, 0.3, 0.8, 2.0, -1.0, 0.5, 1.5]) * 1e-3
    A, B = (np.asarray(M) for M in p.linearise())
    assert not np.allclose(np.asarray(p.free_dynamics(0.3, x, np.zeros(2))), A @ x, rtol=1e-6)


@pytest.mark.parametrize("preset", ["thesis_code", "thesis_code_conditioned"])
def test_prepared_observer_gives_the_same_vector_field(preset):
    """ObservedADR.prepare caches T, B and the LU factors of [C; T]: the loop's vector field
    (and its gradient in an observer pole) equals the uncached one. Invariant (no numerical
    reference)."""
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
    Model.m's q(1) = 5e-4, q(5) = -1e-4. Reference: the listings' numbers, typed in here."""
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
    halving dt divides the run's largest estimate by ~8. Reference: the convergence order."""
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


def test_phases_by_rotation_equal_the_direct_field():
    """Invariant (no numerical reference): N with the sines and cosines of its phases linear in t
    taken from angle addition (rotorjax._phases, as etd.run forms them) equals N evaluated as
    written, at stage times of a bin late in the run and across fig6.4's Hp switch-on at 1 s;
    sin(t^2) is not a phase (not affine in t) and stays evaluated as written."""
    from rotorjax._phases import Phases

    loop = scenarios.get("fig6.4").build("thesis_code").prepared()
    rng = np.random.default_rng(5)
    x = jnp.asarray(rng.normal(size=4) * 1e-3)
    c = jax.tree.map(lambda a: jnp.asarray(rng.normal(size=a.shape)), loop.initial_state(x)[1])
    N = etd._nonlinear_part(loop, etd._linear_part(loop))
    phases = Phases(N, jnp.zeros(()), x, c)
    # phi_d's w t, traced twice (in the output and in the adaptation rates), and the imbalance's
    # w t + phase; all at the listings' w_s = 2 pi Omega (fig6.4: Omega = 50 rad/s)
    assert phases.count == 3
    slopes = phases.slopes(0.0)
    np.testing.assert_allclose([float(np.ravel(a)[0]) for a in slopes], [2 * np.pi * 50.0] * 3, rtol=1e-14)
    h = 5e-4
    for k0, n, o in [(1900, 99, h - 1e-9 * h), (2000, 0, 1e-9 * h), (9900, 57, h / 2)]:
        t_b = k0 * h
        t = (k0 + n) * h + o
        base = [(jnp.sin(p), jnp.cos(p)) for p in phases.phases(t_b)]

        def trig(g):
            (sb, cb), d = base[g], slopes[g] * (n * h + o)
            return sb * jnp.cos(d) + cb * jnp.sin(d), cb * jnp.cos(d) - sb * jnp.sin(d)

        for a, b in zip(jax.tree.leaves(phases(t, (x, c), trig)), jax.tree.leaves(N(t, x, c))):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-11, atol=1e-11 * float(jnp.max(jnp.abs(b))))

    def f(t, y):
        return jnp.sin(t * t) * y + jnp.cos(3.0 * t + 1.0)

    other = Phases(f, jnp.zeros(()), jnp.ones(2))
    assert other.count == 1 and float(other.slopes(0.7)[0]) == 3.0
    t = 0.37
    th = other.phases(t)[0]
    np.testing.assert_allclose(np.asarray(other(t, (jnp.ones(2),), lambda g: (jnp.sin(th), jnp.cos(th)))),
                               np.asarray(f(t, jnp.ones(2))), rtol=1e-15)


def test_batched_step_suggestion_equals_the_single_runs():
    """Invariant (no numerical reference; the suggestion itself: test_verdict_status): under vmap the
    spectral radius behind dt_suggested is computed only in batches that hold a refused run; the
    refused point's suggestion is its single run's whether its batch holds other runs or not, and
    the others get none."""
    base = scenarios.get("fig6.3").build()
    settings = etd.ETDRK4(allow_short=True)
    one = RUN(rotorjax.set_params(base, {"omega": 50.0, "dG": 1e12}), rotorjax.default_initial_state(base.plant),
              0.2, settings, False)
    grid = {"omega": [50.0], "dG": [5000.0, 1e12, 3000.0]}
    for batch_size in (1, 3):
        res = rotorjax.sweep(base, grid, t_end=0.2, settings=settings, batch_size=batch_size)
        assert res.metrics.status_name.tolist() == [["ok", "step_unstable", "ok"]]
        dts = np.asarray(res.dt_suggested)[0]
        assert dts[1] == float(one.dt_suggested) and np.isnan(dts[0]) and np.isnan(dts[2])
