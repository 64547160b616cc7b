"""Rotor descriptions in TOML (read with :mod:`tomllib`, written by hand).

Format::

    name = "my rotor"        # optional
    beam = "timoshenko"      # optional: euler-bernoulli | rayleigh | timoshenko
    node_names = ["A", ...]  # optional, one per node

    [material]               # default for all sections (E, G in Pa, rho kg/m^3)
    E = 2.0e11
    G = 8.0e10
    rho = 7800

    [[shaft]]                # consecutive sections, left to right, node 0 at z = 0
    length = 0.5             # m
    outer_diameter = 0.05    # m
    inner_diameter = 0.0     # optional, m
    n_elements = 2           # optional, default 1
    # optional: E, G, rho (override the default material), area (m^2),
    # second_moment (m^4), shear_coefficient

    [[disk]]                 # also used for point masses
    node = 2                 # 0-based node index
    mass = 32.6              # kg
    Ip = 0.38                # optional, polar, kg m^2
    Id = 0.20                # optional, diametral, kg m^2
    name = "disk"            # optional

    [[bearing]]
    node = 0
    kxx = 1e6                # N/m
    kyy = 1e6
    cxx = 0.0                # optional, N s/m
    cyy = 0.0                # optional
    # optional cross-coupled kxy, kyx (N/m), cxy, cyx (N s/m): f = -K [x, y] - C [x', y']
    name = "left"            # optional

Unknown keys, wrong types, non-finite or out-of-range values raise
``ValueError`` with a one-line message naming the entry, e.g.
``shaft[1].outer_diameter must be > 0, got -0.05``.
"""

from __future__ import annotations

import os
from typing import Any, Mapping

from .._io import check_file, read_toml, toml_lines
from .._io import toml_integer as _int
from .._io import toml_number as _num
from .._io import toml_string as _str
from ._rotor import Bearing, Disk, Material, Rotor, ShaftSection, _concrete

__all__ = ["load_rotor", "rotor_from_dict", "rotor_to_dict", "rotor_to_toml", "save_rotor"]

_TOP = {"name", "beam", "node_names", "material", "shaft", "disk", "bearing"}
_MATERIAL = ("E", "G", "rho")
_SHAFT_REQ = ("length", "outer_diameter")
_SHAFT_OPT = ("inner_diameter", "n_elements", "E", "G", "rho", "area", "second_moment",
              "shear_coefficient")
_DISK_REQ = ("node", "mass")
_DISK_OPT = ("Ip", "Id", "name")
_BEARING_REQ = ("node", "kxx", "kyy")
_BEARING_OPT = ("cxx", "cyy", "kxy", "kyx", "cxy", "cyx", "name")


def _keys(where: str, table: Any, required, optional=()):
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table, got {type(table).__name__}")
    allowed = set(required) | set(optional)
    for k in table:
        if k not in allowed:
            raise ValueError(
                f"{where}: unknown key {k!r} (allowed: {', '.join(sorted(allowed))})"
            )
    for k in required:
        if k not in table:
            raise ValueError(f"{where}.{k} is required")


def _array_of_tables(d, key):
    v = d.get(key, [])
    if isinstance(v, Mapping):
        raise ValueError(f"{key} must be an array of tables ([[{key}]]), got a single table")
    if not isinstance(v, list):
        raise ValueError(f"{key} must be an array of tables ([[{key}]]), got {v!r}")
    return v


def _build(where: str, cls, **kw):
    try:
        return cls(**kw)
    except ValueError as err:
        raise ValueError(f"{where}.{err}") from None


