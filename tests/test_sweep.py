"""Batch sweeps on executors: local threads/processes and a Dask LocalCluster."""

import concurrent.futures as cf

import numpy as np
import pytest

import pcm
from pcm.analysis.sweep import solve_path, sweep


def _poses():
    z = np.linspace(0.38, 0.42, 6)
    poses = np.zeros((8, 6))
    poses[:6, 2] = z
    poses[:6, 5] = np.radians(np.linspace(-5, 5, 6))
    # beyond reach: the platform 5 cm above the base, twisted by 172 deg (the legs would
    # have to coil); it starts a chunk of 3 below, so it gets no warm start from a
    # neighbour (from one, the solver can follow a branch of coiled legs)
    poses[6] = [0.0, 0.0, 0.05, 0.0, 0.0, 3.0]
    poses[7] = [0.0, 0.0, 0.40, 0.0, 0.0, 0.0]
    return poses


def test_sweep_marks_unreachable_points_and_matches_single_solves(prototype, tmp_path):
    """A thread-pool sweep with a deliberately unreachable pose: the sweep finishes, the
    bad point is marked and counted, the others equal single IK solves (1e-9 m)."""
    poses = _poses()
    with cf.ThreadPoolExecutor(2) as ex:
        res = sweep(prototype, poses=poses, executor=ex, chunk_size=3)
    assert res.n_failed == 1 and not res.converged[6]
    assert np.all(np.isnan(res.lengths[6]))
    for i in (0, 3, 7):
        ref = prototype.inverse(poses[i, :3], poses[i, 3:]).check()
        assert np.abs(res.lengths[i] - ref.lengths).max() < 1e-9
    res.to_csv(tmp_path / "s.csv")
    res.to_npz(tmp_path / "s.npz")
    assert (tmp_path / "s.csv").read_text().count("\n") == 9
    assert np.load(tmp_path / "s.npz")["converged"].sum() == 7
    assert "1 failed" in res.summary()


def test_sweep_forward_on_default_process_pool(prototype):
    from pcm.app import paper
    L = paper.TABLE_I_LENGTHS_MM[:4] * 1e-3
    res = sweep(prototype, lengths=L)
    assert res.n_failed == 0
    assert np.abs(res.position[3] - prototype.forward(L[3]).position).max() < 1e-9


