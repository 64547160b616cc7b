"""ROSS import (rotorjax.fem.from_ross): modal frequencies and the Campbell diagram against ROSS's own.

Reference: ROSS (ross-rotordynamics) run_modal / run_campbell. ROSS models 6 DOF per node; its axial
and torsional modes have no counterpart in our lateral model and are left out of the comparison by
ROSS's own classification of each mode (``shapes[k].mode_type``). Each ROSS lateral frequency below
the top of the band compared is paired with ours in order (lowest first), so a lost or extra mode
fails the test.
"""

import dataclasses
import warnings

import numpy as np
import pytest
import scipy.linalg
from scipy.interpolate import make_interp_spline

import rotorjax  # noqa: F401  (float64)
from rotorjax.fem import (
    STEEL as OUR_STEEL,
    Bearing,
    BearingTable,
    Disk,
    Rotor,
    ShaftLayer,
    ShaftSection,
    SupportNode,
    campbell,
    complex_modes,
    from_ross,
    log_decrement,
    lowest_modes,
    rotor_to_dict,
    sparse_matrices,
)

try:  # the tests that compare with ROSS skip without it (importorskip in the fixture below)
    import ross
except ImportError:  # pragma: no cover - CI has no ROSS
    ross = None

STEEL = None if ross is None else ross.materials.steel
TABLE_SPEEDS = [0.0, 250.0, 500.0, 750.0, 1000.0]


@pytest.fixture
def needs_ross():
    """Skip a test that compares with ROSS where ross-rotordynamics is not installed."""
    pytest.importorskip("ross")


def quiet(f, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*args, **kw)


def small_rotor(table=True, shaft_flags=None):
    """ROSS's rotor_example geometry (6 elements of 0.25 m, two disks) on two bearings, the left one
    with a speed-dependent, cross-coupled table (or constant coefficients)."""
    flags = shaft_flags or {}
    shaft = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL, **flags) for _ in range(6)]
    disks = [ross.DiskElement.from_geometry(n=2, material=STEEL, width=0.07, i_d=0.05, o_d=0.28),
             ross.DiskElement.from_geometry(n=4, material=STEEL, width=0.07, i_d=0.05, o_d=0.28)]
    if table:
        b0 = ross.BearingElement(
            n=0, frequency=TABLE_SPEEDS,
            kxx=[1.0e6, 2.0e6, 4.5e6, 8.0e6, 1.2e7], kyy=[0.8e6, 1.5e6, 3.0e6, 6.0e6, 1.0e7],
            kxy=[0.0, 2.0e5, 5.0e5, 9.0e5, 1.4e6], kyx=[0.0, -2.0e5, -5.0e5, -9.0e5, -1.4e6],
            cxx=[800.0, 700.0, 600.0, 500.0, 450.0], cyy=[900.0, 800.0, 650.0, 550.0, 500.0],
            cxy=[0.0, 10.0, 20.0, 30.0, 40.0], cyx=[0.0, 10.0, 20.0, 30.0, 40.0])
    else:
        b0 = ross.BearingElement(n=0, kxx=2.0e6, kyy=1.5e6, kxy=3.0e5, kyx=-3.0e5, cxx=600.0, cyy=700.0)
    b1 = ross.BearingElement(n=6, kxx=1.0e6, kyy=1.2e6, cxx=300.0)
    return ross.Rotor(shaft, disks, [b0, b1])


def ross_lateral(m):
    """ROSS's lateral, oscillating modes of a run_modal result: wd, wn, log_dec (ascending wd)."""
    k = [i for i in range(len(m.wd)) if m.shapes[i].mode_type == "Lateral" and m.wd[i] > 0]
    k = sorted(k, key=lambda i: m.wd[i])
    return m.wd[k], m.wn[k], m.log_dec[k]


def compare_modes(r, ours, speeds, num_modes=24, rtol=1e-8, band=0.8):
    """Pair ROSS's lateral modes (wd below band * its highest) with ours at each speed; the largest
    relative differences of wd, wn and the largest absolute difference of the log decrements."""
    worst = np.zeros(3)
    for speed in speeds:
        wd, wn, ld = ross_lateral(quiet(r.run_modal, speed=speed, num_modes=num_modes))
        keep = wd < band * wd.max()
        wd, wn, ld = wd[keep], wn[keep], ld[keep]
        lm = quiet(lowest_modes, ours, speed, wd.size + 4)
        osc = ~lm.rigid & (lm.frequencies > 0)
        f = lm.frequencies[osc][: wd.size]
        s = lm.eigenvalues[osc][: wd.size]
        assert f.size == wd.size
        e = (np.max(np.abs(f / wd - 1)), np.max(np.abs(np.abs(s) / wn - 1)),
             np.max(np.abs(log_decrement(lm.damping_ratios[osc][: wd.size]) - ld)))
        assert e[0] < rtol and e[1] < rtol and e[2] < 1e-6, (speed, e)
        worst = np.maximum(worst, e)
    return worst


