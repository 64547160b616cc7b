"""The report's text and files: table cells, ``index.md``, ``index.html`` (figures linked),
``verdicts.json``, the figure of each run, and removal of figures an earlier run left behind."""

from __future__ import annotations

import html
import json
import os
import re

import numpy as np

from .. import scenarios
from .._io import atomic_write
from ..models import MODELS, get_model
from ._report import OnsetRow, Report, seed_discrepancies
from ._run import _Outcome
from ._select import onset_scenarios


def _title(name, preset, params, s) -> str:
    """A run figure's title: scenario, preset, plant parameters (``omega`` rad/s first) and the controller."""
    bits = [f"Omega={params['omega']:g} rad/s", f"u={params['u']:g}"]
    bits += [f"{k}={v:g}" for k, v in params.items() if k not in ("omega", "u")]
    bits += [f"dG={s.dG:g}", f"dH={s.dH:g}"]
    ctrl = {"none": "no ADR", "adr": "ADR", "fixed": "fixed gain"}[s.controller]
    return f"{name} ({preset}): " + ", ".join(bits) + f", {ctrl}"


def _plot_run(o: _Outcome, s, preset, loop, params: dict, fig_dir: str) -> str:
    """Draw run ``o`` of scenario ``s`` under ``preset`` (mm over time, +- air gap, the thesis'
    legend signals) into ``fig_dir``; returns its path relative to the report folder."""
    from ..plotting import plot_time_series

    figure = f"figures/{s.name}_{preset}.png"
    plot_time_series(o, _title(s.name, preset, params, s), os.path.join(fig_dir, os.path.basename(figure)),
                     float(loop.plant.clearance), loop.plant.plot_labels)
    return figure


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
    text = r.verdict + (f" (gap at {r.gap_time:.4g} s)" if r.gap_time is not None else "")
    if r.verdict == "undetermined":
        text += f" ({r.status})"
    if getattr(r, "solver", None):
        text += " [diffrax rerun: ETDRK4 step refused]"
    return text


def _claim_text(r) -> str:
    if r.claim is None:
        return ""
    held = {True: "holds", False: "does not hold", None: "not judged"}[r.claim_holds]
    ratio = f", ratio {r.claim_ratio:.3f}" if r.claim_ratio is not None else ""
    ref = f" vs {r.claim_reference_mm:.4g} mm ({r.claim_reference})" if r.claim_reference_mm is not None else (
        f" vs {r.claim_reference}" if r.claim_reference else "")
    return f"{r.claim}: {held}{ratio}{ref}"


CAUSE_FAILS = "NOT EXPLAINED"
"""Marks a documented disagreement whose intervention does not bring the thesis' verdict back,
or that records no intervention (table, list, HTML)."""
VERDICT_NOTE = ("Verdict: unstable when a displacement reaches the air gap ('gap at': when, dated as the solver "
                "line says) or the envelope grows faster than 0.1 1/s over the last second "
                "(docs/reproduce.md, 'What the verdicts mean'). "
                "Sync. amplitude and growth: over the last second ('-' for runs shorter than 1 s). Settling: 5 % band "
                "of the initial displacement ('-' if not settled). Claims: sync_reduced against the same loop with "
                "dH = 0, sync_persistent against the closed-form forced response (ratio >= 0.5). A documented "
                "disagreement names the change its cause predicts will bring the thesis' verdict back; the study "
                "runs the scenario with that change ('intervention ... -> verdict'; 'alone': parts of it, or "
                "alternatives, run on their own) with the row's solver: 'explained' when the thesis' verdict "
                "comes back, '" + CAUSE_FAILS + "' when not. 'supporting': the cause's numbers from numpy/scipy "
                "closed forms (measured vs reference).")
TABLE_COLUMNS = ("scenario", "model", "preset", "thesis says", "our verdict", "agrees", "max disp. [mm]",
                 "sync amp. [mm]", "growth [1/s]", "settling [s]", "claim", "why it differs")


def _onset_why(r) -> str:
    """Why an onset row disagrees: its first onset outside the scenario's bracket, with the
    largest real part at the bracket's upper speed (rad/s, 1/s)."""
    onset = onset_scenarios().get(r.scenario)
    if onset is None:
        return "onset outside the thesis' bracket"
    lo, hi = onset.bracket
    at = r.max_real_at.get(f"{hi:g}")
    tail = f" (max Re at {hi:g} rad/s: {at:.3f} 1/s)" if at is not None else ""
    text = f"onset outside the thesis' {lo:g}-{hi:g} rad/s bracket" + tail
    if r.disagreement:
        text += ": " + r.disagreement
    if r.cause_check is not None:
        text += f" [{_cause_label(r)}: {_cause_text(r)}]"
    return text


