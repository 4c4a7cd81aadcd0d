"""The pcm command, in-process and as a subprocess."""

import json
import subprocess
import sys

import numpy as np
import pytest

from pcm.app.cli import main


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_ik_json_in_process(capsys):
    code, d = run_json(capsys, ["ik", "--position", "0", "0", "400"])
    assert code == 0 and d["converged"]
    assert d["lengths_mm"] == pytest.approx([405.2824] * 6, abs=1e-3)
    assert np.abs(d["tensions_N"]).max() < 1e-9
    for key in ("position_mm", "rotation_deg", "residual", "iterations"):
        assert key in d


def test_fk_json_in_process_matches_ik(capsys):
    code, ik = run_json(capsys, ["ik", "--position", "5", "-3", "410", "--rotation", "2", "-4",
                                 "6"])
    assert code == 0
    code, fk = run_json(capsys, ["fk", "--lengths", *[repr(x) for x in ik["lengths_mm"]]])
    assert code == 0
    assert fk["position_mm"] == pytest.approx([5, -3, 410], abs=1e-6)
    assert fk["rotation_deg"] == pytest.approx([2, -4, 6], abs=1e-6)


def test_table_output(capsys):
    assert main(["fk", "--lengths", "406", "406", "406", "406", "406", "406"]) == 0
    out = capsys.readouterr().out
    assert "converged" in out and "length (mm)" in out and "tension (N)" in out


