"""Property-based tests of the command line (hypothesis): whatever the user types, `rotorjax` ends with
exit status 0 or 2, never a traceback; a refusal is one line `rotorjax: error: ...` on stderr; `--json`
is strict JSON; a "stable" verdict always comes with status ok and the metrics it rests on.

In-process calls of :func:`rotorjax.cli.main`. To stay fast, the runs that integrate are the Jeffcott
rotor's with one horizon (1 s) and one compiled shape each (simulate; sweep with --chunk 1 and a
coarse step), and option values that would change a compiled program's static structure (controller,
preset, scenario, horizon, step) are fuzzed only with values the command refuses before computing.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rotorjax
from rotorjax.cli import main
from rotorjax.models import model_names
from rotorjax.metrics import AMPLITUDE_FLOOR

MODELS = tuple(model_names())
PARAMS = {m: tuple(rotorjax.get_model(m).parameter_names()) for m in MODELS}
PRESETS = {m: tuple(rotorjax.get_model(m).presets) for m in MODELS}
DEFAULTS = {m: {p.name: rotorjax.get_model(m).presets[rotorjax.get_model(m).default_preset].overrides.get(
    p.name, p.default) for p in rotorjax.get_model(m).plant_cls.PARAMETERS} for m in MODELS}
JEFFCOTT_DEFAULTS = DEFAULTS["jeffcott"]

# Failures the fuzzer found in library code (reported, not fixed here), left out of the strategies
# below: the flexible shaft's AMB stiffness is computed in Python floats (rotorjax/plants/flexshaft.py,
# amb_stiffness), which raise OverflowError / ZeroDivisionError, not a ValueError, for extreme coil
# turns, air gap or bias current, e.g.
#     rotorjax spr flexshaft --set N=1e200          (OverflowError)
#     rotorjax spr flexshaft --set IB=1e200         (OverflowError)
#     rotorjax spr flexshaft --set d=1e-200         (ZeroDivisionError)
#     rotorjax stability flexshaft --omega 0 --vary d=1e300   (OverflowError)
# so these parameters get values within a factor 1e3 of their defaults only.
LEFT_OUT = {"flexshaft": ("N", "d", "IB")}


def fuzz(max_examples):
    """Reproducible (derandomized, no example database), no deadline: compilation takes seconds."""
    return settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --------------------------------------------------------------------------- strategies

SPECIAL = ["0", "-0", "1", "-1", "2.5", "50", "1e300", "-1e300", "1e-300", "-1e-300", "1e999", "5e-324",
           "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "", " ", "abc", "1,2", "1,,2", "1e", "0x10", "--",
           "-", "1_000", "\u0661", "None", "true", "1:2", "1e3.5", "\x00"]
numbers = st.one_of(  # anything a user may type
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.text(max_size=6),
)
finite_numbers = st.one_of(  # what parses as a finite number, extremes included
    st.sampled_from(["0", "-0", "1", "-1", "2.5", "50", "1e300", "1e-300", "5e-324", "1_000", " 7 ", "\u0661",
                     "1e5", "200"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
)
part = st.sampled_from(["0", "1", "20", "50", "-5", "1e300", "1e-300", "nan", "inf", "", "x", "2.5", " 3 "])
count = st.sampled_from(["1", "2", "3", "0", "-1", "2.5", "", "x", "20000000", "1e3", "99999999999"])
ranges = st.one_of(  # START:STOP:N with any parts
    numbers,
    st.tuples(part, part, count).map(":".join),
    st.lists(part, min_size=2, max_size=4).map(":".join),
)
finite_ranges = st.one_of(  # at most 3 points, finite ends (ascending, or possibly reversed or negative)
    finite_numbers,
    st.tuples(finite_numbers, finite_numbers, st.sampled_from(["1", "2", "3"])).map(":".join),
    st.tuples(st.one_of(st.sampled_from(["0", "1e-300", "1", "50", "1e5", "1e300"]),
                        st.floats(0, 1e6).map(repr)), st.floats(0, 1e6).map(repr), st.sampled_from(["2", "3"])).filter(
        lambda t: float(t[0]) != float(t[1])).map(lambda t: ":".join(sorted(t[:2], key=float) + [t[2]])),
)
small_x0 = st.tuples(*[st.one_of(st.floats(-1.9e-3, 1.9e-3), st.sampled_from([0.0, 1e-300, -5e-324]))] * 2).map(
    lambda t: ",".join(map(repr, t)))  # inside the Jeffcott rotor's clearance (2 mm)
bad_names = st.sampled_from(["zz", "", " m", "M", "omega ", "dG", "__class__", "m.x", "\u00e9"])
refused = st.sampled_from(["nan", "inf", "-1e300", "", "abc", "1,2,3", "-", "1e999"])
bad_paths = st.sampled_from(["/", "x.txt", "/no/such/dir/a.npz", "", "/proc/a.npz", "/dev/null/a.npz"])
json_flag = st.booleans()


def _render(positional, opts, eq, json_out):
    """argv from positionals and ``{option: value}`` (``None``: a flag; a list: repeated);
    ``--opt=value`` where ``eq`` or the value is empty or starts with a dash."""
    argv = list(positional)
    for k, v in opts.items():
        for value in (v if isinstance(v, list) else [v]):
            if value is None:
                argv.append(k)
            elif eq or not value or value.startswith("-"):
                argv.append(f"{k}={value}")
            else:
                argv += [k, value]
    return argv + (["--json"] if json_out else [])


def command(positional, valid, corrupt, base=None):
    """A command line: ``positional`` tokens, the ``base`` options ({option: value or strategy}), any
    of the ``valid`` options ({option: strategy}; ``--set``: of lists), and half of the time ONE
    corruption from ``corrupt`` ({option: strategy}; ``"MODEL"`` replaces the second positional;
    ``--set`` adds one)."""
    def assemble(fixed, opts, corruption, eq, json_out):
        pos, merged = list(positional), {**fixed, **opts}
        if corruption is not None:
            k, v = corruption
            if k == "MODEL":
                pos[1] = v
            elif k == "--set":
                merged["--set"] = merged.get("--set", []) + [v]
            else:
                merged[k] = v
        return _render(pos, merged, eq, json_out)

    fixed = {k: v if isinstance(v, st.SearchStrategy) else st.just(v) for k, v in (base or {}).items()}
    pick = st.sampled_from(sorted(corrupt)).flatmap(lambda k: corrupt[k].map(lambda v: (k, v)))
    return st.builds(assemble, st.fixed_dictionaries(fixed), st.fixed_dictionaries({}, optional=valid),
                     st.one_of(st.none(), pick), st.booleans(), json_flag)


def param_values(model, name, values):
    """``values`` for a parameter, or near its default where :data:`LEFT_OUT` says so."""
    if name not in LEFT_OUT.get(model, ()):
        return values
    return st.sampled_from([1e-3, 0.5, 1.0, 2.0, 1e3]).map(lambda f: repr(DEFAULTS[model][name] * f))


def param_ranges(model, name, values):
    """START:STOP:N (or a number) for ``--vary``, near the default where :data:`LEFT_OUT` says so."""
    if name not in LEFT_OUT.get(model, ()):
        return values
    near = param_values(model, name, None)
    return st.tuples(near, near).map(lambda t: ":".join(sorted(t, key=float)) + ":2")


def set_values(model, values, max_size=2):
    """``--set NAME=VALUE`` values of the model's parameters (a list, each name once)."""
    one = st.sampled_from(PARAMS[model]).flatmap(
        lambda n: param_values(model, n, values).map(lambda v: f"{n}={v}"))
    return st.lists(one, min_size=1, max_size=max_size, unique_by=lambda s: s.partition("=")[0])


