"""The study's rows (``rotorjax reproduce``) against references written from the thesis' equations,
under every preset, the agreeing rows and the disagreeing ones alike; the expected verdict never
comes from a record the code keeps (``Scenario.disagreements``).

- Linear rows (no added control, or the fixed gain with dG = dH = 0): the exact trajectory of the
  linear loop, ``e^{A t} (x0 - Re X) + Re(X e^{i w t})`` (scipy expm on the study's 0.5 ms grid,
  refined to 1e-5 s at the first gap crossing; ``X`` the harmonic response to the imbalance, numpy
  solve), with ``A`` typed in from the thesis and the listings: Eq. 5.10 (Jeffcott,
  tests/test_scenarios.py), Eq. 5.37-5.40 or flexhub10.m (hub, tests/test_flexhub.py), Model.m's
  ``ac - b1 KF`` (shaft, tests/test_flexshaft.py), minus ``B K`` for the fixed gain. The trajectory
  is read with the verdict's rule written out in numpy (tests/_numpy_reference.py: a gap stop, or
  an envelope growth ln(E2/E1)/0.5 s above 0.1 1/s over the last second) and its metrics are
  compared with the row's.
- The hub's adaptive rows under the conditioned presets: scipy ``solve_ivp`` of the loop with the
  reduced-order observer and the ADR laws written out in numpy (:func:`hub_adr_reference`), read
  the same way.
- The two solvers of the study: the batched ETDRK4 rows against the adaptive diffrax rows of the
  same selection (:data:`CROSS_CHECKED`, the subset docs/reproduce.md names).

All of them run the study and are in the long tier (tests/conftest.py LONG_CHECKS).
"""

import math

import numpy as np
import pytest
import scipy.linalg

import rotorjax
from _numpy_reference import numpy_metrics
from rotorjax import reproduce, scenarios
from rotorjax.models import get_model
from test_flexhub import listing_matrices, thesis_matrix
from test_flexshaft import model_m
from test_scenarios import _eq_5_10

GROWTH_TOL, FLOOR = 0.1, 1e-9  # the verdict's threshold (1/s) and amplitude floor (m), typed in
DT = 5e-4  # the study's sample interval, s

# the presets each reference reads the plant under (conditioned presets change only the observer,
# which does not act on a linear row: Gp = Hp = 0)
HUB_PLANT = {"thesis": "thesis", "thesis_conditioned": "thesis", "thesis_code": "thesis_code",
             "thesis_code_conditioned": "thesis_code"}


def _linear_rows(model):
    return tuple(n for n in scenarios.names(model) if scenarios.get(n).controller in ("none", "fixed"))


def _fixed_gain(loop):
    c = loop.controller
    return None if not hasattr(c, "members") else np.asarray(c.members[0].K, dtype=float)


def _jeffcott(s, loop, preset):
    """Eq. 5.10 (minus B K), the imbalance acceleration Omega^2 u / m (u in kg m) along (cos, sin) at
    freq_factor Omega, jeff_fixed.m's x0 = (0.5, -1.2) mm at rest; displacements (x, y)."""
    p = loop.plant
    A = _eq_5_10(p, _fixed_gain(loop))
    w = float(p.freq_factor) * float(p.omega)
    F = float(p.omega) ** 2 * float(p.u) / float(p.m) * np.array([0, 0, 1, -1j])
    D = np.eye(4)[:2]
    return A, F, w, np.array([0.5e-3, -1.2e-3, 0, 0]), D, 2e-3


