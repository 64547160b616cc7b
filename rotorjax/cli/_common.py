"""The closed loop and the initial state a time-domain command runs, from its options."""

from __future__ import annotations

import math

import numpy as np

from .. import scenarios
from ..models import get_model
from ..models._system import MAX_T_END as SYSTEM_MAX_T_END
from ._output import notice
from ._parsing import finite_float, parse_sets


OPTION_OF = {"omega": "--omega", "u": "--imbalance", "dG": "--dG", "dH": "--dH"}
"""The command-line option that sets each of these parameters."""


def refuse_set_and_option(overrides: dict, given: dict) -> None:
    """ValueError where a parameter comes both from ``--set NAME=...`` and from its own option
    (``given``: {parameter: the option's value, None where not given})."""
    for name, value in given.items():
        if value is not None and name in overrides:
            raise ValueError(f"{name} given twice: by {OPTION_OF.get(name, name)} and by --set {name}=")


def check_model_or_system(args) -> None:
    """ValueError unless exactly one of MODEL and ``--system FILE.toml`` is given, and the options
    that name a registered model's data (``--preset``, ``--scenario``, ``--observer``) come
    without ``--system``; ``--save-system`` needs ``--system``."""
    model, system = getattr(args, "model", None), getattr(args, "system", None)
    if model is not None and system is not None:
        raise ValueError(f"give MODEL or --system FILE.toml, not both (got {model!r} and --system {system})")
    if system is None:
        if model is None:
            raise ValueError("give a MODEL (`rotorjax params` lists them) or --system FILE.toml (your own rotor "
                             "system, docs/system.md)")
        if model.endswith(".toml"):
            raise ValueError(f"unknown model {model!r}: a system file is given as --system {model}")
        if getattr(args, "save_system", None) is not None:
            raise ValueError("--save-system needs --system FILE.toml (a registered model's run is reproduced by "
                             "its name and options)")
        return
    for option, dest in (("--preset", "preset"), ("--scenario", "scenario"), ("--observer", "observer")):
        if getattr(args, dest, None) is not None:
            raise ValueError(f"{option} names data of a registered model; it does not apply to --system "
                             "(the system file holds its values)")


def load_system_of(args):
    """The :class:`rotorjax.models.RotorSystem` of ``--system`` (after :func:`check_model_or_system`),
    or None without it."""
    check_model_or_system(args)
    if getattr(args, "system", None) is None:
        return None
    from ..models import load_system

    return load_system(args.system)


def plant_of(args, overrides: dict):
    """``(spec, plant, system)`` of the linear commands (stability, spr): MODEL's plant under
    ``--preset`` with ``overrides``, or the ``--system`` file's with ``overrides`` (``system``:
    the :class:`rotorjax.models.RotorSystem` used, None for MODEL)."""
    system = load_system_of(args)
    if system is None:
        spec = get_model(args.model)
        return spec, spec.make_plant(args.preset, overrides), None
    system = system.replace(overrides)
    spec = system.model()
    return spec, spec.make_plant(), system


def build_loop(args):
    """The loop of ``simulate``, ``sweep`` and ``sensitivity``: model, preset, ``--set``, scenario,
    controller and adaptation settings from ``args`` (or the ``--system`` file's, with the options
    given replacing its values).

    Returns ``(spec, scenario or None, loop, controller settings as a dict, system)``; ``system``:
    the :class:`rotorjax.models.RotorSystem` the loop was built from, None for MODEL.
    """
    system = load_system_of(args)
    overrides = parse_sets(args.set)
    retainer = retainer_values(args, overrides)  # the retainer's names leave overrides
    refuse_set_and_option(overrides, {"omega": args.omega, "u": args.imbalance})
    if args.omega is not None:
        overrides["omega"] = args.omega
    if args.imbalance is not None:
        overrides["u"] = args.imbalance
    if system is not None:
        kind = args.controller or system.controller
        settings = {name: getattr(system, name) if getattr(args, name) is None else getattr(args, name)
                    for name in ("dG", "dH", "t_on_G", "t_on_H")}
        system = system.replace(overrides, controller=kind, **settings)
        spec = system.model()
        loop = with_runup(args, with_retainer(system.loop(spec), retainer), "omega" in overrides)
        return spec, None, loop, {**settings, "controller": kind}, system
    spec = get_model(args.model)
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
    loop = with_runup(args, with_retainer(loop, retainer), "omega" in overrides)
    return spec, scenario, loop, {**settings, "controller": kind, **({"observer": observer} if observer else {})}, None


