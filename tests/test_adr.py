"""ADR law (Eq. 5.12-5.19) on the Jeffcott rotor.

References: Eq. 5.3-5.19 written out with numpy and integrated by scipy's solve_ivp (DOP853,
rtol 1e-11), the closed-form response of the linear loop (scipy expm plus the harmonic particular
solution), Eq. 5.19 and jeff1.m's phi_d typed in, and central finite differences.
"""

import jax
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import rotorjax
from rotorjax import ADR, ClosedLoop, JeffcottPlant, phi_d

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])


def numpy_adr_matrix(p):
    """Eq. 5.10 typed in from the thesis."""
    return np.array([
        [0, 0, 1, 0], [0, 0, 0, 1],
        [(p.Kx + p.Ki * p.Kp) / p.m, -p.omega * p.ci / p.m, (p.Ki * p.Kd - p.ci) / p.m, 0],
        [p.omega * p.ci / p.m, (p.Kx + p.Ki * p.Kp) / p.m, 0, (p.Ki * p.Kd - p.ci) / p.m]])


def numpy_adr_rhs(p, dG, dH, t_on_H):
    """Eq. 5.3-5.19 written out with numpy (independent of rotorjax's modules); ``dG`` a scalar or
    a 2 x 2 matrix (dGp/dt = -eyG eyG^T dG)."""
    A = numpy_adr_matrix(p)
    B = np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]])
    w = p.omega
    W = np.asarray(dG, float) if np.ndim(dG) == 2 else float(dG) * np.eye(2)

    def rhs(t, s):
        q, Gp, Hp = s[:4], s[4:8].reshape(2, 2), s[8:].reshape(2, 3)
        phi = np.array([np.sin(w * t), np.cos(w * t), 1.0])
        ey = C @ q
        u = Gp @ ey + Hp @ phi
        imb = w**2 * p.u / p.m * np.array([0, 0, np.cos(w * t), np.sin(w * t)])  # force Omega^2 u, u in kg m
        dq = A @ q + B @ u + imb
        dGp = -np.outer(ey, ey) @ W
        dHp = -np.outer(ey, phi) * dH * (t >= t_on_H)
        return np.concatenate([dq, dGp.ravel(), dHp.ravel()])

    return rhs


@pytest.mark.parametrize("u,dG,dH,t_on_H", [(0.0, 5000.0, 0.0, 0.0), (2e-3, 5000.0, 500.0, 0.5)])
def test_adaptive_run_vs_scipy(sim, u, dG, dH, t_on_H):
    """Reference: scipy solve_ivp (DOP853, rtol 1e-11) of numpy_adr_rhs: displacements and Gp."""
    p = JeffcottPlant(u=u)
    loop = ClosedLoop(p, ADR(CG=C, CH=C, dG=dG, dH=dH, t_on_H=t_on_H))
    x0 = np.array([0.5e-3, -1.2e-3, 0, 0])
    r = sim(loop, x0, 3.0, rotorjax.SolverSettings())
    t_eval = np.asarray(r.ts)[::50]
    ref = solve_ivp(numpy_adr_rhs(p, dG, dH, t_on_H), (0, 3.0), np.concatenate([x0, np.zeros(10)]),
                    method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t_eval, max_step=0.01)
    scale = np.max(np.abs(ref.y[:2]))
    # tolerance: 1e-6 of the displacement scale (both solvers at rtol <= 1e-8)
    np.testing.assert_allclose(np.asarray(r.states)[::50, :2], ref.y[:2].T, atol=1e-6 * scale)
    np.testing.assert_allclose(np.asarray(r.controller_states.Gp)[::50].reshape(-1, 4), ref.y[4:8].T,
                               atol=1e-6 * np.max(np.abs(ref.y[4:8])))


def test_phi_d_matches_eq_5_19_and_listing():
    """Reference: Eq. 5.19 and jeff1.m's frequencies typed in (numpy sin/cos)."""
    t, w = 0.37, 50.0
    np.testing.assert_allclose(phi_d(t, w, 3), [np.sin(w * t), np.cos(w * t), 1.0], rtol=1e-15)
    # jeff1.m: frequencies wd - (n-1) wd/(nd-1), n = 1..(nd-1)/2
    nd = 7
    f = [w - n * w / (nd - 1) for n in range(3)]
    expected = [v for fr in f for v in (np.sin(fr * t), np.cos(fr * t))] + [1.0]
    np.testing.assert_allclose(phi_d(t, w, nd), expected, rtol=1e-14)


def test_zero_weights_follow_the_closed_form_linear_response(sim):
    """Reference: with dG = dH = 0 the loop is linear, x' = A x + Re(f e^{i w t}) with Eq. 5.10's A:
    its exact solution e^{A t} (x0 - Re xp) + Re(xp e^{i w t}), xp = (i w I - A)^-1 f (scipy expm)."""
    w, u = 30.0, 1e-4  # kg m
    p = JeffcottPlant(omega=w, u=u)
    r = sim(ClosedLoop(p, ADR(CG=C, CH=C)), None, 1.0, rotorjax.SolverSettings())
    A = numpy_adr_matrix(p)
    f = w**2 * u / 10.0 * np.array([0, 0, 1, -1j])  # force Omega^2 u on the 10 kg disk
    xp = np.linalg.solve(1j * w * np.eye(4) - A, f)
    x0 = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])  # jeff_fixed.m's initial state
    ts = np.asarray(r.ts)[::100]
    ref = np.stack([scipy.linalg.expm(A * t) @ (x0 - xp.real) + (xp * np.exp(1j * w * t)).real for t in ts])
    np.testing.assert_allclose(np.asarray(r.states)[::100], ref, rtol=0, atol=1e-7 * 1.2e-3)
    assert np.all(np.asarray(r.controller_states.Gp) == 0.0) and np.all(np.asarray(r.controller_states.Hp) == 0.0)