def _hub(s, loop, preset):
    """Eq. 5.37-5.40 (thesis readings) or flexhub10.m (thesis_code readings), minus B K for the fixed
    gain (B: the coil command's force -2 Kc per unit on the shaft, Eq. 5.45); the imbalance of Eq. 5.41
    (u Omega^2 at Omega) or flexhub10.m (2 u Omega^2 at 2 pi Omega, phase pi), per unit shaft mass
    0.238 kg; flexhub10.m's x0 = (1.5, -1.0) mm at rest; displacements shaft (x, y), rim (x, y)."""
    w, u = float(s.params["omega"]), float(s.params.get("u", 0.0))
    cH = float(s.params.get("cH", 4.84))
    reading = HUB_PLANT[preset]
    A, B = listing_matrices(w, cH=cH)
    if reading == "thesis":
        A = thesis_matrix(w, cH=cH)
    K = _fixed_gain(loop)
    if K is not None:
        A = A - B @ K
    scale, ws, phase = (1.0, w, 0.0) if reading == "thesis" else (2.0, 2 * math.pi * w, math.pi)
    a = scale * u * w**2 / 0.238 * np.exp(1j * phase)
    F = np.zeros(8, complex)
    F[4], F[5] = a, -1j * a
    return A, F, ws, np.array([1.5e-3, -1.0e-3, 0, 0, 0, 0, 0, 0]), np.eye(8)[:4], 2e-3


def _shaft(s, loop, preset):
    """Model.m's ``ac`` and ``b1`` (model_m) minus ``b1 (levitation KF + K)``; the imbalance
    u Omega^2 on the imbalance disc's modal shape along (cos, sin) at freq_factor Omega; the study's
    initial state; displacements at the sensors; the 1.25 mm gap (Table 5.3)."""
    p = loop.plant
    ac, b1 = model_m(p, float(p.zeta), float(p.omega))
    K = float(p.levitation) * np.asarray(p.KF)
    if _fixed_gain(loop) is not None:
        K = K + _fixed_gain(loop)
    A = ac - b1 @ K
    nm = p.n_modes
    phi = np.asarray(p.phi_imbalance)[0]
    F = np.zeros(A.shape[0], complex)
    F[2 * nm:3 * nm], F[3 * nm:4 * nm] = phi, -1j * phi
    F *= float(p.u) * float(p.omega) ** 2
    w = float(p.freq_factor) * float(p.omega)
    return A, F, w, np.asarray(get_model("flexshaft").default_x0(p), float), np.asarray(p.sensor_matrix()), 1.25e-3


REFERENCE = {"jeffcott": _jeffcott, "flexhub": _hub, "flexshaft": _shaft}


def linear_reference(A, F, w, x0, D, clearance, t_end):
    """The exact run of ``x' = A x + Re(F e^{i w t})`` from ``x0`` read with the verdict's rule:
    ``{"verdict", "gap_time" (s, 1e-5 s resolution, or None), and, for a run that reaches t_end, the
    metrics of numpy_metrics (m, 1/s)}``. ``D`` maps the state to the displacement signals."""
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F) if np.any(F) else np.zeros(A.shape[0], complex)
    ts = np.arange(int(round(t_end / DT)) + 1) * DT
    Phi = scipy.linalg.expm(A * DT)
    h = np.asarray(x0, float) - X.real
    hs = np.empty((ts.size, A.shape[0]))
    for k in range(ts.size):
        hs[k] = h
        h = Phi @ h
    d = (hs + (np.exp(1j * w * ts)[:, None] * X[None, :]).real) @ D.T
    out = np.abs(d).max(axis=1) >= clearance
    if out.any():
        k = int(np.argmax(out))
        fine = np.arange(0.0, DT + 5e-6, 1e-5)
        step = scipy.linalg.expm(A * 1e-5)
        g = hs[k - 1].copy()
        for tau in fine:
            t = ts[k - 1] + tau
            if np.abs(D @ (g + (X * np.exp(1j * w * t)).real)).max() >= clearance:
                return {"verdict": "unstable", "gap_time": float(t)}
            g = step @ g
        return {"verdict": "unstable", "gap_time": float(ts[k])}
    m = numpy_metrics(ts, d, w)
    grows = m["growth_rate"] > GROWTH_TOL and m["final_amplitude"] > FLOOR
    return {"verdict": "unstable" if grows else "stable", "gap_time": None, **m}


def _row_reference(row):
    s = scenarios.get(row.scenario)
    loop = s.build(row.preset)
    return linear_reference(*REFERENCE[s.model](s, loop, row.preset), s.t_end)


