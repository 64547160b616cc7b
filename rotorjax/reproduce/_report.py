"""What a study found: the report's rows (:class:`Row`, :class:`OnsetRow`), the :class:`Report`,
the versions it ran with, and reading a stored ``verdicts.json`` back."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
from dataclasses import dataclass, field

import equinox as eqx
import jax
import numpy as np

_SCHEMA = "rotorjax.reproduce/1"
"""``schema`` of ``verdicts.json``."""

def seed_discrepancies() -> tuple:
    """``(topic, what the source's text and listings say, what rotorjax does)`` over every
    registered model (``ModelSpec.source_discrepancies``), each topic once, in registration order."""
    from ..models import get_model, model_names

    seen, out = set(), []
    for m in model_names():
        for topic, source, ours in get_model(m).source_discrepancies:
            if topic not in seen:
                seen.add(topic)
                out.append((topic, source, ours))
    return tuple(out)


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
    air gap (None if it did not). ``claim_ratio``: see :mod:`rotorjax.reproduce`.
    ``disagreement``: the documented cause (:attr:`rotorjax.models.Disagreement.cause`) where
    the scenario records one for this preset; ``cause_check`` (None without a disagreement):
    ``name`` (the cause's kind), ``intervention`` (``{NAME: VALUE}``: the change the cause
    predicts will bring the thesis' verdict back; None where it names none),
    ``verdict_after`` (the verdict of the same scenario and preset rerun with that change, the
    study's solver), ``holds`` (``verdict_after`` is the thesis' verdict), ``gap_time`` and
    ``solver`` of that run, ``alone`` (the same for each part of the intervention run on its
    own, or a tried alternative), and the supporting numbers of the cause's numpy/scipy check:
    ``measured``, ``reference``, ``unit``, ``relation``, ``relation_holds``, ``values``,
    ``stated`` (:meth:`rotorjax.models.Disagreement.as_dict`).
    ``status``: the run's status (:data:`rotorjax.metrics.STATUS_NAMES`); ``solver``: how the run
    was integrated where it differs from the study's solver (None: the study's).
    ``matches_documented``: our verdict equals :meth:`Scenario.expected_verdict` and, where a
    disagreement is documented, its intervention brings the thesis' verdict back.
    """

    matches_documented: bool
    gap_time: float | None
    max_displacement_mm: float | None
    final_amplitude_mm: float | None
    sync_amplitude_mm: float | None
    growth_rate: float | None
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
    cause_check: dict | None = None
    status: str = "ok"
    solver: str | None = None

    @property
    def cause_fails(self) -> bool:
        """A disagreement is documented for this row and its intervention does not bring the
        thesis' verdict back (or it names none)."""
        return self.cause_check is not None and not self.cause_check["holds"]


@dataclass(frozen=True)
class OnsetRow(_Checked):
    """An onset scenario (:class:`rotorjax.models.OnsetScenario`, e.g. Figure 5.5) under one preset
    of its model: onset speeds (rad/s) of the loop without added control, agreement with the thesis;
    ``max_real_at``: ``{speed: largest real part, 1/s}`` at the scenario's report speeds;
    ``disagreement`` and ``cause_check`` as for :class:`Row` (the onset scenario's
    :class:`rotorjax.models.OnsetDisagreement` for this preset, evaluated on our onsets)."""

    onset_speeds: tuple
    max_real_at: dict
    figure: str | None = None
    disagreement: str | None = None
    cause_check: dict | None = None

    @property
    def cause_fails(self) -> bool:
        """A disagreement is documented for this row and its intervention does not bring the
        onset into the bracket (or it names none)."""
        return self.cause_check is not None and not self.cause_check["holds"]


@dataclass(frozen=True)
class Report:
    """What :func:`rotorjax.reproduce.reproduce` found; ``rows``: :class:`Row` per scenario and preset, ``onsets``:
    :class:`OnsetRow` per hub preset, ``run_time_s``: wall time, s."""

    rows: tuple
    onsets: tuple
    presets: dict
    versions: dict
    solver: str
    run_time_s: float
    started_utc: str
    selection: dict = field(default_factory=dict)
    readings: tuple | None = None
    """The alternative readings run for the rows that disagree (``rotorjax reproduce --readings``;
    :func:`rotorjax.reproduce.run_readings`); None: not run."""
    readings_note: dict | None = None
    """Per model, the reading axes and which rows ran their full product or each axis alone."""

    def figures(self) -> list:
        """Every figure (scenario name) the report has a row of, in report order."""
        return list(dict.fromkeys(r.scenario for r in self.onsets + self.rows))

    def figures_reproduced(self) -> list:
        """The figures whose thesis verdict comes out under at least one named reading: a row
        (a preset's reading) that agrees, or an agreeing entry of :attr:`readings`; report order."""
        ok = {r.scenario for r in self.onsets + self.rows if r.agree}
        ok |= {e["scenario"] for e in (self.readings or ()) if e["agree"]}
        return [f for f in self.figures() if f in ok]

    def figures_by_readings_only(self) -> list:
        """The figures that no preset reproduces and an alternative reading does."""
        by_rows = {r.scenario for r in self.onsets + self.rows if r.agree}
        return [f for f in self.figures_reproduced() if f not in by_rows]

    @property
    def n_agree(self) -> int:
        """Rows (scenario and onset) whose verdict agrees with the thesis'."""
        return sum(r.agree for r in self.rows + self.onsets)

    @property
    def n_total(self) -> int:
        """All rows, scenario and onset."""
        return len(self.rows) + len(self.onsets)

    @property
    def n_explained(self) -> int:
        """Rows that disagree with the thesis and whose documented intervention brings the
        thesis' verdict back when run."""
        return sum(1 for r in self.rows + self.onsets if not r.agree and r.cause_check is not None
                   and r.cause_check["holds"])

    def as_dict(self) -> dict:
        """Plain JSON-serialisable dict (the schema of ``verdicts.json``)."""
        return {
            "schema": _SCHEMA,
            "started_utc": self.started_utc,
            "run_time_s": self.run_time_s,
            "solver": self.solver,
            "versions": self.versions,
            "selection": self.selection,
            "presets": self.presets,
            "summary": {"rows": self.n_total, "agree": self.n_agree, "disagree": self.n_total - self.n_agree,
                        "explained": self.n_explained,
                        "not_explained": self.n_total - self.n_agree - self.n_explained,
                        "scenario_rows": len(self.rows),
                        "matches_documented": sum(r.matches_documented for r in self.rows),
                        "cause_checks": sum(r.cause_check is not None for r in self.rows + self.onsets),
                        "cause_checks_failing": sum(r.cause_fails for r in self.rows + self.onsets),
                        "figures": len(self.figures()),
                        "figures_reproduced": self.figures_reproduced(),
                        "figures_reproduced_by_readings_only": self.figures_by_readings_only(),
                        "readings_run": None if self.readings is None else len(self.readings),
                        "readings_agree": None if self.readings is None else sum(e["agree"] for e in self.readings)},
            "figure_5_5": [dataclasses.asdict(r) for r in self.onsets],
            "scenarios": [dataclasses.asdict(r) for r in self.rows],
            "seed_discrepancies": [{"topic": t, "thesis": a, "rotorjax": b} for t, a, b in seed_discrepancies()],
            "readings": None if self.readings is None else list(self.readings),
            "readings_note": self.readings_note,
        }


def versions() -> dict:
    """Versions of rotorjax, python, jax, jaxlib, numpy, diffrax, equinox, matplotlib and the machine."""
    import diffrax
    import jaxlib
    import matplotlib

    from .. import __version__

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


def load_report(path: str) -> Report:
    """The :class:`Report` stored in a ``verdicts.json`` written by :func:`rotorjax.reproduce.write_report`.

    Raises ``ValueError`` for a JSON file of another schema.
    """
    with open(path, encoding="utf-8") as fh:
        d = json.load(fh)
    if d.get("schema") != _SCHEMA:
        raise ValueError(f"{path} is not a rotorjax reproduce verdicts.json (schema {d.get('schema')!r})")
    rows = tuple(Row(**r) for r in d["scenarios"])
    onsets = tuple(OnsetRow(**{**r, "onset_speeds": tuple(r["onset_speeds"])}) for r in d["figure_5_5"])
    return Report(rows=rows, onsets=onsets, presets=d["presets"], versions=d["versions"], solver=d["solver"],
                  run_time_s=d["run_time_s"], started_utc=d["started_utc"], selection=d.get("selection", {}),
                  readings=None if d.get("readings") is None else tuple(d["readings"]),
                  readings_note=d.get("readings_note"))

