"""Rerun the thesis' simulation study and report, scenario by scenario, what it claims and what we find.

What runs
---------
Every registered model's onset scenarios (``ModelSpec.onset_scenarios``; for the thesis
models Figure 5.5, the onset of instability of the hub's PD loop over speed) and every
scenario (:mod:`rotorjax.scenarios`, Figures 6.1-6.33) under the selected presets of its
model (default: all of them). Scenarios with a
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
(one jitted run at a time, compiled once per structure). A run stopped at the air gap
is dated to the first 0.5 ms sample at or after the crossing with ETDRK4, and to the
root-found crossing with diffrax.

The long test tier compares the two solvers on these rows, not on all of them
(``CROSS_CHECKED`` in tests/test_row_references.py; tests/test_reproduce.py adds
Figures 5.5, 6.1 and 6.4): every Jeffcott row (6.1-6.7) under both presets; every
hub and shaft row without adaptation (no added control or the fixed gain: 6.8, 6.9,
6.12, 6.13, 6.18-6.23, 6.26, 6.27, 6.29, 6.31-6.33) under every preset; the hub's
adaptive rows 6.10, 6.11, 6.14, 6.15 under the conditioned presets; the shaft's
adaptive rows 6.24 and 6.28 under every preset; with the interventions of those
rows. Compared: the verdict, the status, the claim and the verdict after each
intervention (identical); for a run to t_end the growth rate (within 0.01 1/s +
2 %), the max displacement (0.1 %), the final amplitude and, for a row with
imbalance, the synchronous amplitude (2 % + 1e-6 mm); for a run stopped at the gap
only the stop time (within 0.5 ms + 1 %: its other metrics read windows that end at
the stop). Not compared: the hub's
adaptive rows under the printed observer (``thesis``, ``thesis_code``: the step guard
refuses ETDRK4 there and the study reruns them with diffrax), the hub's 6.16 and 6.17
under the conditioned presets, and the shaft's 6.25 and 6.30.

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

Documented disagreements (``Scenario.disagreements``)
-----------------------------------------------------
Where a scenario records a :class:`rotorjax.models.Disagreement` for the preset, the row
carries its cause (``disagreement``) and ``cause_check``. The disagreement names the change its
cause predicts will bring the thesis' verdict back (:class:`rotorjax.models.Intervention`: plant
parameters, controller settings, an observer variant, the initial state); the study runs the
same scenario and preset with that change, batched with the runs of the same loop structure and
with the same solver rule (ETDRK4, diffrax where the step guard refuses), and ``holds`` is true
only when that run's verdict (``verdict_after``) is the thesis'. Each entry of
``Disagreement.alone`` (the parts of a several-change intervention, or a tried alternative) is
run and reported the same way. The disagreement's numpy/scipy check (:mod:`rotorjax.models._causes`)
gives the supporting ``measured`` and ``reference`` numbers; it does not decide. A row whose
intervention does not bring the thesis' verdict back, or that names none, is marked
:data:`CAUSE_FAILS` and counted as not explained. Onset rows rerun the onset analysis with the
intervention's plant parameters (``holds``: the first onset lies in the bracket).

Onset scenarios (Figure 5.5)
----------------------------
An :class:`rotorjax.models.OnsetScenario` gives a speed grid and a bracket: a preset agrees
when the first onset of instability of the model's loop without added control lies in it.
The thesis puts the hub's onset "near 70 rad/s" and uses it: 70 rad/s is subcritical
(Fig. 6.12, 6.14), 80 rad/s supercritical (Fig. 6.9, 6.13), so Figure 5.5's bracket is
[70, 80] rad/s (from the thesis' own scenarios, not from our numbers).

Outputs (:func:`write_report`)
------------------------------
``DIR/figures/<scenario>_<preset>.png`` (thesis style: mm over time, the
thesis' legend signals, +- air gap as the axis limits), ``DIR/verdicts.json``,
``DIR/index.md`` and ``DIR/index.html`` (the figures linked, not embedded). Figures of an
earlier run into the same ``DIR`` that this run did not
produce are removed (only files named ``<scenario>_<preset>.png``), so the folder
always shows one run.

Readings (``readings=True``, ``rotorjax reproduce --readings``)
--------------------------------------------------------------
Where the thesis' text and listings support more than one value of a quantity (the imbalance as
kg m or an eccentricity, the forcing and phi_d at Omega or 2 pi Omega, a stop at the air gap or
none or a retainer bearing, the hub's bearing constants and observer start and feed, the shaft's
imbalance node, ...), each model declares that quantity as a reading axis
(:attr:`rotorjax.ModelSpec.readings`). For every scenario row that disagrees with the thesis the
study reruns the scenario under the axes' other values (the full product of the row's axes where
it is small, else each axis alone: ``readings_note``), batched as the rows are (parameter values
stacked and vmapped; structural readings in batches of their own). ``verdicts.json["readings"]``
lists ``{scenario, preset, reading: {axis: value}, verdict, agree, ...}``;
``summary.figures_reproduced`` the figures whose thesis verdict comes out under at least one
reading (a preset's or an alternative); ``index.html`` a table of the readings that reproduce
each figure. The rows' own verdicts do not change.

Layout
------
``_select`` (which rows run), ``_run`` (jobs, batching by loop structure, ETDRK4 or
diffrax), ``_claims`` (verdicts, claims, cause checks, the onset rows), ``_report`` (the row and
report types, ``verdicts.json`` read back), ``_render`` (Markdown, HTML, figures, files),
``_readings`` (the alternative readings' runs), ``_study`` (:func:`reproduce`, which ties them together).
"""

from __future__ import annotations

from ._claims import PERSISTENT_FRACTION
from ._render import (CAUSE_FAILS, TABLE_COLUMNS, VERDICT_NOTE, headline_md, readings_note_md, readings_table_md,
                      render_html, render_markdown, verdict_table_md, write_report)
from ._report import OnsetRow, Report, Row, load_report, seed_discrepancies, versions
from ._select import onset_scenarios, select
from ._modes import compare_modes, render_modes_markdown, write_modes
from ._readings import run_readings
from ._study import reproduce

__all__ = ["CAUSE_FAILS", "OnsetRow", "Report", "Row", "load_report", "onset_scenarios", "reproduce", "select",
           "verdict_table_md", "render_markdown", "render_html", "write_report", "versions", "PERSISTENT_FRACTION",
           "seed_discrepancies", "TABLE_COLUMNS", "VERDICT_NOTE", "compare_modes", "render_modes_markdown", "write_modes",
           "run_readings", "headline_md", "readings_table_md", "readings_note_md"]
