"""Parameter descriptions shared by the CLI (`rotorjax params MODEL`) and the docs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One user-settable plant parameter.

    ``name`` is the thesis symbol used by ``--set NAME=VALUE``; ``default`` is the
    value of the model's default preset; ``constraint`` is one of ``"positive"``,
    ``"nonnegative"`` or ``"finite"``.
    """

    name: str
    unit: str
    default: float
    meaning: str
    constraint: str = "finite"