def compare_campbell(r, ours, speeds, frequencies=6, rtol=1e-8):
    """Every lateral frequency of ROSS's run_campbell at every speed is one of ours (a superset of
    tracked modes) to rtol, with its log decrement; returns the largest relative difference.

    ROSS lists the lowest modes at each speed, ours follows the modes of the first speed: a heavily
    damped mode born between two speeds from a pair of real (overdamped) eigenvalues is no branch of
    ours. Such a ROSS value (damping ratio > 0.25) must be one of our lowest_modes at that speed."""
    camp = quiet(r.run_campbell, speeds, frequencies=frequencies)
    cd = quiet(campbell, ours, speeds, n_modes=frequencies + 4)
    worst = 0.0
    for i, w in enumerate(camp.speed_range):
        shapes = camp.modal_results[w].shapes
        for j in range(frequencies):
            if shapes[j].mode_type != "Lateral" or camp.wd[i, j] <= 0:
                continue
            f, ld = cd.frequencies[i], cd.log_decrements[i]
            if np.nanmin(np.abs(f / camp.wd[i, j] - 1)) >= rtol and camp.damping_ratio[i, j] > 0.25:
                lm = quiet(lowest_modes, ours, w, 3 * frequencies)
                osc = ~lm.rigid & (lm.frequencies > 0)
                f, ld = lm.frequencies[osc], log_decrement(lm.damping_ratios[osc])
            k = np.nanargmin(np.abs(f / camp.wd[i, j] - 1))
            e = abs(f[k] / camp.wd[i, j] - 1)
            assert e < rtol, (w, camp.wd[i, j], f[k])
            assert abs(ld[k] - camp.log_dec[i, j]) < 1e-6 * max(1.0, abs(camp.log_dec[i, j]))
            worst = max(worst, e)
    return worst


def test_speed_dependent_bearing_modes_at_each_speed(needs_ross):
    """A cross-coupled bearing table imported once (no speed=): ROSS's run_modal wd, wn and log
    decrements at 0, 300 and 900 rad/s (inside the table) to 1e-8; frozen at 0 rad/s it is off."""
    r = small_rotor()
    ours = from_ross(r)
    assert len(ours.bearing_tables) == 1 and len(ours.bearings) == 1
    compare_modes(r, ours, (0.0, 300.0, 900.0))
    frozen = from_ross(r, speed=0.0)
    wd, _, _ = ross_lateral(quiet(r.run_modal, speed=900.0, num_modes=24))
    lm = lowest_modes(frozen, 900.0, 8)
    f = lm.frequencies[~lm.rigid & (lm.frequencies > 0)]
    assert np.max(np.abs(f[:4] / wd[:4] - 1)) > 1e-3


def test_speed_dependent_bearing_campbell_and_warning(needs_ross):
    """run_campbell of the table rotor over 0..1000 rad/s (the bearings re-evaluated at each speed):
    every lateral ROSS frequency and log decrement is ours to 1e-8; beyond the table both warn."""
    r = small_rotor()
    ours = from_ross(r)
    compare_campbell(r, ours, np.linspace(0.0, 1000.0, 5))
    with pytest.warns(UserWarning, match="extrapolating"):
        campbell(ours, np.array([500.0, 1200.0]), n_modes=4)
    with pytest.warns(UserWarning, match="extrapolating"):
        lowest_modes(ours, 1200.0, 4)
    with pytest.warns(UserWarning, match="Extrapolating"):
        r.run_campbell(np.array([500.0, 1200.0]), frequencies=4)
    with pytest.raises(ValueError, match="at_speed"):
        ours.matrices()


def test_bearing_table_reproduces_ross_interpolant(needs_ross):
    """The imported B-splines are ROSS's interpolants (cubic smoothing spline of 5 points, linear
    interpolant of 2) at and between the table speeds and beyond them (extrapolated)."""
    r = small_rotor()
    t = from_ross(r).bearing_tables[0]
    b = r.bearing_elements[0]
    for w in (0.0, 125.0, 333.0, 1000.0, 1300.0):
        got = t.at(w)
        for c in ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx"):
            ref = float(getattr(b, f"{c}_interpolated")(w))
            assert getattr(got, c) == pytest.approx(ref, rel=1e-12, abs=1e-9)
    two = ross.BearingElement(n=0, kxx=[1e6, 3e6], cxx=[100.0, 50.0], frequency=[0.0, 500.0])
    rr = ross.Rotor([ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL) for _ in range(2)], [],
                    [two, ross.BearingElement(n=2, kxx=1e6, cxx=0.0)])
    tt = from_ross(rr).bearing_tables[0]
    assert isinstance(tt, BearingTable)
    assert tt.at(250.0).kxx == pytest.approx(2e6, rel=1e-12) and tt.at(750.0).cxx == pytest.approx(25.0)


