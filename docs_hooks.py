"""mkdocs hooks for the docs site (mkdocs.yml: hooks).

- ``<!-- include: FILE -->`` in a page is replaced by FILE (a path from the repository
  root), ``<!-- include: FILE#Heading -->`` by that one section of it (the heading's line
  down to the next heading of the same or a higher level). README.md stays the front page
  on GitHub and the site's Home and Conventions pages are cut from it, so the two cannot
  drift. In included text a mention of a docs page as code, `docs/cli.md`, becomes a link
  to that page, and a link to docs/X.md becomes a link to X.md.
- Notebooks: each examples/notebooks/*.ipynb becomes a page notebooks/NAME.md under
  "Notebooks" in the nav, titled by its first heading: Markdown cells as they are, code
  cells as Python blocks, and the outputs (text, HTML tables, PNG figures). The notebooks
  are committed without outputs, so a plain build shows the code alone; with
  PCM_DOCS_EXECUTE=1 each is first run in a fresh kernel (nbclient, the `notebooks`
  extra; about a minute for all) and the page shows what it printed and drew, while a
  cell that raises stops the build. This is mkdocs-jupyter's job without its ~70
  dependencies (Jupyter, IPython, a theme).
- The render: the Home page (README.md) opens with the prototype as ``pcm.export_mesh``
  exports it (glTF), read back with trimesh and shaded by matplotlib, made afresh at
  every build (``assets/prototype-render.png``, never committed: the repository holds no
  generated images). It needs pcm importable with the ``mesh`` extra; without them the
  page has no image and the build says so at INFO level.
- Docstrings: a run of doctest lines (``>>> ...`` and the output below them) becomes a
  Python code block; Markdown would read the ``>`` as a quote. The doctest directives
  (``# doctest: +SKIP``) are dropped from what the page shows.
"""

from __future__ import annotations

import json
import logging
import os
import re
import tempfile
from pathlib import Path

from markdown import Extension
from markdown.preprocessors import Preprocessor
from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent
NOTEBOOKS = ROOT / "examples" / "notebooks"
_INCLUDE = re.compile(r"<!--\s*include:\s*([^#\s]+)(?:#([^>]+?))?\s*-->")
_DOCS_CODE = re.compile(r"`docs/([\w./-]+\.md)`")
_DOCS_LINK = re.compile(r"\]\(docs/([\w./-]+\.md(?:#[\w-]*)?)\)")
log = logging.getLogger("mkdocs.hooks.pcm")
RENDER = "assets/prototype-render.png"
#: The pose and load of the render: the prototype 30 mm off centre, 380 mm up, tilted
#: 0.2 rad about y, carrying 1 N down (m, rad, N).
RENDER_POSE = ([0.03, 0.0, 0.38], [0.0, 0.2, 0.0], [0.0, 0.0, -1.0])
RENDER_CAPTION = ("The prototype 30 mm off centre, tilted 11.5 deg about y and carrying 1 N: "
                  "`pcm.export_mesh` wrote it as glTF (tubes around the rods' centre lines, "
                  "the plates), trimesh read it back and matplotlib shaded it when this "
                  "site was built (docs_hooks.py).")


def _section(text: str, heading: str, name: str) -> str:
    lines = text.splitlines(keepends=True)
    fence = False
    start = level = None
    for i, line in enumerate(lines):
        if line.lstrip().startswith("```"):
            fence = not fence
        m = None if fence else re.match(r"(#+)\s+(.*?)\s*$", line)
        if not m:
            continue
        if start is None and m.group(2) == heading:
            start, level = i, len(m.group(1))
        elif start is not None and len(m.group(1)) <= level:
            return "".join(lines[start:i])
    if start is None:
        raise PluginError(f"{name} has no heading {heading!r} (docs_hooks.py: include)")
    return "".join(lines[start:])


def _include(match: re.Match) -> str:
    name, heading = match.group(1), match.group(2)
    text = (ROOT / name).read_text(encoding="utf-8")
    if heading:
        text = _section(text, heading.strip(), name)
    text = _DOCS_LINK.sub(r"](\1)", text)
    return _DOCS_CODE.sub(r"[`docs/\1`](\1)", text)


