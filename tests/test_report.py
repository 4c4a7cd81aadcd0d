"""pcm report and pcm workspace: the main job produces everything the issue lists."""

import csv
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from pcm.app.cli import main


def test_report_has_figures_tables_and_discussion(tmp_path):
    """The README's main job: report.md with >= 8 figures (PNG files present), all 14
    Table I rows, J^b and K beside the paper's values, and the discussion."""
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "report", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "report.md").read_text()
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert len(figs) >= 8
    assert all((tmp_path / f).stat().st_size > 10_000 for f in figs)
    rows = [line for line in md.splitlines() if re.match(r"\| (\d+) \| \d{3} \d{3}", line)]
    assert len(rows) == 14 and "NOT CONVERGED" not in md
    for text in ("**pcm**", "**paper**", "**pcm - paper**", "Investigation", "radius",
                 "Summary of differences", "17.0", "122.0", "405.2824",
                 "critical load, buckle (N)", "continuation (N)", "limit point",
                 "# Design report: prototype", "## 13. Critical loads"):
        assert text in md, text
    assert "Not computed" not in md
    tensions = re.search(r"axial tensions ([^N]*) N", md).group(1)   # noise shown as 0
    assert tensions == ", ".join(["0.000000"] * 6)
    # Table I shows all six pose coordinates: configuration 2 (legs 1, 3, 5 shortened)
    # twists about z and, by its 120 degree symmetry, does nothing else (x, y, rx, ry 0)
    row2 = next(line for line in md.splitlines() if line.startswith("| 2 | 386 406"))
    x, y, z, rx, ry, rz = map(float, row2.split("|")[3:9])
    assert (x, y, rx, ry) == (0.0, 0.0, 0.0, 0.0) and abs(rz) > 10
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "fk", "--lengths", "386", "406",
                        "386", "406", "386", "406", "--json"], capture_output=True, text=True)
    fk = json.loads(r.stdout)
    assert abs(fk["rotation_deg"][2] - rz) <= 0.005 and abs(fk["position_mm"][2] - z) <= 0.005
    # the summary's numbers are the sections' own
    jb = re.search(r"fits equal legs of ([0-9.]+) mm best, ([0-9.]+) mm shorter", md)
    assert jb and float(jb.group(2)) == pytest.approx(406 - float(jb.group(1)), abs=0.051)
    assert re.search(r"printed matrix fits best at " + re.escape(jb.group(1)) + " mm", md)


