"""Damped Newton on the structured Jacobian, and natural-parameter continuation
(follow) whose steps are accepted in the Newton-Kantorovich regime.
"""

from __future__ import annotations

import numpy as np

from .iteration import contraction, report
from .jit import njit
from .linalg import _dense_free, _lm_step, _schur_apply, _schur_factor
from .residuals import _flipped, _max_residual, _merit, eval_work, evaluate
from .rotations import _relative_rotvec, _right_jacobian, _rodrigues, _times_exp
from .layout import (
    CONVERGED, FLIPPED, FL_BASE, INFO, I_ACCEPTED, I_ITER, I_JACOBIANS, I_LM,
    I_RESIDUAL, I_STEP, I_T, I_THETA, MAX_ITER, NONFINITE, PATH_ENDED, RW, SINGULAR,
    STALLED, FOLLOW_TOL, THETA_MAX)
from .counts import leg_size, unknown_scale


@njit(cache=True)
def _set_rotation(rot_chart, rotvec, Rbase, Rp):
    if rot_chart:
        _rodrigues(rotvec, Rp)
    else:
        for i in range(3):
            for j in range(3):
                Rp[i, j] = Rbase[i, j]


@njit(cache=True)
def _trial(alpha, leg_flags, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
           Xt, Lt, pct, Rpt, rvt):
    """State after a step alpha * (dX, dy) in scaled unknowns. False if a length <= 0."""
    n = leg_flags.shape[0]
    ls = scales[0]
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        for i in range(6):
            Xt[leg, i] = X[leg, i]
        for i in range(k):
            Xt[leg, i] = X[leg, i] + alpha * dX[leg, i] * unknown_scale(i, leg_flags[leg, FL_BASE],
                                                                          scales)
        Lt[leg] = L[leg]
    dpsi = np.zeros(3)
    for i in range(3):
        pct[i] = pc[i]
        rvt[i] = rotvec[i]
    for c in range(6):
        gc = gidx[c]
        d = alpha * dy[c]
        if gc < n:
            Lt[gc] = L[gc] + d * ls
        elif gc < n + 3:
            pct[gc - n] = pc[gc - n] + d * ls
        else:
            dpsi[gc - n - 3] = d
    if rot_chart:
        for i in range(3):
            rvt[i] = rotvec[i] + dpsi[i]
        _rodrigues(rvt, Rpt)
    else:
        _times_exp(Rp, dpsi, Rpt)
    for leg in range(n):
        if not (Lt[leg] > 0.0):
            return False
    return True


#: Smallest Newton damping factor tried before falling back to Levenberg-Marquardt.
LAMBDA_MIN = 1e-3
#: Largest change of a pose coordinate or length per Newton step (scaled: fractions of
#: the mean leg length, radians). Without it a cold start far from equilibrium can send
#: the platform through the base in one step and converge to a folded state.
GLOBAL_STEP_MAX = 0.25


@njit(cache=True)
def _free_index(gfree, gidx):
    """Indices of the free global variables into gidx (at most 6); returns their count."""
    m = 0
    for i in range(gfree.shape[0]):
        if gfree[i]:
            if m < 6:
                gidx[m] = i
            m += 1
    return m


@njit(cache=True)
def _commit(leg_flags, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec):
    n = leg_flags.shape[0]
    for leg in range(n):
        for i in range(6):
            X[leg, i] = Xt[leg, i]
        L[leg] = Lt[leg]
    for i in range(3):
        pc[i] = pct[i]
        rotvec[i] = rvt[i]
        for j in range(3):
            Rp[i, j] = Rpt[i, j]


@njit(cache=True)
def newton(model, free, state, opts, out):
    """Solve the coupled boundary-value problem in place (newton_in with fresh work
    arrays)."""
    return newton_in(model, free, state, opts, out, eval_work(model[0].shape[0]))


