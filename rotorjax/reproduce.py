"""Rerun the thesis' simulation study and report, scenario by scenario, what it claims and what we find.

What runs
---------
Figure 5.5 (onset of instability of the hub's PD loop over speed, per hub preset)
and every Chapter 6 scenario (:mod:`rotorjax.scenarios`, Figures 6.1-6.33)
under the selected presets of its model (default: all of them). Scenarios with a
claim on the synchronous response also get the closed form or the reference
run the claim is judged against (below). Nothing is tuned: each scenario runs
exactly as :meth:`rotorjax.scenarios.Scenario.build` defines it, from the
model's default initial state (:meth:`rotorjax.ModelSpec.default_x0`), as the
per-scenario tests do.

Solver
------
Default :class:`rotorjax.ETDRK4` (fixed step 0.5 ms, the metrics' 2 kHz
sampling). Runs whose loops share a pytree structure (same plant class,
controller kinds, observer options, array shapes) are stacked and run as ONE
vmapped, compiled program, 13 programs for all 118 runs of the full study;
``settings=SolverSettings()`` runs the adaptive diffrax reference instead
(one jitted run at a time, compiled once per structure). The tests check that
both give the verdicts the per-scenario tests assert (all 118 runs compared once:
identical verdicts and claims). A run stopped at the air gap is dated to the first
0.5 ms sample at or after the crossing with ETDRK4; diffrax's ``Event`` fires at the
end of the adaptive step that crosses (no root finding), up to 24 ms later (measured).

Claims (``Scenario.claim``)
---------------------------
- ``sync_reduced`` (Hp reduces the synchronous vibration): the run's
  synchronous amplitude against the same loop with ``dH = 0`` (Gp and fixed
  gain kept; one more run). Holds when the run is stable and either the
  reference is unstable or the ratio is below 1.
- ``sync_persistent`` (not suppressed): the synchronous amplitude against the
  closed-form forced response of the non-adaptive linear loop,
  ``max_k |D (i w I - A)^-1 F|`` (numpy solve; ``F`` the imbalance forcing
  phasor, ``D`` the displacement map). Holds when the run is stable and the
  ratio is at least 0.5.

Figure 5.5
----------
The thesis puts the onset "near 70 rad/s" and uses it: 70 rad/s is subcritical
(Fig. 6.12, 6.14), 80 rad/s supercritical (Fig. 6.9, 6.13). A preset agrees
when its first onset lies in [70, 80] rad/s (this bracket comes from the
thesis' own scenarios, not from our numbers).

Outputs (:func:`write_report`)
------------------------------
``DIR/figures/<scenario>_<preset>.png`` (thesis style: mm over time, the
thesis' legend signals, +- air gap as the axis limits), ``DIR/verdicts.json``,
``DIR/index.md`` and ``DIR/index.html`` (self-contained: figures embedded as
base64 PNG). Figures of an earlier run into the same ``DIR`` that this run did not
produce are removed (only files named ``<scenario>_<preset>.png``), so the folder
always shows one run.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime
import fnmatch
import html
import json
import math
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import etd, scenarios
from .loop import ClosedLoop
from .models import MODELS, get_model
from .params import parameter_names, set_params
from .simulate import SolverSettings, simulate

FIG55 = "fig5.5"
"""Name of the Figure 5.5 row (hub onset of instability)."""
FIG55_BRACKET = (70.0, 80.0)
"""rad/s: the thesis' subcritical (Fig. 6.12) and supercritical (Fig. 6.9) speeds around its onset."""
FIG55_STATEMENT = ("Fig. 5.5: the PD-levitated hub becomes unstable near 70 rad/s (70 rad/s is subcritical in "
                   "Fig. 6.12/6.14, 80 rad/s supercritical in Fig. 6.9/6.13).")
FIG55_SPEEDS = (0.0, 200.0, 401)
"""Speed grid of Figure 5.5: start, stop (rad/s), points."""
PERSISTENT_FRACTION = 0.5
"""``sync_persistent``: the synchronous amplitude is at least this fraction of the forced response."""

