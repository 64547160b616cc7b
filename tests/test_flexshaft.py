"""Flexible shaft on AMBs (Section 5.3, Figures 6.21-6.33): each test names its independent reference.

- the modal plant against the full FE model (rotorjax.fem matrices, numpy): eigenvalues at
  low frequency and a gyroscopic cross-coupling frequency response (sign convention);
- the plant's A (jax.jacfwd of the vector field) against Model.m's assembly typed in numpy;
- AMB constants against finite differences of Eq. 5.72, amplifier against Eq. 5.86 and its
  closed-form step response;
- an ADR run against scipy solve_ivp of the equations written out in numpy;
- every scenario's verdict under the presets ``fe`` and ``listing``; where it differs from the
  thesis, the documented cause against a closed form (forced response from a numpy solve,
  growth rate from numpy eigenvalues).
"""

import math

import jax
import numpy as np
import pytest
import scipy.integrate

import rotorjax
import rotorjax.cli
from rotorjax import scenarios
from rotorjax.fem import load_rotor, thesis_shaft
from rotorjax.models import get_model
from rotorjax.plants.flexshaft import (
    GAP,
    H1,
    H2,
    IB_LISTING,
    KA,
    MU0,
    TAU_LISTING,
    TAU_TABLE,
    FlexShaftPlant,
    amb_stiffness,
)

SPEC = get_model("flexshaft")
PRESETS = ("fe", "listing")
EXAMPLE = "examples/two_disk_rotor.toml"


# ---- independent references ------------------------------------------------------------------
def model_m(plant, zeta, omega):
    """Model.m's ``a1``/``ac`` and ``b1``, typed in numpy loop by loop (amb_flexible picks Eq. 5.66
    (all modes) or the listing's rigid-modes-only loops)."""
    nm = plant.n_modes
    om = np.asarray(plant.frequencies)
    gamm = np.asarray(plant.gamma)
    phi_b1, phi_b2 = np.asarray(plant.phi_bearing)
    n_amb = nm if float(plant.amb_flexible) == 1.0 else plant.n_rigid
    mu, Ag, N, d, ib = MU0, float(plant.Ag), float(plant.N), float(plant.d), float(plant.IB)
    rKx = np.zeros((4, nm))
    lKx = np.zeros((4, nm))
    rKi = np.zeros(nm)
    lKi = np.zeros(nm)
    for j in range(4):
        for i in range(n_amb):
            rKx[j, i] = 2.0 * Ag * mu * (N * ib) ** 2 / d**3 * phi_b1[i]
            lKx[j, i] = 2.0 * Ag * mu * (N * ib) ** 2 / d**3 * phi_b2[i]
    for i in range(n_amb):
        rKi[i] = 2.0 * Ag * mu * N**2 / d**2 * phi_b1[i]
        lKi[i] = 2.0 * Ag * mu * N**2 / d**2 * phi_b2[i]
    damp = np.zeros((2 * nm, 2 * nm))
    damp[:nm, nm:] = -gamm * omega
    damp[nm:, :nm] = gamm * omega
    stiffcc = np.zeros((2 * nm, 2 * nm))
    stiffkx = np.zeros((2 * nm, 2 * nm))
    stiffki = np.zeros((2 * nm, 4))
    for i in range(nm):
        stiffcc[i, i + nm] = omega * zeta * om[i]
        stiffcc[i + nm, i] = -omega * zeta * om[i]
        for j in range(n_amb):
            stiffkx[i, j] = (rKx[0, i] + rKx[1, i]) * phi_b1[j] + (lKx[0, i] + lKx[1, i]) * phi_b2[j]
            stiffkx[i + nm, j + nm] = (rKx[2, i] + rKx[3, i]) * phi_b1[j] + (lKx[2, i] + lKx[3, i]) * phi_b2[j]
        stiffki[i, 0] = rKi[i]
        stiffki[nm + i, 1] = rKi[i]
        stiffki[i, 2] = lKi[i]
        stiffki[nm + i, 3] = lKi[i]
    n = 4 * nm + 4
    a = np.zeros((n, n))
    for i in range(nm):
        a[i + 2 * nm, i] = -om[i] ** 2
        a[i + 3 * nm, i + nm] = -om[i] ** 2
    a3 = np.zeros((n, n))
    a3[: 2 * nm, 2 * nm: 4 * nm] = np.eye(2 * nm)
    a3[2 * nm: 4 * nm, : 2 * nm] = stiffkx + stiffcc
    a3[2 * nm: 4 * nm, 2 * nm: 4 * nm] = -damp
    a3[2 * nm: 4 * nm, 4 * nm:] = stiffki
    for i in range(nm):
        a3[i + 2 * nm, i + 2 * nm] = -zeta * om[i]
        a3[i + 3 * nm, i + 3 * nm] = -zeta * om[i]
    ac = a3 + a
    pole = 1.0 / float(plant.tau)
    for k in range(4):
        ac[4 * nm + k, 4 * nm + k] = -pole
    b1 = np.zeros((n, 4))
    for k in range(4):
        b1[4 * nm + k, k] = pole * 2.0 * ib  # rk3*(rib(1)+rib(2)) with rk3 = 1/tau
    return ac, b1


