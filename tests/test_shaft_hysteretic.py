"""Hysteretic internal damping of the flexible shaft (FlexShaftPlant, internal_damping="hysteretic").

(a) the exact spectrum against the complex-coordinate modal equations written out here in numpy,
(b) the time-domain model (per-mode Maxwell arms) against the exact roots through the fit's own
residual at each root's relative whirl frequency (first-order perturbation), (c) eta = 0 against
the viscous plant, and the bad inputs.
"""

import dataclasses

import numpy as np
import pytest

from rotorjax.models import get_model
from rotorjax.plants import _maxwell
from rotorjax.plants.flexshaft import MAXWELL_BAND, MAXWELL_ELEMENTS

MU0 = 4e-7 * np.pi
ETA = 0.05


@pytest.fixture(scope="module")
def plant():
    return get_model("flexshaft").make_plant("fe", {"internal_damping": "hysteretic", "eta": ETA, "zeta": 0.01})


def _complex_modal_roots(p, s):
    """Eigenvalues of branch s of Eq. 5.76/5.77 + 5.85 in z = qx + i qy (spin -Omega in z), written
    from the equations: z'' = -L z - CI (z' + i W z) - i W G z' - D z' + Wb^T (Kx Wb z + Ki c)
    - i s h z, c' = (2 IB (-KF_c xi) - c) / tau, with the complex levitation gain KF_c."""
    nm = p.n_modes
    w = np.asarray(p.frequencies)
    Om = float(p.omega)
    L, CI = np.diag(w**2), np.diag(float(p.zeta) * w)
    G, D = np.asarray(p.gamma), np.asarray(p.modal_damping)
    mask = np.where(np.arange(nm) < p.n_rigid, 1.0, float(p.amb_flexible))
    Wb = np.asarray(p.phi_bearing) * mask[None, :]
    Ag, N, d, IB, tau = (float(v) for v in (p.Ag, p.N, p.d, p.IB, p.tau))
    Kx, Ki = 4 * MU0 * Ag * N**2 * IB**2 / d**3, 2 * MU0 * Ag * N**2 / d**2
    h = np.where(np.arange(nm) >= p.n_rigid, float(p.eta) * w**2, 0.0)
    KF = np.asarray(p.KF) * float(p.levitation)
    X = np.r_[0:nm, 2 * nm:3 * nm, [4 * nm, 4 * nm + 2]]
    Y = np.r_[nm:2 * nm, 3 * nm:4 * nm, [4 * nm + 1, 4 * nm + 3]]
    ux, uy = [0, 2], [1, 3]  # command rows (x1, y1, x2, y2)
    # isotropy of the gain: u_x + i u_y = KF_c (q, v, c)
    assert np.allclose(KF[np.ix_(uy, Y)], KF[np.ix_(ux, X)], atol=1e-9 * np.abs(KF).max())
    assert np.allclose(KF[np.ix_(ux, Y)], -KF[np.ix_(uy, X)], atol=1e-9 * np.abs(KF).max())
    KFc = KF[np.ix_(ux, X)] + 1j * KF[np.ix_(uy, X)]
    n = 2 * nm + 2
    A = np.zeros((n, n), dtype=complex)
    A[:nm, nm:2 * nm] = np.eye(nm)
    A[nm:2 * nm, :nm] = -L - 1j * Om * CI + Wb.T @ Wb * Kx - 1j * s * np.diag(h)
    A[nm:2 * nm, nm:2 * nm] = -CI - 1j * Om * G - D
    A[nm:2 * nm, 2 * nm:] = Ki * Wb.T
    A[2 * nm:, :] = -2 * IB * KFc / tau
    A[2 * nm:, 2 * nm:] -= np.eye(2) / tau
    return np.linalg.eigvals(A)


def _reference_spectrum(p):
    Om = float(p.omega)
    kept = [lam for s in (1.0, -1.0) for lam in _complex_modal_roots(p, s) if s * (lam.imag + Om) > 0]
    kept = np.asarray(kept)
    return np.concatenate([kept, kept.conj()])


def _match(a, b):
    """Largest distance from each of a to its nearest of b, and the same both ways (sizes equal)."""
    assert len(a) == len(b)
    return max(np.max([np.min(np.abs(b - x)) for x in a]), np.max([np.min(np.abs(a - x)) for x in b]))


