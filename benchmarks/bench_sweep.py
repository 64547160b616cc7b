"""Time-domain sweeps: ETDRK4 (streaming metrics) vs scipy, the listings' scheme, diffrax and the
previous step loop; flexible hub; flexible shaft.

Baselines, all in the same run: a loop of scipy ``solve_ivp`` over the same augmented ODE
(plant + Gp), and the listings' scheme (jeff1.m: each 1/5000 s sample integrated by an RK45
call with the control, the bearing force and the imbalance held, velocities by finite
differences of the sampled positions, Euler updates of Gp) in scipy, timed on short runs and
extrapolated. The Jeffcott grid is the one of ``rotorjax sweep jeffcott --omega 30:70:n --dG
0:10000:n`` (n = sqrt(N_JEFFCOTT)); the hub is fig6.14 (observer-based ADR, thesis_code) over
the speed; the shaft fig6.24 with the scenarios' nd = 71 and with the issue's nd = 3.

``--previous``: also the step loop before the fused sweep step (benchmarks/_etd_previous.py:
a library sine per phase value and stage, metrics per step, ``matmul`` products), timed in a
child process as it ran then (without :data:`rotorjax.sweep.LOOP_FLAGS`), and the ratios.
``--vmap``: also the library's step loop with every batch under ``jax.vmap`` (not evaluated as
rows over the runs, :mod:`rotorjax._rows`), timed in a child process whose XLA:CPU runs with the
loop hoisting but without the multi-output fusion option, and the ratios.
``--noskip``: also the library's loop with the skip of batches whose runs have all stopped
switched off (every bin's steps run), timed in a child process with the same XLA flags, and
the ratios.
``--cli``: also the wall time of the ``rotorjax sweep`` command for the Jeffcott grid, with an
empty cache folder (compilation cache and stored programs, ``ROTORJAX_CACHE_DIR``) and the median
of three more runs with what the earlier runs left there.

Uses every CPU core as a JAX device with the loop options (:func:`rotorjax.sweep.use_cpu_cores`,
as ``rotorjax sweep`` does). Prints medians and ratios measured in the same run, the machine,
and the peak memory of the process (ru_maxrss).
Usage: python benchmarks/bench_sweep.py [N_JEFFCOTT] [N_SHAFT] [--previous] [--vmap] [--noskip] [--cli]
"""

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

from rotorjax.sweep import use_cpu_cores

ARGS = [a for a in sys.argv[1:] if not a.startswith("--")]
PREVIOUS_CHILD = "--previous-child" in sys.argv
VMAP_CHILD = "--vmap-child" in sys.argv
NOSKIP_CHILD = "--noskip-child" in sys.argv
if PREVIOUS_CHILD:
    from rotorjax._devices import use_cpu_cores as use_cores_only

    use_cores_only()
else:
    use_cpu_cores()

import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from _baselines import listing_run  # noqa: E402
from _timing import median_time  # noqa: E402
import rotorjax  # noqa: E402
from rotorjax import ETDRK4, get_model, scenarios  # noqa: E402

N = int(ARGS[0]) if len(ARGS) > 0 else 1000
NS = int(ARGS[1]) if len(ARGS) > 1 else 100
T = 5.0
N_SIDE = max(2, int(round(N**0.5)))
N = N_SIDE * N_SIDE
NH = 10 * NS  # hub runs
N3 = 10 * NS  # shaft runs at nd = 3


def cases():
    """``{name: (loop, grid, x0)}`` of the timed sweeps."""
    jeff = scenarios.get("fig6.3").build("thesis")
    scale = get_model("jeffcott").adr_scale("dG")
    hub_spec, shaft_spec = get_model("flexhub"), get_model("flexshaft")
    hub = scenarios.get("fig6.14").build("thesis_code")
    shaft = scenarios.get("fig6.24").build("fe")
    shaft3 = eqx.tree_at(lambda lp: lp.controller, shaft, shaft_spec.make_adr("fe", shaft.plant, dG=50.0, dH=0.0, nd=3))
    return {
        "jeffcott": (jeff, {"omega": np.linspace(30.0, 70.0, N_SIDE), "dG": np.linspace(0.0, 10000.0, N_SIDE) * scale},
                     None),
        "hub": (hub, {"omega": np.linspace(50.0, 90.0, NH)}, hub_spec.default_x0(hub.plant)),
        "shaft3": (shaft3, {"omega": np.linspace(100.0, 160.0, N3)}, shaft_spec.default_x0(shaft.plant)),
        "shaft": (shaft, {"omega": np.linspace(100.0, 160.0, NS)}, shaft_spec.default_x0(shaft.plant)),
    }


