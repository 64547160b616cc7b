"""A named scenario of a model (for the thesis models: one figure of Chapter 6): plant settings,
controller, and what the source says of it; where our verdict differs from the source's, a
:class:`Disagreement` with its cause and a check of that cause (:mod:`rotorjax.models._causes`).
An :class:`OnsetScenario` is a source's claim on the speed at which a model's non-adaptive loop
becomes unstable (e.g. the hub's Figure 5.5)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ._causes import CauseCheck, Check
from ._registry import get_model

if TYPE_CHECKING:
    from ..loop import ClosedLoop

_VERDICTS = ("stable", "unstable")
_CONTROLLER_SETTINGS = ("dG", "dH", "t_on_G", "t_on_H")
_INITIAL_STATES = ("forced_orbit",)


@dataclass(frozen=True)
class Intervention:
    """One change to a scenario under a preset that a disagreement's cause predicts will bring
    the source's verdict back; :meth:`Scenario.intervened` builds the changed loop, and
    ``rotorjax reproduce`` runs it with the row's solver.

    Attributes
    ----------
    params : plant parameter overrides ``{name: value}`` (the model's parameter table, SI).
    controller : controller settings ``{name: value}``, names among ``dG``, ``dH``, ``t_on_G``,
        ``t_on_H`` (the scenario's units: caption units of dG for the hub, s for the times).
    observer : an observer variant (a name or options object the model's ADR takes; None: the
        preset's).
    observer_changes : what ``observer`` changes against the preset's, ``{field: value}``, as
        the report shows it (e.g. ``{"poles": (-100.0, ...)}``).
    x0 : ``None`` (the model's default initial state) or ``"forced_orbit"``: the default state
        replaced by the plant's state on the harmonic steady state of the loop without
        adaptation at t = 0 (``Re X``, ``X = (i w I - A)^-1 F``, numpy solve), so the imbalance
        switched on at t = 0 excites no free vibration.
    """

    params: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    observer: object = None
    observer_changes: dict = field(default_factory=dict)
    x0: str | None = None

    def __post_init__(self):
        bad = sorted(set(self.controller) - set(_CONTROLLER_SETTINGS))
        if bad:
            raise ValueError(f"Intervention.controller: unknown setting {bad[0]!r}; known: "
                             f"{', '.join(_CONTROLLER_SETTINGS)}")
        if self.x0 is not None and self.x0 not in _INITIAL_STATES:
            raise ValueError(f"Intervention.x0 must be None or 'forced_orbit', got {self.x0!r}")
        if not (self.params or self.controller or self.observer is not None or self.x0):
            raise ValueError("Intervention: nothing changed")

    def shown(self) -> dict:
        """``{NAME: VALUE}`` of every change (observer fields as ``observer.FIELD``, the initial
        state as ``x0``), JSON-serialisable."""
        out = {k: _plain(v) for k, v in {**self.params, **self.controller}.items()}
        if self.observer is not None:
            changes = self.observer_changes or {"": self.observer}
            out.update({("observer." + k if k else "observer"): _plain(v) for k, v in changes.items()})
        if self.x0 is not None:
            out["x0"] = self.x0
        return out

    def text(self) -> str:
        """The changes in one line: ``name = value, ...``."""
        return ", ".join(f"{k} = {_fmt_value(v)}" for k, v in self.shown().items())


def _plain(v):
    if isinstance(v, str):
        return v
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if hasattr(v, "description"):  # an observer options object
        return getattr(v, "description") or type(v).__name__
    return float(v)


def _fmt_value(v) -> str:
    if isinstance(v, list):
        return "(" + ", ".join(_fmt_value(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def printed_tolerance(number: str) -> float:
    """Half a unit in the last digit a number is printed with: ``"0.017"`` -> 5e-4,
    ``"2.9e9"`` -> 5e7, ``"91.39"`` -> 5e-3, ``"8.2e-11"`` -> 5e-13."""
    mantissa, _, exponent = number.strip().lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals)


@dataclass(frozen=True)
class Disagreement:
    """Our verdict under a preset where it differs from the source's, why, and a check of why.

    Attributes
    ----------
    verdict : our verdict, ``"stable"`` or ``"unstable"`` (the opposite of the source's).
    cause : the cause in words, with its numbers.
    check : a :class:`rotorjax.models._causes.Check` whose ``evaluate(loop, run)`` compares an
        independent computation with a reference (:class:`CauseCheck`).
    stated : ``{quantity: number}``: numbers of ``cause`` that the check computes, as printed
        in ``cause`` (strings); ``quantity`` is ``"measured"``, ``"reference"`` or a key of the
        check's ``values``. :meth:`stated_mismatches` compares them with the check's result to
        the digits printed.
    intervention : the :class:`Intervention` the cause predicts will bring the source's verdict
        back (None: the cause names none; the report then counts the row as not explained).
        ``check`` gives the supporting numbers; whether the cause holds is whether the run
        with ``intervention`` gives the source's verdict.
    alone : interventions that the report also runs, each of them a part of ``intervention``
        on its own (where ``intervention`` needs several changes: which single change does
        not suffice), or a tried alternative.
    """

    verdict: str
    cause: str
    check: Check
    stated: dict = field(default_factory=dict)
    intervention: Intervention | None = None
    alone: tuple = ()

    def __post_init__(self):
        self._check_verdict()
        if not isinstance(self.check, Check):
            raise ValueError(f"Disagreement.check must be a rotorjax.models._causes.Check, got {self.check!r}")
        if self.intervention is not None and not isinstance(self.intervention, Intervention):
            raise ValueError(f"Disagreement.intervention must be an Intervention, got {self.intervention!r}")
        if not all(isinstance(a, Intervention) for a in self.alone):
            raise ValueError("Disagreement.alone must hold Interventions")
        for key, number in self.stated.items():
            if not isinstance(number, str) or not re.fullmatch(r"-?\d+(\.\d+)?(e-?\d+)?", number):
                raise ValueError(f"Disagreement.stated[{key!r}] must be a number as printed, got {number!r}")
            if not re.search(r"(?<![\d.])" + re.escape(number) + r"(?![\d])", self.cause):
                raise ValueError(f"Disagreement.stated[{key!r}] = {number} does not appear in the cause text")

    def _check_verdict(self):
        if self.verdict not in _VERDICTS:
            raise ValueError(f"Disagreement.verdict must be 'stable' or 'unstable', got {self.verdict!r}")

    def evaluate(self, loop: ClosedLoop, run) -> CauseCheck:
        """``self.check.evaluate(loop, run)`` (see :mod:`rotorjax.models._causes`)."""
        return self.check.evaluate(loop, run)

    def stated_values(self, result: CauseCheck) -> dict:
        """Per stated number: ``{"stated": str, "computed": float, "agrees": bool}``, where it
        agrees when ``|computed - stated|`` is at most half a unit in the last printed digit
        (:func:`printed_tolerance`, plus 1e-9 relative)."""
        out = {}
        for key, number in self.stated.items():
            value = float(result.quantity(key))
            tol = printed_tolerance(number) + 1e-9 * abs(float(number))
            ok = math.isfinite(value) and abs(value - float(number)) <= tol
            out[key] = {"stated": number, "computed": value if math.isfinite(value) else None, "agrees": bool(ok)}
        return out

    def stated_mismatches(self, result: CauseCheck) -> list[str]:
        """The stated numbers that the check's ``result`` does not reproduce to the digits
        printed, one line each; empty when all agree (:meth:`stated_values`)."""
        return [f"{k}: the cause states {v['stated']}, the check computes {v['computed']}"
                for k, v in self.stated_values(result).items() if not v["agrees"]]

    def as_dict(self, result: CauseCheck) -> dict:
        """The check's ``result`` as a dict (:meth:`CauseCheck.as_dict`) with ``stated``
        (:meth:`stated_values`)."""
        return {**result.as_dict(), "stated": self.stated_values(result)}


@dataclass(frozen=True)
class OnsetDisagreement(Disagreement):
    """An onset scenario's disagreement under a preset: ``verdict`` is ``"outside bracket"``
    (our first onset is not in the source's bracket); ``check.evaluate(loop, onsets)`` gets the
    preset's loop without added control and our onset speeds (tuple, rad/s)."""

    def _check_verdict(self):
        if self.verdict != "outside bracket":
            raise ValueError(f"OnsetDisagreement.verdict must be 'outside bracket', got {self.verdict!r}")


@dataclass(frozen=True)
class Scenario:
    """One figure of Chapter 6.

    Attributes
    ----------
    name : ``"fig6.3"`` etc.; model : model name.
    statement : what the thesis says of it (caption and text).
    thesis_verdict : ``"stable"`` or ``"unstable"`` as the thesis reports.
    claim : optional extra claim on the synchronous response:
        ``"sync_reduced"`` (ADR reduces it below the loop without ADR) or
        ``"sync_persistent"`` (not suppressed: at least half the forced response of the loop).
    params : plant parameter overrides (e.g. omega, u, ci).
    controller : ``"none"``, ``"adr"`` or ``"fixed"``.
    dG, dH, t_on_G, t_on_H : ADR settings (thesis units of the model).
    design : plant overrides of the fixed-gain design point (default: ``params``).
    t_end : s. notes : our remarks (choices where the thesis is ambiguous).
    disagreements : ``{preset: Disagreement}`` for presets under which our verdict
        differs from the thesis': our verdict, the cause with its numbers, and a check of
        the cause (documented in the README).
    """

    name: str
    model: str
    statement: str
    thesis_verdict: str
    params: dict = field(default_factory=dict)
    controller: str = "none"
    dG: float = 0.0
    dH: float = 0.0
    t_on_G: float = 0.0
    t_on_H: float = 0.0
    design: dict | None = None
    claim: str | None = None
    t_end: float = 5.0
    notes: str = ""
    disagreements: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.thesis_verdict is not None and self.thesis_verdict not in _VERDICTS:
            raise ValueError(f"scenario {self.name}: thesis_verdict must be 'stable', 'unstable' or None (no claim)")
        for preset, d in self.disagreements.items():
            if not isinstance(d, Disagreement):
                raise ValueError(f"scenario {self.name}: disagreements[{preset!r}] must be a Disagreement, "
                                 f"got {type(d).__name__}")
            if d.verdict == self.thesis_verdict:
                raise ValueError(f"scenario {self.name}: the disagreement under {preset} gives the thesis' own "
                                 f"verdict {d.verdict!r}")

    def expected_verdict(self, preset: str) -> str:
        """The verdict we expect under ``preset``: the documented disagreement's ``verdict``,
        else the thesis'."""
        d = self.disagreements.get(preset)
        return d.verdict if d is not None else self.thesis_verdict

    def cause_check(self, preset: str, run, loop: ClosedLoop | None = None) -> CauseCheck | None:
        """The check of the documented disagreement under ``preset`` evaluated on our ``run`` of
        the scenario (anything with ``metrics``; ``loop``: ``self.build(preset)`` if not given);
        None where nothing is documented."""
        d = self.disagreements.get(preset)
        if d is None:
            return None
        return d.evaluate(self.build(preset) if loop is None else loop, run)

    def build(
        self,
        preset: str | None = None,
        overrides: dict | None = None,
        *,
        controller: str | None = None,
        dG: float | None = None,
        dH: float | None = None,
        t_on_G: float | None = None,
        t_on_H: float | None = None,
        observer: str | None = None,
    ) -> ClosedLoop:
        """The scenario's closed loop under a preset, with optional plant overrides and
        controller settings replacing the scenario's (``None``: keep the scenario's);
        ``observer``: an observer variant of the model's ADR (flexhub, e.g. ``"imbalance_aware"``)."""
        spec = get_model(self.model)
        plant = spec.make_plant(preset, {**self.params, **(overrides or {})})
        kind = self.controller if controller is None else controller
        design_plant = None
        if kind == "fixed" and self.design is not None:
            design_plant = spec.make_plant(preset, {**self.params, **self.design})
        ctrl = spec.make_controller(
            kind,
            spec.check_preset(preset),
            plant,
            dG=self.dG if dG is None else dG,
            dH=self.dH if dH is None else dH,
            t_on_G=self.t_on_G if t_on_G is None else t_on_G,
            t_on_H=self.t_on_H if t_on_H is None else t_on_H,
            design_plant=design_plant,
            observer=observer,
        )
        from ..loop import ClosedLoop

        return ClosedLoop(plant, ctrl)

    def intervened(self, preset: str | None, intervention: Intervention) -> tuple:
        """``(loop, x0)``: the scenario's closed loop under ``preset`` with ``intervention``
        applied (plant overrides, controller settings, observer) and its initial plant state
        (n_states,), m and m/s: the model's default, or the forced orbit (:class:`Intervention`)."""
        import numpy as np

        c = intervention.controller
        loop = self.build(preset, intervention.params or None, dG=c.get("dG"), dH=c.get("dH"),
                          t_on_G=c.get("t_on_G"), t_on_H=c.get("t_on_H"), observer=intervention.observer)
        if intervention.x0 == "forced_orbit":
            from ._causes import _particular

            _, X, _ = _particular(loop)
            return loop, np.real(X)
        return loop, np.asarray(get_model(self.model).default_x0(loop.plant), dtype=float)

    def reference_loop(self, preset: str | None = None) -> ClosedLoop:
        """The same plant without ADR (fixed gain kept): the baseline for ``claim`` checks."""
        if self.controller == "fixed":
            return self.build(preset, dG=0.0, dH=0.0)
        return self.build(preset, controller="none")


@dataclass(frozen=True)
class OnsetScenario:
    """A source's claim on the onset of instability of a model's loop without added control
    (the plant's own levitation only) over rotor speed, e.g. the hub's Figure 5.5.

    Attributes
    ----------
    name : row name (``"fig5.5"``), unique over scenarios and onset scenarios.
    model : model name.
    statement : what the source says.
    thesis_verdict : the source's claim in a few words (``"onset near 70 rad/s"``).
    bracket : ``(lo, hi)``, rad/s: a preset agrees when its first onset lies in it.
    speeds : ``(start, stop, points)`` of the speed grid, rad/s.
    report_speeds : speeds (rad/s) at which the report gives the largest real part.
    title : figure title, with ``{preset}`` filled in.
    disagreements : ``{preset: OnsetDisagreement}`` for presets whose first onset lies
        outside ``bracket``: the cause with its numbers and a check of it.
    """

    name: str
    model: str
    statement: str
    thesis_verdict: str
    bracket: tuple
    speeds: tuple = (0.0, 200.0, 401)
    report_speeds: tuple = ()
    title: str = "{preset}: largest real part of the loop's eigenvalues"
    disagreements: dict = field(default_factory=dict)

    def __post_init__(self):
        lo, hi = self.bracket
        if not lo <= hi:
            raise ValueError(f"onset scenario {self.name}: bracket must be (lo, hi) with lo <= hi")

    def loop(self, preset: str | None = None, overrides: dict | None = None) -> ClosedLoop:
        """The model's plant under ``preset`` (with plant ``overrides``) and no added controller."""
        from ..loop import ClosedLoop

        return ClosedLoop(get_model(self.model).make_plant(preset, overrides))