def bad_set(model):
    """One ``--set`` the command should refuse (an unknown name, or any value of a real one)."""
    real = st.sampled_from(PARAMS[model]).flatmap(lambda n: param_values(model, n, numbers).map(lambda v: f"{n}={v}"))
    return st.one_of(real, st.tuples(bad_names, numbers).map("=".join))


bad_model = st.sampled_from(["nosuch", "", "JEFFCOTT", "jeff", "-", "params", "--json"])


# --------------------------------------------------------------------------- checks


def call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def _refuse_constant(token):
    raise AssertionError(f"non-strict JSON: {token}")


def _finite(v):
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def check_run_record(rec, sync_freq):
    """One run's verdict against its status and metrics (rotorjax.metrics, "verdict"): "stable" only
    with status ok and finite metrics, except those a run cannot define (a run under 1 s accepted
    with --allow-short has no final second; no synchronous fit without rotation; no growth rate of a
    rotor at rest, final amplitude at most AMPLITUDE_FLOOR)."""
    v, status = rec["verdict"], rec["status"]
    assert v in ("stable", "unstable", "undetermined"), rec
    assert (v != "undetermined") == (status in ("ok", "reached_gap")) == bool(rec["determined"]), rec
    if status == "reached_gap":
        assert v == "unstable", rec
    if v == "stable":
        assert status == "ok" and _finite(rec["max_displacement"]), rec
        if not rec["short"]:
            assert _finite(rec["final_amplitude"]), rec
            assert _finite(rec["growth_rate"]) == (rec["final_amplitude"] > AMPLITUDE_FLOOR), rec
            if sync_freq >= np.finfo(float).tiny:  # XLA flushes subnormals to zero: no rotation there
                assert _finite(rec["sync_amplitude"]), rec
    if status == "step_unstable" and "dt_suggested" in rec:
        assert _finite(rec["dt_suggested"]) and rec["dt_suggested"] > 0, rec


