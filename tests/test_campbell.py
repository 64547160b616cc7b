"""Campbell diagram (tracking, whirl, critical speeds) and the sparse lowest-mode solver.

References: numpy/scipy dense eigenvalues of the same assembled matrices, closed forms of a
rigid rotor on two bearings (Friswell et al., Dynamics of Rotating Machines, sec. 3.5) and of a
free-free Euler-Bernoulli beam (Blevins, Table 8-1), bisection on numpy eigenvalues.
"""

import json
import math

import numpy as np
import pytest
import scipy.linalg

import rotorjax  # noqa: F401  (float64)
from rotorjax.cli import main
from rotorjax.fem import (
    Bearing,
    Disk,
    Material,
    Rotor,
    ShaftSection,
    STEEL,
    campbell,
    complex_modes,
    load_rotor,
    log_decrement,
    lowest_modes,
    rotor_from_dict,
    rotor_to_dict,
    sparse_matrices,
    sparse_planar_matrices,
)


def dense_eigenvalues(rotor, speed):
    """All eigenvalues of [[0, I], [-K, -(C + Omega G)]] z = s [[I, 0], [0, M]] z (scipy QZ)."""
    m = rotor.matrices()
    M, K, C, G = (np.asarray(a) for a in (m.M, m.K, m.C, m.G))
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -(C + speed * G)]])
    B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), M]])
    s = scipy.linalg.eig(A, B, right=False)
    return s[np.isfinite(s)]


def overhung(cross=False):
    brg = [Bearing(0, 5e7, 5e7, 200.0, 200.0), Bearing(8, 5e7, 5e7, 200.0, 200.0)]
    if cross:
        brg = [Bearing(0, 5e7, 6e7, 300.0, 200.0, kxy=2e6, kyx=-2e6, cxy=20.0, cyx=-10.0),
               Bearing(8, 5e7, 5e7, 200.0, 200.0)]
    return Rotor(
        [ShaftSection(0.8, 0.04, n_elements=8), ShaftSection(0.3, 0.04, n_elements=3)],
        material=STEEL,
        disks=[Disk(11, 8.0, 0.12, 0.07)],
        bearings=brg,
        beam="timoshenko",
    )


def rigid_rotor(k=2e5, l=0.5, m=10.0, Ip=0.2, Id=0.4):
    """Disk at midspan of a short, very stiff, massless shaft on two bearings k at +-l/2."""
    sec = ShaftSection(l / 2, 0.2, material=Material(E=2e13, G=8e12, rho=0.0))
    return Rotor([sec, sec], disks=[Disk(1, m, Ip, Id)], bearings=[Bearing(0, k, k), Bearing(2, k, k)],
                 beam="euler-bernoulli")


@pytest.mark.parametrize("cross", [False, True])
def test_campbell_frequencies_vs_scipy_eig(cross):
    """Reference: scipy.linalg.eig of the full first-order pencil at each speed; every tracked mode
    is one of its eigenvalues (rtol 1e-8, the QZ values of a double pair differ by 1e-9), and at the first speed the tracked set is the lowest."""
    r = overhung(cross)
    speeds = np.linspace(0.0, 3000.0, 7)
    cd = campbell(r, speeds, n_modes=6, harmonics=())
    assert cd.frequencies.shape == (7, 6) and np.all(np.isfinite(cd.frequencies))
    for i, om in enumerate(speeds):
        s = dense_eigenvalues(r, om)
        for s_got in cd.eigenvalues[i]:
            assert np.min(np.abs(s - s_got)) < 1e-8 * abs(s_got)
        if i == 0:
            ref = np.sort(np.abs(s.imag[s.imag > 0]))[:6] if cross else np.sort(np.abs(s.imag))[::2][:6]
            np.testing.assert_allclose(np.sort(cd.frequencies[0]), ref, rtol=1e-8)
    zeta = -cd.eigenvalues.real / np.abs(cd.eigenvalues)
    np.testing.assert_allclose(cd.damping_ratios, zeta, rtol=1e-12)
    np.testing.assert_allclose(cd.log_decrements, 2 * np.pi * zeta / np.sqrt(1 - zeta**2), rtol=1e-12)
    assert set(np.unique(cd.whirl)) <= {"forward", "backward"}


