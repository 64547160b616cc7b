"""Undamped critical-speed map and level-1 stability (rotorjax.fem.ucs_map, level1) against closed forms.

References: the Jeffcott rotor (a point mass on a massless shaft on two springs, omega = sqrt(k_eff/m),
1/k_eff = 1/k_shaft + 1/(2k)); the pinned-pinned Euler-Bernoulli beam (omega_n = n^2 pi^2 sqrt(EI/(rho A
L^4))); the damped Jeffcott rotor with cross coupling q, whose forward mode goes unstable at q = c omega_n;
a central finite difference for the derivative of the map.
"""

import math

import jax
import numpy as np
import pytest

import rotorjax  # noqa: F401  (float64)
from rotorjax.fem import (STEEL, Bearing, Disk, Material, Rotor, ShaftSection, api_cross_coupling, level1,
                          ucs_critical_speeds, ucs_map)

L, D, M = 0.8, 0.02, 10.0
MASSLESS = Material(E=STEEL.E, G=STEEL.G, rho=0.0)


def jeffcott(k=1e6, c=0.0):
    """A 10 kg point mass at mid-span of a massless Euler-Bernoulli shaft on two springs k (damping c)."""
    return Rotor([ShaftSection(L / 2, D, n_elements=2), ShaftSection(L / 2, D, n_elements=2)], material=MASSLESS,
                 disks=[Disk(2, M)], bearings=[Bearing(0, k, k, c, c), Bearing(4, k, k, c, c)],
                 beam="euler-bernoulli")


def shaft_stiffness():
    return 48.0 * STEEL.E * (math.pi * D**4 / 64.0) / L**3


def test_jeffcott_map_is_the_closed_form():
    """omega(k) = sqrt(k_eff / m), 1/k_eff = 1/k_shaft + 1/(2k), to 1e-10 over 1e4..1e9 N/m."""
    k = np.logspace(4, 9, 11)
    m = ucs_map(jeffcott(), k, 1)
    ref = np.sqrt(1.0 / (1.0 / shaft_stiffness() + 1.0 / (2.0 * k)) / M)
    np.testing.assert_allclose(m.critical_speeds[:, 0], ref, rtol=1e-10)
    # the bearings' line (k = 1e6) crosses the curve at the closed form
    (x,) = m.intersections
    assert x.stiffness == 1e6 and x.speed == pytest.approx(np.sqrt(1 / (1 / shaft_stiffness() + 0.5e-6) / M), rel=1e-10)


def test_pinned_beam_limit():
    """A uniform steel beam (40 Euler-Bernoulli elements) on 1e13 N/m supports: the four lowest critical
    speeds are n^2 pi^2 sqrt(EI / (rho A L^4)) to 1e-5."""
    Lb, Db = 1.5, 0.05
    r = Rotor([ShaftSection(Lb, Db, n_elements=40)], material=STEEL, bearings=[Bearing(0, 1e6, 1e6), Bearing(40, 1e6, 1e6)],
              beam="euler-bernoulli")
    w = np.asarray(ucs_critical_speeds(r, [1e13], 4))[0]
    A, I = math.pi * Db**2 / 4, math.pi * Db**4 / 64
    ref = np.array([n * n * math.pi**2 * math.sqrt(STEEL.E * I / (STEEL.rho * A * Lb**4)) for n in range(1, 5)])
    np.testing.assert_allclose(w, ref, rtol=1e-5)


def test_map_is_differentiable():
    """d omega / dk of the Jeffcott map by jax.jacfwd against the closed form's derivative."""
    r = jeffcott()
    k = np.array([3e5, 2e6])
    J = jax.vmap(jax.grad(lambda kk: ucs_critical_speeds(r, kk[None], 1)[0, 0]))(k)
    ks = shaft_stiffness()
    keff = 1 / (1 / ks + 1 / (2 * k))
    ref = 0.5 / np.sqrt(keff * M) * keff**2 / (2 * k**2)
    np.testing.assert_allclose(np.asarray(J), ref, rtol=1e-8)