def test_sweep_on_dask_local_cluster(prototype):
    """The same sweep through a Dask distributed client's executor (pcm-robotics[dask])."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = sweep(prototype, poses=_poses(), executor=client.get_executor(),
                    chunk_size=3)
    assert res.n_failed == 1 and not res.converged[6]


def test_sweep_input_errors(prototype):
    with pytest.raises(ValueError, match="exactly one"):
        sweep(prototype)
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        sweep(prototype, poses=np.zeros((3, 5)))


def _every_point_equals_a_single_solve(design, res, single):
    """Each point of ``res`` against the single solve ``single(i)`` (both at tol 1e-12):
    lengths within 1e-9 mm, tensions within 1e-9 N, the same verdicts."""
    for i in range(res.converged.size):
        ref = single(i)
        assert res.converged[i] == ref.converged, i
        if not ref.converged:
            continue
        assert np.abs(res.lengths[i] - ref.lengths).max() * 1e3 < 1e-9, i
        assert np.abs(res.tensions[i] - ref.tensions).max() < 1e-9, i
        assert res.stable[i] == ref.stable and res.admissible[i] == ref.admissible, i
        assert res.flags[i] == tuple(f.value for f in ref.flags), i
        assert abs(res.clearance[i] - ref.clearance) * 1e3 < 1e-9, i


def test_sweep_equals_single_solves_at_every_point(prototype):
    """An IK path of 30 poses in chunks of 10 (3 cold solves, 27 points continued in
    compiled chains): every point equals a single cold IK at the same tolerance, lengths
    to 1e-9 mm and tensions (the actuator forces, computed in one place for both) to
    1e-9 N. The tolerance 1e-12 (scaled) puts both solves within ~1e-10 mm of the root;
    at the default 1e-10 they agree to ~1e-8 mm."""
    P = np.zeros((30, 6))
    P[:, 0] = np.linspace(-0.01, 0.02, 30)
    P[:, 2] = np.linspace(0.38, 0.42, 30)
    P[:, 5] = np.radians(np.linspace(0.0, 12.0, 30))
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(prototype, poses=P, executor=ex, chunk_size=10, tol=1e-12)
    assert res.n_failed == 0 and res.verdicts
    _every_point_equals_a_single_solve(
        prototype, res, lambda i: prototype.inverse(P[i, :3], P[i, 3:], tol=1e-12))


def test_sweep_equals_single_solves_with_spherical_bases():
    """Spherical (pinned) bases: the rod's base tangent tilts, so the tension is n(0)
    along the tilted tangent, not along the hole axis (sweep once took the hole axis:
    0.022 N off). FK over 24 actuations in chunks of 8: every point equals a single cold
    FK (1e-9 mm, 1e-9 N)."""
    from .conftest import paired_design
    d = paired_design(base_joint="spherical")
    L0 = d.inverse([0, 0, 0.4]).check().lengths
    t = np.linspace(0.0, 1.0, 24)[:, None]
    L = L0 + 0.012 * t * np.array([1, -1, 0.5, 0, -0.5, 1])
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(d, lengths=L, executor=ex, chunk_size=8, tol=1e-12)
    assert res.n_failed == 0
    tilt = [np.degrees(np.arccos(s.base_tangents[:, 2].min()))
            for s in (d.forward(L[-1]),)]
    assert tilt[0] > 1.0  # the tangents do tilt, so a hole-axis tension would be off
    _every_point_equals_a_single_solve(d, res, lambda i: d.forward(L[i], tol=1e-12))


def test_sweep_verdicts_equal_single_solves_through_the_instability(prototype):
    """An IK twist at z = 400 mm from rz = 60 to 100 deg in chunks of 9 (legs 2, 4 and 6
    buckle with their ends held near 90 deg, see test_verdicts): the chains' verdicts
    (compiled per point: the platform's Schur complement from the legs' structured
    blocks, and the legs' scans) equal those of single cold solves (the dense Jacobian
    solved by numpy) at every point: stable, admissible, flags, clearance to 1e-9 mm;
    the path crosses from stable to unstable."""
    P = np.zeros((27, 6))
    P[:, 2] = 0.4
    P[:, 5] = np.radians(np.linspace(60.0, 100.0, 27))
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(prototype, poses=P, executor=ex, chunk_size=9, tol=1e-12)
    assert res.n_failed == 0
    assert res.stable[0] and not res.stable[-1]
    _every_point_equals_a_single_solve(
        prototype, res, lambda i: prototype.inverse(P[i, :3], P[i, 3:], tol=1e-12))


def test_sweep_down_through_the_base_never_jumps_branches(prototype):
    """The platform lowered from z = 400 mm to -100 mm in 5 mm steps, one chunk: the
    branch from the nominal pose ends on the way down (near z = 20 mm), where the only
    equilibria left loop through the base plate. No chained point may land on another
    branch as if it were this one (tangent steps and follow() are accepted only in the
    Newton-Kantorovich regime). The independent check is solve_path (the path followed
    point by point in Python, each a warm-started continuation): every point the sweep
    puts on the branch is on solve_path's branch with the same lengths (1e-9 mm), the
    branch points come first, and the last point is flagged distant and through the
    base."""
    P = np.zeros((101, 6))
    P[:, 2] = np.linspace(0.4, -0.1, 101)
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(prototype, poses=P, executor=ex, chunk_size=101, tol=1e-12)
    path = solve_path(prototype, poses=P, tol=1e-12)
    on = np.array([c and "distant_branch" not in f for c, f in zip(res.converged, res.flags)])
    on_path = np.array([c and "distant_branch" not in f
                        for c, f in zip(path.converged, path.flags)])
    k = int(on.sum())
    assert 60 < k < 90 and on[:k].all() and not on[k:].any()
    assert on_path[:k].all()
    assert np.abs(res.lengths[:k] - path.lengths[:k]).max() * 1e3 < 1e-9
    assert {"distant_branch", "through_base"} <= set(res.flags[100])


def _map_poses(N, seed):
    """N random poses of the benchmark's map (benchmarks/workspace.py: x, y within 30 mm,
    z 370-450 mm, tilts within 10 deg, twist within 20 deg), chained greedily by nearest
    neighbour in those scales: the map's spacing (about 0.4 scaled between neighbours
    for 10,000 poses; coarser here, so continuation does the work)."""
    rng = np.random.default_rng(seed)
    scale = np.array([0.03, 0.03, 0.04, *np.radians([10, 10, 20])])
    centre = np.array([0, 0, 0.41, 0, 0, 0])
    P = centre + scale * rng.uniform(-1, 1, (N, 6))
    order, left = [0], set(range(1, N))
    while left:
        j = min(left, key=lambda i: np.sum(((P[i] - P[order[-1]]) / scale) ** 2))
        order.append(j)
        left.remove(j)
    return P[order]


@pytest.mark.parametrize("kind", ["inverse", "forward"])
def test_sweep_without_verdicts_equals_single_solves(prototype, kind):
    """A map without verdicts, inverse kinematics (each tangent steered by the last
    point's continuation Jacobian, coarse grid) and forward kinematics on the same
    poses' lengths (the exact Jacobian): every point equals a single cold solve at tol
    1e-12, lengths and pose to 1e-9 mm, tensions to 1e-9 N."""
    P = _map_poses(40, seed=3)
    opts = dict(chunk_size=40, tol=1e-12, verdicts=False)
    with cf.ThreadPoolExecutor(1) as ex:
        if kind == "inverse":
            res = sweep(prototype, poses=P, executor=ex, **opts)
            single = [prototype.inverse(p[:3], p[3:], tol=1e-12, verdicts=False) for p in P]
        else:
            L = np.array([prototype.inverse(p[:3], p[3:]).check().lengths for p in P])
            res = sweep(prototype, lengths=L, executor=ex, **opts)
            single = [prototype.forward(li, tol=1e-12, verdicts=False) for li in L]
    assert res.n_failed == 0
    for i, ref in enumerate(single):
        assert ref.converged, i
        assert np.abs(res.lengths[i] - ref.lengths).max() * 1e3 < 1e-9, i
        assert np.abs(res.position[i] - ref.position).max() * 1e3 < 1e-9, i
        assert np.abs(res.tensions[i] - ref.tensions).max() < 1e-9, i


def test_a_path_takes_the_solve_options(tmp_path, capsys):
    """`pcm ik --poses P.csv --scheme rk4 --steps 30`: the options reach every row's
    solve. Each row equals a single cold inverse solve with the same options (both to
    tol 1e-10: 4e-8 mm of a leg, so within 2e-7 mm), and differs from the default
    RK6/20 answer by the schemes' discretisation difference (well above that)."""
    import json

    from pcm.app.cli import main
    poses_mm = np.array([[0, 0, 400, 0, 0, 0], [3, -2, 395, 2, 0, 5], [6, -4, 390, 4, 0, 10]])
    path = tmp_path / "P.csv"
    path.write_text("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n" +
                    "\n".join(",".join(map(str, r)) for r in poses_mm) + "\n")
    assert main(["ik", "--poses", str(path), "--scheme", "rk4", "--steps", "30",
                 "--start", "straight", "--json"]) == 0
    got = np.array(json.loads(capsys.readouterr().out)["lengths_mm"])
    d = pcm.load_design()
    for row, p in zip(got, poses_mm):
        one = d.inverse(p[:3] * 1e-3, np.radians(p[3:]), scheme="rk4", steps=30).check()
        rk6 = d.inverse(p[:3] * 1e-3, np.radians(p[3:])).check()
        assert np.abs(row - one.lengths * 1e3).max() < 2e-7
        assert np.abs(row - rk6.lengths * 1e3).max() > 1e-6


def test_solve_options_reach_forward_inverse_sweep_and_tracker(prototype):
    """One SolveOptions value runs a single solve, a sweep and a tracker as the keywords
    of the same names do: an RK4/30 inverse solve from options equals the keyword solve
    (the same solve: to 1e-12 mm), and differs from the default RK6/20 answer by more
    than the 4e-8 mm of the tolerance (the schemes' discretisation difference); a keyword
    given beside options wins; a sweep's points equal single solves with those options
    (both to tol 1e-10, so within 2e-7 mm); a tracker refuses options on another grid
    than its start's."""
    opts = pcm.SolveOptions(scheme="rk4", steps=30, start="straight")
    pose = (np.array([0.004, -0.002, 0.395]), np.radians([2.0, 0.0, 5.0]))
    a = prototype.inverse(*pose, options=opts).check()
    b = prototype.inverse(*pose, scheme="rk4", steps=30, start="straight").check()
    assert (a.steps, a.scheme) == (30, "rk4") and a.strategy_record.method == "straight start"
    assert np.abs(a.lengths - b.lengths).max() * 1e3 < 1e-12
    assert np.abs(a.lengths - prototype.inverse(*pose).lengths).max() * 1e3 > 1e-6
    assert prototype.inverse(*pose, options=opts, steps=10).steps == 10
    poses = np.array([[0, 0, 0.4, 0, 0, 0], [0.003, 0.001, 0.398, 0.01, 0, 0.02]])
    res = sweep(prototype, poses=poses, options=opts, executor=cf.ThreadPoolExecutor(1))
    for row, p in zip(res.lengths, poses):
        one = prototype.inverse(p[:3], p[3:], scheme="rk4", steps=30).check()
        assert np.abs(row - one.lengths).max() * 1e3 < 2e-7
    tr = pcm.Tracker(a, options=pcm.SolveOptions(tol=1e-11))
    assert tr.tol == 1e-11
    with pytest.raises(ValueError, match="options.steps"):
        pcm.Tracker(a, options=pcm.SolveOptions(steps=20))


def test_the_strategy_is_a_record_whose_sentence_is_the_message(prototype):
    """How a solve started is data (Solution.strategy_record, JSON strategy_record) and
    the sentence of Solution.strategy is made from it: a warm solve far from its guess
    is continued in several steps, which the record counts."""
    s = prototype.inverse([0, 0, 0.4]).check()
    far = prototype.inverse([0.1, 0.05, 0.45], np.radians([0, 8, 0]), guess=s).check()
    r = far.strategy_record
    assert r.method == "continuation from the guess" and r.steps > 1
    assert far.strategy == f"continuation from the guess in {r.steps} steps"
    assert far.to_dict()["strategy_record"]["steps"] == r.steps
    assert s.to_dict()["strategy_record"] == pcm.Strategy("beam start").to_dict()


def test_one_batched_result_serves_sweeps_paths_and_maps(prototype):
    """A workspace slice, a path and a sweep over the same four poses are one class
    (pcm.solver.batch.Batch), with the same per-point values: lengths within 2e-7 mm
    (each solved to tol 1e-10, about 4e-8 mm), the IK pose reached (within 1e-7 mm of
    the input), the same JSON keys but the slice's axes, and counts made once."""
    from pcm.analysis.workspace import workspace_slice
    from pcm.solver.batch import Batch
    ws = workspace_slice(prototype, ("x", "y"), (-0.01, 0.01), (-0.01, 0.01), grid=2)
    poses = ws.inputs.reshape(-1, 6)
    path = solve_path(prototype, poses=poses)
    sw = sweep(prototype, poses=poses, executor=cf.ThreadPoolExecutor(1))
    assert type(ws) is type(path) is type(sw) is Batch is pcm.SweepResult
    assert ws.shape == (2, 2) and path.shape == sw.shape == (4,)
    for other in (path, sw):
        assert np.abs(ws.lengths.reshape(-1, 6) - other.lengths).max() * 1e3 < 2e-7
    assert np.abs(ws.position - ws.inputs[..., :3]).max() * 1e3 < 1e-7
    keys = set(ws.to_dict()) - {"vary", "a_values_mm", "b_values_mm"}
    assert keys == set(path.to_dict()) == set(sw.to_dict())
    assert (ws.n_failed, ws.n_flagged, path.n_failed) == (0, 0, 0)
    with pytest.raises(AttributeError, match="no grid"):
        path.vary


def test_the_results_share_one_protocol(prototype):
    """Every result a command prints is a pcm.solver.results.Result (to_dict, text,
    to_csv), so the CLI prints and writes them one way."""
    from pcm.analysis import loading, sensitivity
    from pcm.analysis.continuation import Branch
    from pcm.solver.dynamics import Simulation
    from pcm.solver.modes import Modes
    from pcm.solver.results import Result
    sol = prototype.forward([0.406] * 6).check()
    made = [sol, solve_path(prototype, lengths=[[0.406] * 6]),
            sensitivity.stiffness(sol), sensitivity.manipulator_jacobian(sol),
            loading.load_sweep(prototype, [0.406] * 6, [0, 0, -1], 1.0, 2)]
    assert all(isinstance(r, Result) for r in made)
    for cls in (Branch, Simulation, Modes):
        assert all(callable(getattr(cls, m, None)) for m in ("to_dict", "text", "to_csv"))


def test_a_design_sent_to_a_worker_takes_its_packed_arrays_and_references():
    """A design pickled (to a sweep's or a report's worker process) after a solve takes
    its packed arrays, read-only as the compiled kernels take them, and the solver's
    reference configurations with it, so a worker's first solve does not solve the
    reference again; its answer equals the original's to the bit (the same arithmetic)."""
    import pickle

    from pcm.engine import packing
    d = pcm.load_design()
    s = d.inverse([0.0, 0.01, 0.4])
    copy = pickle.loads(pickle.dumps(d))
    p = packing.pack(copy)
    assert p is not packing.pack(d) and not p.P.flags.writeable
    assert p.memo.keys() == packing.pack(d).memo.keys() and p.memo["references"]
    again = copy.inverse([0.0, 0.01, 0.4])
    assert np.array_equal(again.lengths, s.lengths) and again.strategy == s.strategy
