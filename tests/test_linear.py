"""Linear analysis of the Jeffcott loop against numpy, closed forms and the matrix exponential."""

import numpy as np
import pytest
import scipy.linalg

import rotorjax
from rotorjax import ClosedLoop, JeffcottPlant


def eq_5_10(m, ci, Kx, Ki, Kp, Kd, w):
    """Eq. 5.10 typed in from the thesis (independent of the plant's vector field)."""
    return np.array([
        [0, 0, 1, 0],
        [0, 0, 0, 1],
        [(Kx + Ki * Kp) / m, -w * ci / m, (Ki * Kd - ci) / m, 0],
        [w * ci / m, (Kx + Ki * Kp) / m, 0, (Ki * Kd - ci) / m],
    ])


def test_linearisation_is_eq_5_10_and_5_11():
    """Reference: Eq. 5.10 and 5.11 typed in (numpy) at a non-default point."""
    p = JeffcottPlant(m=7.0, ci=33.0, omega=71.0)
    A, B = p.linearise()
    np.testing.assert_allclose(A, eq_5_10(7.0, 33.0, p.Kx, p.Ki, p.Kp, p.Kd, 71.0), rtol=1e-14)
    np.testing.assert_array_equal(B, [[0, 0], [0, 0], [1, 0], [0, 1]])


def test_eigenvalues_vs_numpy():
    """Reference: numpy eigenvalues of Eq. 5.10 typed in, over 31 speeds."""
    p = JeffcottPlant()
    w = np.linspace(0, 150, 31)
    ev = rotorjax.eigenvalues(ClosedLoop(p), w)
    for k, om in enumerate(w):
        ref = np.linalg.eigvals(eq_5_10(p.m, p.ci, p.Kx, p.Ki, p.Kp, p.Kd, om))
        np.testing.assert_allclose(np.sort_complex(ev[k]), np.sort_complex(ref), rtol=1e-10, atol=1e-10)


def test_onset_speed_matches_closed_form_random_parameters():
    """Reference: the closed-form onset Omega_th = omega_n (1 + ce/ci), omega_n = sqrt(-(Kx + Ki Kp)/m),
    ce = -Ki Kd, computed here from the random parameters."""
    rng = np.random.default_rng(1)
    for _ in range(12):
        m = rng.uniform(1, 50)
        ci = rng.uniform(5, 200)
        Kp = rng.uniform(-3000, -600)
        Kd = rng.uniform(-20, -1)
        p = JeffcottPlant(m=m, ci=ci, Kp=Kp, Kd=Kd)
        wn = np.sqrt(-(p.Kx + p.Ki * Kp) / m)
        closed = wn * (1 + (-p.Ki * Kd) / ci)
        res = rotorjax.onset_speeds(ClosedLoop(p), np.linspace(0.0, 3 * closed, 25))
        assert len(res.speeds) == 1 and res.directions == (1,)
        assert abs(res.speeds[0] - closed) <= 1e-8 * closed
        assert max(res.evaluations) < 60


def test_spr_jeffcott_cgb_and_zeros():
    """Reference: Eq. 5.20's printed CG B = I, and the closed-form zeros of y = x + x' (s = -1, twice)."""
    p = JeffcottPlant()
    A, B = p.linearise()
    C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])
    rep = rotorjax.spr_check(A, B, C)
    np.testing.assert_allclose(rep.CB, np.eye(2))  # Eq. 5.20
    # zero dynamics of x + x' = 0: two zeros at -1 (closed form)
    np.testing.assert_allclose(np.sort(rep.zeros.real), [-1, -1], atol=1e-12)
    assert rep.aspr