def test_tracking_through_a_crossing_closed_form():
    """Reference: rigid rotor (Friswell sec. 3.5): cylindrical w = sqrt(2k/m) at every speed (both
    whirls), conical Id w^2 -+ Ip Omega w - k l^2/2 = 0. The backward conical branch falls through the
    cylindrical pair: tracked columns follow the closed forms (sorting by frequency would swap them)."""
    k, l, m, Ip, Id = 2e5, 0.5, 10.0, 0.2, 0.4
    speeds = np.linspace(0.0, 600.0, 25)
    cd = campbell(rigid_rotor(k, l, m, Ip, Id), speeds, n_modes=4, harmonics=())
    kt = k * l**2 / 2
    disc = np.sqrt((Ip * speeds) ** 2 + 4 * Id * kt)
    ref = {"cyl": np.full_like(speeds, math.sqrt(2 * k / m)),
           "fwd": (Ip * speeds + disc) / (2 * Id), "bwd": (-Ip * speeds + disc) / (2 * Id)}
    cols = {}
    for j in range(4):
        f = cd.frequencies[:, j]
        name = min(ref, key=lambda key: np.max(np.abs(f / ref[key] - 1)))
        assert np.max(np.abs(f / ref[name] - 1)) < 1e-4, (j, name)
        cols.setdefault(name, []).append(j)
    assert len(cols["cyl"]) == 2 and len(cols["fwd"]) == 1 and len(cols["bwd"]) == 1
    b = cols["bwd"][0]
    assert np.all(np.diff(cd.frequencies[:, b]) < 0) and np.all(cd.whirl[:, b] == "backward")
    assert cd.frequencies[0, b] > ref["cyl"][0] > cd.frequencies[-1, b]  # it does cross
    assert np.all(cd.whirl[:, cols["fwd"][0]] == "forward")
    assert np.min(cd.mac) > 0.99


def test_critical_speeds_closed_form_and_bisection():
    """References: closed forms of the rigid rotor's synchronous crossings, cylindrical sqrt(2k/m),
    conical backward sqrt(kt/(Id + Ip)), conical forward sqrt(kt/(Id - Ip)) (Id > Ip), to 1e-4 (the
    shaft is stiff, not rigid); and bisection on numpy eigenvalues of the same model to 1e-8."""
    k, l, m, Ip, Id = 2e5, 0.5, 10.0, 0.2, 0.4
    r = rigid_rotor(k, l, m, Ip, Id)
    cd = campbell(r, np.linspace(0.0, 500.0, 11), n_modes=4, harmonics=(1.0, 2.0))
    kt = k * l**2 / 2
    one = sorted(c.speed for c in cd.critical_speeds if c.harmonic == 1.0)
    ref = sorted([math.sqrt(2 * k / m)] * 2 + [math.sqrt(kt / (Id + Ip)), math.sqrt(kt / (Id - Ip))])
    np.testing.assert_allclose(one, ref, rtol=1e-4)
    for c in cd.critical_speeds:
        assert c.frequency == pytest.approx(c.harmonic * c.speed, rel=1e-10)
    fwd = [c for c in cd.critical_speeds if c.harmonic == 1.0 and c.whirl == "forward"]
    conical = max(fwd, key=lambda c: c.speed)

    def gap(om):  # forward conical frequency (the largest of the four lowest, Im s > 0) minus Omega
        s = dense_eigenvalues(r, om)
        return np.sort(s.imag[s.imag > 0])[3] - om

    lo, hi = 300.0, 400.0
    assert gap(lo) > 0 > gap(hi)
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    assert conical.speed == pytest.approx(0.5 * (lo + hi), rel=1e-8)
    two = [c for c in cd.critical_speeds if c.harmonic == 2.0]
    assert any(abs(c.speed - math.sqrt(2 * k / m) / 2) < 1e-4 * c.speed for c in two)


def test_speed_validation():
    r = rigid_rotor()
    with pytest.raises(ValueError, match="strictly increasing"):
        campbell(r, [0.0, 100.0, 50.0])
    with pytest.raises(ValueError, match="harmonics"):
        campbell(r, [0.0, 100.0], harmonics=(0.0,))
    with pytest.raises(ValueError, match="n_modes"):
        campbell(r, [0.0, 100.0], n_modes=0)
    assert math.isnan(log_decrement(1.5))


# ---------------------------------------------------------------- sparse solver
def medium_rotor():
    return Rotor(
        [ShaftSection(0.6, 0.06, n_elements=40), ShaftSection(0.9, 0.05, 0.02, n_elements=40)],
        material=STEEL,
        disks=[Disk(40, 20.0, 0.4, 0.22), Disk(70, 12.0, 0.2, 0.11)],
        bearings=[Bearing(5, 2e7, 2e7, 500.0, 500.0), Bearing(76, 3e7, 3e7, 800.0, 800.0)],
    )