def fe_state_space(rotor, plant, omega, bearing_idx, spin=-1.0):
    """Full FE model (all 4n DOF) with the linear AMB springs and the four current states, numpy.

    ``M q'' + spin Omega G q' + (K - Kx sum_b e_b e_b^T) q = Ki sum_b e_b z_b``; spin = -1 is the
    thesis' spin direction (Eq. 5.64: FE convention with Omega -> -Omega).
    """
    mats = rotor.matrices(supports=False)
    M, K, G = (np.asarray(m) for m in (mats.M, mats.K, mats.G))
    nd = M.shape[0]
    Kx, Ki = (float(v) for v in amb_stiffness(plant.Ag, plant.N, plant.d, plant.IB))
    K = K.copy()
    E = np.zeros((nd, 4))  # current states (x1, y1, x2, y2)
    for b, node in enumerate(bearing_idx):
        for ax, which in enumerate((0, 1)):
            dof = 4 * node + which
            K[dof, dof] -= Kx
            E[dof, 2 * b + ax] = Ki
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * nd + 4, 2 * nd + 4))
    A[:nd, nd: 2 * nd] = np.eye(nd)
    A[nd: 2 * nd, :nd] = -Minv @ K
    A[nd: 2 * nd, nd: 2 * nd] = -Minv @ (spin * omega * G)
    A[nd: 2 * nd, 2 * nd:] = Minv @ E
    A[2 * nd:, 2 * nd:] = -np.eye(4) / float(plant.tau)
    return A, M, K, G


def low_eigs(A, limit):
    ev = np.linalg.eigvals(A)
    ev = ev[np.abs(ev) < limit]
    return ev[np.lexsort((ev.imag, np.round(ev.real, 6)))]


@pytest.fixture(scope="module")
def shaft():
    return thesis_shaft()


@pytest.fixture(scope="module")
def bare(shaft):
    """8-mode plant of the thesis shaft, AMB on all modes, no levitation, Omega = 150 rad/s."""
    return FlexShaftPlant.from_rotor(shaft, ("54", "34"), ("51", "30"), ((43, 0.0, 0.0),), n_modes=8,
                                     design=False, omega=150.0, levitation=0.0)


# ---- the plant against the full FE model ---------------------------------------------------------
def test_modal_plant_eigenvalues_vs_full_fe(shaft, bare):
    """Eigenvalues below 150 1/s (AMB rigid-body modes and the first flexible pair) of the 8-mode
    plant vs numpy eig of the full 292-DOF FE state space (modal truncation only)."""
    A_fe, *_ = fe_state_space(shaft, bare, 150.0, (53, 33))
    A_m, _ = (np.asarray(m) for m in bare.linearise())
    ev_fe, ev_m = low_eigs(A_fe, 150.0), low_eigs(A_m, 150.0)
    assert len(ev_fe) == len(ev_m) == 12
    np.testing.assert_allclose(ev_m, ev_fe, rtol=1e-4, atol=1e-6)


def test_gyroscopic_sign_vs_full_fe(shaft, bare):
    """x-force to y-displacement at 20 rad/s (zero without gyroscopics): the modal plant matches the
    FE model spinning the thesis' way (Omega -> -Omega in the FE convention), not the other way."""
    w = 20.0
    nm = bare.n_modes
    # modal plant: unit force at node 44 in x, displacement y at sensor node 51
    F = np.zeros(bare.n_states, dtype=complex)
    F[2 * nm: 3 * nm] = np.asarray(bare.phi_imbalance)[0]
    A_m = np.asarray(bare.linearise()[0])
    X = np.linalg.solve(1j * w * np.eye(bare.n_states) - A_m, F)
    y_modal = np.asarray(bare.sensor_matrix())[1] @ X
    for spin, same in ((-1.0, True), (1.0, False)):
        _, M, K, G = fe_state_space(shaft, bare, 150.0, (53, 33), spin=spin)
        f = np.zeros(M.shape[0], dtype=complex)
        f[4 * 43 + 0] = 1.0
        q = np.linalg.solve(-w**2 * M + 1j * w * spin * 150.0 * G + K, f)
        y_fe = q[4 * 50 + 1]
        assert abs(y_fe) > 1e-8
        assert (abs(y_modal - y_fe) < 0.02 * abs(y_fe)) == same, (spin, y_modal, y_fe)