def test_workspace_json_and_csv(capsys, tmp_path):
    """(x, y) slice: every point converged and the paper's symmetry, legs 1 and 4, 2 and
    5, 3 and 6 equal, holds within 1e-6 mm and 1e-6 N (40 RK6 steps; it is exact in the
    continuous model, see pcm.app.report.WORKSPACE_STEPS)."""
    out = tmp_path / "xy.csv"
    code = main(["workspace", "--vary", "x", "y", "--range", "-60", "60", "-60", "60",
                 "--grid", "5", "--steps", "40", "--json", "--csv", str(out)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["failed"] == 0 and d["points"] == 25
    L = np.array(d["lengths_mm"])
    T = np.array(d["tensions_N"])
    for i in range(3):
        assert np.abs(L[..., i] - L[..., i + 3]).max() < 1e-6
        assert np.abs(T[..., i] - T[..., i + 3]).max() < 1e-6
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 25 and rows[0]["converged"] == "true" and "L1_mm" in rows[0]


def test_workspace_z_rz_symmetry(capsys):
    """(z, rz) slice: legs 1, 3, 5 and legs 2, 4, 6 need equal lengths and tensions (the
    120 degree symmetry, exact in the discrete model too: 1e-9 mm)."""
    code = main(["workspace", "--vary", "z", "rz", "--range", "340", "460", "-40", "40",
                 "--grid", "4", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["failed"] == 0
    L = np.array(d["lengths_mm"])
    for i, j in ((0, 2), (2, 4), (1, 3), (3, 5)):
        assert np.abs(L[..., i] - L[..., j]).max() < 1e-9


def test_workspace_bad_input(capsys):
    assert main(["workspace", "--vary", "x", "x", "--range", "0", "1", "0", "1"]) == 2
    assert main(["workspace", "--vary", "x", "y", "--range", "1", "0", "0", "1"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_workspace_warm_starts_never_land_on_a_looped_branch(prototype):
    """A coarse slice (60 mm between grid points) warm-starts each IK from a distant
    neighbour; one such start used to converge to a looped branch (a leg of 1505 mm,
    reported as converged). Every point now equals a cold IK of its own pose (1e-6 mm),
    the branch a user gets from `pcm ik`."""
    from pcm.analysis.workspace import workspace_slice
    ws = workspace_slice(prototype, ("x", "y"), (-0.06, 0.06), (-0.06, 0.06), grid=3)
    assert ws.converged.all()
    for i, x in enumerate(ws.a):
        for j, y in enumerate(ws.b):
            cold = prototype.inverse([x, y, 0.4]).check()
            assert np.abs(ws.lengths[i, j] - cold.lengths).max() * 1e3 < 1e-6


def test_a_slice_with_no_converged_point_says_so(prototype):
    """A slice entirely out of reach (the platform 0.3 to 0.4 m below the base plate):
    every point fails, and the text says that no point converged instead of ranges of NaN (and numpy
    warns of nothing)."""
    import warnings

    from pcm.analysis.workspace import workspace_slice
    ws = workspace_slice(prototype, ("x", "z"), (-0.01, 0.01), (-0.4, -0.3), grid=2)
    assert not ws.converged.any()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        text = ws.text()
    assert "0 converged, 4 failed" in text and "no point converged" in text


def test_a_fig7_configuration_stable_throughout_is_not_computed(prototype):
    """A Fig. 7 configuration stable up to the largest load swept has no buckling mode
    to draw: the section says so (NotComputed), where it was an internal error."""
    from pcm.app.report import _fig7_config
    from pcm.app.report_writer import NotComputed
    with pytest.raises(NotComputed, match="stable up to 0.5 N"):
        _fig7_config(prototype, 1, 0.5)


def test_parallel_report_equals_the_serial_one(tmp_path):
    """pcm report --jobs 2 (workspace maps and critical loads computed by worker
    processes ahead of their sections) writes the same report.md, byte for byte, and
    the same figures, as --jobs 1 (all in one process): the tripod's design report, 3 x 3
    maps. (The paper report, measured once: equal too, 50 s against 73 s.)"""
    from pathlib import Path
    tripod = Path(__file__).resolve().parents[1] / "examples" / "designs" / "tripod.toml"
    outs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}"
        # one date for both, should the runs straddle midnight
        r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "report", "--design",
                            str(tripod), "--out", str(out), "--grid", "3", "--load-steps",
                            "8", "--jobs", jobs], capture_output=True, text=True,
                           timeout=600, env=dict(os.environ, SOURCE_DATE_EPOCH="946684800"))
        assert r.returncode == 0, r.stderr
        outs.append(out)
    serial, parallel = ((o / "report.md").read_text() for o in outs)
    assert serial == parallel and "design_workspace_" in serial
    assert " on 2000-01-01 from " in serial      # 946684800 s after 1970: 2000-01-01 UTC
    assert sorted(p.name for p in outs[0].glob("*.png")) == \
        sorted(p.name for p in outs[1].glob("*.png"))


def test_report_date_follows_source_date_epoch(monkeypatch):
    """SOURCE_DATE_EPOCH (the reproducible-builds convention) sets the report's date:
    0 s is 1970-01-01, 946684800 s is 2000-01-01 (UTC); a value that is not whole
    seconds is bad input, named."""
    from pcm.app.report_writer import report_date
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    assert report_date() == "1970-01-01"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "946684800")
    assert report_date() == "2000-01-01"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "soon")
    with pytest.raises(ValueError, match="SOURCE_DATE_EPOCH"):
        report_date()


def test_report_jobs_must_be_positive(capsys):
    assert main(["report", "--out", "unused", "--jobs", "0"]) == 2
    assert "--jobs: expected at least 1, got 0" in capsys.readouterr().err


def test_auto_jobs_is_the_cores_at_most_four(monkeypatch):
    """jobs="auto" (pcm report's default): a pool of min(cores, 4) workers; 1 core: no
    pool; a bad value is an error."""
    from pcm.app import report_writer
    for cores, workers in ((1, None), (2, 2), (16, 4)):
        monkeypatch.setattr(os, "cpu_count", lambda: cores)
        with report_writer.worker_pool("auto") as pool:
            assert (pool and pool.workers) == workers
    for bad in (0, "all"):
        with pytest.raises(ValueError, match="at least 1 or 'auto'"):
            with report_writer.worker_pool(bad):
                pass
