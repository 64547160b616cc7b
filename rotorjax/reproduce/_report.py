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

    @property
    def n_agree(self) -> int:
        """Rows (scenario and Figure 5.5) whose verdict agrees with the thesis'."""
        return sum(r.agree for r in self.rows + self.onsets)

    @property
    def n_total(self) -> int:
        """All rows, scenario and Figure 5.5."""
        return len(self.rows) + len(self.onsets)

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
                  run_time_s=d["run_time_s"], started_utc=d["started_utc"], selection=d.get("selection", {}))

