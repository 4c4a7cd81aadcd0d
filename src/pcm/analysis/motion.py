"""Inputs of a simulation given as platform poses (analysis layer, above the solver).

The reference dynamics example (Till, Aloi and Rucker, IJRR 2019) drives the robot by
an inverse-kinematics target: at every time step, the leg lengths that hold the target
statically. :func:`lengths_for_poses` does that with the warm-started
:class:`~pcm.solver.tracking.Tracker`, and gives the lengths as a :class:`pcm.solver.dynamics.Table`
at the time steps (linear in between). SI units, base frame.
"""

from __future__ import annotations

import numpy as np

from ..model.design import Design
from ..model.limits import check_frames
from ..solver.dynamics import Table
from ..solver.results import ConvergenceError
from ..solver.statics import inverse
from ..solver.tracking import Tracker

__all__ = ["lengths_for_poses"]


def lengths_for_poses(design: Design, poses: Table, dt: float, duration: float | None = None,
                      progress=None) -> Table:
    """Leg lengths (m) at t = 0, dt, 2 dt, ... up to ``duration`` (default: the poses'
    end) that hold the platform statically at the pose the Table ``poses`` gives at that
    time: [x, y, z (m), rx, ry, rz (rad, a rotation vector)], linear in between. Each
    inverse kinematics solve continues the last (the branch of the first pose's
    solution). Raises ConvergenceError naming the time of a pose it cannot reach."""
    if poses.values.shape[1] != 6:
        raise ValueError(f"poses: expected 6 values a row (x, y, z, rx, ry, rz), got "
                         f"{poses.values.shape[1]}")
    if not dt > 0.0:
        raise ValueError(f"dt: must be > 0 s, got {dt!r}")
    end = poses.end if duration is None else float(duration)
    count = check_frames(dt, end)
    times = np.arange(count + 1) * dt
    p0 = poses(0.0)
    first = inverse(design, p0[:3], p0[3:])
    first.check()
    tr = Tracker(first)
    out = [first.lengths.copy()]
    for i, t in enumerate(times[1:], start=1):
        p = poses(t)
        try:
            out.append(tr.inverse(p[:3], p[3:]))
        except ConvergenceError as e:
            raise ConvergenceError(e.solution, f"the pose at t = {t:.6g} s ({p[:3] * 1e3} "
                                   f"mm) is not reachable from the last one: "
                                   f"{e.solution.message}") from None
        if progress is not None:
            progress(i, count)
    return Table(times, np.array(out))
