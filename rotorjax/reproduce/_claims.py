"""Verdicts and claims: a scenario run's row (verdict, synchronous-response claim against its
reference, the check of a documented disagreement's cause) and the row of an onset scenario
(onset of instability of a model's loop without added control over speed, e.g. Figure 5.5)."""

from __future__ import annotations

import math
import os

import jax
import jax.numpy as jnp
import numpy as np

from ..loop import ClosedLoop
from ..models import get_model
from ._report import OnsetRow, Row
from ._run import _Outcome

PERSISTENT_FRACTION = 0.5
"""``sync_persistent``: the synchronous amplitude is at least this fraction of the forced response."""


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
    """The plant parameters a row reports: the model's ``title_parameters`` (speed ``omega`` rad/s,
    imbalance ``u`` and, for the thesis models, their damping), SI units."""
    return {k: float(plant.parameter_where(k)(plant)) for k in get_model(model).title_parameters}


def _verdict(values: dict) -> str:
    """``"stable"``, ``"unstable"`` or ``"undetermined"`` (a run whose numbers cannot decide:
    status other than ``ok``/``reached_gap``) from a run's metric values (:func:`_metrics_dict`)."""
    if not values["determined"]:
        return "undetermined"
    return "unstable" if values["unstable"] else "stable"


def _mm(v):
    """m -> mm, None for an undefined (NaN) value."""
    return None if v is None or not math.isfinite(v) else v * 1e3


def _num(v):
    """A finite float or None."""
    return None if v is None or not math.isfinite(v) else v


def _judge_claim(s, preset, loop, o: _Outcome, results: dict):
    """``(claim_holds, claim_ratio, claim_reference_mm, claim_reference)`` of scenario ``s`` under
    ``preset`` (all None for a scenario without a claim; see :mod:`rotorjax.reproduce`).

    ``o``: the scenario's run; ``results``: every run of the study by job key (``sync_reduced``
    reads the ``dH = 0`` reference there).
    """
    m = o.values
    verdict = _verdict(m)
    sync_ok = m["t_final"] >= 1.0  # the synchronous fit needs a second of run
    claim_holds = claim_ratio = ref_mm = None
    ref_what = None
    if s.claim == "sync_reduced":
        ref = results.get((s.name, s.model, preset, "no_hp"))
        ref_what = "same loop with dH = 0"
        if ref is not None:
            ref_unstable = bool(ref.values["unstable"]) and bool(ref.values["determined"])
            ref_mm = _mm(ref.values["sync_amplitude"]) if ref.values["t_final"] >= 1.0 else None
            if sync_ok and ref_mm and math.isfinite(m["sync_amplitude"]):
                claim_ratio = m["sync_amplitude"] * 1e3 / ref_mm
            claim_holds = verdict == "stable" and (ref_unstable or (claim_ratio is not None and claim_ratio < 1))
            if ref_unstable:
                ref_what += " (unstable)"
    elif s.claim == "sync_persistent":
        ref_what = "closed-form forced response of the linear loop"
        forced = _forced_amplitude(loop)
        ref_mm = forced * 1e3
        if sync_ok and forced > 0 and math.isfinite(m["sync_amplitude"]):
            claim_ratio = m["sync_amplitude"] / forced
        claim_holds = verdict == "stable" and claim_ratio is not None and claim_ratio >= PERSISTENT_FRACTION
    return claim_holds, claim_ratio, ref_mm, ref_what


INTERVENTION = "intervention"
"""Job tag of the run with a disagreement's intervention; ``(INTERVENTION, k)`` for its k-th
``alone`` entry."""


def intervention_keys(s, preset) -> list:
    """``[(job_key, Intervention), ...]``: the runs the disagreement of scenario ``s`` under
    ``preset`` asks for (its intervention, then each ``alone`` entry); empty without one."""
    d = s.disagreements.get(preset)
    if d is None or d.intervention is None:
        return []
    base = (s.name, s.model, preset)
    return [(base + (INTERVENTION,), d.intervention)] + [
        (base + ((INTERVENTION, k),), iv) for k, iv in enumerate(d.alone)]


def _intervention_result(iv, o: _Outcome | None, thesis_verdict: str) -> dict:
    """``{"intervention": {NAME: VALUE}, "verdict_after", "holds", "gap_time", "solver"}`` of one
    intervention run ``o`` (None: not run; then ``verdict_after`` None and ``holds`` False)."""
    after = None if o is None else _verdict(o.values)
    return {"intervention": iv.shown(), "verdict_after": after, "holds": after == thesis_verdict,
            "gap_time": round(o.values["t_final"], 6) if o is not None and o.stopped else None,
            "solver": None if o is None else o.solver}


def _cause_dict(s, preset, loop, o: _Outcome, results: dict) -> dict | None:
    """The row's ``cause_check`` (see :class:`rotorjax.reproduce.Row`): the intervention's rerun
    decides ``holds``; the disagreement's check gives the supporting numbers."""
    d = s.disagreements.get(preset)
    if d is None:
        return None
    support = d.as_dict(d.evaluate(loop, o))
    runs = [_intervention_result(iv, results.get(key), s.thesis_verdict) for key, iv in intervention_keys(s, preset)]
    main = runs[0] if runs else {"intervention": None, "verdict_after": None, "holds": False, "gap_time": None,
                                 "solver": None}
    return {"name": support["name"], **main, "alone": runs[1:], "measured": support["measured"],
            "reference": support["reference"], "unit": support["unit"], "relation": support["relation"],
            "relation_holds": support["holds"], "values": support["values"], "stated": support["stated"]}