RETAINER_HELP = ("retainer (back-up) bearing of radial clearance CLEARANCE, m (smaller than the air gap): the run "
                 "goes on through contact (rotorjax.Retainer); its contact parameters by --set NAME=VALUE "
                 "(contact_stiffness, contact_damping, friction, journal_radius, slip_velocity; law=hertz)")


def retainer_values(args, overrides: dict) -> dict | None:
    """The :class:`rotorjax.Retainer` fields of ``--retainer CLEARANCE`` and of the retainer's
    names among ``overrides`` (``--set``; removed from it), or None without ``--retainer``
    (ValueError where a retainer name comes without it)."""
    from ..plants._retainer_table import RETAINER_PARAMETERS

    names = [p.name for p in RETAINER_PARAMETERS] + ["law"]
    given = {n: overrides.pop(n) for n in names if n in overrides}
    clearance = getattr(args, "retainer", None)
    if clearance is None:
        if given:
            raise ValueError(f"--set {next(iter(given))}= is a retainer parameter: it needs --retainer CLEARANCE")
        return None
    if "retainer_clearance" in given:
        raise ValueError("retainer_clearance given twice: by --retainer and by --set retainer_clearance=")
    if getattr(args, "save_system", None) is not None:
        raise ValueError("--save-system does not record a --retainer; run it without --save-system")
    if "law" in given and not isinstance(given["law"], str):
        raise ValueError(f"--set law= must be one of linear, hertz, got {given['law']!r}")
    return {"retainer_clearance": float(clearance), **given}


def with_retainer(loop, values: dict | None):
    """``loop`` with its plant wrapped in :class:`rotorjax.Retainer` with ``values`` (unchanged
    for None); a run-up wraps the retainer (:func:`with_runup`), so that its friction's
    ``Omega R`` follows the speed."""
    if values is None:
        return loop
    from ..loop import ClosedLoop
    from ..plants._retainer import Retainer

    return ClosedLoop(Retainer(loop.plant, **values), loop.controller)


RUNUP_HELP = ("speed run-up instead of a constant --omega: START:END:TIME[:T_START] (rad/s, rad/s, s, s): "
              "START until T_START (default 0), a linear ramp over TIME to END, then END; the imbalance and phi_d "
              "follow the rotor angle (rotorjax.RunUp; the 'thesis' presets, freq_factor = 1)")


def parse_runup(text: str) -> dict:
    """``--runup START:END:TIME[:T_START]`` as the :class:`rotorjax.SpeedRamp` fields (rad/s, s);
    ValueError for a malformed value (the ramp's own checks name a bad one)."""
    form = f"--runup must be START:END:TIME[:T_START] (rad/s, rad/s, s, s), got {text!r}"
    parts = text.split(":")
    if len(parts) not in (3, 4):
        raise ValueError(form)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(form) from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"--runup values must be finite, got {text!r}")
    names = ("omega_start", "omega_end", "ramp_time", "t_start")
    return dict(zip(names, values))


def with_runup(args, loop, given_omega: bool):
    """``loop`` with its plant wrapped in :class:`rotorjax.RunUp` under ``--runup`` (unchanged
    without it). ``given_omega``: a constant speed came from ``--omega`` or ``--set omega=``
    (refused with ``--runup``)."""
    text = getattr(args, "runup", None)
    if text is None:
        return loop
    if given_omega:
        raise ValueError("--runup sets the speed; give it without --omega or --set omega=")
    if getattr(args, "scenario", None):
        raise ValueError("--runup does not apply to a --scenario (a thesis run at constant speed); give the "
                         "controller's options (--dG, --dH, ...) instead")
    if getattr(args, "save_system", None) is not None:
        raise ValueError("--save-system does not record a --runup; run it without --save-system")
    from ..loop import ClosedLoop
    from ..plants._runup import RunUp, SpeedRamp

    return ClosedLoop(RunUp(loop.plant, SpeedRamp(**parse_runup(text))), loop.controller)


def speed_text(plant) -> str:
    """``Omega = 50 rad/s``, or a run-up's ramp ``Omega = 10 -> 40 rad/s over 2 s from t = 0 s``."""
    from ..plants._capabilities import HasSpeedProfile

    if not isinstance(plant, HasSpeedProfile):
        return f"Omega = {float(plant.omega):g} rad/s"
    p = plant.profile
    return (f"Omega = {float(p.omega_start):g} -> {float(p.omega_end):g} rad/s over {float(p.ramp_time):g} s "
            f"from t = {float(p.t_start):g} s")


def x0_values(args) -> tuple | None:
    """The displacements of ``--x0`` as given (m; checked by :func:`initial_state`), None without it."""
    text = getattr(args, "x0", None)
    return None if text is None else tuple(float(p) for p in text.split(","))


