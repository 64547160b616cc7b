"""``rotorjax params MODEL``: a model's parameters (name, unit, default, meaning) and presets."""

from __future__ import annotations

from ..models import get_model, model_names
from ._output import emit


def add_parser(sub) -> None:
    """Register ``params`` on the CLI's subparsers."""
    sp = sub.add_parser("params", help="list a model's parameters")
    sp.add_argument("model", nargs="?", help="model name (omitted: list the registered models)")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=run)


def run(args) -> int:
    """Print the parameters of the model's default preset and the list of presets."""
    if args.model is None:
        models = {name: get_model(name).description for name in model_names()}
        emit(args, {"models": models}, "\n".join(f"{n}: {d}" for n, d in models.items()))
        return 0
    spec = get_model(args.model)
    preset = spec.presets[spec.default_preset]
    rows = []
    for p in spec.parameters:
        default = preset.overrides.get(p.name, p.default)
        rows.append({"name": p.name, "unit": p.unit, "default": default, "meaning": p.meaning})
    presets = {name: pr.description for name, pr in spec.presets.items()}
    text = [f"{spec.name}: {spec.description}", f"default preset: {spec.default_preset}", ""]
    text.append(f"{'name':<12} {'unit':<8} {'default':>14}  meaning")
    for r in rows:
        text.append(f"{r['name']:<12} {r['unit']:<8} {r['default']:>14.6g}  {r['meaning']}")
    signals = list(spec.displacement_labels)
    text.append("")
    text.append(f"displacement signals (--x0, m): {', '.join(signals)}")
    options = spec.plant_options()
    if options:
        text.append("options (--set NAME=VALUE; the first is the default): "
                    + "; ".join(f"{k} = {' | '.join(v)}" for k, v in options.items()))
    if spec.observer_names:
        text.append(f"observer variants (--observer): {', '.join(spec.observer_names)}")
    text.append("")
    text.append("presets:")
    for name, desc in presets.items():
        text.append(f"  {name}: {desc}")
    emit(args, {"model": spec.name, "parameters": rows, "presets": presets, "displacement_signals": signals,
                "options": {k: list(v) for k, v in options.items()}, "observers": list(spec.observer_names)},
         "\n".join(text))
    return 0
