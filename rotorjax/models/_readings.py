"""Alternative readings of a source: where the text and the listings support more than one value
of a quantity (an imbalance unit, a forcing frequency, a stop at the air gap), each such quantity
is a *reading axis* of a model's scenarios, declared in the model's own module
(:attr:`rotorjax.ModelSpec.readings`). ``rotorjax reproduce --readings`` reruns, for every row
whose verdict differs from the source's, the scenario under the other values of its axes.

A :class:`ReadingAxis` names the quantity, the values the source supports (the source's main
reading first) with where each is supported, which value a scenario under a preset already uses
(:attr:`ReadingAxis.current`, None where the axis does not bear on the scenario) and how a value
changes the scenario (:attr:`ReadingAxis.apply`: a :class:`ReadingChange` of plant parameters,
observer fields or a structural wrap of the loop). :func:`reading_loop` builds the loop of a
scenario under a preset with ``{axis: value}`` applied; readings whose change is a parameter value
share the loop's structure (the study stacks and vmaps them with the row's other runs), a
structural value (e.g. a retainer bearing) gives its own batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

if TYPE_CHECKING:
    from ..loop import ClosedLoop
    from ._scenario import Scenario


@dataclass(frozen=True)
class ReadingChange:
    """What one value of a reading axis changes in a scenario's loop.

    ``params``: plant parameter overrides ``{name: value}`` (SI, the model's parameter table),
    passed to :meth:`rotorjax.scenarios.Scenario.build`; ``observer``: fields of the model's
    observer options to replace (``{"z0": "shaft"}``; the model's :attr:`ReadingSet.observer`
    builds the observer); ``wrap``: ``loop -> loop`` applied after the build (a structural
    change or an array field the parameter table does not name); ``structural``: ``wrap``
    changes the loop's pytree structure (the study runs it in a batch of its own).
    """

    params: dict = field(default_factory=dict)
    observer: dict = field(default_factory=dict)
    wrap: Callable | None = None
    structural: bool = False


@dataclass(frozen=True)
class ReadingAxis:
    """One quantity the source reads in more than one way.

    Attributes
    ----------
    name : short axis name (``"imbalance_unit"``).
    values : the values the source supports, the source's main reading first.
    sources : per value, where the source supports it (one line each).
    current : ``current(scenario, preset)``: the value the scenario under the preset already
        uses, or None where the axis does not bear on the scenario (no imbalance, no observer).
    apply : ``apply(scenario, preset, value)``: the :class:`ReadingChange` that gives ``value``
        (only called for values other than ``current``).
    structural : values whose change alters the loop's structure (run as separate batches).
    """

    name: str
    values: tuple
    sources: tuple
    current: Callable
    apply: Callable
    structural: tuple = ()

    def __post_init__(self):
        if len(self.values) < 2 or len(self.values) != len(self.sources):
            raise ValueError(f"reading axis {self.name}: needs at least two values, each with its source")
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"reading axis {self.name}: values must be distinct")
        bad = [v for v in self.structural if v not in self.values]
        if bad:
            raise ValueError(f"reading axis {self.name}: structural value {bad[0]!r} is not one of its values")


@dataclass(frozen=True)
class ReadingSet:
    """A model's reading axes, the observer builder they need and how they are combined.

    ``axes``: the :class:`ReadingAxis` tuple; ``observer``: ``observer(preset, fields)`` -> the
    observer option a :class:`ReadingChange`'s ``observer`` fields give (None: the model has no
    observer axes); ``max_product``: a row whose applicable axes give at most this many
    combinations runs all of them, else each axis alone; ``note``: one line on the choice of axes
    (which the source suggests and which were left out).
    """

    axes: tuple
    observer: Callable | None = None
    max_product: int = 12
    note: str = ""

    def __post_init__(self):
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ValueError("reading axes must have distinct names")

    def axis(self, name: str) -> ReadingAxis:
        """The axis called ``name`` (ValueError naming the known ones)."""
        for a in self.axes:
            if a.name == name:
                return a
        raise ValueError(f"unknown reading axis {name!r}; known: {', '.join(a.name for a in self.axes)}")

    def current(self, scenario: Scenario, preset: str) -> dict:
        """``{axis: value}`` the scenario under ``preset`` already uses, over the axes that bear on it."""
        out = {}
        for a in self.axes:
            v = a.current(scenario, preset)
            if v is not None:
                out[a.name] = v
        return out

    def alternatives(self, scenario: Scenario, preset: str) -> tuple[list, bool]:
        """``(readings, combined)``: the ``{axis: value}`` assignments (every applicable axis named)
        other than the current one that a row runs, and whether they are the full product of the
        applicable axes (True) or each axis' other values alone (False, more than
        :attr:`max_product` combinations)."""
        base = self.current(scenario, preset)
        names = list(base)
        sizes = [len(self.axis(n).values) for n in names]
        total = int(np.prod(sizes)) if sizes else 0
        if total and total <= self.max_product:
            import itertools

            combos = [dict(zip(names, vs)) for vs in itertools.product(*(self.axis(n).values for n in names))]
            return [c for c in combos if c != base], True
        out = []
        for n in names:
            for v in self.axis(n).values:
                if v != base[n]:
                    out.append({**base, n: v})
        return out, False


def reading_loop(scenario: Scenario, preset: str, reading: dict) -> tuple[ClosedLoop, np.ndarray]:
    """``(loop, x0)``: scenario ``scenario`` under ``preset`` with the readings ``{axis: value}``
    applied (the model's :attr:`~rotorjax.ModelSpec.readings`; values equal to the current ones
    change nothing), and the model's default initial state of the unwrapped plant (n_states,).

    Raises ``ValueError`` for a model without reading axes, an unknown axis or a value the axis
    does not have, or an axis that does not bear on the scenario.
    """
    from ._registry import get_model

    spec = get_model(scenario.model)
    rs = spec.readings
    if rs is None:
        raise ValueError(f"model {scenario.model} declares no reading axes")
    current = rs.current(scenario, preset)
    params, observer, wraps = {}, {}, []
    for name, value in reading.items():
        axis = rs.axis(name)
        if value not in axis.values:
            raise ValueError(f"reading axis {name}: unknown value {value!r}; known: {', '.join(axis.values)}")
        if name not in current:
            raise ValueError(f"reading axis {name} does not bear on {scenario.name}")
        if value == current[name]:
            continue
        ch = axis.apply(scenario, preset, value)
        params.update(ch.params)
        observer.update(ch.observer)
        if ch.wrap is not None:
            wraps.append((ch.structural, ch.wrap))
    obs = None
    if observer:
        if rs.observer is None:
            raise ValueError(f"model {scenario.model}: a reading changes the observer but the model builds none")
        obs = rs.observer(preset, observer)
    loop = scenario.build(preset, params or None, observer=obs)
    x0 = np.asarray(spec.default_x0(loop.plant), dtype=float)
    for _, w in sorted(wraps, key=lambda sw: sw[0]):  # array fields first, structural wraps last
        loop = w(loop)
    return loop, x0


def is_structural(scenario: Scenario, preset: str, reading: dict) -> bool:
    """Whether ``reading`` holds a structural value (other than the current one) of one of its axes."""
    from ._registry import get_model

    rs = get_model(scenario.model).readings
    current = rs.current(scenario, preset)
    return any(v in rs.axis(n).structural and v != current.get(n) for n, v in reading.items())


# ---- axes several models share ---------------------------------------------------------------

NO_STOP_CLEARANCE = 1.0
"""m: the clearance of the "no stop" reading, far beyond any air gap: the run continues as the
listings' do, and the verdict is the envelope's growth over the last second."""


def _retainer_wrap(loop):
    from ..loop import ClosedLoop
    from ..plants._retainer import Retainer

    gap = float(np.asarray(loop.plant.clearance))
    return ClosedLoop(Retainer(loop.plant, retainer_clearance=0.5 * gap), loop.controller)


def clearance_axis() -> ReadingAxis:
    """The air gap: a stop when a displacement reaches it (the text), no stop (the listings run on
    past it and the text calls some such results persistent vibration), or a retainer bearing of
    half the air gap's clearance (:class:`rotorjax.Retainer`, contact stiffness 1e6 N/m, no
    friction) that the rotor rubs on while the stop at the air gap stays."""

    def apply(s, preset, value):
        if value == "no stop":
            return ReadingChange(params={"clearance": NO_STOP_CLEARANCE})
        return ReadingChange(wrap=_retainer_wrap, structural=True)

    return ReadingAxis(
        "clearance", ("stop", "no stop", "retainer"),
        ("the text: the rotor touches the air gap (2 mm; shaft 1.25 mm)",
         "the listings never stop at the gap; the text speaks of persistent vibration",
         "a retainer (back-up) bearing inside the air gap, the contact model of rotorjax.Retainer"),
        current=lambda s, p: "stop",
        apply=apply,
        structural=("retainer",),
    )


def frequency_axis(preset_value: Callable) -> ReadingAxis:
    """The imbalance forcing and phi_d at Omega (Eq. 5.5, 5.19, 5.41) against 2 pi Omega (the
    listings' cos(wd 2 pi t) with wd = Omega in rad/s); bears on scenarios with an imbalance or Hp.
    ``preset_value(scenario, preset)``: the preset's ``freq_factor``."""
    import math

    def current(s, preset):
        if not (s.params.get("u", 0.0) > 0.0 or s.dH > 0.0):
            return None
        return "Omega" if abs(preset_value(s, preset) - 1.0) < 1e-12 else "2 pi Omega"

    def apply(s, preset, value):
        return ReadingChange(params={"freq_factor": 1.0 if value == "Omega" else 2.0 * math.pi})

    return ReadingAxis("frequency", ("Omega", "2 pi Omega"),
                       ("Eq. 5.5, 5.19, 5.41: the imbalance and phi_d at the rotor speed",
                        "the listings: cos(wd*2*pi*t) with wd = Omega in rad/s"),
                       current=current, apply=apply)
