"""The control current of a run: the series evaluated on the saved states, the coils' limit, the
``sync_current`` of a sweep's grid points, and the current panel of the time plot.

References (independent of the code under test):
- the control law written out from the thesis (Eq. 5.7, 5.11-5.13, 5.19): the Jeffcott rotor's
  coil control current per axis is ``i = Kp x + Kd x' + m u / Ki`` with the ADR command
  ``u = Gp (CG q) + Hp phi_d``, ``CG = [I, I]``, ``phi_d = (sin w t, cos w t, 1)``;
- the synchronous steady state of the PD loop (no ADR) on paper: in ``z = x + i y`` the forward
  whirl ``z = Z e^{i w t}`` makes the internal damping vanish (``z' - i w z = 0``), so
  ``-m w^2 Z = (Kx + Ki Kp) Z + i w Ki Kd Z + w^2 u`` and the current phasor is
  ``(Kp + i w Kd) Z``: amplitude ``|Kp + i w Kd| |Z|``;
- the coil pairs' limit from the bearing's definition: both coil currents ``IB +- i`` in
  ``[0, i_max]`` allow ``|i| <= min(IB, i_max - IB)``.
"""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import rotorjax as rj  # noqa: E402
from rotorjax import plotting  # noqa: E402
from rotorjax.metrics import (ControlCurrents, control_current_limit, control_currents,  # noqa: E402
                              sync_current)

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])  # CG = CH = [I, I] (Eq. 5.15/5.18)


@pytest.fixture
def kept(monkeypatch):
    """The figures a plot function makes stay open (it closes them otherwise), to be inspected."""
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda *a: None)
    yield
    close("all")


def _numpy_current(p, ts, q, Gp, Hp):
    """Eq. 5.7 + 5.11-5.13 + 5.19 in numpy: (N, 2) control current per axis, A."""
    m, Ki, Kp, Kd, w = (float(getattr(p, n)) for n in ("m", "Ki", "Kp", "Kd", "omega"))
    out = np.empty((ts.size, 2))
    for k, t in enumerate(ts):
        phi = np.array([np.sin(w * t), np.cos(w * t), 1.0])
        u = Gp[k] @ (C @ q[k]) + Hp[k] @ phi  # ADR command, m/s^2
        out[k] = Kp * q[k, :2] + Kd * q[k, 2:4] + m * u / Ki
    return out


