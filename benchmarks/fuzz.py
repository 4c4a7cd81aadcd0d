"""Fuzzing of the design-file loader and of the CLI arguments (hypothesis): only clean
errors, never a traceback or a hang.

Design files: TOML texts made by mutating a valid design (the prototype, or a small
3-leg file): keys dropped or added, values replaced by other types, non-finite, huge,
tiny or negative numbers, lists of the wrong length, duplicated, coincident or collinear
legs, random joint names, truncated or garbled text and random bytes. Each must either
load as a sane Design or raise DesignError with a message.

CLI: argv lists for fk, ik, jacobian, stiffness, workspace, design check/show and render
with random flags and values (nan, inf, huge, negative, wrong counts, strings, missing or
unknown flags, missing or mutated design files, unwritable outputs). pcm.app.cli.main runs
in-process; it must end with exit code 0, 1 or 2 (argparse: SystemExit 0 or 2), exit 2
with one `pcm: error:` line, never a traceback, and within --hang seconds.

    python benchmarks/fuzz.py [--n 10000] [--seed 0] [--hang 20] [--json]

Prints the count of each outcome and the number of tracebacks and hangs; exits 1 if
there is any. tests/test_fuzz.py runs the same generators with fewer examples.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import math
import os
import tempfile
import time
import tomllib
import traceback
from importlib import resources
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import seed as hypothesis_seed  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pcm.engine import packing  # noqa: E402
from pcm.model.design import Design, DesignError, design_from_dict, load_design  # noqa: E402

PROTOTYPE = resources.files("pcm.model.designs").joinpath("prototype.toml").read_text()

TRIPOD = """
name = "fuzz tripod"
[rod]
diameter_mm = 1.0
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
density_kg_m3 = 7800.0
[platform]
mass_kg = 0.01
center_of_mass_mm = [0.0, 0.0, 5.0]
[gravity]
vector_m_s2 = [0.0, 0.0, -9.81]
[nominal]
position_mm = [0.0, 0.0, 250.0]
rotation_deg = [0.0, 0.0, -40.0]
lengths_mm = [250.958, 250.958, 250.958]
[[leg]]
base_mm = [60.0, 0.0, 0.0]
platform_mm = [30.641777724759, 25.711504387462, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
[[leg]]
base_mm = [-30.0, 51.961524227066, 0.0]
platform_mm = [-37.587704831436, 13.680805733027, 0.0]
base_joint = "clamped"
platform_joint = "spherical"
[leg.rod]
diameter_mm = 1.2
[[leg]]
base_mm = [-30.0, -51.961524227066, 0.0]
platform_mm = [6.945927106677, -39.392310120488, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
base_rotation_deg = [2.0, 0.0, 0.0]
platform_rotation_deg = [0.0, -3.0, 0.0]
"""

BASES = {"prototype": tomllib.loads(PROTOTYPE), "tripod": tomllib.loads(TRIPOD)}
KNOWN_KEYS = ["name", "description", "rod", "platform", "gravity", "nominal", "leg",
              "diameter_mm", "inner_diameter_mm", "youngs_modulus_GPa", "poisson_ratio",
              "density_kg_m3", "precurvature_per_m", "distributed_force_N_per_m",
              "distributed_moment_Nm_per_m", "mass_kg", "center_of_mass_mm", "vector_m_s2",
              "position_mm", "rotation_deg", "lengths_mm", "base_mm", "platform_mm",
              "base_joint", "platform_joint", "base_rotation_deg", "platform_rotation_deg",
              "held"]
JOINTS = ["torsion-free", "clamped", "spherical", "pinned", "Clamped", "torsion_free", "",
          " clamped", "free", "fixed"]

# ----------------------------------------------------------------------------- TOML


def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan" if math.copysign(1.0, v) > 0 else "-nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_str(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML text for a dict of TOML values: tables as [sections], a list of tables named
    'leg' as [[leg]] (with [leg.rod]), everything else inline."""
    top, tables, arrays = [], [], []
    for k, v in data.items():
        if isinstance(v, dict) and v:
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(t, dict) for t in v):
            arrays.append((k, v))
        else:
            top.append(f"{_toml_str(k)} = {_toml_value(v)}")
    lines = top
    for k, v in tables:
        lines.append(f"[{_toml_str(k)}]")
        lines += [f"{_toml_str(a)} = {_toml_value(b)}" for a, b in v.items()]
    for k, v in arrays:
        for t in v:
            lines.append(f"[[{_toml_str(k)}]]")
            lines += [f"{_toml_str(a)} = {_toml_value(b)}" for a, b in t.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- values

SPECIAL_FLOATS = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308,
                  1.7976931348623157e308, 5e-324, -5e-324, 1e-300, 1e-30, 1e30, 1e200,
                  -1.0, -406.0, 0.5, 0.49999999, -0.99999, 1e-12]
SPECIAL_INTS = [0, 1, -1, 2**63 - 1, -(2**63), 10**18, 406, 3]

text = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=12)
numbers = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.sampled_from(SPECIAL_INTS),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-(2**63), max_value=2**63 - 1),
                    st.floats(min_value=-1000, max_value=1000))