def time_sweeps(settings, repeats):
    """``{name: (first run incl. compilation, median of the next repeats)}``, s."""
    out = {}
    for name, (loop, grid, x0) in cases().items():
        def go():
            return rotorjax.sweep(loop, grid, x0=x0, t_end=T, settings=settings).metrics

        t = time.perf_counter()
        m = jax.block_until_ready(go())
        first = time.perf_counter() - t
        out[name] = (first, median_time(go, repeats[name]), int(np.sum(np.asarray(m.unstable))))
    return out


REPEATS = {"jeffcott": 3, "hub": 3, "shaft3": 3, "shaft": 1}

if VMAP_CHILD:
    print(json.dumps(time_sweeps(ETDRK4(), REPEATS)))
    sys.exit(0)

if NOSKIP_CHILD:  # every bin's scan runs, also in a batch whose runs have all stopped
    from rotorjax import _rows

    _scan = _rows.scan
    _rows.scan = lambda body, init, xs, length, idle=None, rows=True: _scan(body, init, xs, length, rows=rows)
    print(json.dumps(time_sweeps(ETDRK4(), REPEATS)))
    sys.exit(0)

if PREVIOUS_CHILD:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _etd_previous import PreviousETDRK4, use_previous_products

    use_previous_products()
    print(json.dumps(time_sweeps(PreviousETDRK4(), REPEATS)))
    sys.exit(0)

def run_previous(attempts=2, timeout=1800):
    """The previous step loop's timings from a child process (None if it did not finish: XLA:CPU
    with two host devices has hung there, every thread idle, in 2 of 4 such runs on 2026-12-15)."""
    argv = [sys.executable, os.path.abspath(__file__), str(N), str(NS), "--previous-child"]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    for attempt in range(attempts):
        try:
            child = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            print(f"previous step loop: no result within {timeout} s (attempt {attempt + 1})", file=sys.stderr)
            continue
        if child.returncode != 0:
            sys.exit("the previous step loop's child process failed:\n" + child.stderr[-3000:])
        return json.loads(child.stdout.strip().splitlines()[-1])
    return None


previous = run_previous() if "--previous" in sys.argv else None


def run_vmap():
    """The timings with every batch under ``jax.vmap``, from a child process whose XLA flags hold
    the loop hoisting only (so :func:`rotorjax._rows.enabled` is false there)."""
    from rotorjax.sweep import HOISTING_OPTION

    argv = [sys.executable, os.path.abspath(__file__), str(N), str(NS), "--vmap-child"]
    flags = f"--xla_force_host_platform_device_count={os.cpu_count()} --xla_backend_extra_options={HOISTING_OPTION}"
    child = subprocess.run(argv, capture_output=True, text=True, timeout=3600, env={**os.environ, "XLA_FLAGS": flags})
    if child.returncode != 0:
        sys.exit("the vmap child process failed:\n" + child.stderr[-3000:])
    return json.loads(child.stdout.strip().splitlines()[-1])


vmapped = run_vmap() if "--vmap" in sys.argv else None


def run_noskip():
    """The timings with the skip of stopped batches off (:func:`rotorjax._rows.scan` without its
    ``idle``), from a child process with the same XLA flags as this one."""
    argv = [sys.executable, os.path.abspath(__file__), str(N), str(NS), "--noskip-child"]
    child = subprocess.run(argv, capture_output=True, text=True, timeout=3600)
    if child.returncode != 0:
        sys.exit("the no-skip child process failed:\n" + child.stderr[-3000:])
    return json.loads(child.stdout.strip().splitlines()[-1])


noskip = run_noskip() if "--noskip" in sys.argv else None

new = time_sweeps(ETDRK4(), REPEATS)