@pytest.mark.parametrize("beam, flags", [
    ("timoshenko", dict(gyroscopic=False)),
    ("rayleigh", dict(shear_effects=False, gyroscopic=False)),
    ("euler-bernoulli", dict(shear_effects=False, rotary_inertia=False, gyroscopic=False)),
])
def test_shaft_elements_without_gyroscopics(needs_ross, beam, flags):
    """ShaftElement(gyroscopic=False) of each beam theory (the disks keep their gyroscopics) with
    constant cross-coupled bearings: ROSS's run_modal wd, wn, log decrements at 0 and 900 rad/s to 1e-8;
    with the shaft's gyroscopics the Timoshenko and Rayleigh rotors are off at 900 rad/s."""
    r = small_rotor(table=False, shaft_flags=flags)
    ours = from_ross(r)
    assert ours.beam == beam
    compare_modes(r, ours, (0.0, 900.0))
    if beam != "euler-bernoulli":
        assert not ours.shaft_gyroscopic
        with pytest.raises(AssertionError):
            compare_modes(r, dataclasses.replace(ours, shaft_gyroscopic=True), (900.0,))


def test_shaft_flags_refused_with_the_flag_named(needs_ross):
    """gyroscopic=True without rotary inertia, shear without rotary inertia, shaft damping and mixed
    gyroscopic flags are refused, naming the flag."""
    for flags, match in ((dict(shear_effects=False, rotary_inertia=False), "gyroscopic=True"),
                         (dict(rotary_inertia=False, gyroscopic=False), "shear_effects"),
                         (dict(alpha=1.0), "alpha"), (dict(beta=1e-5), "beta")):
        with pytest.raises(ValueError, match=match):
            from_ross(small_rotor(table=False, shaft_flags=flags))
    r = small_rotor(table=False)
    mixed = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL, gyroscopic=(i != 3)) for i in range(6)]
    with pytest.raises(ValueError, match="gyroscopic"):
        from_ross(ross.Rotor(mixed, r.disk_elements, r.bearing_elements))


def test_refused_elements_are_named(needs_ross):
    """A CouplingElement (lumped masses and springs between two shafts, no beam), a second element on
    the nodes of one but of another length, a point mass with mx != my on a ROSS support node, a
    linked bearing with added mass and a support node that lost its point mass are refused with a
    ValueError naming the element or the attribute."""
    sh = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL) for _ in range(2)]
    cp = ross.CouplingElement(m_l=1.0, m_r=1.0, Ip_l=0.01, Ip_r=0.01, kt_x=1e7, kt_y=1e7, kr_x=1e5, kr_y=1e5)
    sh2 = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL) for _ in range(2)]
    brg = [ross.BearingElement(n=0, kxx=1e6, cxx=0.0), ross.BearingElement(n=5, kxx=1e6, cxx=0.0)]
    with pytest.raises(ValueError, match="CouplingElement"):
        from_ross(quiet(ross.Rotor, sh + [cp] + sh2, [], brg))
    odd = sh + [ross.ShaftElement(0.2, 0.05, 0.07, material=STEEL, n=1)]
    with pytest.raises(ValueError, match="another length"):
        from_ross(quiet(ross.Rotor, odd, [], [ross.BearingElement(n=0, kxx=1e6, cxx=0.0)]))
    sup = [ross.BearingElement(n=0, kxx=1e6, cxx=0.0, n_link=3), ross.BearingElement(n=3, kxx=1e7, cxx=0.0),
           ross.BearingElement(n=2, kxx=1e6, cxx=0.0)]
    with pytest.raises(ValueError, match="mx=2.0 != my=3.0"):
        from_ross(ross.Rotor(sh, [], sup, point_mass_elements=[ross.PointMass(n=3, mx=2.0, my=3.0)]))
    heavy = [ross.BearingElement(n=0, kxx=1e6, cxx=0.0, mxx=0.5, n_link=3)] + sup[1:]
    with pytest.raises(ValueError, match="added mass mxx"):
        from_ross(ross.Rotor(sh, [], heavy, point_mass_elements=[ross.PointMass(n=3, m=2.0)]))
    lost = ross.Rotor(sh, [], sup, point_mass_elements=[ross.PointMass(n=3, m=2.0)])
    lost.point_mass_elements, lost.elements = [], [e for e in lost.elements if type(e).__name__ != "PointMass"]
    with pytest.raises(ValueError, match="links to node 3 .n_link., neither a shaft node nor a support node"):
        from_ross(lost)


