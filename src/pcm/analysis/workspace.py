"""Workspace slices: inverse kinematics over a 2-D grid of poses (paper Fig. 5).

Two of the six pose coordinates (x, y, z in m; rx, ry, rz the rotation-vector components
in rad, R = exp(hat(theta))) vary over a grid, the others stay at a nominal pose. Points
are visited row by row in a serpentine order, each continued from the last (so on its
branch); a point the neighbour's branch does not reach is solved cold. Every point keeps
its convergence status and verdicts, and a failed point never stops the slice.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from ..model.limits import ParameterError, check_range, check_steps
from ..io import POSE_UNITS
from ..model.design import Design
from ..model.poses import POSE_NAMES
from .reference import reference_pose
from ..solver.batch import Batch, Grid, blank, put
from ..solver.statics import inverse

__all__ = ["WorkspaceSlice", "workspace_slice", "POSE_UNITS"]



#: 0.1's name of a slice's result, the same class: a :class:`pcm.solver.batch.Batch` with
#: its ``grid`` (the axes) set, as paths and sweeps are Batches without one.
WorkspaceSlice = Batch


#: Most points per coordinate of a slice.
MAX_GRID = 201


def workspace_slice(design: Design, vary: tuple[str, str], a_range, b_range, grid: int = 9,
                    nominal=None, steps: int | None = None, free=(), fixed_lengths=None,
                    progress: Callable[[int, int], None] | None = None) -> Batch:
    """Inverse kinematics over a grid x grid slice of the workspace.

    vary : two distinct names from x, y, z, rx, ry, rz.
    a_range, b_range : (min, max) of the varied coordinates (m for x, y, z; rad for
        rotation-vector components).
    nominal : the 6 pose coordinates [x, y, z, rx, ry, rz] (m, rad) held by the others;
        default the design's reference pose (:func:`pcm.analysis.reference.reference_pose`:
        its nominal pose, or that of its nominal lengths; without either, a DesignError).
    free : for designs with n < 6 legs, the 6 - n pose coordinates inverse kinematics
        leaves free (as in :func:`pcm.solver.statics.inverse`; ``vary`` must be prescribed ones,
        and the free ones' nominal values only seed the solves); fixed_lengths : for
        n > 6, {leg: length (m)} held at every point.
    progress : called as progress(done, total) after each point.
    """
    if len(vary) != 2 or vary[0] == vary[1] or any(v not in POSE_NAMES for v in vary):
        raise ValueError(f"vary: two distinct names from {', '.join(POSE_NAMES)}, got {vary}")
    check_range("grid", grid, 2, MAX_GRID, " points")
    check_steps(steps)
    if set(vary) & set(free):
        raise ParameterError("vary", f"{' '.join(vary)}: inverse kinematics of the "
                             f"{design.n_legs}-leg design leaves {' '.join(free)} free; vary "
                             f"prescribed coordinates (or leave others free)")
    if nominal is None:
        nominal = reference_pose(design)
    nominal = np.asarray(nominal, dtype=float)
    for name, rng in (("a_range", a_range), ("b_range", b_range)):
        if len(rng) != 2 or not np.all(np.isfinite(rng)) or not rng[0] < rng[1]:
            raise ValueError(f"{name}: expected (min, max) with min < max, got {rng}")
    ia, ib = (POSE_NAMES.index(v) for v in vary)
    a = np.linspace(*a_range, grid)
    b = np.linspace(*b_range, grid)
    out = blank(grid * grid, design.n_legs)
    inputs = np.tile(nominal, (grid, grid, 1))
    inputs[:, :, ia] = a[:, None]
    inputs[:, :, ib] = b[None, :]
    strategies: dict = {}
    prev = None
    done = 0
    kw = dict(steps=steps, free=free, lengths=fixed_lengths)
    for i in range(grid):
        cols = range(grid) if i % 2 == 0 else range(grid - 1, -1, -1)
        for j in cols:
            pose = inputs[i, j]
            s = inverse(design, pose[:3], pose[3:], guess=prev, fallback=False, **kw)
            if prev is not None and not (s.converged and prev.on_branch):
                # the neighbour's branch ends here, or the neighbour was not on the
                # reference's: a cold solve, judged against the reference
                s = inverse(design, pose[:3], pose[3:], **kw)
            elif prev is not None:
                s = _with_branch(s, prev.on_branch)
            put(out, i * grid + j, s, True)
            strategies[s.strategy] = strategies.get(s.strategy, 0) + 1
            if s.converged:
                prev = s
            done += 1
            if progress is not None:
                progress(done, grid * grid)
    return Batch.of("inverse", inputs, out, verdicts=True,
                    grid=Grid(tuple(vary), nominal, a, b), strategies=strategies,
                    design_name=design.name)


def _with_branch(s, on_branch):
    """s, continued from a neighbour on the reference's branch: on that branch too."""
    return dataclasses.replace(s, on_branch=on_branch) if s.converged else s