def save_system_of(args, system, **fields) -> None:
    """``--save-system FILE.toml``: write ``system`` with ``fields`` replaced (what the run used:
    ``t_end``, tuned weights, ...; ``x0`` from ``--x0`` where given) and say so on stderr; nothing
    without the option."""
    path = getattr(args, "save_system", None)
    if path is None or system is None:
        return
    from ..models import save_system

    if x0_values(args) is not None:
        fields.setdefault("x0", x0_values(args))
    save_system(system.replace(**fields), path)
    notice(args, path, "the system this run used")


def initial_state(args, plant, spec=None) -> np.ndarray:
    """The model's default initial state, or, with ``--x0 D1,D2,...``, the plant at rest with
    those displacements (m) at its displacement signals (``plant.displacement_labels``, e.g.
    the Jeffcott rotor's x, y; :meth:`rotorjax.AbstractPlant.state_from_displacements`).
    ``spec``: the model whose default start is used (default: MODEL's).

    ValueError unless every displacement of the start lies inside the clearance (a rotor cannot
    start beyond its touchdown bearing)."""
    text = getattr(args, "x0", None)
    if text is None:
        x0 = np.array((get_model(args.model) if spec is None else spec).default_x0(plant), dtype=float)
    else:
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
        x0 = np.asarray(plant.state_from_displacements(values), dtype=float)
    start = float(np.max(np.abs(np.asarray(plant.displacements(x0)))))
    clearance = float(plant.clearance)
    if not start < clearance:
        where = "--x0" if text is not None else "the model's start; give --x0 inside the clearance"
        raise ValueError(f"the initial displacement {start:.6g} m is not inside the clearance {clearance:.6g} m "
                         f"({where})")
    return x0


DEFAULT_T_END = 5.0
"""End time of a run without ``--t-end`` or scenario, s."""
MAX_T_END = SYSTEM_MAX_T_END
"""Longest horizon the commands (and a system file's ``[run] t_end``) accept, s (2e6 samples at the
metrics' 2 kHz; a guard against typos)."""
MAX_STEPS = 1e9
"""Most fixed steps (``t_end / dt``) one run of ``sweep`` may take."""


def check_t_end(t_end: float, option: str = "--t-end") -> None:
    """ValueError unless ``0 < t_end <= MAX_T_END`` (s)."""
    if not 0 < t_end <= MAX_T_END:
        raise ValueError(f"{option} must be > 0 and <= {MAX_T_END:g} s, got {t_end:g}")


def t_end_or_default(args, scenario, system=None) -> float:
    """``--t-end``, else the scenario's or the system's ``t_end``, else :data:`DEFAULT_T_END` (s);
    ValueError unless ``0 < t_end <= MAX_T_END``."""
    default = scenario.t_end if scenario else (system.t_end if system is not None else DEFAULT_T_END)
    t_end = args.t_end if args.t_end is not None else default
    check_t_end(t_end)
    return t_end


ALLOW_SHORT_HELP = ("accept a horizon under 1 s: the verdict then rests on the air gap alone (without it such a run "
                    "is 'undetermined', status too_short: the verdict needs the final second)")


MODES = ("continuous", "sampled")
"""``--mode`` choices: the continuous loop (the command's own integrator) or the sampled-data
(digital controller) loop of :mod:`rotorjax.sampled`."""


def add_mode(sp, both: bool = False) -> None:
    """``--mode`` and the sampled-data options (:class:`rotorjax.Sampled`); ``both``: also
    ``--mode both`` (run each mode)."""
    g = sp.add_argument_group("sampled-data mode (the digital controller; rotorjax.sampled)")
    g.add_argument("--mode", choices=MODES + (("both",) if both else ()), default="continuous",
                   help="continuous loop (default) or sampled: the controller samples every 1/fs s, holds its "
                   "command, updates Gp, Hp and the observer in discrete time; the plant is propagated exactly"
                   + ("; both: each, side by side" if both else ""))
    g.add_argument("--fs", type=finite_float, help="sample rate, Hz (sampled mode; default 5000, the listings')")
    g.add_argument("--velocity", choices=("true", "difference"),
                   help="sampled mode: measured velocities true (default) or backward differences of the sampled "
                   "positions (jeff1.m)")
    g.add_argument("--forcing", choices=("exact", "held"),
                   help="sampled mode: imbalance integrated exactly over the sample (default) or held at its "
                   "sample value (the listings' imbx(k))")
    g.add_argument("--controller-step", dest="controller_step", choices=("euler", "exact"),
                   help="sampled mode: Gp, Hp and the observer by Euler steps (default, the listings') or their "
                   "laws integrated exactly over the sample with the measurement held")
    g.add_argument("--update-first", dest="update_first", action="store_const", const=True,
                   help="sampled mode: the command uses the gains already updated from the same sample (jeff1.m)")
    g.add_argument("--listings", action="store_const", const=True,
                   help="sampled mode: the listings' scheme, i.e. --velocity difference --forcing held "
                   "--controller-step euler --update-first (options given explicitly win)")
    g.add_argument("--delay", type=int, help="sampled mode: computation delay, whole samples (default 0)")
    g.add_argument("--sensor-bits", dest="sensor_bits", type=int,
                   help="sampled mode: quantise the measured positions to this many bits over +-2 mm")
    g.add_argument("--noise", type=finite_float, help="sampled mode: sensor noise standard deviation, m (seeded)")
    g.add_argument("--seed", type=int, help="sampled mode: seed of the sensor noise (default 0)")
    g.add_argument("--current-limit", dest="current_limit", type=finite_float,
                   help="sampled mode: limit on each axis' commanded control current, A")