def _scenario_row(s, preset, loop, o: _Outcome, results: dict, params: dict, figure: str | None) -> Row:
    """The :class:`Row` of scenario ``s`` under ``preset`` from its run ``o`` (metrics in m, s, 1/s;
    the row in mm, s, 1/s); ``params``: :func:`_plant_parameters`; ``figure``: its path in the report
    folder or None."""
    m = o.values
    verdict = _verdict(m)
    sync_ok = m["t_final"] >= 1.0  # the synchronous fit needs a second of run
    claim_holds, claim_ratio, ref_mm, ref_what = _judge_claim(s, preset, loop, o, results)
    d = s.disagreements.get(preset)
    cause = _cause_dict(s, preset, loop, o, results)
    return Row(
        scenario=s.name, model=s.model, preset=preset, statement=s.statement, thesis_verdict=s.thesis_verdict,
        verdict=verdict, agree=verdict == s.thesis_verdict,
        matches_documented=verdict == s.expected_verdict(preset) and (cause is None or cause["holds"]),
        gap_time=round(m["t_final"], 6) if o.stopped else None, max_displacement_mm=_mm(m["max_displacement"]),
        final_amplitude_mm=_mm(m["final_amplitude"]),
        sync_amplitude_mm=_mm(m["sync_amplitude"]) if sync_ok else None, growth_rate=_num(m["growth_rate"]),
        settling_time=m["settling_time"] if (m["settled"] and verdict == "stable") else None,
        t_final=m["t_final"], parameters=params,
        controller={"kind": s.controller, "dG": s.dG, "dH": s.dH, "t_on_G": s.t_on_G, "t_on_H": s.t_on_H},
        claim=s.claim, claim_holds=claim_holds, claim_ratio=claim_ratio, claim_reference_mm=ref_mm,
        claim_reference=ref_what, disagreement=d.cause if d is not None else None, notes=s.notes, figure=figure,
        cause_check=cause, status=m["status"], solver=o.solver,
    )


def _onset_row(onset, preset, fig_dir) -> OnsetRow:
    """The row of onset scenario ``onset`` (:class:`rotorjax.models.OnsetScenario`) under ``preset``:
    onset speeds (rad/s) of the model's loop without added control on the scenario's speed grid,
    against its bracket; the plot goes into ``fig_dir`` (None: no figure)."""
    from ..analysis import max_real_part, onset_speeds

    loop = onset.loop(preset)
    start, stop, n = onset.speeds
    ws = np.linspace(start, stop, int(n))
    mr = np.asarray(max_real_part(loop, ws))
    on = tuple(float(v) for v in onset_speeds(loop, ws).speeds)
    lo, hi = onset.bracket
    agree = bool(on) and lo <= on[0] <= hi
    verdict = ("onset " + ", ".join(f"{v:.3f}" for v in on) + " rad/s") if on else (
        f"no onset in {start:g}-{stop:g} rad/s")
    at = {f"{w:g}": float(np.asarray(max_real_part(loop, [w]))[0]) for w in onset.report_speeds}
    figure = None
    if fig_dir is not None:
        from ..plotting import plot_stability

        figure = f"figures/{onset.name}_{preset}.png"
        plot_stability(ws, mr, on, onset.title.format(preset=preset),
                       os.path.join(fig_dir, os.path.basename(figure)))
    d = onset.disagreements.get(preset)
    cause = None
    if d is not None:
        support = d.as_dict(d.evaluate(loop, on))

        def rerun(iv):
            moved = tuple(float(v) for v in onset_speeds(onset.loop(preset, iv.params), ws).speeds)
            after = ("onset " + ", ".join(f"{v:.3f}" for v in moved) + " rad/s") if moved else (
                f"no onset in {start:g}-{stop:g} rad/s")
            return {"intervention": iv.shown(), "verdict_after": after,
                    "holds": bool(moved) and lo <= moved[0] <= hi, "gap_time": None, "solver": None}

        runs = [rerun(iv) for iv in ((d.intervention,) if d.intervention is not None else ()) + tuple(d.alone)]
        main = runs[0] if d.intervention is not None else {"intervention": None, "verdict_after": None,
                                                            "holds": False, "gap_time": None, "solver": None}
        cause = {"name": support["name"], **main, "alone": runs[1:] if d.intervention is not None else runs,
                 "measured": support["measured"], "reference": support["reference"], "unit": support["unit"],
                 "relation": support["relation"], "relation_holds": support["holds"], "values": support["values"],
                 "stated": support["stated"]}
    return OnsetRow(onset.name, onset.model, preset, onset.statement, onset.thesis_verdict, verdict, agree, on, at,
                    figure, d.cause if d is not None else None, cause)