# ------------------------------------------------------------------ support nodes (ROSS' n_link)
def support_rotor():
    """small_rotor's shaft and disks; the left bearing (anisotropic, cross-coupled) ties node 0 to the
    support node 7 (a 12 kg pedestal, n_link) which stands on an anisotropic bearing to the ground; the
    right bearing is grounded."""
    shaft = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL) for _ in range(6)]
    disks = [ross.DiskElement.from_geometry(n=2, material=STEEL, width=0.07, i_d=0.05, o_d=0.28),
             ross.DiskElement.from_geometry(n=4, material=STEEL, width=0.07, i_d=0.05, o_d=0.28)]
    brg = [ross.BearingElement(n=0, n_link=7, kxx=2.0e6, kyy=1.5e6, kxy=3.0e5, kyx=-3.0e5, cxx=600.0, cyy=700.0),
           ross.BearingElement(n=6, kxx=1.0e6, kyy=1.2e6, cxx=300.0),
           ross.BearingElement(n=7, kxx=5.0e6, kyy=4.0e6, cxx=2000.0, cyy=1500.0)]
    return ross.Rotor(shaft, disks, brg, point_mass_elements=[ross.PointMass(n=7, m=12.0)])


def test_support_node_modes_and_campbell(needs_ross):
    """A bearing linked to a ROSS support node (n_link) with a point mass, standing on a second bearing:
    one SupportNode and a linked Bearing; ROSS's run_modal wd, wn and log decrements at 0, 300 and
    900 rad/s to 1e-8 (lowest_modes; the dense complex_modes at 900 rad/s), its run_campbell over 0..900 rad/s
    likewise. Without the pedestal's mass and bearing (the left bearing grounded) the frequencies are off."""
    r = support_rotor()
    ours = from_ross(r)
    assert ours.n_nodes == 7 and ours.support_nodes == (SupportNode(12.0, name=ours.support_nodes[0].name),)
    assert [(b.node, b.link) for b in ours.bearings] == [(0, 7), (6, None), (7, None)]
    assert ours.n_dof == 4 * 7 + 2 and np.asarray(ours.matrices().M).shape == (30, 30)
    compare_modes(r, ours, (0.0, 300.0, 900.0))
    for speed in (900.0,):  # the dense analysis too
        wd, _, ld = ross_lateral(quiet(r.run_modal, speed=speed, num_modes=24))
        cm = complex_modes(ours, speed)
        osc = ~cm.rigid & (cm.frequencies > 0)
        f = cm.frequencies[osc][:8]
        np.testing.assert_allclose(f, wd[:8], rtol=1e-8)
        np.testing.assert_allclose(log_decrement(cm.damping_ratios[osc][:8]), ld[:8], rtol=0, atol=1e-6)
        assert cm.X.shape[0] == ours.n_nodes
    compare_campbell(r, ours, np.linspace(0.0, 900.0, 3))
    grounded = Rotor(ours.sections, disks=ours.disks, beam=ours.beam,
                     bearings=[dataclasses.replace(ours.bearings[0], link=None), ours.bearings[1]])
    with pytest.raises(AssertionError):
        compare_modes(r, grounded, (0.0,))


# ------------------------------------------------------------------ bearing tables without ROSS
TABLE = {"kxx": [5e7, 6e7, 8e7, 1.1e8], "kyy": [4e7, 5e7, 6.5e7, 9e7], "kxy": [0.0, 2e6, 5e6, 9e6],
         "kyx": [0.0, -2e6, -5e6, -9e6], "cxx": [300.0, 280.0, 250.0, 200.0], "cyy": [350.0, 300.0, 260.0, 220.0],
         "cxy": [0.0, 10.0, 20.0, 30.0], "cyx": [0.0, -5.0, -10.0, -15.0]}
TABLE_W = [0.0, 1000.0, 2000.0, 3000.0]


def overhung(left):
    return Rotor([ShaftSection(0.8, 0.04, n_elements=8), ShaftSection(0.3, 0.04, n_elements=3)],
                 material=OUR_STEEL, disks=[Disk(11, 8.0, 0.12, 0.07)],
                 bearings=[Bearing(8, 5e7, 5e7, 200.0, 200.0)], bearing_tables=left, beam="timoshenko")


def table_rotor():
    """An overhung Timoshenko rotor whose left bearing is a linear table (B-splines of degree 1)."""
    splines = []
    for c in ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx"):
        b = make_interp_spline(TABLE_W, TABLE[c], k=1)
        splines.append((b.t, b.c, b.k))
    return overhung([BearingTable(node=0, speeds=TABLE_W, splines=splines, name="left")])


def frozen_rotor(speed):
    """The same rotor with a constant left bearing, its coefficients np.interp of the table at speed."""
    v = {c: float(np.interp(speed, TABLE_W, TABLE[c])) for c in TABLE}
    r = overhung([])
    return Rotor(r.sections, material=r.material, disks=r.disks, beam=r.beam,
                 bearings=[Bearing(0, name="left", **v)] + list(r.bearings))