_DIRECTIVE = re.compile(r"\s*# doctest:.*$")


class _Doctests(Preprocessor):
    def run(self, lines):
        out, block, fence = [], False, False
        for line in lines:
            if line.lstrip().startswith(("```", "~~~")):
                fence = not fence
            if not fence and line.lstrip().startswith(">>>"):
                if not block:
                    out += ["", "```pycon"]
                    block = True
                out.append(_DIRECTIVE.sub("", line.strip()))
                continue
            if block and not line.strip():
                out += ["```", ""]
                block = False
            out.append(line.strip() if block else line)
        if block:
            out.append("```")
        return out


class DoctestExtension(Extension):
    def extendMarkdown(self, md):
        md.preprocessors.register(_Doctests(md), "pcm_doctests", 40)


@event_priority(100)          # before mkdocstrings reads the extensions
def on_config(config):
    config.markdown_extensions.append(DoctestExtension())
    pages = [{_title(p): f"notebooks/{p.stem}.md"} for p in _notebooks()]
    if pages and config.nav:
        config.nav.insert(len(config.nav) - 1, {"Notebooks": pages})
    return config


def on_page_markdown(markdown, page, config, files):
    markdown = _INCLUDE.sub(_include, markdown)
    if page.file.src_uri == "index.md" and files.get_file_from_path(RENDER) is not None:
        title, _, rest = markdown.partition("\n")
        markdown = f"{title}\n\n![{RENDER_CAPTION}]({RENDER})\n\n*{RENDER_CAPTION}*\n{rest}"
    return markdown


def render_png() -> bytes:
    """The Home page's picture (PNG bytes): the prototype at RENDER_POSE exported by
    pcm.export_mesh (glTF, mm), loaded back with trimesh, every triangle shaded by its
    normal towards one light and drawn by matplotlib in one collection (so that its
    painter's sort covers them all). ImportError without pcm or trimesh."""
    import io

    import matplotlib
    import numpy as np
    import trimesh
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    import pcm

    position, rotation, force = RENDER_POSE
    sol = pcm.load_design().inverse(position, rotation, force=force).check()
    with tempfile.TemporaryDirectory() as tmp:
        scene = trimesh.load(pcm.export_mesh(sol, Path(tmp) / "robot.glb", units="mm"),
                             force="scene")
    light = np.array([0.5, -0.7, 0.6]) / np.linalg.norm([0.5, -0.7, 0.6])
    tris, colours = [], []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        part = scene.geometry[name].copy()
        part.apply_transform(transform)
        visual = part.visual.to_color() if hasattr(part.visual, "to_color") else part.visual
        shade = 0.35 + 0.65 * np.clip(part.face_normals @ light, 0.0, 1.0)
        tris.append(part.triangles)
        colours.append(np.asarray(visual.face_colors[:, :3], float) / 255 * shade[:, None])
    tris = np.concatenate(tris)
    fig = plt.figure(figsize=(4.2, 5.4), dpi=120)
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(tris, facecolors=np.concatenate(colours),
                                         edgecolors="none"))
    lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(hi - lo)          # equal scales: mm are mm on every axis
    ax.view_init(elev=15, azim=-55)
    ax.set_axis_off()
    out = io.BytesIO()
    fig.savefig(out, format="png", bbox_inches="tight", pad_inches=0.05)
    plt.close(fig)
    return out.getvalue()


def _outputs(cell: dict) -> list[str]:
    out = []
    for o in cell.get("outputs", []):
        data = o.get("data", {})
        if o.get("output_type") == "stream":
            text = "".join(o.get("text", ""))
        elif o.get("output_type") == "error":
            text = f"{o.get('ename', 'Error')}: {o.get('evalue', '')}"
        elif "text/html" in data:
            html = "".join(data["text/html"]).strip()
            out.append(f'<div class="nb-output">\n{html}\n</div>\n')
            continue
        elif "image/png" in data:
            png = "".join(data["image/png"]).replace("\n", "")
            out.append(f'<img alt="output" src="data:image/png;base64,{png}">\n')
            continue
        elif "text/plain" in data:
            text = "".join(data["text/plain"])
        else:
            continue
        out.append("```text\n" + text.rstrip("\n") + "\n```\n")
    return out


