"""Fast warm-started solves along a trajectory (control loops, sweeps).

A :class:`Tracker` keeps the last three solutions and an approximate inverse Jacobian
between calls (refreshed from the exact one when needed, improved by Broyden's update
after every step), so that each new target costs a predictor, usually a few residual
evaluations and, now and then, a fresh Jacobian (see :func:`pcm.kernels.track_step`).
When that fast path fails, the target is solved by the solver's own policy, continued
from the last solution (:func:`pcm.statics.solve` with ``guess=``), so the tracker stays
on its branch or says it cannot. Units are SI, as in :mod:`pcm.statics`.
"""

from __future__ import annotations

import numpy as np

from . import kernels, statics
from .statics import (DEFAULT_MAX_ITER, DEFAULT_TOL, ConvergenceError, Solution, State,
                      Status)

__all__ = ["Tracker"]


class Tracker:
    """Follow a trajectory of poses (inverse kinematics) or of leg lengths (forward
    kinematics) from a converged starting solution.

    >>> robot = pcm.load_design()                                  # doctest: +SKIP
    >>> tr = Tracker(robot.inverse([0, 0.02, 0.48]).check())       # doctest: +SKIP
    >>> L = tr.inverse([0, 0.021, 0.481])                          # doctest: +SKIP

    The mode follows the starting solution: a 6-leg inverse kinematics solution tracks
    poses, a forward kinematics solution tracks lengths. Applied loads stay those of the
    starting solution. Each step stays on the starting solution's branch: a target the
    tracker cannot reach on it raises :class:`ConvergenceError` (the tracker keeps its
    last state, so the caller may retry with a smaller step). Steps skip the verdicts
    (stability, geometry) for speed; :meth:`solution` computes them.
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
        self.scales = statics._scales(d, start.lengths)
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
        self.nhist = np.array([0], dtype=np.int64)
        self._push()
        m = sum(kernels.leg_sizes(self.F[i])[0] for i in range(n)) + 6
        self.H = np.zeros((m, m))  # approximate inverse Jacobian (scaled)
        self.H_state = np.zeros(1, dtype=np.int64)
        self.info = np.zeros(kernels.INFO)
        self.status = Status.CONVERGED
        self.solves = 0
        self.fallbacks = 0
        self.jacobian_evaluations = 0
        self.quasi_newton_iterations = 0

    def _push(self) -> None:
        """Make the current state the latest in the history (after a fallback solve)."""
        for h in range(2, 0, -1):
            self.hist_X[h], self.hist_L[h] = self.hist_X[h - 1], self.hist_L[h - 1]
            self.hist_pc[h], self.hist_R[h] = self.hist_pc[h - 1], self.hist_R[h - 1]
        self.hist_X[0], self.hist_L[0] = self.X, self.L
        self.hist_pc[0], self.hist_R[0] = self.pc, self.Rp
        self.nhist[0] = min(self.nhist[0] + 1, 3)

    def _last(self) -> Solution:
        """The last converged state as a Solution (no verdicts): the fallback's guess."""
        st = State(design=self.design, lengths=self.hist_L[0], position=self.hist_pc[0],
                   rotation=self.hist_R[0], unknowns=self.hist_X[0],
                   force=self._start.force, moment=self._start.moment, steps=self.steps,
                   scheme=self._start.scheme)
        return statics.equilibrium(self.design, st, free=self.gfree, kind=self.kind,
                                   on_branch=True, tol=self.tol, verdicts=False)

    def _step(self, target) -> None:
        code = kernels.track_step(self.P, self.F, self.L, self.gfree, self.pc, self.Rp,
                                  self.rv, self.X, self.load, self.scales, self.steps,
                                  self.scheme, self.tol, self.max_iter, self.hist_X,
                                  self.hist_L, self.hist_pc, self.hist_R, self.nhist,
                                  self.H, self.H_state, self.info)
        self.solves += 1
        self.jacobian_evaluations += int(self.info[3])
        self.quasi_newton_iterations += int(self.info[4])
        self.status = statics._STATUS[int(code)]
        if self.status is Status.CONVERGED:
            return
        # the fast path failed: continue the last solution to the target
        self.fallbacks += 1
        kw = dict(force=self._start.force, moment=self._start.moment, guess=self._last(),
                  steps=self.steps, scheme=self._start.scheme, tol=self.tol,
                  max_iter=self.max_iter, verdicts=False, fallback=False)
        if self.mode == "inverse":
            sol = statics.inverse(self.design, target[0], target[1], **kw)
        else:
            sol = statics.forward(self.design, target, **kw)
        self.jacobian_evaluations += sol.jacobian_evaluations
        if not (sol.converged and sol.on_branch):
            raise ConvergenceError(sol)
        self.status = Status.CONVERGED
        self.X[:], self.L[:] = sol.unknowns, sol.lengths
        self.pc[:], self.Rp[:] = sol.position, sol.rotation
        self._push()

    def inverse(self, position, rotation=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Leg lengths (m) holding the platform-frame origin at ``position`` (m, base frame)
        with rotation vector ``rotation`` (rad), warm-started from the previous call.
        Returns a new array."""
        if self.mode != "inverse":
            raise ValueError("this tracker follows leg lengths: use forward()")
        self.pc[:] = position
        self.rv[:] = rotation  # the kernel sets Rp = exp(hat(rv))
        self._step((np.array(position, dtype=float), np.array(rotation, dtype=float)))
        return self.L.copy()

    def forward(self, lengths) -> tuple[np.ndarray, np.ndarray]:
        """Platform-frame origin (m, base frame) and rotation matrix (platform to base
        frame) for leg lengths (m), warm-started from the previous call. New arrays."""
        if self.mode != "forward":
            raise ValueError("this tracker follows poses: use inverse()")
        self.L[:] = lengths
        self._step(np.array(lengths, dtype=float))
        return self.pc.copy(), self.Rp.copy()

    def solution(self, verdicts: bool = True) -> Solution:
        """The current state as a full :class:`~pcm.statics.Solution`, with its verdicts
        (``verdicts=False`` skips stability and geometry); on the starting solution's
        branch by construction."""
        st = State(design=self.design, lengths=self.L, position=self.pc, rotation=self.Rp,
                   unknowns=self.X, force=self._start.force, moment=self._start.moment,
                   steps=self.steps, scheme=self._start.scheme)
        return statics.equilibrium(self.design, st, free=self.gfree, kind=self.kind,
                                   strategy="tracking", on_branch=True, tol=self.tol,
                                   verdicts=verdicts)