SEED_DISCREPANCIES = (
    ("Kx, Ki", "Eq. 3.6/3.9 carry a factor 4; the listings (and Table 5.2) use mu0 Ag N^2 ib^2/d^3 = 5508.1 N/m "
     "and 11.02 N/A", "listings' values in every preset"),
    ("Ag", "Table 5.2: 3.28e-4 m^2; listings: 3.22e-4", "3.22e-4 (gives Table 5.2's own Kx)"),
    ("imbalance frequency", "Eq. 5.5/5.19/5.41: Omega; listings: cos(wd 2 pi t) with wd = Omega in rad/s, "
     "i.e. 2 pi Omega", "Omega in thesis / fe / thesis_table; 2 pi Omega in thesis_code / listing / fe_listing"),
    ("imbalance size", "Table 5.1: u = 0.05 kg m; captions and listings: 0.005, 0.001 as an eccentricity",
     "captions' values; at Omega they give millimetre responses beyond the air gap (rows marked 'gap')"),
    ("hub Kd", "flexhub10.m assigns Kd twice (position stiffness 10 N/m, PD 1000/10): onset 74.6 rad/s; "
     "Table 5.2 in the Eq. 5.6 convention: onset 91.4 rad/s", "thesis = Table 5.2, thesis_code = listing"),
    ("hub dG, dH units", "flexhub10.m: DG = 1500e6, DH = -100; captions: 1500, 100",
     "caption units, dG x 1e6, dH with the sign ADR theory asks for"),
    ("hub observer", "Eq. 5.53/5.54 poles -1000..-4000 with L = I: cond[C; T] ~ 2e9; flexhub10.m feeds it the "
     "total current", "printed observer in thesis / thesis_code; the *_conditioned presets use poles -100..-400"),
    ("shaft modes", "Table 5.3: flexible modes 39.6 and 95.6 rad/s; an FE of the ANSYS input (Appendix I) gives "
     "95.7 and 233.9", "fe / fe_listing: our FE; thesis_table / listing: Table 5.3"),
    ("shaft AMB on flexible modes", "Eq. 5.66: AMB forces on all modes; Model.m: rigid-body modes only",
     "fe / thesis_table: all modes; listing / fe_listing: rigid only"),
    ("sampled data", "listings: ode45 per 1/5000 s sample, control held, Euler adaptation, finite-difference "
     "velocities", "one continuous augmented ODE (design card)"),
)
"""(topic, what the thesis' text and listings say, what rotorjax does): SEED_NOTES.md and the README's
"Where the thesis disagrees" table, summarised."""


# ---- selection -------------------------------------------------------------------------
def _matches(name: str, patterns) -> bool:
    for pat in patterns:
        if name == pat:
            return True
        if any(ch in pat for ch in "*?[") and fnmatch.fnmatchcase(name, pat):
            return True
        if not any(ch in pat for ch in "*?[") and pat not in _all_names() and pat in name:
            return True
    return False


def _all_names() -> tuple[str, ...]:
    return (FIG55,) + scenarios.names()


def _split(values) -> list[str]:
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


def select(presets=None, only=None) -> list[tuple[str, str, str]]:
    """The ``(name, model, preset)`` triples a :func:`reproduce` call runs, in thesis order.

    Parameters
    ----------
    presets : preset names (str, comma list or iterable; default every preset of each model).
        A scenario runs under each given preset its model has.
    only : name patterns (str, comma list or iterable; default all): an exact name
        (``fig6.3``), a glob (``fig6.1*``) or a substring (``6.2``).

    Raises ``ValueError`` for a preset no model has, or a selection that is empty.
    """
    wanted = _split(presets)
    known = sorted({p for spec in MODELS.values() for p in spec.presets})
    for p in wanted:
        if p not in known:
            raise ValueError(f"unknown preset {p!r}; known: {', '.join(known)}")
    patterns = _split(only)
    out = []
    for name in _all_names():
        if patterns and not _matches(name, patterns):
            continue
        model = "flexhub" if name == FIG55 else scenarios.get(name).model
        spec = get_model(model)
        for preset in spec.presets:
            if not wanted or preset in wanted:
                out.append((name, model, preset))
    if not out:
        what = f"--only {','.join(patterns)!s}" if patterns else "the study"
        raise ValueError(f"nothing to run: {what} with presets {','.join(wanted) or 'all'} matches no scenario; "
                         f"names: {FIG55}, fig6.1 ... fig6.33")
    return out


# ---- results -----------------------------------------------------------------------------
@dataclass(frozen=True)
class _Checked:
    """What every report row has: which figure under which preset, the thesis' statement
    and verdict, ours, and whether they agree."""

    scenario: str
    model: str
    preset: str
    statement: str
    thesis_verdict: str
    verdict: str
    agree: bool


@dataclass(frozen=True)
class Row(_Checked):
    """One scenario under one preset: the thesis' statement, our verdict, the metrics.

    Lengths in mm, rates in 1/s, times in s. ``gap_time``: when the run reached the
    air gap (None if it did not). ``claim_ratio``: see the module docstring.
    ``matches_documented``: our verdict equals :meth:`Scenario.expected_verdict`, i.e.
    any disagreement with the thesis is the documented one.
    """

    matches_documented: bool
    gap_time: float | None
    max_displacement_mm: float
    final_amplitude_mm: float
    sync_amplitude_mm: float | None
    growth_rate: float
    settling_time: float | None
    t_final: float
    parameters: dict
    controller: dict
    claim: str | None = None
    claim_holds: bool | None = None
    claim_ratio: float | None = None
    claim_reference_mm: float | None = None
    claim_reference: str | None = None
    disagreement: str | None = None
    notes: str = ""
    figure: str | None = None


