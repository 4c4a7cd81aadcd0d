"""Sweep chains: a sequence of solves, each continued from the last converged one, with
the compiled part of every point's verdicts (solve_chain).

A point is reached from the last converged one by a step along its tangent (the exact
Jacobian there, which the point's verdicts needed anyway) and, when that lands close,
quasi-Newton iterations steered by that Jacobian's inverse, accepted only in the
Newton-Kantorovich regime that follow() demands; otherwise by follow() along the same
tangent.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .chains import _broyden, _invert_free, _refresh_inverse
from .linalg import (
    _global_col, _pack_residual, _schur_apply, _schur_complement, _schur_factor)
from .residuals import _flipped, _max_residual, eval_work, evaluate
from .rotations import _relative_rotvec
from .scan import plate_depths, rod_gaps, scan_state
from .solvers import (
    _commit, _copy_state, _free_index, _set_given, _state_gap, _trial, follow_tangent,
    newton)
from .layout import (
    COARSE_TOL, CONVERGED, FLIPPED, FL_BASE, INFO, I_ITER, I_JACOBIANS, I_RESIDUAL,
    MAX_ITER, MAXCP, RW, SINGULAR, THETA_MAX)
from .counts import leg_size, leg_unknowns, unknown_scale


#: The quasi-Newton iterations are tried when the tangent step is at most QN_STEP long
#: (scaled unknowns, 2-norm) and lands within the scaled residual QN_RESIDUAL: the regime
#: of a path's close points; farther, follow() does better.
QN_STEP = 0.5
QN_RESIDUAL = 1e-3


@njit(cache=True)
def _polish_fine(model, gfree, state, tol, H, Hs, work, r_out, bal_out, have_H):
    """From a state converged on a coarser grid, the equilibrium on the model's grid by
    quasi-Newton iterations (_broyden) with H, the inverse Jacobian given (have_H) or
    taken here on the coarse grid (_refresh_inverse). Returns (iterations, status);
    r_out, bal_out get the final residuals (CONVERGED also rules out a half-turn root,
    as newton does)."""
    Pm, leg_flags, load, scales, nsteps, scheme = model
    X, L, pc, Rp, rotvec = state
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    n = Pm.shape[0]
    gidx = np.zeros(6, dtype=np.int64)
    if _free_index(gfree, gidx) != 6:
        return 0, SINGULAR
    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(False),
                   np.bool_(False), r_all, A_all, B_all, C_all, D_all, Y, W)
    res = _max_residual(leg_flags, r_all, bal)
    r = np.zeros(H.shape[0])
    _pack_residual(leg_flags, r_all, bal, r)
    k = 0
    status = CONVERGED if res <= tol else MAX_ITER
    if status != CONVERGED and np.isfinite(res):
        if not have_H:
            _refresh_inverse(model, gfree, gidx, state, (H, Hs), work)
        if Hs[0] == 0:
            return 0, SINGULAR
        k, res, status, _ = _broyden(model, gidx, state, tol, H, r, res, work)
    if status == CONVERGED:
        # _broyden stops at the tolerance right after committing an evaluated step, so
        # r_all is the accepted state's and r its packed residual (balance last)
        m = r.shape[0]
        for i in range(6):
            bal[i] = r[m - 6 + i]
        if _flipped(leg_flags, r_all, load, Rp):
            status = FLIPPED
    for leg in range(n):
        for i in range(RW):
            r_out[leg, i] = r_all[leg, i]
    for i in range(6):
        bal_out[i] = bal[i]
    return k, status


@njit(cache=True)
def _scales_of(L, ei, out):
    """out <- the solver's scales [ls, fs, ms] of lengths L (packing.scales: the mean
    length, ei / ls^2 with ei the mean bending stiffness, fs ls)."""
    ls = 0.0
    for i in range(L.shape[0]):
        ls += L[i]
    ls = ls / L.shape[0]
    fs = ei / ls**2
    out[0] = ls
    out[1] = fs
    out[2] = fs * ls


@njit(cache=True)
def _tangent_step(leg_flags, gfree, gidx, scales, jwork, jbal, state, last, dX, dy):
    """(dX, dy) <- the first-order change of the unknowns (scaled, as newton's steps)
    that keeps the residual at zero when the given values move from ``last`` = (L0,
    pc0, R0) to those in ``state``: -J^-1 (r0 + J_given dg), with J, r0 and J_given the
    Jacobian in the free unknowns, the residual and the given columns at the last
    equilibrium (jwork, jbal as evaluate leaves them; the structured factorisation). The
    rotation, when given, moves by psi = log(R0^T Rp) (body frame, as the Jacobian's psi
    columns). Returns the step's 2-norm (scaled unknowns), or -1 if the Jacobian is
    singular."""
    X, L, pc, Rp, _ = state
    L0, pc0, R0 = last
    r_all, A_all, B_all, C_all, D_all, _, _ = jwork
    n = leg_flags.shape[0]
    ls = scales[0]
    dg = np.zeros(n + 6)
    for i in range(n):
        if not gfree[i]:
            dg[i] = (L[i] - L0[i]) / ls
    for i in range(3):
        if not gfree[n + i]:
            dg[n + i] = (pc[i] - pc0[i]) / ls
    if not gfree[n + 3]:
        w = np.zeros(3)
        _relative_rotvec(R0, Rp, w)
        for i in range(3):
            dg[n + 3 + i] = w[i]
    # rhs = r0 + J_given dg, in the layout of evaluate's residuals
    cols = np.arange(n + 6)  # every global as a column, to read them with _global_col
    Jr = np.zeros((3, 3))
    rhs = np.zeros((n, RW))
    rbal = np.zeros(6)
    for leg in range(n):
        for i in range(leg_size(leg_flags[leg])):
            v = r_all[leg, i]
            for g in range(n + 6):
                if dg[g] != 0.0:
                    v += _global_col(leg, i, g, cols, n, False, Jr, B_all) * dg[g]
            rhs[leg, i] = v
    for i in range(6):
        v = jbal[i]
        for g in range(n + 6):
            v += D_all[i, g] * dg[g]
        rbal[i] = v
    Af_all = np.zeros((n, 6, 6))
    piv_all = np.zeros((n, 6), dtype=np.int64)
    Z_all = np.zeros((n, 6, 6))
    S = np.zeros((6, 6))
    Spiv = np.zeros(6, dtype=np.int64)
    if not _schur_factor(leg_flags, A_all, B_all, C_all, D_all, gidx, False, Jr, Af_all, piv_all,
                         Z_all, S, Spiv):
        return -1.0
    return _schur_apply(leg_flags, rhs, rbal, C_all, Af_all, piv_all, Z_all, S, Spiv, dX, dy)


@njit(cache=True)
def _physical(leg_flags, gidx, scales, dX, dy, tangent):
    """tangent = (tX, tL, tpc, tpsi) <- the scaled step (dX, dy) in physical units (see
    solvers.follow_tangent)."""
    tX, tL, tpc, tpsi = tangent
    n = leg_flags.shape[0]
    for leg in range(n):
        for i in range(6):
            tX[leg, i] = 0.0
        for i in range(leg_size(leg_flags[leg])):
            tX[leg, i] = dX[leg, i] * unknown_scale(i, leg_flags[leg, FL_BASE], scales)
        tL[leg] = 0.0
    for i in range(3):
        tpc[i] = 0.0
        tpsi[i] = 0.0
    for c in range(6):
        gc = gidx[c]
        if gc < n:
            tL[gc] = dy[c] * scales[0]
        elif gc < n + 3:
            tpc[gc - n] = dy[c] * scales[0]
        else:
            tpsi[gc - n - 3] = dy[c]


@njit(cache=True)
def _verdict_data(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, geometry, work, k,
                  vout):
    """Row k of the verdict outputs vout = (S, ncp, base_depth, plat_depth, gaps,
    peaks, scales) at the equilibrium (L, X, pc, Rp), from one scan (scan_state):
    the platform's 6 x 6 Schur complement in the pose (lengths held; NaN when a leg
    block is singular), the legs' conjugate-point counts, the rods' depths beyond their
    plates, their polylines' surface gaps, their peaks (curvatures, strains: layout's
    PK_ slots), and the scales
    they refer to. geometry = (radii, base points, hole axes, attachment points,
    attachment axes), as packing.plate_geometry. Leaves the blocks in work and returns
    the balance residual."""
    radii, base, axes, attach, attach_axes = geometry
    out_S, out_ncp, out_base, out_plat, out_gaps, out_peaks, out_scales = vout
    n = Pm.shape[0]
    cps = np.zeros((n, MAXCP))
    centres = np.zeros((n, nsteps + 1, 3))
    bal = scan_state(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, work, cps,
                     out_ncp[k], centres, out_peaks[k])
    r_all, A_all, B_all, C_all, D_all, _, _ = work
    gpose = np.zeros(6, dtype=np.int64)
    for c in range(6):
        gpose[c] = n + c
    S = np.zeros((6, 6))
    ok = _schur_complement(leg_flags, A_all, B_all, C_all, D_all, gpose, False, np.zeros((3, 3)),
                           np.zeros((n, 6, 6)), np.zeros((n, 6), dtype=np.int64),
                           np.zeros((n, 6, 6)), S)
    for i in range(6):
        for c in range(6):
            out_S[k, i, c] = S[i, c] if ok else np.nan
    tips = np.zeros((n, 3))
    tip_axes = np.zeros((n, 3))
    for leg in range(n):
        for i in range(3):
            a = pc[i]
            b = 0.0
            for c in range(3):
                a += Rp[i, c] * attach[leg, c]
                b += Rp[i, c] * attach_axes[leg, c]
            tips[leg, i] = a
            tip_axes[leg, i] = b
    plate_depths(centres, base, axes, tips, tip_axes, out_base[k], out_plat[k])
    if n > 1:
        rod_gaps(centres, radii, out_gaps[k], np.zeros((n, n, 2), dtype=np.int64))
    for i in range(3):
        out_scales[k, i] = scales[i]
    return bal


@njit(cache=True)
def solve_chain(model, gfree, given, coarse, opts, state, outputs, verdicts, geometry,
                vout):
    """Solve a sequence of problems in order, each continued from the last converged one.

    Bundles (:mod:`pcm.engine.kernels.layout`): model (its scales are replaced, point by point,
    by those of the last converged lengths), state = (X, L, pc, Rp) (the start), opts =
    (tol, maxit, ei) with ei the design's mean bending stiffness (N m^2, for the scales),
    outputs = (out_X, out_L, out_pose, out_R, status, residual, iters).

    given (N, n + 6): per point the values of [L_1..L_n, x, y, z, rx, ry, rz] (m, rad);
    only the entries marked given (not gfree) are used; the rotation is either entirely
    given (a rotation vector) or entirely free. X, L, pc, Rp hold the start (a converged
    solution at given[0]) and are updated. given[0] is not solved: its outputs are the
    start.

    Each later point starts from the last converged one, whose exact Jacobian (on the
    model's grid, in the scales of its own lengths) is known: a tangent step to the new
    given values (_tangent_step). When it is short (QN_STEP) and lands close
    (QN_RESIDUAL), quasi-Newton iterations steered by that Jacobian's inverse
    (_broyden) follow, accepted as follow() accepts a step: each contracting by
    THETA_MAX or better, and the whole correction no longer than the tangent step's own
    move (a jump to another branch would need a long one). Otherwise the point is
    reached by follow() along that tangent (solvers.follow_tangent) on ``coarse`` steps
    per leg (nsteps when coarse <= 0) to the residual COARSE_TOL, then polished on the
    full grid (_polish_fine steered by follow's last Jacobian, then newton). A point that
    fails keeps its status and the next starts from the last converged one.

    At every converged point the exact Jacobian is taken for the next one; with
    ``verdicts`` from the verdicts' scan, whose data go to row k of vout (see
    _verdict_data; rows of points that failed, and row 0, are left as they are). Without
    verdicts, when no length is given (inverse kinematics) and follow() took a Jacobian,
    follow's last one (coarse grid) steers the next tangent instead, which saves a third
    of a point's time; that tangent then goes to follow() directly (quasi-Newton
    iterations need the exact inverse). Outputs per point: unknowns,
    lengths, platform position, rotation matrix, status code, residual (in the scales
    its solve started from), iterations (quasi-Newton, or follow's and the polish's).
    """
    Pm, leg_flags, load, scales0, nsteps, scheme = model
    X, L, pc, Rp = state
    tol, maxit, ei = opts
    out_X, out_L, out_pose, out_R, status, residual, iters = outputs
    n = Pm.shape[0]
    N = given.shape[0]
    sc = np.zeros(3)  # the scales of the last converged lengths: the next solve's
    _scales_of(L, ei, sc)
    jsc = sc.copy()  # the scales of the blocks in jwork
    exact = True  # jwork holds the exact Jacobian (the model's grid) at the last point
    # follow's blocks have every given column when no length is given (inverse
    # kinematics: its Newton iterations take the length columns only when they are free)
    lengths_free = True
    for i in range(n):
        if not gfree[i]:
            lengths_free = False
    pmodel = (Pm, leg_flags, load, sc, nsteps, scheme)
    info = np.zeros(INFO)
    rout = np.zeros((n, RW))
    bout = np.zeros(6)
    rv = np.zeros(3)
    X0 = np.zeros((n, 6))
    L0 = np.zeros(n)
    pc0 = np.zeros(3)
    R0 = np.zeros((3, 3))
    Xp = np.zeros((n, 6))
    Lp = np.zeros(n)
    pcp = np.zeros(3)
    Rpp = np.zeros((3, 3))
    tangent = (np.zeros((n, 6)), np.zeros(n), np.zeros(3), np.zeros(3))
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    last = 0
    m = leg_unknowns(leg_flags) + 6
    H = np.zeros((m, m))
    Hs = np.zeros(1, dtype=np.int64)
    r = np.zeros(m)
    gidx = np.zeros(6, dtype=np.int64)
    nfree = _free_index(gfree, gidx)
    work = eval_work(n)
    jwork = eval_work(n)  # the blocks at the last converged point
    r_all = work[0]
    want_L = np.bool_(True)
    jbal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, sc, nsteps, scheme, np.bool_(True), want_L,
                    jwork[0], jwork[1], jwork[2], jwork[3], jwork[4], jwork[5], jwork[6])
    for k in range(N):
        if k == 0:
            status[k] = CONVERGED
            residual[k] = 0.0
            iters[k] = 0
        else:
            _copy_state(X, L, pc, Rp, X0, L0, pc0, R0)
            for i in range(3):
                rv[i] = given[last, n + 3 + i]
            code = MAX_ITER
            its = 0
            # (1) the tangent step, and quasi-Newton iterations where it lands close
            size = -1.0
            if nfree == 6:
                _set_given(gfree, given[k], given[k], 1.0, L, pc, rv, Rp, False, n)
                size = _tangent_step(leg_flags, gfree, gidx, jsc, jwork, jbal, (X, L, pc, Rp, rv),
                                     (L0, pc0, R0), dX, dy)
            if size >= 0.0:
                _physical(leg_flags, gidx, jsc, dX, dy, tangent)
                # (quasi-Newton needs the exact inverse in the scales it iterates in)
                if exact and size <= QN_STEP and _trial(1.0, leg_flags, X, L, pc, Rp, rv, False,
                                                        dX, dy, gidx, sc, Xt, Lt, pct, Rpt,
                                                        rvt):
                    _commit(leg_flags, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rv)
                    _copy_state(X, L, pc, Rp, Xp, Lp, pcp, Rpp)
                    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, sc, nsteps, scheme,
                                   np.bool_(False), np.bool_(False), work[0], work[1],
                                   work[2], work[3], work[4], work[5], work[6])
                    res = _max_residual(leg_flags, r_all, bal)
                    theta = 0.0
                    if res <= tol:
                        code = CONVERGED
                    elif res <= QN_RESIDUAL:
                        _invert_free(leg_flags, gidx, jwork, jbal, (H, Hs))
                        if Hs[0] == 1:
                            _pack_residual(leg_flags, r_all, bal, r)
                            its, res, code, theta = _broyden(pmodel, gidx,
                                                             (X, L, pc, Rp, rv), tol, H, r,
                                                             res, work)
                    if code == CONVERGED:
                        moved = _state_gap(leg_flags, gfree, False, sc, Xp, Lp, pcp, Rpp, rv, X0,
                                           L0, pc0, R0, rv)
                        fixed = _state_gap(leg_flags, gfree, False, sc, X, L, pc, Rp, rv, Xp, Lp,
                                           pcp, Rpp, rv)
                        if (theta > THETA_MAX or fixed > moved
                                or _flipped(leg_flags, r_all, load, Rp)):
                            code = MAX_ITER
                        else:
                            info[I_RESIDUAL] = res
            else:
                tangent[0][:] = 0.0
                tangent[1][:] = 0.0
                tangent[2][:] = 0.0
                tangent[3][:] = 0.0
            took = False  # work holds follow's blocks and the converged point's residual
            if code != CONVERGED:
                # (2) follow() from the last converged point, its first steps along the
                # tangent
                _copy_state(X0, L0, pc0, R0, X, L, pc, Rp)
                for i in range(3):
                    rv[i] = given[last, n + 3 + i]
                fine = nsteps if coarse <= 0 else coarse
                code = follow_tangent((Pm, leg_flags, load, sc, fine, scheme), (gfree, False),
                                      (X, L, pc, Rp, rv), (given[last], given[k], load, load),
                                      (tol if coarse <= 0 else max(tol, COARSE_TOL), maxit),
                                      (info, rout, bout), tangent, work)
                its = int(info[I_ITER])
                if code == CONVERGED and coarse > 0:
                    # the quasi-Newton polish is steered by follow's last Jacobian (on
                    # its grid, at the last Newton iterate but one) when it took one
                    Hs[0] = 0
                    if info[I_JACOBIANS] > 0:
                        _invert_free(leg_flags, gidx, work, bout, (H, Hs))
                    qn, code = _polish_fine(pmodel, gfree, (X, L, pc, Rp, rv), tol, H, Hs,
                                            work, rout, bout, Hs[0] == 1)
                    its += qn
                    if code != CONVERGED:
                        code = newton(pmodel, (gfree, False), (X, L, pc, Rp, rv),
                                      (tol, maxit, THETA_MAX), (info, rout, bout))
                        its += int(info[I_ITER])
                    else:
                        info[I_RESIDUAL] = _max_residual(leg_flags, rout, bout)
                        took = Hs[0] == 1
            status[k] = code
            residual[k] = info[I_RESIDUAL]
            iters[k] = its
            if code != CONVERGED:
                # the next point starts from the last converged state, whose blocks
                # jwork still holds
                _copy_state(X0, L0, pc0, R0, X, L, pc, Rp)
                continue
            last = k
            exact = verdicts or not (lengths_free and took)
            if not exact:
                # no verdicts: the next tangent is a predictor only, and follow's last
                # Jacobian (coarse grid, at the last Newton iterate but one, in the
                # scales this solve ran in) serves it about as well as the exact one
                jwork[0][:] = work[0]
                jwork[1][:] = work[1]
                jwork[2][:] = work[2]
                jwork[3][:] = work[3]
                jwork[4][:] = work[4]
                for i in range(6):
                    jbal[i] = bout[i]
                jsc[:] = sc
            # the exact Jacobian here, in the scales of these lengths: the next solve's
            _scales_of(L, ei, sc)
            if verdicts:
                jbal = _verdict_data(Pm, leg_flags, L, X, pc, Rp, load, sc, nsteps, scheme,
                                     geometry, jwork, k, vout)
            elif exact:
                jbal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, sc, nsteps, scheme,
                                np.bool_(True), want_L, jwork[0], jwork[1], jwork[2],
                                jwork[3], jwork[4], jwork[5], jwork[6])
            if exact:
                jsc[:] = sc
        for leg in range(n):
            out_L[k, leg] = L[leg]
            for i in range(6):
                out_X[k, leg, i] = X[leg, i]
        for i in range(3):
            out_pose[k, i] = pc[i]
            for j in range(3):
                out_R[k, i, j] = Rp[i, j]