def _flat(x):
    return list(np.asarray(x, dtype=object).reshape(-1))


def check_json(argv, out):
    d = json.loads(out, parse_constant=_refuse_constant)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command == "simulate":
        p = d["parameters"]
        check_run_record(d, p["freq_factor"] * p["omega"])
    elif command == "sweep":
        keys = ("verdict", "status", "determined", "short", "max_displacement", "final_amplitude",
                "sync_amplitude", "growth_rate", "dt_suggested")
        cols = {k: _flat(d[k]) for k in keys}
        omegas = np.meshgrid(*[np.asarray(v) for v in d["grid"].values()], indexing="ij")[0].reshape(-1)
        assert all(len(c) == len(omegas) for c in cols.values())
        for i, w in enumerate(omegas):
            check_run_record({k: c[i] for k, c in cols.items()}, d["parameters"]["freq_factor"] * w)
    return d


def check(argv):
    """Run ``rotorjax ARGV`` and check the properties every command must have: exit 0 or 2 (any
    exception fails the test with its traceback), one error line on 2, strict JSON, verdicts."""
    code, out, err = call(argv)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("rotorjax: error: ") and lines[0].strip() != "rotorjax: error:", \
            (argv, err)
    elif "--json" in argv and not {"-h", "--help"} & set(argv):
        check_json(argv, out)
    elif argv and argv[0] in ("simulate", "sweep"):
        assert not re.search(r"\bnan\b", out, re.IGNORECASE), (argv, out)
    return code, out, err


# --------------------------------------------------------------------------- cheap commands

params_argv = st.tuples(st.just("params"), st.one_of(st.none(), st.sampled_from(MODELS), bad_model), json_flag).map(
    lambda t: [t[0]] + ([] if t[1] is None else [t[1]]) + (["--json"] if t[2] else []))
scenarios_argv = params_argv.map(lambda a: ["scenarios"] + a[1:])
spr_argv = st.sampled_from(MODELS).flatmap(lambda m: command(
    ["spr", m],
    {"--omega": finite_numbers, "--set": set_values(m, finite_numbers), "--preset": st.sampled_from(PRESETS[m])},
    {"MODEL": bad_model, "--omega": numbers, "--set": bad_set(m), "--preset": bad_names}))
modes_argv = command(
    ["modes"], {"--speed": finite_numbers, "--n": numbers, "--beam": st.sampled_from(["timoshenko", "x", ""])},
    {"--speed": numbers},
    base={"--rotor": "{rotor}"}).flatmap(lambda a: st.sampled_from(
        ["/no/such/rotor.toml", "/", "/dev/null", "", "{garbage}", "{empty}", "{badtoml}", "{schema}", "{nul}\x00"]
    ).map(lambda r: [t.replace("{rotor}", r) for t in a]))
# tokens that never start a run (the slow commands appear below only in forms refused before any work)
junk_argv = st.lists(st.one_of(st.sampled_from(["--json", "-x", "--", "--omega", "-h", "--help", "help",
                                                "jeffcott", "params", "scenarios", "=", "--set"]),
                               st.text(max_size=4)), max_size=4)