def _compare(row, ref):
    """The row's verdict is the reference's; a gap stop within one 0.5 ms sample and 1 % of the
    reference crossing; otherwise growth rate within 0.01 1/s + 2 %, max displacement within 0.1 %,
    synchronous amplitude within 2 % + 1e-6 mm."""
    what = (row.scenario, row.preset, row.verdict, ref)
    assert row.verdict == ref["verdict"], what
    if ref["gap_time"] is not None:
        assert row.gap_time is not None and abs(row.gap_time - ref["gap_time"]) <= DT + 0.01 * ref["gap_time"], what
        return
    assert row.gap_time is None, what
    assert abs(row.growth_rate - ref["growth_rate"]) <= 0.01 + 0.02 * abs(ref["growth_rate"]), what
    np.testing.assert_allclose(row.max_displacement_mm, ref["max_displacement"] * 1e3, rtol=1e-3, err_msg=str(what))
    np.testing.assert_allclose(row.sync_amplitude_mm, ref["sync_amplitude"] * 1e3, rtol=0.02, atol=1e-6,
                               err_msg=str(what))


_STUDIES: dict = {}


def study(key, presets, only, solver="etdrk4"):
    """The study of ``only`` under ``presets`` (``rotorjax.reproduce.reproduce``, no files), once per
    module: the batched ETDRK4 runs (the default), or ``solver="diffrax"`` (``SolverSettings()``, one
    adaptive run at a time)."""
    if (key, solver) not in _STUDIES:
        settings = rotorjax.SolverSettings() if solver == "diffrax" else rotorjax.ETDRK4()
        _STUDIES[key, solver] = reproduce.reproduce(None, presets, only, settings=settings)
    return _STUDIES[key, solver]


def linear_study(model, solver="etdrk4"):
    """Every linear row of ``model`` under every preset of it."""
    return study(model, None, ",".join(_linear_rows(model)), solver)


@pytest.mark.parametrize("model", ("jeffcott", "flexhub", "flexshaft"))
def test_linear_rows_vs_exact_trajectory(model):
    """Every linear row of ``model`` under every preset (one study per model, batched ETDRK4 as
    ``rotorjax reproduce`` runs it) against :func:`linear_reference`."""
    names = _linear_rows(model)
    rows = [r for r in linear_study(model).rows if r.model == model]
    assert {(r.scenario, r.preset) for r in rows} == {(n, p) for n in names for p in get_model(model).presets}
    for row in rows:
        _compare(row, _row_reference(row))


# ---- adaptive rows: scipy solve_ivp of the augmented ODE ------------------------------------------
C_MEAS = np.array([[1.0, 0, 0, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 0, 0, 0],
                   [0, 0, 0, 0, 0, 1, 0, 0]])
CONDITIONED = np.diag([-100.0, -200.0, -300.0, -400.0])


def _solve_ivp_reference(rhs, s0, t_end, D, clearance, w, n_x, method="DOP853", rtol=1e-9):
    """scipy ``solve_ivp`` of an augmented state (plant first, ``n_x`` states) on the study's 0.5 ms
    grid, stopped where a displacement ``D x`` reaches ``clearance``; read as
    :func:`linear_reference` reads the exact trajectory."""
    from scipy.integrate import solve_ivp

    def gap(t, q):
        return np.abs(D @ q[:n_x]).max() - clearance

    gap.terminal, gap.direction = True, 1
    ts = np.arange(int(round(t_end / DT)) + 1) * DT
    sol = solve_ivp(rhs, (0.0, t_end), s0, method=method, rtol=rtol, atol=1e-15, t_eval=ts, events=gap,
                    max_step=2e-3)
    assert sol.success, sol.message
    if sol.t_events[0].size:
        return {"verdict": "unstable", "gap_time": float(sol.t_events[0][0])}
    m = numpy_metrics(ts, sol.y[:n_x].T @ D.T, w)
    grows = m["growth_rate"] > GROWTH_TOL and m["final_amplitude"] > FLOOR
    return {"verdict": "unstable" if grows else "stable", "gap_time": None, **m}


