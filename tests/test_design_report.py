"""pcm report --design: a design report for every example design and for random valid
designs (3 to 8 legs, every joint type, tubes, precurvature, gravity). Every report
exits 0, has all its sections, says why where a design does not allow one, and its
numbers are those `pcm ik / fk / jacobian / stiffness / buckle --json` give for the
same design and inputs (the report's own quoted commands, rerun).

The reports run with 3 x 3 workspace maps and 8 load steps (the CLI's --grid and
--load-steps), two at a time in two worker processes (pcm.app.cli.main, as the console
script calls it): every section still runs, at a fraction of the cost."""

import contextlib
import io
import json
import multiprocessing
import re
import shlex
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from pcm.app.cli import main
from pcm.model.design import load_design

from .random_designs import CASES, random_design_toml

#: Under pytest-xdist (the README's test command) these tests stay on one worker, which
#: makes the reports once.
pytestmark = pytest.mark.xdist_group("design_reports")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples" / "designs").glob("*.toml"))
BUCKLING = sorted((ROOT / "examples" / "buckling").glob("*.toml"))
RANDOM = [f"random{case[0]}" for case in CASES]
NAMES = [p.stem for p in EXAMPLES + BUCKLING] + RANDOM
#: --jobs 1: the reports already run two at a time, one per core
QUICK = ["--grid", "3", "--load-steps", "8", "--jobs", "1"]
SECTIONS = ["Design parameters", "Nominal equilibrium",
            "Stiffness and conditioning at the reference state", "Workspace maps",
            "Critical loads", "Design summary"]


def _report(job):
    """One report by pcm.app.cli.main in this (worker) process: (exit code, stderr, report.md
    text, folder). A worker imports pcm and loads its kernels once for all its reports
    (a fresh process per report spent 4-5 s on that, a seventh of a report)."""
    design, out = job
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["report", "--design", str(design), "--out", str(out), *QUICK])
    md = (out / "report.md").read_text() if (out / "report.md").exists() else ""
    return code, err.getvalue(), md, out


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """{name: (exit code, stderr, report.md text, folder, design path)}."""
    root = tmp_path_factory.mktemp("design_reports")
    designs = list(EXAMPLES + BUCKLING)
    for case in CASES:
        path = root / f"random{case[0]}.toml"
        path.write_text(random_design_toml(*case))
        designs.append(path)
    # two worker processes (2 cores), started fresh (spawn: no state forked from here)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        done = list(pool.map(_report, [(d, root / d.stem) for d in designs]))
    return {d.stem: (*res, d) for d, res in zip(designs, done)}


@pytest.mark.parametrize("name", NAMES)
def test_report_exits_0_with_every_section(reports, name):
    """Exit 0 when every section is computed; else exit 3 with each section not computed
    and why on stderr (issue 32)."""
    code, stderr, md, out, design = reports[name]
    headings = re.findall(r"^## (\d+)\. (.+)$", md, flags=re.M)
    assert headings == [(str(i + 1), t) for i, t in enumerate(SECTIONS)]
    for fig in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md):
        assert (out / fig).stat().st_size > 5_000
    missing = re.findall(r"^Not computed: (.+)$", md, flags=re.M)
    assert code == (3 if missing else 0) and "Traceback" not in stderr, stderr
    for m in missing:
        assert f"not computed: {m}" in stderr, stderr
    if name in RANDOM or design.parent.name == "designs":
        assert not missing, missing
        assert "design_nominal.png" in md and "design_workspace_" in md
    else:   # the Euler columns and arches: one or two legs, some on a guided platform
        assert len(missing) <= 1
        assert all("platform guide holds" in m or "a map needs two prescribed" in m
                   for m in missing)


def table_after(md: str, marker: str) -> list[list[str]]:
    """The body rows (cells stripped) of the first markdown table after ``marker``."""
    lines = md[md.index(marker):].splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows[2:]


def numbers(rows, first=1) -> np.ndarray:
    return np.array([[float(c) for c in row[first:]] for row in rows])


def cli_json(capsys, args):
    code = main(args)
    out = capsys.readouterr().out
    return code, json.loads(out)