def dense_eigenvalues(rotor, speed):
    """All eigenvalues of [[0, I], [-K, -(C + Omega G)]] z = s [[I, 0], [0, M]] z (scipy QZ)."""
    m = rotor.matrices()
    M, K, C, G = (np.asarray(a) for a in (m.M, m.K, m.C, m.G))
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -(C + speed * G)]])
    B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), M]])
    s = scipy.linalg.eig(A, B, right=False)
    return s[np.isfinite(s)]


def test_bearing_table_evaluated_at_each_speed_without_ross():
    """Reference: scipy QZ of the full pencil of the rotor with the table's coefficients taken by
    np.interp at each speed. lowest_modes, complex_modes and every tracked mode of the Campbell
    diagram at 0..3000 rad/s are its eigenvalues (rtol 1e-8); beyond the table all three warn, and the
    analyses without a speed refuse the table."""
    r = table_rotor()
    speeds = np.linspace(0.0, 3000.0, 4)
    cd = campbell(r, speeds, n_modes=6, harmonics=())
    for i, om in enumerate(speeds):
        ref = dense_eigenvalues(frozen_rotor(om), om)
        got = np.concatenate([cd.eigenvalues[i], lowest_modes(r, om, 6).eigenvalues])
        if om in (0.0, 3000.0):
            cm = complex_modes(r, om)
            got = np.concatenate([got, cm.eigenvalues[np.argsort(np.abs(cm.eigenvalues))][:12]])
        for s_got in got:
            assert np.min(np.abs(ref - s_got)) < 1e-8 * max(abs(s_got), 1.0), (om, s_got)
    f1 = lowest_modes(r, 3000.0, 4).frequencies
    f0 = lowest_modes(frozen_rotor(0.0), 3000.0, 4).frequencies
    assert np.max(np.abs(f1[:4] / f0[:4] - 1)) > 1e-3  # the table matters at this speed
    for call in (lambda: campbell(r, [1000.0, 3500.0], n_modes=2, harmonics=()),
                 lambda: lowest_modes(r, -10.0, 2), lambda: complex_modes(r, 3100.0)):
        with pytest.warns(UserWarning, match="extrapolating"):
            call()
    for call in (r.matrices, lambda: r.planar_matrices("x")):
        with pytest.raises(ValueError, match="at_speed"):
            call()
    assert r.at_speed(1500.0, warn=False).bearings[-1].kxy == pytest.approx(3.5e6, rel=1e-12)


def test_shaft_gyroscopic_false_leaves_only_the_disks_gyroscopics():
    """Reference: the disk's gyroscopic rows of the module docstring (Id rx'' + Omega Ip ry' = Mx,
    Id ry'' - Omega Ip rx' = My): without the shaft's gyroscopics G holds only +-Ip at the disk's
    (rx, ry), dense and sparse alike, and M (rotary inertia included) is unchanged."""
    with_shaft = overhung([])
    r = dataclasses.replace(with_shaft, shaft_gyroscopic=False)
    G = np.zeros((4 * r.n_nodes, 4 * r.n_nodes))
    G[4 * 11 + 2, 4 * 11 + 3], G[4 * 11 + 3, 4 * 11 + 2] = 0.12, -0.12
    np.testing.assert_array_equal(np.asarray(r.matrices().G), G)
    np.testing.assert_array_equal(sparse_matrices(r).G.toarray(), G)
    assert np.abs(np.asarray(with_shaft.matrices().G) - G).max() > 1e-4
    np.testing.assert_array_equal(np.asarray(r.matrices().M), np.asarray(with_shaft.matrices().M))


def test_layer_adds_to_its_element_without_ross():
    """Reference: superposition. The Rayleigh element's M, K and R are linear in (rho A, rho I) and
    E I, so a solid section with a hollow layer of the same material on two of its elements equals
    sections whose area and second moment are the sums (overrides): dense and sparse matrices alike
    (1e-12), and the total mass. A rotor with layers has no TOML form."""
    d, D, L = 0.04, 0.07, 0.1
    A0, I0 = np.pi * d**2 / 4, np.pi * d**4 / 64
    A1, I1 = np.pi * (D**2 - d**2) / 4, np.pi * (D**4 - d**4) / 64
    brg = [Bearing(0, 2e7, 3e7, 150.0, 250.0, kxy=1e6), Bearing(6, 4e7, 4e7, 300.0, 300.0)]
    disks = [Disk(4, 5.0, 0.02, 0.03)]
    base = [ShaftSection(L, d) for _ in range(6)]
    layered = Rotor(base, material=OUR_STEEL, disks=disks, bearings=brg, beam="rayleigh",
                    layers=[ShaftLayer(2, ShaftSection(L, D, d)), ShaftLayer(3, ShaftSection(L, D, d))])
    summed = Rotor([ShaftSection(L, d, area=A0 + A1 * (i in (2, 3)), second_moment=I0 + I1 * (i in (2, 3)))
                    for i in range(6)], material=OUR_STEEL, disks=disks, bearings=brg, beam="rayleigh")
    dense, sparse, ref = layered.matrices(), sparse_matrices(layered), summed.matrices()
    for f in ("M", "K", "C", "G"):
        r = np.asarray(getattr(ref, f))
        for got in (np.asarray(getattr(dense, f)), getattr(sparse, f).toarray()):
            np.testing.assert_allclose(got, r, rtol=0, atol=1e-12 * np.abs(r).max())
    assert float(layered.total_mass()) == pytest.approx(float(summed.total_mass()), rel=1e-13)
    assert np.abs(np.asarray(layered.matrices().K) - np.asarray(dataclasses.replace(layered, layers=()).matrices().K)).max() > 1.0
    with pytest.raises(ValueError, match="layers"):
        rotor_to_dict(layered)
    with pytest.raises(ValueError, match="out of range"):
        Rotor(base, material=OUR_STEEL, layers=[ShaftLayer(6, ShaftSection(L, D, d))])