scalars = st.one_of(numbers, st.booleans(), text, st.sampled_from(JOINTS))
toml_values = st.recursive(
    scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                     st.dictionaries(st.one_of(text, st.sampled_from(KNOWN_KEYS)),
                                                     inner, max_size=3)),
    max_leaves=8)
vectors = st.one_of(st.lists(numbers, min_size=3, max_size=3),
                    st.lists(numbers, max_size=6), st.lists(scalars, max_size=4))


def _paths(obj, prefix=()):
    """Every (path, value) below obj: paths are tuples of keys and list indices."""
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.append((prefix + (k,), v))
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.append((prefix + (i,), v))
            out += _paths(v, prefix + (i,))
    return out


def _tables(obj, prefix=()):
    return [prefix] * isinstance(obj, dict) + [p for p, v in _paths(obj, prefix)
                                               if isinstance(v, dict)]


def _at(obj, path):
    for k in path:
        obj = obj[k]
    return obj


def _legs(d):
    legs = d.get("leg")
    return legs if isinstance(legs, list) and all(isinstance(t, dict) for t in legs) else None


@st.composite
def _mutate(draw, d):
    kind = draw(st.sampled_from(["drop", "add", "replace", "number", "vector", "joint",
                                 "dup_leg", "drop_legs", "more_legs", "coincident",
                                 "collinear", "leg_rod", "nominal", "leg_type", "held"]))
    paths = _paths(d)
    if kind == "held":
        # a platform guide: valid sets, rotations split up, unknown names, non-lists
        names = ["x", "y", "z", "rx", "ry", "rz", "w", "X", ""]
        d.setdefault("platform", {})
        if isinstance(d["platform"], dict):
            d["platform"]["held"] = draw(st.one_of(
                st.lists(st.sampled_from(names), max_size=7),
                st.sampled_from([["x", "y", "rx", "ry", "rz"], ["rx", "ry", "rz"], ["z"]]),
                text, numbers))
        return d
    if kind == "drop" and paths:
        path, _ = draw(st.sampled_from(paths))
        del _at(d, path[:-1])[path[-1]]
    elif kind == "add":
        where = _at(d, draw(st.sampled_from(_tables(d))))
        where[draw(st.one_of(text, st.sampled_from(KNOWN_KEYS)))] = draw(toml_values)
    elif kind == "replace" and paths:
        path, _ = draw(st.sampled_from(paths))
        _at(d, path[:-1])[path[-1]] = draw(toml_values)
    elif kind == "number":
        nums = [p for p, v in paths if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if nums:
            path = draw(st.sampled_from(nums))
            _at(d, path[:-1])[path[-1]] = draw(numbers)
    elif kind == "vector":
        vecs = [p for p, v in paths if isinstance(v, list) and not _legs({"leg": v})]
        if vecs:
            path = draw(st.sampled_from(vecs))
            _at(d, path[:-1])[path[-1]] = draw(vectors)
    elif kind == "joint" and _legs(d):
        leg = draw(st.sampled_from(_legs(d)))
        leg[draw(st.sampled_from(["base_joint", "platform_joint"]))] = draw(
            st.one_of(st.sampled_from(JOINTS), text, numbers))
    elif kind == "dup_leg" and _legs(d):
        legs = _legs(d)
        legs.append(copy.deepcopy(draw(st.sampled_from(legs))))
    elif kind == "drop_legs" and _legs(d):
        legs = _legs(d)
        del legs[draw(st.integers(0, len(legs))):]
    elif kind == "more_legs" and _legs(d):
        legs = _legs(d)
        for _ in range(draw(st.integers(1, 4))):
            leg = copy.deepcopy(draw(st.sampled_from(legs)))
            for key in ("base_mm", "platform_mm"):
                leg[key] = [draw(st.floats(-100, 100)), draw(st.floats(-100, 100)), 0.0]
            legs.append(leg)
    elif kind in ("coincident", "collinear") and _legs(d):
        legs = _legs(d)
        key = draw(st.sampled_from(["base_mm", "platform_mm"]))
        if kind == "coincident" and len(legs) >= 2:
            i, j = draw(st.lists(st.integers(0, len(legs) - 1), min_size=2, max_size=2,
                                 unique=True))
            eps = draw(st.sampled_from([0.0, 1e-6, 1e-4, 1e-2]))
            src = legs[i].get(key)
            if isinstance(src, list):
                legs[j][key] = [x + eps if isinstance(x, float) else x for x in src]
        else:
            eps = draw(st.sampled_from([0.0, 1e-9, 1e-6, 1e-3]))
            for k, leg in enumerate(legs):
                leg[key] = [10.0 * k, 20.0 * k + eps * k * k, 0.0]
    elif kind == "leg_rod" and _legs(d):
        leg = draw(st.sampled_from(_legs(d)))
        keys = draw(st.lists(st.sampled_from(KNOWN_KEYS[7:15]), max_size=4, unique=True))
        leg["rod"] = {k: draw(st.one_of(numbers, vectors)) for k in keys}
    elif kind == "nominal":
        nominal = d.setdefault("nominal", {})
        if isinstance(nominal, dict):
            nominal["lengths_mm"] = draw(st.one_of(vectors, st.lists(
                st.floats(1, 1000), min_size=0, max_size=8)))
    elif kind == "leg_type":
        d["leg"] = draw(st.one_of(toml_values, st.just({}), st.just([1, 2, 3])))
    return d


@dataclasses.dataclass
class DesignInput:
    """A generated design file: TOML text (or bytes), and whether to go through a file."""
    text: str | bytes
    via_file: bool
    structured: bool  # produced by to_toml from a dict: always valid TOML

    def __repr__(self):
        return f"DesignInput(via_file={self.via_file}, text={self.text!r})"


@st.composite
def design_inputs(draw):
    """Mutated design files (see the module docstring)."""
    base = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    how = draw(st.sampled_from(["structured"] * 8 + ["text", "garbage", "bytes"]))
    if how == "structured":
        d = base
        for _ in range(draw(st.integers(0, 4))):
            d = draw(_mutate(d))
        return DesignInput(to_toml(d), draw(st.booleans()), True)
    if how == "text":  # line-level edits of a valid text: may be invalid TOML
        lines = to_toml(base).splitlines()
        for _ in range(draw(st.integers(1, 3))):
            op = draw(st.sampled_from(["del", "dup", "cut", "insert"]))
            i = draw(st.integers(0, len(lines) - 1)) if lines else 0
            if not lines:
                break
            if op == "del":
                del lines[i]
            elif op == "dup":
                lines.insert(i, lines[i])
            elif op == "cut":
                lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
            else:
                lines.insert(i, draw(text))
        return DesignInput("\n".join(lines), True, False)
    if how == "garbage":
        return DesignInput(draw(st.text(max_size=200)), True, False)
    return DesignInput(draw(st.binary(max_size=200)), True, False)


def _write(text: str | bytes, path: Path) -> Path:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
    return path


def sane(design: Design) -> None:
    """Basic sanity of an accepted design (raises AssertionError)."""
    assert isinstance(design, Design)
    assert design.n_legs >= 1
    assert set(design.platform_held) <= {"x", "y", "z", "rx", "ry", "rz"}
    for a in (design.base_points, design.platform_points, design.platform_com,
              design.gravity, design.nominal_rotation):
        assert np.all(np.isfinite(a))
    for a in (design.nominal_position, design.nominal_lengths):
        assert a is None or np.all(np.isfinite(a))
    P, F, W = packing.packed(design)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(W))
    for leg in design.legs:
        for k in (leg.rod.EA, leg.rod.GA, leg.rod.EI, leg.rod.GJ):
            assert np.isfinite(k) and k > 0