def sampled_settings(args, stop_at_clearance: bool, allow_short: bool):
    """The :class:`rotorjax.Sampled` of ``--mode sampled`` and its options, or None for the
    continuous mode; ``ValueError`` for a sampled option given without ``--mode sampled``."""
    names = ("fs", "velocity", "forcing", "controller_step", "update_first", "listings", "delay", "sensor_bits",
             "noise", "seed", "current_limit")
    given = [n for n in names if getattr(args, n, None) is not None]
    if args.mode not in ("sampled", "both"):
        if given:
            raise ValueError(f"--{given[0].replace('_', '-')} applies to --mode sampled only")
        return None
    from ..sampled import Sampled

    opts = {"velocity": "difference", "imbalance": "held", "controller_step": "euler",
            "update_first": True} if getattr(args, "listings", None) else {}
    given_opts = {"fs": args.fs, "velocity": args.velocity, "imbalance": args.forcing,
                  "controller_step": getattr(args, "controller_step", None),
                  "update_first": getattr(args, "update_first", None), "delay": args.delay,
                  "sensor_bits": args.sensor_bits, "noise_std": args.noise, "seed": args.seed,
                  "current_limit": args.current_limit}
    opts.update({k: v for k, v in given_opts.items() if v is not None})
    return Sampled(stop_at_clearance=stop_at_clearance, allow_short=allow_short, **opts)


def add_allow_short(sp) -> None:
    """``--allow-short`` (the solver settings' ``allow_short``)."""
    sp.add_argument("--allow-short", dest="allow_short", action="store_true", help=ALLOW_SHORT_HELP)


def shown(value, scale: float = 1.0, unit: str = "", spec: str = ".6g") -> str:
    """``value * scale`` formatted with ``spec`` and ``unit``; ``"undefined"`` for ``None``, NaN or inf."""
    if value is None or not math.isfinite(float(value)):
        return "undefined"
    return f"{float(value) * scale:{spec}}" + (f" {unit}" if unit else "")


def step_text(dt) -> str:
    """A step in s as the user would type it after ``--dt``."""
    return f"{float(dt):.6g}"


def status_notes(statuses, dt_suggested=None) -> list[str]:
    """What to do about undetermined runs: one line per status present among ``statuses`` (names).

    ``dt_suggested``: the steps the step guard suggests (s; NaN where it did not fire), one per
    entry of ``statuses``; the smallest one is named for ``step_unstable``.
    """
    names = list(np.asarray(statuses, dtype=str).reshape(-1))
    notes = []
    if "step_unstable" in names:
        dts = np.asarray(dt_suggested if dt_suggested is not None else [np.nan], dtype=float).reshape(-1)
        dts = dts[np.isfinite(dts)]
        rerun = f"; rerun with --dt {step_text(dts.min())}" if dts.size else "; rerun with a smaller --dt"
        notes.append("step_unstable: the fixed step cannot resolve this loop" + rerun)
    if "too_short" in names:
        notes.append("too_short: the verdict needs t_end >= 1 s (its final second); pass --allow-short to judge "
                     "a shorter run by the air gap alone")
    if "nonfinite" in names:
        notes.append("nonfinite: a state, a parameter or a metric is not finite (check the parameters)")
    if "max_steps" in names:
        notes.append("max_steps: the adaptive solver gave up before t_end (too many steps: a very stiff or fast "
                     "loop; check the parameters, or run it with the fixed step of `rotorjax sweep`)")
    return notes
