"""The layers keep to their places (docs/architecture.md): no import cycle among pcm's
modules, not even inside a function; only the solver layer imports the compiled
kernels; and no module but the kernels' layout writes a slot number of the parameter,
flag, unknown or load arrays."""

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pcm"
#: The solver layer: the only modules that call the compiled kernels.
SOLVER = {"pcm.statics", "pcm.verdicts", "pcm.modes", "pcm.dynamics", "pcm.packing",
          "pcm.results"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """The pcm modules ``path`` imports, at module level or inside functions (an import
    of a package's attribute counts as an import of that submodule when it is one)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("pcm")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("pcm"):
                continue
            out.add(mod)
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if (SRC.parent / sub.replace(".", "/")).with_suffix(".py").exists() or \
                        (SRC.parent / sub.replace(".", "/") / "__init__.py").exists():
                    out.add(sub)
    out.discard(name)
    return out


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in SRC.rglob("*.py")}


def test_no_import_cycle():
    """Depth-first search for a back edge over every import, module- or function-level;
    a package's __init__ re-exporting its submodules is not a cycle with them."""
    graph = _graph()
    for mod, deps in graph.items():  # a submodule importing its own package's names
        graph[mod] = {d for d in deps if not (mod.startswith(d + ".") and d in graph)}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d in graph and state.get(d) is None:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if state.get(m) is None:
            visit(m)


def test_only_the_solver_layer_imports_the_kernels():
    for mod, deps in _graph().items():
        if mod.startswith("pcm.kernels") or mod in SOLVER:
            continue
        bad = sorted(d for d in deps if d.startswith("pcm.kernels"))
        assert not bad, f"{mod} imports {bad}: ask the solver layer (pcm.statics) instead"


#: Indexing of the kernels' arrays by a literal slot: P[24], P[i, 3], x[3], X[leg, 5],
#: unknowns[:, 0:3], load[12], flags[0], F[i, 0], info[3] (a solver's counters).
LITERAL_SLOT = re.compile(
    r"\b(?:P|Pm|x|load)\[\s*\d"
    r"|\b(?:P|Pm|X|Fm|F|flags|unknowns|load)\[[^\]\n]*,\s*\d+\s*[\]:]"
    r"|\b(?:flags)\[\s*\d"
    r"|\bunknowns\[[^\]\n]*\d+\s*:"
    r"|\binfo\[\s*\d")


def test_no_literal_slot_outside_the_layout():
    hits = []
    for path in SRC.rglob("*.py"):
        if path.name == "layout.py" and path.parent.name == "kernels":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if LITERAL_SLOT.search(code) and not code.strip().startswith(('"', "'")):
                hits.append(f"{path.relative_to(SRC)}:{i}: {line.strip()}")
    assert not hits, "literal slots (use pcm.kernels.layout names):\n" + "\n".join(hits)


def test_type_checkers_see_every_lazy_export():
    """pcm/__init__.py loads its public names on first use (PEP 562); its imports under
    ``TYPE_CHECKING`` name exactly the same names from the same modules, so that type
    checkers and IDEs see what ``pcm.<name>`` is."""
    import pcm
    tree = ast.parse((SRC / "__init__.py").read_text())
    seen = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.level == 1
                seen.update({a.name: imp.module for a in imp.names})
    assert seen == pcm._HOME
    assert (SRC / "py.typed").exists()