def pedestal_rotor(table=False):
    """The overhung rotor with its right bearing (cross-coupled) tied to a 15 kg pedestal (support
    node 12) on a bearing to the ground; the left bearing constant or a table."""
    r = table_rotor() if table else overhung([])
    right = Bearing(8, 5e7, 4e7, 200.0, 250.0, kxy=2e6, kyx=-1e6, cxy=5.0, link=12)
    left = [] if table else [Bearing(0, 6e7, 5e7, 300.0, 350.0)]
    return dataclasses.replace(r, bearings=left + [right, Bearing(12, 2e8, 1.5e8, 4e3, 3e3, kxy=1e6)],
                               support_nodes=[SupportNode(15.0, "pedestal")])


def hand_matrices(rotor, speed):
    """M, K, C + Omega G of a rotor with one support node, assembled by hand: the free-free shaft
    (matrices(supports=False)) with the pedestal's x, y appended, and each bearing's law
    f_a = -B (u_a - u_b) (b: its link, or the ground) written into the rows of its two nodes."""
    free = rotor.matrices(supports=False)
    n4 = 4 * rotor.n_nodes
    N = n4 + 2
    M, K, D = (np.zeros((N, N)) for _ in range(3))
    M[:n4, :n4] = np.asarray(free.M)
    K[:n4, :n4] = np.asarray(free.K)
    D[:n4, :n4] = np.asarray(free.C) + speed * np.asarray(free.G)
    M[n4, n4] = M[n4 + 1, n4 + 1] = rotor.support_nodes[0].mass
    for b in rotor.at_speed(speed, warn=False).bearings:
        kb = np.array([[b.kxx, b.kxy], [b.kyx, b.kyy]])
        cb = np.array([[b.cxx, b.cxy], [b.cyx, b.cyy]])
        ends = [(4 * b.node if b.node < rotor.n_nodes else n4, 1.0)]
        if b.link is not None:
            ends.append((n4, -1.0))
        for ia, sa in ends:
            for ib, sb in ends:
                K[ia:ia + 2, ib:ib + 2] += sa * sb * kb
                D[ia:ia + 2, ib:ib + 2] += sa * sb * cb
    return M, K, D


def test_support_node_against_hand_assembly_without_ross():
    """Reference: scipy QZ of the pencil of hand_matrices (a constant rotor at 1500 rad/s, a table
    rotor at 0 and 3000 rad/s). Dense and sparse matrices equal it (1e-12), and lowest_modes, complex_modes and the tracked
    Campbell modes are its eigenvalues (rtol 1e-8). Free-free the pedestal is left out; the AMB plant,
    the TOML form and a support node tied to no bearing are refused."""
    from rotorjax.plants.flexshaft import FlexShaftPlant

    for table in (False, True):
        r = pedestal_rotor(table)
        speeds = np.array([0.0, 3000.0]) if table else np.array([1500.0])
        cd = campbell(r, speeds, n_modes=6, harmonics=())
        for i, om in enumerate(speeds):
            M, K, D = hand_matrices(r, om)
            if not table:
                dense, sparse = r.matrices(), sparse_matrices(r)
                for got, ref in ((dense.M, M), (dense.K, K), (np.asarray(dense.C) + om * np.asarray(dense.G), D),
                                 (sparse.M.toarray(), M), (sparse.K.toarray(), K),
                                 (sparse.C.toarray() + om * sparse.G.toarray(), D)):
                    np.testing.assert_allclose(np.asarray(got), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
            N = M.shape[0]
            A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -D]])
            B = np.block([[np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), M]])
            ref = scipy.linalg.eig(A, B, right=False)
            ref = ref[np.isfinite(ref)]
            cm = complex_modes(r, om)
            got = np.concatenate([cd.eigenvalues[i], lowest_modes(r, om, 6).eigenvalues,
                                  cm.eigenvalues[np.argsort(np.abs(cm.eigenvalues))][:12]])
            for s_got in got:
                assert np.min(np.abs(ref - s_got)) < 1e-8 * max(abs(s_got), 1.0), (table, om, s_got)
    r = pedestal_rotor()
    assert np.asarray(r.planar_matrices("x", supports=False)[0]).shape == (2 * r.n_nodes,) * 2
    assert lowest_modes(r, 0.0, 4, supports=False).rigid.sum() == 4
    with pytest.raises(ValueError, match="support nodes"):
        FlexShaftPlant.from_rotor(r, (0, 8), (1, 9))
    with pytest.raises(ValueError, match="support_nodes"):
        rotor_to_dict(r)
    with pytest.raises(ValueError, match="tied to no bearing"):
        dataclasses.replace(r, support_nodes=r.support_nodes * 2)
    with pytest.raises(ValueError, match="own node"):
        Bearing(3, 1e6, 1e6, link=3)