@pytest.mark.parametrize("name", NAMES)
def test_report_numbers_are_the_commands_numbers(reports, name, capsys):
    """Nominal IK lengths, J^b, K3 and the -z critical load of the report against the
    CLI's JSON for the same inputs, within the report's printed digits."""
    code, _, md, _, path = reports[name]
    assert code == (3 if "\nNot computed: " in md else 0)    # 3: a section left out
    d = load_design(path)
    design = ["--design", str(path)]
    lengths = re.search(r"forward kinematics at the lengths ([0-9. ]+) mm, unloaded", md)
    L = lengths.group(1).split()
    assert len(L) == d.n_legs
    # nominal inverse kinematics (6 decimals of mm)
    if d.nominal_position is not None and not d.platform_held:
        rows = table_after(md, "**Inverse kinematics at the nominal pose**")
        L_ik = numbers(rows)[:, 0]
        args = ["ik", *design, "--position", *map(str, d.nominal_position * 1e3),
                "--rotation", *map(str, np.degrees(d.nominal_rotation)), "--json"]
        for leg in range(7, d.n_legs + 1):
            args += ["--fixed-length", str(leg), rows[leg - 1][1]]
        code, ik = cli_json(capsys, args)
        assert code in (0, 3)
        np.testing.assert_allclose(L_ik, ik["lengths_mm"], rtol=0, atol=2e-6)
    # J^b, 4 decimals
    code, jac = cli_json(capsys, ["jacobian", *design, "--lengths", *L, "--json"])
    J_md = numbers(table_after(md, "**Manipulator Jacobian**"))
    np.testing.assert_allclose(J_md, jac["J_body"], rtol=0, atol=5.1e-5)
    # K3, 6 significant digits
    if not d.platform_held:
        code, st = cli_json(capsys, ["stiffness", *design, "--lengths", *L, "--json"])
        K_md = numbers(table_after(md, "K3, platform free to rotate:"))
        K = np.array(st["K3_N_per_mm"])
        np.testing.assert_allclose(K_md, K, rtol=5e-6, atol=1e-8 * np.abs(K).max())
    # the -z critical load, by the report's own command (4 decimals)
    commands = re.findall(r"^pcm buckle .*$", md, flags=re.M)
    row = next(r for r in table_after(md, "| load | critical load (N)") if r[0] == "-z")
    assert "--direction 0 0 -1 " in commands[0]
    code, c = cli_json(capsys, shlex.split(commands[0])[1:])
    kind = row[2] if not row[2].startswith("stable up to") else "none"
    assert c["kind"] == kind
    # issue 32: the torsion's moment in its own N mm column (load x the platform radius
    # its intro states), and whether the loads come on top of gravity, in words
    table = table_after(md, "| load | critical load (N)")
    r_mm = float(re.search(r"moment about \+z of ([0-9.e+-]+) N mm per N", md).group(1))
    for r in table:
        if r[0] == "torsion about +z" and r[1] not in ("-",):
            assert float(r[5]) == pytest.approx(float(r[1]) * r_mm, rel=1e-3)
        elif r[0] != "torsion about +z":
            assert r[-1] == "-"
    heavy = d.platform_mass > 0 or any(leg.rod.density > 0 for leg in d.legs)
    assert ("comes on top of gravity" in md) == bool(heavy and np.any(d.gravity))
    if kind != "none":
        assert abs(c["critical_load_N"] - float(row[1])) <= 5.1e-5
    # issue 32: the safe payload (-z) is the smaller of the stability and strain limits
    # and names the one that binds; with no yield_strain set it is the stability limit
    payload = re.search(r"^\*\*Largest safe payload\*\* .*$", md, flags=re.M)
    assert payload is not None
    payload = payload.group(0)
    limited = any(leg.rod.yield_strain for leg in d.legs)
    if kind == "none":
        assert "none below" in payload
    elif not limited:
        shown = float(re.search(r"\): ([0-9.e+-]+) N, set by the stability limit",
                                payload).group(1))
        assert shown == pytest.approx(float(row[1]), rel=1e-3)      # 4 digits
        assert "No yield_strain is set" in payload
    else:
        assert "set by the stability limit" in payload or "set by the strain limit" in payload


def test_a_guided_platform_at_a_pose_without_lengths_says_why(tmp_path):
    """A platform guide refuses inverse kinematics, so a [nominal] section with a pose
    but no lengths leaves the report without a reference state: the nominal section
    says so (exit 3), where it was an internal error (no solution to look at)."""
    text = (BUCKLING[0].parent / "euler_pinned_pinned.toml").read_text()
    path = tmp_path / "guided.toml"
    path.write_text("".join(line for line in text.splitlines(keepends=True)
                            if not line.startswith("lengths_mm")))
    assert load_design(path).nominal_lengths is None
    code, stderr, md, _ = _report((path, tmp_path / "report"))
    assert code == 3 and "Traceback" not in stderr, stderr
    assert re.search(r"^Not computed: the platform guide holds coordinates and \[nominal\] "
                     r"gives no lengths_mm", md, flags=re.M), md
