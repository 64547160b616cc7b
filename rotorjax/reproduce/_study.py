"""The study itself: select, build and run the jobs, judge each row, draw figures, assemble the report."""

from __future__ import annotations

import dataclasses
import datetime
import os
import time
from typing import Callable

import numpy as np

from .. import etd, scenarios
from ..models import get_model
from ..params import parameter_names, set_params
from ..simulate import SolverSettings
from ._claims import _onset_row, _plant_parameters, _scenario_row, intervention_keys
from ._render import _plot_run, write_report
from ._report import Report, versions
from ._readings import run_readings
from ._run import _Job, _run_jobs, _solver_text
from ._select import _split, onset_scenarios, select


def _prepare_out_dir(out_dir: str) -> str:
    """Create ``out_dir/figures`` and return it; ``OSError`` (one line) if it cannot be created or written."""
    fig_dir = os.path.join(out_dir, "figures")
    try:
        os.makedirs(fig_dir, exist_ok=True)
    except OSError as exc:
        raise OSError(f"cannot create output folder {out_dir!r}: {exc.strerror or exc}") from None
    if not os.access(fig_dir, os.W_OK):
        raise OSError(f"output folder {out_dir!r} is not writable")
    return fig_dir


def reproduce(
    out_dir: str | None = None,
    presets=None,
    only=None,
    settings: etd.ETDRK4 | SolverSettings = etd.ETDRK4(),
    progress: Callable[[int, int, str], None] | None = None,
    readings: bool = False,
) -> Report:
    """Run the onset scenarios (Figure 5.5) and the scenarios (Chapter 6) of every registered
    model; write figures and reports into ``out_dir``.

    Parameters
    ----------
    out_dir : folder for ``figures/``, ``verdicts.json``, ``index.md``, ``index.html``
        (created; None: run only, write nothing).
    presets, only : see :func:`rotorjax.reproduce.select`.
    settings : :class:`rotorjax.ETDRK4` (batched, default) or :class:`rotorjax.SolverSettings`
        (adaptive diffrax, one run at a time).
    progress : ``progress(done, total, message)`` called as runs finish (done, total: runs).
    readings : also run, for every scenario row whose verdict differs from the thesis', the
        scenario under the other readings of the source its model declares
        (:attr:`rotorjax.ModelSpec.readings`; :func:`rotorjax.reproduce.run_readings`); the
        report's ``readings`` and ``readings_note`` (None without). The rows' own runs and
        verdicts are the same either way.

    Returns
    -------
    :class:`rotorjax.reproduce.Report` (also written by :func:`rotorjax.reproduce.write_report`
    when ``out_dir`` is given); lengths in mm, times in s, rates in 1/s.

    Raises ``ValueError`` for an empty or unknown selection, ``OSError`` for an output folder
    that cannot be written, ``RuntimeError`` for a run that produced NaN or inf.
    """
    t0 = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    chosen = select(presets, only)
    fig_dir = _prepare_out_dir(out_dir) if out_dir is not None else None

    jobs, rows_in = [], []
    onsets = []
    onset_table = onset_scenarios()
    for name, model, preset in chosen:
        if name in onset_table:
            continue
        s = scenarios.get(name)
        spec = get_model(model)
        loop = s.build(preset)
        x0 = np.asarray(spec.default_x0(loop.plant), dtype=float)
        jobs.append(_Job((name, model, preset, "run"), loop, x0, s.t_end))
        if s.claim == "sync_reduced" and "dH" in parameter_names(loop):
            jobs.append(_Job((name, model, preset, "no_hp"), set_params(loop, {"dH": 0.0}), x0, s.t_end))
        for key, iv in intervention_keys(s, preset):  # batched with the rows of the same loop structure
            changed, x0_changed = s.intervened(preset, iv)
            jobs.append(_Job(key, changed, x0_changed, s.t_end))
        rows_in.append((s, preset, loop))
    total = len(jobs) + sum(1 for n, *_ in chosen if n in onset_table)
    if progress is not None:
        progress(0, total, f"built {len(jobs)} runs in {time.perf_counter() - t0:.0f} s")
    done = 0
    for name, model, preset in chosen:
        if name in onset_table:
            if progress is not None:
                progress(done, total, f"{name}: onset speeds of the {model} loop without added control ({preset})")
            onsets.append(_onset_row(onset_table[name], preset, fig_dir))
            done += 1
    results = _run_jobs(jobs, settings, progress, done, total, t0)

    rows = []
    if progress is not None and fig_dir is not None:
        progress(total, total, f"writing {len(rows_in)} figures and the report")
    for s, preset, loop in rows_in:
        o = results[(s.name, s.model, preset, "run")]
        params = _plant_parameters(s.model, loop.plant)
        figure = _plot_run(o, s, preset, loop, params, fig_dir) if fig_dir is not None else None
        rows.append(_scenario_row(s, preset, loop, o, results, params, figure))
    found, note = (None, None)
    if readings:
        found, note = run_readings(rows, settings, progress, t0)
    used = dict.fromkeys((m, p) for _, m, p in chosen)  # thesis order
    report = Report(
        rows=tuple(rows), onsets=tuple(onsets),
        presets={f"{m}/{p}": get_model(m).presets[p].description for m, p in used},
        versions=versions(), solver=_solver_text(settings), run_time_s=0.0, started_utc=started,
        selection={"presets": _split(presets) or "all", "only": _split(only) or "all"},
        readings=found, readings_note=note,
    )
    report = dataclasses.replace(report, run_time_s=round(time.perf_counter() - t0, 1))  # all but the write
    if out_dir is not None:
        write_report(report, out_dir)
    if progress is not None:
        progress(total, total, f"finished in {report.run_time_s:.0f} s")
    return report
