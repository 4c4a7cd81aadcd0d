"""Trajectory tracking (warm starts, predictor, Broyden) against independent solves."""

import numpy as np
import pytest

import pcm
from pcm.tracking import Tracker


def test_tracked_ik_equals_fresh_solves(prototype):
    """Along a path of 1 mm steps (and back, where the predictor overshoots), every
    tracked IK solution equals a fresh tight solve at the same pose within 1e-6 mm."""
    k = np.r_[np.arange(0, 15), np.arange(13, -1, -1)]
    poses = [np.array([0.0, 0.02 + 0.001 * i, 0.48 + 0.001 * i]) for i in k]
    tr = Tracker(prototype.inverse(poses[0]).check())
    for p in poses[1:]:
        L = tr.inverse(p)
        ref = prototype.inverse(p, tol=1e-13).check()
        assert np.abs(L - ref.lengths).max() * 1e3 < 1e-6
    assert tr.jacobian_evaluations < len(poses)  # most solves need no Jacobian
    s = tr.solution()
    assert s.converged and s.residual_blocks["position_mm"] < 1e-6


def test_tracked_fk_with_load_equals_fresh_solves(prototype):
    """FK tracking with a platform load: poses equal fresh solves within 1e-6 mm."""
    F = np.array([0.2, -0.1, -1.0])
    L0 = np.full(6, 0.406)
    tr = Tracker(prototype.forward(L0, force=F).check())
    for i in range(1, 8):
        L = L0 + 0.001 * i * np.array([1, 1, 0, -1, -1, 0])
        p, R = tr.forward(L)
        ref = prototype.forward(L, force=F, tol=1e-13).check()
        assert np.abs(p - ref.position).max() * 1e3 < 1e-6
        assert np.abs(R - ref.R).max() < 1e-8


def test_failed_target_raises_and_keeps_state(prototype):
    tr = Tracker(prototype.inverse([0, 0, 0.4]).check())
    before = tr.inverse([0, 0, 0.401])
    with pytest.raises(pcm.ConvergenceError):
        tr.inverse([0.5, 0.5, -0.2], [2.0, 2.0, 2.0])  # far and twisted: no equilibrium near
    assert np.allclose(tr.solution(verdicts=False).lengths, before)
    again = tr.inverse([0, 0, 0.402])  # still usable
    assert np.abs(again - prototype.inverse([0, 0, 0.402]).lengths).max() < 1e-9
