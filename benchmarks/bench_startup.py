"""Start-up of a warm command: ``python -m rotorjax simulate jeffcott --scenario fig6.3 --json``
against a bare ``python -c "import jax; jax.devices()"``.

Warm: the command's stored program (``<cache>/programs``) and XLA's persistent compilation cache
are on disk from one untimed run first, in a cache folder of this benchmark's own
(``ROTORJAX_CACHE_DIR``, a temporary folder unless ``--cache-dir`` names one). The commands
run interleaved (the machine's load then weighs on all alike); the table gives each one's
median wall time of the whole process and the ratio of the medians to the baseline's.
``--compare ROOT`` also times the command from another checkout of rotorjax (e.g. an earlier
commit unpacked with ``git archive``), with a cache folder of its own.

Usage: python benchmarks/bench_startup.py [--repeats 7] [--cache-dir DIR] [--compare ROOT]
"""

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASELINE = [sys.executable, "-c", "import jax; jax.devices()"]
COMMAND = [sys.executable, "-m", "rotorjax", "simulate", "jeffcott", "--scenario", "fig6.3", "--json"]


def wall(argv, env, cwd=ROOT) -> float:
    """Wall time of one process running ``argv`` in ``cwd`` (default the repository root), s."""
    t = time.perf_counter()
    subprocess.run(argv, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--cache-dir", help="cache folder (default: a new temporary one)")
    parser.add_argument("--compare", metavar="ROOT", help="also time the command from this checkout")
    args = parser.parse_args()
    cache = args.cache_dir or tempfile.mkdtemp(prefix="rotorjax-startup-")
    # as a user's run: the cache on, bytecode written (an installed package has it)
    env = {k: v for k, v in os.environ.items() if k not in ("ROTORJAX_NO_CACHE", "PYTHONDONTWRITEBYTECODE")}
    env["ROTORJAX_CACHE_DIR"] = cache
    print(f"machine: {platform.machine()} {platform.processor()}, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.1f}; cache {cache}")
    runs = {"baseline": (BASELINE, env, ROOT), "command": (COMMAND, env, ROOT)}
    if args.compare:
        other = dict(env, ROTORJAX_CACHE_DIR=os.path.join(cache, "compare"))
        runs["compare"] = (COMMAND, other, os.path.abspath(args.compare))
    for name in ("command", "compare"):
        if name in runs:
            wall(*runs[name])  # stores the program and its compilation
    times = {k: [] for k in runs}
    for _ in range(args.repeats):
        for k, run in runs.items():
            times[k].append(wall(*run))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{'':10} {'median s':>9} {'ratio':>6}  runs")
    for k, v in times.items():
        print(f"{k:10} {med[k]:9.3f} {med[k] / med['baseline']:6.2f}  " + " ".join(f"{t:.2f}" for t in v))
    print(f"(ratio: median / the baseline's median; load {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