def test_transmission_zeros_vs_scipy_pencil():
    """Reference: scipy's generalized eigenvalues of the Rosenbrock pencil (random 5-state system)."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 5))
    B = rng.normal(size=(5, 2))
    C = rng.normal(size=(2, 5))
    z = rotorjax.transmission_zeros(A, B, C)
    n, m = 5, 2
    M = np.block([[A, B], [C, np.zeros((m, m))]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((m, n)), np.zeros((m, m))]])
    w = scipy.linalg.eigvals(M, N)
    w = w[np.isfinite(w)]
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(w), rtol=1e-8)


def test_free_response_vs_matrix_exponential(sim):
    """Reference: scipy expm of Eq. 5.10 typed in, x(t) = e^{A t} x0."""
    p = JeffcottPlant(omega=30.0)  # subcritical, stable
    loop = ClosedLoop(p)
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    r = sim(loop, x0, 2.0, rotorjax.SolverSettings())
    A = eq_5_10(p.m, p.ci, p.Kx, p.Ki, p.Kp, p.Kd, 30.0)
    ts = np.asarray(r.ts)[::200]
    ref = np.stack([scipy.linalg.expm(A * t) @ x0 for t in ts])
    err = np.max(np.abs(np.asarray(r.states)[::200] - ref))
    assert err < 1e-9 * np.max(np.abs(x0)) * 1e3  # < 1e-6 relative; observed ~1e-10


def test_forced_response_vs_closed_form(sim):
    """Reference: the exact solution e^{A t} (x0 - Re xp) + Re(xp e^{i w t}), xp = (i w I - A)^-1 f
    (scipy expm, numpy solve) with Eq. 5.10 typed in and Eq. 5.5's imbalance forcing."""
    w, u = 30.0, 1e-4  # kg m
    p = JeffcottPlant(omega=w, u=u)
    A = eq_5_10(p.m, p.ci, p.Kx, p.Ki, p.Kp, p.Kd, w)
    # particular solution of x' = A x + Re(f e^{i w t}), f = w^2 u / m [0, 0, 1, -i] (force w^2 u, u in kg m)
    f = w**2 * u / 10.0 * np.array([0, 0, 1, -1j])
    xp = np.linalg.solve(1j * w * np.eye(4) - A, f)
    x0 = np.zeros(4)
    r = sim(ClosedLoop(p), x0, 2.0, rotorjax.SolverSettings())
    ts = np.asarray(r.ts)[::100]
    ref = np.stack([(scipy.linalg.expm(A * t) @ (x0 - xp.real)) + (xp * np.exp(1j * w * t)).real for t in ts])
    np.testing.assert_allclose(np.asarray(r.states)[::100], ref, atol=1e-9 * np.max(np.abs(ref)) * 10 + 1e-15)


@pytest.mark.parametrize("m", [10.0, 4.0])
def test_imbalance_in_kg_m_gives_the_closed_form_orbit(sim, m):
    """The imbalance u is in kg m (mass times eccentricity): the force Omega^2 u (cos, sin) on the
    disk. In z = x + i y the loop is m z'' + (ce + ci) z' + (k - i Omega ci) z = Omega^2 u e^{i Omega t}
    (k = -(Kx + Ki Kp), ce = -Ki Kd); the synchronous whirl does not stretch the internal damper, so
    the steady orbit is a circle of radius |z| = Omega^2 u / |k - m Omega^2 + i ce Omega|, written
    here from the thesis values. Started on that orbit, the run stays on it (for two disk masses:
    the same u in kg m is a larger eccentricity u / m on the lighter disk)."""
    w, u = 30.0, 1e-3  # rad/s (below the onset), kg m
    Kx, Ki, Kp, Kd = 5508.1229836124485, 11.016245967224897, -1000.0, -5.0
    k, ce = -(Kx + Ki * Kp), -Ki * Kd
    Z = w**2 * u / (k - m * w**2 + 1j * ce * w)  # phase 0: z = Z e^{i w t}
    x0 = np.array([Z.real, Z.imag, (1j * w * Z).real, (1j * w * Z).imag])
    r = sim(ClosedLoop(JeffcottPlant(m=m, omega=w, u=u)), x0, 1.0, rotorjax.SolverSettings())
    radius = np.hypot(*np.asarray(r.displacements).T)
    np.testing.assert_allclose(radius, abs(Z), rtol=1e-7)  # 0.233 mm (10 kg), 0.357 mm (4 kg)


def test_bad_speed_grids():
    """Input validation (no numerical reference): empty, descending and non-finite grids are refused
    with a message that says which."""
    loop = ClosedLoop(JeffcottPlant())
    for bad, msg in (([], "empty"), ([3.0, 1.0], "ascending"), ([0.0, np.nan], "NaN or inf")):
        with pytest.raises(ValueError, match=msg):
            rotorjax.max_real_part(loop, bad)


def test_zeros_with_singular_CB_via_pencil_closed_form():
    """Reference: a closed form. Relative degree 2: G(s) = C (sI - A)^-1 B for a double integrator with C = [1, a] has
    C B = a; with a = 0 (CB singular) and output x1 + x1 delayed by a real pole the zero is known.
    System: x1' = x2, x2' = -2 x1 - 3 x2 + u, x3' = -5 x3 + x1; y = x3 + 4 x1 -> CB = 0,
    G(s) = (4 + 1/(s+5)) / (s^2 + 3 s + 2) has the zero s = -21/4."""
    from rotorjax.analysis import spr_check, transmission_zeros

    A = np.array([[0.0, 1, 0], [-2, -3, 0], [1, 0, -5]])
    B = np.array([[0.0], [1], [0]])
    C = np.array([[4.0, 0, 1]])
    z = transmission_zeros(A, B, C)
    np.testing.assert_allclose(z, [-21.0 / 4.0], rtol=1e-10)
    rep = spr_check(A, B, C)
    assert not rep.CB_positive_definite and rep.minimum_phase