def _after_text(run: dict) -> str:
    """``name = value, ... -> VERDICT (gap at T s)`` of one intervention run."""
    from ..models._scenario import _fmt_value

    changes = ", ".join(f"{k} = {_fmt_value(v)}" for k, v in (run["intervention"] or {}).items())
    gap = f" (gap at {run['gap_time']:.4g} s)" if run.get("gap_time") is not None else ""
    return f"{changes} -> {run['verdict_after']}{gap}"


def _cause_text(r) -> str:
    """The intervention of a row's documented disagreement and what its rerun gave, in one line
    ('' without a documented disagreement), then the changes tried alone and the supporting
    numbers of the cause's check (measured vs reference), naming any number of the cause that
    the check does not reproduce."""
    c = r.cause_check
    if c is None:
        return ""

    def num(v):
        return "none" if v is None else f"{v:.4g}"

    if c.get("intervention") is None:
        text = "no intervention recorded that brings the thesis' verdict back"
    else:
        text = (f"intervention {_after_text(c)}: "
                + ("the thesis' verdict" if c["holds"] else "NOT the thesis' verdict"))
    alone = c.get("alone") or []
    if alone:
        text += "; alone: " + "; ".join(_after_text(a) for a in alone)
    unit = f" {c['unit']}" if c["unit"] else ""
    text += (f"; supporting {c['name']}: {num(c['measured'])}{unit} vs {num(c['reference'])}{unit} "
             f"({c['relation']})")
    off = [f"{k} stated {v['stated']}, computed {num(v['computed'])}"
           for k, v in c.get("stated", {}).items() if not v["agrees"]]
    if off:
        text += "; numbers of the cause not reproduced: " + ", ".join(off)
    return text


def _cause_label(r) -> str:
    """``"explained"``, or :data:`CAUSE_FAILS` for a row whose intervention does not bring the
    thesis' verdict back (or that records none)."""
    return CAUSE_FAILS if r.cause_fails else "explained"


def _why(r) -> str:
    """The 'why it differs' text of a scenario row: the documented cause with its check, an
    undocumented disagreement, or a documented one that the run did not show."""
    check = f" [{_cause_label(r)}: {_cause_text(r)}]" if r.cause_check is not None else ""
    if not r.agree:
        return r.disagreement + check if r.disagreement else _undocumented(r)
    if r.disagreement:
        return "(documented disagreement not seen: " + r.disagreement + check + ")"
    return ""


def _why_short(r) -> str:
    """The 'why it differs' cell of the HTML table in a few words (the full text goes into a
    ``<details>`` element): whether a recorded change brings the thesis' verdict back, and which."""
    c = r.cause_check
    if r.agree:
        return "documented disagreement not seen" if r.disagreement else ""
    if not r.disagreement:
        return "cause not documented for this preset"
    if c is None or c.get("intervention") is None:
        return "cause recorded; no change that brings the thesis' verdict back"
    changes = ", ".join(f"{k} = {v}" for k, v in _short_changes(c["intervention"]).items())
    return (f"{'explained' if c['holds'] else CAUSE_FAILS}: with {changes}, {c['verdict_after']}")


def _short_changes(iv: dict) -> dict:
    from ..models._scenario import _fmt_value

    return {k: _fmt_value(v) for k, v in iv.items()}


def _table_cells(r) -> list[str]:
    if isinstance(r, OnsetRow):
        why = "" if r.agree else _onset_why(r)
        return [r.scenario, r.model, r.preset, r.thesis_verdict, r.verdict, "yes" if r.agree else "**no**",
                "", "", "", "", "", why]
    why = _why(r)
    return [r.scenario, r.model, r.preset, r.thesis_verdict, _verdict_text(r), "yes" if r.agree else "**no**",
            _f(r.max_displacement_mm), _f(r.sync_amplitude_mm, "{:.4f}"), _f(_growth(r)),
            _f(r.settling_time, "{:.2f}"), _claim_text(r), why]


def _undocumented(r) -> str:
    """The text for a disagreement the scenario does not record for this preset (with what it
    records for the scenario's other presets, which may share the cause)."""
    other = scenarios.get(r.scenario).disagreements
    text = "NOT DOCUMENTED for this preset in Scenario.disagreements (" + CAUSE_FAILS + ")"
    if other:
        text += "; recorded for " + "; ".join(f"{p}: {d.cause}" for p, d in other.items())
    return text


