"""One trajectory step warm-started by prediction and Broyden updates (track_step), and
the quasi-Newton pieces that the sweeps' chains (:mod:`.sweeps`) share with it.
"""

from __future__ import annotations

import numpy as np

from .iteration import broyden_update, contraction, report
from .jit import njit
from .linalg import _dense_free, _lu_solve, _pack_residual, _unpack_step
from .solvers import _commit, _free_index, _trial
from .residuals import _flipped, _max_residual, eval_work, evaluate
from .rod import coarse_steps
from .rotations import _rodrigues
from .layout import (
    CONVERGED, FLIPPED, I_QN, MAX_ITER, SINGULAR)


#: Quasi-Newton iterations tried per tracked solve, and the residual reduction each must
#: reach, before the tracker falls back to Newton with a fresh Jacobian.
CHORD_MAX = 8
CHORD_CONTRACTION = 0.5


@njit(cache=True)
def _refresh_inverse(model, gfree, gidx, state, inverse, work):
    """H <- inverse Jacobian (scaled, dense) at the current state, on the coarse grid
    (rod.coarse_steps: H only steers the quasi-Newton iterations, whose residuals, and so
    the answer, are on the full grid); inverse = (H, H_state), work = (r_all, A_all,
    B_all, C_all, D_all, Y, W) (see evaluate)."""
    Pm, leg_flags, load, scales, nsteps, scheme = model
    nsteps = coarse_steps(nsteps)
    X, L, pc, Rp, _ = state
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    n = Pm.shape[0]
    want_L = np.bool_(False)
    for i in range(n):
        if gfree[i]:
            want_L = True
    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(True),
                   want_L, r_all, A_all, B_all, C_all, D_all, Y, W)
    _invert_free(leg_flags, gidx, work, bal, inverse)


@njit(cache=True)
def _invert_free(leg_flags, gidx, work, bal, inverse):
    """H <- the inverse of the square Jacobian in the free unknowns (dense layout, see
    _dense_free) from the blocks in work (as evaluate leaves them, with the balance
    residual bal); H_state[0] <- 1, or 0 when it is singular. inverse = (H, H_state)."""
    r_all, A_all, B_all, C_all, D_all, _, _ = work
    H, H_state = inverse
    m = H.shape[0]
    Jr = np.zeros((3, 3))
    J = np.zeros((m, m))
    r = np.zeros(m)
    _dense_free(leg_flags, r_all, bal, A_all, B_all, C_all, D_all, gidx, False, Jr, J, r)
    for i in range(m):
        for j in range(m):
            H[i, j] = 1.0 if i == j else 0.0
    H_state[0] = 1 if _lu_solve(J, H, m, m) else 0


@njit(cache=True)
def _qn_step(H, r, step):
    """step <- -H r: the quasi-Newton step from the residual r (dense layout)."""
    m = H.shape[0]
    for i in range(m):
        v = 0.0
        for j in range(m):
            v += H[i, j] * r[j]
        step[i] = -v


@njit(cache=True)
def _broyden(model, gidx, state, tol, H, r, res, work):
    """Quasi-Newton iterations x <- x - H r with good-Broyden updates of H
    (iteration.broyden_update), from the residual r (dense layout, max norm res) at the
    current state (model, state, work: see _refresh_inverse). Stops at the tolerance, after CHORD_MAX iterations, at a step
    that does not reduce the residual (rejected), or after one that reduces it by less
    than CHORD_CONTRACTION. Returns (iterations, residual, status, theta): theta is the
    largest ratio of consecutive steps' lengths (scaled unknowns, 2-norm), the
    quasi-Newton analogue of newton()'s contraction monitor (0 with fewer than two
    steps)."""
    Pm, leg_flags, load, scales, nsteps, scheme = model
    X, L, pc, Rp, rotvec = state
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    n = Pm.shape[0]
    m = H.shape[0]
    step = np.zeros(m)
    r_new = np.zeros(m)
    dr = np.zeros(m)
    Hy = np.zeros(m)
    sH = np.zeros(m)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    k = 0
    theta = 0.0
    last = 0.0
    for _ in range(CHORD_MAX):
        _qn_step(H, r, step)
        size = 0.0
        for i in range(m):
            size += step[i] * step[i]
        size = np.sqrt(size)
        if k > 0:
            theta = contraction(theta, size, last)
        last = size
        _unpack_step(leg_flags, step, dX, dy)
        if not _trial(1.0, leg_flags, X, L, pc, Rp, rotvec, False, dX, dy, gidx, scales,
                      Xt, Lt, pct, Rpt, rvt):
            break
        balt = evaluate(Pm, leg_flags, Lt, Xt, pct, Rpt, load, scales, nsteps, scheme,
                        np.bool_(False), np.bool_(False), r_all, A_all, B_all, C_all,
                        D_all, Y, W)
        new = _max_residual(leg_flags, r_all, balt)
        k += 1
        if not np.isfinite(new) or new >= res:
            break
        _commit(leg_flags, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec)
        _pack_residual(leg_flags, r_all, balt, r_new)
        for i in range(m):
            dr[i] = r_new[i] - r[i]
        broyden_update(H, step, dr, Hy, sH)
        ok = new < CHORD_CONTRACTION * res
        res = new
        for i in range(m):
            r[i] = r_new[i]
        if res <= tol:
            return k, res, CONVERGED, theta
        if not ok:
            break
    return k, res, MAX_ITER, theta


