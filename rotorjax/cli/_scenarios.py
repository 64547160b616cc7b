"""``rotorjax scenarios [MODEL]``: the named Chapter 6 scenarios."""

from __future__ import annotations

from .. import scenarios
from ._output import emit


def add_parser(sub) -> None:
    """Register ``scenarios`` on the CLI's subparsers."""
    sp = sub.add_parser("scenarios", help="list the named Chapter 6 scenarios")
    sp.add_argument("model", nargs="?")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=run)


def run(args) -> int:
    """Print name, model, thesis verdict and statement of each scenario (of one model, if given)."""
    items = [scenarios.get(n) for n in scenarios.names(args.model)]
    payload = [{"name": s.name, "model": s.model, "thesis_verdict": s.thesis_verdict, "statement": s.statement}
               for s in items]
    emit(args, {"scenarios": payload},
         "\n".join(f"{s.name:<8} {s.model:<10} {s.thesis_verdict:<9} {s.statement}" for s in items))
    return 0
