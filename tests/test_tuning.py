"""Gradient-based tuning: jax.grad through ETDRK4 vs central differences; tuned gains checked
by an independent forward simulation (adaptive diffrax)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rotorjax
from rotorjax import scenarios
from rotorjax.tuning import D_REF, _loss, tune

T = 1.0


def _loop():
    return scenarios.get("fig6.4").build("thesis_code", t_on_H=0.0)


def test_gradient_vs_central_difference():
    loop = _loop()
    x0 = rotorjax.default_initial_state(loop.plant)
    names = ("dG", "dH")
    theta = jnp.log(jnp.asarray([5000.0, 500.0]))
    f = jax.jit(_loss, static_argnums=(2, 4, 5))
    g = jax.jit(jax.grad(_loss), static_argnums=(2, 4, 5))(theta, [loop], names, x0, T, rotorjax.ETDRK4())
    for i in range(2):
        h = 1e-4
        e = jnp.zeros(2).at[i].set(h)
        fd = (f(theta + e, [loop], names, x0, T, rotorjax.ETDRK4()) - f(theta - e, [loop], names, x0, T, rotorjax.ETDRK4())) / (2 * h)
        np.testing.assert_allclose(g[i], fd, rtol=1e-4)


def test_tune_lowers_the_loss_checked_by_diffrax(sim):
    loop = _loop()
    res = tune([loop], ("dG", "dH"), t_end=T, steps=6, learning_rate=0.3)
    assert res.loss_tuned < res.loss_initial

    def diffrax_cost(values):
        r = sim(rotorjax.set_params(loop, values), None, T, rotorjax.SolverSettings())
        return float(np.mean(np.sum(np.asarray(r.displacements) ** 2, axis=-1)) / D_REF**2)

    before, after = diffrax_cost(res.initial), diffrax_cost(res.tuned)
    np.testing.assert_allclose(before, res.loss_initial, rtol=1e-4)
    assert after < before


def test_tune_bad_input():
    loop = _loop()
    with pytest.raises(ValueError, match="unknown parameter"):
        tune([loop], ("nope",), steps=1)
    with pytest.raises(ValueError, match="must start positive"):
        tune([rotorjax.set_params(loop, {"dG": 0.0})], ("dG",), steps=1)
    with pytest.raises(ValueError, match="steps must be >= 1"):
        tune([loop], steps=0)


def test_cli_tune_json_units_and_errors(tmp_path, capsys):
    import json

    from rotorjax.cli import main

    rc = main(["tune", "jeffcott", "--preset", "thesis_code", "--omega", "45,50", "--steps", "2", "--t-end", "0.5",
               "--json", "--plot", str(tmp_path / "loss.png")])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["initial"] == {"dG": 5000.0, "dH": 500.0}
    assert set(out["tuned"]) == {"dG", "dH"} and len(out["loss_history"]) == 3
    assert (tmp_path / "loss.png").stat().st_size > 0
    # the tuned values are in simulate's units: simulate accepts them
    assert main(["simulate", "jeffcott", "--scenario", "fig6.4", "--preset", "thesis_code", "--t-end", "0.5",
                 "--dG", str(out["tuned"]["dG"]), "--dH", str(out["tuned"]["dH"])]) == 0
    capsys.readouterr()
    for argv, msg in ((["tune", "jeffcott", "--omega", "a,b"], "comma-separated"),
                      (["tune", "jeffcott", "--omega", "50", "--param", "m"], "--param"),
                      (["tune", "jeffcott", "--omega", "50", "--steps", "0"], "--steps"),
                      (["tune", "jeffcott", "--omega", "-5"], "omega")):
        assert main(argv) == 2
        assert msg in capsys.readouterr().err
