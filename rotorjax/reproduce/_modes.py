"""The study in two execution modes side by side: the continuous loop and the sampled-data
(digital controller) loop of :mod:`rotorjax.sampled`, row by row."""

from __future__ import annotations

import html
import json
import os

from ._report import OnsetRow, Report

__all__ = ["compare_modes", "render_modes_markdown", "render_modes_html", "write_modes"]


def _key(r):
    return (r.scenario, r.model, r.preset)


def _numbers(r) -> dict:
    """The numbers that explain a verdict: mm, 1/s, s (None where the run does not define them)."""
    if isinstance(r, OnsetRow):  # the same in both modes' linear analysis
        return {"onset_speeds_rad_s": list(r.onset_speeds)}
    return {"max_displacement_mm": r.max_displacement_mm, "growth_rate_per_s": r.growth_rate,
            "gap_time_s": r.gap_time, "sync_amplitude_mm": r.sync_amplitude_mm, "status": r.status}


def compare_modes(continuous: Report, sampled: Report) -> list[dict]:
    """Per row present in both reports: ``scenario``, ``model``, ``preset``, ``thesis_verdict``,
    ``continuous`` and ``sampled`` (each ``{"verdict", "agree", **numbers}``: max displacement mm,
    growth 1/s, gap time s, synchronous amplitude mm, status), ``changes`` (the two verdicts
    differ). In the order of ``continuous``'s rows (onset rows first)."""
    other = {_key(r): r for r in sampled.onsets + sampled.rows}
    out = []
    for r in continuous.onsets + continuous.rows:
        s = other.get(_key(r))
        if s is None:
            continue
        out.append({
            "scenario": r.scenario, "model": r.model, "preset": r.preset, "thesis_verdict": r.thesis_verdict,
            "continuous": {"verdict": r.verdict, "agree": r.agree, **_numbers(r)},
            "sampled": {"verdict": s.verdict, "agree": s.agree, **_numbers(s)},
            "changes": r.verdict != s.verdict,
        })
    return out


def _f(v, spec="{:.4g}"):
    return "-" if v is None else spec.format(v)


def _why(c: dict) -> str:
    a, b = c["continuous"], c["sampled"]
    if "max_displacement_mm" not in a:
        return ""
    parts = []
    for name, key, unit in (("max", "max_displacement_mm", "mm"), ("growth", "growth_rate_per_s", "1/s"),
                            ("gap at", "gap_time_s", "s")):
        if a.get(key) is not None or b.get(key) is not None:
            parts.append(f"{name} {_f(a.get(key))} -> {_f(b.get(key))} {unit}")
    return "; ".join(parts)


def sampled_label(sampled: Report) -> str:
    """The sampled column's heading, ``"sampled (5 kHz)"``, from the sampled report's solver."""
    text = sampled.solver
    if "fs " in text:
        fs = text.split("fs ", 1)[1].split(" Hz", 1)[0]
        try:
            return f"sampled ({float(fs) / 1e3:g} kHz)"
        except ValueError:
            pass
    return "sampled"


