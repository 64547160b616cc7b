"""The figures draw what the results hold: axis limits, labels and legends against the data
the test itself built (known signals, a known verdict grid), and one real run's figure."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rotorjax import plotting  # noqa: E402
from rotorjax.controllers.adr import ADRState  # noqa: E402


@pytest.fixture
def kept(monkeypatch):
    """The figures a plot function makes stay open (it closes them otherwise), to be inspected."""
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda *a: None)
    yield
    close("all")


def _png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def _whirling_run(amplitude=17e-6, rate=0.27, t_end=5.0, n=2001, clearance=1.25e-3):
    """A forward-whirling orbit r(t) = amplitude exp(rate (t - t_end)) at 30 rad/s (its largest
    radius ``amplitude`` at ``t_end``), as a run's saved series, with ADR gains Gp(t) = t I."""
    ts = np.linspace(0.0, t_end, n)
    r = amplitude * np.exp(rate * (ts - t_end))
    disp = np.stack([r * np.cos(30 * ts), r * np.sin(30 * ts)], axis=1)
    gains = ADRState(Gp=ts[:, None, None] * np.eye(2), Hp=np.zeros((n, 2, 3)))
    return SimpleNamespace(ts=ts, valid=np.ones(n, bool), displacements=disp, stopped=False,
                           metrics=SimpleNamespace(t_final=t_end), labels=("x", "y"), controller_states=gains)


def test_time_plot_is_scaled_to_the_data_not_the_gap(tmp_path, kept):
    """Micrometre motion under a millimetre gap: the y-limits hold the largest sample and are
    within 2x of it; the gap is a line (named off scale); the gains panel draws Gp's entries;
    the orbit has equal axes."""
    res = _whirling_run()
    path = tmp_path / "t.png"
    plotting.plot_time_series(res, "whirl", str(path), clearance=1.25e-3)
    assert _png(path)
    fig = plt.gcf()
    disp_ax = next(a for a in fig.axes if a.get_ylabel().startswith("displacement"))
    assert disp_ax.get_ylabel() == "displacement [um]"
    peak_um = float(np.max(np.abs(res.displacements))) * 1e6
    lo, hi = disp_ax.get_ylim()
    assert hi >= peak_um and -lo >= peak_um
    assert hi <= 2 * peak_um
    labels = [h.get_label() for h in disp_ax.get_legend().legend_handles]
    assert "air gap +-1.25 mm (off scale)" in labels
    gain_ax = next(a for a in fig.axes if a.get_ylabel().startswith("adaptive gains"))
    lines = {ln.get_label(): ln for ln in gain_ax.get_lines()}
    assert {"Gp[0, 0]", "Gp[1, 1]", "Gp[0, 1]", "Gp[1, 0]"} <= set(lines)
    np.testing.assert_allclose(lines["Gp[0, 0]"].get_ydata(), res.ts)
    orbit = next(a for a in fig.axes if a.get_xlabel() == "x [um]")
    assert orbit.get_aspect() == 1.0
    assert orbit.get_ylabel() == "y [um]"


def test_time_plot_draws_the_clearance_circle_in_range(tmp_path, kept):
    """An orbit reaching 80 % of the clearance: the time plot's gap line is in range and the orbit
    holds the clearance circle, its radius the clearance (mm)."""
    res = _whirling_run(amplitude=1.0e-3, rate=0.0)
    plotting.plot_time_series(res, "near the gap", str(tmp_path / "g.png"), clearance=1.25e-3)
    fig = plt.gcf()
    orbit = next(a for a in fig.axes if a.get_xlabel() == "x [mm]")
    circle = next(ln for ln in orbit.get_lines() if ln.get_label() == "clearance")
    np.testing.assert_allclose(np.hypot(circle.get_xdata(), circle.get_ydata()), 1.25)
    disp_ax = next(a for a in fig.axes if a.get_ylabel().startswith("displacement"))
    assert disp_ax.get_ylim()[1] >= 1.0
    assert "air gap +-1.25 mm" in [h.get_label() for h in disp_ax.get_legend().legend_handles]


def test_orbit_pairs_by_label():
    assert plotting.orbit_pairs(("x", "y")) == [(0, 1)]
    assert plotting.orbit_pairs(("x_p1", "x_p2", "y_p1", "y_p2")) == [(0, 2), (1, 3)]
    assert plotting.orbit_pairs(("shaft X", "shaft Y", "rim X", "rim Y")) == [(0, 1), (2, 3)]
    assert plotting.orbit_pairs(("axial",)) == []