def test_table_crossing_solves_the_fixed_point():
    """A bearing table k_b(Omega) linear in speed: the crossing solves Omega = omega(k_b(Omega)) of the
    closed form (to 1e-10)."""
    from scipy.interpolate import make_interp_spline
    from scipy.optimize import brentq

    from rotorjax.fem import BearingTable

    ws, kk = [0.0, 2000.0], [2e5, 4e6]
    tck = []
    for c in ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx"):
        b = make_interp_spline(ws, kk if c in ("kxx", "kyy") else [0.0, 0.0], k=1)
        tck.append((b.t, b.c, b.k))
    r = jeffcott()
    r = Rotor(r.sections, material=MASSLESS, disks=r.disks, beam=r.beam,
              bearing_tables=[BearingTable(0, ws, tck), BearingTable(4, ws, tck)])
    m = ucs_map(r, np.logspace(5, 7, 8), 1, line_speeds=np.linspace(0.0, 2000.0, 21))
    kb = lambda w: np.interp(w, ws, kk)  # noqa: E731
    om = lambda w: np.sqrt(1 / (1 / shaft_stiffness() + 1 / (2 * kb(w))) / M)  # noqa: E731
    ref = brentq(lambda w: om(w) - w, 0.0, 2000.0, xtol=1e-13)
    assert len(m.intersections) == 1 and m.intersections[0].speed == pytest.approx(ref, rel=1e-10)


def test_level1_onset_is_c_omega():
    """Jeffcott rotor (a point mass: no gyroscopics) with a damper c at the disk: cross coupling q there gives
    m s^2 + c s + k_eff - i q = 0 for p = x + i y, so the forward mode is undamped at q0 = c omega_n,
    omega_n = sqrt(k_eff / m) exactly; the log decrement at q = 0 is that of zeta = c / (2 sqrt(k_eff m))."""
    k, c = 1e6, 40.0
    r = jeffcott(k)
    r = Rotor(r.sections, material=MASSLESS, disks=r.disks, beam=r.beam,
              bearings=list(r.bearings) + [Bearing(2, 0.0, 0.0, c, c)])
    keff = 1 / (1 / shaft_stiffness() + 1 / (2 * k))
    wn = math.sqrt(keff / M)
    q0 = c * wn
    res = level1(r, 0.0, np.linspace(0.0, 3 * q0, 7), 2, qa=q0 / 4)
    assert res.q0 == pytest.approx(q0, rel=1e-8)
    zeta = c / (2 * math.sqrt(keff * M))
    assert res.log_decrement[0] == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta**2), rel=1e-9)
    assert res.log_decrement[0] > 0 > res.log_decrement[-1]
    assert res.ratio == pytest.approx(4.0, rel=1e-8) and res.meets_level1 == (res.log_decrement_at_qa >= 0.1)
    beyond = level1(r, 0.0, [0.0, 0.5 * q0], 2)
    assert beyond.q0 is None and beyond.meets_level1 is None


def test_api_cross_coupling_units():
    """Q_A = B_c (P/Omega) / (D_c H_c) in SI base units equals API's US form P B_c 63 / (D_c H_c N)
    (hp, in, rpm -> klbf/in) converted: 1 MW at 10000 rpm, D_c 0.4 m, H_c 0.02 m."""
    P, N, Dc, Hc = 1e6, 10000.0, 0.4, 0.02
    q = api_cross_coupling(P, N * 2 * math.pi / 60, Dc, Hc)
    torque = P / (N * 2 * math.pi / 60)
    assert q == pytest.approx(3.0 * torque / (Dc * Hc), rel=1e-14)
    # the US form: 63 HP / N klbf in of torque -> klbf/in with D, H in inches
    hp, din, hin = P / 745.699872, Dc / 0.0254, Hc / 0.0254
    q_us = hp * 3.0 * 63.025 / (din * hin * N) * 4448.2216 / 0.0254
    assert q == pytest.approx(q_us, rel=1e-4)


