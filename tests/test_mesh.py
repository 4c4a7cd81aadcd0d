"""Poses as transforms and rotations, and the robot as meshes (issue 36, item 4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import pcm
from pcm.app.mesh import SIDES, export_frames, export_mesh, robot_meshes

trimesh = pytest.importorskip("trimesh")   # the mesh extra (in the test extra)


@pytest.fixture(scope="module")
def tilted(prototype):
    return prototype.inverse([0.01, -0.005, 0.39], np.radians([6.0, -3.0, 12.0])).check()


def test_the_transform_is_the_rotation_vectors_exponential(tilted):
    """Solution.transform is [[R, p], [0, 1]] with R = exp(hat(rotvec)) as scipy's
    Rotation.from_rotvec builds it (1e-12), and its inverse [[R^T, -R^T p], [0, 1]]
    round-trips to 1e-12; Solution.rotation is the same rotation."""
    T = tilted.transform
    R = Rotation.from_rotvec(np.array(tilted.rotvec)).as_matrix()
    assert np.abs(T[:3, :3] - R).max() <= 1e-12
    assert np.array_equal(T[:3, 3], tilted.position) and np.array_equal(T[3], [0, 0, 0, 1])
    Tinv = np.eye(4)
    Tinv[:3, :3], Tinv[:3, 3] = R.T, -R.T @ tilted.position
    assert np.abs(Tinv @ T - np.eye(4)).max() <= 1e-12
    assert np.abs(tilted.rotation.as_matrix() - R).max() <= 1e-12


def test_poses_as_transforms_or_rotations_give_the_same_lengths(prototype, tilted):
    """Inverse kinematics at the pose given as a 4 x 4 transform, as a scipy Rotation or
    as a rotation matrix gives the lengths of the rotation vector's solve (1e-12 m: the
    same Newton iterates but for the rotation's round trip), and so does Tracker."""
    for kw in ({"position": tilted.transform}, {"position": tilted.position,
                                                "rotvec": tilted.rotation},
               {"position": tilted.position, "rotvec": tilted.R}):
        sol = prototype.inverse(**kw).check()
        assert np.abs(sol.lengths - tilted.lengths).max() <= 1e-12
    tr = pcm.Tracker(prototype.inverse([0, 0, 0.4]).check())
    assert np.abs(tr.inverse(tilted.transform) - tilted.lengths).max() <= 1e-9
    with pytest.raises(ValueError, match="not a rotation"):
        prototype.inverse([0, 0, 0.4], np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="carries its rotation"):
        prototype.inverse(tilted.transform, tilted.rotvec)


def _distance_to_polyline(points, line):
    """Each point's distance (k,) to the polyline ``line`` (m, 3)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pmi,mi->pm", points[:, None] - a, ab) / np.einsum(
        "mi,mi->m", ab, ab), 0, 1)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - nearest, axis=2).min(axis=1)


@pytest.mark.parametrize("suffix", [".glb", ".obj", ".stl"])
def test_exported_meshes_load_and_hug_the_rods(tilted, tmp_path, suffix):
    """The exported file loads with trimesh, with every part; each tube's ring vertices
    lie at the rod's radius from its centreline points (1e-12 m: rings in the rod's
    cross-section) and no vertex farther than the radius from the centreline polyline;
    the glTF keeps one named, coloured mesh per part."""
    path = export_mesh(tilted, tmp_path / f"robot{suffix}")
    loaded = trimesh.load(path)
    parts = robot_meshes(tilted)
    n_vertices = sum(len(v) for v, _, _ in parts.values())
    if suffix == ".glb":
        assert set(loaded.geometry) == set(parts)
        assert sum(len(g.vertices) for g in loaded.geometry.values()) == n_vertices
    else:
        assert len(loaded.vertices) > 0
    for i, (leg, st) in enumerate(zip(tilted.design.legs, tilted.rod_states())):
        v, _, _ = parts[f"leg {i + 1}"]
        r = leg.rod.diameter / 2
        rings = v[:-2].reshape(len(st.p), SIDES, 3)
        assert np.abs(np.linalg.norm(rings - st.p[:, None], axis=2) - r).max() <= 1e-12
        assert _distance_to_polyline(v, st.p).max() <= r * (1 + 1e-9)


def test_render_writes_a_mesh_and_refuses_an_unknown_suffix(tmp_path, capsys):
    from pcm.app.cli import main
    out = tmp_path / "robot.glb"
    assert main(["render", "--position", "0", "0", "400", "--mesh", str(out)]) == 0
    assert out.stat().st_size > 10_000 and f"mesh: {out}" in capsys.readouterr().out
    assert main(["render", "--position", "0", "0", "400", "--mesh", str(tmp_path / "r.ply")]) == 2
    assert ".glb, .obj, .stl" in capsys.readouterr().err


def test_a_simulation_exports_one_obj_a_frame(tmp_path):
    """export_frames writes frame_0000.obj, ... (every 5th of 41 time steps: 9 files),
    each loading with trimesh with its part (one leg: no plates); each tube's rings lie at the rod radius
    from the frame's centreline (1e-12 m: cross-sections by parallel transport, frames
    orthonormal to 1e-12), and the rod moves between the first and last frame (the
    load pulse of tests/test_plot.py's swaying wire)."""
    from pcm.app.mesh import _parts, _transported
    from pcm.solver import dynamics

    from .test_dynamics import one_leg, pulse
    d = one_leg()
    sim = dynamics.simulate(d, [0.25], 1 / 400, 0.1, alpha=-0.5,
                            load=pulse([0.05, 0.02, 0, 0, 0, 0], 0.05))
    paths = export_frames(sim, tmp_path / "frames", every=5)
    assert [p.name for p in paths] == [f"frame_{k:04d}.obj" for k in range(9)]
    for k, path in zip(range(0, len(sim.times), 5), paths):
        scene = trimesh.load(path, force="scene")
        assert set(scene.geometry) == {"leg 1"}        # one leg spans no plate
        p = np.asarray(sim.rods[k][0])
        R = _transported(p)
        assert np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max() < 1e-12  # orthonormal
        v = _parts(d, [p], [R], np.eye(3), "m")["leg 1"][0]
        rings = v[:-2].reshape(len(p), SIDES, 3)
        r = d.legs[0].rod.diameter / 2
        assert np.abs(np.linalg.norm(rings - p[:, None], axis=2) - r).max() <= 1e-12
    assert np.abs(np.asarray(sim.rods[-1][0]) - np.asarray(sim.rods[0][0])).max() > 1e-5


def test_simulate_writes_its_frames_as_meshes(tmp_path, capsys):
    """pcm simulate --mesh-frames DIR: one OBJ a time step (0.05 s at dt = 0.01 s: 6)."""
    from pcm.app.cli import main
    lengths = tmp_path / "L.csv"
    lengths.write_text("time_s," + ",".join(f"L{i}_mm" for i in range(1, 7)) + "\n"
                       "0,406,406,406,406,406,406\n0.05,407,406,406,406,406,406\n")
    out = tmp_path / "frames"
    assert main(["simulate", "--lengths-file", str(lengths), "--dt", "0.01", "--duration",
                 "0.05", "--mesh-frames", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [f"frame_{k:04d}.obj" for k in range(6)]
    assert f"mesh_frames: {out}" in capsys.readouterr().out