def _ordered(report):
    """Rows in thesis order: the onset rows (Figure 5.5) first, then each scenario with its presets."""
    return list(report.onsets) + list(report.rows)


def verdict_table_md(report: Report) -> str:
    """The verdict table as Markdown (one row per scenario and preset, columns :data:`TABLE_COLUMNS`;
    lengths in mm, growth in 1/s, settling in s)."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for r in _ordered(report):
        lines.append("| " + " | ".join(_md_escape(c) for c in _table_cells(r)) + " |")
    return "\n".join(lines)


def _summary_lines(report: Report) -> list[str]:
    """The report's headline, in words: how many of the thesis' figures come out as the thesis
    reports them, what was tried for the runs that differ and what that gave, and (with
    ``--readings``) what the source's other readings add."""
    bad = [r for r in _ordered(report) if not r.agree]
    explained = [r for r in bad if r.cause_check is not None and not r.cause_fails]
    unexplained = [r for r in bad if r not in explained]
    not_seen = [r for r in _ordered(report) if r.agree and r.cause_check is not None]
    figs = report.figures()
    by_rows = [f for f in figs if any(r.agree for r in _ordered(report) if r.scenario == f)]

    def names(rows):
        return ", ".join(f"{r.scenario} ({r.preset})" for r in rows)

    lines = [
        f"{len(by_rows)} of the {len(figs)} figures rerun here come out as the thesis reports them under at least "
        f"one of the presets (each preset one reading of the thesis' text or listings); counted per figure and "
        f"preset, {report.n_agree} of {report.n_total} runs agree with the thesis' verdict and {len(bad)} do not.",
    ]
    if bad:
        lines.append(
            f"For each of the {len(bad)} runs that differ, the cause written down for it was tested by changing "
            f"that one thing (a parameter, the observer, the initial state, the adaptation rate) and rerunning: "
            f"the thesis' verdict came back in {len(explained)} of them"
            + (f"; it did not in {len(unexplained)}: {names(unexplained)}." if unexplained else "."))
    if report.readings is not None:
        agreeing = {(e["scenario"], e["preset"]) for e in report.readings if e["agree"]}
        rows_back = [r for r in bad if (r.scenario, r.preset) in agreeing]
        added = report.figures_by_readings_only()
        missing = [f for f in figs if f not in report.figures_reproduced()]
        lines.append(
            f"Rerun under the source's other readings ({len(report.readings)} runs: imbalance unit, forcing "
            f"frequency, stop at the air gap and the others of the table 'Readings'), {len(rows_back)} of the "
            f"{len(bad)} differing runs give the thesis' verdict under at least one reading"
            + (f"; that adds {'the figure' if len(added) == 1 else 'the figures'} {', '.join(added)}" if added
               else "; that adds no figure")
            + f". {len(report.figures_reproduced())} of {len(figs)} figures are reproduced under some reading"
            + (f"; not under any: {', '.join(missing)}." if missing else "."))
    if not_seen:
        lines.append(f"A disagreement is recorded but the run agrees with the thesis for: {names(not_seen)}.")
    return lines


def headline_md(report: Report) -> str:
    """The report's headline (Markdown paragraphs): what the study found, in words
    (figures reproduced, the interventions' outcome and, with readings, what they add)."""
    return "\n\n".join(_summary_lines(report))


def readings_note_md(report: Report) -> str:
    """Per model, the reading axes run and how they were combined (Markdown list; '' without
    readings)."""
    return "\n".join(f"- {line}" for line in _readings_note_lines(report))


def _reading_text(e: dict) -> str:
    """``preset: axis = value, ...`` of one reading entry (only the axes it changes)."""
    changed = ", ".join(f"{k} = {e['reading'][k]}" for k in e["changed"])
    return f"{e['preset']}: {changed}"


def readings_table_md(report: Report) -> str:
    """The readings table (Markdown): per figure, the presets that give the thesis' verdict, those
    that do not, and the other readings run for them that do ('' without readings)."""
    if report.readings is None:
        return ""
    lines = ["| figure | thesis says | presets that give it | presets that differ | other readings run | "
             "other readings that give it |", "|---|---|---|---|---|---|"]
    for f, thesis, agree, differ, runs, good in _readings_by_figure(report):
        lines.append(f"| {f} | {thesis} | {', '.join(agree) or 'none'} | {', '.join(differ) or 'none'} | {runs} | "
                     + (_md_escape(_good_text(good, "; ")) if differ else "-") + " |")
    return "\n".join(lines)


