"""Residuals of the coupled boundary-value problem and their structured Jacobian blocks.

Residuals of one leg (scaled): tip position error (p(L) - pc - Rp r) / ls (3), then
  clamped tip, full (clamped base or spin unknown): vee of the skew part of E = (Rp Ra)^T R(L)
      (3; sin(angle) * axis: zero when the frames coincide, and at a half turn, see ALIGN)
  clamped tip, tangent only (torsion-free symmetric base): (E e3)_x, (E e3)_y (2; zero when
      the rod's tip tangent is the platform's attachment normal, or its reverse)
  spherical tip, full: m(L) / ms (3);  tangent-only: (d1 . m(L), d2 . m(L)) / ms (2)
Platform balance (scaled, 6): (sum n_i(L) - F - W) / fs and
  (sum (p_i(L) - pc) x n_i(L) + m_i(L) - M - (Rp c) x W) / ms,
each row a guide holds replaced by its constraint.

Scales: ls (length), fs (force), ms = fs * ls (moment). Unknowns are scaled likewise:
n(0) by fs, mu by ms, angles in rad, L and pc by ls, the platform rotation psi in rad
(Rp <- Rp exp(hat(psi)), body frame). Global variables g (n + 6): [L_1..L_n, pc (3),
psi (3)]; a solve fixes exactly n of them.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .rod import WORK_SHAPE, integrate
from .layout import (
    ALIGN, CLAMPED, FL_BASE, FL_SPIN, FL_TIP, LD_COM, LD_FORCE, LD_HELD,
    LD_HELD_POS, LD_HELD_R, LD_MOMENT, LD_WEIGHT, MAXDIR, P_FORCE, P_LOFF, P_RA, P_TIP, RW,
    ST, X_N)
from .counts import leg_size, leg_unknowns, unknown_scale


@njit(cache=True)
def _cross_into(a0, a1, a2, b0, b1, b2, out, o):
    out[o] = a1 * b2 - a2 * b1
    out[o + 1] = a2 * b0 - a0 * b2
    out[o + 2] = a0 * b1 - a1 * b0


@njit(cache=True)
def _tip_rows(P, flags, Y, row, pc, Rp, scales, out, jac):
    """Leg residual (jac False) or its linearisation along tangent row ``row`` (jac True).

    Row 0 of Y holds the tip state. With jac True, out gets d(residual) for a unit change
    of that row's variable; the caller scales the column. The pose terms are added by
    the caller.
    """
    ls = scales[0]
    ms = scales[2]
    clamped = flags[FL_BASE] == CLAMPED
    spherical = flags[FL_TIP] != 0
    full = clamped or (flags[FL_SPIN] != 0)
    y = Y[0]
    t = Y[row]
    if not jac:
        # position residual
        for i in range(3):
            q = pc[i]
            for c in range(3):
                q += Rp[i, c] * P[P_TIP + c]
            out[i] = (y[i] - q) / ls
    else:
        for i in range(3):
            out[i] = t[i] / ls
    # orientation / tip-moment residual
    if not spherical:
        # E = Rt^T R(L), Rt = Rp Ra;  dE = Rt^T dR(L)
        Rt = np.zeros((3, 3))
        for i in range(3):
            for c in range(3):
                a = 0.0
                for d in range(3):
                    a += Rp[i, d] * P[P_RA + 3 * d + c]
                Rt[i, c] = a
        E = np.zeros((3, 3))
        src = y if not jac else t
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    e += Rt[c, a] * src[3 + 3 * c + b]
                E[a, b] = e
        if full:
            out[3] = 0.5 * (E[2, 1] - E[1, 2])
            out[4] = 0.5 * (E[0, 2] - E[2, 0])
            out[5] = 0.5 * (E[1, 0] - E[0, 1])
        else:
            out[3] = E[0, 2]
            out[4] = E[1, 2]
        if not jac:
            out[ALIGN] = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0) if full else E[2, 2]
    else:
        if not jac:
            out[ALIGN] = 1.0
        if full:
            for i in range(3):
                out[3 + i] = t[12 + i] / ms if jac else y[12 + i] / ms
        else:
            if not jac:
                out[3] = (y[3] * y[12] + y[6] * y[13] + y[9] * y[14]) / ms
                out[4] = (y[4] * y[12] + y[7] * y[13] + y[10] * y[14]) / ms
            else:
                out[3] = (t[3] * y[12] + t[6] * y[13] + t[9] * y[14]
                          + y[3] * t[12] + y[6] * t[13] + y[9] * t[14]) / ms
                out[4] = (t[4] * y[12] + t[7] * y[13] + t[10] * y[14]
                          + y[4] * t[12] + y[7] * t[13] + y[10] * t[14]) / ms


@njit(cache=True)
def _eval_leg(P, flags, L, x, pc, Rp, scales, nsteps, scheme, want_jac, want_L, Y, W, rec,
              r, A, B, C, Dc, rec_all=np.zeros((0, 1, 1))):
    """Integrate one leg and form its residual and, when want_jac, its Jacobian blocks.

    On return r[:k] is the leg residual and r[k:k+6] this leg's additive term of the
    platform balance (n(L) / fs and ((p(L) - pc) x n(L) + m(L)) / ms), all scaled.
    Blocks (scaled): A (k x k) leg residual vs leg unknowns; B (k x 7) leg residual vs
    [L, pc (3), psi (3)]; C (6 x k) balance vs leg unknowns; Dc (6 x 7) this leg's part
    of the balance vs [L, pc, psi]. The L columns are zero unless want_L. When rec_all
    has nsteps + 1 rows, the state and tangent rows after every step are stored there
    (see integrate).
    """
    k = leg_size(flags)
    L = L + P[P_LOFF]  # the commanded length -> the rod's arc length
    ls = scales[0]
    fs = scales[1]
    ms = scales[2]
    nd = 0
    jL = -1
    if want_jac:
        nd = k
        if want_L:
            jL = k
            nd = k + 1
    integrate(P, flags, L, x, nsteps, scheme, nd, jL, Y, W, rec, rec_all)
    y = Y[0]
    nLx = x[X_N] - P[P_FORCE] * L
    nLy = x[X_N + 1] - P[P_FORCE + 1] * L
    nLz = x[X_N + 2] - P[P_FORCE + 2] * L
    jcol = np.zeros(6)
    bb = np.zeros(6)
    _tip_rows(P, flags, Y, np.int64(0), pc, Rp, scales, r, np.bool_(False))
    ax = y[0] - pc[0]
    ay = y[1] - pc[1]
    az = y[2] - pc[2]
    r[k] = nLx / fs
    r[k + 1] = nLy / fs
    r[k + 2] = nLz / fs
    _cross_into(ax, ay, az, nLx, nLy, nLz, r, k + 3)
    for i in range(3):
        r[k + 3 + i] = (r[k + 3 + i] + y[12 + i]) / ms
    if not want_jac:
        return
    # columns: leg unknowns, then the length
    for j in range(nd):
        if j == jL:
            dnx = -P[P_FORCE]
            dny = -P[P_FORCE + 1]
            dnz = -P[P_FORCE + 2]
            scale = ls
        elif j < 3:
            dnx = 1.0 if j == 0 else 0.0
            dny = 1.0 if j == 1 else 0.0
            dnz = 1.0 if j == 2 else 0.0
            scale = fs
        else:
            dnx = 0.0
            dny = 0.0
            dnz = 0.0
            scale = unknown_scale(j, flags[FL_BASE], scales)
        _tip_rows(P, flags, Y, 1 + j, pc, Rp, scales, jcol, np.bool_(True))
        t = Y[1 + j]
        # balance: dn / fs;  (dp x n + a x dn + dm) / ms
        bb[0] = dnx / fs
        bb[1] = dny / fs
        bb[2] = dnz / fs
        bb[3] = (t[1] * nLz - t[2] * nLy + ay * dnz - az * dny + t[12]) / ms
        bb[4] = (t[2] * nLx - t[0] * nLz + az * dnx - ax * dnz + t[13]) / ms
        bb[5] = (t[0] * nLy - t[1] * nLx + ax * dny - ay * dnx + t[14]) / ms
        if j == jL:
            for i in range(k):
                B[i, 0] = jcol[i] * scale
            for i in range(6):
                Dc[i, 0] = bb[i] * scale
        else:
            for i in range(k):
                A[i, j] = jcol[i] * scale
            for i in range(6):
                C[i, j] = bb[i] * scale
    if not want_L:
        for i in range(k):
            B[i, 0] = 0.0
        for i in range(6):
            Dc[i, 0] = 0.0
    # pose columns of the leg residual: d/dpc = -I (times ls / ls), d/dpsi_k
    for i in range(k):
        for c in range(6):
            B[i, 1 + c] = 0.0
    for i in range(3):
        B[i, 1 + i] = -1.0
    for kk in range(3):
        # d(Rp r)/dpsi_k = Rp (e_k x r)
        ex = np.zeros(3)
        ex[kk] = 1.0
        cr = np.zeros(3)
        _cross_into(ex[0], ex[1], ex[2], P[P_TIP], P[P_TIP + 1], P[P_TIP + 2], cr,
                    np.int64(0))
        for i in range(3):
            B[i, 4 + kk] = -(Rp[i, 0] * cr[0] + Rp[i, 1] * cr[1] + Rp[i, 2] * cr[2]) / ls
    if flags[FL_TIP] == 0:
        # clamped tip: dE = -hat(w) E with w = Ra^T e_k (row k of Ra)
        full = k == 6
        E = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    rt = 0.0
                    for d in range(3):
                        rt += Rp[c, d] * P[P_RA + 3 * d + a]
                    e += rt * y[3 + 3 * c + b]
                E[a, b] = e
        for kk in range(3):
            w0 = P[P_RA + 3 * kk]
            w1 = P[P_RA + 1 + 3 * kk]
            w2 = P[P_RA + 2 + 3 * kk]
            dE = np.zeros((3, 3))
            for b in range(3):
                # -(w x E[:, b])
                dE[0, b] = -(w1 * E[2, b] - w2 * E[1, b])
                dE[1, b] = -(w2 * E[0, b] - w0 * E[2, b])
                dE[2, b] = -(w0 * E[1, b] - w1 * E[0, b])
            if full:
                B[3, 4 + kk] = 0.5 * (dE[2, 1] - dE[1, 2])
                B[4, 4 + kk] = 0.5 * (dE[0, 2] - dE[2, 0])
                B[5, 4 + kk] = 0.5 * (dE[1, 0] - dE[0, 1])
            else:
                B[3, 4 + kk] = dE[0, 2]
                B[4, 4 + kk] = dE[1, 2]
    # balance vs pc: -(dpc x n) / ms = hat(n) dpc / ms, times ls
    for c in range(6):
        for i in range(6):
            Dc[i, 1 + c] = 0.0
    sc = ls / ms
    Dc[3, 1] = 0.0
    Dc[3, 2] = -nLz * sc
    Dc[3, 3] = nLy * sc
    Dc[4, 1] = nLz * sc
    Dc[4, 2] = 0.0
    Dc[4, 3] = -nLx * sc
    Dc[5, 1] = -nLy * sc
    Dc[5, 2] = nLx * sc
    Dc[5, 3] = 0.0


@njit(cache=True)
def _platform_terms(load, pc, Rp, scales, bal, Dp):
    """Subtract the platform's applied loads from the balance and add their pose terms.

    load = [F (3), M (3), Wt (3), c (3), ...]: force and moment at the platform-frame
    origin, platform weight and its point of application in the platform frame (the rest:
    see _hold). Dp (6 x 6) gets d(balance)/d[pc, psi] of the weight's moment (dead loads).
    """
    fs = scales[1]
    ms = scales[2]
    a = np.zeros(3)
    for i in range(3):
        a[i] = Rp[i, 0] * load[LD_COM] + Rp[i, 1] * load[LD_COM + 1] + Rp[i, 2] * load[LD_COM + 2]
    wx = load[LD_WEIGHT]
    wy = load[LD_WEIGHT + 1]
    wz = load[LD_WEIGHT + 2]
    bal[0] -= (load[LD_FORCE] + wx) / fs
    bal[1] -= (load[LD_FORCE + 1] + wy) / fs
    bal[2] -= (load[LD_FORCE + 2] + wz) / fs
    mw = np.zeros(3)
    _cross_into(a[0], a[1], a[2], wx, wy, wz, mw, np.int64(0))
    for i in range(3):
        bal[3 + i] -= (load[LD_MOMENT + i] + mw[i]) / ms
    for i in range(6):
        for c in range(6):
            Dp[i, c] = 0.0
    for kk in range(3):
        # d(Rp c)/dpsi_k = Rp (e_k x c);  d(-(a x W)) = -(da x W)
        e = np.zeros(3)
        e[kk] = 1.0
        ec = np.zeros(3)
        _cross_into(e[0], e[1], e[2], load[LD_COM], load[LD_COM + 1], load[LD_COM + 2], ec,
                    np.int64(0))
        da = np.zeros(3)
        for i in range(3):
            da[i] = Rp[i, 0] * ec[0] + Rp[i, 1] * ec[1] + Rp[i, 2] * ec[2]
        dm = np.zeros(3)
        _cross_into(da[0], da[1], da[2], wx, wy, wz, dm, np.int64(0))
        for i in range(3):
            Dp[3 + i, 3 + kk] = -dm[i] / ms


@njit(cache=True)
def eval_work(n):
    """Fresh work arrays of :func:`evaluate` for n legs, as one bundle: (r_all, A_all,
    B_all, C_all, D_all, Y, W), the shapes its docstring gives."""
    return (np.zeros((n, RW)), np.zeros((n, 6, 6)), np.zeros((n, 6, 7)),
            np.zeros((n, 6, 6)), np.zeros((6, n + 6)), np.zeros((MAXDIR + 1, ST)),
            np.zeros(WORK_SHAPE))


@njit(cache=True)
def evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, want_jac, want_L,
             r_all, A_all, B_all, C_all, D_all, Y, W):
    """Residual of the whole robot and, when want_jac, all Jacobian blocks.

    r_all (n, RW): per leg [leg residual (k), balance contribution (6)], zero padded,
    and the tip alignment at ALIGN;
    A_all (n, 6, 6), B_all (n, 6, 7), C_all (n, 6, 6); D_all (6, n + 6): balance vs
    [L_1..L_n, pc, psi]. Returns the balance residual (6,).
    """
    n = Pm.shape[0]
    bal = np.zeros(6)
    rec = np.zeros((0, ST))
    Dc = np.zeros((6, 7))
    if want_jac:
        for i in range(6):
            for c in range(n + 6):
                D_all[i, c] = 0.0
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        _eval_leg(Pm[leg], leg_flags[leg], L[leg], X[leg], pc, Rp, scales, nsteps, scheme, want_jac,
                  want_L, Y, W, rec, r_all[leg], A_all[leg], B_all[leg], C_all[leg], Dc,
                  np.zeros((0, 1, 1)))
        for i in range(6):
            bal[i] += r_all[leg, k + i]
        if want_jac:
            for i in range(6):
                D_all[i, leg] = Dc[i, 0]
                for c in range(6):
                    D_all[i, n + c] += Dc[i, 1 + c]
    Dp = np.zeros((6, 6))
    _platform_terms(load, pc, Rp, scales, bal, Dp)
    if want_jac:
        for i in range(6):
            for c in range(6):
                D_all[i, n + c] += Dp[i, c]
    _hold(load, pc, Rp, scales, bal, C_all, D_all, want_jac, n)
    return bal


@njit(cache=True)
def _hold(load, pc, Rp, scales, bal, C_all, D_all, want_jac, n):
    """A guide holding platform coordinates: the load's LD_HELD slots mark the held ones
    (x, y, z, then rx, ry, rz together), LD_HELD_POS the position and LD_HELD_R the
    rotation (row-major) they are held at. Each held balance row is replaced by its
    constraint: (pc_i - target_i) / ls, or for the rotation vee(skew(Rt^T Rp)) (zero when
    the frames coincide, and at a half turn: see _flipped; its derivative along psi is
    (tr(E) I - E^T) / 2, E = Rt^T Rp). The guide's reaction carries the replaced
    balance."""
    ls = scales[0]
    for i in range(3):
        if load[LD_HELD + i] != 0.0:
            bal[i] = (pc[i] - load[LD_HELD_POS + i]) / ls
            if want_jac:
                for c in range(n + 6):
                    D_all[i, c] = 0.0
                D_all[i, n + i] = 1.0 / ls
                for leg in range(n):
                    for q in range(6):
                        C_all[leg, i, q] = 0.0
    if load[LD_HELD + 3] != 0.0:
        E = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    e += load[LD_HELD_R + 3 * c + a] * Rp[c, b]
                E[a, b] = e
        bal[3] = 0.5 * (E[2, 1] - E[1, 2])
        bal[4] = 0.5 * (E[0, 2] - E[2, 0])
        bal[5] = 0.5 * (E[1, 0] - E[0, 1])
        if want_jac:
            tr = E[0, 0] + E[1, 1] + E[2, 2]
            for i in range(3):
                for c in range(n + 6):
                    D_all[3 + i, c] = 0.0
                for c in range(3):
                    D_all[3 + i, n + 3 + c] = 0.5 * ((tr if i == c else 0.0) - E[c, i])
                for leg in range(n):
                    for q in range(6):
                        C_all[leg, 3 + i, q] = 0.0


@njit(cache=True)
def _norms(leg_flags, r_all, bal):
    """(largest |scaled residual| (inf if any is not finite), sum of squares)."""
    n = leg_flags.shape[0]
    worst = 0.0
    ssq = 0.0
    for leg in range(n + 1):
        if leg < n:
            k = leg_size(leg_flags[leg])
        else:
            k = 6
        for i in range(k):
            v = r_all[leg, i] if leg < n else bal[i]
            if not np.isfinite(v):
                return np.inf, np.inf
            worst = max(worst, abs(v))
            ssq += v * v
    return worst, ssq


@njit(cache=True)
def _flipped(leg_flags, r_all, load, Rp):
    """True when a clamped tip, or the guide's held rotation, sits at the spurious root
    of its orientation residual: the frames (or tangents) at 90 degrees or more apart."""
    for leg in range(leg_flags.shape[0]):
        if r_all[leg, ALIGN] <= 0.0:
            return True
    if load[LD_HELD + 3] != 0.0:
        tr = 0.0
        for a in range(3):
            for c in range(3):
                tr += load[LD_HELD_R + 3 * c + a] * Rp[c, a]
        if tr <= 1.0:
            return True
    return False


@njit(cache=True)
def _max_residual(leg_flags, r_all, bal):
    return _norms(leg_flags, r_all, bal)[0]


@njit(cache=True)
def _merit(leg_flags, r_all, bal):
    return _norms(leg_flags, r_all, bal)[1]


@njit(cache=True)
def jacobian_dense(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme):
    """Residual and full Jacobian of the coupled problem (scaled), for analysis.

    Rows: each leg's residual (k_i), then the balance (6). Columns: each leg's unknowns
    (k_i), then [L_1..L_n], then pc (3), psi (3) (body-frame rotation increment).
    """
    n = Pm.shape[0]
    nx = leg_unknowns(leg_flags)
    r_all, A_all, B_all, C_all, D_all, Y, W = eval_work(n)
    bal = evaluate(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, np.bool_(True),
                   np.bool_(True), r_all, A_all, B_all, C_all, D_all, Y, W)
    rows = nx + 6
    cols = nx + n + 6
    J = np.zeros((rows, cols))
    r = np.zeros(rows)
    _assemble_dense(leg_flags, nx, r_all, A_all, B_all, C_all, D_all, bal, r, J)
    return r, J


@njit(cache=True)
def _assemble_dense(leg_flags, nx, r_all, A_all, B_all, C_all, D_all, bal, r, J):
    """Scatter the legs' residuals and blocks (A: own unknowns, B: length and pose, C:
    their share of the balance) and the balance rows (bal, D) into the dense residual r
    (nx + 6) and Jacobian J (nx + 6, nx + n + 6) in the layout of jacobian_dense; the
    entries it does not set are left as they are (zero on entry)."""
    n = leg_flags.shape[0]
    off = 0
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            r[off + i] = r_all[leg, i]
            for c in range(k):
                J[off + i, off + c] = A_all[leg, i, c]
            J[off + i, nx + leg] = B_all[leg, i, 0]
            for c in range(6):
                J[off + i, nx + n + c] = B_all[leg, i, 1 + c]
        for i in range(6):
            for c in range(k):
                J[nx + i, off + c] = C_all[leg, i, c]
        off += k
    for i in range(6):
        r[nx + i] = bal[i]
        for c in range(n + 6):
            J[nx + i, nx + c] = D_all[i, c]
