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
import os
from typing import Callable

import numpy as np

from ..io.progress import as_callback
from ..model.design import Design
from ..solver import statics
from ..solver.batch import Batch, blank, merge, put, put_chain
from ..solver.results import DEFAULT_MAX_ITER, SolveOptions
from ..solver.statics import forward, inverse

__all__ = ["SweepResult", "solve_path", "sweep"]

#: Tasks a large sweep is cut into by default (about 4 per worker on 8 cores). Not tied to
#: the core count: the results depend on the chunking (see ``sweep``).
DEFAULT_TASKS = 32


#: 0.1's name of the batched result, the same class (:class:`pcm.solver.batch.Batch`,
#: which serves paths and workspace maps too).
SweepResult = Batch


def _solve_chunk(design: Design, kind: str, items: np.ndarray, opts: dict):
    """Solve the points of one chunk in order, in compiled code (pcm.solver.statics.chain): each
    is continued from the last converged one, with the compiled part of its verdicts.
    The first point, and any point the chain fails on, get a full solve with every
    fallback."""
    n = design.n_legs
    k = items.shape[0]
    verdicts = opts["verdicts"]
    out = blank(k, n)
    solve_opts = {key: opts[key] for key in ("force", "moment", "verdicts", "options")}

    def single(i):
        item = items[i]
        if kind == "inverse":
            return inverse(design, item[:3], item[3:], **solve_opts)
        return forward(design, item, **solve_opts)

    first = single(0)
    put(out, 0, first, verdicts)
    if k == 1:
        return out
    if not first.converged:  # no start for the chain: every point on its own
        for i in range(1, k):
            put(out, i, single(i), verdicts)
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
        put(out, int(j), single(j), verdicts)
    put_chain(out, c, ok, verdicts, bool(first.on_branch))
    return out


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


def solve_path(design: Design, poses=None, lengths=None, *, free=(), fixed_lengths=None,
         force=None, moment=None, steps: int | None = None, tol: float | None = None,
         progress: bool | Callable[[int, int], None] | None = None,
         options: SolveOptions | None = None) -> Batch:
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
    opts = dict(options=(options or SolveOptions()).replaced(steps=steps, tol=tol),
                force=force, moment=moment)
    out = blank(N, design.n_legs)
    last = None
    for i, item in enumerate(items):
        if kind == "inverse":
            s = inverse(design, item[:3], item[3:], free=free, lengths=fixed_lengths,
                        guess=last, **opts)
        else:
            s = forward(design, item, guess=last, **opts)
        put(out, i, s, True)
        if s.converged and (last is None or s.on_branch):
            last = s
        if progress is not None:
            progress(i + 1, N)
    return Batch.of(kind, items, out, verdicts=True, path=True, design_name=design.name)


def sweep(design: Design, poses=None, lengths=None, *, executor: cf.Executor | None = None,
          chunk_size: int | None = None, force=None, moment=None, steps: int | None = None,
          tol: float | None = None, verdicts: bool = True,
          progress: bool | Callable[[int, int], None] | None = None,
          options: SolveOptions | None = None) -> Batch:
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
            "options": (options or SolveOptions()).replaced(steps=steps, tol=tol)}
    own = executor is None
    workers = os.cpu_count() or 1
    if chunk_size is None:
        chunk_size = max(16, -(-N // DEFAULT_TASKS))
    chunks = [(a, min(a + chunk_size, N)) for a in range(0, N, chunk_size)]
    pool = cf.ProcessPoolExecutor(max_workers=workers) if executor is None else executor
    try:
        futures = {pool.submit(_solve_chunk, design, kind, items[a:b], opts): (a, b)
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
            pool.shutdown()
    return Batch.of(kind, items, merge([parts[a] for a, _ in chunks]),
                    verdicts=bool(verdicts), design_name=design.name)
