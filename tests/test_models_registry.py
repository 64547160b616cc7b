"""Models as plug-ins: registration through the public API and the ``rotorjax.models`` entry point.

References: the Jeffcott rotor's closed-form onset ``omega_n (1 + ce/ci)`` (Section 5.1) for a
registered model with other parameters; the import graph and the generic modules' source text
for the architecture rules (no cycles; no model names in generic code)."""

from __future__ import annotations

import ast
import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rotorjax
from rotorjax import ClosedLoop, ModelSpec, Preset, Scenario
from rotorjax.plants.jeffcott import JeffcottPlant

ROOT = pathlib.Path(rotorjax.__file__).parent

PLUGIN = textwrap.dedent('''
    import numpy as np
    from rotorjax import ModelSpec, Preset, Scenario
    from rotorjax.plants.jeffcott import JeffcottPlant

    C = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    SPEC = ModelSpec(
        name="plugjeff", plant_cls=JeffcottPlant,
        presets={"light": Preset("light", "a 5 kg Jeffcott rotor", {"m": 5.0, "ci": 40.0})},
        default_preset="light", CG=C, CH=C,
        scenarios=(Scenario("plug_adr", "plugjeff", "ADR on the light rotor", "stable",
                            params={"omega": 60.0}, controller="adr", dG=5000.0),),
        description="plug-in test model",
    )
''')


def _spec(name="light_jeffcott"):
    C = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    return ModelSpec(
        name=name, plant_cls=JeffcottPlant,
        presets={"light": Preset("light", "a 5 kg Jeffcott rotor", {"m": 5.0, "ci": 40.0})},
        default_preset="light", CG=C, CH=C,
        scenarios=(Scenario(f"{name}_adr", name, "ADR", "stable", params={"omega": 60.0},
                            controller="adr", dG=5000.0),),
    )


def test_registered_model_runs_like_a_builtin():
    spec = rotorjax.register_model(_spec())
    try:
        assert "light_jeffcott" in rotorjax.model_names()
        plant = rotorjax.get_model("light_jeffcott").make_plant()
        # independent: closed-form onset of the Jeffcott rotor with m = 5 kg, ci = 40 N s/m
        wn = np.sqrt(-(float(plant.Kx) + float(plant.Ki) * -1000.0) / 5.0)
        closed = wn * (1.0 + (-float(plant.Ki) * -5.0) / 40.0)
        onset = rotorjax.onset_speeds(ClosedLoop(plant), np.linspace(1.0, 200.0, 41)).speeds
        assert np.allclose(onset, [closed], rtol=1e-8)
        loop = rotorjax.scenarios.get("light_jeffcott_adr").build()
        assert float(rotorjax.get_param(loop, "m")) == 5.0 and float(rotorjax.get_param(loop, "dG")) == 5000.0
        with pytest.raises(ValueError, match="already registered"):
            rotorjax.register_model(spec)
    finally:
        rotorjax.unregister_model("light_jeffcott")
    with pytest.raises(ValueError, match="unknown model"):
        rotorjax.get_model("light_jeffcott")
    with pytest.raises(ValueError, match="unknown scenario"):
        rotorjax.scenarios.get("light_jeffcott_adr")


def test_import_starts_no_jax_backend():
    """Importing rotorjax must leave JAX's backend unstarted (jax.distributed and the CPU-core
    device count must be set before it starts)."""
    code = ("import rotorjax\nfrom jax._src import xla_bridge\n"
            "assert not xla_bridge.backends_are_initialized()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


def test_registration_errors():
    with pytest.raises(ValueError, match="ModelSpec"):
        rotorjax.register_model("jeffcott")
    bad = Scenario("fig6.3", "clash", "a name owned by jeffcott", "stable")
    C = np.zeros((2, 4))
    with pytest.raises(ValueError, match="already defined by model 'jeffcott'"):
        rotorjax.register_model(ModelSpec(name="clash", plant_cls=JeffcottPlant, presets={"p": Preset("p", "")},
                                          default_preset="p", CG=C, CH=C, scenarios=(bad,)))
    with pytest.raises(ValueError, match="default preset"):
        ModelSpec(name="x", plant_cls=JeffcottPlant, presets={}, default_preset="p", CG=C, CH=C)
    with pytest.raises(ValueError, match="AbstractPlant subclass"):
        ModelSpec(name="x", plant_cls=dict, presets={"p": Preset("p", "")}, default_preset="p", CG=C, CH=C)


@pytest.fixture
def plugin_path(tmp_path):
    """A small installed package: a module and its dist-info with a ``rotorjax.models`` entry point."""
    (tmp_path / "rjplugin").mkdir()
    (tmp_path / "rjplugin" / "__init__.py").write_text(PLUGIN)
    info = tmp_path / "rjplugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: rjplugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rotorjax.models]\nplugjeff = rjplugin:SPEC\n")
    return tmp_path