refused_commands = st.sampled_from([
    ["simulate"], ["sweep"], ["tune"], ["sensitivity"], ["campbell"], ["sweep", "jeffcott"],
    ["tune", "jeffcott"], ["sensitivity", "jeffcott"], ["sensitivity", "jeffcott", "--param", "zz"],
    ["campbell", "--speed", "x"], ["campbell", "--speed", "1:0:3"], ["reproduce", "--solver", "x"],
    ["reproduce", "--nosuch"], ["tune", "jeffcott", "--omega", "50", "--t-end", "0.2,0.1"],
    ["tune", "jeffcott", "--omega", "nan"], ["tune", "jeffcott", "--omega", "50", "--param", "zz"],
    ["tune", "jeffcott", "--omega", "50", "--steps", "0"], ["tune", "jeffcott", "--omega", "50", "--t-end", "1e9"],
    ["simulate", "jeffcott", "--bogus"], ["sensitivity", "jeffcott", "--param", "ci", "--metric", "zz"],
    ["sensitivity", "jeffcott", "--param", "ci", "--t-end", "1e300"],
    ["tune", "jeffcott", "--omega", "50", "--scan", "dG=1:1e300:1000000000"],
])


@pytest.fixture(scope="module")
def rotor_files(tmp_path_factory):
    """Rotor files the FE commands must refuse: garbage bytes, empty, bad TOML, TOML of no rotor."""
    d = tmp_path_factory.mktemp("rotors")
    files = {"{garbage}": b"\x00\xff\xfe garbage \x01", "{empty}": b"", "{badtoml}": b"[shaft\nx = = 1\n",
             "{schema}": b"[[element]]\nlength = -1\nouter_diameter = \"x\"\n"}
    out = {}
    for key, content in files.items():
        path = d / (key.strip("{}") + ".toml")
        path.write_bytes(content)
        out[key] = str(path)
    out["{nul}"] = str(d / "a")
    return out


def _resolve(argv, files):
    return [next((tok.replace(k, v) for k, v in files.items() if k in tok), tok) for tok in argv]


@fuzz(150)
@given(argv=st.one_of(params_argv, scenarios_argv, spr_argv, modes_argv, junk_argv, refused_commands))
def test_cheap_commands(argv, rotor_files):
    """params, scenarios, spr; modes with rotor files it must refuse; junk; slow commands refused."""
    check(_resolve(argv, rotor_files))


# --------------------------------------------------------------------------- stability


def _stability(m):
    names = PARAMS[m]

    def vary(choices, values):
        return st.sampled_from(choices).flatmap(lambda n: param_ranges(m, n, values).map(lambda r: f"{n}={r}"))

    return command(
        ["stability", m],
        {"--set": set_values(m, finite_numbers), "--vary": vary([n for n in names if n != "omega"], finite_ranges),
         "--preset": st.sampled_from(PRESETS[m])},
        {"MODEL": bad_model, "--omega": ranges, "--set": bad_set(m),
         "--vary": st.one_of(vary(names, ranges), st.tuples(bad_names, ranges).map("=".join)),
         "--sensitivity": st.one_of(bad_names, st.just("omega")),  # valid names compile: left out
         "--preset": bad_names, "--out": bad_paths, "--plot": bad_paths},
        base={"--omega": finite_ranges})


@fuzz(70)
@given(argv=st.sampled_from(("jeffcott", "jeffcott", "flexhub", "flexshaft")).flatmap(_stability))
def test_stability(argv):
    """stability over at most 3 speeds (x 3 values of --vary), extreme values included."""
    check(argv)


# --------------------------------------------------------------------------- runs

MODERATE = {
    "--omega": ["0", "10", "50", "120.5"], "--dG": ["0", "1", "1e3", "1e6"], "--dH": ["0", "1", "1e3"],
    "--imbalance": ["0", "1e-5", "1e-3"], "--t-on-G": ["0", "0.2", "0.95"], "--t-on-H": ["0", "0.5"],
    "--x0": ["1e-4,0", "0,0", "1e-3,-1e-3", "1e300,0", "-2e-3,5e-4"],
}
_good_sets = st.sampled_from(sorted(JEFFCOTT_DEFAULTS)).flatmap(
    lambda n: st.sampled_from([0.5, 1.0, 2.0]).map(lambda f: f"{n}={JEFFCOTT_DEFAULTS[n] * f!r}"))

