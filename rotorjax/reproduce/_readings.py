"""The alternative readings of the source: for every scenario row whose verdict differs from the
thesis', the same scenario and preset under the other values of its model's reading axes
(:attr:`rotorjax.ModelSpec.readings`, :mod:`rotorjax.models._readings`), run as one batched sweep.

Readings whose change is a parameter value (an imbalance, a forcing frequency, a clearance, an
array field such as the imbalance's mode shapes) keep the loop's pytree structure: they are stacked
with the other runs of that structure and run as one vmapped program (:func:`_run._run_jobs`);
a structural reading (a retainer bearing, a changed observer) makes a structure of its own and so
a batch of its own. A row runs the full product of its applicable axes where that product has at
most the model's ``max_product`` readings, else each axis' other values alone (the other axes at
the preset's reading); ``readings_note`` says which, per model. The verdict rule is the study's
(:func:`_claims._verdict`), the solver the study's (ETDRK4, diffrax where the step guard refuses);
a run that touched a retainer bearing reads ``touchdown`` (:attr:`rotorjax.Metrics.verdict`), which
agrees with neither of the thesis' verdicts.
"""

from __future__ import annotations

import time

import numpy as np

from .. import scenarios
from ..models import get_model
from ..models._readings import is_structural, reading_loop
from ._claims import _verdict
from ._run import _Job, _run_jobs

READING = "reading"
"""Job tag of a reading run: ``(scenario, model, preset, READING, k)``."""


def reading_jobs(rows) -> tuple[list, list, dict]:
    """``(jobs, entries, note)`` for the rows (:class:`rotorjax.reproduce.Row`) that disagree with
    the thesis: one :class:`_run._Job` per alternative reading, the entries' fixed fields in the
    same order, and per model the axes and how they were combined (``readings_note``)."""
    jobs, entries, note = [], [], {}
    for r in rows:
        if r.agree:
            continue
        s = scenarios.get(r.scenario)
        rs = get_model(s.model).readings
        if rs is None:
            continue
        alts, combined = rs.alternatives(s, r.preset)
        m = note.setdefault(s.model, {"axes": {a.name: list(a.values) for a in rs.axes}, "note": rs.note,
                                      "max_product": rs.max_product, "combined": [], "each_axis_alone": []})
        (m["combined"] if combined else m["each_axis_alone"]).append(f"{r.scenario} ({r.preset})")
        current = rs.current(s, r.preset)
        for k, reading in enumerate(alts):
            loop, x0 = reading_loop(s, r.preset, reading)
            jobs.append(_Job((s.name, s.model, r.preset, READING, k), loop, x0, s.t_end))
            entries.append({"scenario": s.name, "model": s.model, "preset": r.preset, "reading": reading,
                            "changed": [n for n, v in reading.items() if v != current[n]],
                            "structural": is_structural(s, r.preset, reading),
                            "thesis_verdict": s.thesis_verdict})
    return jobs, entries, note


def run_readings(rows, settings, progress=None, t0=None) -> tuple[tuple, dict]:
    """Run the alternative readings of the disagreeing ``rows``; ``(readings, note)``.

    ``readings``: per run ``{scenario, model, preset, reading: {axis: value}, changed: [axis],
    structural, thesis_verdict, verdict (``stable``, ``unstable``, ``touchdown`` or ``undetermined``),
    agree, touched (the rotor touched a retainer bearing), gap_time (s or None), max_displacement_mm,
    status, solver}``; ``note``: ``{model: {axes: {axis: [values]}, note, max_product, combined: [rows],
    each_axis_alone: [rows]}}``.
    """
    t0 = time.perf_counter() if t0 is None else t0
    jobs, entries, note = reading_jobs(rows)
    if progress is not None:
        progress(0, len(jobs), f"readings: {len(jobs)} runs for {sum(not r.agree for r in rows)} disagreeing rows")
    results = _run_jobs(jobs, settings, progress, 0, len(jobs), t0) if jobs else {}
    out = []
    for j, e in zip(jobs, entries):
        o = results[j.key]
        v = _verdict(o.values)
        touched = bool(np.asarray(getattr(o.metrics, "touched", False)))
        if touched and v != "undetermined":
            v = "touchdown"  # the rotor touched the retainer: neither the thesis' stable nor unstable
        md = o.values["max_displacement"]
        out.append({**e, "verdict": v, "agree": v == e["thesis_verdict"], "touched": touched,
                    "gap_time": round(o.values["t_final"], 6) if o.stopped else None,
                    "max_displacement_mm": md * 1e3 if md == md and abs(md) != float("inf") else None,
                    "status": o.values["status"], "solver": o.solver})
    return tuple(out), note
