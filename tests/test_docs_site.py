"""The docs site (mkdocs.yml, docs/, docs_hooks.py): it builds with warnings as errors,
so a renamed function, a broken cross-reference or a link to a missing page or heading
fails the suite as it fails CI's docs step. Without mkdocs (the `docs` extra) the build
tests are skipped, except under CI=true, where they fail."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    needs_mkdocs()                  # docs_hooks.py imports mkdocs and markdown
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def needs_mkdocs():
    if importlib.util.find_spec("mkdocs") and importlib.util.find_spec("mkdocstrings_handlers"):
        return
    if os.environ.get("CI"):
        pytest.fail("mkdocs missing in CI: the test extra should install the docs extra")
    pytest.skip("mkdocs and mkdocstrings not installed (pip install -e \".[docs]\")")


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    # Not -q: mkdocs -q drops warnings before --strict counts them, and exits 0.
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "-f", str(config), "--site-dir", str(site)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.xdist_group("docs_site")
def test_the_site_builds_strict(tmp_path):
    needs_mkdocs()
    done = _build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert done.returncode == 0, done.stdout + done.stderr
    site = tmp_path / "site"
    for page in ("index.html", "conventions/index.html", "cli/index.html",
                 "api/pcm/index.html", "api/pcm.model.design/index.html"):
        assert (site / page).is_file(), page
    design = (site / "api/pcm.model.design/index.html").read_text()
    assert 'id="pcm.model.design.load_design"' in design
    # The Conventions page is README's section, cut by docs_hooks.py.
    assert "rotation vectors" in (site / "conventions/index.html").read_text()
    # Home (README.md) opens with a render of the exported mesh, made by this build
    png = (site / "assets/prototype-render.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert 'src="assets/prototype-render.png"' in (site / "index.html").read_text()


@pytest.mark.xdist_group("docs_site")
def test_a_broken_reference_fails_the_build(tmp_path):
    """The same site with one page that names a function pcm does not have."""
    needs_mkdocs()
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Broken\n\nSee [`pcm.nope`][pcm.model.design.nope] "
                                   "and [a page](missing.md).\n\n::: pcm.model.so3\n")
    config = tmp_path / "mkdocs.yml"
    text = (ROOT / "mkdocs.yml").read_text().split("\nnav:")[0]
    text = text.replace("docs_dir: docs", f"docs_dir: {docs}")
    text = text.replace("  - docs_hooks.py", f"  - {ROOT / 'docs_hooks.py'}")
    config.write_text(text.replace("paths: [src]", f"paths: [{ROOT / 'src'}]"))
    done = _build(config, tmp_path / "site")
    assert done.returncode != 0
    out = done.stdout + done.stderr
    assert "pcm.model.design.nope" in out and "missing.md" in out, out


def test_the_pcm_page_lists_every_public_name():
    import pcm

    page = (ROOT / "docs/api/pcm.md").read_text()
    for name, home in pcm._HOME.items():
        assert f"[`pcm.{name}`][pcm.{home}.{name}]" in page, name
    for name, home in pcm._MODULES.items():
        assert f"[`pcm.{name}`][pcm.{home}]" in page, name
    nav = (ROOT / "mkdocs.yml").read_text()
    for path in (ROOT / "docs/api").glob("*.md"):
        assert f"api/{path.name}" in nav, f"{path.name} is not in mkdocs.yml's nav"


def test_readme_sections_are_cut_whole():
    hooks = _hooks()
    text = "# A\n\n## B\n\nb\n\n```bash\n# not a heading\n```\n\n### C\n\nc\n\n## D\n\nd\n"
    assert hooks._section(text, "B", "x") == \
        "## B\n\nb\n\n```bash\n# not a heading\n```\n\n### C\n\nc\n\n"
    assert hooks._section(text, "D", "x") == "## D\n\nd\n"
    with pytest.raises(hooks.PluginError, match="no heading 'E'"):
        hooks._section(text, "E", "x")
    readme = (ROOT / "README.md").read_text()
    for page in ("index.md", "install.md", "conventions.md", "python-api.md"):
        for m in hooks._INCLUDE.finditer((ROOT / "docs" / page).read_text()):
            if m.group(2):
                assert hooks._section(readme, m.group(2).strip(), "README.md")


def test_a_notebook_becomes_a_page(tmp_path):
    hooks = _hooks()
    folder = tmp_path / "examples" / "notebooks"
    folder.mkdir(parents=True)
    hooks.ROOT = tmp_path
    nb = {"cells": [
        {"cell_type": "markdown", "metadata": {},
         "source": ["# Tour\n", "See [conventions](../../docs/conventions.md), the "
                    "[README](../../README.md#install) and [a design](../d.toml)."]},
        {"cell_type": "code", "metadata": {}, "execution_count": 1, "source": ["print(2)"],
         "outputs": [{"output_type": "stream", "name": "stdout", "text": ["2\n"]}]},
        {"cell_type": "code", "metadata": {}, "execution_count": 2, "source": ["x"],
         "outputs": [{"output_type": "display_data", "metadata": {},
                      "data": {"image/png": "iVBORw0KGgo=\n", "text/plain": ["<Figure>"]}}]},
    ], "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    nb["cells"].append({"cell_type": "code", "metadata": {}, "execution_count": 3,
                        "source": ["robot"], "outputs": [{
                            "output_type": "execute_result", "metadata": {},
                            "execution_count": 3,
                            "data": {"text/html": ["<table><tr><td>6 legs</td></tr></table>"],
                                     "text/plain": ["Design(...)"]}}]})
    path = folder / "tour.ipynb"
    path.write_text(json.dumps(nb))
    md = hooks.notebook_markdown(path)
    assert md.startswith("# Tour\n\n*The notebook `examples/notebooks/tour.ipynb`;")
    assert "[conventions](../conventions.md)" in md
    assert "[README](../index.md#install)" in md
    assert "a design (`examples/d.toml`)" in md
    assert "```python\nprint(2)\n```" in md and "```text\n2\n```" in md
    assert 'src="data:image/png;base64,iVBORw0KGgo="' in md and "<Figure>" not in md
    assert '<div class="nb-output">\n<table><tr><td>6 legs</td></tr></table>\n</div>' in md
    assert "Design(...)" not in md
    assert hooks._title(path) == "Tour"


def test_doctest_lines_become_code():
    hooks = _hooks()
    lines = ["Text.", "", ">>> a = 1   # doctest: +SKIP", ">>> a", "1", "", "More."]
    assert hooks._Doctests(None).run(lines) == \
        ["Text.", "", "", "```pycon", ">>> a = 1", ">>> a", "1", "```", "", "", "More."]
