"""The one timer of the benchmark scripts (each script runs as ``python benchmarks/NAME.py``)."""

import statistics
import time

import jax


def median_time(fn, repeats: int = 3, warmup: bool = False) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` (results blocked until ready), s;
    ``warmup``: one untimed call first (compilation)."""
    if warmup:
        jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)