_MD_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def _notebook_link(match: re.Match, path: Path) -> str:
    """A notebook's relative link, as the site has it: a docs page (or README.md, the
    Home page) becomes a link to that page; a file outside docs/ becomes its path from the
    repository root as code, since the site does not carry it."""
    bang, text, target = match.groups()
    if re.match(r"[a-z][a-z0-9+.-]*:|#|/", target):
        return match.group(0)
    file, _, anchor = target.partition("#")
    resolved = (path.parent / file).resolve()
    try:
        rel = resolved.relative_to(ROOT)
    except ValueError:
        return match.group(0)
    anchor = f"#{anchor}" if anchor else ""
    if rel.parts[0] == "docs" and rel.suffix == ".md":
        return f"{bang}[{text}](../{Path(*rel.parts[1:]).as_posix()}{anchor})"
    if rel.as_posix() == "README.md":
        return f"{bang}[{text}](../index.md{anchor})"
    return f"{text} (`{rel.as_posix()}`)"


def _execute(path: Path) -> dict:
    """The notebook run from a fresh kernel in a temporary folder, with its outputs."""
    import tempfile

    try:
        import nbformat
        from nbclient import NotebookClient
        from nbclient.exceptions import CellExecutionError
    except ImportError as e:
        raise PluginError(f"PCM_DOCS_EXECUTE=1 needs the notebooks extra ({e})") from e
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as folder:
        client = NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": folder}})
        try:
            client.execute()
        except CellExecutionError as e:
            raise PluginError(f"{path.name}: a cell raised {e.ename}: {e.evalue}") from e
    return json.loads(nbformat.writes(nb))


def notebook_markdown(path: Path, execute: bool = False) -> str:
    """The page for one notebook: its cells in order with their outputs (the stored
    ones, or those of a run when execute)."""
    nb = _execute(path) if execute else json.loads(path.read_text(encoding="utf-8"))
    parts = []
    for cell in nb.get("cells", []):
        source = "".join(cell.get("source", ""))
        if cell.get("cell_type") == "markdown":
            source = _MD_LINK.sub(lambda m: _notebook_link(m, path), source)
            parts.append(source.rstrip("\n") + "\n")
        elif cell.get("cell_type") == "code" and source.strip():
            parts.append("```python\n" + source.rstrip("\n") + "\n```\n")
            parts.extend(_outputs(cell))
    text = "\n".join(parts)
    if not text.startswith("# "):
        text = f"# {path.stem}\n\n{text}"
    title, _, rest = text.partition("\n")
    note = f"*The notebook `examples/notebooks/{path.name}`" + (
        ", run when this site was built.*" if execute else
        "; its outputs show when the site is built with PCM_DOCS_EXECUTE=1.*")
    return f"{title}\n\n{note}\n\n{rest.lstrip()}"


def _notebooks() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb")) if NOTEBOOKS.is_dir() else []


def _title(path: Path) -> str:
    for cell in json.loads(path.read_text(encoding="utf-8")).get("cells", []):
        if cell.get("cell_type") == "markdown":
            first = "".join(cell.get("source", "")).lstrip().split("\n", 1)[0]
            return first[2:].strip() if first.startswith("# ") else path.stem
    return path.stem


def on_files(files, config):
    execute = os.environ.get("PCM_DOCS_EXECUTE") == "1"
    for p in _notebooks():
        files.append(File.generated(config, f"notebooks/{p.stem}.md",
                                    content=notebook_markdown(p, execute)))
    try:
        files.append(File.generated(config, RENDER, content=render_png()))
    except ImportError as e:     # pcm or the mesh extra missing: the page goes without
        log.info(f"no render of the prototype on the Home page: {e}")
    return files
