"""The listings' scheme as a baseline shared by the sweep benchmarks (``bench_sweep``, ``bench_sampled``)."""

import numpy as np
from scipy.integrate import solve_ivp

import rotorjax

C = np.array([[1.0, 0, 1, 0], [0, 1, 0, 1]])
"""Eq. 5.15: eyG = x + x' per axis."""


def listing_run(w, t_end):
    """jeff1.m's scheme for fig6.3 (dG = 5000, ci = 60, no PD loop, no imbalance)."""
    A = np.asarray(rotorjax.JeffcottPlant(omega=w).linearise()[0])
    dt, dG = 1 / 5000, 5000.0
    q = np.array([0.5e-3, -1.2e-3, 0.0, 0.0])
    Gp, u, v_ode = np.zeros((2, 2)), np.zeros(2), np.zeros(2)
    for k in range(int(round(t_end / dt))):
        old = q[:2].copy()
        q[2:] = v_ode

        def rhs(t, z, u=u):
            dz = A @ z
            dz[2:] += u
            return dz

        q = solve_ivp(rhs, (k * dt, (k + 1) * dt), q).y[:, -1]  # ode45 defaults: rtol 1e-3, atol 1e-6
        v_ode = q[2:].copy()
        q[2:] = (q[:2] - old) / dt
        ey = C @ q
        Gp = Gp - np.outer(ey, ey) * dt * dG
        u = Gp @ ey
    return q
