"""Batches of solves on any ``concurrent.futures.Executor``: one machine or a cluster.

``sweep(design, poses=...)`` solves inverse kinematics at many poses, ``sweep(design,
lengths=...)`` forward kinematics for many actuations. The work is cut into chunks; each
chunk runs in one task, its points solved in order in compiled code, each continued from
the previous converged one (a step along the tangent there, then quasi-Newton iterations
for a close point, continuation solved coarse-to-fine for a far one), with a full cold
solve where that fails; the compiled part of every point's verdicts comes from the same
pass. So order the points along paths, grids or a nearest-neighbour chain to get the
benefit. The default executor is a local process
pool; for a cluster pass a Dask client's executor
(``distributed.Client(...).get_executor()``, extra ``pcm-robotics[dask]``).
A point that does not converge never stops the sweep: it is marked and counted.

``solve_path`` solves a path in order instead, one point after the other, each continued
from the last good one, with its verdicts: the path a robot would follow (any design).

Units are SI: poses are rows [x, y, z, rx, ry, rz] (m; rotation vector in rad).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import io
from ..engine import packing
from ..model import so3
from ..solver import statics
from ..model.design import Design
from ..io.progress import as_callback
from ..solver.results import DEFAULT_MAX_ITER, SolveOptions, noise_floors
from ..solver.statics import forward, inverse
from ..solver.verdicts import assess_chain

__all__ = ["SweepResult", "solve_path", "sweep"]

#: Tasks a large sweep is cut into by default (about 4 per worker on 8 cores). Not tied to
#: the core count: the results depend on the chunking (see ``sweep``).
DEFAULT_TASKS = 32


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Per-point results, in input order (SI units, base frame). Failed points hold NaN.

    kind : "inverse" or "forward". inputs : (N, 6) poses [x, y, z, rx, ry, rz] (m, rad)
    or (N, n) leg lengths (m), as given. lengths : (N, n) leg lengths (m); tensions :
    (N, n) axial force at each leg's base (N, positive = tension). position : (N, 3)
    platform-frame origin (m, base frame); rotvec : (N, 3) platform rotation vector
    (rad). converged : (N,) bool. residual : (N,) largest scaled residual (converged
    when <= the solver's tolerance). iterations : (N,) Newton iterations.
    Verdicts (see :class:`pcm.solver.results.Solution`), computed when ``verdicts`` is True:
    stable, admissible, on_branch : (N,) bool (False where not converged, or not
    tested); clearance : (N,) smallest rod-rod gap (m, NaN where not tested); flags : N
    tuples of flag names. A chunk's first point is a cold solve; the others are continued
    from it, so their on_branch is the first point's. path : True for
    :func:`solve_path`'s results (each point's on_branch: on the path's branch).
    """

    kind: str
    inputs: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    position: np.ndarray
    rotvec: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    verdicts: bool = False
    path: bool = False
    stable: np.ndarray | None = None
    admissible: np.ndarray | None = None
    on_branch: np.ndarray | None = None
    clearance: np.ndarray | None = None
    flags: list | None = None

    @property
    def n_failed(self) -> int:
        """Number of points that did not converge."""
        return int((~self.converged).sum())

    @property
    def n_flagged(self) -> int:
        """Number of converged points with a flag (unstable, inadmissible, distant)."""
        return 0 if self.flags is None else sum(1 for f in self.flags if f)

    def summary(self) -> str:
        """One line: how many points converged, failed and were flagged."""
        n = self.converged.size
        text = (f"{self.kind} {'path' if self.path else 'sweep'}: {n - self.n_failed} of {n} "
                f"points converged, "
                f"{self.n_failed} failed")
        if self.verdicts:
            text += f", {self.n_flagged} flagged"
        else:
            text += " (verdicts not computed)"
        return text

    def text(self, title: str) -> str:
        """The summary and one line per point: converged, flags, pose (mm, deg) and the
        lengths (mm)."""
        n = self.lengths.shape[1]
        rows = [f"{title}: {self.summary()}",
                "  row  converged  flags" + " " * 18 + "".join(f"{c:>10s}" for c in
                                                               io.POSE_COLUMNS)
                + "".join(f"{f'L{i + 1}_mm':>12s}" for i in range(n))]
        for i in range(self.converged.size):
            flags = "-" if self.flags is None else ("+".join(self.flags[i]) or "ok")
            rows.append(f"{i + 1:5d}  {str(bool(self.converged[i])):>9s}  {flags:23.23s}"
                        + "".join(io.fixed(v, 3, 10) for v in
                                  io.pose_user(self.position[i], self.rotvec[i]))
                        + "".join(io.fixed(v, 6, 12) for v in self.lengths[i] * io.MM))
        return "\n".join(rows)

    def to_dict(self) -> dict:
        """JSON-ready, user units: kind, per point the pose (mm, deg), lengths_mm,
        tensions_N, converged, residual, and with verdicts stable, admissible,
        clearance_mm and flags (null where not converged)."""
        out = {"kind": self.kind, "position_mm": io.to_list(self.position * io.MM),
               "rotation_deg": io.to_list(self.rotvec * io.DEG),
               "lengths_mm": io.to_list(self.lengths * io.MM),
               "tensions_N": io.to_list(self.tensions), "converged": self.converged.tolist(),
               "residual": io.to_list(self.residual), "verdicts": self.verdicts}
        if self.verdicts:
            out.update(stable=self.stable.tolist(), admissible=self.admissible.tolist(),
                       on_branch=self.on_branch.tolist(),
                       clearance_mm=io.to_list(self.clearance * io.MM),
                       flags=[list(f) for f in self.flags])
        return out

    def to_npz(self, path) -> None:
        """Write every array to a NumPy .npz file (SI units; flags as strings joined by
        '+')."""
        extra = {}
        if self.verdicts:
            extra = dict(stable=self.stable, admissible=self.admissible,
                         on_branch=self.on_branch, clearance=self.clearance,
                         flags=np.array(["+".join(f) for f in self.flags]))
        np.savez(path, kind=self.kind, inputs=self.inputs, lengths=self.lengths,
                 tensions=self.tensions, position=self.position, rotvec=self.rotvec,
                 converged=self.converged, residual=self.residual,
                 iterations=self.iterations, **extra)

    def to_csv(self, path) -> None:
        """Write one row per point in user units: the pose x_mm .. rz_deg (mm, rotation
        vector in deg), converged, residual, the lengths L1_mm .. Ln_mm and the tensions
        T1_N .. Tn_N, then (with verdicts) stable, admissible, clearance_mm and flags
        (names joined by '+'), on_branch; failed points hold nan. The pose and length
        columns have the names of the CLI's path inputs (pcm ik --poses, pcm fk
        --lengths-file), so a path's output is the next one's input."""
        n = self.lengths.shape[1]
        head = (io.POSE_COLUMNS + ["converged", "residual"] + [f"L{i + 1}_mm" for i in range(n)]
                + [f"T{i + 1}_N" for i in range(n)])
        if self.verdicts:
            head += ["stable", "admissible", "clearance_mm", "flags", "on_branch"]
        rows = []
        for i in range(self.converged.size):
            row = [*io.pose_user(self.position[i], self.rotvec[i]), bool(self.converged[i]),
                   self.residual[i], *(self.lengths[i] * io.MM), *self.tensions[i]]
            if self.verdicts:
                row += [bool(self.stable[i]), bool(self.admissible[i]),
                        self.clearance[i] * io.MM, "+".join(self.flags[i]),
                        bool(self.on_branch[i])]
            rows.append(row)
        io.write_csv(path, head, rows)