@dataclass(frozen=True)
class OnsetRow(_Checked):
    """Figure 5.5 under one hub preset: onset speeds (rad/s) of the PD loop, agreement with the thesis."""

    onset_speeds: tuple
    max_real_at: dict
    figure: str | None = None


@dataclass(frozen=True)
class Report:
    """What :func:`reproduce` found; ``rows``: :class:`Row` per scenario and preset, ``onsets``:
    :class:`OnsetRow` per hub preset, ``run_time_s``: wall time, s."""

    rows: tuple
    onsets: tuple
    presets: dict
    versions: dict
    solver: str
    run_time_s: float
    started_utc: str
    selection: dict = field(default_factory=dict)

    @property
    def n_agree(self) -> int:
        return sum(r.agree for r in self.rows + self.onsets)

    @property
    def n_total(self) -> int:
        return len(self.rows) + len(self.onsets)

    def as_dict(self) -> dict:
        """Plain JSON-serialisable dict (the schema of ``verdicts.json``)."""
        return {
            "schema": "rotorjax.reproduce/1",
            "started_utc": self.started_utc,
            "run_time_s": self.run_time_s,
            "solver": self.solver,
            "versions": self.versions,
            "selection": self.selection,
            "presets": self.presets,
            "summary": {"rows": self.n_total, "agree": self.n_agree, "scenario_rows": len(self.rows),
                        "matches_documented": sum(r.matches_documented for r in self.rows)},
            "figure_5_5": [dataclasses.asdict(r) for r in self.onsets],
            "scenarios": [dataclasses.asdict(r) for r in self.rows],
            "seed_discrepancies": [{"topic": t, "thesis": a, "rotorjax": b} for t, a, b in SEED_DISCREPANCIES],
        }


def versions() -> dict:
    """Versions of rotorjax, python, jax, jaxlib, numpy, diffrax, equinox, matplotlib and the machine."""
    import diffrax
    import jaxlib
    import matplotlib

    from . import __version__

    return {
        "rotorjax": __version__,
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "diffrax": diffrax.__version__,
        "equinox": eqx.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "jax_backend": jax.default_backend(),
    }


# ---- running ------------------------------------------------------------------------------
@dataclass
class _Outcome:
    metrics: dict
    ts: np.ndarray
    disp: np.ndarray
    valid: np.ndarray
    stopped: bool
    finite: bool


@dataclass
class _Job:
    key: tuple
    loop: ClosedLoop
    x0: np.ndarray
    t_end: float


def _metrics_dict(m, i=None) -> dict:
    pick = (lambda a: np.asarray(a)) if i is None else (lambda a: np.asarray(a)[i])
    return {k: pick(getattr(m, k)).item() for k in
            ("max_displacement", "final_amplitude", "sync_amplitude", "growth_rate", "unstable", "t_final",
             "settling_time", "settled")}


def _structure_key(job: _Job):
    leaves, treedef = jax.tree.flatten(job.loop)
    return (treedef, tuple((np.shape(a), np.asarray(a).dtype.str) for a in leaves), job.t_end)


@eqx.filter_jit
def _etd_batch(loops, x0s, t_end, settings):
    return jax.vmap(lambda lp, x: etd.run(lp, x, t_end, settings, True))(loops, x0s)


def _run_group_etd(jobs, settings) -> list[_Outcome]:
    loops = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, dtype=float) for x in xs]), *[j.loop for j in jobs])
    x0s = jnp.stack([jnp.asarray(j.x0, dtype=float) for j in jobs])
    res = _etd_batch(loops, x0s, float(jobs[0].t_end), settings)
    disp = np.asarray(res.displacements)
    ts = np.arange(disp.shape[1]) * float(settings.dt)
    out = []
    for i in range(len(jobs)):
        m = _metrics_dict(res.metrics, i)
        # a run frozen at the gap after a few steps has no synchronous fit (NaN); it is not used then
        finite = bool(np.all(np.isfinite(disp[i]))) and all(
            np.isfinite(v) for k, v in m.items() if k != "sync_amplitude" or m["t_final"] >= 1.0)
        out.append(_Outcome(m, ts, disp[i], ts <= m["t_final"] + 0.5 * float(settings.dt),
                            bool(np.asarray(res.stopped)[i]), finite))
    return out


_SIM = jax.jit(simulate, static_argnums=(2, 3))


def _run_group_diffrax(jobs, settings) -> list[_Outcome]:
    out = []
    for j in jobs:
        r = _SIM(j.loop, jnp.asarray(j.x0, dtype=float), float(j.t_end), settings)
        if not bool(r.success):
            raise RuntimeError(f"diffrax did not finish {j.key} (max_steps reached)")
        m = _metrics_dict(r.metrics)
        disp = np.asarray(r.displacements)
        out.append(_Outcome(m, np.asarray(r.ts), disp, np.asarray(r.valid), bool(r.stopped),
                            bool(np.all(np.isfinite(disp)))))
    return out


