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

Layout
------
``_select`` (which rows run), ``_run`` (jobs, batching by loop structure, ETDRK4 or
diffrax), ``_claims`` (verdicts, claims, the Figure 5.5 row), ``_report`` (the row and
report types, ``verdicts.json`` read back), ``_render`` (Markdown, HTML, figures, files),
``_study`` (:func:`reproduce`, which ties them together).
"""

from __future__ import annotations

from ._claims import FIG55_BRACKET, FIG55_SPEEDS, FIG55_STATEMENT, PERSISTENT_FRACTION
from ._render import TABLE_COLUMNS, VERDICT_NOTE, render_html, render_markdown, verdict_table_md, write_report
from ._report import SEED_DISCREPANCIES, OnsetRow, Report, Row, load_report, versions
from ._select import FIG55, select
from ._study import reproduce

__all__ = ["FIG55", "OnsetRow", "Report", "Row", "load_report", "reproduce", "select", "verdict_table_md",
           "render_markdown", "render_html", "write_report", "versions", "FIG55_BRACKET", "FIG55_SPEEDS",
           "FIG55_STATEMENT", "PERSISTENT_FRACTION", "SEED_DISCREPANCIES", "TABLE_COLUMNS", "VERDICT_NOTE"]