def check_design(inp: DesignInput, workdir: Path) -> str:
    """Run one design input; returns "accepted" or "DesignError", raises on a bug."""
    try:
        if inp.via_file:
            design = load_design(_write(inp.text, workdir / "fuzz_design.toml"))
        else:
            design = design_from_dict(tomllib.loads(inp.text))
    except DesignError as e:
        assert str(e).strip(), "DesignError with an empty message"
        return "DesignError"
    sane(design)
    return "accepted"


# ----------------------------------------------------------------------------- CLI

@dataclasses.dataclass(frozen=True)
class DesignFile:
    """argv placeholder: a design file written into the work folder."""
    text: str | bytes


@dataclasses.dataclass(frozen=True)
class OutFile:
    """argv placeholder: an output path in the work folder."""
    name: str


GOOD = st.floats(-500, 500).map(lambda x: f"{x:.6g}")
#: strings argparse's float() accepts: they reach pcm's own checks
SPECIAL = st.sampled_from(["nan", "-nan", "inf", "-inf", "1e309", "-1e309", "1e300",
                           "-1e300", "1e-300", "5e-324", "0", "-0", "-1", "406", "400",
                           "1_000", "NaN", "Infinity", " 3 ", "1e-320", "-1e-300"])
#: strings it refuses (argparse's own error)
JUNK = st.one_of(st.sampled_from(["0x10", "", "--", "-", "1,2", "abc", "1e", "--lengths",
                                  "4O6"]), text)