@njit(cache=True)
def newton_in(model, free, state, opts, out, work):
    """Solve the coupled boundary-value problem in place.

    The arguments are the bundles of :mod:`pcm.engine.kernels.layout`: model = (Pm, leg_flags, load,
    scales, nsteps, scheme), free = (gfree, rot_chart), state = (X, L, pc, Rp, rotvec),
    opts = (tol, maxit, theta_stop), out = (info, r_out, bal_out).

    Damped Newton on the exact structured Jacobian with error-oriented damping
    (Deuflhard's natural monotonicity test: a step lambda * dx is accepted when the
    simplified correction J^-1 r(x + lambda dx), computed with the same factorisation, is
    shorter than (1 - lambda / 4) |dx| in the scaled unknowns). This is insensitive to the
    very different stiffnesses of the legs (axial versus bending), where a residual-norm
    line search stalls. When damping below LAMBDA_MIN would be needed, or the structured
    factorisation is singular, a Levenberg-Marquardt step on the dense system is taken.

    gfree (n + 6, bool): which of [L_1..L_n, pc (3), rotation (3)] are unknowns; exactly
    six must be. rot_chart: when True the rotation unknowns are components of the rotation
    vector ``rotvec`` (Rp = exp(hat(rotvec))), so single components can be held fixed;
    when False the whole rotation is free and updated multiplicatively,
    Rp <- Rp exp(hat(psi)). X (n, 6) leg unknowns, L, pc, Rp, rotvec are updated.

    info (INFO,) receives [iterations, max |scaled residual|, last step length (scaled),
    number of Jacobian evaluations, number of Levenberg-Marquardt steps, THETA]; r_out
    (n, RW) and bal_out (6,) the final scaled residuals (as in ``evaluate``). Returns a
    status code (CONVERGED, MAX_ITER, STALLED, SINGULAR, NONFINITE, or FLIPPED when the
    residual vanished at a half-turn root of a tip condition: rejected, not converged).
    theta_stop: give up (STALLED) as soon as the contraction monitor THETA exceeds it
    (a damped step counts as inf; np.inf: never); for continuation steps, which are then
    halved.

    work = (r_all, A_all, B_all, C_all, D_all, Y, W) (see evaluate): on return A_all ..
    D_all hold the blocks of the last Jacobian evaluated (unchanged when none was).
    """
    Pm, leg_flags, load, scales, nsteps, scheme = model
    gfree, rot_chart = free
    X, L, pc, Rp, rotvec = state
    tol, maxit, theta_stop = opts
    info, r_out, bal_out = out
    n = Pm.shape[0]
    want_L = np.bool_(False)
    for i in range(n):
        if gfree[i]:
            want_L = True
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    Af_all = np.zeros((n, 6, 6))
    piv_all = np.zeros((n, 6), dtype=np.int64)
    Z_all = np.zeros((n, 6, 6))
    S = np.zeros((6, 6))
    Spiv = np.zeros(6, dtype=np.int64)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    dXb = np.zeros((n, 6))
    dyb = np.zeros(6)
    gidx = np.zeros(6, dtype=np.int64)
    if _free_index(gfree, gidx) != 6:
        report(info, 0, np.inf, 0)
        return SINGULAR
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    Jr = np.zeros((3, 3))
    rt_all = np.zeros((n, RW))
    Jd = np.zeros((1, 1))  # allocated at the first Levenberg-Marquardt step
    rd = np.zeros(1)
    if rot_chart:
        _rodrigues(rotvec, Rp)
    status = MAX_ITER
    it = 0
    njac = 0
    nlm = 0
    step = 0.0
    mu = -1.0
    lam_prev = 1.0
    balt = np.zeros(6)
    # the residual alone first: a start that already meets the tolerance (a polish of a
    # tracked or continued solution) needs no Jacobian
    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(False),
                   np.bool_(False), r_all, A_all, B_all, C_all, D_all, Y, W)
    res = _max_residual(leg_flags, r_all, bal)
    if np.isfinite(res) and res > tol and maxit > 0:
        bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(True),
                       want_L, r_all, A_all, B_all, C_all, D_all, Y, W)
        njac += 1
        res = _max_residual(leg_flags, r_all, bal)
    phi = _merit(leg_flags, r_all, bal)
    theta = 0.0
    while True:
        if not np.isfinite(res):
            status = NONFINITE
            break
        if res <= tol:
            status = FLIPPED if _flipped(leg_flags, r_all, load, Rp) else CONVERGED
            break
        if it >= maxit:
            status = MAX_ITER
            break
        it += 1
        if rot_chart:
            _right_jacobian(rotvec, Jr)
        accepted = False
        ok = _schur_factor(leg_flags, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all,
                           piv_all, Z_all, S, Spiv)
        if ok:
            nrm = _schur_apply(leg_flags, r_all, bal, C_all, Af_all, piv_all, Z_all, S, Spiv, dX, dy)
            lam = 1.0 if lam_prev >= 1.0 else min(1.0, 4.0 * lam_prev)
            for c in range(6):
                if abs(dy[c]) * lam > GLOBAL_STEP_MAX:
                    lam = GLOBAL_STEP_MAX / abs(dy[c])
            while lam >= LAMBDA_MIN:
                if _trial(lam, leg_flags, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
                          Xt, Lt, pct, Rpt, rvt):
                    balt = evaluate(Pm, leg_flags, Lt, Xt, pct, Rpt, load, scales, nsteps,
                                    scheme, np.bool_(False), np.bool_(False), rt_all,
                                    A_all, B_all, C_all, D_all, Y, W)
                    rest = _max_residual(leg_flags, rt_all, balt)
                    if np.isfinite(rest):
                        if rest <= tol:
                            accepted = True
                            break
                        nrmb = _schur_apply(leg_flags, rt_all, balt, C_all, Af_all, piv_all, Z_all,
                                            S, Spiv, dXb, dyb)
                        if nrmb <= (1.0 - 0.25 * lam) * nrm:
                            accepted = True
                            theta = contraction(theta, nrmb, nrm)
                            break
                        # Kantorovich estimate of a better damping factor
                        d2 = 0.0
                        for leg in range(n):
                            for i in range(6):
                                v = dXb[leg, i] - (1.0 - lam) * dX[leg, i]
                                d2 += v * v
                        for c in range(6):
                            v = dyb[c] - (1.0 - lam) * dy[c]
                            d2 += v * v
                        lam_new = 0.5 * nrm * lam * lam / max(np.sqrt(d2), 1e-300)
                        lam = max(min(lam_new, 0.5 * lam), 0.1 * lam)
                        continue
                lam *= 0.5
            if accepted:
                lam_prev = lam
                step = lam * nrm
                if lam != 1.0:
                    theta = np.inf
                if theta > theta_stop:
                    status = STALLED
                    break
        if not accepted:
            theta = np.inf
            if theta_stop < np.inf:
                status = STALLED
                break
            # Levenberg-Marquardt: damped steps that stay short in the scaled unknowns
            lam_prev = LAMBDA_MIN
            if Jd.shape[0] == 1:
                Jd = np.zeros((6 * n + 6, 6 * n + 6))
                rd = np.zeros(6 * n + 6)
            msz = _dense_free(leg_flags, r_all, bal, A_all, B_all, C_all, D_all, gidx, rot_chart,
                              Jr, Jd, rd)
            if mu < 0.0:
                dmax = 0.0
                for c in range(msz):
                    v = 0.0
                    for q in range(msz):
                        v += Jd[q, c] * Jd[q, c]
                    dmax = max(dmax, v)
                mu = 1e-3 * dmax
            for _ in range(40):
                if _lm_step(leg_flags, Jd, rd, msz, mu, dX, dy) and _trial(
                        1.0, leg_flags, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
                        Xt, Lt, pct, Rpt, rvt):
                    balt = evaluate(Pm, leg_flags, Lt, Xt, pct, Rpt, load, scales, nsteps, scheme,
                                    np.bool_(False), np.bool_(False), rt_all, A_all,
                                    B_all, C_all, D_all, Y, W)
                    phit = _merit(leg_flags, rt_all, balt)
                    if np.isfinite(phit) and phit < phi:
                        accepted = True
                        mu = mu / 3.0
                        break
                mu = mu * 4.0
            nlm += 1
            if not accepted:
                status = STALLED if ok else SINGULAR
                break
            step = 0.0
            for leg in range(n):
                for i in range(6):
                    step = max(step, abs(dX[leg, i]))
            for c in range(6):
                step = max(step, abs(dy[c]))
        _commit(leg_flags, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec)
        # the accepted trial's residual is known: stop there if it passes, without the
        # Jacobian at the solution
        rest = _max_residual(leg_flags, rt_all, balt)
        if rest <= tol:
            for leg in range(n):
                for i in range(RW):
                    r_all[leg, i] = rt_all[leg, i]
            bal = balt
            res = rest
            status = FLIPPED if _flipped(leg_flags, r_all, load, Rp) else CONVERGED
            break
        bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(True),
                       want_L, r_all, A_all, B_all, C_all, D_all, Y, W)
        njac += 1
        res = _max_residual(leg_flags, r_all, bal)
        phi = _merit(leg_flags, r_all, bal)
    report(info, it, res, njac)
    info[I_STEP] = step
    info[I_LM] = nlm
    info[I_THETA] = theta
    for leg in range(n):
        for i in range(RW):
            r_out[leg, i] = r_all[leg, i]
    for i in range(6):
        bal_out[i] = bal[i]
    return status


