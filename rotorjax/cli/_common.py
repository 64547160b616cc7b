"""The closed loop and the initial state a time-domain command runs, from its options."""

from __future__ import annotations

import math

import numpy as np

from .. import scenarios
from ..models import get_model
from ._parsing import parse_sets


def build_loop(args):
    """The loop of ``simulate``, ``sweep`` and ``sensitivity``: model, preset, ``--set``, scenario,
    controller and adaptation settings from ``args``.

    Returns ``(spec, scenario or None, loop, controller settings as a dict)``.
    """
    spec = get_model(args.model)
    overrides = parse_sets(args.set)
    if args.omega is not None:
        overrides["omega"] = args.omega
    if args.imbalance is not None:
        overrides["u"] = args.imbalance
    if args.scenario:
        scenario = scenarios.get(args.scenario)
        if scenario.model != spec.name:
            raise ValueError(f"scenario {scenario.name} belongs to model {scenario.model}, not {spec.name}")
        base = scenario
    else:
        scenario = None
        base = scenarios.Scenario(name="custom", model=spec.name, statement="", thesis_verdict=None, controller="adr")
    kind = args.controller or base.controller
    settings = {
        "dG": base.dG if args.dG is None else args.dG,
        "dH": base.dH if args.dH is None else args.dH,
        "t_on_G": base.t_on_G if args.t_on_G is None else args.t_on_G,
        "t_on_H": base.t_on_H if args.t_on_H is None else args.t_on_H,
    }
    observer = getattr(args, "observer", None)
    loop = base.build(args.preset, overrides, controller=kind, observer=observer, **settings)
    return spec, scenario, loop, {**settings, "controller": kind, **({"observer": observer} if observer else {})}


def initial_state(args, plant) -> np.ndarray:
    """The model's default initial state, or, with ``--x0 D1,D2,...``, the plant at rest with
    those displacements (m) at its displacement signals (``plant.displacement_labels``, e.g.
    the Jeffcott rotor's x, y; :meth:`rotorjax.AbstractPlant.state_from_displacements`)."""
    text = getattr(args, "x0", None)
    if text is None:
        return np.array(get_model(args.model).default_x0(plant), dtype=float)
    labels = ", ".join(plant.displacement_labels)
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        raise ValueError(f"--x0 expects {len(plant.displacement_labels)} displacements in metres ({labels}), "
                         f"got {text!r}") from None
    if len(values) != len(plant.displacement_labels):
        raise ValueError(f"--x0 expects {len(plant.displacement_labels)} displacements in metres ({labels}), "
                         f"got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"--x0 values must be finite, got {text!r}")
    return np.asarray(plant.state_from_displacements(values), dtype=float)


DEFAULT_T_END = 5.0
"""End time of a run without ``--t-end`` or scenario, s."""


def t_end_or_default(args, scenario) -> float:
    """``--t-end``, else the scenario's ``t_end``, else :data:`DEFAULT_T_END` (s); ValueError unless > 0."""
    t_end = args.t_end if args.t_end is not None else (scenario.t_end if scenario else DEFAULT_T_END)
    if not t_end > 0:
        raise ValueError(f"--t-end must be > 0, got {t_end}")
    return t_end
