"""mkdocs hooks: the API index of the top-level namespace, and Sphinx roles in docstrings.

- ``api/index.md`` holds the marker ``<!-- api-index -->``; it is replaced by a table of every
  public name of ``rotorjax`` with a cross-reference to the module page that documents it
  (found statically with griffe, resolved by mkdocs-autorefs: a name without a page fails the
  strict build).
- ``api/plants.md`` holds the marker ``<!-- parameter-tables -->``; it is replaced by each registered
  model's parameter table (:class:`rotorjax.ParamSpec` rows, read without JAX as ``rotorjax params``
  reads them): the plant classes' docstrings list only what the tables do not hold.
- Docstrings use Sphinx roles (``:func:`simulate```); Markdown renders them as
  ``:func:<code>simulate</code>``. The role prefix is dropped from the HTML.
"""

from __future__ import annotations

import os
import re
import sys

import griffe

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # this checkout's rotorjax
from griffe_lazy import LazyExports  # noqa: E402

MARKER = "<!-- api-index -->"
MODULES = ("simulate", "loop", "metrics", "sweep", "analysis", "floquet", "amb", "controllers", "plants", "models",
           "params", "etd", "sampled", "interop", "scenarios", "tuning", "reproduce", "fem", "sweep_io",
           "plotting", "_solution", "touchdown", "response", "margins", "campbell", "identification")
PAGES = {"_solution": "simulate"}  # module -> the API page that documents it, where not its own
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):(?=<code)")


def _kind(obj) -> str:
    target = obj.final_target if obj.is_alias else obj
    if target.is_module:
        return "module"
    if target.is_class:
        return "class"
    if target.is_function:
        return "function"
    return "constant"


def _api_index() -> str:
    package = griffe.load("rotorjax", search_paths=["."], resolve_aliases=True,
                          extensions=griffe.load_extensions(LazyExports()))
    lazy = package.extra.get("lazy", {}).get("exports", {})
    modules = {name: package[name] for name in MODULES}
    rows = ["| name | kind | documented in |", "|---|---|---|"]
    names = package.exports if package.exports is not None else package.members
    for name in sorted(names, key=str.lower):
        name = str(name)
        if name.startswith("_") or name not in package.members:
            continue
        obj = package.members[name]
        if obj.is_alias and not obj.target_path.startswith("rotorjax"):
            continue  # an imported third-party name (e.g. a module used by __init__)
        if lazy.get(name) == name:  # rotorjax.simulate, rotorjax.sweep: the function of that submodule
            obj = package[name][name]
        elif _kind(obj) == "module":
            if name in modules:
                rows.append(f"| [`{name}`]({name}.md) | module | [`rotorjax.{name}`]({name}.md) |")
            continue
        home = lazy.get(name) if lazy.get(name) in modules else next(
            (m for m, mod in modules.items() if name in mod.members and m != name), None)
        if home is None:
            raise ValueError(f"rotorjax.{name} is exported but no API page documents it")
        page = PAGES.get(home, home)
        member = modules[home].members[name]
        if not member.is_alias or member.is_public:
            link = f"[`{name}`][rotorjax.{home}.{name}]"  # rendered on the module's page
        else:
            link = f"[`{name}`]({page}.md)"  # imported there from a private module: the page, no anchor
        rows.append(f"| {link} | {_kind(obj)} | [`rotorjax.{page}`]({page}.md) |")
    return "\n".join(rows)


PARAMETERS_MARKER = "<!-- parameter-tables -->"


def _parameter_tables() -> str:
    from rotorjax.models import get_model, model_names

    out = []
    for name in model_names():
        spec = get_model(name)
        out += [f"### `{name}`", "",
                f"`rotorjax params {name}` lists them with the `{spec.default_preset}` preset's values.", "",
                "| name | unit | default | constraint | maximum | meaning |", "|---|---|---|---|---|---|"]
        for p in spec.parameters:
            top = "" if p.maximum is None else f"{p.maximum:g}"
            meaning = p.meaning.replace("|", "\\|")
            out.append(f"| `{p.name}` | {p.unit} | {p.default:.6g} | {p.constraint} | {top} | {meaning} |")
        out.append("")
    return "\n".join(out)


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri == "api/index.md" and MARKER in markdown:
        return markdown.replace(MARKER, _api_index())
    if page.file.src_uri == "api/plants.md" and PARAMETERS_MARKER in markdown:
        return markdown.replace(PARAMETERS_MARKER, _parameter_tables())
    return markdown


def on_page_content(html, page, config, files):
    return _ROLE.sub("", html)
