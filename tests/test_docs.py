"""The documentation: the mkdocs site builds without a warning, the README's links resolve, the
generated verdict table has its markers, the README's tour and the tour notebook run.

References: mkdocs' own strict mode (every warning, a broken link or cross-reference, a page not
in the navigation, a docstring mkdocstrings cannot render, fails the build); the file system for
the README's links; nbclient executing the notebook in a fresh kernel (every cell must run
without an error).
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _readme_targets():
    """Relative link targets of the README (no URLs, no pure anchors), without their anchors."""
    targets = []
    for target in _LINK.findall(README.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+://", target) or target.startswith(("#", "mailto:")):
            continue
        targets.append(target.split("#", 1)[0])
    return targets


def test_readme_links_exist():
    """Every file or folder the README links to exists in the repository."""
    targets = _readme_targets()
    assert targets, "the README links to no file"
    missing = [t for t in targets if not (ROOT / t).exists()]
    assert not missing, f"README links to missing files: {missing}"


def test_readme_docs_pages_are_in_the_site():
    """Every docs page the README links to is a page of the mkdocs navigation."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = [t[len("docs/"):] for t in _readme_targets() if t.startswith("docs/") and t.endswith(".md")]
    assert pages
    absent = [p for p in pages if not re.search(rf":\s*{re.escape(p)}\s*$", nav, flags=re.M)]
    assert not absent, f"README links to docs pages missing from mkdocs.yml's nav: {absent}"


def test_readme_stays_a_guide():
    """The README is a user's guide of at most ~15 KB; the rest lives in docs/."""
    assert len(README.read_bytes()) <= 15_800


def test_reproduce_page_has_the_generated_table_markers():
    """examples/update_reproduce_table.py rewrites what lies between these markers, once each."""
    page = (ROOT / "docs" / "reproduce.md").read_text(encoding="utf-8")
    assert page.count("<!-- reproduce:begin -->") == 1 and page.count("<!-- reproduce:end -->") == 1
    assert page.index("<!-- reproduce:begin -->") < page.index("<!-- reproduce:end -->")


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="mkdocs not installed (extra 'docs')")
def test_mkdocs_build_strict(tmp_path):
    """`mkdocs build --strict` (mkdocs.yml sets strict as well) succeeds with no warning, and the
    pages with mathematics load MathJax from the built site, not from a network."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "-f", str(ROOT / "mkdocs.yml"),
         "-d", str(tmp_path / "site")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "WARNING" not in proc.stderr, proc.stderr
    assert (tmp_path / "site" / "api" / "simulate" / "index.html").exists()
    api_index = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    assert "JeffcottPlant" in api_index and "to_statespace" in api_index
    # the math renders offline: the page with equations loads every script from the site itself,
    # MathJax among them (vendored, docs/javascripts/vendor/README.md)
    page = tmp_path / "site" / "thesis_models" / "index.html"
    html = page.read_text(encoding="utf-8")
    assert 'class="arithmatex"' in html
    scripts = re.findall(r'<script[^>]*\ssrc="([^"]+)"', html)
    assert scripts and not [s for s in scripts if re.match(r"[a-z]+:", s) or s.startswith("//")], scripts
    mathjax = [s for s in scripts if "mathjax" in s and "tex-svg" in s]
    assert mathjax and (page.parent / mathjax[0]).resolve().stat().st_size > 1_000_000


@pytest.mark.skipif(importlib.util.find_spec("nbclient") is None or importlib.util.find_spec("ipykernel") is None,
                    reason="nbclient/ipykernel not installed (extra 'test')")
def test_tour_notebook_executes():
    """examples/tour.ipynb runs top to bottom in a fresh kernel without an error."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "examples" / "tour.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                      if o.output_type == "stream")
    assert "onset speed, refined" in printed and "verdict='stable'" in printed


def test_readme_tour_runs():
    """The README's Python tour runs as printed, and its comments state what it returns: the onset
    against the closed form omega_n (1 + ce/ci) (1e-8), the grid's shape."""
    text = README.read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    namespace: dict = {}
    exec(compile(block, "README.md (tour)", "exec"), namespace)
    assert namespace["grid"].metrics.verdict.shape == (64, 2)
    plant = namespace["plant"]
    onset = namespace["rotorjax"].onset_speeds(namespace["ClosedLoop"](plant), namespace["np"].linspace(0, 200, 41))
    assert abs(onset.speeds[0] / float(plant.onset_speed_closed_form()) - 1) < 1e-8
    assert namespace["res"].metrics.verdict == "stable"
    assert bool(namespace["np"].isfinite(namespace["g"]))