def hub_adr_reference(s, preset):
    """The hub's observer-based ADR (Section 5.2, flexhub10.m) written out in numpy: the plant
    ``x' = A x + B u + Re(F e^{i ws t})`` (A, F as :func:`_hub`), the reduced-order observer
    ``z' = Fo z + T B u + y`` (Fo = diag(-100..-400), L = I, T from scipy's Sylvester solve
    ``T A - Fo T = C``, z(0) = T x_hat(0) with the rim estimated at the shaft) and
    ``x_hat = [C; T]^-1 [y; z]``, the command ``u = Gp e + Hp phi`` with ``e`` the rim estimate and
    ``phi = (sin ws t, cos ws t, 1)``, and the laws ``Gp' = -dG e e^T`` (dG x 1e6, from t_on_G),
    ``Hp' = dH xS'_hat phi^T`` (flexhub10.m's DH = -100 on the shaft velocity, from t_on_H)."""
    loop = s.build(preset)
    A0, F, ws, x0, D, clearance = _hub(s, loop, preset)
    _, B = listing_matrices(float(s.params["omega"]), cH=float(s.params.get("cH", 4.84)))
    T = scipy.linalg.solve_sylvester(-CONDITIONED, A0, C_MEAS)
    M = np.linalg.inv(np.vstack([C_MEAS, T]))
    dG, dH = float(s.dG) * 1e6, float(s.dH)

    def rhs(t, q):
        x, z, Gp, Hp = q[:8], q[8:12], q[12:16].reshape(2, 2), q[16:].reshape(2, 3)
        y = C_MEAS @ x
        xh = M @ np.concatenate([y, z])
        phi = np.array([math.sin(ws * t), math.cos(ws * t), 1.0])
        e = xh[2:4]
        u = Gp @ e + Hp @ phi
        dx = A0 @ x + B @ u + (F * np.exp(1j * ws * t)).real
        dz = CONDITIONED @ z + T @ B @ u + y
        dGp = -np.outer(e, e) * dG * (t >= s.t_on_G)
        dHp = np.outer(xh[4:6], phi) * dH * (t >= s.t_on_H)
        return np.concatenate([dx, dz, dGp.ravel(), dHp.ravel()])

    guess = np.concatenate([x0[:2], x0[:2], x0[4:6], x0[4:6]])
    s0 = np.concatenate([x0, T @ guess, np.zeros(10)])
    return _solve_ivp_reference(rhs, s0, s.t_end, D, clearance, ws, 8)


HUB_ADR_ROWS = ("fig6.10", "fig6.11", "fig6.14", "fig6.15")
"""The hub's adaptive rows without the imbalance-aware observer (6.16 and 6.17 are run with it only
in an intervention)."""


def conditioned_hub_adr_study(solver="etdrk4"):
    """:data:`HUB_ADR_ROWS` under the conditioned presets (the printed observer's rows are refused by
    ETDRK4's step guard and rerun with diffrax, so only these compare the two solvers)."""
    return study("hub_adr", "thesis_conditioned,thesis_code_conditioned", ",".join(HUB_ADR_ROWS), solver)


def test_conditioned_hub_adr_rows_vs_solve_ivp():
    """The adaptive hub rows under the conditioned presets (the study's batched ETDRK4 rows) against
    :func:`hub_adr_reference` (scipy DOP853, rtol 1e-9), compared as :func:`_compare`."""
    presets = ("thesis_conditioned", "thesis_code_conditioned")
    report = conditioned_hub_adr_study()
    assert {(r.scenario, r.preset) for r in report.rows} == {(n, p) for n in HUB_ADR_ROWS for p in presets}
    for row in report.rows:
        _compare(row, hub_adr_reference(scenarios.get(row.scenario), row.preset))


