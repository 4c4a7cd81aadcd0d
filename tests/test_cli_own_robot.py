"""Designs other than the prototype from the command line: free coordinates for n < 6
legs, prescribed lengths for n > 6, and paths of poses or lengths from CSV files."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.app import designinfo
from pcm.model import so3
from pcm.app.cli import main
from pcm.model.poses import POSE_NAMES

EXAMPLES = Path(__file__).parents[1] / "examples" / "designs"
QUAD = str(EXAMPLES / "quad.toml")
OCTO = str(EXAMPLES / "octo.toml")
POSE_HEADER = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_rows(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


# ------------------------------------------------------------------ more than six legs

def test_octo_ik_with_two_fixed_lengths(capsys):
    """The issue's command: legs 7 and 8 prescribed, the pose held; FK at the answer's
    lengths (an independent solve with all eight lengths given) returns the pose."""
    code, d, _ = run_json(capsys, ["ik", "--design", OCTO, "--fixed-length", "7", "300",
                                   "--fixed-length", "8", "300", "--position", "0", "0",
                                   "300"])
    assert code == 0 and d["converged"] and d["flags"] == []
    assert d["lengths_mm"][6:] == [300.0, 300.0]
    assert d["position_mm"] == pytest.approx([0, 0, 300], abs=1e-9)
    design = pcm.load_design(OCTO)
    fk = design.forward(np.array(d["lengths_mm"]) * 1e-3).check()
    assert fk.position * 1e3 == pytest.approx([0, 0, 300], abs=1e-6)
    assert np.degrees(np.abs(fk.rotvec)).max() < 1e-6


@pytest.mark.parametrize("argv, words", [
    ([], ["--fixed-length", "give 2", "got 0"]),
    (["--fixed-length", "7", "300"], ["give 2", "got 1"]),
    (["--fixed-length", "9", "300", "--fixed-length", "8", "300"], ["numbered 1..8", "9"]),
    (["--fixed-length", "7", "300", "--fixed-length", "7", "301"], ["leg 7 given twice"]),
    (["--fixed-length", "7", "-3", "--fixed-length", "8", "300"], ["> 0 mm"]),
    (["--free", "x"], ["--free", "8 legs"]),
])
def test_octo_errors_speak_cli(capsys, argv, words):
    code = main(["ik", "--design", OCTO, "--position", "0", "0", "300"] + argv)
    err = capsys.readouterr().err
    assert code == 2
    for w in words:
        assert w in err
    assert "lengths={" not in err and "free=" not in err


def test_fixed_length_refused_for_six_legs(capsys):
    assert main(["ik", "--position", "0", "0", "400", "--fixed-length", "7", "300"]) == 2
    assert "more than 6 legs" in capsys.readouterr().err


# ------------------------------------------------------------------ fewer than six legs

def _fd_rate_map(design, h=1e-6):
    """(6, n) d[x, y, z (m), rx, ry, rz (rad)] / dL by central differences of FK at the
    nominal lengths: the rate map free_sets takes from the implicit-function Jacobian."""
    L0 = design.nominal_lengths
    cols = []
    for i in range(design.n_legs):
        poses = []
        for s in (1, -1):
            L = L0.copy()
            L[i] += s * h
            fk = design.forward(L, tol=1e-13, verdicts=False).check()
            poses.append(np.r_[fk.position, fk.rotvec])
        cols.append((poses[0] - poses[1]) / (2 * h))
    return np.array(cols).T


def test_quad_free_sets_match_finite_differences():
    """The condition numbers that decide which coordinates can be left free, against the
    same rate map from finite differences of forward kinematics (rotations scaled by the
    mean leg length, as free_sets does)."""
    design = pcm.load_design(QUAD)
    G = _fd_rate_map(design)
    G[3:] *= np.mean(design.nominal_lengths)
    sets = designinfo.free_sets(design)
    assert len(sets) == 15  # C(6, 2)
    for f in sets:
        rows = [POSE_NAMES.index(c) for c in POSE_NAMES if c not in f["free"]]
        sv = np.linalg.svd(G[rows], compute_uv=False)
        if f["valid"]:
            # FD truncation (h^2) and solver noise (1e-13 / 1e-6) are ~1e-7 relative
            assert f["condition"] == pytest.approx(sv[0] / sv[-1], rel=1e-4)
        else:  # singular: the FD block is singular to its noise (sv[-1] ~ 1e-7 sv[0])
            assert sv[-1] / sv[0] < 1e-5
    assert [" ".join(f["free"]) for f in sets if f["valid"]] == ["x y", "x rx", "y ry",
                                                                 "rx ry"]


def test_quad_check_names_the_set_ik_uses(capsys):
    code, info, _ = run_json(capsys, ["design", "check", QUAD])
    assert code == 0 and info["ik_free"] == ["x", "y"]
    assert main(["design", "check", QUAD]) == 0
    assert "valid --free sets: x y; x rx; y ry; rx ry" in capsys.readouterr().out
    # pcm ik without --free uses that set: the other four coordinates are held as given
    pose = ["--position", "5", "3", "250", "--rotation", "2", "1", "3"]
    code, d, _ = run_json(capsys, ["ik", "--design", QUAD] + pose)
    assert code == 0 and d["flags"] == []
    assert d["position_mm"][2] == pytest.approx(250, abs=1e-9)
    assert d["rotation_deg"] == pytest.approx([2, 1, 3], abs=1e-9)
    code, explicit, _ = run_json(capsys, ["ik", "--design", QUAD, "--free", "x", "y"] + pose)
    assert explicit["lengths_mm"] == d["lengths_mm"]
    # and forward kinematics at its lengths finds the same pose
    design = pcm.load_design(QUAD)
    fk = design.forward(np.array(d["lengths_mm"]) * 1e-3).check()
    assert fk.position * 1e3 == pytest.approx(d["position_mm"], abs=1e-6)
    assert np.degrees(so3.log(fk.R.T @ so3.exp(np.radians(d["rotation_deg"])))) == \
        pytest.approx([0, 0, 0], abs=1e-6)


def test_quad_poorly_controlled_set_is_warned_and_lands_far(capsys):
    """--free rz x prescribes y, z, rx and ry, which this pattern's four lengths cannot
    set independently (the rate map's block is singular): a warning naming the sets that
    work, and an answer whose free coordinates land far from the pose asked (x 5 mm, rz
    3 deg asked; the well-posed set x y finds x within 3 mm of it)."""
    code, d, err = run_json(capsys, ["ik", "--design", QUAD, "--position", "5", "3", "250",
                                     "--rotation", "2", "1", "3", "--free", "rz", "x"])
    assert "warning: --free rz x" in err and "x y; x rx; y ry; rx ry" in err
    condition = float(err.split("condition number ")[1].split(")")[0])
    assert condition > 1e8
    assert code == 3 and "distant_branch" in d["flags"]
    assert abs(d["position_mm"][0] - 5) > 20 or abs(d["rotation_deg"][2] - 3) > 20


@pytest.mark.parametrize("free, words", [(["rz"], ["exactly 2", "got rz"]),
                                          (["x", "x"], ["exactly 2"])])
def test_quad_free_errors(capsys, free, words):
    assert main(["ik", "--design", QUAD, "--position", "0", "0", "250", "--free",
                 *free]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words) and "free=" not in err


# ------------------------------------------------------------------ paths from files

def _path_poses():
    t = np.linspace(0.0, 1.0, 200)
    rows = np.c_[30 * np.sin(2 * np.pi * t), 30 * np.cos(2 * np.pi * t) - 30,
                 400 + 20 * t, 8 * np.sin(4 * np.pi * t), 5 * t, 10 * np.sin(2 * np.pi * t)]
    rows[57] = [0, 0, 20, 0, 0, 0]  # the platform 20 mm over the base: out of reach
    return rows


def test_ik_poses_path_equals_single_solves(tmp_path, capsys):
    """The Done-when: 200 poses in, 200 rows out, each equal to a single cold `pcm ik`
    within 1e-6 mm; the unreachable row is marked and the path goes on."""
    poses = _path_poses()
    src, out = tmp_path / "poses.csv", tmp_path / "out.csv"
    write_rows(src, POSE_HEADER, [[repr(float(v)) for v in row] for row in poses])
    code = main(["ik", "--poses", str(src), "--csv", str(out)])
    captured = capsys.readouterr()
    assert code == 1 and "rows 58;" in captured.err
    rows = read_rows(out)
    assert len(rows) == 200
    assert rows[57]["converged"] == "false" and rows[57]["L1_mm"] == "nan"
    assert rows[58]["converged"] == "true" and rows[58]["on_branch"] == "true"
    for i, row in enumerate(rows):
        if i == 57:
            continue
        assert row["converged"] == "true" and row["flags"] == ""
        argv = ["ik", "--position", *(repr(float(v)) for v in poses[i, :3]), "--rotation",
                *(repr(float(v)) for v in poses[i, 3:])]
        code, single, _ = run_json(capsys, argv)
        assert code == 0
        got = [float(row[f"L{k}_mm"]) for k in range(1, 7)]
        assert np.abs(np.array(got) - single["lengths_mm"]).max() < 1e-6
        assert [float(row[c]) for c in POSE_HEADER] == pytest.approx(
            single["position_mm"] + single["rotation_deg"], abs=1e-6)


def test_fk_lengths_file_reads_an_ik_path_back(tmp_path, capsys):
    """An IK path's CSV (its L1_mm .. L6_mm columns) is an FK path's input; FK returns the
    poses IK was asked for."""
    poses = _path_poses()[:40:3]
    src, ik_out, fk_out = (tmp_path / n for n in ("p.csv", "ik.csv", "fk.csv"))
    write_rows(src, POSE_HEADER, poses.tolist())
    assert main(["ik", "--poses", str(src), "--csv", str(ik_out)]) == 0
    capsys.readouterr()
    code, d, _ = run_json(capsys, ["fk", "--lengths-file", str(ik_out), "--csv", str(fk_out)])
    assert code == 0 and d["converged"] == [True] * len(poses)
    assert np.c_[d["position_mm"], d["rotation_deg"]] == pytest.approx(poses, abs=1e-6)
    assert len(read_rows(fk_out)) == len(poses)


def test_quad_path_uses_the_default_free_set(tmp_path, capsys):
    src = tmp_path / "p.csv"
    write_rows(src, POSE_HEADER, [[0, 0, 250 + k, k, 0, 0] for k in range(5)])
    code, d, _ = run_json(capsys, ["ik", "--design", QUAD, "--poses", str(src)])
    assert code == 0 and d["converged"] == [True] * 5
    assert [p[2] for p in d["position_mm"]] == pytest.approx([250, 251, 252, 253, 254],
                                                             abs=1e-9)


@pytest.mark.parametrize("text, words", [
    ("x_mm,y_mm,z_mm,rx_deg,ry_deg\n0,0,400,0,0\n", ["line 1", "missing", "rz_deg"]),
    ("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,400,0,0,0\n0,0,abc,0,0,0\n",
     ["line 3", "z_mm", "'abc'"]),
    ("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n", ["no data rows"]),
    ("", ["empty file"]),
])
def test_path_file_errors(tmp_path, capsys, text, words):
    src = tmp_path / "p.csv"
    src.write_text(text)
    assert main(["ik", "--poses", str(src)]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err


def test_path_file_missing(tmp_path, capsys):
    assert main(["fk", "--lengths-file", str(tmp_path / "none.csv")]) == 2
    assert "--lengths-file: cannot read" in capsys.readouterr().err


def test_position_and_poses_are_exclusive(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["ik", "--position", "0", "0", "400", "--poses", "p.csv"])
    assert e.value.code == 2