def _minimal(good: list) -> tuple[list, int]:
    """``(minimal, more)``: the agreeing readings whose changes contain no other agreeing reading's
    changes of the same preset (the smallest changes that give the thesis' verdict), and how many
    others there are (combinations that add changes to one of those)."""
    def pairs(x):
        return {(k, x["reading"][k]) for k in x["changed"]}

    minimal = [x for x in good if not any(y is not x and y["preset"] == x["preset"] and pairs(y) < pairs(x)
                                          for y in good)]
    return minimal, len(good) - len(minimal)


def _good_text(good: list, sep: str) -> str:
    minimal, more = _minimal(good)
    text = sep.join(_reading_text(x) for x in minimal) or "none"
    return text + (f"{sep}(and {more} combinations that add changes to these)" if more else "")


def _readings_by_figure(report: Report) -> list:
    """Per scenario figure, in report order: ``(figure, thesis verdict, presets that agree, presets
    that differ, alternative readings run, agreeing reading entries)``."""
    out = []
    for f in report.figures():
        rows = [r for r in report.rows if r.scenario == f]
        if not rows:
            continue
        entries = [e for e in report.readings if e["scenario"] == f]
        good = [e for e in entries if e["agree"]]
        out.append((f, rows[0].thesis_verdict, [r.preset for r in rows if r.agree],
                    [r.preset for r in rows if not r.agree], len(entries), good))
    return out


