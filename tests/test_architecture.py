"""The wings keep to their places (docs/architecture.md): the folders are the wings; no
import cycle among pcm's modules, not even inside a function; no module imports a wing
above its own (string imports included); only the solver wing opens the engine; nothing
above the solver touches a State's private fields; no module but the kernels' layout
writes a slot number of the parameter, flag, unknown or load arrays; 0.1's module paths
still work, with a warning."""

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pcm"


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


#: The wings, lowest first: a module may import its own wing and those below it only.
WINGS = ["model", "io", "engine", "solver", "analysis", "app"]
#: Analyses that still reach under the solver wing into the engine's packing, or into a
#: State's private fields. Empty since issue 31 moved continuation's corrector
#: (pcm.solver.arclength) and the scales and unknown sizes (pcm.solver.statics) into the
#: solver wing; kept so that a new exception has to be named here.
KNOWN_ENGINE: set = set()
KNOWN_PRIVATE: set = set()


def _wing(mod: str) -> str | None:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in WINGS else None


def _string_imports(path: Path) -> set[str]:
    """pcm modules named by a string that importlib.import_module is given (absolute,
    or relative to the file's package)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module" \
                and node.args and isinstance(node.args[0], ast.Constant):
            target = node.args[0].value
            if target.startswith("."):
                target = package + target
            if target.startswith("pcm."):
                out.add(target)
    return out


def test_the_folders_are_the_wings():
    """Every module of pcm lives in a wing, but the package's own door (__init__,
    __main__) and the table of 0.1's moved paths."""
    loose = sorted(_module_name(p) for p in SRC.glob("*.py"))
    assert loose == ["pcm", "pcm.__main__", "pcm._moved"]
    assert sorted(p.name for p in SRC.iterdir() if p.is_dir() and p.name != "__pycache__") \
        == sorted(WINGS)


def test_no_module_imports_a_wing_above_its_own():
    for path in SRC.rglob("*.py"):
        mod = _module_name(path)
        if _wing(mod) is None:
            continue
        for dep in _imports(path) | _string_imports(path):
            if _wing(dep) is not None:
                assert WINGS.index(_wing(dep)) <= WINGS.index(_wing(mod)), \
                    f"{mod} imports {dep}, a wing above its own"


def test_only_the_solver_wing_opens_the_engine():
    """The engine (compiled kernels and the packing of designs into their arrays) is
    called by the solver wing alone; analyses and applications ask the solver."""
    reaching = {mod for mod, deps in _graph().items()
                if _wing(mod) not in ("engine", "solver", None)
                and any(_wing(d) == "engine" for d in deps)}
    assert reaching == KNOWN_ENGINE, (sorted(reaching - KNOWN_ENGINE),
                                      sorted(KNOWN_ENGINE - reaching))


def test_nothing_above_the_solver_touches_a_states_private_fields():
    touching = {_module_name(p) for p in SRC.rglob("*.py")
                if _wing(_module_name(p)) in ("analysis", "app")
                and re.search(r"\._(x|jacobian)\b", p.read_text())}
    assert touching == KNOWN_PRIVATE, (sorted(touching - KNOWN_PRIVATE),
                                       sorted(KNOWN_PRIVATE - touching))


def test_the_old_module_paths_are_the_new_modules_with_a_warning():
    """pcm 0.1's paths (pcm.statics, pcm.kernels.binding, ...) still import, as the very
    module at the new path, with a DeprecationWarning (pcm._moved, CHANGELOG.md)."""
    import importlib
    import sys
    import warnings

    from pcm import _moved
    for old in ["pcm.statics", "pcm.kernels.binding", "pcm.plot", "pcm.design"]:
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(old)
        assert module is importlib.import_module(_moved.new_name(old))
        assert module.__spec__.name == _moved.new_name(old)     # its own spec kept
        assert any(issubclass(w.category, DeprecationWarning) and old in str(w.message)
                   for w in caught), old
    for old, new in _moved.MOVED.items():
        assert importlib.util.find_spec(f"pcm.{new}") is not None, new