def _empty(k: int, n: int) -> dict:
    """Per-point arrays of k points of an n-leg design, every point failed (NaN)."""
    return {"lengths": np.full((k, n), np.nan), "tensions": np.full((k, n), np.nan),
            "position": np.full((k, 3), np.nan), "rotvec": np.full((k, 3), np.nan),
            "converged": np.zeros(k, dtype=bool), "residual": np.full(k, np.nan),
            "iterations": np.zeros(k, dtype=int), "stable": np.zeros(k, dtype=bool),
            "admissible": np.zeros(k, dtype=bool), "on_branch": np.zeros(k, dtype=bool),
            "clearance": np.full(k, np.nan), "flags": [()] * k}


def _store(out: dict, i: int, s, verdicts: bool, iterations=None) -> None:
    """Point i of ``out`` from the Solution s (left failed when s did not converge)."""
    out["converged"][i] = s.converged
    out["residual"][i] = s.residual
    out["iterations"][i] = s.iterations if iterations is None else iterations
    if s.converged:
        shown = s.shown_values()  # noise below the solve's resolution as 0
        out["lengths"][i] = s.lengths
        out["tensions"][i] = shown["tensions_N"]
        out["position"][i] = shown["position_mm"] / io.MM
        out["rotvec"][i] = shown["rotation_deg"] / io.DEG
        out["on_branch"][i] = bool(s.on_branch)
        if verdicts:
            out["stable"][i] = bool(s.stable)
            out["admissible"][i] = bool(s.admissible)
            out["clearance"][i] = s.clearance
            out["flags"][i] = tuple(f.value for f in s.flags)


