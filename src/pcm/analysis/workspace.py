"""Workspace slices: inverse kinematics over a 2-D grid of poses (paper Fig. 5).

Two of the six pose coordinates (x, y, z in m; rx, ry, rz the rotation-vector components
in rad, R = exp(hat(theta))) vary over a grid, the others stay at a nominal pose. Points
are visited row by row in a serpentine order, each continued from the last (so on its
branch); a point the neighbour's branch does not reach is solved cold. Every point keeps
its convergence status and verdicts, and a failed point never stops the slice.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..model.design import Design
from ..model.limits import ParameterError, check_range, check_steps
from .. import io
from ..io import POSE_UNITS
from ..model.poses import POSE_NAMES
from ..solver.statics import inverse

__all__ = ["WorkspaceSlice", "workspace_slice", "POSE_UNITS"]



@dataclass(frozen=True, eq=False)
class WorkspaceSlice:
    """IK over a grid. a, b: the varied coordinates' values (SI: m or rad); lengths,
    tensions: (len(a), len(b), n) in m and N; converged, residual, iterations:
    (len(a), len(b)). Unconverged points hold NaN lengths and tensions. Verdicts per
    point: stable, admissible (len(a), len(b)) bool (False where not converged) and
    flags (nested lists of flag names), each point's branch judged against the
    reference configuration as a cold solve's is."""

    design_name: str
    vary: tuple[str, str]
    nominal: np.ndarray
    a: np.ndarray
    b: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    strategies: dict = field(default_factory=dict)
    stable: np.ndarray | None = None
    admissible: np.ndarray | None = None
    flags: list | None = None

    @property
    def a_values(self) -> np.ndarray:
        """a in user units (mm or deg)."""
        return self.a * POSE_UNITS[self.vary[0]][1]

    @property
    def b_values(self) -> np.ndarray:
        """b in user units (mm or deg)."""
        return self.b * POSE_UNITS[self.vary[1]][1]

    @property
    def lengths_mm(self) -> np.ndarray:
        """(grid, grid, n) leg lengths (mm), NaN where not converged."""
        return self.lengths * 1e3

    @property
    def tensions_N(self) -> np.ndarray:
        """(grid, grid, n) leg tensions (N, positive = tension), NaN where not converged."""
        return self.tensions

    @property
    def n_failed(self) -> int:
        """Number of grid points that did not converge."""
        return int((~self.converged).sum())

    @property
    def n_flagged(self) -> int:
        """Number of converged grid points with a flag (unstable, inadmissible, distant)."""
        return sum(1 for row in self.flags for f in row if f) if self.flags else 0

    def _columns(self):
        (ua, _), (ub, _) = (POSE_UNITS[v] for v in self.vary)
        return f"{self.vary[0]}_{ua}", f"{self.vary[1]}_{ub}"

    def to_dict(self) -> dict:
        """JSON-ready, user units: vary, the grid values (a_values_<unit>,
        b_values_<unit>), lengths_mm and tensions_N (grid, grid, n; null where not
        converged), converged, residual, stable, admissible, flags, and the counts
        points, failed, flagged."""
        a, b = self._columns()
        return {"vary": list(self.vary), f"a_values_{a.split('_')[1]}": io.to_list(self.a_values),
                f"b_values_{b.split('_')[1]}": io.to_list(self.b_values),
                "lengths_mm": io.to_list(self.lengths_mm),
                "tensions_N": io.to_list(self.tensions_N),
                "converged": self.converged.tolist(), "residual": io.to_list(self.residual),
                "stable": self.stable.tolist(), "admissible": self.admissible.tolist(),
                "flags": self.flags, "points": int(self.converged.size),
                "failed": self.n_failed, "flagged": self.n_flagged}

    def text(self) -> str:
        """The slice for people: counts and the ranges of lengths and tensions."""
        (ua, _), (ub, _) = (POSE_UNITS[v] for v in self.vary)
        g = self.a.size
        ranges = ("no point converged: no leg lengths or tensions to show"
                  if np.isnan(self.lengths_mm).all() else
                  f"leg lengths {np.nanmin(self.lengths_mm):.3f} to "
                  f"{np.nanmax(self.lengths_mm):.3f} mm; tensions "
                  f"{np.nanmin(self.tensions_N):.3f} to {np.nanmax(self.tensions_N):.3f} N")
        return (f"{self.design_name}: workspace slice {self.vary[0]} ({ua}) x "
                f"{self.vary[1]} ({ub}), {g} x {self.b.size} points: "
                f"{self.converged.size - self.n_failed} converged, {self.n_failed} failed, "
                f"{self.n_flagged} flagged (unstable, inadmissible or on a distant branch)\n"
                + ranges)

    def to_csv(self, path) -> None:
        """One row per grid point: the two coordinates (their units in the names),
        converged, residual, L1_mm .. Ln_mm, T1_N .. Tn_N, stable, admissible, flags
        (names joined by '+'). Raises OSError."""
        n = self.lengths.shape[2]
        head = (list(self._columns()) + ["converged", "residual"]
                + [f"L{i + 1}_mm" for i in range(n)] + [f"T{i + 1}_N" for i in range(n)]
                + ["stable", "admissible", "flags"])
        rows = [[a, b, bool(self.converged[i, j]), self.residual[i, j],
                 *self.lengths_mm[i, j], *self.tensions_N[i, j], bool(self.stable[i, j]),
                 bool(self.admissible[i, j]), "+".join(self.flags[i][j])]
                for i, a in enumerate(self.a_values) for j, b in enumerate(self.b_values)]
        io.write_csv(path, head, rows)


