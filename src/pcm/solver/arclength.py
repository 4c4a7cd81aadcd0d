"""The corrector of pseudo-arclength continuation in the load (solver wing): the path's
residual, Jacobian and steps on the forward kinematics state, so that the analysis
(:mod:`pcm.analysis.continuation`: predictor, step control, folds, branch switching)
never handles a state's private unknowns or the engine's scales.

The load F = lambda * direction (N, base frame, at the platform-frame origin; with a
moment lambda * moment_direction, N m) is an unknown beside the forward kinematics
unknowns u; the scaled variables are the solver's scaled unknowns and lambda / fs (fs
the force scale of :func:`pcm.solver.statics.scales`). A path state is a tuple (X, pc,
R, lambda): the leg unknowns (opaque), the platform origin (m) and rotation, and the
load magnitude (N).
"""

from __future__ import annotations

import numpy as np

from ..model.design import Design
from . import statics
from .results import Solution, State

__all__ = ["LoadPath", "correct", "load_derivative", "tangent"]


def load_derivative(sol: Solution, direction, mdir=None) -> np.ndarray:
    """d r / d(lambda / fs) (scaled residual rows, as :func:`pcm.solver.statics.jacobian`'s) for
    the load lambda * (direction, mdir) at ``sol`` (fs the force scale): the balance rows
    only, zero where a guide holds the platform."""
    d = sol.design
    nx = sum(statics.unknown_sizes(d))
    _, fs, ms = statics.scales(sol)
    rl = np.zeros(nx + 6)
    rl[nx:nx + 3] = -np.asarray(direction, float)
    rl[nx + 3:] = -(np.zeros(3) if mdir is None else np.asarray(mdir, float)) * fs / ms
    rl[nx:][d.held_mask] = 0.0
    return rl


class LoadPath:
    """The scaled residual, its Jacobian and updates of one design's FK state, as
    (X, pc, R, lambda): the kernels' leg unknowns (opaque here), the platform pose and
    the load magnitude (N)."""

    def __init__(self, design: Design, lengths, direction, mdir, sol: Solution):
        self.d = design
        self.L = np.asarray(lengths, dtype=float).copy()
        self.dir = direction
        self.mdir = np.zeros(3) if mdir is None else mdir
        self.scales = statics.scales(sol)
        self.steps = sol.steps
        self.scheme = sol.scheme
        n = design.n_legs
        self.nx = sum(statics.unknown_sizes(design))
        self.cols = np.r_[0:self.nx, self.nx + n:self.nx + n + 6]
        self.r_lam = load_derivative(sol, self.dir, self.mdir)

    def _state(self, X, pc, R, lam) -> State:
        return State(design=self.d, lengths=self.L, _x=X, position=pc, R=R,
                     force=lam * self.dir, moment=lam * self.mdir, steps=self.steps,
                     scheme=self.scheme)

    def eval(self, X, pc, R, lam):
        r, J = statics.jacobian(self._state(X, pc, R, lam))
        return r, np.column_stack([J[:, self.cols], self.r_lam])

    def step(self, X, pc, R, lam, du):
        """State moved by the scaled increment du (leg unknowns, pc, psi, lambda / fs)."""
        s = statics.moved(self._state(X, pc, R, lam), du[:-1])
        return (s._x.copy(), s.position.copy(), s.R.copy(),
                lam + du[-1] * self.scales[1])

    def state(self, sol: Solution):
        """(X, pc, R, lambda) of a solution: the path's state."""
        return (sol._x.copy(), sol.position.copy(), sol.R.copy(),
                float(sol.force @ self.dir))

    def solution(self, X, pc, R, lam) -> Solution:
        """The Solution (with its verdicts) of the corrected point (X, pc, R, lam), polished
        by Newton; a point of the traced path, whose branch is the path's own
        (``on_branch`` None)."""
        return statics.equilibrium(self.d, self._state(X, pc, R, lam),
                                   strategy="continuation")


def tangent(A, prev):
    """Unit null vector of the (m, m + 1) matrix A, oriented along prev: with prev, the
    solution of [A; prev^T] t = e_(m+1), normalised (one LU solve; it exists while prev is
    not orthogonal to the null vector, as along a path of short steps); without prev, or
    where that system is singular, the last right singular vector of A (an SVD, 20-100x
    dearer at the sizes of a PCM)."""
    if prev is not None:
        e = np.zeros(A.shape[1])
        e[-1] = 1.0
        try:
            t = np.linalg.solve(np.vstack([A, prev]), e)
        except np.linalg.LinAlgError:
            t = None
        if t is not None and np.all(np.isfinite(t)):
            return t / np.linalg.norm(t)  # t . prev = 1 > 0: oriented
    t = np.linalg.svd(A)[2][-1]
    if prev is not None and t @ prev < 0:
        t = -t
    return t


def correct(path, state, t, ds, tol, max_iter=8):
    """Newton on [r = 0; t . (delta) = ds] from the predictor; None if it fails."""
    X0, pc0, R0, lam0 = state
    X, pc, R, lam = path.step(X0, pc0, R0, lam0, ds * t)
    acc = ds * t.copy()
    for _ in range(max_iter):
        r, A = path.eval(X, pc, R, lam)
        g = t @ acc - ds
        if not np.all(np.isfinite(r)):
            return None
        if np.abs(r).max() <= tol and abs(g) <= 1e-8 * max(ds, 1e-12):
            return (X, pc, R, lam), A
        try:
            du = np.linalg.solve(np.vstack([A, t]), -np.concatenate([r, [g]]))
        except np.linalg.LinAlgError:
            return None
        X, pc, R, lam = path.step(X, pc, R, lam, du)
        acc += du
    return None