def num_tokens(n):
    """n number-ish argv tokens: plausible numbers, with special floats, sometimes junk."""
    return st.one_of(st.lists(st.one_of(GOOD, SPECIAL), min_size=n, max_size=n),
                     st.lists(st.one_of(GOOD, SPECIAL), min_size=n, max_size=n),
                     st.lists(st.one_of(GOOD, SPECIAL, JUNK), min_size=n, max_size=n))


@st.composite
def counted(draw, expect):
    """A list of number tokens, often of the expected length, sometimes not."""
    n = draw(st.one_of(*[st.just(expect)] * 4, st.integers(0, 8)))
    return draw(num_tokens(n))


def plausible_lengths(n, lo=380.0, hi=430.0):
    return st.lists(st.floats(lo, hi).map(lambda x: f"{x:.4f}"), min_size=n, max_size=n)


designs_arg = st.one_of(
    st.none(), st.none(), st.none(),
    st.sampled_from(["/no/such/design.toml", "", ".", "examples/designs/tripod.toml",
                     "examples/designs/spherical.toml", "examples/designs/tube.toml"]),
    design_inputs().map(lambda d: DesignFile(d.text)))

out_arg = st.sampled_from([OutFile("fig.png"), OutFile("fig.svg"), OutFile("fig.foo"),
                           OutFile("missing/dir/fig.png"), OutFile(""), OutFile("noext")])