# ------------------------------------------------------------------ long tier (ROSS's own examples)
def test_rotor_example_modes_and_campbell(needs_ross):
    """ross.rotor_example (6 Timoshenko elements, 2 disks, anisotropic bearings): lateral modes at 0
    and 400 rad/s and the Campbell diagram over 0..400 rad/s to 1e-9."""
    r = quiet(ross.rotor_example)
    ours = from_ross(r)
    assert ours.beam == "timoshenko" and ours.n_nodes == 7 and not ours.is_isotropic()
    compare_modes(r, ours, (0.0, 400.0), num_modes=16, rtol=1e-9)
    compare_campbell(r, ours, np.linspace(0.0, 400.0, 11), rtol=1e-9)


def test_compressor_modes_and_campbell(needs_ross):
    """ROSS's compressor_example as shipped (56 nodes, 7 disks, 14 speed-dependent, cross-coupled
    bearings and seals; its sleeves a second ShaftElement on the nodes of 36 elements, E = 6.9 kPa)
    imported once, its tables evaluated at each speed: run_modal at 500 and 1000 rad/s and
    run_campbell over 100..1200 rad/s, frequencies to 1e-7."""
    r = quiet(ross.compressor_example)
    ours = from_ross(r)
    assert len(ours.bearing_tables) == 14 and len(ours.layers) == 36 and ours.n_nodes == 56
    compare_modes(r, ours, (500.0, 1000.0), num_modes=24, rtol=1e-7)
    compare_campbell(r, ours, np.linspace(100.0, 1200.0, 6), rtol=1e-7)


# ------------------------------------------------------------------ UCS map and level 1 (run_ucs, run_level1)
def amb_rotor(rated_w=None):
    """rotor_example's geometry on two MagneticBearingElements (PD gains: frequency-dependent kxx, cxx)."""
    shaft = [ross.ShaftElement(0.25, 0.0, 0.05, material=STEEL) for _ in range(6)]
    disks = [ross.DiskElement.from_geometry(n=2, material=STEEL, width=0.07, i_d=0.05, o_d=0.28),
             ross.DiskElement.from_geometry(n=4, material=STEEL, width=0.07, i_d=0.05, o_d=0.28)]
    mb = [ross.MagneticBearingElement(n=n, g0=1e-3, i0=1.0, ag=1e-4, nw=200, kp_pid=3e4, kd_pid=30.0, tag=f"amb{n}")
          for n in (0, 6)]
    return ross.Rotor(shaft, disks, mb, rated_w=rated_w)


def test_ucs_map_is_run_ucs(needs_ross):
    """rotor_example and the rotor on MagneticBearingElements: run_ucs' critical speeds over 1e6..1e11 N/m
    (1e4..1e9 N/m for the AMBs) are ucs_map's to 1e-8. ROSS intersects the polylines of its grid with the first bearing's lines; where
    that line lies on a grid point (rotor_example's kxx = 1e6) its crossing is ours to 1e-8, and on the AMB's
    table ours solve Omega = omega(k(Omega)) within the polyline's error (5e-2)."""
    from rotorjax.fem import ucs_map

    for r, (lo, hi) in ((quiet(ross.rotor_example), (6, 11)), (amb_rotor(), (4, 9))):
        u = quiet(r.run_ucs, stiffness_range=(lo, hi), num=20)
        m = ucs_map(from_ross(r), np.logspace(lo, hi, 20), 4)
        np.testing.assert_allclose(m.critical_speeds.T, u.wn, rtol=1e-8)
        ours = [x for x in m.intersections if x.bearing == 0 and 10.0**lo <= x.stiffness <= 10.0**hi]
        ys = sorted(u.intersection_points["y"])
        assert len(ys) == len(ours) > 0
        for y, x in zip(ys, sorted(ours, key=lambda x: x.speed)):
            g = (np.log10(x.stiffness) - lo) * 19 / (hi - lo)
            on_grid = abs(g - round(g)) < 1e-9
            assert abs(x.speed / y - 1) < (1e-8 if on_grid else 5e-2), (x, y)