@pytest.mark.parametrize("argv, text", [
    (["fk", "--lengths", "406", "406"], "6 legs, got 2 lengths"),
    (["fk", "--lengths", "406", "406", "406", "406", "406", "-1"], "leg 6 length must be > 0"),
    (["fk", "--lengths", "406", "406", "406", "406", "406", "nan"], "finite"),
    (["ik", "--position", "0", "0"], "expected 3 argument"),
    (["ik", "--position", "0", "0", "400", "--design", "/no/such.toml"], "cannot read"),
    (["fk", "--lengths", "a"], "invalid float"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, text):
    with pytest.raises(SystemExit) if "invalid" in text or "argument" in text else _noop():
        code = main(argv)
        assert code == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err


class _noop:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def test_unreachable_pose_exits_1_with_residual(capsys):
    """A pose past a fold of the IK branch (found by continuation: leg 6's length runs
    away as the pose approaches it): no equilibrium, and the CLI says so."""
    code = main(["ik", "--position", "36.9", "18.0", "414.1", "--rotation", "-6.7", "-10.2",
                 "28.2"])
    err = capsys.readouterr().err
    assert code == 1
    assert "not converged" in err and "mm" in err


def test_subprocess_json_roundtrip():
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "fk", "--lengths", "406", "406",
                        "426", "406", "406", "426", "--json"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["converged"] and len(d["tensions_N"]) == 6
    # Table I configuration 4 translates the platform along +x with no rotation
    assert d["position_mm"][0] > 50 and abs(d["position_mm"][1]) < 1e-6
    bad = subprocess.run([sys.executable, "-m", "pcm.app.cli", "fk", "--lengths", "1"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_jacobian_json(capsys):
    """pcm jacobian prints J^b in the paper's units (6 rows x 6 legs)."""
    from .test_sensitivity import PAPER_JB
    code, d = run_json(capsys, ["jacobian", "--lengths", *["406"] * 6])
    assert code == 0
    Jb = np.array(d["J_body"])
    assert Jb.shape == (6, 6) and np.abs(Jb - PAPER_JB).max() < 0.025


def test_stiffness_json(capsys):
    """pcm stiffness: K3 equals the library's (N/m -> N/mm), and K6 is 6 x 6."""
    import pcm
    from pcm.analysis import stiffness
    code, d = run_json(capsys, ["stiffness", "--lengths", *["406"] * 6])
    assert code == 0
    K = stiffness(pcm.load_design().forward(np.full(6, 0.406)))
    assert np.array(d["K3_N_per_mm"]) == pytest.approx(K["K3"] / 1000, rel=1e-9)
    assert np.array(d["K6"]).shape == (6, 6) and "N/mm" in d["K6_units"]


def test_subprocess_jacobian():
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "jacobian", "--lengths",
                        *["406"] * 6, "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(json.loads(r.stdout)["J_body"]) == 6


def test_render_png_in_process_and_subprocess(capsys, tmp_path):
    """pcm render writes a real picture (not blank) from lengths (FK) or a pose (IK)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.image import imread
    out = tmp_path / "bend.png"
    code = main(["render", "--lengths", "386", "386", "406", "426", "426", "406", "--out",
                 str(out), "--color-by", "axial", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["figure"] == str(out)
    img = imread(out)
    assert img.std() > 0.05
    out2 = tmp_path / "tilt.png"
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "render", "--position", "0", "0",
                        "400", "--rotation", "10", "0", "0", "--out", str(out2)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert imread(out2).std() > 0.05


SUBPROCESS_CASES = [
    (["ik", "--position", "0", "0", "400", "--json"], "lengths_mm"),
    (["fk", "--lengths", *["406"] * 6, "--json"], "position_mm"),
    (["jacobian", "--lengths", *["406"] * 6, "--json"], "J_body"),
    (["stiffness", "--lengths", *["406"] * 6, "--json"], "K3_N_per_mm"),
    (["workspace", "--vary", "x", "y", "--range", "-10", "10", "-10", "10", "--grid", "2",
      "--json"], "lengths_mm"),
    (["load", "--lengths", *["406"] * 6, "--direction", "0", "0", "-1", "--max", "2",
      "--load-steps", "2", "--json"], "steps"),
    (["buckle", "--lengths", *["406"] * 6, "--direction", "0", "0", "-1", "--max", "2",
      "--load-steps", "2", "--json"], "critical_load_N"),
    (["design", "check", "examples/designs/tripod.toml", "--json"], None),
]


@pytest.mark.parametrize("argv, key", SUBPROCESS_CASES, ids=[c[0][0] for c in SUBPROCESS_CASES])
def test_every_command_as_a_subprocess(argv, key):
    """Each command run as a user runs it: exit 0 and a JSON object with its key."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", *argv], capture_output=True,
                       text=True, timeout=600, cwd=root)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert key is None or key in d


def test_report_in_process(tmp_path, capsys, monkeypatch):
    """pcm report --design in-process on a 3-leg design (the paper's report runs as a
    subprocess in test_report.py): the design report's sections, none of the paper's. On
    a terminal it prints a line per stage; elsewhere nothing."""
    from pathlib import Path

    from .test_progress import FakeTTY
    root = Path(__file__).resolve().parents[1]
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    # --jobs 1: the maps in this process, with their bars (worker processes show none)
    code = main(["report", "--out", str(tmp_path), "--design",
                 str(root / "examples" / "designs" / "tripod.toml"), "--grid", "3",
                 "--load-steps", "8", "--jobs", "1"])
    assert code == 0
    md = (tmp_path / "report.md").read_text()
    assert md.startswith("# pcm design report: tripod") and "Table I" not in md
    assert "## 1. Design parameters" in md and "## 6. Design summary" in md
    lines = tty.getvalue().split("\n")
    stages = [x for x in lines if x.startswith("pcm: [")]
    bars = [x for x in lines if x.startswith("\r")]     # a bar redrawn in place
    assert stages[0].startswith("pcm: [0.") and stages[0].endswith("] Design parameters ...")
    for title in ("Nominal equilibrium", "Workspace maps", "Critical loads", "Design summary"):
        assert any(x.endswith(f"] {title} ...") for x in stages), title
    assert set(lines[:-1]) == set(stages) | set(bars) and lines[-1] == ""
    assert any("grid points:" in x for x in bars) and any("load steps:" in x for x in bars)


def test_report_bad_options(tmp_path, capsys):
    assert main(["report", "--out", str(tmp_path), "--grid", "1"]) == 2
    assert "--grid: expected 2..201, got 1" in capsys.readouterr().err
    assert main(["report", "--out", str(tmp_path), "--load-steps", "0"]) == 2
    assert "--load-steps: expected 1..10000" in capsys.readouterr().err


def _read_csv(path):
    import csv
    with open(path, newline="") as f:
        return list(csv.reader(f))


POSE_COLUMNS = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]


@pytest.mark.parametrize("argv", [
    ["fk", "--lengths", "406", "406", "426", "406", "406", "426", "--force", "0", "0", "-1"],
    ["ik", "--position", "5", "-3", "410", "--rotation", "2", "-4", "6"],
], ids=["fk", "ik"])
def test_solution_csv_one_row_per_leg_equals_the_json(capsys, tmp_path, argv):
    out = tmp_path / "legs.csv"
    code, d = run_json(capsys, argv + ["--csv", str(out)])
    assert code == 0 and d["table"] == str(out)
    head, *rows = _read_csv(out)
    assert head == ["leg", "length_mm", "tension_N", "base_fx_N", "base_fy_N", "base_fz_N",
                    "base_mx_Nmm", "base_my_Nmm", "base_mz_Nmm"] + POSE_COLUMNS
    assert [int(r[0]) for r in rows] == [1, 2, 3, 4, 5, 6]
    v = np.array([[float(x) for x in r[1:]] for r in rows])
    assert v[:, 0] == pytest.approx(d["lengths_mm"], rel=1e-8)
    assert v[:, 1] == pytest.approx(d["tensions_N"], rel=1e-8, abs=1e-12)
    assert v[:, 2:5] == pytest.approx(np.array(d["base_force_N"]), rel=1e-8, abs=1e-12)
    assert v[:, 5:8] == pytest.approx(np.array(d["base_moment_Nmm"]), rel=1e-8, abs=1e-9)
    pose = d["position_mm"] + d["rotation_deg"]
    assert v[:, 8:] == pytest.approx(np.tile(pose, (6, 1)), rel=1e-8, abs=1e-12)
    if argv[0] == "ik":
        assert v[0, 8:] == pytest.approx([5, -3, 410, 2, -4, 6], abs=1e-9)


def test_jacobian_csv_equals_the_json(capsys, tmp_path):
    out = tmp_path / "jb.csv"
    code, d = run_json(capsys, ["jacobian", "--lengths", *["406"] * 6, "--csv", str(out)])
    assert code == 0
    head, *rows = _read_csv(out)
    assert head == ["matrix", "row"] + [f"L{i}_mm" for i in range(1, 7)]
    assert [r[:2] for r in rows] == [["J_body", x] for x in ("vx_mm", "vy_mm", "vz_mm",
                                                           "wx_deg", "wy_deg", "wz_deg")]
    Jb = np.array([[float(x) for x in r[2:]] for r in rows])
    assert Jb == pytest.approx(np.array(d["J_body"]), rel=1e-8, abs=1e-12)


def test_stiffness_csv_as_a_subprocess_equals_the_json(tmp_path):
    """pcm stiffness --csv run as a user runs it: K, K with rotation held (rotation
    columns empty) and K6 in one table, equal to the --json matrices."""
    out = tmp_path / "k.csv"
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "stiffness", "--lengths", "386",
                        "386", "406", "426", "426", "406", "--csv", str(out), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    head, *rows = _read_csv(out)
    assert head == ["matrix", "row"] + POSE_COLUMNS
    forces = ["Fx_N", "Fy_N", "Fz_N"]
    wrench = forces + ["Mx_Nmm", "My_Nmm", "Mz_Nmm"]
    assert [r[:2] for r in rows] == ([["K3", x] for x in forces]
                                     + [["K3_rotation_held", x] for x in forces]
                                     + [["K6", x] for x in wrench])
    assert all(r[5:] == ["", "", ""] for r in rows[:6])

    def num(rs, k):
        return np.array([[float(x) for x in r[2:2 + k]] for r in rs])

    for got, key in ((num(rows[:3], 3), "K3_N_per_mm"),
                     (num(rows[3:6], 3), "K3_rotation_held_N_per_mm"),
                     (num(rows[6:], 6), "K6")):
        assert got == pytest.approx(np.array(d[key]), rel=1e-8, abs=1e-9)


@pytest.mark.parametrize("command", ["fk", "ik", "jacobian", "stiffness"])
def test_csv_unwritable_path_exits_2_with_one_line(capsys, tmp_path, command):
    where = ["--position", "0", "0", "400"] if command == "ik" else ["--lengths", *["406"] * 6]
    bad = tmp_path / "no" / "dir" / "t.csv"
    assert main([command, *where, "--csv", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"pcm: error: --csv: cannot write {bad} (No such file or directory)\n"
