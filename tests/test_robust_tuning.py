"""Robust tuning (rotorjax.tuning.tune_robust): J over Monte Carlo samples of uncertain parameters.

References: numpy reductions written from the definitions (the mean, the max, CVaR as the
Rockafellar-Uryasev minimum over t, evaluated at every breakpoint); a python loop of single runs
(rotorjax.tuning.objective_terms on loops built with concrete parameter values) for the vmapped
per-sample losses; central differences of the robust loss for its gradient; the Jeffcott rotor's
physics (internal damping ci destabilises: the onset speed omega_n (1 + ce/ci) falls as ci grows, so
the worst samples of ci ~ U(40, 80) are at its upper end) for the robust design.
"""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from rotorjax import scenarios
from rotorjax.etd import ETDRK4
from rotorjax.params import set_params
from rotorjax.simulate import default_initial_state
from rotorjax.tuning import (Distribution, Objective, Risk, draw_samples, holdout_report, objective_terms,
                             parse_distribution, parse_risk, robust_loss, robust_value_and_grad, sample_terms,
                             tune_nominal, tune_robust)
from rotorjax.tuning._parameters import _log_layout


# ---- (1) the risk reductions against numpy ---------------------------------------------------------------
def _cvar_ru(losses, alpha):
    """CVaR by Rockafellar-Uryasev: min over t of t + sum max(L - t, 0) / ((1 - alpha) S); the function
    of t is convex and piecewise linear with breakpoints at the samples, so its minimum is at one."""
    losses = np.asarray(losses, float)
    m = (1 - alpha) * losses.size
    return min(t + np.sum(np.maximum(losses - t, 0.0)) / m for t in losses)


@pytest.mark.parametrize("losses", [
    [3.0, 1.0, 2.0, 5.0, 4.0],
    [0.3, 0.3, 0.1, 0.9, 0.2, 0.7, 0.5, 0.4, 0.6, 0.8, 0.05],
    np.random.default_rng(7).lognormal(size=37).tolist(),
])
def test_risk_reductions_against_numpy(losses):
    """mean, max and CVaR_alpha (at alphas whose (1 - alpha) S is whole and fractional) against numpy."""
    L = np.asarray(losses)
    assert float(Risk("mean").reduce(jnp.asarray(L))) == pytest.approx(np.mean(L), rel=1e-14)
    assert float(Risk("worst").reduce(jnp.asarray(L))) == np.max(L)
    for alpha in (0.0, 0.5, 0.6, 0.8, 0.9, 0.97):
        assert float(Risk("cvar", alpha).reduce(jnp.asarray(L))) == pytest.approx(_cvar_ru(L, alpha), rel=1e-12)
    # cvar:0 is the mean; the worst fifth of 5 losses is the max; the worst 2 of 5 their mean
    assert float(Risk("cvar", 0.8).reduce(jnp.asarray([3.0, 1.0, 2.0, 5.0, 4.0]))) == pytest.approx(5.0)
    assert float(Risk("cvar", 0.6).reduce(jnp.asarray([3.0, 1.0, 2.0, 5.0, 4.0]))) == pytest.approx(4.5)


def test_distribution_specs_and_draws():
    """U, N, LogU parsed and drawn (moments against the closed forms); bad specs refused in one line."""
    assert parse_distribution("U(40,80)") == Distribution("U", 40.0, 80.0)
    assert parse_distribution(" LogU( 1e-3 , 1e-1 ) ") == Distribution("LogU", 1e-3, 1e-1)
    unc = {"a": parse_distribution("U(40,80)"), "b": parse_distribution("N(60,5)"),
           "c": parse_distribution("LogU(1,100)")}
    s = draw_samples(unc, 20000, 3)
    assert s.shape == (20000, 3) and np.array_equal(s, draw_samples(unc, 20000, 3))
    assert np.all((s[:, 0] >= 40) & (s[:, 0] <= 80)) and abs(np.mean(s[:, 0]) - 60) < 0.5
    assert abs(np.std(s[:, 1]) - 5) < 0.15
    assert abs(np.mean(np.log(s[:, 2])) - math.log(10)) < 0.05  # log-uniform: log is U(0, ln 100)
    for bad in ("U(5,1)", "N(1,0)", "LogU(0,1)", "X(1,2)", "U(1)", "U(a,b)", "U(1,inf)"):
        with pytest.raises(ValueError) as e:
            parse_distribution(bad)
        assert "\n" not in str(e.value)
    for bad in ("foo", "cvar:1", "cvar:x", "worst:0.5"):
        with pytest.raises(ValueError):
            parse_risk(bad)
    assert parse_risk("cvar") == Risk("cvar", 0.9) and parse_risk("cvar:0.75") == Risk("cvar", 0.75)


