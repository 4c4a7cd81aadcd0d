"""Fast warm-started solves along a trajectory (control loops, sweeps).

A :class:`Tracker` keeps the last few solutions (polynomial extrapolation) and an
approximate inverse Jacobian between calls (the solver layer's
:class:`pcm.solver.statics.TrackState`), so that each new
target costs a predictor, usually a few residual evaluations and, now and then, a fresh
Jacobian. When that fast path fails, the target is solved by the solver's own policy,
continued from the last solution (:func:`pcm.solver.statics.solve` with ``guess=``), so the
tracker stays on its branch or says it cannot. Units are SI, as in :mod:`pcm.solver.statics`.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from ..model.poses import as_pose
from . import statics
from .results import (DEFAULT_MAX_ITER, DEFAULT_TOL, ConvergenceError, Solution,
                      SolveOptions, Status)

__all__ = ["Tracker", "MODES"]

#: What a tracker follows: "inverse" (poses; 6-leg designs) or "forward" (leg lengths).
MODES = ("inverse", "forward")


class _Fallback(TypedDict):
    """The keyword arguments of a tracker's fallback solve (statics.forward, inverse)."""

    force: np.ndarray
    moment: np.ndarray
    guess: Solution
    steps: int
    scheme: str
    tol: float
    max_iter: int
    verdicts: bool
    fallback: bool


class Tracker:
    """Follow a trajectory of poses (inverse kinematics) or of leg lengths (forward
    kinematics) from a converged starting solution.

    >>> robot = pcm.load_design()                                  # doctest: +SKIP
    >>> tr = Tracker(robot.inverse([0, 0.02, 0.48]).check())       # doctest: +SKIP
    >>> L = tr.inverse([0, 0.021, 0.481])                          # doctest: +SKIP

    mode : "inverse" (follow poses, a 6-leg design) or "forward" (follow leg lengths);
    default: the kind of the starting solution. Applied loads stay those of the starting
    solution. Each step stays on the starting solution's branch: a target the tracker
    cannot reach on it raises :class:`ConvergenceError` (the tracker keeps its last
    state, so the caller may retry with a smaller step). Steps skip the verdicts
    (stability, geometry) for speed; :meth:`solution` computes them.

    tol, max_iter : the solves' tolerance and iteration limit (defaults DEFAULT_TOL,
    DEFAULT_MAX_ITER); options : a :class:`~pcm.solver.results.SolveOptions` giving them
    instead (tol and max_iter, where given, take precedence); its steps and scheme, if
    set, must be the starting solution's, which every step keeps, and its start and
    fallback do not apply (a step never leaves the branch).
    """

    def __init__(self, start: Solution, tol: float | None = None,
                 max_iter: int | None = None, mode: str | None = None,
                 options: SolveOptions | None = None):
        start.check()
        if options is not None:
            grid = {"steps": start.steps, "scheme": start.scheme}
            for name, value in grid.items():
                if getattr(options, name) not in (None, value):
                    raise ValueError(f"options.{name}: a tracker keeps its starting "
                                     f"solution's {name} ({value!r}), got "
                                     f"{getattr(options, name)!r}")
            tol = options.tol if tol is None else tol
            max_iter = options.max_iter if max_iter is None else max_iter
        d = start.design
        if mode is None:
            mode = "inverse" if start.kind == "inverse kinematics" else "forward"
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        if mode == "inverse" and d.n_legs != 6:
            raise ValueError("Tracker.inverse needs a 6-leg design (the pose is prescribed)")
        self.design = d
        self.mode = mode
        self._start = start
        self.kind = "inverse kinematics" if mode == "inverse" else "forward kinematics"
        self.tol = DEFAULT_TOL if tol is None else float(tol)
        self.max_iter = DEFAULT_MAX_ITER if max_iter is None else int(max_iter)
        self._track = statics.TrackState(start, mode == "inverse", self.tol, self.max_iter)
        self.status = Status.CONVERGED
        self.solves = 0
        self.fallbacks = 0
        self.jacobian_evaluations = 0
        self.quasi_newton_iterations = 0

    def _last(self) -> Solution:
        """The last converged state as a Solution (no verdicts): the fallback's guess."""
        return statics.equilibrium(self.design, self._track.state(latest=False),
                                   free=self._track.free, kind=self.kind, on_branch=True,
                                   tol=self.tol, verdicts=False)

    def _step(self, **target) -> None:
        self.status = self._track.step(**target)
        self.solves += 1
        self.jacobian_evaluations += self._track.jacobian_evaluations
        self.quasi_newton_iterations += self._track.quasi_newton_iterations
        if self.status is Status.CONVERGED:
            return
        # the fast path failed: continue the last solution to the target
        self.fallbacks += 1
        kw = _Fallback(force=self._start.force, moment=self._start.moment,
                       guess=self._last(), steps=self._start.steps,
                       scheme=self._start.scheme, tol=self.tol, max_iter=self.max_iter,
                       verdicts=False, fallback=False)
        if self.mode == "inverse":
            sol = statics.inverse(self.design, target["position"], target["rotvec"], **kw)
        else:
            sol = statics.forward(self.design, target["lengths"], **kw)
        self.jacobian_evaluations += sol.jacobian_evaluations
        if not (sol.converged and sol.on_branch):
            raise ConvergenceError(sol)
        self.status = Status.CONVERGED
        self._track.adopt(sol)

    def inverse(self, position, rotvec=None) -> np.ndarray:
        """Leg lengths (m) holding the platform-frame origin at ``position`` (m, base frame)
        with rotation vector ``rotvec`` (rad; or a rotation matrix, a scipy Rotation, or
        the pose as one 4 x 4 transform in ``position``: :func:`pcm.model.poses.as_pose`),
        continued from the previous call. Returns a new array."""
        if self.mode != "inverse":
            raise ValueError("this tracker follows leg lengths: use forward()")
        position, rotvec = as_pose(position, rotvec)
        self._step(position=position, rotvec=np.array(rotvec, dtype=float))
        return self._track.L.copy()

    def forward(self, lengths) -> tuple[np.ndarray, np.ndarray]:
        """Platform-frame origin (m, base frame) and rotation matrix R (platform to base
        frame) for leg lengths (m), continued from the previous call. New arrays."""
        if self.mode != "forward":
            raise ValueError("this tracker follows poses: use inverse()")
        self._step(lengths=np.array(lengths, dtype=float))
        return self._track.pc.copy(), self._track.R.copy()

    def solution(self, verdicts: bool = True) -> Solution:
        """The current state as a full :class:`~pcm.solver.results.Solution`, with its verdicts
        (``verdicts=False`` skips stability and geometry); on the starting solution's
        branch by construction."""
        return statics.equilibrium(self.design, self._track.state(), free=self._track.free,
                                   kind=self.kind, strategy="tracking", on_branch=True,
                                   tol=self.tol, verdicts=verdicts)