@st.composite
def cli_argvs(draw):
    """argv lists for the pcm subcommands (report excluded: too slow)."""
    cmd = draw(st.sampled_from(["fk", "ik", "jacobian", "stiffness", "workspace",
                                "design check", "design show", "render", "junk"]))
    design = draw(designs_arg)
    n = 3 if isinstance(design, str) and design.startswith("examples/designs/tri") else 6
    argv = cmd.split() if cmd != "junk" else draw(st.lists(text, max_size=3))
    opts = []  # (flag, [values]) pairs, shuffled below
    # uniform coin flips from a drawn seed: hypothesis's own draws favour boundary values,
    # which would add every optional flag (--help included) far too often
    rnd = draw(st.randoms(use_true_random=True))

    def maybe(flag, values, p=0.3):
        if rnd.random() < p:
            opts.append([flag] + list(values))

    if cmd in ("fk", "jacobian", "stiffness", "render", "design show"):
        L = draw(st.one_of(plausible_lengths(n), counted(n)))
        maybe("--lengths", L, p=0.1 if cmd == "render" else
              (0.5 if cmd == "design show" else 0.9))
    if cmd in ("ik", "render"):
        maybe("--position", draw(st.one_of(
            st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(380, 420)).map(
                lambda p: [f"{x:.4f}" for x in p]), counted(3))),
            p=0.9 if cmd == "ik" else 0.3)
        maybe("--rotation", draw(st.one_of(
            st.lists(st.floats(-10, 10).map(lambda x: f"{x:.3f}"), min_size=3, max_size=3),
            counted(3))))
        maybe("--free", draw(st.lists(st.sampled_from(["x", "y", "z", "rx", "ry", "rz", "q",
                                                       "X"]), max_size=4)), p=0.2)
    if cmd in ("fk", "ik", "jacobian", "stiffness", "render"):
        maybe("--force", draw(st.one_of(
            st.lists(st.floats(-0.5, 0.5).map(lambda x: f"{x:.3f}"), min_size=3,
                     max_size=3), counted(3))))
        maybe("--moment", draw(st.one_of(
            st.lists(st.floats(-20, 20).map(lambda x: f"{x:.3f}"), min_size=3,
                     max_size=3), counted(3))))
        maybe("--scheme", [draw(st.sampled_from(["rk6", "rk4", "rk5", ""]))], p=0.15)
        if cmd == "fk":
            maybe("--all", [], p=0.05)
        maybe("--start", [draw(st.sampled_from(["beam", "straight", "cold"]))], p=0.15)
    if cmd in ("fk", "ik", "jacobian", "stiffness", "render", "workspace"):
        maybe("--steps", [draw(st.one_of(st.integers(-3, 40).map(str), st.sampled_from(
            ["1000", "1001", "10000", "1000000000", "99999999999999999999", "2.5", "x", "",
             "nan"])))], p=0.2)
        if design is not None:
            opts.append(["--design", design])
    if cmd == "workspace":
        # the grid stays tiny when valid (2 or 3 points per side): a 201 x 201 grid of
        # IK solves is valid input but takes minutes
        maybe("--vary", draw(st.lists(st.sampled_from(["x", "y", "z", "rx", "ry", "rz",
                                                       "w"]), min_size=2, max_size=2)),
              p=0.85)
        maybe("--range", draw(st.one_of(
            st.lists(st.floats(-5, 5).map(lambda x: f"{x:.3f}"), min_size=4, max_size=4),
            counted(4))), p=0.85)
        maybe("--grid", [draw(st.sampled_from(["2", "3", "0", "1", "-4", "202", "1000000",
                                               "x", "2.0"]))], p=0.9)
        maybe("--out", [draw(out_arg)], p=0.1)
    if cmd in ("fk", "ik", "jacobian", "stiffness", "workspace"):
        maybe("--csv", [draw(st.sampled_from([OutFile("t.csv"), OutFile("no/dir/t.csv"),
                                              OutFile("")]))], p=0.2)
    if cmd in ("render", "design show"):
        maybe("--out", [draw(out_arg)], p=0.9)
        maybe("--html", [draw(st.sampled_from([OutFile("view.html"), OutFile("missing/v.html"),
                                               OutFile("")]))], p=0.3)
    if cmd == "render":
        maybe("--color-by", [draw(st.sampled_from(["axial", "moment", "shear"]))], p=0.3)
    if cmd.startswith("design"):
        if rnd.random() < 0.95:
            argv.append(design if design is not None else DesignFile(PROTOTYPE))
    maybe("--json", [], p=0.3)
    # noise: unknown flags, a stray token, a flag without its values, --help
    maybe(draw(st.sampled_from(["--bogus", "--lengths", "--position", "-x", "--jso",
                                "--design", "--out"])), [], p=0.08)
    maybe(draw(text), [], p=0.04)
    maybe("--help", [], p=0.01)
    opts = draw(st.permutations(opts))
    return argv + [tok for o in opts for tok in o]


@dataclasses.dataclass
class CliResult:
    code: int
    via: str  # "return" or "SystemExit"
    stdout: str
    stderr: str
    seconds: float


def run_cli(argv, workdir: Path) -> CliResult:
    """Materialise argv placeholders in workdir and run pcm.app.cli.main in-process."""
    from pcm.app.cli import main
    real = []
    for i, tok in enumerate(argv):
        if isinstance(tok, DesignFile):
            real.append(str(_write(tok.text, workdir / f"cli_design_{i}.toml")))
        elif isinstance(tok, OutFile):
            real.append(str(workdir / tok.name) if tok.name else "")
        else:
            real.append(tok)
    out, err = io.StringIO(), io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code, via = main(real), "return"
        except SystemExit as e:
            code, via = e.code, "SystemExit"
    return CliResult(code, via, out.getvalue(), err.getvalue(), time.perf_counter() - t)


