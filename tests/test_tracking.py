"""Trajectory tracking (warm starts, predictor, Broyden) against independent solves."""

import numpy as np
import pytest

import pcm
from pcm.solver.tracking import Tracker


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


def _history(gs, unknowns, n=6):
    """A track_step history bundle (newest first) for IK: given position gs[j] (3,), and
    unknowns[j] filling the leg unknowns and the lengths."""
    depth = pcm.engine.kernels.HISTORY
    hX = np.zeros((depth, n, 6))
    hL = np.zeros((depth, n))
    hp = np.zeros((depth, 3))
    hR = np.tile(np.eye(3), (depth, 1, 1))
    for j, (g, u) in enumerate(zip(gs, unknowns)):
        hX[j] = u
        hL[j] = u[:, 0]
        hp[j] = g
    return hX, hL, hp, hR, np.array([len(gs)], dtype=np.int64)


@pytest.mark.parametrize("steps", [(1.0, 1.0, 1.0, 1.0), (1.0, 1.3, 0.8, 1.2)])
def test_predictor_is_exact_for_cubic_paths(steps):
    """Unknowns that are a cubic polynomial of the distance along a straight path of given
    positions are predicted exactly (Lagrange extrapolation through the last four
    solutions; unequal steps included), to rounding."""
    from pcm.engine.kernels.chains import _predict
    rng = np.random.default_rng(3)
    coef = rng.normal(size=(4, 6, 6))
    d = np.array([0.3, -0.2, 0.9]) * 1e-3
    s = -np.cumsum((0.0,) + steps[1:])  # nodes of the four solutions, newest at 0
    target = steps[0]
    f = lambda t: sum(coef[p] * t ** p for p in range(4))  # noqa: E731
    gs = [np.array([0, 0.02, 0.48]) + t * d for t in s]
    gfree = np.zeros(12, dtype=bool)
    gfree[:6] = True  # IK: lengths free, pose given
    X = np.zeros((6, 6))
    L = np.zeros(6)
    pc = np.array([0, 0.02, 0.48]) + target * d
    _predict(gfree, _history(gs, [f(t) for t in s]), X, L, pc, np.eye(3))
    assert np.abs(X - f(target)).max() < 1e-11 * np.abs(coef).sum()
    assert np.abs(L - f(target)[:, 0]).max() < 1e-11 * np.abs(coef).sum()


@pytest.mark.parametrize("nodes", [6, 8])
def test_predictor_fits_a_quartic_by_least_squares(nodes):
    """With more stored solutions than five, the prediction is the least-squares quartic
    through them evaluated at the target: against numpy.polyfit / polyval (an
    independent fit, by LAPACK's least squares) on values that are not a polynomial, and
    exact for a quartic path. Unequal steps along a straight path of given positions."""
    from pcm.engine.kernels.chains import _predict
    assert pcm.engine.kernels.HISTORY >= nodes
    rng = np.random.default_rng(5)
    s = -np.cumsum(np.r_[0.0, rng.uniform(0.8, 1.2, nodes - 1)])  # newest at 0
    target = 1.1
    d = np.array([0.3, -0.2, 0.9]) * 1e-3
    gs = [np.array([0, 0.02, 0.48]) + t * d for t in s]
    gfree = np.zeros(12, dtype=bool)
    gfree[:6] = True
    vals = rng.normal(size=(nodes, 6, 6))
    X = np.zeros((6, 6))
    L = np.zeros(6)
    pc = np.array([0, 0.02, 0.48]) + target * d
    _predict(gfree, _history(gs, vals), X, L, pc, np.eye(3))
    fit = np.polyfit(s, vals.reshape(nodes, -1), 4)
    ref = np.array([np.polyval(fit[:, c], target) for c in range(36)]).reshape(6, 6)
    assert np.abs(X - ref).max() < 1e-11 * np.abs(vals).max()
    coef = rng.normal(size=(5, 6, 6))
    quartic = [sum(coef[p] * t ** p for p in range(5)) for t in s]
    _predict(gfree, _history(gs, quartic), X, L, pc, np.eye(3))
    exact = sum(coef[p] * target ** p for p in range(5))
    assert np.abs(X - exact).max() < 1e-11 * np.abs(coef).sum() * 8 ** 4


def test_predictor_lowers_its_order_at_a_turn():
    """Where the path turns back (the older solutions are not behind the newer ones), only
    the newest two are used: a linear extrapolation."""
    from pcm.engine.kernels.chains import _predict
    d = np.array([0.0, 1e-3, 1e-3])
    nodes = [0.0, -1.0, 0.0, 1.0]  # ... 1, 0, -1, 0 (newest): the path came back
    vals = [np.full((6, 6), 2.0 + t ** 3) for t in nodes]
    gs = [np.array([0, 0.02, 0.48]) + t * d for t in nodes]
    gfree = np.zeros(12, dtype=bool)
    gfree[:6] = True
    X = np.zeros((6, 6))
    L = np.zeros(6)
    _predict(gfree, _history(gs, vals), X, L, np.array([0, 0.02, 0.48]) + d, np.eye(3))
    assert np.allclose(X, 2 * vals[0] - vals[1], atol=1e-14)