def _solve_chunk(design: Design, kind: str, items: np.ndarray, opts: dict):
    """Solve the points of one chunk in order, in compiled code (pcm.solver.statics.chain): each
    is continued from the last converged one, with the compiled part of its verdicts.
    The first point, and any point the chain fails on, get a full solve with every
    fallback."""
    n = design.n_legs
    k = items.shape[0]
    verdicts = opts["verdicts"]
    out = _empty(k, n)
    solve_opts = {key: opts[key] for key in ("force", "moment", "verdicts", "options")}

    def single(i):
        item = items[i]
        if kind == "inverse":
            return inverse(design, item[:3], item[3:], **solve_opts)
        return forward(design, item, **solve_opts)

    first = single(0)
    _store(out, 0, first, verdicts)
    if k == 1:
        return out
    if not first.converged:  # no start for the chain: every point on its own
        for i in range(1, k):
            _store(out, i, single(i), verdicts)
        return out
    given = np.zeros((k, n + 6))
    if kind == "inverse":
        given[:, n:] = items
    else:
        given[:, :n] = items
    o = opts["options"]
    c = statics.chain(first, given, tol=first.tol,
                      max_iter=DEFAULT_MAX_ITER if o.max_iter is None else o.max_iter,
                      verdicts=verdicts)
    ok = c.converged.copy()
    ok[0] = False
    for j in np.nonzero(~c.converged)[0]:
        _store(out, j, single(j), verdicts)
    _store_chain(out, design, c, ok, verdicts, bool(first.on_branch))
    return out


def _store_chain(out: dict, design: Design, c, ok, verdicts: bool, on_branch: bool) -> None:
    """The points ``ok`` of the chain c into ``out``, as _store stores a Solution: the
    values below the solve's resolution as 0 (pcm.solver.results.noise_floors)."""
    if not ok.any():
        return
    tol = c.first.tol
    L, X = c.lengths[ok], c.X[ok]
    ls, fs, _, angle = noise_floors(design, L, tol)
    out["converged"][ok] = True
    out["residual"][ok] = c.residual[ok]
    out["iterations"][ok] = c.iterations[ok]
    out["lengths"][ok] = L
    out["tensions"][ok] = io.zero_noise(packing.tensions(design, X), fs[:, None])
    out["position"][ok] = io.zero_noise(c.position[ok], ls[:, None])
    out["rotvec"][ok] = io.zero_noise(so3.log(c.R[ok]), angle)
    out["on_branch"][ok] = on_branch
    if verdicts:
        v = assess_chain(design, c, on_branch)
        out["stable"][ok] = v["stable"][ok]
        out["admissible"][ok] = v["admissible"][ok]
        out["clearance"][ok] = v["clearance"][ok]
        for j in np.nonzero(ok)[0]:
            out["flags"][j] = tuple(f.value for f in v["flags"][j])


def _items(design: Design, poses, lengths) -> tuple[str, np.ndarray]:
    """(kind, (N, 6) poses or (N, n) lengths) of a sweep's or path's input, checked."""
    if (poses is None) == (lengths is None):
        raise ValueError("give exactly one of poses= (inverse kinematics) or lengths= "
                         "(forward kinematics)")
    kind = "inverse" if poses is not None else "forward"
    items = np.asarray(poses if poses is not None else lengths, dtype=float)
    width = 6 if kind == "inverse" else design.n_legs
    if items.ndim != 2 or items.shape[1] != width or items.shape[0] == 0:
        raise ValueError(f"{'poses' if kind == 'inverse' else 'lengths'}: expected an "
                         f"(N, {width}) array with N >= 1, got shape {items.shape}")
    if not np.all(np.isfinite(items)):
        raise ValueError(f"{'poses' if kind == 'inverse' else 'lengths'}: must be finite")
    return kind, items


def _with(options: SolveOptions | None, **given) -> SolveOptions:
    """``options`` (default: the defaults) with the keywords given (not None) in place of
    its fields."""
    return dataclasses.replace(options or SolveOptions(),
                               **{k: v for k, v in given.items() if v is not None})