@pytest.mark.parametrize("call, match", [
    (lambda: ucs_map(jeffcott(), [1e6, -1.0], 1), "stiffness"),
    (lambda: ucs_map(jeffcott(), [1e6, np.nan], 1), "stiffness"),
    (lambda: ucs_map(jeffcott(), [1e6], 0), "n_modes"),
    (lambda: ucs_map(jeffcott(), [1e6], 1, nodes=[99]), "out of range"),
    (lambda: ucs_map(Rotor([ShaftSection(1.0, 0.05)], material=STEEL), [1e6], 1), "no bearings"),
    (lambda: level1(jeffcott(), 0.0, [0.0, -1.0], 2), "q must"),
    (lambda: level1(jeffcott(), 0.0, [2.0, 1.0], 2), "increasing"),
    (lambda: level1(jeffcott(), 0.0, [0.0, 1.0], "nowhere"), "no node"),
    (lambda: level1(jeffcott(), math.inf, [0.0, 1.0], 2), "speed"),
    (lambda: api_cross_coupling(-1.0, 100.0, 0.3, 0.02), "power"),
])
def test_bad_input_is_one_line(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# --- the command line: `rotorjax ucs` and `rotorjax level1` -------------------------------------

_BEARINGS = """
[[bearing]]
node = 1
kxx = 2.0e5
kyy = 2.0e5
cxx = 40.0
cyy = 40.0
name = "bearing_left"

[[bearing]]
node = 11
kxx = 2.0e5
kyy = 2.0e5
cxx = 40.0
cyy = 40.0
name = "bearing_right"
"""


@pytest.fixture(scope="module")
def rotor_file(tmp_path_factory):
    """examples/two_disk_rotor.toml on two damped bearings (at the AMB nodes)."""
    import pathlib

    src = pathlib.Path(__file__).resolve().parents[1] / "examples" / "two_disk_rotor.toml"
    path = tmp_path_factory.mktemp("ucs") / "two_disk_on_bearings.toml"
    path.write_text(src.read_text() + _BEARINGS)
    return path


def test_cli_ucs_json_and_plot(rotor_file, tmp_path, capsys):
    """`rotorjax ucs --json`: the grid is geometric, the curves, lines and crossings are ucs_map's, and a
    constant bearing's crossings lie on the curves at its stiffness; --plot writes a PNG."""
    import json

    from rotorjax.cli import main
    from rotorjax.fem import load_rotor

    png = tmp_path / "ucs.png"
    assert main(["ucs", "--rotor", str(rotor_file), "--stiffness", "1e4:1e8:9", "--modes", "3", "--json",
                 "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["stiffness"], 10.0 ** np.arange(4.0, 8.5, 0.5), rtol=1e-12)
    m = ucs_map(load_rotor(rotor_file), np.geomspace(1e4, 1e8, 9), 3)
    np.testing.assert_allclose(np.array(out["critical_speeds"]).T, m.critical_speeds, rtol=1e-12)
    assert out["nodes"] == [1, 11]
    assert [ln["name"] for ln in out["bearing_lines"]] == ["bearing_left", "bearing_right"]
    assert all(np.allclose(ln["stiffness"], 2e5) for ln in out["bearing_lines"])
    assert [x["mode"] for x in out["crossings"]] == [0, 1, 2]
    at_kb = ucs_map(load_rotor(rotor_file), [2e5], 3).critical_speeds[0]
    for x in out["crossings"]:
        assert x["stiffness"] == 2e5
        assert x["speed"] == pytest.approx(at_kb[x["mode"]], rel=1e-12)
        assert x["speed_rpm"] == pytest.approx(x["speed"] * 30 / math.pi, rel=1e-12)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_level1_json_and_plot(rotor_file, tmp_path, capsys):
    """`rotorjax level1 --json` with machine data: q, log_dec, frequency, Q0, Q_A (L1.3) and the verdict are
    level1's and api_cross_coupling's; Q0/Q_A is their ratio; --plot writes a PNG."""
    import json

    from rotorjax.cli import main
    from rotorjax.fem import load_rotor

    png = tmp_path / "level1.png"
    assert main(["level1", "--rotor", str(rotor_file), "--speed", "300", "--station", "mid", "--q", "0:6000:7",
                 "--power", "400", "--impeller-diameter", "0.3", "--discharge-width", "0.02", "--json",
                 "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    qa = 3.0 * 400 / 300 / (0.3 * 0.02)
    assert out["qa"] == pytest.approx(qa, rel=1e-12)
    ref = level1(load_rotor(rotor_file), 300.0, np.linspace(0.0, 6000.0, 7), "mid", qa)
    assert out["station"] == 6 and out["speed"] == 300.0
    np.testing.assert_allclose(out["q"], ref.q, rtol=1e-12)
    np.testing.assert_allclose(out["log_dec"], ref.log_decrement, rtol=1e-9)
    np.testing.assert_allclose(out["frequency"], ref.frequency, rtol=1e-9)
    assert out["q0"] == pytest.approx(ref.q0, rel=1e-9)
    assert out["log_dec_at_qa"] == pytest.approx(ref.log_decrement_at_qa, rel=1e-9)
    assert out["ratio"] == pytest.approx(out["q0"] / qa, rel=1e-12)
    # the log decrement crosses zero between the grid points around Q0
    j = int(np.searchsorted(out["q"], out["q0"]))
    assert out["log_dec"][j - 1] > 0 > out["log_dec"][j]
    assert out["verdict"] == ("meets level 1" if out["log_dec_at_qa"] >= 0.1 and out["ratio"] >= 2
                              else "level 2 required")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # without Q_A: no verdict, null in JSON
    assert main(["level1", "--rotor", str(rotor_file), "--speed", "300", "--station", "6", "--q", "0,3000",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["qa"] is None and out["verdict"] is None and out["ratio"] is None


@pytest.mark.parametrize("argv, match", [
    (["ucs", "--rotor", "no/such/rotor.toml", "--stiffness", "1e6:1e9:3"], "no/such/rotor.toml"),
    (["ucs", "--rotor", "{rotor}", "--stiffness", "1e6:1e9:0"], "empty grid"),
    (["ucs", "--rotor", "{rotor}", "--stiffness", "-1e6:1e9:3"], "> 0"),
    (["ucs", "--rotor", "{rotor}", "--stiffness", "1e6,-1"], "> 0"),
    (["ucs", "--rotor", "{rotor}", "--stiffness", "1e6:1e9:3", "--modes", "0"], "--modes"),
    (["ucs", "--rotor", "{rotor}", "--stiffness", "1e6:1e9:3", "--nodes", "nowhere"], "no node 'nowhere'"),
    (["ucs", "--rotor", "{plain}", "--stiffness", "1e6:1e9:3"], "no bearings"),
    (["level1", "--rotor", "no/such/rotor.toml", "--speed", "300", "--station", "mid"], "no/such/rotor.toml"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "nowhere"], "no node 'nowhere'"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "99"], "no node '99'"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "mid", "--q", "0:1:0"], "empty grid"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "mid", "--q", "-1:1:3"], ">= 0"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "mid", "--power", "1e3"], "--impeller-diameter"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "mid", "--qa", "1e3", "--power", "1"], "not both"),
    (["level1", "--rotor", "{rotor}", "--speed", "300", "--station", "mid", "--qa", "-5"], "qa"),
])
def test_cli_bad_input_is_one_line_and_exit_2(argv, match, rotor_file, capsys):
    import pathlib

    from rotorjax.cli import main

    plain = pathlib.Path(__file__).resolve().parents[1] / "examples" / "two_disk_rotor.toml"
    argv = [a.format(rotor=rotor_file, plain=plain) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rotorjax: error:") and err.count("\n") == 1 and match in err, err
