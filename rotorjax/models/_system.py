"""Your own rotor system in one TOML file: :func:`load_system`, :func:`save_system`, :class:`RotorSystem`.

A *system file* names an FE rotor (inline, or the path of a rotor TOML file relative to the
system file), the two AMBs (nodes and coil data), the two position sensors, the imbalances,
the internal damping, the levitation feedback and the speed it is designed at, the
controller (ADR weights) and the run (horizon, start). :func:`load_system` reads and checks
it (unknown keys, wrong types, missing keys or files and values out of range are
``ValueError`` / ``FileNotFoundError`` naming the key or the file, in one line) into a
:class:`RotorSystem`; :meth:`RotorSystem.model` turns that into a :class:`rotorjax.ModelSpec`
of the flexible-shaft plant (:class:`rotorjax.FlexShaftPlant`, as
:func:`rotorjax.fe_rotor_model`) and :meth:`RotorSystem.loop` into the closed loop.
:func:`save_system` writes a system with every value explicit and the rotor inline, so that
the file alone reproduces it; loading a saved file and saving it again gives the same file.

Schema (docs/system.md; every plant parameter has one key, named as in
``rotorjax params flexshaft`` and ``--set``)::

    name = "two_disk"              # required: an identifier
    description = ""               # optional
    rotor = "two_disk_rotor.toml"  # required: a rotor TOML path (relative to this file) or a [rotor] table
    n_modes = 4                    # modes per plane of the modal model

    [operating]                    # omega (rad/s), freq_factor (-), imbalance_sense (+1 or -1)
    [amb]                          # nodes = [node, node] (required); Ag (m^2), N (-), d (m), IB (A),
                                   # tau (s), amb_flexible (0..1), clearance (m), bearing (linear |
                                   # nonlinear), i_max (A), slew (A/s; inf: no limit)
    [sensors]                      # nodes = [node, node] (required)
    [[imbalance]]                  # node (required), u (kg m, required), phase (rad); any number
    [damping]                      # zeta (-): CI = zeta diag(omega_i), Eq. 5.82
    [levitation]                   # feedback (0..1: the plant parameter levitation), design_omega (rad/s)
    [controller]                   # kind (adr | fixed | none), dG, dH, t_on_G (s), t_on_H (s), nd (odd)
    [run]                          # t_end (s), x0 ([4 sensor displacements, m] or "default")
    [parameters]                   # any other parameter or option of the plant, under its own name
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .._io import read_toml, toml_lines
from .._io import toml_integer as _integer
from .._io import toml_number as _number
from .._io import toml_string as _string
from ..plants._flexshaft_table import DISPLACEMENT_LABELS, PARAMETERS
from ._spec import Preset
from .fe_rotor import FERotorSpec, levitated_plant

if TYPE_CHECKING:
    from ..fem import Rotor
    from ..loop import ClosedLoop
    from ..plants.flexshaft import FlexShaftPlant

__all__ = ["RotorSystem", "SystemModel", "load_system", "save_system", "system_from_dict", "system_to_toml"]

_HOMES = {
    "omega": ("operating", "omega"),
    "freq_factor": ("operating", "freq_factor"),
    "imbalance_sense": ("operating", "imbalance_sense"),
    "Ag": ("amb", "Ag"),
    "N": ("amb", "N"),
    "d": ("amb", "d"),
    "IB": ("amb", "IB"),
    "tau": ("amb", "tau"),
    "amb_flexible": ("amb", "amb_flexible"),
    "clearance": ("amb", "clearance"),
    "bearing": ("amb", "bearing"),
    "i_max": ("amb", "i_max"),
    "slew": ("amb", "slew"),
    "zeta": ("damping", "zeta"),
    "levitation": ("levitation", "feedback"),
}
_FIRST_IMBALANCE = ("u", "phase")  # the first [[imbalance]]'s u and phase
_IMBALANCE = ("node", "u", "phase")
_SPECS = {p.name: p for p in PARAMETERS}
_STRUCTURE = {
    "operating": (),
    "amb": ("nodes",),
    "sensors": ("nodes",),
    "damping": (),
    "levitation": ("design_omega",),
    "controller": ("kind", "dG", "dH", "t_on_G", "t_on_H", "nd"),
    "run": ("t_end", "x0"),
    "parameters": (),
}
"""The tables of a system file and their keys that are not plant parameters."""
_FRACTIONS = ("amb_flexible", "levitation")  # in [0, 1]
CONTROLLERS = ("adr", "fixed", "none")
"""Values of ``[controller] kind``."""
MAX_T_END = 1000.0
"""Longest ``[run] t_end``, s (the command line's limit)."""
MAX_FILE_BYTES = 16 * 2**20
"""Largest system file read, bytes."""
HEADER = ("rotorjax system file: every value explicit, the rotor inline (written by --save-system or "
          "rotorjax.save_system).\nSchema: docs/system.md")


def plant_options() -> dict:
    """The static options of :class:`rotorjax.FlexShaftPlant` (``{name: choices}``, its ``OPTIONS``)."""
    from ..plants.flexshaft import FlexShaftPlant

    return dict(getattr(FlexShaftPlant, "OPTIONS", {}))


def _option_default(name: str) -> str:
    """The default of the plant's static option ``name`` (its field's default)."""
    from ..plants.flexshaft import FlexShaftPlant

    return FlexShaftPlant.__dataclass_fields__[name].default


def homes() -> dict:
    """Where each scalar parameter and static option of :class:`rotorjax.FlexShaftPlant` lives in a
    system file: ``{name: (table, key)}`` (``u`` and ``phase``: the first ``[[imbalance]]``'s);
    one without a table of its own in ``[parameters]`` under its name."""
    names = [n for n in (*_SPECS, *plant_options()) if n not in _FIRST_IMBALANCE]
    ordered = [n for n in _HOMES if n in names] + [n for n in names if n not in _HOMES]
    return {n: _HOMES.get(n, ("parameters", n)) for n in ordered}


def _table_keys() -> dict:
    """``{table: allowed keys}`` of a system file."""
    keys = {t: list(k) for t, k in _STRUCTURE.items()}
    for table, key in homes().values():
        keys[table].append(key)
    return {t: tuple(k) for t, k in keys.items()}


_TOP = ("name", "description", "rotor", "n_modes", "imbalance", *_STRUCTURE)


# ---------------------------------------------------------------- checks of single values
def _parameter(where: str, name: str, value):
    """A plant parameter's value (float), checked against its row of the parameter table and the
    schema's ranges (fractions in [0, 1], ``imbalance_sense`` +1 or -1), or a static option's
    (a string among its choices)."""
    spec = _SPECS.get(name)
    if spec is None:
        choices = plant_options()[name]
        if value not in choices:
            raise ValueError(f"{where} must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value
    if spec.constraint == "positive_or_inf" and isinstance(value, float) and value == math.inf:
        return value  # a limit switched off
    v = _number(where, value)
    if spec.constraint in ("positive", "positive_or_inf") and not v > 0:
        raise ValueError(f"{where} must be > 0, got {v!r}")
    if spec.constraint == "nonnegative" and not v >= 0:
        raise ValueError(f"{where} must be >= 0, got {v!r}")
    if spec.maximum is not None and v > spec.maximum:
        raise ValueError(f"{where} must be <= {spec.maximum:g} {spec.unit} (physical range), got {v!r}")
    if name in _FRACTIONS and not 0.0 <= v <= 1.0:
        raise ValueError(f"{where} must be in [0, 1], got {v!r}")
    if name == "imbalance_sense" and v not in (-1.0, 1.0):
        raise ValueError(f"{where} must be +1 or -1, got {v!r}")
    return v


def _node(where: str, value, rotor) -> str | int:
    """A node by name (string) or 0-based index (integer), checked against ``rotor``."""
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise ValueError(f"{where} must be a node name (string) or index (integer), got {value!r}")
    try:
        rotor.node_index(value)
    except ValueError as err:
        raise ValueError(f"{where}: {err} in rotor {rotor.name!r} (nodes: {', '.join(rotor.names())})") from None
    return value


def _table(where: str, value, allowed, required=()) -> Mapping:
    """``value`` if it is a table with no key outside ``allowed`` and every key of ``required``
    (``where``: its name, ``""`` for the file's top level)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table ([{where}]), got {value!r}")
    for k in value:
        if k not in allowed:
            what = f"{where}: unknown key" if where else "unknown top-level key"
            raise ValueError(f"{what} {k!r} (allowed: {', '.join(allowed)})")
    for k in required:
        if k not in value:
            raise ValueError(f"{where + '.' if where else ''}{k} is required")
    return value


def _two_nodes(where: str, value, rotor) -> tuple:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"{where} must be a list of two nodes, got {value!r}")
    return tuple(_node(f"{where}[{i}]", v, rotor) for i, v in enumerate(value))


# ---------------------------------------------------------------- the system
@dataclass(frozen=True)
class RotorSystem:
    """A rotor system as a system file describes it (plain data; :meth:`model` builds the model).

    Attributes
    ----------
    name : identifier, the model's name in outputs.
    description : one line.
    rotor : :class:`rotorjax.fem.Rotor` (isotropic).
    n_modes : modes per plane kept in the modal model.
    amb_nodes, sensor_nodes : two nodes each (names or 0-based indices of ``rotor``).
    imbalances : ``((node, u [kg m], phase [rad]), ...)``, at least one (the first one's ``u``
        and ``phase`` are the plant parameters ``u`` and ``phase``).
    values : every other scalar parameter of :class:`rotorjax.FlexShaftPlant` (``omega`` rad/s,
        ``zeta``, ``Ag`` m^2, ``N``, ``d`` m, ``IB`` A, ``tau`` s, ...; :func:`homes`), SI units, and
        its static options (strings, e.g. the ``bearing`` model where the plant has one).
    design_omega : speed the levitation feedback ``KF`` is designed at, rad/s; ``None``: the
        operating speed ``values["omega"]`` (as :func:`rotorjax.fe_rotor_model`). In either case
        ``KF`` then stays as designed when a sweep, a stability analysis or tuning changes the speed.
    controller : ``"adr"``, ``"fixed"`` (mirror-pole state feedback plus ADR) or ``"none"``.
    dG, dH : ADR adaptation weights (0 switches a law off); t_on_G, t_on_H : activation times, s.
    nd : odd number of phi_d terms.
    t_end : horizon of a run, s.
    x0 : initial sensor displacements ``(x_p1, x_p2, y_p1, y_p2)``, m (the rotor at rest there),
        or ``None`` for the plant's default state (:meth:`rotorjax.FlexShaftPlant.default_state`).
    source : the file it was read from (messages only; not compared).
    """

    name: str
    rotor: Rotor
    amb_nodes: tuple
    sensor_nodes: tuple
    imbalances: tuple
    values: Mapping[str, float]
    n_modes: int = 4
    description: str = ""
    design_omega: float | None = None
    controller: str = "adr"
    dG: float = 0.0
    dH: float = 0.0
    t_on_G: float = 0.0
    t_on_H: float = 0.0
    nd: int = 3
    t_end: float = 5.0
    x0: tuple | None = None
    source: str | None = field(default=None, compare=False)

    def parameters(self) -> dict:
        """Every scalar plant parameter ``{name: value}`` (SI units), ``u`` and ``phase`` from the
        first imbalance."""
        _, u, phase = self.imbalances[0]
        return {**self.values, "u": float(u), "phase": float(phase)}

    def with_parameters(self, overrides: Mapping | None) -> RotorSystem:
        """A copy with plant parameters replaced (``{name: value}``, names of
        :class:`rotorjax.FlexShaftPlant`'s ``PARAMETERS``, e.g. ``--set`` values); ``ValueError``
        for an unknown name or a value out of range."""
        values = dict(self.values)
        imbalances = [tuple(i) for i in self.imbalances]
        known = (*_SPECS, *plant_options())
        for name, value in (overrides or {}).items():
            if name not in known:
                raise ValueError(f"unknown parameter {name!r} for system {self.name}; known: {', '.join(known)}")
            v = _parameter(f"parameter {name} of system {self.name}", name, value)
            if name in ("u", "phase"):
                node, u, phase = imbalances[0]
                imbalances[0] = (node, v, phase) if name == "u" else (node, u, v)
            else:
                values[name] = v
        return dataclasses.replace(self, values=values, imbalances=tuple(imbalances))

    def replace(self, overrides: Mapping | None = None, **fields) -> RotorSystem:
        """A copy with plant parameters ``overrides`` (:meth:`with_parameters`) and other
        attributes replaced (``controller``, ``dG``, ``dH``, ``t_on_G``, ``t_on_H``, ``t_end``,
        ``x0``, ``rotor``, ...), checked as :func:`system_from_dict` checks a file."""
        system = self.with_parameters(overrides)
        if fields:
            system = dataclasses.replace(system, **fields)
            system_from_dict(system.to_dict(), source=self.source)  # checks every value
        return system

    def model(self) -> SystemModel:
        """The :class:`SystemModel` of this system: FE modes of the rotor (the slow part, seconds),
        one preset ``"system"`` holding :meth:`parameters`. ``ValueError`` (prefixed by the
        file) where the rotor does not fit the plant (anisotropic, fewer modes than ``n_modes``)."""
        from ..plants.flexshaft import FlexShaftPlant

        try:
            base = FlexShaftPlant.from_rotor(self.rotor, self.amb_nodes, self.sensor_nodes,
                                             imbalances=self.imbalances, n_modes=self.n_modes, design=False)
        except ValueError as err:
            raise ValueError(f"{self.source or self.name}: {err}") from None
        n = base.n_states
        what = f"the values of {self.source}" if self.source else f"the values of system {self.name}"
        return SystemModel(
            name=self.name,
            plant_cls=FlexShaftPlant,
            presets={"system": Preset("system", what, self.parameters())},
            default_preset="system",
            CG=np.zeros((4, n)),
            CH=np.zeros((4, n)),
            adr_nd=self.nd,
            description=self.description or f"rotor system {self.name!r} ({self.n_modes} modes per plane)",
            title_parameters=("omega", "u", "zeta"),
            base_plant=base,
            design_omega=self.design_omega,
            x0=self.x0,
        )

    def loop(self, model: SystemModel | None = None) -> ClosedLoop:
        """The closed loop of this system: its plant (levitation designed at ``design_omega``)
        with its controller. ``model``: this system's :meth:`model`, if already built."""
        from ..loop import ClosedLoop

        model = self.model() if model is None else model
        plant = model.make_plant()
        ctrl = model.make_controller(self.controller, "system", plant, dG=self.dG, dH=self.dH,
                                     t_on_G=self.t_on_G, t_on_H=self.t_on_H)
        return ClosedLoop(plant, ctrl)

    def to_dict(self) -> dict:
        """The system file's layout with every value explicit and the rotor inline
        (:func:`rotorjax.fem.rotor_to_dict`); ``design_omega`` None is written as the operating speed."""
        from ..fem import rotor_to_dict

        d: dict = {"name": self.name, "description": self.description, "n_modes": int(self.n_modes)}
        tables: dict = {t: {} for t in ("operating", "amb", "sensors", "damping", "levitation", "parameters")}
        tables["amb"]["nodes"] = list(self.amb_nodes)
        tables["sensors"]["nodes"] = list(self.sensor_nodes)
        for name, (table, key) in homes().items():
            value = self.values[name]
            tables[table][key] = value if isinstance(value, str) else float(value)
        tables["levitation"]["design_omega"] = float(self.values["omega"] if self.design_omega is None
                                                     else self.design_omega)
        for table in ("operating", "amb", "sensors"):
            d[table] = tables.pop(table)
        d["imbalance"] = [{"node": n, "u": float(u), "phase": float(p)} for n, u, p in self.imbalances]
        d.update({t: v for t, v in tables.items() if v})
        d["controller"] = {"kind": self.controller, "dG": float(self.dG), "dH": float(self.dH),
                           "t_on_G": float(self.t_on_G), "t_on_H": float(self.t_on_H), "nd": int(self.nd)}
        d["run"] = {"t_end": float(self.t_end), "x0": "default" if self.x0 is None else [float(v) for v in self.x0]}
        d["rotor"] = rotor_to_dict(self.rotor)
        return d


@dataclass(frozen=True)
class SystemModel(FERotorSpec):
    """The :class:`rotorjax.ModelSpec` of a :class:`RotorSystem` (an :class:`~rotorjax.models.FERotorSpec`).

    ``design_omega`` (rad/s; None: the plant's own speed) is where :meth:`make_plant` designs
    the levitation feedback ``KF``; ``x0`` (sensor displacements, m; None: the plant's default
    state) is the start :meth:`default_x0` gives."""

    design_omega: float | None = None
    x0: tuple | None = None

    def make_plant(self, preset=None, overrides=None) -> FlexShaftPlant:
        """The plant with the preset's values and ``overrides``, ``KF`` designed at
        ``design_omega`` (:func:`rotorjax.plants.flexshaft.with_levitation`) and the plant then
        set to its own speed (:func:`~rotorjax.models.fe_rotor.levitated_plant`)."""
        return levitated_plant(self.name, self.base_plant, self.preset_values(preset, overrides), self.design_omega)

    def default_x0(self, plant):
        """The system's start: the rotor at rest at the sensor displacements ``x0``
        (:meth:`rotorjax.FlexShaftPlant.state_from_displacements`), or the plant's default state."""
        import jax.numpy as jnp

        if self.x0 is None:
            return jnp.asarray(plant.default_state(), dtype=float)
        return jnp.asarray(plant.state_from_displacements(list(self.x0)), dtype=float)


# ---------------------------------------------------------------- reading
def system_from_dict(d: Mapping[str, Any], base_dir: str | None = None, source: str | None = None) -> RotorSystem:
    """A :class:`RotorSystem` from a dict with the system file's layout (see the module doc).

    Parameters
    ----------
    d : the parsed TOML.
    base_dir : folder a rotor path is relative to (default: the working directory).
    source : the file's name, for messages.

    Raises
    ------
    ValueError
        One line naming the key: unknown, missing, of the wrong type or out of range.
    FileNotFoundError, IsADirectoryError
        A rotor file that does not exist or is a folder (the message names it).
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"a system must be a table, got {type(d).__name__}")
    _table("", d, _TOP, ("name", "rotor", "amb", "sensors"))
    name = _string("name", d["name"])
    if not name.isidentifier():
        raise ValueError(f"name must be an identifier (letters, digits, _), got {name!r}")
    description = _string("description", d.get("description", ""))
    rotor = _rotor(d["rotor"], base_dir)
    n_modes = _integer("n_modes", d.get("n_modes", 4), 1)
    tables = {t: _table(t, d.get(t, {}), keys, ("nodes",) if t in ("amb", "sensors") else ()) for t, keys in
              _table_keys().items()}
    amb_nodes = _two_nodes("amb.nodes", tables["amb"]["nodes"], rotor)
    if rotor.node_index(amb_nodes[0]) == rotor.node_index(amb_nodes[1]):
        raise ValueError(f"amb.nodes: the two AMBs must be at different nodes, got {list(amb_nodes)}")
    sensor_nodes = _two_nodes("sensors.nodes", tables["sensors"]["nodes"], rotor)
    values = {}
    options = plant_options()
    for pname, (table, key) in homes().items():
        raw = tables[table].get(key, _option_default(pname) if pname in options else _SPECS[pname].default)
        values[pname] = _parameter(f"{table}.{key}", pname, raw)
    imbalances = _imbalances(d.get("imbalance", []), rotor, amb_nodes)
    lev = tables["levitation"]
    design_omega = None
    if "design_omega" in lev:
        design_omega = _parameter("levitation.design_omega", "omega", lev["design_omega"])
    ctrl = tables["controller"]
    kind = _string("controller.kind", ctrl.get("kind", "adr"))
    if kind not in CONTROLLERS:
        raise ValueError(f"controller.kind must be one of {', '.join(CONTROLLERS)}, got {kind!r}")
    weights = {}
    for key in ("dG", "dH", "t_on_G", "t_on_H"):
        weights[key] = _number(f"controller.{key}", ctrl.get(key, 0.0))
        if weights[key] < 0:
            raise ValueError(f"controller.{key} must be >= 0, got {weights[key]!r}")
    nd = _integer("controller.nd", ctrl.get("nd", 3), 1)
    if nd % 2 == 0:
        raise ValueError(f"controller.nd must be odd, got {nd}")
    run = tables["run"]
    t_end = _number("run.t_end", run.get("t_end", 5.0))
    if not 0 < t_end <= MAX_T_END:
        raise ValueError(f"run.t_end must be > 0 and <= {MAX_T_END:g} s, got {t_end!r}")
    x0 = _x0(run.get("x0", "default"), values["clearance"])
    return RotorSystem(name=name, description=description, rotor=rotor, n_modes=n_modes, amb_nodes=amb_nodes,
                       sensor_nodes=sensor_nodes, imbalances=imbalances, values=values, design_omega=design_omega,
                       controller=kind, nd=nd, t_end=t_end, x0=x0, source=source, **weights)


def _rotor(value, base_dir) -> Rotor:
    from ..fem import load_rotor, rotor_from_dict

    if isinstance(value, str):
        path = value if os.path.isabs(value) or base_dir is None else os.path.join(base_dir, value)
        if os.path.isdir(path):
            raise IsADirectoryError(f"rotor = {value!r}: {path} is a directory")
        if not os.path.exists(path):
            raise FileNotFoundError(f"rotor = {value!r}: rotor file not found: {path}")
        return load_rotor(path)
    if isinstance(value, Mapping):
        try:
            return rotor_from_dict(value)
        except ValueError as err:
            raise ValueError(f"rotor: {err}") from None
    raise ValueError(f"rotor must be a rotor TOML path (string) or a [rotor] table, got {value!r}")


def _imbalances(items, rotor, amb_nodes) -> tuple:
    if isinstance(items, Mapping) or not isinstance(items, list):
        raise ValueError(f"imbalance must be an array of tables ([[imbalance]]), got {items!r}")
    out = []
    for i, t in enumerate(items):
        where = f"imbalance[{i}]"
        _table(where, t, _IMBALANCE, ("node", "u"))
        node = _node(f"{where}.node", t["node"], rotor)
        u = _parameter(f"{where}.u", "u", t["u"])
        phase = _parameter(f"{where}.phase", "phase", t.get("phase", 0.0))
        out.append((node, u, phase))
    if not out:  # as FlexShaftPlant.from_rotor: a zero imbalance at the node midway between the AMBs
        out.append(((rotor.node_index(amb_nodes[0]) + rotor.node_index(amb_nodes[1])) // 2, 0.0, 0.0))
    return tuple(out)


def _x0(value, clearance: float) -> tuple | None:
    if value == "default":
        return None
    labels = ", ".join(DISPLACEMENT_LABELS)
    if not isinstance(value, list) or len(value) != len(DISPLACEMENT_LABELS):
        raise ValueError(f"run.x0 must be \"default\" or a list of {len(DISPLACEMENT_LABELS)} sensor displacements "
                         f"in m ({labels}), got {value!r}")
    x0 = tuple(_number(f"run.x0[{i}]", v) for i, v in enumerate(value))
    if not max(abs(v) for v in x0) < clearance:
        raise ValueError(f"run.x0: the initial displacement {max(abs(v) for v in x0):.6g} m is not inside the "
                         f"clearance {clearance:.6g} m")
    return x0


def load_system(path) -> RotorSystem:
    """Read a system file (TOML; see the module doc and docs/system.md).

    Parameters
    ----------
    path : the file; a rotor path inside it is relative to the file's folder.

    Returns
    -------
    :class:`RotorSystem` (``source`` = ``path``); ``.loop()`` gives its closed loop, ``.model()``
    its :class:`rotorjax.ModelSpec`.

    Raises
    ------
    FileNotFoundError, IsADirectoryError
        ``path`` or the rotor file it names is missing or a folder.
    ValueError
        Invalid TOML, or a key unknown, missing, of the wrong type or out of range: one line,
        ``PATH: KEY ...``.
    """
    path = os.fspath(path)
    d = read_toml(path, "system file", MAX_FILE_BYTES, "a system file")
    try:
        return system_from_dict(d, base_dir=os.path.dirname(os.path.abspath(path)), source=path)
    except (FileNotFoundError, IsADirectoryError) as err:
        raise type(err)(f"{path}: {err}") from None
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


# ---------------------------------------------------------------- writing
def system_to_toml(system: RotorSystem) -> str:
    """The system file's text of ``system``: every value explicit, the rotor inline, floats
    written exactly (``repr``); :func:`load_system` of it gives an equal system."""
    header = [f"# {h}" for h in HEADER.splitlines()]
    return "\n".join(header + [""] + toml_lines(system.to_dict())) + "\n"


def save_system(system: RotorSystem, path) -> None:
    """Write ``system`` to the TOML file ``path`` (:func:`system_to_toml`)."""
    with open(os.fspath(path), "w", encoding="utf-8") as f:
        f.write(system_to_toml(system))