def _run_jobs(jobs, settings, progress, done0, total, t0) -> dict:
    groups: dict = {}
    for j in jobs:
        groups.setdefault(_structure_key(j), []).append(j)
    results = {}
    done = done0
    runner = _run_group_etd if isinstance(settings, etd.ETDRK4) else _run_group_diffrax
    for gi, group in enumerate(groups.values()):
        order = _all_names()
        names = sorted({j.key[0] for j in group}, key=order.index)
        label = f"{group[0].key[1]} batch {gi + 1}/{len(groups)}: {len(group)} runs ({names[0]}..{names[-1]})"
        if progress is not None:
            progress(done, total, "running " + label)
        for j, o in zip(group, runner(group, settings)):
            if not o.finite:
                raise RuntimeError(f"{j.key[0]} ({j.key[2]}): the run produced NaN or inf; use a smaller step")
            results[j.key] = o
        done += len(group)
        if progress is not None:
            progress(done, total, f"done {label} at {time.perf_counter() - t0:.0f} s")
    return results


def _forced_amplitude(loop: ClosedLoop) -> float:
    """Closed-form steady imbalance response of the non-adaptive linear loop: max over the
    displacement signals of ``|D (i w I - A)^-1 F|``, m (numpy)."""
    p = loop.plant
    A = np.asarray(loop.linear_matrix())
    w = float(p.synchronous_frequency)
    if w <= 0.0:
        return 0.0
    F = np.asarray(p.forcing(0.0)) - 1j * np.asarray(p.forcing(math.pi / (2.0 * w)))
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, F)
    D = np.asarray(jax.jacfwd(p.displacements)(jnp.zeros(p.n_states)))
    return float(np.max(np.abs(D @ X)))


def _plant_parameters(model: str, plant) -> dict:
    keys = {"jeffcott": ("omega", "u", "ci"), "flexhub": ("omega", "u", "cH"),
            "flexshaft": ("omega", "u", "zeta")}[model]
    return {k: float(getattr(plant, k)) for k in keys}


def _title(name, preset, params, s) -> str:
    bits = [f"Omega={params['omega']:g} rad/s", f"u={params['u']:g}"]
    bits += [f"{k}={v:g}" for k, v in params.items() if k not in ("omega", "u")]
    bits += [f"dG={s.dG:g}", f"dH={s.dH:g}"]
    ctrl = {"none": "no ADR", "adr": "ADR", "fixed": "fixed gain"}[s.controller]
    return f"{name} ({preset}): " + ", ".join(bits) + f", {ctrl}"


def _figure_55(preset, fig_dir) -> OnsetRow:
    from .analysis import max_real_part, onset_speeds

    loop = ClosedLoop(get_model("flexhub").make_plant(preset))
    start, stop, n = FIG55_SPEEDS
    ws = np.linspace(start, stop, n)
    mr = np.asarray(max_real_part(loop, ws))
    on = tuple(float(v) for v in onset_speeds(loop, ws).speeds)
    lo, hi = FIG55_BRACKET
    agree = bool(on) and lo <= on[0] <= hi
    verdict = ("onset " + ", ".join(f"{v:.3f}" for v in on) + " rad/s") if on else "no onset in 0-200 rad/s"
    at = {f"{w:g}": float(np.asarray(max_real_part(loop, [w]))[0]) for w in (60.0, 70.0, 80.0, 120.0)}
    figure = None
    if fig_dir is not None:
        from .plotting import plot_stability

        figure = f"figures/{FIG55}_{preset}.png"
        plot_stability(ws, mr, on, f"Fig. 5.5 ({preset}): max real part of the hub's PD loop",
                       os.path.join(fig_dir, os.path.basename(figure)))
    return OnsetRow(FIG55, "flexhub", preset, FIG55_STATEMENT, "onset near 70 rad/s", verdict, agree, on, at,
                    figure)


class _Plottable:
    """The fields of a single run :func:`rotorjax.plotting.plot_time_series` draws."""

    def __init__(self, o: _Outcome, labels):
        self.ts, self.valid, self.displacements, self.labels = o.ts, o.valid, o.disp, labels
        self.stopped = o.stopped
        self.metrics = type("M", (), {"t_final": o.metrics["t_final"]})()


