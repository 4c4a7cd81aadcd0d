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
- Docstrings: a run of doctest lines (``>>> ...`` and the output below them) becomes a
  Python code block; Markdown would read the ``>`` as a quote. The doctest directives
  (``# doctest: +SKIP``) are dropped from what the page shows.
"""

from __future__ import annotations

import json
import os
import re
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
    return _INCLUDE.sub(_include, markdown)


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
    return files
