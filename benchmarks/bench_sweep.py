"""Time-domain sweeps: ETDRK4 (streaming metrics) vs adaptive diffrax vs scipy; flexible shaft.

Baselines, all in the same process: a loop of scipy ``solve_ivp`` over the same
augmented ODE (plant + Gp), and the listings' scheme (jeff1.m: each 1/5000 s sample
integrated by an RK45 call with the control, the bearing force and the imbalance
held, velocities by finite differences of the sampled positions, Euler updates of
Gp) in scipy, timed on short runs and extrapolated. The flexible shaft is timed
with the issue's nd = 3 (phi_d = cos, sin, 1) and with the scenarios' nd = 71.

Uses every JAX device (run with XLA_FLAGS=--xla_force_host_platform_device_count=2
to use both cores of a 2-core CPU; ``rotorjax sweep`` does this itself).
Prints medians and ratios measured in the same run, and peak memory (ru_maxrss).
Usage: python benchmarks/bench_sweep.py [N_JEFFCOTT] [N_SHAFT]
"""

import platform
import resource
import sys
import time

import equinox as eqx
import jax
import numpy as np
from scipy.integrate import solve_ivp

from _baselines import listing_run
from _timing import median_time
import rotorjax
from rotorjax import ETDRK4, get_model, scenarios

N = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
NS = int(sys.argv[2]) if len(sys.argv) > 2 else 100
T = 5.0


def timed(fn, repeats=3):
    return median_time(fn, repeats)


base = scenarios.get("fig6.3").build("thesis")
ws = np.linspace(30.0, 70.0, N)
grid = {"omega": ws}
t = time.perf_counter()
jax.block_until_ready(rotorjax.sweep(base, grid, t_end=T, settings=ETDRK4()).metrics)
compile_etd = time.perf_counter() - t
t_etd = timed(lambda: rotorjax.sweep(base, grid, t_end=T, settings=ETDRK4()).metrics)
small = {"omega": ws[: max(2, N // 10)]}
jax.block_until_ready(rotorjax.sweep(base, small, t_end=T).metrics)
t_dfx = timed(lambda: rotorjax.sweep(base, small, t_end=T).metrics, repeats=1) * N / len(small["omega"])

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


def scipy_run(w):
    A = np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0])

    def rhs(t, s):
        q, Gp = s[:4], s[4:8].reshape(2, 2)
        ey = C @ q
        dq = A @ q
        dq[2:] += Gp @ ey
        return np.concatenate([dq, (-np.outer(ey, ey) * 5000.0).ravel()])

    return solve_ivp(rhs, (0, T), np.r_[0.5e-3, -1.2e-3, 0, 0, np.zeros(4)], rtol=1e-8, atol=1e-12)


t_scipy = timed(lambda: [scipy_run(w) for w in ws[:5]], repeats=1) / 5


T_LIST = 0.5
t_listing = timed(lambda: [listing_run(w, T_LIST) for w in ws[:2]], repeats=1) / 2 * (T / T_LIST)

spec = get_model("flexshaft")
shaft = scenarios.get("fig6.24").build("fe")
x0 = spec.default_x0(shaft.plant)
shaft3 = eqx.tree_at(lambda l: l.controller, shaft, spec.make_adr("fe", shaft.plant, dG=50.0, dH=0.0, nd=3))
N3 = 10 * NS
sg3 = {"omega": np.linspace(100.0, 160.0, N3)}
t = time.perf_counter()
jax.block_until_ready(rotorjax.sweep(shaft3, sg3, x0=x0, t_end=T, settings=ETDRK4()).metrics)
compile_shaft3 = time.perf_counter() - t
t_shaft3 = timed(lambda: rotorjax.sweep(shaft3, sg3, x0=x0, t_end=T, settings=ETDRK4()).metrics)
sg = {"omega": np.linspace(100.0, 160.0, NS)}
t = time.perf_counter()
jax.block_until_ready(rotorjax.sweep(shaft, sg, x0=x0, t_end=T, settings=ETDRK4()).metrics)
compile_shaft = time.perf_counter() - t
t_shaft = timed(lambda: rotorjax.sweep(shaft, sg, x0=x0, t_end=T, settings=ETDRK4()).metrics, repeats=1)
t_shaft_dfx = timed(lambda: rotorjax.simulate(shaft, x0, T).metrics, repeats=1)

print(f"machine: {platform.machine()} {platform.processor()}, {jax.devices()[0].platform} x {len(jax.devices())} "
      f"device(s), jax {jax.__version__}")
print(f"Jeffcott fig6.3 ADR, {T} s runs, N = {N}:")
print(f"  ETDRK4 sweep (dt 0.5 ms)     {t_etd:8.2f} s  ({t_etd / N * 1e3:.2f} ms/run), compile+first {compile_etd:.1f} s")
print(f"  diffrax Tsit5 sweep          {t_dfx:8.2f} s  (extrapolated from {len(small['omega'])} runs)")
print(f"  scipy solve_ivp loop         {t_scipy * N:8.1f} s  ({t_scipy * 1e3:.0f} ms/run, 5 runs)")
print(f"  ratio scipy / ETDRK4         {t_scipy * N / t_etd:8.1f} x")
print(f"  listings' scheme (scipy)     {t_listing * N:8.1f} s  ({t_listing:.2f} s/run, from 2 runs of {T_LIST} s)")
print(f"  ratio listing / ETDRK4       {t_listing * N / t_etd:8.1f} x")
print(f"Flexible shaft fig6.24 (fe, nd = 3, 20 states), N = {N3}:")
print(f"  ETDRK4 sweep                 {t_shaft3:8.2f} s  ({t_shaft3 / N3 * 1e3:.1f} ms/run), compile+first {compile_shaft3:.1f} s")
print(f"Flexible shaft fig6.24 (fe, nd = 71, 20 states), N = {NS}:")
print(f"  ETDRK4 sweep                 {t_shaft:8.2f} s  ({t_shaft / NS:.3f} s/run), compile+first {compile_shaft:.1f} s")
print(f"  diffrax Tsit5, one run       {t_shaft_dfx:8.2f} s/run  (ratio {t_shaft_dfx * NS / t_shaft:.1f} x)")
print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