def reproduce(
    out_dir: str | None = None,
    presets=None,
    only=None,
    settings: etd.ETDRK4 | SolverSettings = etd.ETDRK4(),
    progress: Callable[[int, int, str], None] | None = None,
) -> Report:
    """Run Figure 5.5 and the Chapter 6 scenarios; write figures and reports into ``out_dir``.

    Parameters
    ----------
    out_dir : folder for ``figures/``, ``verdicts.json``, ``index.md``, ``index.html``
        (created; None: run only, write nothing).
    presets, only : see :func:`select`.
    settings : :class:`rotorjax.ETDRK4` (batched, default) or :class:`rotorjax.SolverSettings`
        (adaptive diffrax, one run at a time).
    progress : ``progress(done, total, message)`` called as runs finish (done, total: runs).

    Returns
    -------
    :class:`Report` (also written by :func:`write_report` when ``out_dir`` is given).
    """
    t0 = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    chosen = select(presets, only)
    fig_dir = None
    if out_dir is not None:
        fig_dir = os.path.join(out_dir, "figures")
        try:
            os.makedirs(fig_dir, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create output folder {out_dir!r}: {exc.strerror or exc}") from None
        if not os.access(fig_dir, os.W_OK):
            raise OSError(f"output folder {out_dir!r} is not writable")

    jobs, rows_in = [], []
    onsets = []
    for name, model, preset in chosen:
        if name == FIG55:
            continue
        s = scenarios.get(name)
        spec = get_model(model)
        loop = s.build(preset)
        x0 = np.asarray(spec.default_x0(loop.plant), dtype=float)
        jobs.append(_Job((name, model, preset, "run"), loop, x0, s.t_end))
        if s.claim == "sync_reduced" and "dH" in parameter_names(loop):
            jobs.append(_Job((name, model, preset, "no_hp"), set_params(loop, {"dH": 0.0}), x0, s.t_end))
        rows_in.append((s, preset, loop))
    total = len(jobs) + sum(1 for n, *_ in chosen if n == FIG55)
    if progress is not None:
        progress(0, total, f"built {len(jobs)} runs in {time.perf_counter() - t0:.0f} s")
    done = 0
    for name, model, preset in chosen:
        if name == FIG55:
            if progress is not None:
                progress(done, total, f"Figure 5.5: onset speeds of the hub's PD loop ({preset})")
            onsets.append(_figure_55(preset, fig_dir))
            done += 1
    results = _run_jobs(jobs, settings, progress, done, total, t0)

    rows = []
    if progress is not None and fig_dir is not None:
        progress(total, total, f"writing {len(rows_in)} figures and the report")
    for s, preset, loop in rows_in:
        o = results[(s.name, s.model, preset, "run")]
        m = o.metrics
        verdict = "unstable" if m["unstable"] else "stable"
        params = _plant_parameters(s.model, loop.plant)
        sync_ok = m["t_final"] >= 1.0  # the synchronous fit needs a second of run
        claim_holds = claim_ratio = ref_mm = None
        ref_what = None
        if s.claim == "sync_reduced":
            ref = results.get((s.name, s.model, preset, "no_hp"))
            ref_what = "same loop with dH = 0"
            if ref is not None:
                ref_unstable = bool(ref.metrics["unstable"])
                ref_mm = ref.metrics["sync_amplitude"] * 1e3 if ref.metrics["t_final"] >= 1.0 else None
                if sync_ok and ref_mm:
                    claim_ratio = m["sync_amplitude"] * 1e3 / ref_mm
                claim_holds = verdict == "stable" and (ref_unstable or (claim_ratio is not None and claim_ratio < 1))
                if ref_unstable:
                    ref_what += " (unstable)"
        elif s.claim == "sync_persistent":
            ref_what = "closed-form forced response of the linear loop"
            forced = _forced_amplitude(loop)
            ref_mm = forced * 1e3
            if sync_ok and forced > 0:
                claim_ratio = m["sync_amplitude"] / forced
            claim_holds = verdict == "stable" and claim_ratio is not None and claim_ratio >= PERSISTENT_FRACTION
        figure = None
        if fig_dir is not None:
            from .plotting import plot_time_series

            figure = f"figures/{s.name}_{preset}.png"
            plot_time_series(_Plottable(o, loop.plant.displacement_labels), _title(s.name, preset, params, s),
                             os.path.join(fig_dir, os.path.basename(figure)), float(loop.plant.clearance),
                             type(loop.plant).plot_labels)
        rows.append(Row(
            scenario=s.name, model=s.model, preset=preset, statement=s.statement, thesis_verdict=s.thesis_verdict,
            verdict=verdict, agree=verdict == s.thesis_verdict,
            matches_documented=verdict == s.expected_verdict(preset),
            gap_time=round(m["t_final"], 6) if o.stopped else None, max_displacement_mm=m["max_displacement"] * 1e3,
            final_amplitude_mm=m["final_amplitude"] * 1e3,
            sync_amplitude_mm=m["sync_amplitude"] * 1e3 if sync_ok else None, growth_rate=m["growth_rate"],
            settling_time=m["settling_time"] if (m["settled"] and verdict == "stable") else None,
            t_final=m["t_final"], parameters=params,
            controller={"kind": s.controller, "dG": s.dG, "dH": s.dH, "t_on_G": s.t_on_G, "t_on_H": s.t_on_H},
            claim=s.claim, claim_holds=claim_holds, claim_ratio=claim_ratio, claim_reference_mm=ref_mm,
            claim_reference=ref_what, disagreement=s.disagreements.get(preset), notes=s.notes, figure=figure,
        ))
    used = dict.fromkeys((m, p) for _, m, p in chosen)  # thesis order
    report = Report(
        rows=tuple(rows), onsets=tuple(onsets),
        presets={f"{m}/{p}": get_model(m).presets[p].description for m, p in used},
        versions=versions(), solver=_solver_text(settings), run_time_s=0.0, started_utc=started,
        selection={"presets": _split(presets) or "all", "only": _split(only) or "all"},
    )
    report = dataclasses.replace(report, run_time_s=round(time.perf_counter() - t0, 1))  # all but the write
    if out_dir is not None:
        write_report(report, out_dir)
    if progress is not None:
        progress(total, total, f"finished in {report.run_time_s:.0f} s")
    return report


def _solver_text(settings) -> str:
    if isinstance(settings, etd.ETDRK4):
        return (f"ETDRK4, fixed step {settings.dt * 1e3:g} ms, runs of one loop structure batched with jax.vmap "
                "(rotorjax.etd); a stop at the air gap is dated to the first step at or after the crossing")
    return (f"diffrax {type(settings.solver).__name__}, adaptive (rtol {settings.rtol:g}, atol {settings.atol:g}), "
            f"samples at {settings.sample_rate:g} Hz (rotorjax.simulate); a stop at the air gap is dated to the end "
            "of the solver step that crossed it")


# ---- writers ------------------------------------------------------------------------------
def _f(v, fmt="{:.3f}", none="-"):
    if v is None:
        return none
    if abs(v) >= 1e4:  # a run that blew up within one step before it was frozen at the gap
        return f"{v:.3g}"
    return fmt.format(v)


def _growth(r):
    """The growth rate where it means something: over the last second of a run at least 1 s long."""
    return r.growth_rate if r.t_final >= 1.0 else None


def _verdict_text(r) -> str:
    if isinstance(r, OnsetRow):
        return r.verdict
    return r.verdict + (f" (gap at {r.gap_time:.4g} s)" if r.gap_time is not None else "")


def _claim_text(r) -> str:
    if r.claim is None:
        return ""
    held = {True: "holds", False: "does not hold", None: "not judged"}[r.claim_holds]
    ratio = f", ratio {r.claim_ratio:.3f}" if r.claim_ratio is not None else ""
    ref = f" vs {r.claim_reference_mm:.4g} mm ({r.claim_reference})" if r.claim_reference_mm is not None else (
        f" vs {r.claim_reference}" if r.claim_reference else "")
    return f"{r.claim}: {held}{ratio}{ref}"


VERDICT_NOTE = ("Verdict: unstable when a displacement reaches the air gap ('gap at': when, dated as the solver "
                "line says) or the envelope grows faster than 0.1 1/s over the last second (README, 'The verdict'). "
                "Sync. amplitude and growth: over the last second ('-' for runs shorter than 1 s). Settling: 5 % band "
                "of the initial displacement ('-' if not settled). Claims: sync_reduced against the same loop with "
                "dH = 0, sync_persistent against the closed-form forced response (ratio >= 0.5).")
TABLE_COLUMNS = ("scenario", "model", "preset", "thesis says", "our verdict", "agrees", "max disp. [mm]",
                 "sync amp. [mm]", "growth [1/s]", "settling [s]", "claim", "why it differs")


def _table_cells(r) -> list[str]:
    if isinstance(r, OnsetRow):
        why = "" if r.agree else (f"onset outside the thesis' {FIG55_BRACKET[0]:g}-{FIG55_BRACKET[1]:g} rad/s bracket "
                                  f"(max Re at 80 rad/s: {r.max_real_at['80']:.3f} 1/s)")
        return [r.scenario, r.model, r.preset, r.thesis_verdict, r.verdict, "yes" if r.agree else "**no**",
                "", "", "", "", "", why]
    why = ""
    if not r.agree:
        why = r.disagreement or _undocumented(r)
    elif r.disagreement:
        why = "(documented disagreement not seen: " + r.disagreement + ")"
    return [r.scenario, r.model, r.preset, r.thesis_verdict, _verdict_text(r), "yes" if r.agree else "**no**",
            _f(r.max_displacement_mm), _f(r.sync_amplitude_mm, "{:.4f}"), _f(_growth(r)),
            _f(r.settling_time, "{:.2f}"), _claim_text(r), why]


def _undocumented(r) -> str:
    """The text for a disagreement the scenario does not record for this preset (with what it
    records for the scenario's other presets, which may share the cause)."""
    other = scenarios.get(r.scenario).disagreements
    text = "NOT DOCUMENTED for this preset in Scenario.disagreements"
    if other:
        text += "; recorded for " + "; ".join(f"{p}: {t}" for p, t in other.items())
    return text


def _ordered(report):
    """Rows in thesis order: Figure 5.5 first, then each scenario with its presets."""
    return list(report.onsets) + list(report.rows)


def verdict_table_md(report: Report) -> str:
    """The verdict table as Markdown (one row per scenario and preset)."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for r in _ordered(report):
        lines.append("| " + " | ".join(_md_escape(c) for c in _table_cells(r)) + " |")
    return "\n".join(lines)


def _summary_lines(report: Report) -> list[str]:
    n_doc = sum(r.matches_documented for r in report.rows)
    bad = [r for r in _ordered(report) if not r.agree]
    undocumented = [r for r in report.rows if not r.matches_documented]
    lines = [
        f"{report.n_agree} of {report.n_total} rows agree with the thesis' verdict; "
        f"{len(bad)} do not (listed below with the numbers and the cause we documented).",
        f"{n_doc} of {len(report.rows)} scenario rows give the verdict `Scenario.expected_verdict` records "
        "(the thesis' one, or the documented disagreement); "
        + ("none differ from it." if not undocumented else
           "these differ from it: " + ", ".join(f"{r.scenario} ({r.preset})" for r in undocumented) + "."),
    ]
    return lines


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def render_markdown(report: Report, figures=True) -> str:
    """``index.md``: summary, the table, what does not reproduce, presets, seed discrepancies,
    versions and run time, then the figures (links relative to the report folder)."""
    out = ["# rotorjax reproduce: the thesis' simulation study, scenario by scenario", ""]
    out += [f"Run {report.started_utc}, {report.run_time_s:.0f} s wall time. Solver: {report.solver}.", ""]
    out += _summary_lines(report) + [""]
    out += ["## Verdicts", "", verdict_table_md(report), ""]
    out += [VERDICT_NOTE, ""]
    bad = [r for r in _ordered(report) if not r.agree]
    out += ["## What does not reproduce", ""]
    if not bad:
        out += ["Every row agrees with the thesis.", ""]
    for r in bad:
        if isinstance(r, OnsetRow):
            out.append(f"- **{r.scenario} ({r.preset})**: thesis: {r.thesis_verdict}; ours: {r.verdict}; max Re "
                       + ", ".join(f"{v:.3f} 1/s at {w} rad/s" for w, v in r.max_real_at.items()) + ".")
        else:
            out.append(f"- **{r.scenario} ({r.preset})**: thesis: {r.thesis_verdict}; ours: {_verdict_text(r)}, "
                       f"max displacement {_f(r.max_displacement_mm)} mm, growth {_f(_growth(r))} 1/s. "
                       f"Why: {r.disagreement or _undocumented(r)}.")
    out += ["", "## Presets used", "", "| model/preset | what it reads the thesis as |", "|---|---|"]
    out += [f"| {k} | {_md_escape(v)} |" for k, v in report.presets.items()]
    out += ["", "## Where the thesis disagrees with itself (seed notes), and what each preset does", "",
            "| topic | thesis text / listings | rotorjax |", "|---|---|---|"]
    out += [f"| {t} | {_md_escape(a)} | {_md_escape(b)} |" for t, a, b in SEED_DISCREPANCIES]
    out += ["", "## Versions", "", "| package | version |", "|---|---|"]
    out += [f"| {k} | {v} |" for k, v in report.versions.items()]
    out += ["", f"Run time: {report.run_time_s:.1f} s.", ""]
    if figures:
        out += ["## Figures", ""]
        for r in _ordered(report):
            if r.figure:
                out += [f"### {r.scenario} ({r.preset})", "", f"![{r.scenario} {r.preset}]({r.figure})", ""]
    return "\n".join(out)


_CSS = """body{font-family:sans-serif;margin:1.5em;max-width:1600px}table{border-collapse:collapse;font-size:12px}
td,th{border:1px solid #bbb;padding:3px 5px;vertical-align:top}th{background:#eee;position:sticky;top:0}
tr.no td{background:#fde8e8}td.why{max-width:420px}img{max-width:700px;border:1px solid #ddd}
.figs{display:flex;flex-wrap:wrap;gap:10px}.fig{width:710px}.fig p{margin:2px;font-size:12px}"""


def render_html(report: Report, out_dir: str | None = None) -> str:
    """``index.html``: the same content as :func:`render_markdown`, self-contained (PNG figures
    read from ``out_dir`` and embedded as base64 data URIs; none if ``out_dir`` is None)."""
    e = html.escape
    h = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
         "<title>rotorjax reproduce</title>", f"<style>{_CSS}</style></head><body>",
         "<h1>rotorjax reproduce: the thesis' simulation study, scenario by scenario</h1>",
         f"<p>Run {e(report.started_utc)}, {report.run_time_s:.0f} s wall time. Solver: {e(report.solver)}.</p>"]
    h += [f"<p>{e(line).replace('`', '')}</p>" for line in _summary_lines(report)]
    h += ["<h2 id='verdicts'>Verdicts</h2>", f"<p>{e(VERDICT_NOTE)}</p>", "<table id='verdict-table'><thead><tr>"]
    h += [f"<th>{e(c)}</th>" for c in TABLE_COLUMNS] + ["</tr></thead><tbody>"]
    for r in _ordered(report):
        cells = _table_cells(r)
        cells[5] = "yes" if r.agree else "no"
        anchor = f"{r.scenario}_{r.preset}"
        h.append(f"<tr class='{'yes' if r.agree else 'no'}' data-scenario='{e(r.scenario)}' "
                 f"data-preset='{e(r.preset)}'>")
        for i, c in enumerate(cells):
            if i == 0 and r.figure:
                h.append(f"<td><a href='#fig-{e(anchor)}'>{e(c)}</a></td>")
            else:
                h.append(f"<td{' class=why' if i == len(cells) - 1 else ''}>{e(c)}</td>")
        h.append("</tr>")
    h += ["</tbody></table>", "<h2>Presets used</h2><table><tr><th>model/preset</th><th>reading</th></tr>"]
    h += [f"<tr><td>{e(k)}</td><td>{e(v)}</td></tr>" for k, v in report.presets.items()]
    h += ["</table>", "<h2>Where the thesis disagrees with itself (seed notes)</h2>",
          "<table><tr><th>topic</th><th>thesis text / listings</th><th>rotorjax</th></tr>"]
    h += [f"<tr><td>{e(t)}</td><td>{e(a)}</td><td>{e(b)}</td></tr>" for t, a, b in SEED_DISCREPANCIES]
    h += ["</table>", "<h2>Versions</h2><table>"]
    h += [f"<tr><td>{e(k)}</td><td>{e(str(v))}</td></tr>" for k, v in report.versions.items()]
    h += ["</table>", f"<p>Run time: {report.run_time_s:.1f} s.</p>", "<h2>Figures</h2><div class='figs'>"]
    for r in _ordered(report):
        if not r.figure or out_dir is None:
            continue
        path = os.path.join(out_dir, r.figure)
        if not os.path.isfile(path):
            continue
        with open(path, "rb") as fh:
            data = base64.b64encode(fh.read()).decode("ascii")
        cap = f"{r.scenario} ({r.preset}): thesis {r.thesis_verdict}; ours {_verdict_text(r)}"
        h.append(f"<div class='fig' id='fig-{e(r.scenario)}_{e(r.preset)}'><img alt='{e(r.scenario)} "
                 f"{e(r.preset)}' src='data:image/png;base64,{data}'><p>{e(cap)}</p></div>")
    h += ["</div></body></html>"]
    return "\n".join(h)


def load_report(path: str) -> Report:
    """The :class:`Report` stored in a ``verdicts.json`` written by :func:`write_report`."""
    with open(path, encoding="utf-8") as fh:
        d = json.load(fh)
    if d.get("schema") != "rotorjax.reproduce/1":
        raise ValueError(f"{path} is not a rotorjax reproduce verdicts.json (schema {d.get('schema')!r})")
    rows = tuple(Row(**r) for r in d["scenarios"])
    onsets = tuple(OnsetRow(**{**r, "onset_speeds": tuple(r["onset_speeds"])}) for r in d["figure_5_5"])
    return Report(rows=rows, onsets=onsets, presets=d["presets"], versions=d["versions"], solver=d["solver"],
                  run_time_s=d["run_time_s"], started_utc=d["started_utc"], selection=d.get("selection", {}))


def _atomic_write(path: str, text: str) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _remove_stale_figures(report: Report, out_dir: str) -> list:
    """Delete ``out_dir/figures/<scenario>_<preset>.png`` files of earlier runs that ``report`` did not
    produce (only names of that form for known scenarios and presets); returns the removed names."""
    import re

    fig_dir = os.path.join(out_dir, "figures")
    if not os.path.isdir(fig_dir):
        return []
    keep = {os.path.basename(r.figure) for r in report.rows + report.onsets if r.figure}
    known = set(scenarios.names()) | {FIG55}
    presets = {p for m in MODELS for p in get_model(m).presets}
    removed = []
    for name in sorted(os.listdir(fig_dir)):
        m = re.fullmatch(r"(fig\d+\.\d+)_(\w+)\.png", name)
        if m and name not in keep and m.group(1) in known and m.group(2) in presets:
            os.remove(os.path.join(fig_dir, name))
            removed.append(name)
    return removed


def write_report(report: Report, out_dir: str) -> dict:
    """Write ``verdicts.json``, ``index.md`` and ``index.html`` into ``out_dir`` and remove figures of
    earlier runs into the same folder that this report does not contain (so that the folder shows
    one run); returns the written paths."""
    os.makedirs(out_dir, exist_ok=True)
    _remove_stale_figures(report, out_dir)
    paths = {k: os.path.join(out_dir, k) for k in ("verdicts.json", "index.md", "index.html")}
    _atomic_write(paths["verdicts.json"], json.dumps(report.as_dict(), indent=2, default=_json_default))
    _atomic_write(paths["index.md"], render_markdown(report))
    _atomic_write(paths["index.html"], render_html(report, out_dir))
    return paths


def _json_default(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


__all__ = ["FIG55", "OnsetRow", "Report", "Row", "load_report", "reproduce", "select", "verdict_table_md",
           "render_markdown", "render_html", "write_report", "versions"]
