"""Fast warm-started solves along a trajectory (control loops, sweeps).

A :class:`Tracker` keeps the last two solutions and an approximate inverse Jacobian
between calls (refreshed from the exact one when needed, improved by Broyden's update
after every step), so that each new target costs a predictor, usually a few residual
evaluations and, now and then, a fresh Jacobian. See :func:`pcm.kernels.track_step`. Units are SI, as in :mod:`pcm.statics`.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .statics import (DEFAULT_MAX_ITER, DEFAULT_TOL, ConvergenceError, Solution, Status,
                      _STATUS, _residual_blocks, _scales)

__all__ = ["Tracker"]


class Tracker:
    """Follow a trajectory of poses (inverse kinematics) or of leg lengths (forward
    kinematics) from a converged starting solution.

    >>> robot = pcm.load_design()                                  # doctest: +SKIP
    >>> tr = Tracker(robot.inverse([0, 0.02, 0.48]).check())       # doctest: +SKIP
    >>> L = tr.inverse([0, 0.021, 0.481])                          # doctest: +SKIP

    The mode follows the starting solution: a 6-leg inverse kinematics solution tracks
    poses, a forward kinematics solution tracks lengths. Applied loads stay those of the
    starting solution. A target that does not converge raises :class:`ConvergenceError`
    (the tracker keeps its last converged state, so the caller may retry with a smaller
    step).
    """

    def __init__(self, start: Solution, tol: float | None = None,
                 max_iter: int | None = None):
        start.check()
        d = start.design
        n = d.n_legs
        self.design = d
        self._start = start
        self.kind = start.kind
        self.mode = "inverse" if start.kind.startswith("inverse") else "forward"
        if self.mode == "inverse" and n != 6:
            raise ValueError("Tracker.inverse needs a 6-leg design (the pose is prescribed)")
        self.gfree = np.zeros(n + 6, dtype=bool)
        if self.mode == "inverse":
            self.gfree[:n] = True
        else:
            self.gfree[n:] = True
        self.P, self.F, _ = d.packed()
        self.load = d.load_vector(start.force, start.moment)
        self.scales = _scales(d, start.lengths)
        self.steps = start.steps
        self.scheme = kernels.SCHEME_NAMES.index(start.scheme)
        self.tol = DEFAULT_TOL if tol is None else float(tol)
        self.max_iter = DEFAULT_MAX_ITER if max_iter is None else int(max_iter)
        self.L = start.lengths.copy()
        self.X = start.unknowns.copy()
        self.pc = start.position.copy()
        self.Rp = start.rotation.copy()
        self.rv = np.zeros(3)
        self.hist_X = np.zeros((3, n, 6))
        self.hist_L = np.zeros((3, n))
        self.hist_pc = np.zeros((3, 3))
        self.hist_R = np.zeros((3, 3, 3))
        self.hist_X[0] = self.X
        self.hist_L[0] = self.L
        self.hist_pc[0] = self.pc
        self.hist_R[0] = self.Rp
        self.nhist = np.array([1], dtype=np.int64)
        m = sum(kernels.leg_sizes(self.F[i])[0] for i in range(n)) + 6
        self.H = np.zeros((m, m))  # approximate inverse Jacobian (scaled)
        self.H_state = np.zeros(1, dtype=np.int64)
        self.info = np.zeros(5)
        self.status = Status.CONVERGED
        self.solves = 0
        self.jacobian_evaluations = 0
        self.quasi_newton_iterations = 0

    def _step(self) -> None:
        code = kernels.track_step(self.P, self.F, self.L, self.gfree, self.pc, self.Rp,
                                  self.rv, self.X, self.load, self.scales, self.steps,
                                  self.scheme, self.tol, self.max_iter, self.hist_X,
                                  self.hist_L, self.hist_pc, self.hist_R, self.nhist,
                                  self.H, self.H_state, self.info)
        self.solves += 1
        self.jacobian_evaluations += int(self.info[3])
        self.quasi_newton_iterations += int(self.info[4])
        self.status = _STATUS[int(code)]
        if self.status is not Status.CONVERGED:
            failed = self.solution()
            # back to the last converged state
            self.X[:] = self.hist_X[0]
            self.L[:] = self.hist_L[0]
            self.pc[:] = self.hist_pc[0]
            self.Rp[:] = self.hist_R[0]
            raise ConvergenceError(failed)

    def inverse(self, position, rotation=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Leg lengths (m) holding the platform-frame origin at ``position`` (m, base frame)
        with rotation vector ``rotation`` (rad), warm-started from the previous call. Returns a new array."""
        if self.mode != "inverse":
            raise ValueError("this tracker follows leg lengths: use forward()")
        self.pc[:] = position
        self.rv[:] = rotation  # the kernel sets Rp = exp(hat(rv))
        self._step()
        return self.L.copy()

    def forward(self, lengths) -> tuple[np.ndarray, np.ndarray]:
        """Platform-frame origin (m, base frame) and rotation matrix (platform to base
        frame) for leg lengths (m), warm-started from the previous call. New arrays."""
        if self.mode != "forward":
            raise ValueError("this tracker follows poses: use inverse()")
        self.L[:] = lengths
        self._step()
        return self.pc.copy(), self.Rp.copy()

    def solution(self) -> Solution:
        """The current state as a full :class:`~pcm.statics.Solution`."""
        r_all = np.zeros((self.design.n_legs, 12))
        bal = np.zeros(6)
        n = self.design.n_legs
        A = np.zeros((n, 6, 6))
        B = np.zeros((n, 6, 7))
        C = np.zeros((n, 6, 6))
        D = np.zeros((6, n + 6))
        Y = np.zeros((kernels.MAXDIR + 1, kernels.ST))
        W = np.zeros(kernels.WORK_SHAPE)
        bal = kernels.evaluate(self.P, self.F, self.L, self.X, self.pc, self.Rp, self.load,
                               self.scales, self.steps, self.scheme, False, False, r_all,
                               A, B, C, D, Y, W)
        sol = Solution(design=self.design, kind=self.kind, status=self.status,
                       iterations=int(self.info[0]), residual=float(self.info[1]),
                       residuals={}, lengths=self.L.copy(), position=self.pc.copy(),
                       rotation=self.Rp.copy(), unknowns=self.X.copy(),
                       force=self._start.force, moment=self._start.moment,
                       steps=self.steps, tol=self.tol, strategy="tracking",
                       scheme=self._start.scheme)
        sol.residuals.update(_residual_blocks(self.design, self.F, r_all, bal, self.scales))
        return sol