#: A stored solution joins the predictor's polynomial when its place along the line of
#: the last step (in units of that step) is at least NODE_GAP from every node already
#: chosen, at most NODE_SPAN from the newest, and it lies within NODE_OFFLINE times its
#: distance from the line: the nodes stay distinct, the extrapolation short, and the
#: model of a path that is locally straight honest.
NODE_GAP = 0.5
NODE_SPAN = 7.0
NODE_OFFLINE = 0.05
#: Highest degree of the predictor's polynomial: with more nodes than PREDICT_DEGREE + 1
#: it is their least-squares fit, which damps the stored solutions' errors (see
#: layout.HISTORY).
PREDICT_DEGREE = 4


@njit(cache=True)
def _given(gfree, hist_L, hist_pc, hist_R, q, L, pc, Rp, out):
    """out <- the given variables of history slot q (q = -1: the target in L, pc, Rp),
    the rotation as its matrix entries; returns how many."""
    n = hist_L.shape[1]
    c = 0
    for i in range(n):
        if not gfree[i]:
            out[c] = L[i] if q < 0 else hist_L[q, i]
            c += 1
    for i in range(3):
        if not gfree[n + i]:
            out[c] = pc[i] if q < 0 else hist_pc[q, i]
            c += 1
    if not gfree[n + 3]:
        for i in range(3):
            for j in range(3):
                out[c] = Rp[i, j] if q < 0 else hist_R[q, i, j]
                c += 1
    return c


@njit(cache=True)
def _fit_weights(t, chosen, nh, a, dg, w):
    """w[:nh] <- the weights that evaluate at a the polynomial of degree dg fitted by least
    squares to values at the nodes t[chosen[:nh]] (distinct; nh > dg): Lagrange's
    weights when nh = dg + 1. See _predict."""
    scale = 0.0
    for j in range(nh):
        scale = max(scale, abs(t[chosen[j]]))
    nc = dg + 1
    Q = np.zeros((nh, nc))
    Rt = np.zeros((nc, nc))  # R transposed (lower triangular)
    for j in range(nh):
        v = 1.0
        for p in range(nc):
            Q[j, p] = v
            v *= t[chosen[j]] / scale
    for p in range(nc):  # modified Gram-Schmidt
        for q in range(p):
            d = 0.0
            for j in range(nh):
                d += Q[j, q] * Q[j, p]
            Rt[p, q] = d
            for j in range(nh):
                Q[j, p] -= d * Q[j, q]
        d = 0.0
        for j in range(nh):
            d += Q[j, p] * Q[j, p]
        d = np.sqrt(d)
        Rt[p, p] = d
        for j in range(nh):
            Q[j, p] /= d
    z = np.zeros(nc)  # R^T z = e(a)
    e = 1.0
    for p in range(nc):
        v = e
        for q in range(p):
            v -= Rt[p, q] * z[q]
        z[p] = v / Rt[p, p]
        e *= a / scale
    for j in range(nh):
        v = 0.0
        for p in range(nc):
            v += Q[j, p] * z[p]
        w[j] = v