def test_sparse_matrices_equal_dense():
    """Reference: the dense assembly (Rotor.planar_matrices / Rotor.matrices), entry by entry."""
    r = overhung(cross=True)
    for a, b in zip(sparse_planar_matrices(r, "y"), r.planar_matrices("y")):
        np.testing.assert_array_equal(a.toarray(), np.asarray(b))
    m, d = sparse_matrices(r), r.matrices()
    for a, b in zip((m.M, m.K, m.C, m.G), (d.M, d.K, d.C, d.G)):
        np.testing.assert_allclose(a.toarray(), np.asarray(b), rtol=0, atol=1e-12 * np.abs(np.asarray(b)).max())


@pytest.mark.parametrize("speed", [0.0, 2000.0])
def test_lowest_modes_vs_dense(speed):
    """Reference: the dense solve (complex_modes: Cholesky + eigh for the real modes, then numpy eig of
    the complete modal state matrix) of an 80-element rotor: the 10 lowest frequencies to rtol 1e-8.
    (QZ on the unbalanced 964-state pencil is itself only good to ~1e-6 here.)"""
    r = medium_rotor()
    lm = lowest_modes(r, speed, 10)
    cm = complex_modes(r, speed)
    assert not lm.rigid.any()
    np.testing.assert_allclose(lm.frequencies[:10], cm.frequencies[:10], rtol=1e-8)
    np.testing.assert_allclose(lm.damping_ratios[:10], cm.damping_ratios[:10], rtol=1e-6, atol=1e-9)
    assert lm.whirl[:10] == cm.whirl[:10]


def test_lowest_modes_cross_coupled_vs_dense():
    """Reference: scipy eig of the lateral pencil of a rotor with cross-coupled bearing terms (real
    lateral form); a destabilising kxy gives a negative damping ratio in both."""
    r = overhung(cross=True)
    lm = lowest_modes(r, 1500.0, 6)
    s = dense_eigenvalues(r, 1500.0)
    s = s[s.imag > 0]
    ref = s[np.argsort(s.imag)][:6]
    np.testing.assert_allclose(lm.frequencies[:6], ref.imag, rtol=1e-9)
    np.testing.assert_allclose(lm.damping_ratios[:6], -ref.real / np.abs(ref), rtol=1e-5, atol=1e-9)
    assert lm.damping_ratios[:6].min() < 0


def test_lowest_modes_free_free_beam_closed_form():
    """Reference: free-free Euler-Bernoulli beam, omega_n = (beta_n L)^2 sqrt(EI / (rho A L^4)),
    beta_n L = 4.7300, 7.8532, 10.9956 (Blevins, Table 8-1); 400 elements; rigid modes flagged."""
    d, length = 0.05, 1.0
    r = Rotor([ShaftSection(length, d, n_elements=400)], material=STEEL, beam="euler-bernoulli")
    A, I = math.pi * d**2 / 4, math.pi * d**4 / 64
    ref = np.array([4.73004074, 7.85320462, 10.99560784]) ** 2 * math.sqrt(STEEL.E * I / (STEEL.rho * A * length**4))
    lm = lowest_modes(r, 0.0, 6)
    assert lm.rigid.sum() == 4
    f = lm.frequencies[~lm.rigid]
    np.testing.assert_allclose(f[0::2][:3], ref, rtol=1e-7)
    np.testing.assert_allclose(f[1::2][:3], ref, rtol=1e-7)  # x and y (backward, forward at rest)


def test_cross_coupled_bearing_toml_round_trip():
    """Reference: the dict written and read back gives the same lateral stiffness matrix."""
    r = overhung(cross=True)
    d = rotor_to_dict(r)
    assert d["bearing"][0]["kxy"] == 2e6 and "kxy" not in d["bearing"][1]
    back = rotor_from_dict(d)
    np.testing.assert_array_equal(np.asarray(back.matrices().K), np.asarray(r.matrices().K))
    assert not back.is_isotropic()