def test_sweep_list_axis_is_categorical_and_the_legend_names_the_verdicts(tmp_path, kept):
    """``--dG 0,500,5000``: three evenly spaced categories labelled with the values; the verdict
    panel's legend lists exactly the verdicts in the grid."""
    grid = {"omega": np.array([100.0, 200.0, 300.0, 400.0]), "dG": np.array([0.0, 500.0, 5000.0])}
    verdict = np.array([["stable", "stable", "stable"], ["unstable", "stable", "stable"],
                        ["unstable", "undetermined", "stable"], ["unstable", "unstable", "stable"]])
    arrays = {"verdict": verdict, "final_amplitude": np.full(verdict.shape, 1e-5),
              "settling_time": np.full(verdict.shape, 0.5)}
    path = tmp_path / "s.png"
    plotting.plot_sweep(grid, arrays, [250.0], "grid", str(path))
    assert _png(path)
    axes = plt.gcf().axes
    v_ax = axes[0]
    assert [t.get_text() for t in v_ax.get_yticklabels()] == ["0", "500", "5000"]
    np.testing.assert_allclose(v_ax.get_yticks(), [0, 1, 2])
    assert "Omega, rad/s" == v_ax.get_xlabel()  # evenly spaced speeds stay a linear axis
    legend = [t.get_text() for t in v_ax.get_legend().get_texts()]
    assert sorted(legend) == ["stable", "undetermined", "unstable"]


def test_sweep_verdicts_from_flags(tmp_path, kept):
    """Without a ``verdict`` array the verdicts are named from the flags (one axis: a strip)."""
    arrays = {"unstable": np.array([False, True, False]), "determined": np.array([True, True, False]),
              "final_amplitude": np.zeros(3), "settling_time": np.zeros(3)}
    plotting.plot_sweep({"omega": np.array([1.0, 2.0, 3.0])}, arrays, None, "flags", str(tmp_path / "f.png"))
    legend = [t.get_text() for t in plt.gcf().axes[0].get_legend().get_texts()]
    assert legend == ["stable", "unstable", "undetermined"]


def test_stability_map_axis_has_the_parameter_unit(tmp_path, kept):
    from rotorjax.plants._flexhub_table import PARAMETERS

    unit = next(p.unit for p in PARAMETERS if p.name == "cH")
    omegas, values = np.linspace(0, 100, 5), np.linspace(0, 10, 4)
    plotting.plot_stability_map(omegas, values, np.zeros((5, 4)), [[] for _ in values], "cH", "map",
                                str(tmp_path / "m.png"), unit)
    assert plt.gcf().axes[0].get_ylabel() == f"cH, {unit}" == "cH, N s/m"


def _campbell(log_decrements):
    speeds = np.linspace(0.0, 100.0, 6)
    f = np.stack([50 + 0.2 * speeds, 50 - 0.2 * speeds], axis=1)
    whirl = np.array([["forward", "backward"]] * 6)
    crit = (SimpleNamespace(speed=62.5, frequency=62.5),)
    return SimpleNamespace(speeds=speeds, frequencies=f, log_decrements=log_decrements, whirl=whirl,
                           harmonics=(1.0,), critical_speeds=crit)


def test_campbell_legend_names_both_whirls_and_colours_only_varying_damping(tmp_path, kept):
    plotting.plot_campbell(_campbell(np.zeros((6, 2))), "undamped", str(tmp_path / "c0.png"))
    fig = plt.gcf()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert {"forward whirl", "backward whirl", "1x spin", "critical speed"} <= set(legend)
    assert "log decrement 0 throughout" in legend
    assert len(fig.axes) == 1  # no colour bar for one damping
    plt.close("all")
    ld = np.stack([np.linspace(0.1, -0.1, 6), np.full(6, 0.2)], axis=1)
    plotting.plot_campbell(_campbell(ld), "damped", str(tmp_path / "c1.png"))
    fig = plt.gcf()
    assert len(fig.axes) == 2  # the colour bar
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert {"forward whirl", "backward whirl"} <= set(legend)


def test_time_plot_of_a_real_adr_run(tmp_path, kept):
    """A real adaptive run of the Jeffcott rotor: the figure's gains panel draws the run's own Gp
    samples, and its displacement limits hold the run's largest displacement."""
    import rotorjax
    from rotorjax import ADR, ClosedLoop, JeffcottPlant

    p = JeffcottPlant()
    C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])  # the pseudo-output of tests/test_adr.py
    res = rotorjax.simulate(ClosedLoop(p, ADR(CG=C, CH=C, dG=5000.0)), None, 0.5)
    path = tmp_path / "real.png"
    plotting.plot_time_series(res, "jeffcott", str(path), clearance=float(p.clearance))
    assert _png(path)
    fig = plt.gcf()
    disp_ax = next(a for a in fig.axes if a.get_ylabel().startswith("displacement"))
    scale = 1e3 if disp_ax.get_ylabel().endswith("[mm]") else 1e6
    peak = float(np.max(np.abs(np.asarray(res.displacements)[np.asarray(res.valid)]))) * scale
    assert peak <= disp_ax.get_ylim()[1] <= 2 * peak
    gain_ax = next(a for a in fig.axes if a.get_ylabel().startswith("adaptive gains"))
    line = next(ln for ln in gain_ax.get_lines() if ln.get_label() == "Gp[0, 0]")
    valid = np.asarray(res.valid)
    np.testing.assert_allclose(line.get_ydata(), np.asarray(res.controller_states.Gp)[valid, 0, 0])
