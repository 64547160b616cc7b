"""Jeffcott benchmarks: batched adaptive runs vs a scipy solve_ivp loop; stability map vs numpy.

Prints medians (of REPEATS) and ratios measured in the same run. Usage:
    python benchmarks/bench_jeffcott.py [N_RUNS]
"""

import platform
import sys
import time

import jax
import numpy as np
from scipy.integrate import solve_ivp

import _timing
import rotorjax
from rotorjax import scenarios

REPEATS = 3
N = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
T_END = 5.0


def median_time(fn, repeats=REPEATS):
    return _timing.median_time(fn, repeats)


base = scenarios.get("fig6.3").build("thesis")
omegas = np.linspace(30.0, 70.0, N)
t = time.perf_counter()
jax.block_until_ready(rotorjax.sweep(base, {"omega": omegas[:2]}, t_end=T_END).metrics)
compile_s = time.perf_counter() - t
t_small = median_time(lambda: rotorjax.sweep(base, {"omega": omegas[:2]}, t_end=T_END).metrics)
jax.block_until_ready(rotorjax.sweep(base, {"omega": omegas}, t_end=T_END).metrics)  # compile for N
t_batch = median_time(lambda: rotorjax.sweep(base, {"omega": omegas}, t_end=T_END).metrics)

# scipy baseline: the same augmented ODE (plant + Gp + Hp), RK45 at the same tolerances, a few runs.
C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


n_scipy = 5
A_SCIPY = {w: np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0]) for w in omegas[:n_scipy]}
"""The plant matrices of the timed scipy runs, formed before the timing (scipy's solve alone is timed)."""


def scipy_run(w):
    A = A_SCIPY[w]
    dG = 5000.0

    def rhs(t, s):
        q, Gp = s[:4], s[4:8].reshape(2, 2)
        ey = C @ q
        dq = A @ q
        dq[2:] += Gp @ ey
        return np.concatenate([dq, (-np.outer(ey, ey) * dG).ravel(), np.zeros(6)])

    return solve_ivp(rhs, (0, T_END), np.r_[0.5e-3, -1.2e-3, 0, 0, np.zeros(10)], rtol=1e-8, atol=1e-12)


t_scipy = _timing.median_time(lambda: [scipy_run(w) for w in omegas[:n_scipy]], 3, warmup=True) / n_scipy

# stability map: rotorjax batched eigvals vs numpy batched and a per-speed numpy loop
loop = rotorjax.ClosedLoop(rotorjax.JeffcottPlant())
ws = np.linspace(0, 200, 10_000)
rotorjax.max_real_part(loop, ws)
t_map = median_time(lambda: rotorjax.max_real_part(loop, ws))
mats = np.asarray(rotorjax.closed_loop_matrices(loop, ws))
t_np_batch = median_time(lambda: np.linalg.eigvals(mats).real.max(axis=1))
t_np_loop = median_time(lambda: [np.linalg.eigvals(M).real.max() for M in mats])

print(f"machine: {platform.processor() or platform.machine()}, {jax.devices()[0].platform}, jax {jax.__version__}")
print(f"adaptive Jeffcott runs of {T_END} s: N = {N}")
print(f"  compile (first call)          {compile_s:8.2f} s")
print(f"  rotorjax batch of N           {t_batch:8.3f} s  ({t_batch / N * 1e3:.3f} ms/run)")
print(f"  scipy solve_ivp loop          {t_scipy * N:8.1f} s  (extrapolated from {n_scipy} runs, {t_scipy * 1e3:.0f} ms/run)")
print(f"  ratio scipy / rotorjax        {t_scipy * N / t_batch:8.1f} x")
print(f"stability map, {len(ws)} speeds:")
print(f"  rotorjax max_real_part        {t_map * 1e3:8.1f} ms")
print(f"  numpy eigvals, one batch      {t_np_batch * 1e3:8.1f} ms  (rotorjax throughput {t_np_batch / t_map:.2f} x of it)")
print(f"  numpy eigvals, python loop    {t_np_loop * 1e3:8.1f} ms  (rotorjax {t_np_loop / t_map:.1f} x faster)")
