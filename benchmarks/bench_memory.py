"""Peak memory of a 10,000-point ETDRK4 Jeffcott sweep (5 s runs), alone in its process.

Usage: python benchmarks/bench_memory.py [N]. Prints ru_maxrss before and after the sweep.
"""

import resource
import sys
import time

import jax
import numpy as np

import rotorjax
from rotorjax import ETDRK4, scenarios

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
base = scenarios.get("fig6.3").build("thesis")
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
res = rotorjax.sweep(base, {"omega": np.linspace(30.0, 70.0, N)}, t_end=5.0, settings=ETDRK4())
jax.block_until_ready(res.metrics)
el = time.perf_counter() - t
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(f"N = {N}: {el:.1f} s (compile included), peak RSS {before:.0f} MiB before, {after:.0f} MiB after the sweep")
print(f"stable: {int((~np.asarray(res.metrics.unstable)).sum())} of {N}")