def test_matrix_weight_vs_scipy(sim):
    """A full (non-diagonal) SPD weight dG: dGp/dt = -eyG eyG^T dG (Eq. 5.14 with a matrix Delta_G).
    Reference: scipy solve_ivp (DOP853, rtol 1e-11) of numpy_adr_rhs with the same matrix."""
    p = JeffcottPlant()
    dG = np.array([[5000.0, 1500.0], [1500.0, 3000.0]])
    x0 = np.array([0.5e-3, -1.2e-3, 0, 0])
    r = sim(ClosedLoop(p, ADR(CG=C, CH=C, dG=dG)), x0, 1.0, rotorjax.SolverSettings())
    t_eval = np.asarray(r.ts)[::50]
    ref = solve_ivp(numpy_adr_rhs(p, dG, 0.0, 0.0), (0, 1.0), np.concatenate([x0, np.zeros(10)]),
                    method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t_eval, max_step=0.01)
    np.testing.assert_allclose(np.asarray(r.states)[::50, :2], ref.y[:2].T, atol=1e-6 * np.max(np.abs(ref.y[:2])))
    Gp_ref = ref.y[4:8].T
    assert np.max(np.abs(Gp_ref[:, 1])) > 0.1 * np.max(np.abs(Gp_ref))  # the off-diagonal weight couples the axes
    np.testing.assert_allclose(np.asarray(r.controller_states.Gp)[::50].reshape(-1, 4), Gp_ref,
                               atol=1e-6 * np.max(np.abs(Gp_ref)))


def test_grad_final_amplitude_wrt_dG_vs_central_difference():
    """Reference: central difference (h = 1) of the same jitted simulation."""
    p = JeffcottPlant()

    def f(dG):
        loop = ClosedLoop(p, ADR(CG=C, CH=C, dG=dG))
        return rotorjax.simulate(loop, None, 2.0).metrics.final_amplitude

    f = jax.jit(f)
    dG = 5000.0
    g = float(jax.grad(f)(dG))
    h = 1.0
    fd = (float(f(dG + h)) - float(f(dG - h))) / (2 * h)
    assert g != 0.0
    assert abs(g - fd) <= 1e-4 * abs(fd)


@pytest.mark.parametrize("kwargs", [dict(dG=-1.0), dict(dH=np.nan), dict(nd=4), dict(dG=np.array([[1.0, 2.0], [0.0, 1.0]])),
                                    dict(dG=np.array([[-1.0, 0.0], [0.0, 1.0]])), dict(dH=np.eye(2))])
def test_bad_adr_input(kwargs):
    """Input validation (no numerical reference): negative, NaN, even nd, non-symmetric, indefinite
    or wrongly sized weights are refused."""
    with pytest.raises(ValueError):
        ADR(CG=C, CH=C, **kwargs)


def test_adr_shape_mismatch_with_plant():
    """Input validation (no numerical reference): CG, CH that do not fit the plant are refused."""
    loop = ClosedLoop(JeffcottPlant(), ADR(CG=np.ones((2, 3)), CH=np.ones((2, 3))))
    with pytest.raises(ValueError, match="shape"):
        rotorjax.simulate(loop)


def test_phi_d_with_chosen_harmonics():
    """``ADR(harmonics=(0.5, 1, 2), nd=7)``: phi_d holds sin/cos of 0.5, 1 and 2 times the
    synchronous frequency and the constant (numpy), and the Hp law uses it (Eq. 4.18 typed in)."""
    import numpy as np
    import pytest

    import rotorjax
    from rotorjax import ADR
    from rotorjax.controllers.adr import phi_d

    w, t = 37.0, 0.123
    ref = np.array([np.sin(0.5 * w * t), np.cos(0.5 * w * t), np.sin(w * t), np.cos(w * t),
                    np.sin(2 * w * t), np.cos(2 * w * t), 1.0])
    np.testing.assert_allclose(np.asarray(phi_d(t, w, 7, (0.5, 1.0, 2.0))), ref, rtol=1e-14)
    C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])
    plant = rotorjax.JeffcottPlant(omega=w)
    adr = ADR(CG=C, CH=C, dG=0.0, dH=3.0, nd=7, harmonics=[0.5, 1, 2])
    x = np.array([1e-4, -2e-4, 3e-3, 1e-3])
    st = adr.init_state(plant)
    np.testing.assert_allclose(np.asarray(adr.rates(t, st, x, plant).Hp), -3.0 * np.outer(C @ x, ref), rtol=1e-13)
    with pytest.raises(ValueError, match="2 len"):
        ADR(CG=C, CH=C, nd=5, harmonics=(1.0,))
    with pytest.raises(ValueError, match="positive"):
        ADR(CG=C, CH=C, nd=3, harmonics=(-1.0,))
