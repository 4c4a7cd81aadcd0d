"""Workspace slices: inverse kinematics over a 2-D grid of poses (paper Fig. 5).

Two of the six pose coordinates (x, y, z in m; rx, ry, rz the rotation-vector components
in rad, R = exp(hat(theta))) vary over a grid, the others stay at a nominal pose. Points
are visited row by row in a serpentine order, each continued from the grid neighbour
visited just before it (so on its branch); a point the neighbour's branch does not
reach, or whose neighbour did not converge, is solved cold. Every point keeps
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

__all__ = ["WorkspaceSlice", "workspace_slice", "workspace_slice_to_boundary", "usable",
           "open_coordinates", "POSE_UNITS", "MAX_GROWTHS"]



#: 0.1's name of a slice's result, the same class: a :class:`pcm.solver.batch.Batch` with
#: its ``grid`` (the axes) set, as paths and sweeps are Batches without one.
WorkspaceSlice = Batch


#: Most points per coordinate of a slice.
MAX_GRID = 201
#: Most growths of :func:`workspace_slice_to_boundary` (each a slice solved anew).
MAX_GROWTHS = 16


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
    a = np.linspace(a_range[0], a_range[1], grid)
    b = np.linspace(b_range[0], b_range[1], grid)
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
            s = None
            if prev is not None:
                s = inverse(design, pose[:3], pose[3:], guess=prev, fallback=False, **kw)
                s = _with_branch(s, prev.on_branch) if s.converged and prev.on_branch \
                    else None
            if s is None:
                # no neighbour to continue from, the neighbour's branch ends here, or the
                # neighbour was not on the reference's: a cold solve, judged against
                # the reference
                s = inverse(design, pose[:3], pose[3:], **kw)
            put(out, i * grid + j, s, True)
            strategies[s.strategy] = strategies.get(s.strategy, 0) + 1
            # a warm start only from the grid neighbour just visited: continued from a
            # point beyond a gap, a solve can follow another branch round the gap
            prev = s if s.converged else None
            done += 1
            if progress is not None:
                progress(done, grid * grid)
    return Batch.of("inverse", inputs, out, verdicts=True,
                    grid=Grid((vary[0], vary[1]), nominal, a, b), strategies=strategies,
                    design_name=design.name)


def usable(ws: Batch) -> np.ndarray:
    """(na, nb) bool: the points of the slice ``ws`` in the workspace proper, converged and
    carrying no flag at all (stable, admissible, on the branch followed, not overstrained:
    :class:`pcm.solver.verdicts.Flag`). A slice without verdicts: the converged points."""
    ok = np.asarray(ws.converged, bool)
    if ws.flags is None:
        return ok
    return ok & np.array([[not f for f in row] for row in ws.flags], bool).reshape(ok.shape)


def open_coordinates(ws: Batch) -> tuple[bool, bool]:
    """For each of the slice's two varied coordinates, True when the slice has not met the
    workspace's boundary along it: every point on its two edges (the grid lines at its
    least and greatest value) is :func:`usable`. The four corners lie on both coordinates'
    edges and say nothing of which one bounds the workspace, so with 3 or more points
    along the edge they are left out (with 2, an edge is its two corners)."""
    good = usable(ws)

    def open_along(edges: np.ndarray) -> bool:
        inner = edges[:, 1:-1] if edges.shape[1] >= 3 else edges
        return bool(inner.all())
    return open_along(good[[0, -1], :]), open_along(good[:, [0, -1]].T)


def workspace_slice_to_boundary(design: Design, vary: tuple[str, str], a_range, b_range,
                                grid: int = 9, *, limits, growths: int = 4, nominal=None,
                                steps: int | None = None, free=(), fixed_lengths=None,
                                progress: Callable[[int, int], None] | None = None) -> Batch:
    """A workspace slice (:func:`workspace_slice`) grown until the boundary of the
    workspace (the :func:`usable` points) lies inside it.

    The slice is solved over a_range x b_range; then, while a varied coordinate is open
    (:func:`open_coordinates`: its edges all usable) and its half-range below its limit,
    that half-range is doubled about the range's centre (to the limit at most; a closed
    coordinate keeps its range) and the slice solved anew, at most ``growths`` times.
    Returns the last slice; its ``a``, ``b`` say the ranges reached and
    :func:`open_coordinates` whether the boundary was met along each coordinate.

    limits : (a_limit, b_limit), the largest half-range of each coordinate (m for x, y,
        z; rad for rotation-vector components), > 0; a range already wider keeps its own.
    growths : 0..MAX_GROWTHS. progress : called as progress(done, total) after each
        point of each slice (total: the points of one slice).
    The other arguments are :func:`workspace_slice`'s.
    """
    check_range("growths", growths, 0, MAX_GROWTHS)
    limits = tuple(float(x) for x in limits)
    if len(limits) != 2 or not all(np.isfinite(limits)) or min(limits) <= 0:
        raise ValueError(f"limits: expected two half-ranges > 0, got {limits}")
    ranges = [tuple(float(x) for x in a_range), tuple(float(x) for x in b_range)]

    def solve() -> Batch:
        return workspace_slice(design, vary, ranges[0], ranges[1], grid, nominal=nominal,
                               steps=steps, free=free, fixed_lengths=fixed_lengths,
                               progress=progress)
    ws = solve()
    for _ in range(growths):
        grown = False
        for k, is_open in enumerate(open_coordinates(ws)):
            lo, hi = ranges[k]
            centre, half = (lo + hi) / 2, (hi - lo) / 2
            new = min(2 * half, limits[k])
            if is_open and new > half * (1 + 1e-9):
                ranges[k] = (centre - new, centre + new)
                grown = True
        if not grown:
            break
        ws = solve()
    return ws


def _with_branch(s, on_branch):
    """s, continued from a neighbour on the reference's branch: on that branch too."""
    return dataclasses.replace(s, on_branch=on_branch) if s.converged else s