# ---- the two solvers of the study ------------------------------------------------------------------
CROSS_CHECKED = {
    "jeffcott": lambda solver: linear_study("jeffcott", solver),
    "jeffcott_adr": lambda solver: study("jeffcott_adr", None, "fig6.3,fig6.4", solver),
    "flexhub": lambda solver: linear_study("flexhub", solver),
    "flexhub_adr": conditioned_hub_adr_study,
    "flexshaft": lambda solver: linear_study("flexshaft", solver),
    "flexshaft_adr": lambda solver: study("shaft_adr", None, "fig6.24,fig6.28", solver),
}
"""The rows whose batched ETDRK4 runs are compared with the adaptive diffrax runs: every row of
the Jeffcott rotor, every row without adaptation (no added control, fixed gain) of the hub and the
shaft under every preset, the hub's adaptive rows 6.10, 6.11, 6.14, 6.15 under the conditioned
presets and the shaft's adaptive rows 6.24 and 6.28 under every preset, with the interventions of
those rows' disagreements (docs/reproduce.md)."""


def _same_run(a, b):
    """ETDRK4 row ``a`` against diffrax row ``b`` of the same scenario and preset: the same
    verdict, status and claim, the same verdict after each intervention; a run stopped at the gap
    on both, at the same time within one 0.5 ms sample and 1 % (ETDRK4 dates the stop to the
    crossing, diffrax to its event; the other metrics of a stopped run read windows that end at the
    stop and are not compared); a run to t_end: growth rate within 0.01 1/s + 2 % (fig6.28
    under fe_listing, with its 71-term phi at up to 942 rad/s, differs by 0.007 1/s), max
    displacement within 0.1 %, final amplitude within 2 % + 1e-6 mm, and, for a row with imbalance
    (u > 0), the synchronous amplitude within 2 % + 1e-6 mm (without imbalance the fit at Omega
    reads a free vibration of tens of nanometres, where diffrax's interpolation differs by up to
    8 % from ETDRK4 and the exact trajectory)."""
    what = (a.scenario, a.preset, a.verdict, b.verdict, a.gap_time, b.gap_time)
    assert (a.scenario, a.preset) == (b.scenario, b.preset)
    assert a.verdict == b.verdict and a.status == b.status and a.claim_holds == b.claim_holds, what
    assert (a.gap_time is None) == (b.gap_time is None), what
    if a.gap_time is not None:
        assert abs(a.gap_time - b.gap_time) <= DT + 0.01 * b.gap_time, what
    else:
        assert abs(a.growth_rate - b.growth_rate) <= 0.01 + 0.02 * abs(b.growth_rate), what
        np.testing.assert_allclose(a.max_displacement_mm, b.max_displacement_mm, rtol=1e-3, err_msg=str(what))
        np.testing.assert_allclose(a.final_amplitude_mm, b.final_amplitude_mm, rtol=0.02, atol=1e-6, err_msg=str(what))
        if b.parameters["u"] > 0:  # without imbalance the fit at Omega reads free vibration, not a response
            np.testing.assert_allclose(a.sync_amplitude_mm, b.sync_amplitude_mm, rtol=0.02, atol=1e-6,
                                       err_msg=str(what))
    assert (a.cause_check is None) == (b.cause_check is None), what
    if a.cause_check is not None:
        ca, cb = a.cause_check, b.cause_check
        assert ca["verdict_after"] == cb["verdict_after"] and ca["holds"] == cb["holds"], what
        assert [x["verdict_after"] for x in ca["alone"]] == [x["verdict_after"] for x in cb["alone"]], what


@pytest.mark.parametrize("key", tuple(CROSS_CHECKED))
def test_etdrk4_rows_equal_the_diffrax_rows(key):
    """:data:`CROSS_CHECKED`: each study run twice, batched ETDRK4 and adaptive diffrax
    (``SolverSettings()``), compared row by row as :func:`_same_run` says."""
    a, b = CROSS_CHECKED[key]("etdrk4"), CROSS_CHECKED[key]("diffrax")
    assert len(a.rows) == len(b.rows) > 0
    for x, y in zip(a.rows, b.rows):
        _same_run(x, y)