@njit(cache=True)
def _predict(gfree, history, X, L, pc, Rp):
    """Predict the unknowns (leg unknowns X, and the lengths or the position where free)
    at the target given values in L / pc, Rp, by polynomial interpolation or
    extrapolation through stored solutions (history: see track_step; at least two).

    Along the line of the last step d = g_0 - g_1 of the given variables g, solution j
    sits at t_j = (g_j - g_0) . d / |d|^2 (t_0 = 0, t_1 = -1) and the target at a. The
    newest two always join; older ones join by the NODE_* rules, so that on a path that
    turns back the solutions already found ahead join too. The unknowns are the
    polynomial of degree min(nodes - 1, PREDICT_DEGREE) fitted to the chosen solutions
    (interpolating, or least squares when there are more nodes), evaluated at a: the
    prediction is sum_j w_j (solution j), with w = Q R^-T e(a) from the QR factors of
    the nodes' Vandermonde matrix V = QR (modified Gram-Schmidt, nodes scaled to
    [-1, 1]) and e(a) the powers of the target's place."""
    hist_X, hist_L, hist_pc, hist_R, nhist = history
    n = hist_L.shape[1]
    nmax = min(nhist[0], hist_X.shape[0])
    ng = n + 9
    G = np.zeros((nmax + 1, ng))
    m = 0
    for q in range(nmax):
        m = _given(gfree, hist_L, hist_pc, hist_R, q, L, pc, Rp, G[q])
    _given(gfree, hist_L, hist_pc, hist_R, -1, L, pc, Rp, G[nmax])
    den = 0.0
    for c in range(m):
        den += (G[0, c] - G[1, c]) ** 2
    if den <= 0.0:
        return
    t = np.zeros(nmax + 1)
    off = np.zeros(nmax + 1)
    for q in range(nmax + 1):
        v = 0.0
        w2 = 0.0
        for c in range(m):
            e = G[q, c] - G[0, c]
            v += e * (G[0, c] - G[1, c])
            w2 += e * e
        t[q] = v / den
        off[q] = max(w2 / den - t[q] * t[q], 0.0)  # squared distance from the line
    a = t[nmax]
    chosen = np.zeros(nmax, dtype=np.int64)
    chosen[0] = 0
    chosen[1] = 1
    nh = 2
    for q in range(2, nmax):
        ok = abs(t[q]) <= NODE_SPAN and off[q] <= NODE_OFFLINE ** 2 * t[q] * t[q]
        for j in range(nh):
            if abs(t[q] - t[chosen[j]]) < NODE_GAP:
                ok = False
        if ok:
            chosen[nh] = q
            nh += 1
    w = np.zeros(nh)
    _fit_weights(t, chosen, nh, a, min(nh - 1, PREDICT_DEGREE), w)
    for leg in range(n):
        for i in range(hist_X.shape[2]):
            v = 0.0
            for j in range(nh):
                v += w[j] * hist_X[chosen[j], leg, i]
            X[leg, i] = v
        if gfree[leg]:
            v = 0.0
            for j in range(nh):
                v += w[j] * hist_L[chosen[j], leg]
            L[leg] = v
    for i in range(3):
        if gfree[n + i]:
            v = 0.0
            for j in range(nh):
                v += w[j] * hist_pc[chosen[j], i]
            pc[i] = v


@njit(cache=True)
def _polish(leg_flags, gidx, scales, H, r, X, L, pc, Rp, rotvec, Xs, Ls, pcs, Rs):
    """(Xs, Ls, pcs, Rs) <- the state after the quasi-Newton step -H r (left as they are
    if that step makes a length non-positive)."""
    n = leg_flags.shape[0]
    step = np.zeros(H.shape[0])
    _qn_step(H, r, step)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    _unpack_step(leg_flags, step, dX, dy)
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    if _trial(1.0, leg_flags, X, L, pc, Rp, rotvec, False, dX, dy, gidx, scales, Xt, Lt, pct, Rpt,
              rvt):
        _commit(leg_flags, Xt, Lt, pct, Rpt, rvt, Xs, Ls, pcs, Rs, rvt)