#: Smallest step of follow(), as a fraction of the whole path from g0 to g1.
FOLLOW_MIN_STEP = 1.0 / 4096.0


@njit(cache=True)
def _set_given(gfree, g0, g1, t, L, pc, rotvec, Rp, rot_chart, n):
    """Given values at t in [0, 1] of the straight path g0 -> g1 ([L, pc, rotation
    vector]) into L, pc and the rotation (Rp from the rotation vector when it is given
    entirely; the given components of rotvec in a chart)."""
    for i in range(n + 6):
        if not gfree[i]:
            v = g0[i] + t * (g1[i] - g0[i])
            if i < n:
                L[i] = v
            elif i < n + 3:
                pc[i - n] = v
            else:
                rotvec[i - n - 3] = v
    if not gfree[n + 3] and not rot_chart:
        _rodrigues(rotvec, Rp)


@njit(cache=True)
def _state_gap(leg_flags, gfree, rot_chart, scales, X1, L1, pc1, Rp1, rv1, X2, L2, pc2, Rp2, rv2):
    """Distance between two states in the scaled unknowns (leg unknowns by their scales,
    free lengths and position by ls, free rotation in rad)."""
    n = leg_flags.shape[0]
    ls = scales[0]
    d2 = 0.0
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            v = (X1[leg, i] - X2[leg, i]) / unknown_scale(i, leg_flags[leg, FL_BASE], scales)
            d2 += v * v
        if gfree[leg]:
            v = (L1[leg] - L2[leg]) / ls
            d2 += v * v
    for i in range(3):
        if gfree[n + i]:
            v = (pc1[i] - pc2[i]) / ls
            d2 += v * v
    if rot_chart:
        for i in range(3):
            if gfree[n + 3 + i]:
                v = rv1[i] - rv2[i]
                d2 += v * v
    elif gfree[n + 3]:
        w = np.zeros(3)
        _relative_rotvec(Rp1, Rp2, w)
        d2 += w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    return np.sqrt(d2)


