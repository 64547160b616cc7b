"""Parameter descriptions shared by the CLI (`rotorjax params MODEL`) and the docs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One user-settable plant parameter.

    ``name`` is the thesis symbol used by ``--set NAME=VALUE``; ``default`` is the
    value of the model's default preset; ``constraint`` is one of ``"positive"``,
    ``"nonnegative"``, ``"finite"`` or ``"positive_or_inf"`` (a limit: > 0, ``inf`` switches it
    off); ``maximum`` (same unit) is the upper end of the
    physical range where one exists (``None``: only finiteness bounds it).
    """

    name: str
    unit: str
    default: float
    meaning: str
    constraint: str = "finite"
    maximum: float | None = None


MAX_SPEED = 1.0e6
"""Largest rotor speed accepted anywhere, rad/s (about 9.5 million rpm, some 50 times the
fastest ultracentrifuge rotors): beyond it the eigenvalues' real parts are round-off of the
speed terms, so a stability verdict would be noise."""


def defaults(table) -> dict[str, float]:
    """``{name: default}`` of a parameter table (rows of :class:`ParamSpec`): the plant class's
    field defaults are read from it (``m: Float[Array, ""] = _DEFAULTS["m"]``), so a default is
    written once, in the table."""
    return {p.name: p.default for p in table}


_CONSTRAINTS = {"positive": "> 0", "nonnegative": ">= 0", "finite": "finite", "positive_or_inf": "> 0, inf: none"}


def parameter_lines(table) -> str:
    """The numpy-docstring lines of a parameter table, one per row:
    ``name : meaning [unit], default value (constraint, at most maximum).``"""
    lines = []
    for p in table:
        bound = _CONSTRAINTS.get(p.constraint, p.constraint)
        if p.maximum is not None:
            bound += f", at most {p.maximum:g}"
        lines.append(f"{p.name} : {p.meaning} [{p.unit}], default {p.default:.6g} ({bound}).")
    return "\n".join(lines)


def with_parameters(doc: str, table) -> str:
    """``doc`` (a class docstring) with the table's :func:`parameter_lines` inserted as the first
    entries of its numpy ``Parameters`` section (indented as the section is). The plant classes set
    ``__doc__ = with_parameters(__doc__, PARAMETERS)`` in their body, so ``help()`` lists the table's
    units, defaults and meanings, and the literal docstring lists only what the table does not hold
    (static options, array fields). ``ValueError`` if ``doc`` has no ``Parameters`` section."""
    lines = doc.splitlines()
    for i in range(len(lines) - 1):
        head, rule = lines[i].strip(), lines[i + 1].strip()
        if head == "Parameters" and rule and set(rule) == {"-"}:
            indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
            rows = [indent + r for r in parameter_lines(table).splitlines()]
            return "\n".join(lines[: i + 2] + rows + lines[i + 2:]) + ("\n" if doc.endswith("\n") else "")
    raise ValueError("docstring has no numpy 'Parameters' section for the parameter table")
