"""rotorjax.identification: parameter fits to measured records.

Reference: records made by an independent scipy ``solve_ivp`` model of the Jeffcott rotor on its
PD-levitated AMBs, written from the thesis' equations (Eq. 5.3-5.7, Section 5.1; the imbalance
``u`` in kg m, the force ``Omega^2 u``), with Gaussian noise of a known standard deviation. The
estimates are checked against the true values (3 sigma), the standard errors against a
Gauss-Newton covariance built from central differences of the scipy model, and the 95 %
intervals' coverage over seeds against their nominal level.
"""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rotorjax.identification import Records, identify, load_records, records_from_columns, write_records_csv

# Table 5.1 / Eq. 5.6-5.7, typed in (the plant is built with the same numbers)
M, KX, KI, KP, KD = 10.0, 5508.1, 11.02, -1000.0, -5.0
TRUE = {"ci": 60.0, "u": 2.0e-3}  # N s/m, kg m
START = {"ci": 40.0, "u": 1.0e-3}
OMEGAS = (10.0, 20.0, 30.0)  # rad/s, below the onset (about 45 rad/s at ci = 60)
TS = np.linspace(0.0, 1.0, 41)  # s
X0 = (0.5e-3, -0.3e-3)  # m, at rest
NOISE = 2.0e-6  # m


def jeffcott_rhs(t, q, ci, u, omega):
    """Eq. 5.3-5.7: m x'' + ci x' + Omega ci y = Kx x + Ki (Kp x + Kd x') + Omega^2 u cos(Omega t), and y."""
    x, y, vx, vy = q
    fx = KX * x + KI * (KP * x + KD * vx) + omega**2 * u * math.cos(omega * t)
    fy = KX * y + KI * (KP * y + KD * vy) + omega**2 * u * math.sin(omega * t)
    return [vx, vy, (fx - ci * vx - omega * ci * y) / M, (fy - ci * vy + omega * ci * x) / M]


def scipy_records(ci, u, omega):
    """(N, 2) m: x, y at TS of the scipy model."""
    sol = solve_ivp(jeffcott_rhs, (0.0, TS[-1]), [X0[0], X0[1], 0.0, 0.0], t_eval=TS, args=(ci, u, omega),
                    method="DOP853", rtol=1e-11, atol=1e-15)
    return sol.y[:2].T


_CLEAN = {}


def records(seed, noise=NOISE):
    """Records at OMEGAS with Gaussian noise (seeded)."""
    if not _CLEAN:
        _CLEAN.update({w: scipy_records(TRUE["ci"], TRUE["u"], w) for w in OMEGAS})
    rng = np.random.default_rng(seed)
    sig = tuple(_CLEAN[w] + noise * rng.standard_normal(_CLEAN[w].shape) for w in OMEGAS)
    return Records(tuple(f"w{w:g}" for w in OMEGAS), np.asarray(OMEGAS), (TS,) * len(OMEGAS), sig, ("x", "y"))


def plant(**values):
    from rotorjax import get_model

    return get_model("jeffcott").make_plant("thesis", {"m": M, "Kx": KX, "Ki": KI, "Kp": KP, "Kd": KD,
                                                        **START, **values})


def x0_state():
    return np.array([X0[0], X0[1], 0.0, 0.0])


def fit(seed, names=("ci", "u"), **start):
    return identify(plant(**start), records(seed), names, x0=x0_state())


# ---- records: tables and files (no JAX) ----------------------------------------------------------
def test_records_group_sort_and_pad():
    cols = {"record": ["b", "a", "b", "a", "b"], "t": [0.2, 0.0, 0.0, 0.1, 0.1], "omega": [20, 10, 20, 10, 20],
            "x": [3, 1, 1, 2, 2], "y": [0, 0, 0, 0, 0]}
    rec = records_from_columns(cols, ("x", "y"))
    assert rec.ids == ("b", "a") and rec.omega.tolist() == [20.0, 10.0]
    assert rec.t[0].tolist() == [0.0, 0.1, 0.2] and rec.signals[0][:, 0].tolist() == [1, 2, 3]
    T, Y, Mk = rec.padded()
    assert T.shape == (2, 3) and T[1].tolist() == [0.0, 0.1, 0.1] and Mk[1].tolist() == [True, True, False]
    assert rec.n_samples == 5


@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("y"), "missing column 'y'"),
    (lambda c: c.update(z=[0.0] * 3), "unknown column 'z'"),
    (lambda c: c.update(omega=[10, 11, 10]), "omega must be constant"),
    (lambda c: c.update(t=[0.0, 0.0, 0.1]), "strictly increasing"),
    (lambda c: c.update(x=[0.0, float("nan"), 0.0]), "not finite"),
    (lambda c: c.update(x=["a", "b", "c"]), "must hold numbers"),
])
def test_bad_records_are_refused_in_one_line(change, message):
    cols = {"record": [1, 1, 1], "t": [0.0, 0.1, 0.2], "omega": [10, 10, 10], "x": [0.0] * 3, "y": [0.0] * 3}
    change(cols)
    with pytest.raises(ValueError, match=message):
        records_from_columns(cols, ("x", "y"))


