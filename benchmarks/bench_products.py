"""Small batched matrix-vector products under XLA:CPU: which layout and form vectorises.

Six 4 x 4 products per step (per-run orthogonal matrices, as the Jeffcott sweep's propagators), 2000 steps
in one ``fori_loop``, N runs (default 10,000), float64, with the sweep's loop option
(:data:`rotorjax.sweep.LOOP_FLAGS`). Variants, all timed in the same run:

- ``major``: batch-major arrays (N, 4, 4) and ``vmap`` of ``sum(M * v, -1)`` per run (the
  library's small-product form, :func:`rotorjax._linalg.mv`);
- ``major-unrolled``: batch-major, each product written as 16 scalar multiply-adds per run;
- ``minor-vmap``: batch-minor arrays (4, 4, N) with ``vmap(in_axes=-1, out_axes=-1)``;
- ``minor-explicit``: batch-minor, ``sum(M * v[None], 1)`` on the whole batch;
- ``minor-unrolled``: batch-minor, 16 multiply-adds of (N,) rows: struct of arrays.

Prints ns per run and step and the ratios against ``major``.
Usage: python benchmarks/bench_products.py [N]
"""

import sys

from rotorjax.sweep import LOOP_FLAGS

import os  # noqa: E402

os.environ["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), *LOOP_FLAGS]).strip()

import platform  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _timing import median_time  # noqa: E402

jax.config.update("jax_enable_x64", True)
B = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
S = 2000


def nonlinear(y):
    return 1e-3 * y * y


def run_major(Ms, x0):
    def per_run(M, x):
        for k in range(6):
            x = jnp.sum(M[k] * x[None, :], axis=-1) * 0.5 + nonlinear(x)
        return x
    return jax.lax.fori_loop(0, S, lambda i, x: jax.vmap(per_run)(Ms, x), x0)


def run_major_unrolled(Ms, x0):
    def per_run(M, x):
        rows = [x[i] for i in range(4)]
        for k in range(6):
            rows = [sum((M[k, i, j] * rows[j] for j in range(1, 4)), M[k, i, 0] * rows[0]) * 0.5
                    + nonlinear(rows[i]) for i in range(4)]
        return jnp.stack(rows)
    return jax.lax.fori_loop(0, S, lambda i, x: jax.vmap(per_run)(Ms, x), x0)


def run_minor_vmap(MsT, x0T):
    def per_run(M, x):
        for k in range(6):
            x = jnp.sum(M[k] * x[None, :], axis=-1) * 0.5 + nonlinear(x)
        return x
    return jax.lax.fori_loop(0, S, lambda i, x: jax.vmap(per_run, in_axes=(-1, -1), out_axes=-1)(MsT, x), x0T)


def run_minor_explicit(MsT, x0T):
    def step(x):
        for k in range(6):
            x = jnp.sum(MsT[k] * x[None, :, :], axis=1) * 0.5 + nonlinear(x)
        return x
    return jax.lax.fori_loop(0, S, lambda i, x: step(x), x0T)


def run_minor_unrolled(MsT, x0T):
    def step(x):
        rows = [x[i] for i in range(4)]
        for k in range(6):
            rows = [sum((MsT[k, i, j] * rows[j] for j in range(1, 4)), MsT[k, i, 0] * rows[0]) * 0.5
                    + nonlinear(rows[i]) for i in range(4)]
        return jnp.stack(rows)
    return jax.lax.fori_loop(0, S, lambda i, x: step(x), x0T)


rng = np.random.default_rng(0)
# orthogonal matrices times 2 (the products halve them): the state keeps its size over the run,
# so no step computes on subnormal numbers
Ms = jnp.asarray(2.0 * np.linalg.qr(rng.normal(size=(B, 6, 4, 4)))[0])
x0 = jnp.asarray(rng.normal(size=(B, 4)) * 0.1)
MsT, x0T = jnp.moveaxis(Ms, 0, -1), x0.T
variants = {"major": (run_major, (Ms, x0), False), "major-unrolled": (run_major_unrolled, (Ms, x0), False),
            "minor-vmap": (run_minor_vmap, (MsT, x0T), True), "minor-explicit": (run_minor_explicit, (MsT, x0T), True),
            "minor-unrolled": (run_minor_unrolled, (MsT, x0T), True)}
print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, jax {jax.__version__}; N = {B}, "
      f"{S} steps of six 4x4 products")
reference, times = None, {}
for name, (fn, args, minor) in variants.items():
    f = jax.jit(fn)
    out = np.asarray(f(*args))
    out = out.T if minor else out
    if reference is None:
        reference = out
    np.testing.assert_allclose(out, reference, rtol=1e-10, atol=1e-14)  # the same numbers
    times[name] = median_time(lambda: jax.block_until_ready(f(*args)), 3)
for name, t in times.items():
    print(f"  {name:<15} {t * 1e9 / (B * S):7.1f} ns per run and step  ({times['major'] / t:5.2f} x major)")
