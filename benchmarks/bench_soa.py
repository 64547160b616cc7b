"""The fused-step experiment: the Jeffcott sweep of ``bench_sweep.py`` (fig6.3 ADR, 5 s runs,
omega x dG = 30:70 x 0:10000) with the library's step loop against a batch-minor evaluation of
the same step (``benchmarks/_soa.py``: every per-run value a row over the runs, the small products
unrolled into multiply-adds), under XLA:CPU with and without its multi-output fusion option.

Each configuration runs in its own process (XLA reads its options once per process), one after
the other on the same machine, with both cores as devices and the library's
:data:`rotorjax.sweep.LOOP_FLAGS`: the library's step; the same with XLA:CPU's multi-output
fusion; the batch-minor step with it. Each gives the first call (compilation included), the
median of the next calls and its metrics, compared with the library's (largest relative
difference of the growth rates and final amplitudes, the unstable count). Ratios are against
the library's step, measured in the same run. The library does not set the multi-output option:
in jaxlib 0.10.2 it aborts XLA (a failed CHECK in ``symbolic_map.cc``) compiling the flexible
shaft's FE assembly, so a process that builds that model could not run with it.

Usage: python benchmarks/bench_soa.py [N] [--all]   (--all: also the batch-minor step without
the multi-output option, which is slow)
"""

import json
import os
import platform
import subprocess
import sys
import tempfile

from rotorjax.sweep import LOOP_FLAGS

ARGS = [a for a in sys.argv[1:] if not a.startswith("--")]
N = int(ARGS[0]) if ARGS else 10000
LOOP = LOOP_FLAGS[0].split("=", 1)[1]  # the library's small-while-loop hoisting
MOF = "xla_cpu_use_multi_output_fusion=true"  # XLA:CPU's multi-output fusion, off by default
REPEATS = 3


def child(step: str, out: str) -> None:
    import time

    from rotorjax.sweep import use_cpu_cores

    use_cpu_cores()
    import jax
    import numpy as np

    import rotorjax
    import rotorjax.etd as etd
    from rotorjax import get_model, scenarios

    if step == "soa":
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import _soa

        etd._bin_scan = _soa.scan
    loop = scenarios.get("fig6.3").build("thesis")
    n = max(2, int(round(N**0.5)))
    grid = {"omega": np.linspace(30.0, 70.0, n), "dG": np.linspace(0.0, 10000.0, n) * get_model("jeffcott").adr_scale("dG")}

    def go():
        return rotorjax.sweep(loop, grid, t_end=5.0, settings=rotorjax.ETDRK4()).metrics

    t = time.perf_counter()
    m = jax.block_until_ready(go())
    first = time.perf_counter() - t
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        m = jax.block_until_ready(go())
        times.append(time.perf_counter() - t)
    np.savez(out, growth=np.asarray(m.growth_rate), amp=np.asarray(m.final_amplitude),
             unstable=np.asarray(m.unstable))
    print(json.dumps({"first": first, "median": float(np.median(times)),
                      "runs": n * n, "flags": os.environ.get("XLA_FLAGS", "")}))


def main() -> None:
    import numpy as np

    configs = [("library", "library", [LOOP]), ("library, multi-output fusion", "library", [LOOP, MOF]),
               ("batch-minor, multi-output fusion", "soa", [LOOP, MOF])]
    if "--all" in sys.argv:
        configs.append(("batch-minor", "soa", [LOOP]))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, step, options in configs:
            env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
            env["XLA_FLAGS"] = "--xla_backend_extra_options=" + ",".join(options)
            env["ROTORJAX_NO_CACHE"] = "1"
            out = os.path.join(tmp, f"{len(results)}.npz")
            proc = subprocess.run([sys.executable, os.path.abspath(__file__), str(N), "--child", step, out],
                                  capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                sys.exit(f"{name}: the child process failed:\n{proc.stderr[-3000:]}")
            results[name] = (json.loads(proc.stdout.strip().splitlines()[-1]), dict(np.load(out)))
            print(f"  done: {name}", file=sys.stderr, flush=True)

    base_t, base_m = results["library"]
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, {platform.processor() or platform.platform()}")
    print(f"Jeffcott fig6.3 ADR, 5.0 s runs, {base_t['runs']} runs, both cores as devices, medians of {REPEATS}:")
    for name, (t, m) in results.items():
        fin = np.isfinite(base_m["growth"]) & np.isfinite(m["growth"])
        rel_g = np.max(np.abs(m["growth"][fin] - base_m["growth"][fin]) / np.maximum(np.abs(base_m["growth"][fin]), 1e-12))
        fa = np.isfinite(base_m["amp"]) & np.isfinite(m["amp"])
        rel_a = np.max(np.abs(m["amp"][fa] - base_m["amp"][fa]) / np.maximum(np.abs(base_m["amp"][fa]), 1e-300))
        print(f"  {name:34s} {t['median']:7.2f} s  ({base_t['median'] / t['median']:.2f} x library), "
              f"compile+first {t['first']:6.1f} s, "
              f"{int(np.sum(m['unstable']))} unstable, metrics within {max(rel_g, rel_a):.1e}")


if __name__ == "__main__":
    if "--child" in sys.argv:
        i = sys.argv.index("--child")
        child(sys.argv[i + 1], sys.argv[i + 2])
    else:
        main()