@pytest.mark.parametrize("omega", [0.0, 60.0, 150.0, 300.0])
def test_exact_spectrum_equals_the_complex_modal_equations(plant, omega):
    p = dataclasses.replace(plant, omega=omega)
    ex = p.exact_eigenvalues()
    ref = _reference_spectrum(p)
    assert ex.shape == (4 * p.n_modes + 4,)
    scale = np.abs(ref) + 1.0
    assert _match(ex / 1.0, ref) <= 1e-8 * scale.max()


def test_time_domain_roots_follow_the_fit_residual(plant):
    """At 150 rad/s every flexible whirl's relative frequency lies in [0.3, 4] omega_i, inside the
    band; the time-domain root is the exact one moved by the first-order shift of the arms' residual
    dK = eta omega_i^2 (K_add(w_rel / omega_i) - i s), dlambda = -dK / (2 lambda)."""
    p = dataclasses.replace(plant, omega=150.0, zeta=0.0)
    ex = p.exact_eigenvalues()
    td = np.linalg.eigvals(np.asarray(p.linearise()[0]))
    tau, g0, g = _maxwell.fit_weights(MAXWELL_ELEMENTS, MAXWELL_BAND)
    w = np.asarray(p.frequencies)
    checked = 0
    for lam in ex[: len(ex) // 2]:  # the roots in z (branch_roots: the conjugates follow)
        if abs(lam.imag) < 50.0:  # rigid-body and current roots: not a bending whirl
            continue
        i = p.n_rigid + int(np.argmin(np.abs(w[p.n_rigid:] - abs(lam.imag))))
        rel = lam.imag + 150.0  # whirl relative to the rotation (spin -Omega in z)
        assert 0.3 < abs(rel) / w[i] < 4.0
        dK = ETA * w[i] ** 2 * (_maxwell.added_stiffness(g0, g, tau, [rel / w[i]])[0] - 1j * np.sign(rel))
        pred = lam - dK / (2.0 * lam)
        near = td[np.argmin(np.abs(td - pred))]
        assert abs(near - pred) <= 0.2 * abs(pred - lam), (lam, pred, near)
        checked += 1
    assert checked == 4
    # the growth rate: within the loss part of the residual, 2 % of h / (2 omega_1) here
    g_ex, g_td = np.max(ex.real), np.max(td.real)
    assert g_ex > 0 and abs(g_td - g_ex) <= 0.02 * ETA * w[p.n_rigid] / 2.0 * 1.5


def test_viscous_limit_equals_the_viscous_plant(plant):
    p = dataclasses.replace(plant, eta=0.0, omega=150.0)
    v = dataclasses.replace(plant, eta=0.0, omega=150.0, internal_damping="viscous")
    A_v = np.asarray(v.linearise()[0])
    ev = np.linalg.eigvals(A_v)
    assert _match(p.exact_eigenvalues(), ev) <= 1e-8 * np.abs(ev).max()
    # the time domain: the viscous roots, and the unloaded arms' -omega_i / tau_j -+ i Omega
    td = np.linalg.eigvals(np.asarray(p.linearise()[0]))
    tau_hat = _maxwell.fit_weights(MAXWELL_ELEMENTS, MAXWELL_BAND)[0]
    w = np.asarray(p.frequencies)[p.n_rigid:]
    arms = np.concatenate([(-w[:, None] / tau_hat[None, :] + 1j * s * 150.0).ravel() for s in (1, -1)])
    assert _match(td, np.concatenate([ev, arms])) <= 1e-7 * np.abs(td).max()
    x = np.linspace(-1, 1, p.n_states) * 1e-4
    x[v.n_states:] = 0.0  # unloaded arms
    fp = np.asarray(p.free_dynamics(0.0, x, np.zeros(4)))
    fv = np.asarray(v.free_dynamics(0.0, x[:v.n_states], np.zeros(4)))
    assert np.allclose(fp[:v.n_states], fv, rtol=1e-12, atol=0)


def test_bad_inputs(plant):
    with pytest.raises(ValueError, match="eta != 0 needs internal_damping='hysteretic'"):
        dataclasses.replace(plant, internal_damping="viscous")
    with pytest.raises(ValueError, match="no static"):
        dataclasses.replace(plant, eta=0.4)
    with pytest.raises(ValueError, match="internal_damping must be one of"):
        dataclasses.replace(plant, internal_damping="coulomb")
