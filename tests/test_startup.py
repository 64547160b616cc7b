"""Start-up of the command line and of ``import rotorjax``: what imports JAX and what does not.

References: the plant classes themselves (their ``PARAMETERS`` and ``displacement_labels``, read
after importing them, i.e. with JAX) for what ``rotorjax params`` prints from the JAX-free
tables; the scenario objects of the Python API for ``rotorjax scenarios``; the names the
package exported when it imported everything eagerly (listed below) for the lazy namespace.
Structural checks (which modules a process imported), no wall times."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import rotorjax
from rotorjax import ModelSpec, Preset
from rotorjax.cli import main

HEAVY = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "optax", "jaxtyping", "scipy", "matplotlib")

# every public name of rotorjax/__init__.py when it imported its submodules eagerly
EXPORTED = (
    "scenarios MU0 AMBCoil amb_force linear_force linearise OnsetResult SPRReport closed_loop_matrices eigenvalues "
    "max_real_part onset_speeds spr_check transmission_zeros floquet_exponents floquet_growth_rate "
    "floquet_multipliers monodromy_matrices ADR ADRState AbstractController AbstractGuard NoControl "
    "ObservedADR Parallel Projection ReducedOrderObserver SigmaModification StateFeedback min_energy_mirror_design mirror_design "
    "mirror_unstable_poles phi_d place_poles ClosedLoop AMPLITUDE_FLOOR GROWTH_TOL Metrics SteadySettling "
    "compute_metrics smooth_growth_rate steady_state_settling MODELS ModelSpec Preset Scenario fe_rotor_model "
    "get_model model_names register_model unregister_model RotorSystem load_system save_system get_param "
    "parameter_names set_params AbstractPlant AbstractSpeedProfile HarmonicForce Retainer RunUp SpeedRamp "
    "SpeedTable TouchdownReport touchdown_from_solution touchdown_report "
    "FlexHubPlant FlexShaftPlant JeffcottPlant ParamSpec SimulationResult SolverSettings default_initial_state "
    "simulate AbstractIntegrator Solution ETDRK4 ETDResult Sampled to_statespace grid_points run_points sweep "
    "reproduce tuning sensitivity tune __version__ UnbalanceResponse critical_speeds unbalance_response "
    "SensitivityMargins sensitivity_margins CAPABILITIES HasCoils HasImbalance HasLevitationCommand HasLevitationLoop "
    "HasNegativeStiffness HasRetainerStations HasSpeedProfile HasStateGuess HasTouchdownBearing capabilities "
    "AbstractSynchronousRejection CurrentNotch UnbalanceCompensation UnbalanceForceRejection LQG lqg HInf hinf AbstractLinearController synchronous_amplitude "
    "CAMPBELL_CASES closed_loop_campbell frozen_gain_feedback IdentificationResult Records identify load_records"
).split()

MODELS = ("jeffcott", "flexhub", "flexshaft")

_CLI_WITHOUT_JAX = f"""
import contextlib, io, json, sys
from rotorjax.cli import build_parser, main
heavy = {HEAVY!r}
commands = sorted(build_parser()._subparsers._group_actions[0].choices)
out = {{"commands": commands}}
for argv in [["--help"], ["--version"], ["params"], ["scenarios"]] + [[c, "--help"] for c in commands] + [
        [cmd, m] + j for cmd in ("params", "scenarios") for m in {MODELS!r} for j in ([], ["--json"])]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    out[" ".join(argv)] = {{"code": code, "stdout": buf.getvalue(),
                           "heavy": sorted(m for m in sys.modules if m.split(".")[0] in heavy)}}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def cli_runs():
    """The command line's help, version, params and scenarios, run in one fresh process."""
    out = subprocess.run([sys.executable, "-c", _CLI_WITHOUT_JAX], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_help_params_and_scenarios_import_no_jax(cli_runs):
    commands = cli_runs.pop("commands")
    assert {"params", "scenarios", "simulate", "sweep", "tune", "campbell", "modes"} <= set(commands)
    for argv, run in cli_runs.items():
        assert run["code"] == 0, argv
        assert run["heavy"] == [], (argv, run["heavy"])
    assert cli_runs["--version"]["stdout"].strip() == f"rotorjax {rotorjax.__version__}"
    for c in commands:
        assert f"usage: rotorjax {c}" in cli_runs[f"{c} --help"]["stdout"]


def _json_number(v):
    """A default as the CLI's JSON writes it: ``null`` for inf (a limit switched off) or NaN."""
    return v if math.isfinite(v) else None


@pytest.mark.parametrize("name", MODELS)
def test_params_lists_the_plant_classes_tables(cli_runs, name):
    """``params MODEL --json`` without JAX equals the table read from the imported plant class."""
    spec = rotorjax.get_model(name)
    cls = spec.plant_cls  # imports the plant module (and JAX)
    preset = spec.presets[spec.default_preset]
    expected = {
        "model": name,
        "parameters": [{"name": p.name, "unit": p.unit, "default": _json_number(preset.overrides.get(p.name, p.default)),
                        "meaning": p.meaning} for p in cls.PARAMETERS],
        "presets": {k: p.description for k, p in spec.presets.items()},
        "displacement_signals": list(cls.displacement_labels),
        "options": {k: list(v) for k, v in cls.OPTIONS.items()},
        "observers": list(spec.observer_names),
    }
    assert json.loads(cli_runs[f"params {name} --json"]["stdout"]) == expected
    for option, values in cls.OPTIONS.items():  # the first choice listed is the plant's own default
        assert cls.__dataclass_fields__[option].default == values[0], option


_CHANGED_ROWS = """
import contextlib, dataclasses, importlib, io, json, sys
rows = {rows!r}
for name, pname in rows.items():  # one row of each table changed before any plant module is imported
    table = importlib.import_module(f"rotorjax.plants._{{name}}_table")
    table.PARAMETERS = tuple(dataclasses.replace(p, default=p.default * 1.5 + 1.0, meaning="changed row")
                             if p.name == pname else p for p in table.PARAMETERS)
assert not any(m.startswith(("rotorjax.models", "rotorjax.cli")) for m in sys.modules)
import rotorjax
from rotorjax.cli import main
out = {{}}
for name, pname in rows.items():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(["params", name, "--json"])
    row = next(r for r in json.loads(buf.getvalue())["parameters"] if r["name"] == pname)
    spec = rotorjax.get_model(name)
    cls = spec.plant_cls
    out[name] = {{"cli": row["default"], "meaning": row["meaning"], "field": cls.__dataclass_fields__[pname].default,
                 "built": float(getattr(spec.make_plant(), pname)), "doc": cls.__doc__}}
print(json.dumps(out))
"""


def test_one_table_gives_defaults_params_and_docs():
    """Each plant parameter is written once, in its model's table: a changed row (in a fresh
    process, before the plant modules are imported) changes the plant class's field default, the
    built plant, ``rotorjax params MODEL --json`` and the class docstring alike."""
    rows = {}
    for name in MODELS:  # a row the default preset leaves at the table's default
        spec = rotorjax.get_model(name)
        overrides = spec.presets[spec.default_preset].overrides
        rows[name] = next(p.name for p in spec.parameters if p.name not in overrides and math.isfinite(p.default))
    out = subprocess.run([sys.executable, "-c", _CHANGED_ROWS.format(rows=rows)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    for name, got in json.loads(out.stdout).items():
        row = next(p for p in rotorjax.get_model(name).parameters if p.name == rows[name])
        changed = row.default * 1.5 + 1.0
        assert got["cli"] == got["field"] == got["built"] == changed, (name, got)
        assert got["meaning"] == "changed row" and f"{row.name} : changed row [{row.unit}]" in got["doc"], name


@pytest.mark.parametrize("name", MODELS)
def test_plant_docstrings_list_the_table_once(name):
    """The class docstring's source lists no parameter of the table (no second copy); the
    docstring ``help()`` shows lists every row once, with its unit and meaning."""
    import ast
    import inspect

    cls = rotorjax.get_model(name).plant_cls
    tree = ast.parse(inspect.getsource(sys.modules[cls.__module__]))
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls.__name__)
    literal = ast.get_docstring(node).splitlines()
    for p in cls.PARAMETERS:
        assert not any(line.startswith(f"{p.name} :") for line in literal), p.name
        shown = [line for line in cls.__doc__.splitlines() if line.strip().startswith(f"{p.name} :")]
        assert len(shown) == 1 and f"{p.meaning} [{p.unit}]" in shown[0], (p.name, shown)


def test_api_page_renders_the_tables(monkeypatch):
    """The API page's parameter tables (docs/hooks.py) are the registered models' tables: every
    row is rendered, and a changed row changes the page."""
    import dataclasses
    import importlib.util
    import pathlib
    import types

    root = pathlib.Path(__file__).resolve().parents[1]
    assert "<!-- parameter-tables -->" in (root / "docs" / "api" / "plants.md").read_text(encoding="utf-8")
    pytest.importorskip("griffe")
    loader = importlib.util.spec_from_file_location("docs_hooks", root / "docs" / "hooks.py")
    hooks = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(hooks)
    page = hooks._parameter_tables()
    for name in MODELS:
        for p in rotorjax.get_model(name).parameters:
            assert f"| `{p.name}` | {p.unit} |" in page and p.meaning.replace("|", "\\|") in page, (name, p.name)
    spec = rotorjax.get_model(MODELS[0])
    row = dataclasses.replace(spec.parameters[0], meaning="changed row")
    changed = types.SimpleNamespace(default_preset=spec.default_preset, parameters=(row,) + spec.parameters[1:])
    monkeypatch.setattr("rotorjax.models.get_model", lambda name: changed if name == spec.name else
                        rotorjax.get_model(name))
    assert f"| `{row.name}` | {row.unit} |" in hooks._parameter_tables() and "changed row" in hooks._parameter_tables()


def test_params_text_is_the_same_without_and_with_jax(cli_runs, capsys):
    """The text of ``params``/``scenarios`` in the fresh process equals this process', where the
    plant classes are imported."""
    for name in MODELS:
        rotorjax.get_model(name).plant_cls
        for cmd in ("params", "scenarios"):
            assert main([cmd, name]) == 0
            assert capsys.readouterr().out == cli_runs[f"{cmd} {name}"]["stdout"]


@pytest.mark.parametrize("name", MODELS)
def test_scenarios_lists_the_models_scenarios(cli_runs, name):
    expected = [{"name": s.name, "model": s.model, "thesis_verdict": s.thesis_verdict, "statement": s.statement}
                for s in rotorjax.get_model(name).scenarios]
    assert json.loads(cli_runs[f"scenarios {name} --json"]["stdout"]) == {"scenarios": expected}


def test_every_name_of_the_eager_namespace_imports():
    for name in EXPORTED:
        namespace = {}
        exec(f"from rotorjax import {name}", namespace)
        assert namespace[name] is getattr(rotorjax, name)
    assert set(rotorjax.__all__) == set(EXPORTED) - {"__version__"}
    assert rotorjax.scenarios.__name__ == "rotorjax.scenarios" and callable(rotorjax.tune)
    assert rotorjax.sweep.__module__ == "rotorjax.sweep" and rotorjax.simulate.__module__ == "rotorjax.simulate"


def test_fresh_import():
    """In a fresh process: ``import rotorjax`` imports no JAX; float64 is on when a submodule is
    imported directly (not through the package namespace)."""
    code = f"""
import sys
import rotorjax
assert not any(m.split(".")[0] in {HEAVY!r} for m in sys.modules), "import rotorjax imported JAX"
from rotorjax.plants.jeffcott import JeffcottPlant
import jax.numpy as jnp
assert jnp.ones(1).dtype == jnp.float64 and JeffcottPlant().n_states == 4
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


def test_x64_when_jax_was_imported_first():
    """``import jax`` before ``import rotorjax``: float64 is switched on by ``jax.config``."""
    code = "import jax\nimport rotorjax\nimport jax.numpy as jnp\nassert jnp.ones(1).dtype == jnp.float64"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


def test_shadowed_names_can_be_assigned(monkeypatch):
    """``rotorjax.sweep`` may be replaced (a test's monkeypatch); the submodule never replaces it
    (the import system sets the package attribute to the submodule when it first imports it)."""
    real = rotorjax.sweep
    for name in ("sweep", "simulate"):
        setattr(rotorjax, name, sys.modules[f"rotorjax.{name}"])  # what the import system does
        assert callable(getattr(rotorjax, name)) and getattr(rotorjax, name).__module__ == f"rotorjax.{name}"
    monkeypatch.setattr(rotorjax, "sweep", len)
    assert rotorjax.sweep is len
    monkeypatch.undo()
    assert rotorjax.sweep is real and callable(real)


def test_model_spec_with_an_import_path():
    from rotorjax.plants._jeffcott_table import DISPLACEMENT_LABELS, PARAMETERS

    C = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    common = dict(presets={"p": Preset("p", "", {"m": 5.0})}, default_preset="p", CG=C, CH=C)
    spec = ModelSpec("lazy_jeffcott", "rotorjax.plants.jeffcott:JeffcottPlant", parameters=PARAMETERS,
                     displacement_labels=DISPLACEMENT_LABELS, **common)
    assert spec.parameter_names()[0] == "m" and spec.displacement_labels == ("x", "y")
    assert spec.plant_cls is rotorjax.JeffcottPlant and float(spec.make_plant().m) == 5.0
    with pytest.raises(ValueError, match="needs parameters and displacement_labels"):
        ModelSpec("x", "rotorjax.plants.jeffcott:JeffcottPlant", **common)
    with pytest.raises(ValueError, match="import path"):
        ModelSpec("x", "rotorjax.plants.jeffcott.JeffcottPlant", parameters=PARAMETERS,
                  displacement_labels=DISPLACEMENT_LABELS, **common)
    wrong = ModelSpec("x", "rotorjax.plants.jeffcott:JeffcottPlant", parameters=PARAMETERS[:-1],
                      displacement_labels=DISPLACEMENT_LABELS, **common)
    with pytest.raises(ValueError, match="parameters differ from JeffcottPlant.PARAMETERS"):
        wrong.plant_cls
    with pytest.raises(ValueError, match="displacement_labels differ"):
        ModelSpec("x", rotorjax.JeffcottPlant, displacement_labels=("a", "b"), **common)


_CLI_MODULES = """
import contextlib, io, json, sys
from rotorjax.cli import main
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    code = main(sys.argv[1:])
print(json.dumps({"code": code, "payload": json.loads(buf.getvalue()),
                  "solvers": sorted(m for m in sys.modules if m.split(".")[0] in ("diffrax", "optimistix", "lineax"))}))
"""


def test_a_stored_simulate_program_runs_without_diffrax(tmp_path):
    """``rotorjax simulate`` run twice with the cache on (as a user's runs): the first traces the
    adaptive run (diffrax) and stores its program; the second calls the stored program and
    imports neither diffrax nor optimistix nor lineax, and prints what the first printed."""
    env = {k: v for k, v in os.environ.items() if k not in ("ROTORJAX_NO_CACHE", "EQX_ON_ERROR")}
    env["ROTORJAX_CACHE_DIR"] = str(tmp_path)
    argv = ["simulate", "jeffcott", "--scenario", "fig6.3", "--t-end", "0.3", "--allow-short", "--json"]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", _CLI_MODULES, *argv], capture_output=True, text=True, env=env,
                             cwd=root, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        runs.append(json.loads(out.stdout))
    first, second = runs
    assert first["code"] == second["code"] == 0
    assert "diffrax" in first["solvers"]  # traced: the check below would see diffrax
    assert len(list((tmp_path / "programs").glob("*.rjp"))) == 1
    assert second["solvers"] == []
    assert second["payload"] == first["payload"]


_AS_A_SCRIPT = """
import atexit, sys
class Teardown:  # its __del__ runs where Python frees the modules at exit
    def __del__(self):
        sys.stderr.write("teardown ran\\n")
held = Teardown()
atexit.register(lambda: sys.stderr.write("atexit ran\\n"))
sys.argv = ["rotorjax", *sys.argv[1:]]
from rotorjax.cli._entry import run
run()
"""
_AS_BEFORE = "import sys\nfrom rotorjax.cli import main\nsys.argv = ['rotorjax', *sys.argv[1:]]\nsys.exit(main())"


def _process(code: str, argv, env=None):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=root, env=env,
                          timeout=600)


@pytest.mark.parametrize("argv", [["params", "jeffcott", "--json"], ["--version"], ["simulate", "nosuch"],
                                  ["sweep"], []])
def test_the_script_exits_with_the_status_and_output_of_main(argv):
    """The ``rotorjax`` script ends the process without Python's teardown (no ``__del__`` of a
    module's object runs) after the ``atexit`` handlers; its exit status, stdout and stderr are
    those of ``sys.exit(main())`` (success, ``--version``'s SystemExit, usage errors)."""
    fast, before = _process(_AS_A_SCRIPT, argv), _process(_AS_BEFORE, argv)
    assert fast.returncode == before.returncode
    assert fast.stdout == before.stdout
    assert fast.stderr == before.stderr + "atexit ran\n"  # and no "teardown ran"


def test_a_simulate_printed_into_a_file_by_the_script(tmp_path):
    """``python -m rotorjax simulate ... --json > FILE`` (stdout block-buffered into a file) writes
    the whole JSON, exit status 0, as ``sys.exit(main())`` in a process that traced the run and
    stored its program; the ``--plot`` PNG is written whole (its last chunk, IEND, in place)."""
    env = {k: v for k, v in os.environ.items() if k not in ("ROTORJAX_NO_CACHE", "EQX_ON_ERROR")}
    env["ROTORJAX_CACHE_DIR"] = str(tmp_path / "cache")
    argv = ["simulate", "jeffcott", "--scenario", "fig6.3", "--t-end", "0.3", "--allow-short", "--json"]
    before = _process(_AS_BEFORE, argv, env)
    assert before.returncode == 0, before.stderr[-2000:]
    png = tmp_path / "run.png"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(tmp_path / "out.json", "w") as out:
        fast = subprocess.run([sys.executable, "-m", "rotorjax", *argv, "--plot", str(png)], stdout=out,
                              stderr=subprocess.PIPE, text=True, cwd=root, env=env, timeout=600)
    assert fast.returncode == 0, fast.stderr[-2000:]
    assert json.loads((tmp_path / "out.json").read_text()) == json.loads(before.stdout)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-12:] == b"\x00\x00\x00\x00IEND\xaeB`\x82"


def test_a_profiled_command_keeps_its_profile(tmp_path):
    """Under ``python -m cProfile -o FILE -m rotorjax ...`` the process exits as usual, so that the
    profiler writes its file after the command."""
    prof = tmp_path / "p.prof"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "rotorjax", "--version"],
                         capture_output=True, text=True, cwd=root, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == f"rotorjax {rotorjax.__version__}"
    assert prof.stat().st_size > 0