def test_current_series_equals_the_control_law_written_out(sim):
    """An adaptive run (Gp and Hp both moving): the series on the saved states against the numpy
    law, 1e-12 of its scale; the bias 1 A and no coil limit on the linear bearing."""
    p = rj.JeffcottPlant(omega=30.0, u=2e-3)
    loop = rj.ClosedLoop(p, rj.ADR(CG=C, CH=C, dG=5000.0, dH=500.0))
    x0 = np.array([0.5e-3, -1.2e-3, 0, 0])
    sol = sim(loop, x0, 0.5, rj.SolverSettings(allow_short=True))
    cur = control_currents(loop, sol)
    Gp, Hp = np.asarray(sol.controller_states.Gp), np.asarray(sol.controller_states.Hp)
    assert np.ptp(Gp) > 0 and np.ptp(Hp) > 0
    ref = _numpy_current(p, np.asarray(sol.ts), np.asarray(sol.states), Gp, Hp)
    assert cur.currents.shape == ref.shape and cur.labels == ("x", "y")
    np.testing.assert_allclose(cur.currents, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert cur.bias == 1.0 and cur.limit is None


def test_coil_limit_from_the_bearing_definition():
    """min(IB, i_max - IB) with the nonlinear bearing (IB = 1 A): 0.5 A at i_max = 1.5 A, IB at
    i_max = inf; None for the linear bearing (no coils)."""
    assert control_current_limit(rj.JeffcottPlant(bearing="nonlinear", i_max=1.5)) == pytest.approx(0.5)
    assert control_current_limit(rj.JeffcottPlant(bearing="nonlinear")) == pytest.approx(1.0)
    assert control_current_limit(rj.JeffcottPlant()) is None


def test_no_saved_states_no_current():
    """A solution without saved states (fixed-step, sampled-data) has no current series: a
    one-line ValueError, and sync_current None."""
    p = rj.JeffcottPlant(omega=20.0, u=1e-3)
    loop = rj.ClosedLoop(p)
    sol = rj.ETDRK4(dt=1e-3).run(loop, np.zeros(4), 0.1, save_series=True)
    with pytest.raises(ValueError, match="saved no plant and controller states"):
        control_currents(loop, sol)
    assert sync_current(loop, sol) is None


def _closed_form_current(p, w, u):
    m, Kx, Ki, Kp, Kd = (float(getattr(p, n)) for n in ("m", "Kx", "Ki", "Kp", "Kd"))
    Z = w**2 * u / (-m * w**2 - Kx - Ki * Kp - 1j * w * Ki * Kd)
    return abs(Kp + 1j * w * Kd) * abs(Z)


def test_sweep_sync_current_equals_simulate_and_the_closed_form():
    """PD loop at Omega = 20 rad/s (below the onset, 45 rad/s) from rest, 5 s: the sweep's
    sync_current (ETDRK4, the current sampled in the batched program) equals simulate's (diffrax,
    the law on the saved states) to 1e-5 and the closed form to 1e-4; a point whose imbalance
    drives the rotor into the gap has none (NaN in the sweep, None from simulate)."""
    w, t_end = 20.0, 5.0
    p = rj.JeffcottPlant(omega=w, u=1e-3)
    loop = rj.ClosedLoop(p)
    res = rj.sweep(loop, {"omega": [w], "u": [1e-3, 5e-2]}, np.zeros(4), t_end, rj.ETDRK4(dt=5e-4),
                   sync_current=True)
    swept = np.asarray(res.outputs["sync_current"])
    assert swept.shape == (1, 2)
    assert res.metrics.status_name.tolist() == [["ok", "reached_gap"]]
    sim_ok = sync_current(loop, rj.simulate(loop, np.zeros(4), t_end))
    closed = _closed_form_current(p, w, 1e-3)
    np.testing.assert_allclose(swept[0, 0], sim_ok, rtol=1e-5)
    np.testing.assert_allclose(swept[0, 0], closed, rtol=1e-4)
    np.testing.assert_allclose(sim_ok, closed, rtol=1e-4)
    assert np.isnan(swept[0, 1])
    big = rj.ClosedLoop(rj.JeffcottPlant(omega=w, u=5e-2))
    assert sync_current(big, rj.simulate(big, np.zeros(4), t_end)) is None


def _currents(n=801, t_end=2.0):
    ts = np.linspace(0.0, t_end, n)
    cur = np.stack([0.3 * np.cos(20 * ts), 0.3 * np.sin(20 * ts)], axis=1)
    return ControlCurrents(ts=ts, currents=cur, valid=np.ones(n, bool), labels=("x", "y"), bias=1.0, limit=0.5)


def _run_of(currents):
    ts = currents.ts
    disp = 1e-5 * np.exp(-ts)[:, None] * np.stack([np.cos(20 * ts), np.sin(20 * ts)], axis=1)
    return SimpleNamespace(ts=ts, valid=np.ones(ts.size, bool), displacements=disp, stopped=False,
                           metrics=SimpleNamespace(t_final=ts[-1]), labels=("x", "y"), controller_states=None)


def test_time_plot_has_the_current_panel(tmp_path, kept):
    """The panel draws the given currents per axis, the bias and the coil limit as lines: the
    limit (within 3x of the 0.3 A peak) in range, the bias (over 3x) named off scale."""
    cur = _currents()
    plotting.plot_time_series(_run_of(cur), "currents", str(tmp_path / "c.png"), clearance=2e-3,
                              currents=cur)
    fig = plt.gcf()
    ax = next(a for a in fig.axes if a.get_ylabel() == "control current [A]")
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_allclose(lines["axis x"].get_ydata(), cur.currents[:, 0])
    np.testing.assert_allclose(lines["axis y"].get_ydata(), cur.currents[:, 1])
    assert {"bias current +-1 A (off scale)", "coil limit +-0.5 A"} <= set(lines)
    np.testing.assert_allclose(lines["coil limit +-0.5 A"].get_ydata(), [0.5, 0.5])
    lo, hi = ax.get_ylim()
    assert 0.5 <= hi < 1.0 and 0.5 <= -lo < 1.0
    assert fig.axes.index(ax) == 2  # under the displacement panels, no gains panel


def test_time_plot_without_currents_says_so(tmp_path, kept):
    """No currents: no panel, the reason written on the figure."""
    run = _run_of(_currents())
    plotting.plot_time_series(run, "sampled", str(tmp_path / "n.png"), clearance=2e-3,
                              currents_note="the run saved no plant and controller states")
    fig = plt.gcf()
    assert not any(a.get_ylabel() == "control current [A]" for a in fig.axes)
    assert any(t.get_text().startswith("control current not drawn: the run saved no plant") for t in fig.texts)


def test_cli_sweep_json_and_sampled_plot(tmp_path, capsys, kept):
    """``sweep --json`` gives sync_current per point (null at the gap), equal to ``simulate``'s
    JSON for the same point; ``simulate --mode sampled --plot`` draws no current panel and says why."""
    import json

    from rotorjax.cli import main

    code = main(["sweep", "jeffcott", "--omega", "20", "--imbalance", "1e-3,5e-2", "--t-end", "2", "--x0", "0,0",
                 "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["status"] == [["ok", "reached_gap"]]
    assert d["sync_current"][0][1] is None and d["sync_current"][0][0] > 0
    code = main(["simulate", "jeffcott", "--omega", "20", "--imbalance", "1e-3", "--t-end", "2", "--x0", "0,0",
                 "--json"])
    s = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(d["sync_current"][0][0], s["sync_current"], rtol=1e-5)
    code = main(["simulate", "jeffcott", "--omega", "20", "--imbalance", "1e-3", "--t-end", "1", "--mode", "sampled",
                 "--plot", str(tmp_path / "s.png")])
    capsys.readouterr()
    fig = plt.gcf()
    assert code == 0 and not any(a.get_ylabel() == "control current [A]" for a in fig.axes)
    assert any("control current not drawn" in t.get_text() for t in fig.texts)