def test_level1_is_run_level1(needs_ross):
    """run_level1 at 500 rad/s, Q = 0..2e5 N/m at node 3: rotor_example's geometry on damped bearings and on
    MagneticBearingElements (their coefficients at the rated speed): log decrements to 1e-7."""
    from rotorjax.fem import level1

    brg = [ross.BearingElement(n, kxx=1e6, kyy=0.8e6, cxx=500.0) for n in (0, 6)]
    base = quiet(ross.rotor_example)
    for r in (ross.Rotor(base.shaft_elements, base.disk_elements, brg, rated_w=500.0), amb_rotor(500.0)):
        ref = quiet(r.run_level1, n=3, stiffness_range=(0.0, 2e5), num=5)
        got = quiet(level1, from_ross(r), 500.0, np.linspace(0.0, 2e5, 5), 3)
        np.testing.assert_allclose(got.log_decrement, ref.log_dec, rtol=0, atol=1e-7)


# ------------------------------------------------------------------ unbalance response and AMB sensitivity
def test_unbalance_response_is_run_unbalance_response(needs_ross):
    """run_unbalance_response of two unbalances (node 3: 1e-3 kg m at 0 rad, node 2: 5e-4 kg m at 1 rad)
    over 10..900 rad/s (60 speeds): rotor_example, the table rotor (speed-dependent, cross-coupled bearing)
    and the rotor on MagneticBearingElements; the complex responses at x, y of nodes 0, 2, 3, 6 to 1e-8
    relative (amplitude and phase)."""
    from rotorjax.fem import rotor_unbalance_response

    w = np.linspace(10.0, 900.0, 60)
    nodes = (0, 2, 3, 6)
    for r in (quiet(ross.rotor_example), small_rotor(), amb_rotor()):
        ref = quiet(r.run_unbalance_response, [3, 2], [1e-3, 5e-4], [0.0, 1.0], frequency=w)
        got = quiet(rotor_unbalance_response, from_ross(r), w, [(3, 1e-3, 0.0), (2, 5e-4, 1.0)],
                    probes=[(n, c) for n in nodes for c in ("x", "y")], check_stability=False)
        R = np.stack([ref.forced_resp[6 * n + k] for n in nodes for k in (0, 1)], axis=1)
        np.testing.assert_allclose(got.amplitude, np.abs(R), rtol=1e-8)
        assert np.max(np.abs(np.angle(got.phasors / R))) < 1e-8


def test_amb_sensitivity_vs_run_amb_sensitivity(needs_ross):
    """run_amb_sensitivity of amb_rotor at 300 rad/s (the chirp 1..150 Hz over 2 s, dt = 1e-4 s, one AMB)
    against rotor_amb_sensitivity of the loop ROSS integrates (AMBLaw.from_ross(as_simulated=True)). ROSS
    estimates S from one FFT of one fast sweep of a lightly damped loop (no averaging, leakage, the sweep's
    transient; longer sweeps stop in its Newmark solver), so its curve is noisy (median difference of |S|
    over 2..120 Hz about 26 %, docs/response.md): the peak's frequency is ours within the FFT's resolution
    (0.5 Hz) and its height within 10 %. The exact S of ROSS' frequency-domain element (its ks with the
    other sign) peaks elsewhere (8.0 Hz, 27 % higher)."""
    from rotorjax.fem import ross_amb_laws, rotor_amb_sensitivity, rotor_sensitivity_margins

    r = amb_rotor()
    res = quiet(r.run_amb_sensitivity, speed=300.0, t_max=2.0, dt=1e-4, disturbance_amplitude=1e-5,
                disturbance_min_frequency=1.0, disturbance_max_frequency=150.0, amb_tags=["amb0"], verbose=0)
    f = np.asarray(res.sensitivities_frequencies)
    band = (f >= 2.0) & (f <= 120.0)
    rot, laws = ross_amb_laws(r, as_simulated=True)
    S = np.asarray(rotor_amb_sensitivity(rot, laws, [300.0], 2 * np.pi * f[band]))[0]
    for j, axis in ((0, "x"), (1, "y")):
        ref = np.asarray(res.sensitivities["amb0"][axis])[band]
        k, kr = np.argmax(np.abs(S[:, j])), np.argmax(np.abs(ref))
        assert abs(f[band][k] - f[band][kr]) <= 0.5 + 1e-9
        assert abs(np.abs(S[k, j]) / np.abs(ref[kr]) - 1) < 0.10
    m = rotor_sensitivity_margins(rot, laws, [300.0], 2 * np.pi * f[band])
    assert m.stable.all() and m.labels == ("amb0.v", "amb0.w", "amb6.v", "amb6.w")
    np.testing.assert_allclose(m.peak_db[0, 0], 20 * np.log10(np.abs(S[:, 0]).max()), rtol=1e-12)
