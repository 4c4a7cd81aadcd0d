"""The ``pcm`` command: it parses, calls the library and prints what results say of
themselves. The commands, help texts and options are data (``commands.toml``); each
command's handler is a function of a module here (``solve.run``, ``loading.run``, ...).
Exit codes: 0 converged and not flagged; 3 converged but flagged (the result is still
printed); 1 not converged (stderr says what); 2 bad input (one line on stderr; a library
ParameterError or PcmWarning names the option its parameter came from); 4 an internal
error (a bug: the traceback); 130 interrupted (Ctrl-C: one line, and no file left half
written). A closed stdout pipe keeps the result's code. Exception classes decide them."""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import tomllib
import warnings
from importlib import resources
from typing import Any, Callable

from numpy.linalg import LinAlgError

from ... import __version__
from ...io import files as io_files, json_text
from ...io.console import (EXIT_INTERRUPTED, internal_error, interrupted, one_line as _one_line,
                           out as _out, pipe_closed)
from ...model.design import DesignError
from ...model.limits import MAX_STEPS as _MAX_STEPS, ParameterError, PcmWarning
from ...model.poses import POSE_NAMES
from ...solver.results import ConvergenceError
from ..extras import MissingExtra

__all__ = ["EXIT_BAD_INPUT", "EXIT_FLAGGED", "EXIT_INTERNAL", "EXIT_NOT_CONVERGED", "EXIT_OK",
           "EXIT_INTERRUPTED", "JSON_SCHEMAS", "BadInput", "build_parser", "main", "schema_of"]

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_FLAGGED, EXIT_INTERNAL = 0, 1, 2, 3, 4
#: The command table (commands.toml): help texts, descriptions, epilogs and options.
TABLE = tomllib.loads(resources.files(__name__).joinpath("commands.toml").read_text("utf-8"))
#: What every command's --help says about the verdicts and exit codes.
VERDICTS_HELP = TABLE["pcm"]["verdicts_help"]
#: The version of each command's JSON object, by schema name (commands.toml says when
#: it changes; docs/json.md lists each one's keys, tests/test_json_schema.py pins them).
JSON_SCHEMAS = TABLE["json_schemas"]


class BadInput(Exception):
    """Input the CLI refuses; printed as one line, exit code 2."""


class _Version(argparse.Action):
    """--version: pcm's version and its compiled kernels (the solver imported if asked)."""
    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, *_):
        from ...solver.statics import kernels_in_use
        print(f"pcm {__version__}\nkernels: {kernels_in_use()}")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        # negative numbers in exponent notation (--force 0 0 -1e3) are numbers, not options
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"pcm: error: {_one_line(message)}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


#: The table's spelling of argparse values that TOML cannot hold (of tomllib's values).
_VALUES: dict[str, Callable[[Any], object]] = {
    "type": {"float": float, "int": int}.get,
    "choices": lambda c: POSE_NAMES if c == "POSE_NAMES" else c,
    "metavar": lambda m: tuple(m) if isinstance(m, list) else m}


def _argument(spec: dict, **override) -> tuple[list, dict]:
    """A table entry as add_argument's flags and keywords (``like``: a shared option's)."""
    kw = {**TABLE["options"].get(spec.get("like"), {}), **spec, **override}
    kw.pop("like", None)
    return kw.pop("flags"), {k: _VALUES.get(k, lambda v: v)(v) for k, v in kw.items()}


def _command(sub, spec: dict) -> None:
    """One sub-parser from its table entry (and its own sub-commands, ``actions``)."""
    raw = argparse.RawDescriptionHelpFormatter if spec.get("raw", True) else None
    p = sub.add_parser(spec["name"], help=spec["help"], description=spec.get("description"),
                       epilog=spec.get("epilog"), formatter_class=raw or argparse.HelpFormatter)
    if "either" in spec:  # exactly one of two inputs
        where = p.add_mutually_exclusive_group(required=True)
        for name in spec["either"]:
            flags, kw = _argument({"like": name}, required=False)
            where.add_argument(*flags, **kw)
    for spec_ in spec.get("arguments", []) + [{"like": name} for name in
                                               spec.get("options", ())] + spec.get("extra", []):
        flags, kw = _argument(spec_)
        p.add_argument(*flags, **kw)
    if "actions" in spec:
        act = p.add_subparsers(dest="action", required=True, parser_class=_Parser,
                               metavar=spec["metavar"])
        for a in spec["actions"]:
            _command(act, a)
    p.set_defaults(_aliases=dict(spec.get("aliases", {})), _removed=spec.get("removed"),
                   _flags={a.dest: a.option_strings[0] for a in p._actions if a.option_strings},
                   _module=spec.get("module"))
    if spec.get("verdicts", True):
        p.epilog = (p.epilog or "") + VERDICTS_HELP


def build_parser() -> argparse.ArgumentParser:
    """Every sub-command's parser, from the command table (help with units, examples)."""
    parser = _Parser(prog="pcm", description=TABLE["pcm"]["description"])
    parser.add_argument("--version", action=_Version, help=TABLE["pcm"]["version_help"])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for spec in TABLE["commands"]:
        _command(sub, spec)
    return parser