@njit(cache=True)
def follow(model, free, state, path, opts, out):
    """Natural-parameter continuation along the straight path from (g0, load0) to
    (g1, load1), in place, from the converged state (X, L, pc, Rp, rotvec) at its start.
    Bundles (:mod:`pcm.engine.kernels.layout`): model (its load is not used), free, state,
    path = (g0, g1, load0, load1), opts = (tol, maxit), out = (info, r_out, bal_out).

    g0, g1 (n + 6): values of [L_1..L_n, pc, rotation vector] (only the given entries,
    not gfree, are used); load0, load1: load arrays (see Design.load_vector), linearly
    interpolated. Each step predicts the unknowns by extrapolating the last two accepted
    equilibria (the first from the start alone) and corrects them by Newton. A step is
    accepted only if Newton converged with full steps, each contracting by THETA_MAX or
    better (the Newton-Kantorovich regime: the root is the unique one near the
    prediction), and the correction is shorter than the prediction's own move (a jump to
    another branch would need a long one); otherwise it is halved, down to
    FOLLOW_MIN_STEP of the path, and accepted steps double the next. info (INFO,):
    [Newton iterations, final residual, t reached, Jacobian evaluations, accepted steps,
    largest accepted THETA]. Returns CONVERGED at t = 1 (the state is the end's
    equilibrium), else PATH_ENDED (the state is the last equilibrium reached, at t =
    info[I_T]).
    """
    n = model[0].shape[0]
    return follow_tangent(model, free, state, path, opts, out,
                          (np.zeros((n, 6)), np.zeros(n), np.zeros(3), np.zeros(3)),
                          eval_work(n))