def test_csv_and_npz_give_the_same_records(tmp_path):
    rec = records(0)
    write_records_csv(tmp_path / "r.csv", rec)
    a = load_records(str(tmp_path / "r.csv"), ("x", "y"))
    T, Y, _ = rec.padded()
    rows = np.repeat(np.arange(len(rec.ids)), TS.size)
    np.savez(tmp_path / "r.npz", record=np.asarray(rec.ids)[rows], t=T.reshape(-1), omega=rec.omega[rows],
             x=Y[:, :, 0].reshape(-1), y=Y[:, :, 1].reshape(-1))
    b = load_records(str(tmp_path / "r.npz"), ("x", "y"))
    for r in (a, b):
        assert r.ids == rec.ids and np.array_equal(r.omega, rec.omega)
        assert all(np.array_equal(s, s0) for s, s0 in zip(r.signals, rec.signals))


def test_identify_refuses_bad_names_before_any_run():
    rec = records(0)
    with pytest.raises(ValueError, match="unknown parameter 'cx'"):
        identify(plant(), rec, ["cx"])
    with pytest.raises(ValueError, match="omega is each record's speed"):
        identify(plant(), rec, ["omega"])
    with pytest.raises(ValueError, match="positive start"):
        identify(plant(u=0.0), rec, ["u"])
    with pytest.raises(ValueError, match="repeated"):
        identify(plant(), rec, ["ci", "ci"])


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    from rotorjax.cli import main

    path = tmp_path / "r.csv"
    write_records_csv(path, records(0))
    bad = tmp_path / "bad.csv"
    bad.write_text(path.read_text().replace("record,t,omega,x,y", "record,t,omega,x,z", 1))
    for argv, message in [
        (["identify", "jeffcott", "--records", str(tmp_path / "missing.csv"), "--param", "ci"], "missing.csv"),
        (["identify", "jeffcott", "--records", str(path), "--param", "ci,cx"], "unknown parameter 'cx'"),
        (["identify", "jeffcott", "--records", str(bad), "--param", "ci"], "column"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rotorjax: error:") and message in err[0], err


# ---- fits (one compiled program: ci, u from three records with x0 known) --------------------------
def _gauss_newton_reference(ci, u, s2):
    """Standard errors of (ci, u) from s^2 (J^T J)^-1 with J by central differences of the scipy model."""
    cols = []
    for name, v in (("ci", ci), ("u", u)):
        h = 1e-4 * v
        up = {"ci": ci, "u": u, name: v + h}
        dn = {"ci": ci, "u": u, name: v - h}
        cols.append(np.concatenate([((scipy_records(up["ci"], up["u"], w) - scipy_records(dn["ci"], dn["u"], w))
                                     / (2 * h)).reshape(-1) for w in OMEGAS]))
    J = np.stack(cols, axis=1)
    return np.sqrt(np.diag(s2 * np.linalg.inv(J.T @ J)))


def test_estimates_within_three_sigma_and_standard_errors_vs_scipy_gauss_newton():
    res = fit(1)
    assert res.converged and res.rank == 2 and not res.unidentifiable
    for n in ("ci", "u"):
        assert abs(res.estimates[n] - TRUE[n]) < 3 * res.std_errors[n], (n, res.estimates[n], res.std_errors[n])
    assert res.std_errors["ci"] / TRUE["ci"] < 0.01  # the records do determine ci to better than 1 %
    assert res.residual_rms == pytest.approx(NOISE, rel=0.15)
    assert res.noise_std**2 == pytest.approx(res.residual_rms**2 * res.n_residuals / (res.n_residuals - 2))
    ref = _gauss_newton_reference(res.estimates["ci"], res.estimates["u"], res.noise_std**2)
    assert res.std_errors["ci"] == pytest.approx(ref[0], rel=1e-3)
    assert res.std_errors["u"] == pytest.approx(ref[1], rel=1e-3)
    assert res.correlation[0, 0] == pytest.approx(1.0) and abs(res.correlation[0, 1]) < 1
    assert res.scale == {"ci": "log", "u": "log"}


def test_coverage_of_the_95_percent_intervals_over_seeds():
    hits, total = 0, 0
    for seed in range(100, 130):
        res = fit(seed)
        for n in ("ci", "u"):
            low, high = res.interval(n)
            hits += low <= TRUE[n] <= high
            total += 1
    assert 0.8 <= hits / total <= 1.0, f"coverage {hits}/{total}"


def test_cli_json_and_residual_plot(tmp_path, capsys):
    from rotorjax.cli import main

    path = tmp_path / "r.csv"
    write_records_csv(path, records(2))
    png = tmp_path / "res.png"
    sets = [f"--set={k}={v!r}" for k, v in {"m": M, "Kx": KX, "Ki": KI, "Kp": KP, "Kd": KD, **START}.items()]
    argv = ["identify", "jeffcott", "--records", str(path), "--param", "ci,u", "--x0", f"{X0[0]!r},{X0[1]!r}",
            *sets, "--json", "--plot", str(png)]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"estimates", "std_errors", "residual_rms", "correlation", "rank", "condition_number",
            "unidentifiable"} <= set(out)
    api = fit(2)
    assert out["estimates"]["ci"] == pytest.approx(api.estimates["ci"], rel=1e-9)
    assert out["std_errors"]["u"] == pytest.approx(api.std_errors["u"], rel=1e-9)
    assert out["correlation"]["ci"]["u"] == pytest.approx(float(api.correlation[0, 1]), rel=1e-9)
    assert png.stat().st_size > 10_000


def test_a_parameter_the_records_do_not_feel_is_unidentifiable():
    """kr only sizes the hysteretic loss (eta kr), and eta = 0: its Jacobian column is zero."""
    res = identify(plant(u=TRUE["u"]), records(3), ("ci", "kr"), x0=x0_state())
    assert res.rank == 1 and len(res.unidentifiable) == 1
    assert set(res.unidentifiable[0]["direction"]) == {"kr"}
    assert res.std_errors["kr"] is None and res.std_errors["ci"] is not None
    assert abs(res.estimates["ci"] - TRUE["ci"]) < 3 * res.std_errors["ci"]
    assert math.isinf(res.condition_number)


def test_initial_displacements_estimated_with_the_parameters():
    """Without x0 each record's start at rest is fitted too: each of the six displacements lands within
    4 sigma of X0 (six values at once: 3 sigma would fail one seed in 60)."""
    res = identify(plant(), records(4), ("ci", "u"), x0=None)
    assert res.converged and res.rank == 2 + 2 * len(OMEGAS) and res.n_fitted == 8
    for n in ("ci", "u"):
        assert abs(res.estimates[n] - TRUE[n]) < 3 * res.std_errors[n]
    assert np.all(np.abs(res.initial_displacements - np.asarray(X0)) < 4 * res.initial_std_errors)
    assert np.all(res.initial_std_errors < 2 * NOISE)


def test_two_parameters_entering_as_one_sum_are_one_direction():
    """Kx and Kp enter only through the net stiffness Kx + Ki Kp (Eq. 5.6-5.7): in the fitted
    coordinates (both linear: (Kx - Kx0) / |Kx0|, (Kp - Kp0) / |Kp0|) the unidentifiable direction is
    (Ki |Kp0|, -|Kx0|), normalised."""
    res = identify(plant(**TRUE), records(5), ("Kx", "Kp"), x0=x0_state())
    assert res.rank == 1 and len(res.unidentifiable) == 1
    assert res.scale == {"Kx": "linear", "Kp": "linear"}
    d = res.unidentifiable[0]["direction"]
    expected = np.array([KI * abs(KP), -abs(KX)]) / np.hypot(KI * KP, KX)
    got = np.array([d["Kx"], d["Kp"]]) * np.sign(d["Kx"])
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert res.std_errors == {"Kx": None, "Kp": None}


def test_records_of_unequal_length_and_gauss_newton():
    """A shorter record is padded in the vmapped run and counts with its own samples only; Gauss-Newton
    reaches the Levenberg-Marquardt minimum of the same residual."""
    import optimistix as optx

    full = records(6)
    short = Records(full.ids, full.omega, (TS, TS[:25], TS), (full.signals[0], full.signals[1][:25], full.signals[2]),
                    full.labels)
    res = identify(plant(), short, ("ci", "u"), x0=x0_state())
    assert res.n_residuals == 2 * (2 * TS.size + 25) and [r.shape for r in res.residuals] == [(41, 2), (25, 2), (41, 2)]
    for n in ("ci", "u"):
        assert abs(res.estimates[n] - TRUE[n]) < 3 * res.std_errors[n]
    assert res.residual_rms == pytest.approx(NOISE, rel=0.2)
    gn = identify(plant(), full, ("ci", "u"), x0=x0_state(), solver=optx.GaussNewton(rtol=1e-8, atol=1e-8))
    lm = fit(6)
    assert gn.converged
    for n in ("ci", "u"):
        assert gn.estimates[n] == pytest.approx(lm.estimates[n], abs=1e-3 * lm.std_errors[n])
        assert gn.std_errors[n] == pytest.approx(lm.std_errors[n], rel=1e-4)