def flag(args, param: str) -> str:
    """The option of a library parameter (``steps``: ``--steps``, else an alias's)."""
    alias = args._aliases.get(param) if getattr(args, param, None) is None else None
    return args._flags.get(alias or param, param)


def schema_of(args, variant: str | None = None) -> str:
    """The ``schema`` value of this command's JSON (``variant``: ``path`` or ``all``)."""
    name = args.command + (f".{args.action}" if args.command == "design" else "") + \
        (f".{variant}" if variant else "")
    return f"pcm.{name}/{JSON_SCHEMAS[name]}"


#: The key of the JSON (and line of the text) that lists a file written, by option dest.
WRITTEN = TABLE["written"]


def done(args, out: dict, text: str, files: dict | None = None, variant=None, *,
         failed=None, flagged=False, sol=None) -> int:
    """Write the ``files`` asked for (option dest -> write(path)), print the JSON (schema
    first, files written last) or the text, then on stderr what did not converge
    (``failed``: messages; ``sol``: a Solution's) or was flagged (``flagged``: a bool or
    messages); exit code 1 if failed, 3 if flagged."""
    if sol is not None:
        failed, flagged = None if sol.converged else sol.message, bool(sol.flags)
    written = {}
    for param, write in (files or {}).items():
        if getattr(args, param, None):
            io_files.writing(param, getattr(args, param), write)
            written[WRITTEN[param]] = str(getattr(args, param))
    _out(json_text({"schema": schema_of(args, variant), **out, **written}) if getattr(
        args, "json", False) else text + "".join(f"\n{k}: {p}" for k, p in written.items()))
    said = [failed] if isinstance(failed, str) else list(failed or [])
    for message in said + (flagged if isinstance(flagged, list) else []):
        print(f"pcm: {_one_line(message)}", file=sys.stderr)
    return EXIT_NOT_CONVERGED if failed else (EXIT_FLAGGED if flagged else EXIT_OK)


def later(module: str, name: str, *a, **kw):
    """A write(path): ``pcm.app.MODULE.NAME(*a, path, **kw)``, imported when written."""
    return lambda path: getattr(importlib.import_module(f"pcm.app.{module}"), name)(*a, path, **kw)


def figure(name: str, *a, **kw):
    """A write(path) of ``pcm.app.plot.NAME(*a, **kw)``'s figure, made when written."""
    def write(path):
        from .. import plot
        plot.save(getattr(plot, name)(*a, **kw), path)
    return write


def views(args, sol, title: str, color_by=None) -> dict:
    """``done``'s files for --out (PNG), --html and --mesh of ``sol`` (None: a check)."""
    if not (args.out or args.html or getattr(args, "mesh", None)):
        raise BadInput(f"{'design show' if args.command == 'design' else args.command}: "
                       f"nothing to write: give --out FIG.png, --html FILE.html or --mesh F")
    return {"out": figure("figure_robot", sol, title, color_by=color_by), "mesh": later(
        "mesh", "export_mesh", sol), "html": later("html_view", "write_html", sol,
                                                  color_by=color_by, title=title)}


def output_folders_exist(args, params) -> None:
    """Refuse, before a long computation, output paths whose folder does not exist."""
    io_files.check_folders({p: getattr(args, p, None) for p in params})


def main(argv=None) -> int:
    """Entry point of the ``pcm`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():   # a PcmWarning on one line naming the option
        shown = warnings.showwarning
        warnings.showwarning = lambda m, *a, **k: print(
            f"pcm: {m.kind}: {_one_line(m.named(flag(args, m.param)))}", file=sys.stderr) \
            if isinstance(m, PcmWarning) else shown(m, *a, **k)
        warnings.simplefilter("always", PcmWarning)
        try:
            if args._removed:
                raise BadInput(args._removed)
            module, _, handler = args._module.partition(":")
            return getattr(importlib.import_module(f"{__name__}.{module}"), handler or "run")(args)
        except ConvergenceError as e:
            print(f"pcm: {_one_line(e)}", file=sys.stderr)
            return EXIT_NOT_CONVERGED
        except KeyboardInterrupt:  # Ctrl-C: one line, exit code 130, no traceback
            return interrupted()
        except LinAlgError:  # a ValueError, but never the user's input: a bug
            return internal_error(EXIT_INTERNAL)
        except (BadInput, DesignError, ValueError, MissingExtra) as e:
            text = e.named(flag(args, e.param)) if isinstance(e, ParameterError) else e
            print(f"pcm: error: {_one_line(text)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error of ours
            pipe_closed()
            return EXIT_OK
        except Exception:
            return internal_error(EXIT_INTERNAL)


def __getattr__(name):  # cli.py's MAX_STEPS, until 0.3 (CHANGELOG.md)
    if name != "MAX_STEPS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn("pcm.app.cli.MAX_STEPS moved to pcm.model.limits", DeprecationWarning, 2)
    return _MAX_STEPS