@njit(cache=True)
def track_step(model, gfree, state, tol, history, inverse, info):
    """One solve of a trajectory, warm-started from the previous ones, in place.

    Bundles (:mod:`pcm.engine.kernels.layout`): model, state; history = (hist_X, hist_L,
    hist_pc, hist_R, nhist); inverse = (H, H_state).

    The given variables (lengths for FK, pose for IK: see gfree in newton) are already set
    in L / pc, Rp to the new target; the unknowns hold the previous solution. Steps:
    (1) predict the unknowns by polynomial extrapolation through stored solutions along
    the change of the given variables (_predict); (2) quasi-Newton iterations with H, an
    approximate inverse Jacobian (scaled, dense) kept between calls and improved by
    Broyden's update after every step (residual evaluations only, no sensitivities); if
    they contract poorly, H is refreshed from the exact Jacobian at the current iterate
    and they continue. The accepted state (its residual evaluated, within tol) is
    returned; the history stores it after one more quasi-Newton step (_polish, no
    evaluation), for the next predictor. If the iterations fail, the state is restored
    to the latest stored solution and the status returned: the caller continues from
    there (statics' follow), so that no solve jumps branches.
    The rotation must be entirely free or entirely given (no chart); when given, it is
    passed as the rotation vector ``rotvec`` and Rp is set from it.

    hist_* (HISTORY, ...) hold the last solutions, polished (slot 0 the latest; a target
    equal to the latest replaces it), and nhist[0] how many are valid; H (m, m) and
    H_state[0] = 1 when valid. info (5,): [quasi-Newton iterations, final max |scaled
    residual|, -, Jacobian evaluations, quasi-Newton iterations]. Returns a status code.
    """
    Pm, leg_flags, load, scales, nsteps, scheme = model
    X, L, pc, Rp, rotvec = state
    hist_X, hist_L, hist_pc, hist_R, nhist = history
    H, H_state = inverse
    n = Pm.shape[0]
    gidx = np.zeros(6, dtype=np.int64)
    if _free_index(gfree, gidx) != 6:
        return SINGULAR
    rot_free = gfree[n + 3]
    if not rot_free:
        _rodrigues(rotvec, Rp)  # the given rotation arrives as a rotation vector
    # (1) predictor
    if nhist[0] >= 2:
        _predict(gfree, history, X, L, pc, Rp)
    work = eval_work(n)
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    m = H.shape[0]
    r = np.zeros(m)
    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(False),
                   np.bool_(False), r_all, A_all, B_all, C_all, D_all, Y, W)
    res = _max_residual(leg_flags, r_all, bal)
    _pack_residual(leg_flags, r_all, bal, r)
    qn = 0
    njac = 0
    status = MAX_ITER
    if res <= tol:
        status = CONVERGED
    for attempt in range(2):
        if status == CONVERGED:
            break
        if H_state[0] == 0 or attempt == 1:
            # H from the exact Jacobian at the current iterate
            _refresh_inverse(model, gfree, gidx, state, inverse, work)
            njac += 1
            if H_state[0] == 0:
                break
        # (2) quasi-Newton (Broyden) iterations
        k, res, status, _ = _broyden(model, gidx, state, tol, H, r, res, work)
        qn += k
    if status == CONVERGED and _flipped(leg_flags, r_all, load, Rp):
        status = FLIPPED
    if status != CONVERGED:
        # the caller falls back to continuation from the last solution (hist slot 0),
        # restored here; H is refreshed at the next solve
        for leg in range(n):
            for i in range(6):
                X[leg, i] = hist_X[0, leg, i]
            L[leg] = hist_L[0, leg]
        for i in range(3):
            pc[i] = hist_pc[0, i]
            for j in range(3):
                Rp[i, j] = hist_R[0, i, j]
        H_state[0] = 0
    if status == CONVERGED:
        # the history gets the accepted solution polished by one more quasi-Newton step
        # from its residual r (no evaluation): the extrapolation amplifies the errors of
        # the stored solutions (up to 15x for four), and this step cuts them by the
        # iteration's contraction, so that the next predictor often meets the tolerance
        # by itself. The returned state is the accepted (verified) one.
        Xs = X.copy()
        Ls = L.copy()
        pcs = pc.copy()
        Rs = Rp.copy()
        if H_state[0] == 1:
            _polish(leg_flags, gidx, scales, H, r, X, L, pc, Rp, rotvec, Xs, Ls, pcs, Rs)
        # a target equal to the latest one replaces it (two solutions at one place
        # would leave the predictor no direction)
        same = nhist[0] > 0
        g_new = np.zeros(n + 9)
        g_last = np.zeros(n + 9)
        kg = _given(gfree, hist_L, hist_pc, hist_R, -1, L, pc, Rp, g_new)
        _given(gfree, hist_L, hist_pc, hist_R, 0, L, pc, Rp, g_last)
        for c in range(kg):
            if g_new[c] != g_last[c]:
                same = False
        if not same:
            for h in range(hist_X.shape[0] - 1, 0, -1):
                for leg in range(n):
                    for i in range(6):
                        hist_X[h, leg, i] = hist_X[h - 1, leg, i]
                    hist_L[h, leg] = hist_L[h - 1, leg]
                for i in range(3):
                    hist_pc[h, i] = hist_pc[h - 1, i]
                    for j in range(3):
                        hist_R[h, i, j] = hist_R[h - 1, i, j]
            nhist[0] = min(nhist[0] + 1, hist_X.shape[0])
        for leg in range(n):
            for i in range(6):
                hist_X[0, leg, i] = Xs[leg, i]
            hist_L[0, leg] = Ls[leg]
        for i in range(3):
            hist_pc[0, i] = pcs[i]
            for j in range(3):
                hist_R[0, i, j] = Rs[i, j]
    report(info, qn, res, njac)
    info[I_QN] = qn
    return status