@njit(cache=True)
def follow_tangent(model, free, state, path, opts, out, tangent, work):
    """follow() with the path's tangent at its start: tangent = (dX (n, 6), dL (n,),
    dpc (3,), dpsi (3,)), the change of the unknowns (physical units; the rotation by
    Rp exp(hat(t dpsi)), body frame) per unit of the path parameter t, zero where given.
    Until a step is accepted its predictor is the start plus t times the tangent (with a
    zero tangent: the start itself, as follow's), and such a step is accepted only when
    its correction is no longer than the tangent's move, as the secant steps are. work:
    the Newton solves' work arrays (see newton_in: they end with the blocks of the last
    Jacobian evaluated)."""
    Pm, leg_flags, _, scales, nsteps, scheme = model
    gfree, rot_chart = free
    X, L, pc, Rp, rotvec = state
    g0, g1, load0, load1 = path
    tol, maxit = opts
    info, r_out, bal_out = out
    n = Pm.shape[0]
    sub = np.zeros(INFO)
    load = load0.copy()
    step_model = (Pm, leg_flags, load, scales, nsteps, scheme)  # load: interpolated in place
    # the last accepted equilibrium (s) and the one before it (q), at t and t_q
    Xs = X.copy()
    Ls = L.copy()
    pcs = pc.copy()
    Rps = Rp.copy()
    rvs = rotvec.copy()
    Xq = X.copy()
    Lq = L.copy()
    pcq = pc.copy()
    Rpq = Rp.copy()
    rvq = rotvec.copy()
    Xp = X.copy()
    Lp = L.copy()
    pcp = pc.copy()
    Rpp = Rp.copy()
    rvp = rotvec.copy()
    w = np.zeros(3)
    tX, tL, tpc, tpsi = tangent
    tangent_on = False
    for leg in range(n):
        for i in range(6):
            tangent_on = tangent_on or tX[leg, i] != 0.0
        tangent_on = tangent_on or tL[leg] != 0.0
    for i in range(3):
        tangent_on = tangent_on or tpc[i] != 0.0 or tpsi[i] != 0.0
    t = 0.0
    tq = -1.0
    dt = 1.0
    its = 0
    njac = 0
    acc = 0
    worst = 0.0
    res = np.inf
    status = CONVERGED
    while t < 1.0:
        tt = min(1.0, t + dt)
        for i in range(load.shape[0]):
            load[i] = load0[i] + tt * (load1[i] - load0[i])
        # predictor: secant through the last two equilibria (rotations on SO(3))
        a = (tt - t) / (t - tq) if tq >= 0.0 else 0.0
        b = tt if tq < 0.0 and tangent_on else 0.0  # along the start's tangent
        for leg in range(n):
            for i in range(6):
                X[leg, i] = Xs[leg, i] + a * (Xs[leg, i] - Xq[leg, i]) + b * tX[leg, i]
            L[leg] = (Ls[leg] + a * (Ls[leg] - Lq[leg]) + b * tL[leg] if gfree[leg]
                      else Ls[leg])
        for i in range(3):
            pc[i] = (pcs[i] + a * (pcs[i] - pcq[i]) + b * tpc[i] if gfree[n + i]
                     else pcs[i])
            rotvec[i] = rvs[i] + a * (rvs[i] - rvq[i]) if gfree[n + 3 + i] else rvs[i]
        if gfree[n + 3] and not rot_chart and b != 0.0:
            for i in range(3):
                w[i] = b * tpsi[i]
            _times_exp(Rps, w, Rp)
        elif gfree[n + 3] and not rot_chart and a != 0.0:
            _relative_rotvec(Rpq, Rps, w)
            for i in range(3):
                w[i] *= a
            _times_exp(Rps, w, Rp)
        else:
            for r_ in range(3):
                for c in range(3):
                    Rp[r_, c] = Rps[r_, c]
        _set_given(gfree, g0, g1, tt, L, pc, rotvec, Rp, rot_chart, n)
        _copy_state(X, L, pc, Rp, Xp, Lp, pcp, Rpp)
        for i in range(3):
            rvp[i] = rotvec[i]
        # points on the way need not be polished: FOLLOW_TOL, and tol only at the end
        code = newton_in(step_model, free, state,
                         (tol if tt >= 1.0 else max(tol, FOLLOW_TOL), maxit, THETA_MAX),
                         (sub, r_out, bal_out), work)
        its += int(sub[I_ITER])
        njac += int(sub[I_JACOBIANS])
        ok = code == CONVERGED and sub[I_THETA] <= THETA_MAX
        if ok and (a != 0.0 or b != 0.0):
            moved = _state_gap(leg_flags, gfree, rot_chart, scales, Xp, Lp, pcp, Rpp, rvp, Xs, Ls,
                               pcs, Rps, rvs)
            fixed = _state_gap(leg_flags, gfree, rot_chart, scales, X, L, pc, Rp, rotvec, Xp, Lp,
                               pcp, Rpp, rvp)
            ok = fixed <= moved
        if ok:
            _copy_state(Xs, Ls, pcs, Rps, Xq, Lq, pcq, Rpq)
            for i in range(3):
                rvq[i] = rvs[i]
            tq = t
            t = tt
            acc += 1
            worst = max(worst, sub[I_THETA])
            res = sub[I_RESIDUAL]
            _copy_state(X, L, pc, Rp, Xs, Ls, pcs, Rps)
            for i in range(3):
                rvs[i] = rotvec[i]
            dt = 2.0 * dt
        else:
            _copy_state(Xs, Ls, pcs, Rps, X, L, pc, Rp)
            for i in range(3):
                rotvec[i] = rvs[i]
            dt = 0.5 * dt
            if dt < FOLLOW_MIN_STEP:
                status = PATH_ENDED
                break
    if status == PATH_ENDED and acc > 0:
        # leave the residuals of the last equilibrium reached in r_out, bal_out
        for i in range(load.shape[0]):
            load[i] = load0[i] + t * (load1[i] - load0[i])
        newton_in(step_model, free, state, (tol, maxit, np.inf), (sub, r_out, bal_out),
                  work)
        res = sub[I_RESIDUAL]
    report(info, its, res, njac)
    info[I_T] = t
    info[I_ACCEPTED] = acc
    info[I_THETA] = worst
    return status


@njit(cache=True)
def _copy_state(X, L, pc, Rp, Xd, Ld, pcd, Rpd):
    """Copy leg unknowns, lengths, platform position and rotation into the *d arrays."""
    for leg in range(X.shape[0]):
        Ld[leg] = L[leg]
        for i in range(6):
            Xd[leg, i] = X[leg, i]
    for i in range(3):
        pcd[i] = pc[i]
        for j in range(3):
            Rpd[i, j] = Rp[i, j]