def test_cli_campbell_critical_speeds(capsys, tmp_path):
    """Reference: the library's critical speeds (the CLI is a thin layer); bad --harmonics: exit 2."""
    path = tmp_path / "r.toml"
    rotorjax.fem.save_rotor(overhung(), path)
    assert main(["campbell", "--rotor", str(path), "--speed", "0:3000:16", "--n", "4", "--harmonics", "1,2",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cd = campbell(load_rotor(path), np.linspace(0, 3000, 16), n_modes=4, harmonics=(1.0, 2.0))
    np.testing.assert_allclose([c["speed_rad_s"] for c in out["critical_speeds"]],
                               [c.speed for c in cd.critical_speeds], rtol=1e-9)
    assert len(out["critical_speeds"]) >= 1 and out["harmonics"] == [1.0, 2.0]
    assert main(["campbell", "--rotor", str(path), "--speed", "0:3000:16"]) == 0
    assert "critical speeds" in capsys.readouterr().out
    assert main(["campbell", "--speed", "0:100:3", "--harmonics", "-1"]) == 2
    assert "--harmonics" in capsys.readouterr().err


# ------------------------------------------------------------------ closed loop (rotorjax.campbell)
JEFF = {"m": 10.0, "ci": 60.0, "Kx": 5508.1229836124485, "Ki": 11.016245967224897, "Kp": -1000.0, "Kd": -5.0}


def jeffcott_loop_matrix(omega, m, ci, Kx, Ki, Kp, Kd, Gp=0.0):
    """Eq. 5.3-5.7 with the PD law inside (Eq. 5.10), state (x, y, x', y'), plus ADR frozen at
    ``Gp`` (times identity): ``u = Gp eyG``, ``eyG = x + x'`` per axis (Eq. 5.12, 5.15), entering as
    an acceleration through ``B = [0; I]`` (Eq. 5.11)."""
    kn, cn = Kx + Ki * Kp, Ki * Kd - ci
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0] = A[3, 1] = kn / m
    A[2, 2] = A[3, 3] = cn / m
    A[2, 1] = -omega * ci / m
    A[3, 0] = omega * ci / m
    A[2:, :2] += Gp * np.eye(2)
    A[2:, 2:] += Gp * np.eye(2)
    return A


def jeffcott_loop(**values):
    from rotorjax.loop import ClosedLoop
    from rotorjax.models import get_model

    return ClosedLoop(get_model("jeffcott").make_plant(None, values))


@pytest.mark.parametrize("Gp", [0.0, -2.0])
def test_closed_loop_jeffcott_eigenvalues_and_whirl_vs_thesis_equations(Gp):
    """Reference: numpy eigenvalues of the loop matrix written from Eq. 5.3-5.11 (ADR frozen at Gp:
    u = Gp (x + x')); whirl: in z = x + i y the loop is m z'' + (ce + ci - m Gp) z' + (k - m Gp -
    i Omega ci) z = 0, whose root with Im > 0 is the forward whirl and the conjugate of the other
    the backward one (np.roots)."""
    from rotorjax.campbell import closed_loop_campbell

    loop = jeffcott_loop()
    speeds = np.array([0.0, 15.0, 40.0, 90.0])
    feedback = -Gp * np.hstack([np.eye(2), np.eye(2)]) if Gp else None
    cd = closed_loop_campbell(loop, speeds, n_modes=4, harmonics=(), feedback=feedback)
    assert cd.frequencies.shape == (4, 2)
    m, ci, k, ce = JEFF["m"], JEFF["ci"], -(JEFF["Kx"] + JEFF["Ki"] * JEFF["Kp"]), -JEFF["Ki"] * JEFF["Kd"]
    for i, om in enumerate(speeds):
        s = np.linalg.eigvals(jeffcott_loop_matrix(om, **JEFF, Gp=Gp))
        s = s[s.imag > 0]
        got = cd.eigenvalues[i]
        for g in got:
            assert np.min(np.abs(s - g)) < 1e-10 * abs(g)
        np.testing.assert_allclose(np.sort(cd.frequencies[i]), np.sort(s.imag), rtol=1e-10)
        np.testing.assert_allclose(cd.damping_ratios[i], -got.real / np.abs(got), rtol=1e-12)
        roots = np.roots([m, ce + ci - m * Gp, k - m * Gp - 1j * om * ci])
        fwd, bwd = roots[roots.imag > 0][0], np.conj(roots[roots.imag < 0][0])
        if om > 0:
            assert got[cd.whirl[i] == "forward"][0] == pytest.approx(fwd, rel=1e-10)
            assert got[cd.whirl[i] == "backward"][0] == pytest.approx(bwd, rel=1e-10)
        else:  # at rest the pair coincides; the basis is turned into the two circular whirls
            assert sorted(cd.whirl[i]) == ["backward", "forward"]


def test_closed_loop_critical_speed_spring_like_bearings_closed_form():
    """Reference: an isotropic Jeffcott rotor without internal damping on its PD bearings is a mass on
    springs k = -(Kx + Ki Kp) with dampers ce = -Ki Kd: its whirl frequency sqrt(k/m - (ce/2m)^2)
    is the same at every speed, so the forward branch meets 1x there (sqrt(k/m) to 2e-4)."""
    from rotorjax.campbell import closed_loop_campbell

    vals = {**JEFF, "ci": 0.0, "Kd": -0.5}
    cd = closed_loop_campbell(jeffcott_loop(ci=0.0, Kd=-0.5), np.linspace(0.0, 60.0, 7), n_modes=2)
    m, k, ce = vals["m"], -(vals["Kx"] + vals["Ki"] * vals["Kp"]), -vals["Ki"] * vals["Kd"]
    wd = math.sqrt(k / m - (ce / (2 * m)) ** 2)
    assert len(cd.critical_speeds) == 1
    c = cd.critical_speeds[0]
    assert c.whirl == "forward" and c.speed == pytest.approx(wd, rel=1e-10)
    assert c.frequency == pytest.approx(c.speed, rel=1e-10)
    assert c.speed == pytest.approx(math.sqrt(k / m), rel=2e-4)
    assert c.damping_ratio == pytest.approx(ce / (2 * math.sqrt(k * m)), rel=1e-9)


def test_closed_loop_gyroscopic_whirl_flexible_shaft():
    """Reference: gyroscopic stiffening (Friswell et al. sec. 3.5): on the thesis' flexible shaft
    (disks with polar inertia, Gamma of Eq. 5.82) the mode whose frequency rises with speed whirls
    forward and its partner, falling, backward; at rest the two nearly coincide."""
    from rotorjax.campbell import closed_loop_campbell
    from rotorjax.loop import ClosedLoop
    from rotorjax.models import get_model

    loop = ClosedLoop(get_model("flexshaft").make_plant(None, {}))
    cd = closed_loop_campbell(loop, np.linspace(0.0, 2000.0, 5), n_modes=2, harmonics=())
    assert cd.frequencies.shape == (5, 2) and np.min(cd.mac) > 0.99
    up = int(np.argmax(cd.frequencies[-1]))
    down = 1 - up
    assert np.all(np.diff(cd.frequencies[:, up]) > 0) and np.all(np.diff(cd.frequencies[:, down]) < 0)
    assert np.all(cd.whirl[1:, up] == "forward") and np.all(cd.whirl[1:, down] == "backward")
    assert cd.frequencies[0, up] == pytest.approx(cd.frequencies[0, down], rel=1e-3)


def test_frozen_gain_feedback_is_minus_gp_cg():
    """Reference: ADR frozen at Gp is u = Gp CG x (Eq. 5.12), K = -Gp CG with CG = [I, I] (Eq. 5.15)."""
    import equinox as eqx
    import jax.numpy as jnp

    from rotorjax.campbell import frozen_gain_feedback
    from rotorjax.models import get_model

    spec = get_model("jeffcott")
    plant = spec.make_plant(None, {})
    adr = spec.make_adr(None, plant, 0.0, 0.0, 0.0, 0.0)
    Gp = np.array([[-3.0, 0.5], [0.25, -2.0]])
    state = eqx.tree_at(lambda s: s.Gp, adr.init_state(plant), jnp.asarray(Gp))
    np.testing.assert_allclose(frozen_gain_feedback(adr, plant, state), -Gp @ np.hstack([np.eye(2), np.eye(2)]),
                               rtol=1e-14)
    live = spec.make_adr(None, plant, 0.0, 1.0, 0.0, 0.0)  # Hp's law, linear in x
    with pytest.raises(ValueError, match="cannot be frozen"):
        frozen_gain_feedback(live, plant, state)


def _title_of(monkeypatch):
    import rotorjax.plotting as plotting

    seen = {}

    def fake(cd, title, path):
        seen.update(title=title, whirl=set(np.unique(cd.whirl)))
        open(path, "wb").write(b"\x89PNG")

    monkeypatch.setattr(plotting, "plot_campbell", fake)
    return seen


def test_cli_campbell_cases_json_and_titles(capsys, tmp_path, monkeypatch):
    """Reference: the closed form of the spring-like Jeffcott rotor's critical speed (above); each case
    named in the JSON, the text and the plot's title; forward and backward whirl both drawn."""
    seen = _title_of(monkeypatch)
    png = tmp_path / "c.png"
    assert main(["campbell", "jeffcott", "--omega", "0:60:7", "--set", "ci=0", "--set", "Kd=-0.5", "--json",
                 "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    m, k, ce = JEFF["m"], -(JEFF["Kx"] + JEFF["Ki"] * JEFF["Kp"]), JEFF["Ki"] * 0.5
    assert out["case"] == "closed" and "closed loop" in out["title"] and "closed loop" in seen["title"]
    assert seen["whirl"] == {"forward", "backward"}
    assert out["omega"] == list(np.linspace(0, 60, 7))
    assert [c["whirl"] for c in out["critical_speeds"]] == ["forward"]
    assert out["critical_speeds"][0]["speed_rad_s"] == pytest.approx(math.sqrt(k / m - (ce / (2 * m)) ** 2),
                                                                     rel=1e-10)
    assert np.shape(out["frequencies_rad_s"]) == (7, 2) and np.shape(out["damping_ratios"]) == (7, 2)
    assert main(["campbell", "jeffcott", "--omega", "0:60:7", "--gp", "-2"]) == 0
    assert "closed loop (levitation + ADR frozen at Gp = -2)" in capsys.readouterr().out

    path = tmp_path / "r.toml"
    rotorjax.fem.save_rotor(overhung(), path)
    for loop, words in ((None, "bearings as springs"), ("springs", "bearings as springs"), ("free", "free-free")):
        argv = ["campbell", "--rotor", str(path), "--speed", "0:3000:3", "--n", "4", "--json", "--plot", str(png)]
        assert main(argv + ([] if loop is None else ["--loop", loop])) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["case"] == (loop or "springs") and words in out["title"] and words in seen["title"]


@pytest.mark.parametrize("argv, needle", [
    (["jeffcott", "--omega", "0:10:3", "--loop", "open"], "--loop must be one of closed, springs, free"),
    (["jeffcott", "--omega", ""], "--speed must be"),
    (["jeffcott", "--omega", "5:1:3"], "--speed"),
    (["jeffcott", "--omega", "0:10:3", "--loop", "free"], "needs an FE rotor"),
    (["--omega", "0:10:3", "--loop", "closed"], "--loop closed needs MODEL or --system"),
    (["jeffcott", "--omega", "0:10:3", "--gp", "1,2,3"], "--gp takes one value or 2"),
    (["jeffcott", "--omega", "0:10:3", "--controller", "pid"], "--controller must be one of"),
    (["--omega", "0:10:3", "--gp", "1"], "applies to the closed loop"),
])
def test_cli_campbell_bad_input_one_line(capsys, argv, needle):
    assert main(["campbell", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err, err


def test_closed_loop_campbell_bad_input():
    from rotorjax.campbell import closed_loop_campbell

    loop = jeffcott_loop()
    with pytest.raises(ValueError, match="empty"):
        closed_loop_campbell(loop, [])
    with pytest.raises(ValueError, match="ascending"):
        closed_loop_campbell(loop, [10.0, 5.0])
    with pytest.raises(ValueError, match="feedback"):
        closed_loop_campbell(loop, [0.0, 1.0], feedback=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="n_modes"):
        closed_loop_campbell(loop, [0.0, 1.0], n_modes=0)


def test_cli_campbell_system_closed_loop(capsys):
    """Reference: numpy eigenvalues of the system file's loop matrix A - B K at each speed (the
    closed loop the file describes); the case in the JSON and the title; free-free by default for
    its rotor without bearing elements."""
    from pathlib import Path

    from rotorjax.models import load_system

    example = Path(__file__).resolve().parents[1] / "examples" / "two_disk_system.toml"
    assert main(["campbell", "--system", str(example), "--speed", "0,400,800", "--n", "4", "--loop", "closed",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["case"] == "closed" and "closed loop" in out["title"] and out["controller"] == "adr"
    loop = load_system(example).loop()
    import equinox as eqx

    for om, row in zip(out["omega"], out["frequencies_rad_s"]):
        M = np.asarray(eqx.tree_at(lambda l: l.plant.omega, loop, om).linear_matrix())
        s = np.linalg.eigvals(M)
        for f in row:
            assert np.min(np.abs(s.imag - f)) < 1e-8 * f
    assert main(["campbell", "--system", str(example), "--speed", "0,400", "--n", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["case"] == "free"
