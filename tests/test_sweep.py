"""Batch sweeps on executors: local threads/processes and a Dask LocalCluster."""

import concurrent.futures as cf

import numpy as np
import pytest

from pcm.sweep import sweep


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
    from pcm import paper
    L = paper.TABLE_I_LENGTHS_MM[:4] * 1e-3
    res = sweep(prototype, lengths=L)
    assert res.n_failed == 0
    assert np.abs(res.position[3] - prototype.forward(L[3]).position).max() < 1e-9


def test_sweep_on_dask_local_cluster(prototype):
    """The same sweep through a Dask distributed client's executor (pcm[dask])."""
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
