"""Stability maps: rotorjax's batched eigenvalues vs numpy and python-control, per plant.

For each plant (non-adaptive loop of the model's default preset) over N speeds:

- rotorjax ``max_real_part`` (matrices built and eigenvalues taken in one compiled call);
- numpy ``eigvals`` on the stacked matrices (ONE batched LAPACK call: the roofline);
- a per-speed Python loop as a script would write it: A(Omega) = A0 + Omega A1 in numpy
  (the loop matrices are affine in Omega; checked below), then ``numpy.linalg.eigvals``;
- the same loop with python-control (``control.ss(A, B, C, 0).poles()``), if installed;
- the onset speed refined by rotorjax (Brent) to 1e-8 relative: evaluations spent, and
  its error against a numpy bisection to 1e-14.

Medians of 5 (loops: of 3), all measured in the same process.
Usage: python benchmarks/bench_stability.py [N]
"""

import platform
import sys

import jax
import numpy as np

import _timing
import rotorjax
from rotorjax import ClosedLoop, get_model

try:
    import control
except ImportError:  # optional (pip install -e ".[bench]")
    control = None

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
CASES = (("jeffcott", "thesis", (0.0, 200.0)), ("flexhub", "thesis", (0.0, 200.0)), ("flexshaft", "fe", (0.0, 400.0)))


def median_time(fn, repeats=5):
    return _timing.median_time(fn, repeats, warmup=True)


def max_re(A):
    return np.linalg.eigvals(A).real.max()


print(f"machine: {platform.machine()} {platform.processor()}, {jax.devices()[0].platform}, "
      f"{len(jax.devices())} device(s), jax {jax.__version__}, numpy {np.__version__}"
      + (f", python-control {control.__version__}" if control else ", python-control not installed"))
print(f"stability maps over N = {N} speeds (times per map; ratios = baseline time / rotorjax time)")
for model, preset, (w0, w1) in CASES:
    spec = get_model(model)
    loop = ClosedLoop(spec.make_plant(preset))
    ws = np.linspace(w0, w1, N)
    A0, A1, A2 = (np.asarray(rotorjax.closed_loop_matrices(loop, [w]))[0] for w in (0.0, 1.0, 2.0))
    A1 = A1 - A0
    assert np.allclose(A0 + 2.0 * A1, A2, rtol=1e-12, atol=1e-9 * np.abs(A2).max()), "not affine in Omega"
    B = np.asarray(loop.plant.linearise()[1])
    n = A0.shape[0]
    C = np.eye(n)[:1]  # any output: the poles do not depend on it

    t_rj = median_time(lambda: rotorjax.max_real_part(loop, ws))
    mats = np.asarray(rotorjax.closed_loop_matrices(loop, ws))
    t_np_batch = median_time(lambda: np.linalg.eigvals(mats).real.max(axis=1))
    t_np_loop = median_time(lambda: [max_re(A0 + w * A1) for w in ws], repeats=3)
    g_rj = np.asarray(rotorjax.max_real_part(loop, ws))
    g_np = np.linalg.eigvals(mats).real.max(axis=1)
    agree = np.max(np.abs(g_rj - g_np)) / max(1.0, np.max(np.abs(g_np)))
    print(f"{model} ({preset}, {n} states):")
    print(f"  rotorjax max_real_part         {t_rj * 1e3:9.1f} ms  ({t_rj / N * 1e6:.2f} us/speed; max |diff| vs numpy {agree:.1e})")
    print(f"  numpy eigvals, one batch       {t_np_batch * 1e3:9.1f} ms  (rotorjax throughput {t_np_batch / t_rj:.2f} x of it)")
    print(f"  numpy per-speed loop           {t_np_loop * 1e3:9.1f} ms  (rotorjax {t_np_loop / t_rj:.1f} x faster)")
    if control is not None:
        n_c = min(N, 2000)
        t_c = median_time(lambda: [control.ss(A0 + w * A1, B, C, 0).poles().real.max() for w in ws[:n_c]],
                          repeats=3) * N / n_c
        print(f"  python-control per-speed loop  {t_c * 1e3:9.1f} ms  (rotorjax {t_c / t_rj:.1f} x faster; "
              f"timed on {n_c} speeds)")
    on = rotorjax.onset_speeds(loop, np.linspace(w0, w1, 41))
    if on.speeds:
        w_on, k = on.speeds[0], on.evaluations[0]
        lo, hi = [(a, b) for a, b in zip(np.linspace(w0, w1, 41)[:-1], np.linspace(w0, w1, 41)[1:])
                  if a <= w_on <= b][0]
        flo = max_re(A0 + lo * A1)
        while hi - lo > 1e-14 * hi:
            mid = 0.5 * (lo + hi)
            fm = max_re(A0 + mid * A1)
            lo, hi, flo = (mid, hi, fm) if np.sign(fm) == np.sign(flo) else (lo, mid, flo)
        print(f"  onset {w_on:.10g} rad/s in {k} eigen-evaluations (41-point bracket grid); "
              f"rel. error vs numpy bisection {abs(w_on - 0.5 * (lo + hi)) / w_on:.1e}")
    else:
        print("  no onset in the range")

# ---- a 2-D map: the hub over speed x cH, every row's onset refined (rotorjax.analysis.onset_map) ----
NW, NV = (int(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else (2001, 1000)
from rotorjax.analysis import onset_map  # noqa: E402
from rotorjax.params import set_params  # noqa: E402

hub = ClosedLoop(get_model("flexhub").make_plant("thesis"))
ws = np.linspace(0.0, 200.0, NW)
cs = np.linspace(1.0, 20.0, NV)
t_map = _timing.median_time(lambda: onset_map(hub, "cH", cs, ws).max_real, 3, warmup=True)
m = onset_map(hub, "cH", cs, ws)
per = max(1, 200_000 // NW)
stacks = [np.asarray(jax.vmap(lambda c: rotorjax.closed_loop_matrices(set_params(hub, {"cH": c}, validate=False), ws))(
    np.asarray(cs[i:i + per]))) for i in range(0, NV, per)]  # the same matrices, built once (not timed)
t_np_map = _timing.median_time(lambda: [np.linalg.eigvals(s).real.max(axis=-1) for s in stacks], 3)
g_np = np.concatenate([np.linalg.eigvals(s).real.max(axis=-1) for s in stacks], axis=0).T
n_on = sum(len(o) for o in m.onsets)
print(f"map flexhub (thesis) over {NW} speeds x {NV} values of cH ({NW * NV} matrices):")
print(f"  rotorjax onset_map (grid + all {n_on} onsets refined to 1e-8) {t_map:8.2f} s")
print(f"  numpy eigvals of the same matrices, batched            {t_np_map:8.2f} s  "
      f"(rotorjax / numpy throughput {t_np_map / t_map:.2f} x; max |diff| {np.max(np.abs(m.max_real - g_np)):.1e} 1/s)")