def test_a_public_short_path_imports_without_a_warning():
    """``import pcm.viewer`` (and ``from pcm.viewer import show``) is pcm.app.viewer, the
    module ``pcm.viewer`` names as an attribute, and warns of nothing: it is a name to
    keep (pcm._moved.ALIASES), not an old one."""
    import subprocess
    import sys
    code = ("import pcm.viewer, pcm, pcm.app.viewer as v; from pcm.viewer import show; "
            "assert pcm.viewer is v and show is v.show and v.__spec__.name == 'pcm.app.viewer'")
    run = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr


#: Indexing of the kernels' arrays by a literal slot: P[24], P[i, 3], x[3], X[leg, 5],
#: unknowns[:, 0:3], load[12], flags[0], leg_flags[i, 0], info[3] (a solver's counters).
LITERAL_SLOT = re.compile(
    r"\b(?:P|Pm|x|load)\[\s*\d"
    r"|\b(?:P|Pm|X|Fm|F|leg_flags|flags|unknowns|load)\[[^\]\n]*,\s*\d+\s*[\]:]"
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
    assert not hits, "literal slots (use pcm.engine.kernels.layout names):\n" + "\n".join(hits)


def test_type_checkers_see_every_lazy_export():
    """pcm/__init__.py loads its public names on first use (PEP 562); its imports under
    ``TYPE_CHECKING`` name exactly the same names from the same modules, so that type
    checkers and IDEs see what ``pcm.<name>`` is; the public modules reached under
    another name (``pcm.viewer``, ``_MODULES``) are imported there as modules of their
    package."""
    import pcm
    tree = ast.parse((SRC / "__init__.py").read_text())
    seen = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.level == 1
                seen.update({a.name: imp.module for a in imp.names})
    modules = {name: home.rsplit(".", 1)[0] for name, home in pcm._MODULES.items()}
    assert seen == {**pcm._HOME, **modules}
    assert set(pcm._HOME).isdisjoint(pcm._MODULES)
    assert (SRC / "py.typed").exists()


def test_the_design_is_packed_once_on_the_way_through_a_critical_load():
    """Issue 31: walking critical_load's design argument through the code (each call
    site that hands the design on, benchmarks/design_walk.py) enters the engine's
    packing at most 3 times: the design is packed once (pcm.engine.packing.pack) and the
    packed arrays travel below the solver instead of the design (it entered 12 times
    before)."""
    import importlib.util

    import pcm
    spec = importlib.util.spec_from_file_location(
        "design_walk", SRC.parents[1] / "benchmarks" / "design_walk.py")
    walk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(walk)
    s = walk.summary(walk.walk(pcm.load_design()))
    assert s["packing_entries"] <= 3, s["walk"]


#: The CLI modules of the 0.2 commands (issue 31 item 4: at most 500 lines together);
#: a command added since has a handler module of its own, of at most NEW_COMMAND_LINES.
CLI_CORE = ("__init__.py", "__main__.py", "apps.py", "design.py", "dynamics.py",
            "loading.py", "solve.py", "workspace.py")
NEW_COMMAND_LINES = 60


def test_the_cli_only_parses_and_prints():
    """pcm.app.cli is at most 500 lines of Python for the 0.2 commands, and at most
    NEW_COMMAND_LINES for each command added since (its help texts and options are data,
    commands.toml), and converts no unit itself: no mm or degree factor, no numpy (the
    conversions are pcm.io.units', the checks the library's; issue 31 item 4)."""
    cli = SRC / "app" / "cli"
    sources = {p.name: p.read_text() for p in cli.glob("*.py")}
    assert sum(t.count("\n") for name, t in sources.items() if name in CLI_CORE) <= 500
    added = {name: t.count("\n") for name, t in sources.items() if name not in CLI_CORE}
    assert all(n <= NEW_COMMAND_LINES for n in added.values()), added
    factor = re.compile(r"\b1e-?3\b|\b1000\b|\bradians\b|\bdegrees\b|\bpi\b|\bMM\b|\bDEG\b|"
                        r"\bNMM\b|\bimport numpy\b")
    hits = [f"{name}:{i}: {line.strip()}" for name, text in sources.items()
            for i, line in enumerate(text.splitlines(), 1)
            if factor.search(line.split("#", 1)[0])]
    assert not hits, "unit conversions in the CLI:\n" + "\n".join(hits)
    assert (cli / "commands.toml").exists()
