"""Argument helpers shared by the commands: the parser class, number, range, list and ``--set`` parsing.

Every function here raises :class:`ValueError` (or :class:`argparse.ArgumentTypeError`, which
argparse turns into a usage error) for bad input, so that :func:`rotorjax.cli.main` reports it
in one line.
"""

from __future__ import annotations

import argparse
import math
import os
import re

import numpy as np

OBSERVER_HELP = ("observer variant of the model's observer-based ADR (models that have one; `rotorjax params MODEL` "
                 "lists them; default: the preset's)")
X0_HELP = ("initial displacements in m, one per displacement signal of the model, comma-separated "
           "(`rotorjax params MODEL` lists the signals; the plant starts at rest there; default: the model's start)")


MAX_GRID_POINTS = 10_000_000
"""Largest number of points one ``START:STOP:N`` axis may have (``ROTORJAX_MAX_POINTS`` raises it)."""


def max_grid_points() -> int:
    """The grid-size limit: ``ROTORJAX_MAX_POINTS`` if set (a positive integer), else :data:`MAX_GRID_POINTS`."""
    text = os.environ.get("ROTORJAX_MAX_POINTS", "")
    if not text:
        return MAX_GRID_POINTS
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"ROTORJAX_MAX_POINTS must be a positive integer, got {text!r}") from None
    if n < 1:
        raise ValueError(f"ROTORJAX_MAX_POINTS must be a positive integer, got {text!r}")
    return n


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors raise :class:`ValueError` instead of exiting.

    Values that start with a minus sign and a digit or a point (``--omega -10:10:3``,
    ``--dt -1e-3``) are read as values, not options (no option of rotorjax starts with a
    digit), so the validation of the value says what is wrong with it. An option that takes
    one value given twice is an error (argparse would keep the last one silently)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")
        self._has_negative_number_optionals = []

    def error(self, message):
        """Raise ``ValueError(message)`` (argparse would print the usage and exit)."""
        raise ValueError(message)

    def parse_known_args(self, args=None, namespace=None):
        """As argparse, then refuse repeated single-value options (``--omega 1 --omega 2``)."""
        ns, extra = super().parse_known_args(args, namespace)
        _refuse_repeats(self, list(args) if args is not None else [])
        return ns, extra


def _single_value_options(parser) -> dict:
    single = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            continue
        if isinstance(action, (argparse._AppendAction, argparse._CountAction, argparse._HelpAction)):
            continue
        for opt in action.option_strings:
            single[opt] = action.dest
    return single


def _refuse_repeats(parser, argv) -> None:
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    if sub is not None:
        return  # the subcommand's own parser checks its options
    single = _single_value_options(parser)
    seen = {}
    for token in argv:
        if token == "--":
            break
        name = token.split("=", 1)[0] if token.startswith("--") else token
        if name in single:
            dest = single[name]
            if dest in seen:
                raise ValueError(f"option {name} given more than once ({seen[dest]} and {name})")
            seen[dest] = name


def finite_float(text: str) -> float:
    """argparse ``type=`` for a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def parse_range(text: str, what: str = "--omega") -> np.ndarray:
    """A grid axis: ``START:STOP:N`` -> N points from START to STOP (both ends, ascending), a comma
    list ``A,B,C`` -> those values (strictly ascending), a single number -> one point."""
    form = f"{what} must be a number, a list A,B,C or START:STOP:N, got {text!r}"
    if "," in text:
        try:
            values = np.asarray(parse_list(text, what), dtype=float)
        except ValueError:
            raise ValueError(form) from None
        if values.size > max_grid_points():
            raise ValueError(f"{what}: {values.size} points exceed the limit of {max_grid_points()} "
                             "(set ROTORJAX_MAX_POINTS to raise it)")
        if np.any(np.diff(values) <= 0):
            raise ValueError(f"{what} {text}: the values of a list must be strictly ascending")
        return values
    parts = text.split(":")
    try:
        if len(parts) == 1:
            values = np.array([float(parts[0])])
        elif len(parts) == 3:
            start, stop = float(parts[0]), float(parts[1])
            n = int(parts[2])
            if n < 1:
                raise ValueError(f"{what} {text}: empty grid (N must be >= 1)")
            if not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError(f"{what} {text}: values must be finite")
            limit = max_grid_points()
            if n > limit:
                raise ValueError(f"{what} {text}: {n} points exceed the limit of {limit} "
                                 "(set ROTORJAX_MAX_POINTS to raise it)")
            if n > 1 and not stop > start:
                raise ValueError(f"{what} {text}: reversed or empty range (STOP must be > START)")
            values = np.linspace(start, stop, n)
        else:
            raise ValueError(form)
    except ValueError as exc:
        if str(exc).startswith(what):
            raise
        raise ValueError(form) from None
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what} {text}: values must be finite")
    return values


def parse_values(text: str, what: str) -> list[float]:
    """Operating points: a comma list ``A,B,C`` (any order) or ``START:STOP:N`` (:func:`parse_range`)."""
    if ":" in text:
        return parse_range(text, what).tolist()
    return parse_list(text, what)


def parse_sets(items) -> dict:
    """``["m=10", "ci=60", "form=anisotropic"]`` -> ``{"m": 10.0, "ci": 60.0, "form": "anisotropic"}``;
    a name given twice is refused. A value that is not a number stays a string: the name of one of
    a plant's static options (:attr:`rotorjax.AbstractPlant.OPTIONS`), checked where the plant is
    built (:meth:`rotorjax.ModelSpec.make_plant`)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        name, _, value = item.partition("=")
        name = name.strip()
        if name in out:
            raise ValueError(f"--set {name} given more than once")
        try:
            v = float(value)
        except ValueError:
            if not value.strip().isidentifier():
                raise ValueError(f"--set {name}: not a number: {value!r}") from None
            out[name] = value.strip()
            continue
        if not math.isfinite(v):
            raise ValueError(f"--set {name}: must be finite, got {value!r}")
        out[name] = v
    return out


