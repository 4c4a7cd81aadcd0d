"""Documentation that code can check: docstrings on the public names, --help examples
that the parser accepts."""

import argparse
import importlib
import inspect
import pkgutil
import shlex
from pathlib import Path

import pytest

import pcm
from pcm.app.cli import build_parser

#: Compiled numba kernels: an implementation package with no public API of its own, called
#: only by the solver layer (like the private ``pcm._*`` modules, also left out); and the
#: CLI's command handlers, called only by ``pcm.app.cli.main`` (the package itself, the
#: CLI's Python names, is checked).
INTERNAL = ("pcm.engine.kernels", "pcm.app.cli.")
MODULES = sorted(m.name for m in pkgutil.walk_packages(pcm.__path__, "pcm.")
                 if not m.name.rsplit(".", 1)[-1].startswith("_")
                 and not m.name.startswith(INTERNAL))


@pytest.mark.parametrize("name", ["pcm"] + MODULES)
def test_every_public_name_has_a_docstring(name):
    mod = importlib.import_module(name)
    assert inspect.getdoc(mod), f"{name} has no module docstring"
    if not hasattr(mod, "__path__"):  # packages may re-export only
        assert hasattr(mod, "__all__"), f"{name} has no __all__"
    for attr in getattr(mod, "__all__", []):
        obj = getattr(mod, attr)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert inspect.getdoc(obj), f"{name}.{attr} has no docstring"


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield sub
                yield from _subparsers(sub)


def _help_examples():
    out = []
    for sub in _subparsers(build_parser()):
        for line in (sub.epilog or "").splitlines():
            line = line.split("example:", 1)[-1].strip()
            if line.startswith("pcm "):
                out.append(line)
    return out


def test_every_command_has_a_help_example_the_parser_accepts():
    examples = _help_examples()
    commands = {e.split()[1] for e in examples}
    assert commands == {"fk", "ik", "jacobian", "stiffness", "workspace", "report", "design",
                        "load", "buckle", "render", "modes", "simulate", "serve", "sense",
                        "calibrate", "study"}
    parser = build_parser()
    for example in examples:
        parser.parse_args(shlex.split(example)[1:])  # exits 2 on a stale flag


def _console_examples():
    """(argv, expected lines) of each ``$ pcm ...`` in README.md's console blocks."""
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    out = []
    for block in text.split("```console\n")[1:]:
        lines = block.split("```")[0].rstrip("\n").split("\n")
        assert lines[0].startswith("$ pcm ")
        out.append((shlex.split(lines[0][2:])[1:], lines[1:]))
    return out


def test_readme_console_examples_print_what_the_readme_shows(capsys):
    """Every shown line is printed as shown; a line ending in '...' is a prefix."""
    from pcm.app.cli import main
    examples = _console_examples()
    assert examples
    for argv, expected in examples:
        assert main(argv) == 0, argv
        got = capsys.readouterr().out.rstrip("\n").split("\n")
        assert len(got) == len(expected), argv
        for g, e in zip(got, expected):
            if e.endswith("..."):
                assert g.startswith(e[:-3]), (g, e)
            else:
                assert g == e


def test_the_cli_tour_lists_every_option():
    """Every option of every command appears in docs/cli.md (README.md's command line
    section links it), on a line of that command's synopsis or in its prose."""
    from pathlib import Path
    tour = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    missing = []
    for sub in _subparsers(build_parser()):
        for action in sub._actions:
            for option in action.option_strings:
                if option.startswith("--") and option != "--help" and option not in tour:
                    missing.append(f"{sub.prog} {option}")
    assert not missing, missing
    assert "pcm --version" in tour


def test_the_readme_is_a_first_page():
    """README.md stays a user's first page, at most 15 kB (issue 36): the docs site
    (docs/, mkdocs.yml) carries the rest."""
    size = (Path(__file__).resolve().parents[1] / "README.md").stat().st_size
    assert size <= 15_000, f"README.md is {size} bytes; move detail into docs/"