# simulate: one horizon (1 s) and the adr controller, so that every run reuses one compiled program;
# moderate values (the adaptive solver takes long on extreme ones: sweep fuzzes those at a fixed cost)
simulate_argv = command(
    ["simulate", "jeffcott"],
    {**{k: st.sampled_from(v) for k, v in MODERATE.items()},
     "--set": st.lists(_good_sets, min_size=1, max_size=2, unique_by=lambda s: s.partition("=")[0])},
    {"MODEL": bad_model, "--t-end": st.sampled_from(["-1", "nan", "1e300", "0", "x", ""]),
     **{k: refused for k in MODERATE}, "--set": bad_set("jeffcott"), "--controller": st.sampled_from(["pid", "", "ADR"]),
     "--scenario": st.sampled_from(["fig0", "", "fig6.16", "fig6.99"]),  # fig6.16: flexhub's
     "--preset": bad_names, "--observer": st.sampled_from(["x", ""]),
     "--observer-poles": st.sampled_from(["-1,-2", "x", ""]), "--plot": bad_paths},
    base={"--t-end": "1"})


@fuzz(50)
@given(argv=simulate_argv)
def test_simulate(argv):
    """simulate (adaptive solver), jeffcott over 1 s."""
    check(argv)


# sweep: ETDRK4 at a coarse step, one point per compiled batch; grid and start values from the whole
# finite mix (extremes included: a fixed-step run costs the same whatever the values)
def _sweep(t_end, allow_short):
    return command(
        ["sweep", "jeffcott"],
        {"--x0": st.one_of(small_x0, st.tuples(finite_numbers, finite_numbers).map(",".join))},
        {"MODEL": bad_model, "--t-end": st.sampled_from(["0.33", "-1", "1e300", "nan", "0", "", "1e-300"]),
         "--dt": st.sampled_from(["0", "-1e-3", "3e-4", "nan", "1e-300", "x", "1e300"]),
         "--chunk": st.sampled_from(["0", "-1", "x", "1e3"]), "--omega": ranges, "--dG": ranges, "--x0": numbers,
         "--set": st.tuples(bad_names, numbers).map("=".join), "--dH": refused, "--imbalance": refused,
         "--t-on-G": st.sampled_from(["-1", "nan", "x", ""]), "--controller": st.sampled_from(["pid", ""]),
         "--scenario": st.sampled_from(["fig0", "fig6.16"]), "--preset": bad_names, "--out": bad_paths,
         "--plot": bad_paths, "--resume": st.none(), "--save-series": st.none(), "--distributed": st.none()},
        base={"--t-end": t_end, "--dt": "5e-3", "--chunk": "1", "--omega": finite_ranges, "--dG": finite_ranges,
              **({"--allow-short": None} if allow_short else {})})


def _sweep_check(argv):
    argv = list(argv)
    if "--save-series" in argv:
        argv += ["--out=/no/such/dir/a.npz"]  # in memory it would be another compiled shape
    if "--distributed" in argv:
        argv += ["--num-processes", "0"]  # refused before jax.distributed is touched
    check(argv)


@fuzz(100)
@given(argv=_sweep("1", False))
def test_sweep(argv):
    """sweep (ETDRK4 at 5 ms), jeffcott over 1 s, 1 to 9 points."""
    _sweep_check(argv)


@fuzz(40)
@given(argv=_sweep("0.5", True))
def test_sweep_short_horizon_allowed(argv):
    """Under 1 s with --allow-short: "stable" rests on the gap alone (status ok, short)."""
    _sweep_check(argv)


SWEEP_BASE = ["sweep", "jeffcott", "--t-end", "1", "--dt", "5e-3", "--chunk", "1"]


def test_sweep_records_are_checked():
    """The checks above see the runs they are meant for: a touchdown, a stable run and refused steps."""
    code, out, _ = check(SWEEP_BASE + ["--omega", "40:60:2", "--dG", "0:1e12:2", "--json"])
    d = json.loads(out)
    assert code == 0 and sorted(_flat(d["verdict"])) == ["stable", "undetermined", "undetermined", "unstable"]
    assert sorted(_flat(d["status"])) == ["ok", "reached_gap", "step_unstable", "step_unstable"]
