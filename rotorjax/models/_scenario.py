"""A named scenario of a model (for the thesis models: one figure of Chapter 6): plant settings,
controller, and what the source says of it."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..loop import ClosedLoop
from ._registry import get_model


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
    disagreements : ``{preset: explanation}`` for presets under which our verdict
        differs from the thesis' (documented, with numbers, in the README).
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

    def expected_verdict(self, preset: str) -> str:
        """The verdict we expect under ``preset``: the thesis' unless a disagreement is documented."""
        if preset in self.disagreements:
            return "stable" if self.thesis_verdict == "unstable" else "unstable"
        return self.thesis_verdict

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
        return ClosedLoop(plant, ctrl)

    def reference_loop(self, preset: str | None = None) -> ClosedLoop:
        """The same plant without ADR (fixed gain kept): the baseline for ``claim`` checks."""
        if self.controller == "fixed":
            return self.build(preset, dG=0.0, dH=0.0)
        return self.build(preset, controller="none")