def _readings_note_lines(report: Report) -> list[str]:
    """Per model: its reading axes with their values and how they were combined."""
    out = []
    for model, n in (report.readings_note or {}).items():
        axes = "; ".join(f"{a}: {' / '.join(v)}" for a, v in n["axes"].items())
        note = n["note"][len(model) + 2:] if n["note"].startswith(f"{model}: ") else n["note"]
        out.append(f"{model}: axes {axes}. {note[:1].upper() + note[1:]}. Full product: {len(n['combined'])} rows; each axis alone: "
                   f"{len(n['each_axis_alone'])} rows.")
    return out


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
                       + ", ".join(f"{v:.3f} 1/s at {w} rad/s" for w, v in r.max_real_at.items()) + "."
                       + (f" Why: {r.disagreement}." if r.disagreement else "")
                       + (f" {'Explained' if not r.cause_fails else CAUSE_FAILS}: {_cause_text(r)}."
                          if r.cause_check is not None else ""))
        else:
            out.append(f"- **{r.scenario} ({r.preset})**: thesis: {r.thesis_verdict}; ours: {_verdict_text(r)}, "
                       f"max displacement {_f(r.max_displacement_mm)} mm, growth {_f(_growth(r))} 1/s. "
                       f"Why: {r.disagreement or _undocumented(r)}."
                       + (f" {'Explained' if not r.cause_fails else CAUSE_FAILS}: {_cause_text(r)}."
                          if r.cause_check is not None else ""))
    if report.readings is not None:
        out += ["", "## Readings", "", "Per figure: the presets that give the thesis' verdict, and, for the presets "
                "that do not, the same scenario under the source's other readings (the model's reading axes); the "
                "last column lists the smallest changes of reading that give the thesis' verdict.", "",
                readings_table_md(report), ""]
        out += [f"- {line}" for line in _readings_note_lines(report)]
    out += ["", "## Presets used", "", "| model/preset | what it reads the thesis as |", "|---|---|"]
    out += [f"| {k} | {_md_escape(v)} |" for k, v in report.presets.items()]
    out += ["", "## Where the thesis disagrees with itself (seed notes), and what each preset does", "",
            "| topic | thesis text / listings | rotorjax |", "|---|---|---|"]
    out += [f"| {t} | {_md_escape(a)} | {_md_escape(b)} |" for t, a, b in seed_discrepancies()]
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
tr.no td{background:#fde8e8}td.why{max-width:420px}td.cause-fails{color:#a00;font-weight:bold}
img{max-width:700px;border:1px solid #ddd}
.figs{display:flex;flex-wrap:wrap;gap:10px}.fig{width:710px}.fig p{margin:2px;font-size:12px}"""


def _readings_html(report: Report) -> list[str]:
    """The readings table of :func:`readings_table_md` (each figure linked to its first row's figure)."""
    e = html.escape
    figure_of = {}
    for r in report.rows:
        if r.figure:
            figure_of.setdefault(r.scenario, r.figure)
    h = ["<h2 id='readings'>Readings</h2>",
         "<p>Per figure: the presets (each one reading of the thesis) that give the thesis' verdict, and, for "
         "the presets that do not, the same scenario under the source's other readings (the model's reading axes: "
         "each axis a quantity the text and the listings read in more than one way). The last column lists the "
         "smallest changes of reading that give the thesis' verdict.</p>",
         "<ul>" + "".join(f"<li>{e(line)}</li>" for line in _readings_note_lines(report)) + "</ul>",
         "<table id='readings-table'><thead><tr><th>figure</th><th>thesis says</th><th>presets that give it</th>"
         "<th>presets that differ</th><th>other readings run</th><th>other readings that give it</th></tr></thead>"
         "<tbody>"]
    for f, thesis, agree, differ, runs, good in _readings_by_figure(report):
        link = f"<a href='{e(figure_of[f])}'>{e(f)}</a>" if f in figure_of else e(f)
        cell = "<br>".join(e(line) for line in _good_text(good, "\n").split("\n")) if differ else "-"
        h.append(f"<tr class='{'yes' if agree or good else 'no'}' data-figure='{e(f)}'><td>{link}</td>"
                 f"<td>{e(thesis)}</td><td>{e(', '.join(agree) or 'none')}</td><td>{e(', '.join(differ) or 'none')}"
                 f"</td><td>{runs}</td><td>{cell}</td></tr>")
    h.append("</tbody></table>")
    return h


def render_html(report: Report, out_dir: str | None = None) -> str:
    """``index.html``: the same content as :func:`render_markdown`; the figures are linked
    (``figures/<scenario>_<preset>.png`` beside the page), not embedded, so the page stays small.
    ``out_dir`` is not read (kept for callers that pass it)."""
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
        fails = getattr(r, "cause_fails", False)
        for i, c in enumerate(cells):
            if i == 0 and r.figure:
                h.append(f"<td><a href='#fig-{e(anchor)}'>{e(c)}</a></td>")
            elif i == len(cells) - 1:
                short = _why_short(r) if not isinstance(r, OnsetRow) else ("" if r.agree else
                                                                           "onset outside the thesis' bracket")
                full = f"<details><summary>numbers</summary>{e(c)}</details>" if c else ""
                h.append(f"<td class='{'why cause-fails' if fails else 'why'}'>{e(short)}{full}</td>")
            else:
                h.append(f"<td>{e(c)}</td>")
        h.append("</tr>")
    h += ["</tbody></table>"]
    if report.readings is not None:
        h += _readings_html(report)
    h += ["<h2>Presets used</h2><table><tr><th>model/preset</th><th>reading</th></tr>"]
    h += [f"<tr><td>{e(k)}</td><td>{e(v)}</td></tr>" for k, v in report.presets.items()]
    h += ["</table>", "<h2>Where the thesis disagrees with itself (seed notes)</h2>",
          "<table><tr><th>topic</th><th>thesis text / listings</th><th>rotorjax</th></tr>"]
    h += [f"<tr><td>{e(t)}</td><td>{e(a)}</td><td>{e(b)}</td></tr>" for t, a, b in seed_discrepancies()]
    h += ["</table>", "<h2>Versions</h2><table>"]
    h += [f"<tr><td>{e(k)}</td><td>{e(str(v))}</td></tr>" for k, v in report.versions.items()]
    h += ["</table>", f"<p>Run time: {report.run_time_s:.1f} s.</p>", "<h2 id='figures'>Figures</h2><ul class='figs'>"]
    for r in _ordered(report):
        if not r.figure:
            continue
        cap = f"{r.scenario} ({r.preset}): thesis {r.thesis_verdict}; ours {_verdict_text(r)}"
        h.append(f"<li id='fig-{e(r.scenario)}_{e(r.preset)}'><a href='{e(r.figure)}'>{e(cap)}</a></li>")
    h += ["</ul></body></html>"]
    return "\n".join(h)



def _atomic_write(path: str, text: str) -> None:
    atomic_write(path, lambda fh: fh.write(text), binary=False)


def _remove_stale_figures(report: Report, out_dir: str) -> list:
    """Delete ``out_dir/figures/<scenario>_<preset>.png`` files of earlier runs that ``report`` did not
    produce (only names of that form for known scenarios and presets); returns the removed names."""
    fig_dir = os.path.join(out_dir, "figures")
    if not os.path.isdir(fig_dir):
        return []
    keep = {os.path.basename(r.figure) for r in report.rows + report.onsets if r.figure}
    known = set(scenarios.names()) | set(onset_scenarios())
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