jeff = cases()["jeffcott"][0]
ws = np.linspace(30.0, 70.0, N)
small = {"omega": ws[: max(2, min(100, N // 10))]}
jax.block_until_ready(rotorjax.sweep(jeff, small, t_end=T).metrics)
t_dfx = median_time(lambda: rotorjax.sweep(jeff, small, t_end=T).metrics, 1) * N / len(small["omega"])

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


A_SCIPY = {w: np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0]) for w in ws[:5]}
"""The plant matrices of the timed scipy runs, formed before the timing (the baseline's time is
scipy's solve alone, not JAX's linearisation: 38 ms of a 270 ms run, 2026-12-23)."""


def scipy_run(w, dG):
    A = A_SCIPY[w]

    def rhs(t, s):
        q, Gp = s[:4], s[4:8].reshape(2, 2)
        ey = C @ q
        dq = A @ q
        dq[2:] += Gp @ ey
        return np.concatenate([dq, (-np.outer(ey, ey) * dG).ravel()])

    return solve_ivp(rhs, (0, T), np.r_[0.5e-3, -1.2e-3, 0, 0, np.zeros(4)], rtol=1e-8, atol=1e-12)


# median of 3 x 5 runs after one untimed run: a single timing that starts cold took 0.89 s/run
# against 0.27 s/run after it (JAX's compilation of the linearisation, 2026-12-23)
t_scipy = median_time(lambda: [scipy_run(w, 5000.0) for w in ws[:5]], 3, warmup=True) / 5
T_LIST = 0.5
t_listing = median_time(lambda: [listing_run(w, T_LIST) for w in ws[:2]], 1) / 2 * (T / T_LIST)
shaft = cases()["shaft"]
t_shaft_dfx = median_time(lambda: rotorjax.simulate(shaft[0], shaft[2], T).metrics, 1)

cli = None
if "--cli" in sys.argv:
    argv = [sys.executable, "-m", "rotorjax", "sweep", "jeffcott", "--omega", f"30:70:{N_SIDE}", "--dG",
            f"0:10000:{N_SIDE}"]
    with tempfile.TemporaryDirectory() as cache:
        env = {**{k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "ROTORJAX_NO_CACHE")},
               "ROTORJAX_CACHE_DIR": cache}
        cli = []
        for _ in range(4):  # an empty cache, then three runs with what the earlier ones left
            t = time.perf_counter()
            done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=1800)
            cli.append(time.perf_counter() - t)
            if done.returncode != 0:
                sys.exit("rotorjax sweep failed:\n" + done.stderr[-3000:])

devices = jax.devices()
print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
      f"{devices[0].platform} x {len(devices)} device(s), jax {jax.__version__}; XLA_FLAGS={os.environ.get('XLA_FLAGS', '')}")


def line(label, name, n, unit_runs=True):
    first, run, unstable = new[name]
    text = (f"  ETDRK4 sweep (dt 0.5 ms)     {run:8.2f} s  ({run / n * 1e3:.2f} ms/run, {unstable} unstable), "
            f"compile+first {first:.1f} s")
    print(text)
    if vmapped is not None:
        v_first, v_run, v_unstable = vmapped[name]
        same = "same verdicts" if v_unstable == unstable else f"unstable counts differ: {v_unstable}"
        print(f"  batches under vmap           {v_run:8.2f} s  (compile+first {v_first:.1f} s; {same})")
        print(f"  ratio vmap / ETDRK4          {v_run / run:8.2f} x")
    if noskip is not None:
        n_first, n_run, n_unstable = noskip[name]
        same = "same verdicts" if n_unstable == unstable else f"unstable counts differ: {n_unstable}"
        print(f"  without the skip of stopped  {n_run:8.2f} s  (compile+first {n_first:.1f} s; {same})")
        print(f"  ratio no-skip / ETDRK4       {n_run / run:8.2f} x")
    if previous is not None:
        p_first, p_run, p_unstable = previous[name]
        same = "same verdicts" if p_unstable == unstable else f"unstable counts differ: {p_unstable}"
        print(f"  previous step loop           {p_run:8.2f} s  (compile+first {p_first:.1f} s; {same})")
        print(f"  ratio previous / ETDRK4      {p_run / run:8.2f} x")


print(f"Jeffcott fig6.3 ADR, {T} s runs, omega x dG = {N_SIDE} x {N_SIDE} = {N}:")
line("jeffcott", "jeffcott", N)
t_etd = new["jeffcott"][1]
print(f"  diffrax Tsit5 sweep          {t_dfx:8.2f} s  (extrapolated from {len(small['omega'])} runs)")
print(f"  scipy solve_ivp loop         {t_scipy * N:8.1f} s  ({t_scipy * 1e3:.0f} ms/run, median of 3 x 5 warm runs)")
print(f"  ratio scipy / ETDRK4         {t_scipy * N / t_etd:8.1f} x")
print(f"  listings' scheme (scipy)     {t_listing * N:8.1f} s  ({t_listing:.2f} s/run, from 2 runs of {T_LIST} s)")
print(f"  ratio listing / ETDRK4       {t_listing * N / t_etd:8.1f} x")
if cli is not None:
    warm = ", ".join(f"{t:.2f}" for t in cli[1:])
    print(f"  rotorjax sweep command       {cli[0]:8.2f} s  (empty cache), {np.median(cli[1:]):.2f} s "
          f"(median warm: {warm} s)")
print(f"Flexible hub fig6.14 (thesis_code, observer-based ADR, 8 states), N = {NH}:")
line("hub", "hub", NH)
print(f"Flexible shaft fig6.24 (fe, nd = 3, 20 states), N = {N3}:")
line("shaft3", "shaft3", N3)
print(f"Flexible shaft fig6.24 (fe, nd = 71, 20 states), N = {NS}:")
line("shaft", "shaft", NS)
t_shaft = new["shaft"][1]
print(f"  diffrax Tsit5, one run       {t_shaft_dfx:8.2f} s/run  (ratio {t_shaft_dfx * NS / t_shaft:.1f} x)")
print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