def check_cli(r: CliResult, hang: float) -> str:
    """The CLI property; returns the outcome label, raises AssertionError on a bug."""
    assert r.seconds <= hang, f"hang: the call took {r.seconds:.1f} s (limit {hang:g} s)"
    assert "Traceback" not in r.stderr, r.stderr
    if r.via == "SystemExit":  # argparse: --help (0) or a usage error (2)
        assert r.code in (0, 2), f"SystemExit({r.code!r})"
    else:
        # 3: converged but flagged; 4 (an internal error) is a bug, as a traceback is
        assert r.code in (0, 1, 2, 3), f"main returned {r.code!r}"
    if r.code == 3:
        assert "flagged (" in r.stdout, f"exit 3 without a flagged verdict: {r.stdout!r}"
    if r.code == 2:
        # split on newlines only: str.splitlines also splits at \x1c-\x1e, \x85, ...
        lines = [x for x in r.stderr.split("\n") if x.startswith("pcm: error:")]
        assert len(lines) == 1, f"expected one 'pcm: error:' line, got: {r.stderr!r}"
        assert r.stderr.rstrip("\n").split("\n")[-1] == lines[0], \
            f"the error line must be the last one: {r.stderr!r}"
    if r.code == 1:
        assert "pcm:" in r.stderr, f"exit 1 without a message: {r.stderr!r}"
    return f"exit {r.code}" + (" (argparse)" if r.via == "SystemExit" else "")


# ----------------------------------------------------------------------------- script

def _fuzz(strategy, n, seed, one):
    """Run one(example) for n generated examples; returns {outcome: count}, failures."""
    counts, failures = {}, []

    @settings(max_examples=n, deadline=None, database=None, derandomize=False,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @hypothesis_seed(seed)
    @given(strategy)
    def run(example):
        try:
            label = one(example)
        except Exception as e:  # noqa: BLE001 - counting bugs, not raising them
            # an exception out of pcm is a traceback; a failed check of the property
            # (a traceback printed on stderr, a wrong exit code) a violation
            label = ("HANG" if str(e).startswith("hang:") else "VIOLATION"
                     if isinstance(e, AssertionError) else "TRACEBACK")
            failures.append((label, example, "".join(traceback.format_exception(e))))
        counts[label] = counts.get(label, 0) + 1

    run()
    return counts, failures


def main(argv=None) -> int:
    import argparse
    import faulthandler
    import json
    import sys
    import warnings
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=10_000, help="inputs of each kind")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hang", type=float, default=20.0, help="seconds one CLI call may take")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")  # numpy overflow warnings of absurd inputs
    os.chdir(Path(__file__).resolve().parents[1])  # examples/designs/... are relative
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for kind, strategy, one in (
                ("design", design_inputs(), lambda d: check_design(d, work)),
                ("cli", cli_argvs(), lambda a: check_cli(run_cli(a, work), args.hang))):
            t = time.perf_counter()
            # a hard watchdog for a hang inside compiled code (prints stacks, exits 1)
            faulthandler.dump_traceback_later(max(600.0, args.n * 1.0), exit=True)
            counts, failures = _fuzz(strategy, args.n, args.seed, one)
            faulthandler.cancel_dump_traceback_later()
            results[kind] = dict(counts=dict(sorted(counts.items())), inputs=sum(
                counts.values()), seconds=round(time.perf_counter() - t, 1),
                failures=[dict(kind=k, input=repr(x), error=e) for k, x, e in failures[:20]],
                n_failures=len(failures))
    bad = sum(r["n_failures"] for r in results.values())
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for kind, r in results.items():
            print(f"{kind}: {r['inputs']} inputs in {r['seconds']} s: "
                  + ", ".join(f"{k} {v}" for k, v in r["counts"].items()))
            for f in r["failures"]:
                print(f"  {f['kind']}: {f['input']}\n{f['error']}")
        c = {k: sum(r["counts"].get(k, 0) for r in results.values())
             for k in ("TRACEBACK", "VIOLATION", "HANG")}
        print(f"tracebacks: {c['TRACEBACK']}, other property violations: "
              f"{c['VIOLATION']}, hangs: {c['HANG']}")
    sys.stdout.flush()
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