# ---- A, B against Model.m typed in numpy ----------------------------------------------------------
@pytest.mark.parametrize("preset", ("fe", "listing"))
def test_state_matrix_vs_model_m(preset):
    """jax.jacfwd of the vector field (levitation off) equals Model.m's ac and b1; eigenvalues vs numpy."""
    p = SPEC.make_plant(preset, {"zeta": 0.01, "levitation": 0.0})
    A, B = (np.asarray(m) for m in p.linearise())
    ac, b1 = model_m(p, 0.01, 150.0)
    np.testing.assert_allclose(A, ac, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(B, b1, rtol=1e-12)
    ev = np.sort_complex(np.linalg.eigvals(A))
    np.testing.assert_allclose(ev, np.sort_complex(np.linalg.eigvals(ac)), rtol=1e-8, atol=1e-8)


def test_levitation_stabilises_without_internal_damping():
    """KF (mirror design on a1, current columns zeroed): max Re of a1 - b1 KF is ~0 (numpy)."""
    for preset in ("fe", "listing"):
        p = SPEC.make_plant(preset, {"zeta": 0.0})
        a1, b1 = model_m(p, 0.0, 150.0)
        K = np.asarray(p.KF)
        assert np.all(K[:, 16:] == 0)
        assert np.max(np.linalg.eigvals(a1).real) > 10.0  # the bare AMB is unstable
        assert np.max(np.linalg.eigvals(a1 - b1 @ K).real) < 1e-3


# ---- AMB and amplifier -----------------------------------------------------------------------------
def test_amb_constants_vs_finite_differences_of_eq_5_72():
    """Kx, Ki vs central differences of mu0 Ag N^2 (I1^2/(d-x)^2 - I2^2/(d+x)^2) at the bias point."""
    Ag, N, d, IB = 3.2258e-4, 160.0, GAP, IB_LISTING

    def force(x, i1, i2):
        return MU0 * Ag * N**2 * ((IB + i1) ** 2 / (d - x) ** 2 - (IB + i2) ** 2 / (d + x) ** 2)

    h = 1e-9
    kx_fd = (force(h, 0, 0) - force(-h, 0, 0)) / (2 * h)
    # z = IB i1 - IB i2; a differential current i1 = -i2 = c gives z = 2 IB c
    c = 1e-7
    ki_fd = (force(0, c, -c) - force(0, -c, c)) / (2 * (2 * IB * c))
    Kx, Ki = amb_stiffness(Ag, N, d, IB)
    np.testing.assert_allclose(Kx, kx_fd, rtol=1e-6)
    np.testing.assert_allclose(Ki, ki_fd, rtol=1e-6)


def test_amplifier_time_constants():
    """Reference: Table 5.3's printed tau = 2.53e-5 s, and Model.m's lines typed in: rk2 = 2 pi (rba2 +
    rba1 rd) = 1/tau, rk3 = rka rk2 (rba1 = 2.87e6, rba2 = 2700, rd = 1.25e-3 m, rka = 0.45)."""
    rk2 = 2.0 * math.pi * (2700.0 + 2.87e6 * 1.25e-3)
    np.testing.assert_allclose(TAU_TABLE, 2.53e-5, rtol=2e-3)
    np.testing.assert_allclose(1.0 / TAU_TABLE, rk2, rtol=1e-14)
    np.testing.assert_allclose(1.0 / TAU_LISTING, 0.45 * rk2, rtol=1e-14)
    np.testing.assert_allclose(IB_LISTING, 0.5 * 0.45, rtol=1e-14)  # rib = rvb rka, rvb = 0.5 V


@pytest.mark.parametrize("preset", ("fe", "listing"))
def test_amplifier_step_response_vs_closed_form(preset):
    """The plant's current state under a step command u0 (levitation off, shaft held at rest by
    zero initial state and t << mechanical time scales): scipy LSODA of free_dynamics vs
    z(t) = 2 IB u0 (1 - exp(-t/tau)), the linearised Eq. 5.86."""
    p = SPEC.make_plant(preset, {"levitation": 0.0})
    u0 = np.array([0.1, -0.2, 0.3, 0.05])
    f = jax.jit(lambda x: p.free_dynamics(0.0, x, u0))
    tau = float(p.tau)
    ts = np.array([0.25, 1.0, 3.0]) * tau
    sol = scipy.integrate.solve_ivp(lambda t, x: np.asarray(f(x)), (0, ts[-1]), np.zeros(p.n_states),
                                    method="LSODA", t_eval=ts, rtol=1e-11, atol=1e-14)
    z = sol.y[-4:].T
    expected = 2 * float(p.IB) * u0[None, :] * (1 - np.exp(-ts / tau))[:, None]
    np.testing.assert_allclose(z, expected, rtol=1e-7)


def test_amplifier_linearises_eq_5_86():
    """Eq. 5.86/5.87 per coil, di/dt = (kA v - i) 2 pi (h2 + h1 gap), with v = vB +- u/kA:
    d(IB i1 - IB i2)/dt by central differences equals the plant's z row (text tau)."""
    IB, d = IB_LISTING, GAP
    vB = IB / KA

    def coil_rates(i1, i2, u, y):
        a1 = 2 * math.pi * (H2 + H1 * (d - y))
        a2 = 2 * math.pi * (H2 + H1 * (d + y))
        return (KA * (vB + u / KA) - (IB + i1)) * a1, (KA * (vB - u / KA) - (IB + i2)) * a2

    def zdot(i1, i2, u, y):
        r1, r2 = coil_rates(i1, i2, u, y)
        return IB * r1 - IB * r2

    h = 1e-6
    dz_du = (zdot(0, 0, h, 0) - zdot(0, 0, -h, 0)) / (2 * h)
    dz_dy = (zdot(0, 0, 0, h) - zdot(0, 0, 0, -h)) / (2 * h)
    # the current state: i1 = -i2 = c, z = 2 IB c
    dz_dz = (zdot(h, -h, 0, 0) - zdot(-h, h, 0, 0)) / (2 * (2 * IB * h))
    np.testing.assert_allclose(dz_du, 2 * IB / TAU_TABLE, rtol=1e-8)
    np.testing.assert_allclose(dz_dz, -1 / TAU_TABLE, rtol=1e-8)
    assert abs(dz_dy) < 1e-6 * abs(dz_du)  # the gap dependence drops out at the bias point


# ---- ADR run against scipy ---------------------------------------------------------------------------
def test_adr_run_vs_scipy(sim):
    """0.3 s of ADR (dG = 2e5, dH = 5e4, nd = 3, imbalance, zeta = 0.01, preset listing):
    rotorjax.simulate (Tsit5) vs scipy LSODA of x' = (ac - b1 KF) x + b1 (Gp CG x + Hp phi) + f,
    Gp' = -dG eyG eyG^T, Hp' = -dH eyH phi^T, with A, B from Model.m typed in numpy."""
    p = SPEC.make_plant("listing", {"zeta": 0.01, "u": 0.001, "omega": 150.0})
    adr = SPEC.make_adr("listing", p, dG=2e5, dH=5e4, nd=3)
    loop = rotorjax.ClosedLoop(p, adr)
    x0 = np.asarray(SPEC.default_x0(p))
    t_end = 0.3
    r = sim(loop, x0, t_end, rotorjax.SolverSettings(sample_rate=100.0))
    ac, b1 = model_m(p, 0.01, 150.0)
    A = ac - b1 @ np.asarray(p.KF)
    CG, CH = np.asarray(adr.CG), np.asarray(adr.CH)
    nm, n = 4, 20
    phi_imb = np.asarray(p.phi_imbalance)[0]
    w = 2 * math.pi * 150.0

    def rhs(t, y):
        x, Gp, Hp = y[:n], y[n:n + 16].reshape(4, 4), y[n + 16:].reshape(4, 3)
        phi = np.array([math.sin(w * t), math.cos(w * t), 1.0])
        eyG, eyH = CG @ x, CH @ x
        dx = A @ x + b1 @ (Gp @ eyG + Hp @ phi)
        F = 0.001 * 150.0**2
        dx[2 * nm:3 * nm] += phi_imb * F * math.cos(w * t)
        dx[3 * nm:4 * nm] += phi_imb * F * math.sin(w * t)
        return np.concatenate([dx, (-2e5 * np.outer(eyG, eyG)).ravel(), (-5e4 * np.outer(eyH, phi)).ravel()])

    ts = np.asarray(r.ts)
    sol = scipy.integrate.solve_ivp(rhs, (0, t_end), np.concatenate([x0, np.zeros(28)]), method="LSODA",
                                    t_eval=ts, rtol=1e-10, atol=1e-14)
    disp_ref = np.stack([np.asarray(p.sensor_matrix()) @ sol.y[:n, k] for k in range(len(ts))])
    disp = np.asarray(r.displacements)[:, [0, 2, 1, 3]]  # (x_p1, x_p2, y_p1, y_p2) -> (x_p1, y_p1, x_p2, y_p2)
    np.testing.assert_allclose(disp, disp_ref, atol=1e-8 * np.max(np.abs(disp_ref)) + 1e-11, rtol=1e-5)
    Gp_ref = sol.y[n:n + 16, -1].reshape(4, 4)
    Hp_ref = sol.y[n + 16:, -1].reshape(4, 3)
    assert np.max(np.abs(Gp_ref)) > 1e-6 and np.max(np.abs(Hp_ref)) > 1e-6  # both laws act
    np.testing.assert_allclose(np.asarray(r.controller_states.Gp[-1]), Gp_ref, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(np.asarray(r.controller_states.Hp[-1]), Hp_ref, rtol=1e-5, atol=1e-12)


# ---- scenarios ----------------------------------------------------------------------------------------
def _loop_matrix(plant):
    """The loop without ADR (levitation only), ``ac - b1 KF``, with Model.m's ac, b1 typed in
    (model_m) and the plant's levitation gain KF."""
    ac, b1 = model_m(plant, float(plant.zeta), float(plant.omega))
    return ac - b1 @ np.asarray(plant.KF)


def _forced_amplitude(loop):
    """Closed-form steady imbalance response at the sensors of the loop without ADR (numpy solve), m."""
    p = loop.plant
    A = _loop_matrix(p)
    w = float(p.synchronous_frequency)
    F = np.asarray(p.forcing(0.0)) - 1j * np.asarray(p.forcing(math.pi / (2 * w)))
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
    return float(np.max(np.abs(np.asarray(p.sensor_matrix()) @ X)))


def _exact_hit_time(loop, x0, t_max=0.05, dt=1e-5):
    """First time the exact trajectory of the loop without ADR (matrix exponential of the
    homogeneous part plus the harmonic particular solution, numpy/scipy) reaches the clearance."""
    import scipy.linalg

    p = loop.plant
    A = _loop_matrix(p)
    w = float(p.synchronous_frequency)
    F = np.asarray(p.forcing(0.0)) - 1j * np.asarray(p.forcing(math.pi / (2 * w)))
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
    C = np.asarray(p.sensor_matrix())
    Phi = scipy.linalg.expm(A * dt)
    h = np.asarray(x0, dtype=float) - X.real
    for k in range(int(t_max / dt) + 1):
        t = k * dt
        if np.max(np.abs(C @ (h + (X * np.exp(1j * w * t)).real))) >= float(p.clearance):
            return t
        h = Phi @ h
    return np.inf


def _max_real(loop):
    """Largest real part of the eigenvalues of the loop without ADR (numpy, _loop_matrix)."""
    return float(np.max(np.linalg.eigvals(_loop_matrix(loop.plant)).real))


@pytest.fixture(scope="module")
def runs(sim):
    cache = {}

    def run(name, preset):
        if (name, preset) not in cache:
            s = scenarios.get(name)
            loop = s.build(preset)
            cache[(name, preset)] = (s, loop, sim(loop, SPEC.default_x0(loop.plant), s.t_end,
                                                  rotorjax.SolverSettings()))
        return cache[(name, preset)]

    return run


def _printed_tolerance(number):
    """Half a unit in the last digit a number is printed with ("0.0045" -> 5e-5, "8.2e-11" -> 5e-13)."""
    mantissa, _, exponent = number.lower().partition("e")
    return 0.5 * 10.0 ** (int(exponent or 0) - len(mantissa.partition(".")[2]))


def _linear_states(plant, ts):
    """The exact trajectory e^{A t} (x0 - Re X) + Re(X e^{i w t}) of the non-adaptive loop on the
    uniform grid ``ts`` (scipy expm, A = _loop_matrix; X the harmonic response to the forcing)."""
    import scipy.linalg

    A = _loop_matrix(plant)
    w = float(plant.synchronous_frequency)
    F = np.asarray(plant.forcing(0.0)) - 1j * np.asarray(plant.forcing(math.pi / (2 * w)))
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
    h = scipy.linalg.expm(A * ts[0]) @ (np.asarray(SPEC.default_x0(plant), float) - X.real)
    Phi = scipy.linalg.expm(A * (ts[1] - ts[0]))
    out = np.empty((ts.size, A.shape[0]))
    for k in range(ts.size):
        out[k] = h
        h = Phi @ h
    return out + (np.exp(1j * w * ts)[:, None] * X[None, :]).real, X


def _independent_cause(s, preset, loop, r):
    """The documented cause of a disagreement under ``preset``, computed here (numpy/scipy with
    Model.m typed in); asserts the cause's relation on our run ``r`` and returns the quantities the
    cause text prints ({key of Disagreement.stated: value})."""
    d = s.disagreements[preset]
    kind = type(d.check).__name__
    m, p = r.metrics, loop.plant
    C = np.asarray(p.sensor_matrix())
    t_act = min([t for t, g in ((s.t_on_G, s.dG), (s.t_on_H, s.dH)) if g] or [math.inf])
    if kind == "GapBeforeControl":  # the exact trajectory without ADR reaches the gap when our run does
        t_lin = _exact_hit_time(loop, SPEC.default_x0(p))
        assert bool(r.stopped) and abs(float(m.t_final) - t_lin) <= 5e-4 + 0.05 * t_lin
        _, X = _linear_states(p, np.array([0.0, 1e-5]))
        # the loop is the linear one until ADR starts: a crossing before then is a touchdown
        return {"verdict": "unstable" if t_lin < min(t_act, s.t_end) else None, "measured": t_lin,
                "forced_amplitude_mm": float(np.abs(C @ X).max()) * 1e3}
    if kind == "AdaptationTooSlow":  # the run grows at the rate of the loop without ADR; Gp stays small
        re = float(np.max(np.linalg.eigvals(_loop_matrix(p)).real))
        g = float(m.growth_rate)
        t_end = float(m.t_final)  # the run's end: s.t_end, or the gap after a second of adapting
        assert re > 0 and (t_end == s.t_end) != bool(r.stopped) and t_end >= s.t_on_G + 1.0
        assert abs(g - re) <= d.check.rtol * re
        # Gp(t_end) = -dG int eyG eyG^T dt along the exact linear trajectory (trapezoid, ~2e-4 s) from t_on_G
        ts = np.linspace(s.t_on_G, t_end, int(round((t_end - s.t_on_G) / 2e-4)) + 1)
        CG = np.asarray(loop.controller.CG)
        e = _linear_states(p, ts)[0] @ CG.T
        G = float(rotorjax.get_param(loop, "dG")) * np.trapezoid(e[:, :, None] * e[:, None, :], ts, axis=0)
        gain = float(np.abs(G).max())
        gp = float(np.max(np.abs(np.asarray(r.controller_states.Gp[-1]))))
        np.testing.assert_allclose(gp, gain, rtol=0.15)
        # the run grows at the rate of the loop without ADR (above): unstable where that rate is
        # above the verdict's 0.1 1/s
        return {"verdict": "unstable" if re > 0.1 else None, "measured": g, "reference": re, "gain_linear": gain}
    raise AssertionError(f"{s.name} {preset}: no independent check of a {kind} cause in this file")


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("name", scenarios.names("flexshaft"))
def test_verdict(runs, name, preset):
    """Reference: the thesis' verdict (Chapter 6), except where a disagreement is documented: there
    the verdict comes from the cause computed here (_independent_cause: the exact linear
    trajectory's gap time before ADR starts, or the run's growth rate against numpy eigenvalues and
    the final Gp against its closed-form value along that trajectory, 15 %), never from the
    disagreement's record; the cause holds on this run and reproduces the numbers it prints.
    Without ADR and imbalance the verdict also follows the sign of the linear loop's largest real
    part (numpy). The linear rows under every preset: tests/test_row_references.py."""
    s, loop, r = runs(name, preset)
    m = r.metrics
    assert bool(r.success)
    d = s.disagreements.get(preset)
    if d is None:
        assert m.verdict == s.thesis_verdict, (name, preset, m.as_dict())
    else:
        computed = _independent_cause(s, preset, loop, r)
        assert m.verdict == computed["verdict"] != s.thesis_verdict, (name, preset, m.as_dict())
        for key, number in d.stated.items():
            tol = _printed_tolerance(number) + 1e-9 * abs(float(number))
            assert abs(computed[key] - float(number)) <= tol, (name, preset, key, number, computed[key])
    if s.controller == "none" and float(loop.plant.u) == 0.0:
        assert (_max_real(loop) > 0.1) == (m.verdict == "unstable")


@pytest.mark.parametrize("name", ("fig6.26", "fig6.27"))
def test_imbalance_gap_cause(runs, name):
    """Under the fe (text) preset the forced imbalance response at Omega (numpy) exceeds the gap."""
    s, loop, r = runs(name, "fe")
    assert _forced_amplitude(loop) > float(loop.plant.clearance)
    assert bool(r.stopped)


def test_fe_listing_fig627_persistent_sync(sim):
    """fe_listing (2 pi Omega forcing): fig6.27's persistent synchronous vibration equals the
    closed-form forced response (numpy) within 5 %."""
    s = scenarios.get("fig6.27")
    loop = s.build("fe_listing")
    r = sim(loop, SPEC.default_x0(loop.plant), s.t_end, rotorjax.SolverSettings())
    assert r.metrics.verdict == "stable"
    np.testing.assert_allclose(float(r.metrics.sync_amplitude), _forced_amplitude(loop), rtol=0.05)


def test_fig624_fe_stabilised_by_larger_dG(sim):
    """docs/flexshaft_notes.md: under fe, fig6.24 with dG = 2000 (40 x the caption) is stable, and
    the same loop with Gp frozen (dG = 0) grows at the linear rate (numpy eigenvalues)."""
    s = scenarios.get("fig6.24")
    loop = s.build("fe", dG=2000.0)
    r = sim(loop, SPEC.default_x0(loop.plant), s.t_end, rotorjax.SolverSettings())
    assert r.metrics.verdict == "stable" and float(r.metrics.growth_rate) < -0.1
    assert _max_real(s.reference_loop("fe")) > 0.2


def test_fixed_gain_design_point_poles():
    """FixedGain1.m: eig(ac - b1 K) at zeta = 0.01 are the mirrored eig(a1) (numpy), and the
    same K at zeta = 0.05 has eigenvalues in the right half plane (fig6.32)."""
    for preset in PRESETS:
        s = scenarios.get("fig6.32")
        loop = s.build(preset)
        K = np.asarray(loop.controller.members[0].K)
        design = SPEC.make_plant(preset, {"zeta": 0.01, "levitation": 0.0})
        ac, b1 = model_m(design, 0.01, 150.0)
        a1, _ = model_m(design, 0.0, 150.0)
        target = list(rotorjax.mirror_unstable_poles(np.linalg.eigvals(a1)))
        for g in np.linalg.eigvals(ac - b1 @ K):  # greedy nearest match
            k = int(np.argmin([abs(g - t) for t in target]))
            assert abs(g - target[k]) < 1e-6 * max(1.0, abs(g)), (preset, g, target[k])
            target.pop(k)
        ac5, _ = model_m(design, 0.05, 150.0)
        assert np.max(np.linalg.eigvals(ac5 - b1 @ K).real) > 0.1


# ---- SPR conditions (Eq. 5.104, 5.105) --------------------------------------------------------------
def test_spr_products():
    """CG B = 0 with Eq. 5.102 (no current columns), CG_ver B = (zeta/400)(2 IB/tau) I
    (Flex_Damp20_ver.m), CH B = 0 (Eq. 5.103 has no current columns); Eq. 5.104/5.105 print 0.05 I and I."""
    p = SPEC.make_plant("listing", {"zeta": 0.05})
    A, B = (np.asarray(m) for m in p.linearise())
    outs = SPEC.spr_outputs("listing", p)
    np.testing.assert_allclose(outs["CG"] @ B, 0.0, atol=1e-12)
    np.testing.assert_allclose(outs["CH"] @ B, 0.0, atol=1e-12)
    np.testing.assert_allclose(outs["CG_ver"] @ B, 0.05 / 400 * 2 * IB_LISTING / TAU_LISTING * np.eye(4), rtol=1e-12)
    rep = rotorjax.spr_check(A, B, outs["CG_ver"])
    assert rep.CB_positive_definite
    # zeros vs scipy's generalized eigenvalues of the Rosenbrock pencil
    import scipy.linalg

    n = A.shape[0]
    C = outs["CG_ver"]
    P = np.block([[A, B], [C, np.zeros((4, 4))]])
    Q = np.block([[np.eye(n), np.zeros((n, 4))], [np.zeros((4, n + 4))]])
    z = scipy.linalg.eigvals(P, Q)
    z = list(z[np.isfinite(z) & (np.abs(z) < 1e8)])
    assert len(z) == len(rep.zeros) == n - 4
    for g in rep.zeros:  # greedy nearest match; near-double zeros are sensitive (sqrt(eps) level)
        k = int(np.argmin([abs(g - t) for t in z]))
        assert abs(g - z[k]) < 1e-3 * max(1.0, abs(g)), (g, z[k])
        z.pop(k)
    # not ASPR (the thesis: "some zeros ... are 0"; ours: a right-half-plane pair, none at 0)
    assert not rep.minimum_phase
    assert np.max(rep.zeros.real) > 10.0


# ---- user rotors, CLI, errors ----------------------------------------------------------------------
def test_example_rotor_plant():
    """The example TOML rotor: from_rotor builds a levitated plant whose non-adaptive loop is
    stable without internal damping (numpy eigenvalues) and ADR runs on it."""
    rotor = load_rotor(EXAMPLE)
    p = FlexShaftPlant.from_rotor(rotor, ("amb_left", "amb_right"), ("sensor_left", "sensor_right"),
                                  imbalances=(("disk_1", 1e-4, 0.0), ("disk_2", 5e-5, math.pi / 2)),
                                  n_modes=6, omega=100.0)
    assert p.n_states == 28 and p.n_rigid == 2
    A, _ = (np.asarray(m) for m in p.linearise())
    assert np.max(np.linalg.eigvals(A).real) < 1e-3


def test_cli_simulate_fig630_plot(tmp_path, capsys):
    """Plumbing (no numerical reference): the plot is written and the JSON names the model."""
    out = tmp_path / "out.png"
    rc = rotorjax.cli.main(["simulate", "flexshaft", "--scenario", "fig6.30", "--plot", str(out), "--json"])
    assert rc == 0 and out.stat().st_size > 1000
    assert '"model": "flexshaft"' in capsys.readouterr().out


def test_cli_spr_and_modes(capsys):
    """Reference: CG_ver B = (zeta/400)(2 IB/tau) I in closed form (Flex_Damp20_ver.m's output, the
    preset's IB and tau); the example rotor's free-free frequencies from scipy eigh of its assembled
    (K, M), each twice (x and y), after the four rigid-body modes."""
    import json

    import scipy.linalg

    assert rotorjax.cli.main(["spr", "flexshaft", "--set", "zeta=0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    p = SPEC.make_plant(None, {"zeta": 0.05})
    np.testing.assert_allclose(out["CG_ver"]["CB"], 0.05 / 400 * 2 * float(p.IB) / float(p.tau) * np.eye(4), rtol=1e-12)
    assert out["CG_ver"]["CB_positive_definite"]
    assert rotorjax.cli.main(["modes", "--rotor", EXAMPLE, "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)
    mats = load_rotor(EXAMPLE).matrices()
    w2 = scipy.linalg.eigh(np.asarray(mats.K), np.asarray(mats.M), eigvals_only=True)
    ref = np.sqrt(w2[4:4 + len(modes["natural_frequencies_rad_s"])])
    assert np.all(np.abs(w2[:4]) < 1e-9 * w2[4])
    np.testing.assert_allclose(modes["natural_frequencies_rad_s"], ref, rtol=1e-8)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"bogus": 1.0}, "unknown parameter 'bogus'"),
        ({"zeta": -0.01}, "zeta must be >= 0"),
        ({"omega": float("nan")}, "omega must be finite"),
        ({"imbalance_sense": 0.5}, "imbalance_sense must be"),
        ({"amb_flexible": 2.0}, "amb_flexible must be in"),
    ],
)
def test_bad_parameters(overrides, message):
    """Input validation (no numerical reference)."""
    with pytest.raises(ValueError, match=message):
        SPEC.make_plant("fe", overrides)


def test_bad_construction(shaft):
    """Input validation (no numerical reference)."""
    with pytest.raises(ValueError, match="out of range"):
        FlexShaftPlant.from_rotor(shaft, (80, 33), (50, 29), design=False)
    with pytest.raises(ValueError, match="no node named"):
        FlexShaftPlant.from_rotor(shaft, ("54", "999"), ("51", "30"), design=False)
    with pytest.raises(ValueError, match="different nodes"):
        FlexShaftPlant.from_rotor(shaft, ("54", "54"), ("51", "30"), design=False)
    with pytest.raises(ValueError, match="n_modes"):
        FlexShaftPlant.from_rotor(shaft, ("54", "34"), ("51", "30"), n_modes=0, design=False)
    with pytest.raises(ValueError, match="frequencies must have"):
        FlexShaftPlant.from_rotor(shaft, ("54", "34"), ("51", "30"), frequencies=(0, 0, 39.6), design=False)
    with pytest.raises(ValueError, match="unknown preset"):
        SPEC.make_plant("nope")