# ---- (2) and (3): vmap vs a loop, gradient vs central differences -------------------------------------------
@pytest.fixture(scope="module")
def jeffcott():
    loop = scenarios.get("fig6.4").build("thesis_code", {})
    return loop, default_initial_state(loop.plant)


T = 0.5  # s: short runs (fig6.4 switches Gp on at t = 0 and Hp at 1 s: here J depends on dG, not on dH)
UNC = {"ci": Distribution("U", 40.0, 80.0), "phase": Distribution("U", 0.0, 6.283)}


def test_sampled_losses_equal_a_loop_of_single_runs(jeffcott):
    """sample_terms (one vmap over the samples, two operating points) = objective_terms per sample."""
    loop, x0 = jeffcott
    loops = [set_params(loop, {"omega": 45.0}), set_params(loop, {"omega": 50.0})]
    samples = draw_samples(UNC, 4, 0)
    values = {"dG": 7000.0, "dH": 300.0}
    layout, theta = _log_layout(values)
    obj = Objective()
    terms = sample_terms(theta, loops, layout, jnp.asarray(x0), T, ETDRK4(), obj, tuple(UNC), jnp.asarray(samples))
    for s, row in enumerate(samples):
        single = [objective_terms(set_params(lp, {**values, "ci": row[0], "phase": row[1]}), x0, T, ETDRK4(), obj)
                  for lp in loops]
        for key in ("total", "displacement", "effort", "penalty", "touchdown"):
            ref = np.mean([float(t[key]) for t in single])
            assert float(terms[key][s]) == pytest.approx(ref, rel=1e-10, abs=1e-14), (key, s)


@pytest.mark.parametrize("risk", [Risk("mean"), Risk("worst"), Risk("cvar", 0.5)])
def test_robust_gradient_vs_central_differences(jeffcott, risk):
    """d(risk)/d(log dG, log dH) against central differences of the vmapped forward loss (1e-5 relative),
    over 1.5 s, so that Hp (on at 1 s) and with it dH act."""
    loop, x0 = jeffcott
    samples = jnp.asarray(draw_samples(UNC, 4, 1))
    layout, theta = _log_layout({"dG": 7000.0, "dH": 300.0})
    args = ([loop], layout, jnp.asarray(x0), 1.5, ETDRK4(), Objective(), tuple(UNC), samples, risk)
    (value, _), grad = robust_value_and_grad(theta, *args)
    assert float(value) == pytest.approx(float(robust_loss(theta, *args)[0]), rel=1e-12)
    h = 1e-5
    for i in range(theta.size):
        e = jnp.zeros_like(theta).at[i].set(h)
        fd = (float(robust_loss(theta + e, *args)[0]) - float(robust_loss(theta - e, *args)[0])) / (2 * h)
        assert abs(fd) > 1e-6 and float(grad[i]) == pytest.approx(fd, rel=1e-5), (str(risk), i)