def solve_path(design: Design, poses=None, lengths=None, *, free=(), fixed_lengths=None,
         force=None, moment=None, steps: int | None = None, tol: float | None = None,
         progress: bool | Callable[[int, int], None] | None = None,
         options: SolveOptions | None = None) -> SweepResult:
    """Solve a path of points in order, each continued from the last good point (a
    warm start: :func:`pcm.solver.statics.inverse` / :func:`~pcm.solver.statics.forward` with
    ``guess=``), with every point's verdicts; any design (n < 6 legs: ``free``; n > 6:
    ``fixed_lengths``, as for inverse kinematics, the same at every point).

    poses : (N, 6) [x, y, z, rx, ry, rz] (m, rad) for inverse kinematics, or lengths :
    (N, n) leg lengths (m) for forward kinematics (give exactly one). The first point is
    a cold solve (on_branch: on the reference configuration's branch). A later point is
    continued from the last good one; where that path ends (a fold) or the point is out
    of reach, the point is solved cold: on_branch False if that converges (a jump, kept
    out of the path), not converged (NaN) if not; either way the path goes on from the
    last good point. Good: converged, and on the branch (for the first, any converged).
    force, moment (N, N m, base frame, at the platform origin), steps, tol: as for a
    single solve. options: a :class:`~pcm.solver.results.SolveOptions` for every point's
    solve (cold start, scheme, steps, tolerances); ``steps`` and ``tol``, where given,
    take precedence over its own. progress: as for :func:`sweep`, called after every
    point.
    """
    kind, items = _items(design, poses, lengths)
    N = items.shape[0]
    progress = as_callback(progress, f"{kind} path: points")
    opts = dict(options=_with(options, steps=steps, tol=tol), force=force, moment=moment)
    out = _empty(N, design.n_legs)
    last = None
    for i, item in enumerate(items):
        if kind == "inverse":
            s = inverse(design, item[:3], item[3:], free=free, lengths=fixed_lengths,
                        guess=last, **opts)
        else:
            s = forward(design, item, guess=last, **opts)
        _store(out, i, s, True)
        if s.converged and (last is None or s.on_branch):
            last = s
        if progress is not None:
            progress(i + 1, N)
    return SweepResult(kind=kind, inputs=items, verdicts=True, path=True, **out)


def sweep(design: Design, poses=None, lengths=None, *, executor: cf.Executor | None = None,
          chunk_size: int | None = None, force=None, moment=None, steps: int | None = None,
          tol: float | None = None, verdicts: bool = True,
          progress: bool | Callable[[int, int], None] | None = None,
          options: SolveOptions | None = None) -> SweepResult:
    """Solve many points, on ``executor`` (default: a local process pool on all cores).

    poses : (N, 6) [x, y, z, rx, ry, rz] (m, rad) for inverse kinematics, or
    lengths : (N, n) leg lengths (m) for forward kinematics (give exactly one).
    chunk_size : points per task (default: N / DEFAULT_TASKS rounded up, at least 16
        points). Each chunk's first point is solved cold and the others from their
        neighbour, so the results depend on the chunking in the last digits (~1e-11 m);
        the default depends on N alone, so the same input gives the same bits on any
        machine and executor.
    force, moment : platform load (N, N m) at the platform-frame origin, base frame, for
        every point.
    steps : integration steps per leg (default 20); tol : the solver's tolerance (scaled
        residual, default :data:`pcm.solver.results.DEFAULT_TOL`), for single solves and chains.
    verdicts : compute every point's stability and geometry (default); False skips them
        for speed, and the result says so. On the prototype's random map (inverse
        kinematics) a point without verdicts costs about 0.6 of one with them: the
        verdicts' scan is an exact Jacobian on the full grid, which continuation
        otherwise does without (its last coarse one steers the next point).
    progress : True draws a bar on stderr (points done, rate, time left) when stderr is
        a terminal; a callable is called as progress(points done, total) when a chunk
        finishes.
    options : a :class:`~pcm.solver.results.SolveOptions` for every point (the cold
        solves take all of it; the chains continued from them its tol and max_iter, and
        their first point's steps and scheme); ``steps`` and ``tol``, where given, take
        precedence over its own.
    """
    kind, items = _items(design, poses, lengths)
    N = items.shape[0]
    progress = as_callback(progress, f"{kind} sweep: points")
    opts = {"force": force, "moment": moment, "verdicts": bool(verdicts),
            "options": _with(options, steps=steps, tol=tol)}
    own = executor is None
    workers = os.cpu_count() or 1
    if chunk_size is None:
        chunk_size = max(16, -(-N // DEFAULT_TASKS))
    chunks = [(a, min(a + chunk_size, N)) for a in range(0, N, chunk_size)]
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {executor.submit(_solve_chunk, design, kind, items[a:b], opts): (a, b)
                   for a, b in chunks}
        parts = {}
        done = 0
        for fut in cf.as_completed(futures):
            a, b = futures[fut]
            parts[a] = fut.result()
            done += b - a
            if progress is not None:
                progress(done, N)
    finally:
        if own:
            executor.shutdown()
    keys = ("lengths", "tensions", "position", "rotvec", "converged", "residual",
            "iterations", "stable", "admissible", "on_branch", "clearance")
    merged = {k: np.concatenate([parts[a][k] for a, _ in chunks]) for k in keys}
    merged["flags"] = [f for a, _ in chunks for f in parts[a]["flags"]]
    if not verdicts:
        for key in ("stable", "admissible", "clearance", "flags"):
            merged[key] = None
    return SweepResult(kind=kind, inputs=items, verdicts=bool(verdicts), **merged)