#: Most points per coordinate of a slice.
MAX_GRID = 201


def workspace_slice(design: Design, vary: tuple[str, str], a_range, b_range, grid: int = 9,
                    nominal=None, steps: int | None = None, free=(), fixed_lengths=None,
                    progress: Callable[[int, int], None] | None = None) -> WorkspaceSlice:
    """Inverse kinematics over a grid x grid slice of the workspace.

    vary : two distinct names from x, y, z, rx, ry, rz.
    a_range, b_range : (min, max) of the varied coordinates (m for x, y, z; rad for
        rotation-vector components).
    nominal : the 6 pose coordinates [x, y, z, rx, ry, rz] (m, rad) held by the others;
        default the design's nominal pose (a design without one needs ``nominal``).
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
        if design.nominal_position is None:
            raise ValueError("nominal: the design has no [nominal] position; give one")
        nominal = np.r_[design.nominal_position, design.nominal_rotation]
    nominal = np.asarray(nominal, dtype=float)
    for name, rng in (("a_range", a_range), ("b_range", b_range)):
        if len(rng) != 2 or not np.all(np.isfinite(rng)) or not rng[0] < rng[1]:
            raise ValueError(f"{name}: expected (min, max) with min < max, got {rng}")
    ia, ib = (POSE_NAMES.index(v) for v in vary)
    a = np.linspace(*a_range, grid)
    b = np.linspace(*b_range, grid)
    n = design.n_legs
    lengths = np.full((grid, grid, n), np.nan)
    tensions = np.full((grid, grid, n), np.nan)
    converged = np.zeros((grid, grid), dtype=bool)
    residual = np.full((grid, grid), np.nan)
    iterations = np.zeros((grid, grid), dtype=int)
    stable = np.zeros((grid, grid), dtype=bool)
    admissible = np.zeros((grid, grid), dtype=bool)
    flags = [[[] for _ in range(grid)] for _ in range(grid)]
    strategies: dict = {}
    prev = None
    done = 0
    kw = dict(steps=steps, free=free, lengths=fixed_lengths)
    for i in range(grid):
        cols = range(grid) if i % 2 == 0 else range(grid - 1, -1, -1)
        for j in cols:
            pose = nominal.copy()
            pose[ia] = a[i]
            pose[ib] = b[j]
            s = inverse(design, pose[:3], pose[3:], guess=prev, fallback=False, **kw)
            if prev is not None and not (s.converged and prev.on_branch):
                # the neighbour's branch ends here, or the neighbour was not on the
                # reference's: a cold solve, judged against the reference
                s = inverse(design, pose[:3], pose[3:], **kw)
            elif prev is not None:
                s = _with_branch(s, prev.on_branch)
            converged[i, j] = s.converged
            stable[i, j] = bool(s.stable)
            admissible[i, j] = bool(s.admissible)
            flags[i][j] = [f.value for f in s.flags]
            residual[i, j] = s.residual
            iterations[i, j] = s.iterations
            strategies[s.strategy] = strategies.get(s.strategy, 0) + 1
            if s.converged:
                lengths[i, j] = s.lengths
                tensions[i, j] = s.tensions
                prev = s
            done += 1
            if progress is not None:
                progress(done, grid * grid)
    return WorkspaceSlice(design.name, tuple(vary), nominal, a, b, lengths, tensions,
                          converged, residual, iterations, strategies, stable, admissible,
                          flags)


def _with_branch(s, on_branch):
    """s, continued from a neighbour on the reference's branch: on that branch too."""
    return dataclasses.replace(s, on_branch=on_branch) if s.converged else s