# ---- (4) physics: the worst case of uncertain internal damping --------------------------------------------
def test_worst_case_tuning_over_internal_damping(jeffcott):
    """Jeffcott rotor at 50 rad/s (above the onset of ci = 80, below that of ci = 40, without ADR),
    ci ~ U(40, 80): with the starting gains J grows with ci and the worst training sample is the one
    with the largest ci (internal damping destabilises). Gains tuned for that worst case have, on
    held-out samples, a worst J no larger than the gains tuned at the nominal ci = 60 (the worst
    case generalises: it sits at the end of the interval), and a worst amplitude no larger than the
    starting gains'. (Against the nominal design's amplitude no order is claimed: J weighs current
    against displacement, and the worst-case design buys its lower worst J with less current.)"""
    loop, x0 = jeffcott
    unc = {"ci": Distribution("U", 40.0, 80.0)}
    common = dict(x0=x0, t_end=2.0, steps=20, learning_rate=0.2)
    robust = tune_robust(loop, unc, risk=Risk("worst"), samples=6, seed=0, **common)
    nominal = tune_nominal(loop, unc, **common)
    ci = robust.samples[:, 0]
    assert ci[np.argmax(robust.losses_initial)] == np.max(ci)
    assert np.all(np.diff(robust.losses_initial[np.argsort(ci)]) > 0)
    held = draw_samples(unc, 12, 1)
    rep = {k: holdout_report(loop, v, unc, held, x0, 2.0) for k, v in
           (("initial", robust.initial), ("nominal", nominal.tuned), ("robust", robust.tuned))}
    for r in rep.values():
        assert r["undetermined"] == 0 and r["amplitude"]["defined"] == 12 and r["unstable"] == 0
    assert rep["robust"]["loss"]["max"] <= rep["nominal"]["loss"]["max"]
    assert rep["robust"]["amplitude"]["max"] <= rep["initial"]["amplitude"]["max"]


# ---- (5) the command line -----------------------------------------------------------------------------------
def test_cli_robust_json_and_plot(tmp_path):
    """The command in its own process (``python -m rotorjax``): inside a long-tier worker that has run
    other tests, XLA's CPU compiler has crashed (segmentation fault) compiling this program, while the
    same command passes in a fresh process; the test checks the command, not that worker's state."""
    import os
    import subprocess
    import sys

    png = tmp_path / "robust.png"
    argv = ["tune", "jeffcott", "--preset", "thesis_code", "--omega", "50", "--t-end", "0.5", "--steps", "2",
            "--robust", "--uncertain", "ci=U(40,80)", "--risk", "cvar:0.5", "--samples", "3", "--holdout", "4",
            "--sample-seed", "2", "--allow-short", "--json", "--plot", str(png)]
    proc = subprocess.run([sys.executable, "-m", "rotorjax", *argv], capture_output=True, text=True,
                          env={**os.environ, "ROTORJAX_NO_CACHE": "1"}, timeout=900)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out["gains"]) == {"initial", "nominal", "robust"}
    assert out["gains"]["initial"] == {"dG": 5000.0, "dH": 500.0}
    assert out["risk"] == "cvar:0.5" and out["uncertain"] == {"ci": "U(40,80)"} and out["holdout_seed"] == 3
    for k in ("initial", "nominal", "robust"):
        r = out["holdout_report"][k]
        assert r["runs"] == 4 and len(r["amplitude_runs"]) == 4
        assert set(r["amplitude"]) == {"q5", "q50", "q95", "max", "defined"}
        assert {"peak_current", "growth_rate", "unstable", "touchdown"} <= set(r)
    assert len(out["training"]["history"]) == 3 and png.stat().st_size > 0


def test_cli_robust_refusals(capsys):
    """Bad specs, unknown or tuned names, a bad risk or count: exit 2 with one line (before any run)."""
    from rotorjax.cli import main

    base = ["tune", "jeffcott", "--omega", "50", "--t-end", "0.5", "--steps", "1"]
    for extra, needle in ((["--robust", "--uncertain", "ci=U(5,1)"], "a < b"),
                          (["--robust", "--uncertain", "foo=U(1,2)"], "unknown parameter 'foo'"),
                          (["--robust", "--uncertain", "ci=U(40,80)", "--risk", "foo"], "risk"),
                          (["--robust", "--uncertain", "ci=U(40,80)", "--samples", "0"], "--samples"),
                          (["--robust", "--uncertain", "dG=U(1,2)"], "tuned"),
                          (["--robust"], "--uncertain"),
                          (["--uncertain", "ci=U(40,80)"], "need --robust")):
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and "\n" not in err, err