def _cli(args, path):
    env = dict(os.environ, PYTHONPATH=str(path) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               JAX_PLATFORMS="cpu")
    return subprocess.run([sys.executable, "-m", "rotorjax", *args], capture_output=True, text=True, env=env,
                          timeout=600)


def test_cli_finds_entry_point_models(plugin_path):
    out = _cli(["params", "plugjeff", "--json"], plugin_path)
    assert out.returncode == 0, out.stderr
    params = {p["name"]: p["default"] for p in json.loads(out.stdout)["parameters"]}
    assert params["m"] == 5.0 and params["ci"] == 40.0  # the plug-in's preset
    out = _cli(["params"], plugin_path)
    assert out.returncode == 0 and "plugjeff: plug-in test model" in out.stdout
    out = _cli(["stability", "plugjeff", "--omega", "1:200:41", "--json"], plugin_path)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    plant = JeffcottPlant(m=5.0, ci=40.0)
    closed = float(plant.onset_speed_closed_form())  # independent closed form, Section 5.1
    assert np.allclose(data["onset_speeds"], [closed], rtol=1e-8)
    out = _cli(["scenarios", "plugjeff"], plugin_path)
    assert out.returncode == 0 and "plug_adr" in out.stdout
    out = _cli(["params", "nosuchmodel"], plugin_path)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "unknown model" in out.stderr


GENERIC = ["loop.py", "simulate.py", "metrics.py", "sweep.py", "analysis.py", "etd.py", "sampled.py", "_solution.py", "params.py",
           "tuning", "reproduce", "cli"]
MODEL_WORDS = re.compile(r"jeffcott|flexhub|flexshaft|Jeffcott|FlexHub|FlexShaft")


def _code_without_docstrings(path: pathlib.Path) -> str:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
            body[0].value.value = ""
    return ast.unparse(tree)


@pytest.mark.parametrize("name", GENERIC)
def test_generic_code_names_no_model(name):
    p = ROOT / name
    files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
    hits = [f"{f.relative_to(ROOT)}: {m.group(0)}" for f in files for m in MODEL_WORDS.finditer(_code_without_docstrings(f))]
    assert not hits, hits


def _module_imports():
    graph = {}
    for f in ROOT.rglob("*.py"):
        mod = ".".join(("rotorjax",) + f.relative_to(ROOT).with_suffix("").parts)
        mod = mod.removesuffix(".__init__")
        pkg = mod if f.name == "__init__.py" else mod.rsplit(".", 1)[0]
        deps = set()
        for node in ast.parse(f.read_text()).body:  # module level only: what runs at import
            if isinstance(node, ast.ImportFrom) and node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                deps.add(target)
                deps.update(f"{target}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("rotorjax"))
        graph[mod] = deps
    return {m: {d for d in ds if d in graph and d != m} for m, ds in graph.items()}


def test_import_graph_has_no_cycle():
    graph = _module_imports()
    # a package importing its own submodules (re-exports) is not a cycle; submodules importing siblings is fine
    state, cycle = {}, []

    def visit(m, stack):
        state[m] = 1
        for d in graph[m]:
            if d.startswith(m + "."):
                continue  # the package's own submodule
            if state.get(d) == 1 and not m.startswith(d + "."):
                cycle.append(stack + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycle, cycle[:3]
