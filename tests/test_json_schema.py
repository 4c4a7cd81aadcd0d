"""Each command's JSON is an interface: its first key `schema` names the format, and
its keys are exactly those docs/json.md lists for that schema (a key that goes away or
is renamed breaks users' scripts, so it must show here first and go through the
CHANGELOG)."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

from pcm.app.cli import JSON_SCHEMAS, main

ROOT = Path(__file__).resolve().parents[1]
N = ["406"] * 6
TILL = str(ROOT / "examples" / "dynamics" / "till_dynamics.toml")
TILL_L = ["572.352", "572.352", "521.737", "573.505", "573.505", "521.737"]
TRIPOD = str(ROOT / "examples" / "designs" / "tripod.toml")
#: Tensions (N) of the prototype at 406 mm under 1 N down (pcm fk, rounded).
SENSE_T = ["-0.1666666667"] * 6


def _files(tmp: Path) -> dict:
    (tmp / "P.csv").write_text("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,400,0,0,0\n"
                               "0,1,400,0,0,0\n")
    (tmp / "L.csv").write_text("L1_mm,L2_mm,L3_mm,L4_mm,L5_mm,L6_mm\n" + ",".join(N) + "\n")
    (tmp / "S.csv").write_text(",".join([f"L{i}_mm" for i in range(1, 7)]
                                        + [f"T{i}_N" for i in range(1, 7)]) + "\n"
                               + ",".join(N + SENSE_T) + "\n")
    (tmp / "T.csv").write_text("time_s,L1_mm,L2_mm,L3_mm,L4_mm,L5_mm,L6_mm\n"
                               f"0,{','.join(TILL_L)}\n0.05,{','.join(TILL_L)}\n")
    return {k: str(tmp / f"{k}.csv") for k in ("P", "L", "T", "S")}


def _commands(f: dict, tmp: Path) -> dict:
    """A cheap command line for every schema."""
    return {
        "ik": ["ik", "--position", "0", "0", "400"],
        "fk": ["fk", "--lengths", *N],
        "ik.path": ["ik", "--poses", f["P"]],
        "fk.path": ["fk", "--lengths-file", f["L"]],
        "fk.all": ["fk", "--lengths", *N, "--all"],
        "jacobian": ["jacobian", "--lengths", *N],
        "stiffness": ["stiffness", "--lengths", *N],
        "render": ["render", "--lengths", *N, "--out", str(tmp / "r.png")],
        "design.show": ["design", "show", TRIPOD, "--out", str(tmp / "t.png")],
        "design.check": ["design", "check", TRIPOD],
        "workspace": ["workspace", "--vary", "x", "y", "--range", "-5", "5", "-5", "5",
                      "--grid", "2"],
        "load": ["load", "--lengths", *N, "--direction", "0", "0", "-1", "--max", "1",
                 "--load-steps", "2"],
        "buckle": ["buckle", "--lengths", *N, "--direction", "0", "0", "-1", "--max", "60",
                   "--load-steps", "4"],
        "modes": ["modes", "--design", TILL, "--lengths", *TILL_L, "--count", "2"],
        "sense": ["sense", "--lengths", *N, "--forces", *SENSE_T],
        "sense.file": ["sense", "--file", f["S"]],
        "simulate": ["simulate", "--design", TILL, "--lengths-file", f["T"], "--dt", "0.025"],
        "calibrate.simulate": ["calibrate", "--simulate", str(tmp / "M.csv"), "--poses", "8"],
        "calibrate": ["calibrate", "--measurements", str(tmp / "M.csv"), "--fit",
                      "length_offsets", "--out", str(tmp / "cal.toml"), "--holdout", "0.25"],
        "study": ["study", "--vary", "rod.diameter_mm=1.3", "--metrics", "mass_kg",
                  "--executor", "serial", "--out", str(tmp / "study")],
    }


def documented() -> dict[str, tuple[int, set[str]]]:
    """{name: (version, keys)} from docs/json.md's sections."""
    text = (ROOT / "docs" / "json.md").read_text()
    sections = re.split(r"^## ", text, flags=re.M)[1:]
    keys_of = {}
    for sec in sections:
        title, body = sec.split("\n", 1)
        line = re.search(r"^Keys: (.*?)(?:\n\n|\Z)", body, flags=re.M | re.S).group(1)
        keys = set(re.findall(r"`([^`]+)`", line))
        if "the solution keys" in line:
            keys |= keys_of["solution"][1]
        m = re.fullmatch(r"`pcm\.([\w.]+)/(\d+)`", title.strip())
        name = m.group(1) if m else "solution"
        keys_of[name] = (int(m.group(2)) if m else 0, keys)
    keys_of.pop("solution")
    return keys_of


def test_every_schema_is_documented_with_its_version():
    docs = documented()
    assert set(docs) == set(JSON_SCHEMAS)
    assert {k: v for k, (v, _) in docs.items()} == JSON_SCHEMAS


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("schema")
    out = {}
    for name, argv in _commands(_files(tmp), tmp).items():
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
            code = main(argv + ["--json"])
        out[name] = (code, json.loads(buf.getvalue()))
    return out


@pytest.mark.parametrize("name", sorted(JSON_SCHEMAS))
def test_the_keys_are_the_documented_ones(outputs, name):
    code, d = outputs[name]
    version, keys = documented()[name]
    assert code in (0, 3), (name, code)
    assert next(iter(d)) == "schema" and d["schema"] == f"pcm.{name}/{version}"
    written = {"figure", "html", "csv"}
    assert set(d) - written == keys, (sorted(set(d) - keys), sorted(keys - set(d)))