def render_modes_markdown(rows: list[dict], continuous: Report, sampled: Report) -> str:
    """``modes.md``: both verdicts per row (the sampled column beside the continuous one) and the
    rows whose verdict changes with their numbers (continuous -> sampled)."""
    label = sampled_label(sampled)
    n = len(rows)
    changed = [c for c in rows if c["changes"]]
    agree_c = sum(c["continuous"]["agree"] for c in rows)
    agree_s = sum(c["sampled"]["agree"] for c in rows)
    out = ["# rotorjax reproduce: continuous and sampled-data loop", "",
           f"Continuous: {continuous.solver}", "", f"Sampled: {sampled.solver}", "",
           f"{agree_c} of {n} rows agree with the thesis in the continuous loop, {agree_s} in the sampled loop; "
           f"{len(changed)} rows change verdict.", "",
           f"| scenario | model | preset | thesis says | continuous | {label} | changes | continuous -> sampled |",
           "|---|---|---|---|---|---|---|---|"]
    for c in rows:
        out.append(f"| {c['scenario']} | {c['model']} | {c['preset']} | {c['thesis_verdict']} | "
                   f"{c['continuous']['verdict']} | {c['sampled']['verdict']} | "
                   f"{'**yes**' if c['changes'] else ''} | {_why(c) if c['changes'] else ''} |")
    out += ["", "## Rows whose verdict changes", ""]
    if not changed:
        out.append("None.")
    for c in changed:
        agrees = {True: "agrees with the thesis", False: "differs from the thesis"}
        out.append(f"- **{c['scenario']} ({c['preset']})**: continuous {c['continuous']['verdict']} "
                   f"({agrees[c['continuous']['agree']]}), sampled {c['sampled']['verdict']} "
                   f"({agrees[c['sampled']['agree']]}); {_why(c)}.")
    return "\n".join(out) + "\n"


def render_modes_html(rows: list[dict], continuous: Report, sampled: Report) -> str:
    """``modes.html``: the table of :func:`render_modes_markdown` as one self-contained page,
    the rows whose verdict changes marked."""
    label = sampled_label(sampled)
    e = html.escape
    n = len(rows)
    changed = [c for c in rows if c["changes"]]
    agree_c = sum(c["continuous"]["agree"] for c in rows)
    agree_s = sum(c["sampled"]["agree"] for c in rows)

    def cell(v, ok):
        return f'<td class="{"ok" if ok else "no"}">{e(str(v))}</td>'

    body = []
    for c in rows:
        body.append("<tr" + (' class="changes"' if c["changes"] else "") + ">"
                    + "".join(f"<td>{e(str(c[k]))}</td>" for k in ("scenario", "model", "preset", "thesis_verdict"))
                    + cell(c["continuous"]["verdict"], c["continuous"]["agree"])
                    + cell(c["sampled"]["verdict"], c["sampled"]["agree"])
                    + f"<td>{'yes' if c['changes'] else ''}</td><td>{e(_why(c)) if c['changes'] else ''}</td></tr>")
    style = ("body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
             "padding:3px 6px;font-size:90%}td.ok{background:#e6f4e6}td.no{background:#fbe3e3}"
             "tr.changes td{font-weight:bold}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rotorjax reproduce: continuous and "
            f"sampled-data loop</title><style>{style}</style></head><body>"
            f"<h1>Continuous and sampled-data loop</h1><p>Continuous: {e(continuous.solver)}</p>"
            f"<p>Sampled: {e(sampled.solver)}</p><p>{agree_c} of {n} rows agree with the thesis in the continuous "
            f"loop, {agree_s} in the sampled loop; {len(changed)} rows change verdict (bold). Green: the verdict "
            f"agrees with the thesis.</p><table><tr><th>scenario</th><th>model</th><th>preset</th><th>thesis says"
            f"</th><th>continuous</th><th>{e(label)}</th><th>changes</th><th>continuous -&gt; sampled</th></tr>"
            + "".join(body) + "</table></body></html>\n")


def write_modes(out_dir: str, continuous: Report, sampled: Report) -> list[dict]:
    """Write ``modes.json``, ``modes.md`` and ``modes.html`` into ``out_dir`` (created); returns
    :func:`compare_modes`."""
    rows = compare_modes(continuous, sampled)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "modes.json"), "w") as f:
        json.dump({"continuous_solver": continuous.solver, "sampled_solver": sampled.solver, "rows": rows}, f, indent=1)
    with open(os.path.join(out_dir, "modes.md"), "w") as f:
        f.write(render_modes_markdown(rows, continuous, sampled))
    with open(os.path.join(out_dir, "modes.html"), "w") as f:
        f.write(render_modes_html(rows, continuous, sampled))
    return rows