def parse_list(text: str, what: str) -> list[float]:
    """``"45,50"`` -> ``[45.0, 50.0]``: finite comma-separated numbers, at least one."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{what} expects comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} expects finite comma-separated numbers, got {text!r}")
    return values


def parse_names(text: str) -> tuple[str, ...]:
    """``"ci, dG"`` -> ``("ci", "dG")`` (``--param``); at least one name."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ValueError("--param: give at least one parameter")
    return names


def parse_scan(text: str):
    """``"dG=50:1e5:23"`` -> ``("dG", 23 geometrically spaced values)``; ``"dG=100,500,2500"`` ->
    ``("dG", those values)`` (each > 0, strictly ascending)."""
    name, eq, spec = text.partition("=")
    form = f"--scan expects NAME=START:STOP:N (geometric) or NAME=A,B,C, got {text!r}"
    if eq and "," in spec:
        try:
            values = parse_list(spec, "--scan")
        except ValueError:
            raise ValueError(form) from None
        if len(values) < 2 or min(values) <= 0 or any(b <= a for a, b in zip(values, values[1:])):
            raise ValueError(f"--scan needs at least two values > 0, strictly ascending, got {text!r}")
        if len(values) > max_grid_points():
            raise ValueError(f"--scan {text}: {len(values)} points exceed the limit of {max_grid_points()} "
                             "(set ROTORJAX_MAX_POINTS to raise it)")
        return name.strip(), values
    parts = spec.split(":")
    if not eq or len(parts) != 3:
        raise ValueError(form)
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(form) from None
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a < b and n >= 2):
        raise ValueError(f"--scan needs 0 < START < STOP and N >= 2, got {text!r}")
    limit = max_grid_points()
    if n > limit:
        raise ValueError(f"--scan {text}: {n} points exceed the limit of {limit} (set ROTORJAX_MAX_POINTS to raise it)")
    return name.strip(), np.geomspace(a, b, n).tolist()


SYSTEM_HELP = ("your own rotor system, a TOML file (rotor, AMBs, sensors, imbalances, damping, levitation, ADR, "
               "run; docs/system.md), in place of MODEL")
SAVE_SYSTEM_HELP = ("with --system: write the system this run used to FILE.toml (every value explicit, the rotor "
                    "inline; `--system FILE.toml` reproduces the run)")


def model_help() -> str:
    """Help text of the MODEL argument: the registered models with their one-line descriptions
    (those registered at start-up: the built-ins; a plugin's after its first lookup)."""
    from ..models import MODELS

    listed = "; ".join(f"{name}: {spec.description}" for name, spec in MODELS.items())
    return f"model name ({listed}; `rotorjax params` lists all, plugins included); or give --system FILE.toml"


def add_common(sp, model: bool = True) -> None:
    """The options of the model commands: ``MODEL`` (positional; optional with ``--system``),
    ``--system``, ``--save-system``, ``--preset``, ``--set``, ``--json``."""
    if model:
        sp.add_argument("model", nargs="?", metavar="MODEL", help=model_help())
        sp.add_argument("--system", metavar="FILE.toml", help=SYSTEM_HELP)
        sp.add_argument("--save-system", dest="save_system", metavar="FILE.toml", help=SAVE_SYSTEM_HELP)
    sp.add_argument("--preset", help="named parameter set (see `rotorjax params MODEL`)")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a plant parameter (SI units) or choose a plant option (e.g. form=anisotropic)")
    sp.add_argument("--json", action="store_true", help="print JSON")


def parse_uncertain(items) -> dict:
    """``["ci=U(40,80)", "phase=U(0,6.283)"]`` (``--uncertain``) -> ``{"ci": Distribution, ...}``
    (:func:`rotorjax.tuning.parse_distribution`: U(a,b), N(mu,sigma), LogU(a,b)); a name given
    twice is refused. Whether a name is a parameter of the model is checked where the loop is built."""
    from ..tuning._distributions import parse_distribution

    out = {}
    for item in items or []:
        name, eq, spec = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ValueError(f"--uncertain expects NAME=U(a,b), NAME=N(mu,sigma) or NAME=LogU(a,b), got {item!r}")
        if name in out:
            raise ValueError(f"--uncertain {name} given more than once")
        try:
            out[name] = parse_distribution(spec)
        except ValueError as exc:
            raise ValueError(f"--uncertain {name}: {exc}") from None
    return out