def rotor_from_dict(d: Mapping[str, Any]) -> Rotor:
    """Build a :class:`Rotor` from a dict with the TOML layout (see module doc).

    Raises
    ------
    ValueError
        One-line message naming the offending entry.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"rotor description must be a table, got {type(d).__name__}")
    for k in d:
        if k not in _TOP:
            raise ValueError(f"unknown top-level key {k!r} (allowed: {', '.join(sorted(_TOP))})")
    default = None
    if "material" in d:
        _keys("material", d["material"], _MATERIAL)
        vals = {k: _num(f"material.{k}", d["material"][k]) for k in _MATERIAL}
        default = _build("material", Material, **vals)

    shafts = _array_of_tables(d, "shaft")
    if not shafts:
        raise ValueError("at least one [[shaft]] section is required")
    sections = []
    for i, s in enumerate(shafts):
        w = f"shaft[{i}]"
        _keys(w, s, _SHAFT_REQ, _SHAFT_OPT)
        kw = {k: _num(f"{w}.{k}", s[k]) for k in s if k not in ("n_elements", "E", "G", "rho")}
        if "n_elements" in s:
            kw["n_elements"] = _int(f"{w}.n_elements", s["n_elements"])
        if any(k in s for k in _MATERIAL):
            mat = {}
            for k in _MATERIAL:
                if k in s:
                    mat[k] = _num(f"{w}.{k}", s[k])
                elif default is not None:
                    mat[k] = getattr(default, k)
                else:
                    raise ValueError(f"{w}.{k} is missing and there is no [material] default")
            kw["material"] = _build(w, Material, **mat)
        elif default is None:
            raise ValueError(f"{w} has no E, G, rho and there is no [material] default")
        sections.append(_build(w, ShaftSection, **kw))

    disks = []
    for i, t in enumerate(_array_of_tables(d, "disk")):
        w = f"disk[{i}]"
        _keys(w, t, _DISK_REQ, _DISK_OPT)
        kw = {"node": _int(f"{w}.node", t["node"])}
        for k in ("mass", "Ip", "Id"):
            if k in t:
                kw[k] = _num(f"{w}.{k}", t[k])
        if "name" in t:
            kw["name"] = _str(f"{w}.name", t["name"])
        disks.append(_build(w, Disk, **kw))

    bearings = []
    for i, t in enumerate(_array_of_tables(d, "bearing")):
        w = f"bearing[{i}]"
        _keys(w, t, _BEARING_REQ, _BEARING_OPT)
        kw = {"node": _int(f"{w}.node", t["node"])}
        for k in ("kxx", "kyy", "cxx", "cyy", "kxy", "kyx", "cxy", "cyx"):
            if k in t:
                kw[k] = _num(f"{w}.{k}", t[k])
        if "name" in t:
            kw["name"] = _str(f"{w}.name", t["name"])
        bearings.append(_build(w, Bearing, **kw))

    kw = {}
    if "name" in d:
        kw["name"] = _str("name", d["name"])
    if "beam" in d:
        kw["beam"] = _str("beam", d["beam"])
    if "node_names" in d:
        nn = d["node_names"]
        if not isinstance(nn, list) or not all(isinstance(x, (str, int)) and not isinstance(x, bool) for x in nn):
            raise ValueError("node_names must be an array of strings")
        kw["node_names"] = tuple(str(x) for x in nn)
    return Rotor(sections=sections, material=default, disks=disks, bearings=bearings, **kw)


MAX_TOML_BYTES = 16 * 2**20
"""Largest rotor TOML file read, bytes (16 MiB)."""


def check_rotor_file(path) -> None:
    """``IsADirectoryError`` / ``FileNotFoundError`` / ``ValueError`` unless ``path`` names an
    existing regular file (a rotor TOML may then be read from it)."""
    check_file(path, "rotor file")


def load_rotor(path) -> Rotor:
    """Read a rotor description from a TOML file.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        Invalid TOML or invalid description (message names the entry).
    """
    path = os.fspath(path)
    d = read_toml(path, "rotor file", MAX_TOML_BYTES, "a rotor description")
    d = dict(d)
    try:
        rotor = rotor_from_dict(d)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    if "name" not in d:
        rotor = _renamed(rotor, os.path.splitext(os.path.basename(path))[0])
    return rotor


def _renamed(rotor: Rotor, name: str) -> Rotor:
    import dataclasses

    return dataclasses.replace(rotor, name=name)


# ------------------------------------------------------------------ writing
def _f(v) -> float:
    return float(_concrete(v))


def _same_material(a: Material, b: Material) -> bool:
    return all(_f(getattr(a, k)) == _f(getattr(b, k)) for k in _MATERIAL)


def rotor_to_dict(rotor: Rotor) -> dict:
    """The TOML-layout dict of a rotor (inverse of :func:`rotor_from_dict`)."""
    d: dict = {"name": rotor.name, "beam": rotor.beam}
    if rotor.node_names is not None:
        d["node_names"] = list(rotor.node_names)
    if rotor.material is not None:
        d["material"] = {k: _f(getattr(rotor.material, k)) for k in _MATERIAL}
    shafts = []
    for s in rotor.sections:
        t = {
            "length": _f(s.length),
            "outer_diameter": _f(s.outer_diameter),
            "inner_diameter": _f(s.inner_diameter),
            "n_elements": int(s.n_elements),
        }
        if s.material is not None and (
            rotor.material is None or not _same_material(s.material, rotor.material)
        ):
            t.update({k: _f(getattr(s.material, k)) for k in _MATERIAL})
        for k in ("area", "second_moment", "shear_coefficient"):
            if getattr(s, k) is not None:
                t[k] = _f(getattr(s, k))
        shafts.append(t)
    d["shaft"] = shafts
    disks = []
    for x in rotor.disks:
        t = {"node": int(x.node), "mass": _f(x.mass), "Ip": _f(x.Ip), "Id": _f(x.Id)}
        if x.name:
            t["name"] = x.name
        disks.append(t)
    if disks:
        d["disk"] = disks
    if not rotor.shaft_gyroscopic:
        raise ValueError("a rotor without the shaft's gyroscopic matrix (shaft_gyroscopic=False) has no TOML form")
    if rotor.layers:
        raise ValueError("a rotor with shaft layers (layers, e.g. sleeves) has no TOML form")
    if rotor.support_nodes or any(b.link is not None for b in rotor.bearings + rotor.bearing_tables):
        raise ValueError("a rotor with support nodes (support_nodes) or linked bearings (link) has no TOML form")
    if rotor.bearing_tables:
        raise ValueError("a rotor with speed-dependent bearings (bearing_tables) has no TOML form; save "
                         "rotor.at_speed(speed)")
    bearings = []
    for b in rotor.bearings:
        t = {"node": int(b.node)}
        t.update({k: _f(getattr(b, k)) for k in ("kxx", "kyy", "cxx", "cyy")})
        if b.is_cross_coupled():
            t.update({k: _f(getattr(b, k)) for k in ("kxy", "kyx", "cxy", "cyx")})
        if b.name:
            t["name"] = b.name
        bearings.append(t)
    if bearings:
        d["bearing"] = bearings
    return d


def rotor_to_toml(rotor: Rotor, header: str = "") -> str:
    """Serialise a rotor to TOML text (floats written exactly, ``repr``).

    Parameters
    ----------
    header : str
        Optional comment text put at the top (each line prefixed with ``#``).
    """
    d = rotor_to_dict(rotor)
    if not d["shaft"]:
        del d["shaft"]  # no [[shaft]] tables (not an empty array)
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    return "\n".join(lines + toml_lines(d)) + "\n"


def save_rotor(rotor: Rotor, path, header: str = "") -> None:
    """Write a rotor to a TOML file (see :func:`rotor_to_toml`)."""
    with open(os.fspath(path), "w", encoding="utf-8") as f:
        f.write(rotor_to_toml(rotor, header))
