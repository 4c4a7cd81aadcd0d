"""The verdicts' compiled part: each leg's conjugate points with its ends held (a sign
and double-root watch of det M(s) along the Jacobi fields), and the rods' distances.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .linalg import _det
from .residuals import _assemble_dense, _eval_leg, _hold, _platform_terms, eval_work
from .rod import WORK_SHAPE, integrate
from .layout import (
    FL_BASE, FL_TIP, MAXDIR, NPEAK, P_FORCE, P_G_OVER_E, P_KBT_INV, P_KSE_INV, P_LOFF,
    P_RADIUS,    P_USTAR, PK_AT, PK_AXIAL, PK_BENDING, PK_CURVATURE, PK_EQUIVALENT, PK_SHEAR, ST, X_N)
from .counts import leg_size, leg_unknowns, unknown_scale


#: A local minimum of |det M(s)| is a (double) root when it is below this fraction of
#: |det M| one grid step either side of it.
DOUBLE_ROOT = 1e-8


@njit(cache=True)
def _held_column(flags, k, y, t, ls, ms, scale, M, j):
    """Column j of M(s): the variation of position (scaled by ls) and of the held tip
    condition at s along tangent row t (state y), times the unknown's scale."""
    for i in range(3):
        M[i, j] = t[i] / ls * scale
    spherical = flags[FL_TIP] != 0
    full = k == 6
    if spherical:
        if full:
            for i in range(3):
                M[3 + i, j] = t[12 + i] / ms * scale
        else:
            # (R[:, 0] . dm, R[:, 1] . dm)
            M[3, j] = (y[3] * t[12] + y[6] * t[13] + y[9] * t[14]) / ms * scale
            M[4, j] = (y[4] * t[12] + y[7] * t[13] + y[10] * t[14]) / ms * scale
    elif full:
        # vee of the skew part of R^T dR (body-frame rotation variation)
        e = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                v = 0.0
                for c in range(3):
                    v += y[3 + 3 * c + a] * t[3 + 3 * c + b]
                e[a, b] = v
        M[3, j] = 0.5 * (e[2, 1] - e[1, 2]) * scale
        M[4, j] = 0.5 * (e[0, 2] - e[2, 0]) * scale
        M[5, j] = 0.5 * (e[1, 0] - e[0, 1]) * scale
    else:
        # (R[:, 0] . dR[:, 2], R[:, 1] . dR[:, 2])
        M[3, j] = (y[3] * t[5] + y[6] * t[8] + y[9] * t[11]) * scale
        M[4, j] = (y[4] * t[5] + y[7] * t[8] + y[10] * t[11]) * scale


@njit(cache=True)
def _held_det(flags, k, y, T, ls, ms, scales, M):
    """det M(s) from the state y and the k tangent rows T[0..k-1] at s."""
    for j in range(k):
        _held_column(flags, k, y, T[j], ls, ms, unknown_scale(j, flags[FL_BASE], scales), M, j)
    return _det(M, k)


@njit(cache=True)
def _held_det_at(P, flags, x, s_len, steps, scheme, scales, k, Y, W, M):
    """det M(s_len) of the rod cut at s_len (the state at s does not depend on L)."""
    integrate(P, flags, s_len, x, steps, scheme, k, np.int64(-1), Y, W, np.zeros((0, ST)),
              np.zeros((0, 1, 1)))
    return _held_det(flags, k, Y[0], Y[1:], scales[0], scales[2], scales, M)


@njit(cache=True)
def _sgn(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True)
def _leg_conjugate_points(P, flags, L, x, nsteps, scheme, scales, rec_all, out):
    """Conjugate points of one leg with its ends held: arc lengths s in (0, L) where
    M(s) (position and held-tip-condition variations per base-unknown variation) is
    singular, from the tangents recorded after every step (rec_all, nsteps + 1 rows).

    Candidates are grid intervals where det M(s) changes sign (a simple root) and
    interior local minima of |det M(s)| (a double root, as the two bending planes of a
    straight round rod give, touches zero without a change of sign). Each is refined on
    the rod cut at intermediate lengths: bisection on the sign (40 halvings), or
    golden-section search on |det| (40 steps), kept if |det| falls below DOUBLE_ROOT
    times its value a grid step away. Stores up to MAXCP of them in out, ascending;
    returns how many there are.
    """
    k = leg_size(flags)
    ls = scales[0]
    ms = scales[2]
    N = nsteps
    h = L / N
    M = np.zeros((6, 6))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    det = np.zeros(N)
    for j in range(N):
        det[j] = _held_det(flags, k, rec_all[j + 1, 0], rec_all[j + 1, 1:], ls, ms, scales,
                           M)
    count = 0
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for j in range(1, N):
        a = h * j
        b = h * (j + 1)
        root = -1.0
        if _sgn(det[j]) != _sgn(det[j - 1]):
            sa = _sgn(det[j - 1])
            for _ in range(40):
                mid = 0.5 * (a + b)
                steps = max(1, int(np.round(mid / h)))
                if _sgn(_held_det_at(P, flags, x, mid, steps, scheme, scales, k, Y, W,
                                     M)) == sa:
                    a = mid
                else:
                    b = mid
            root = 0.5 * (a + b)
        elif abs(det[j]) < abs(det[j - 1]) and (j == N - 1 or abs(det[j]) <= abs(det[j + 1])):
            jn = min(j + 1, N - 1)
            lo = h * j
            hi = h * (jn + 1)
            ref = max(abs(det[j - 1]), abs(det[jn]))
            c1 = hi - g * (hi - lo)
            c2 = lo + g * (hi - lo)
            f1 = abs(_held_det_at(P, flags, x, c1, max(1, int(np.round(c1 / h))), scheme,
                                  scales, k, Y, W, M))
            f2 = abs(_held_det_at(P, flags, x, c2, max(1, int(np.round(c2 / h))), scheme,
                                  scales, k, Y, W, M))
            for _ in range(40):
                if f1 < f2:
                    hi = c2
                    c2 = c1
                    f2 = f1
                    c1 = hi - g * (hi - lo)
                    f1 = abs(_held_det_at(P, flags, x, c1, max(1, int(np.round(c1 / h))),
                                          scheme, scales, k, Y, W, M))
                else:
                    lo = c1
                    c1 = c2
                    f1 = f2
                    c2 = lo + g * (hi - lo)
                    f2 = abs(_held_det_at(P, flags, x, c2, max(1, int(np.round(c2 / h))),
                                          scheme, scales, k, Y, W, M))
            s_min = 0.5 * (lo + hi)
            if min(f1, f2) < DOUBLE_ROOT * ref and s_min < L * (1.0 - 1e-7):
                root = s_min
        if root >= 0.0:
            # the same root can be found from both sides of a grid point (a sign change
            # in one interval, a minimum of |det| in the next): keep it once
            for q in range(min(count, out.shape[0])):
                if abs(out[q] - root) <= 1e-6 * L:
                    root = -1.0
        if root >= 0.0:
            if count < out.shape[0]:
                # insertion keeps them ascending (a refined double root can precede a
                # sign change found in the same interval)
                q = count
                while q > 0 and out[q - 1] > root:
                    out[q] = out[q - 1]
                    q -= 1
                out[q] = root
            count += 1
    return count


@njit(cache=True)
def _leg_peaks(P, L, x, nsteps, rec_all, centres, peaks):
    """One leg's centreline (nsteps + 1, 3) at the grid points and its peaks (NPEAK,
    layout's PK_ slots) from its recorded states rec_all[:, 0] (p, R row-major, m; n(s)
    = n(0) - f s with n(0) = x[X_N:X_N + 3]): the strains of pcm.solver.strain at the
    outer surface, from the rod-frame force R^T n and moment R^T m."""
    r = P[P_RADIUS]
    ge = P[P_G_OVER_E]
    for c in range(NPEAK):
        peaks[c] = 0.0
    for q in range(nsteps + 1):
        y = rec_all[q, 0]
        s = L * q / nsteps
        for i in range(3):
            centres[q, i] = y[i]
        m0 = y[12]
        m1 = y[13]
        m2 = y[14]
        n0 = x[X_N] - P[P_FORCE] * s
        n1 = x[X_N + 1] - P[P_FORCE + 1] * s
        n2 = x[X_N + 2] - P[P_FORCE + 2] * s
        k0 = P[P_KBT_INV] * (y[3] * m0 + y[6] * m1 + y[9] * m2)      # u - u*, rod frame
        k1 = P[P_KBT_INV + 1] * (y[4] * m0 + y[7] * m1 + y[10] * m2)
        k2 = P[P_KBT_INV + 2] * (y[5] * m0 + y[8] * m1 + y[11] * m2)
        u0 = k0 + P[P_USTAR]
        u1 = k1 + P[P_USTAR + 1]
        peaks[PK_CURVATURE] = max(peaks[PK_CURVATURE], np.sqrt(u0 * u0 + u1 * u1))
        bending = r * np.sqrt(k0 * k0 + k1 * k1)
        axial = abs(P[P_KSE_INV + 2] * (y[5] * n0 + y[8] * n1 + y[11] * n2))
        shear = r * abs(k2)
        eq = np.sqrt((axial + bending) ** 2 + 3.0 * (ge * shear) ** 2)
        peaks[PK_BENDING] = max(peaks[PK_BENDING], bending)
        peaks[PK_AXIAL] = max(peaks[PK_AXIAL], axial)
        peaks[PK_SHEAR] = max(peaks[PK_SHEAR], shear)
        if q == 0 or eq > peaks[PK_EQUIVALENT]:
            peaks[PK_EQUIVALENT] = eq
            peaks[PK_AT] = s


@njit(cache=True)
def scan_state(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, work, cps, ncp, centres,
               peaks):
    """The Jacobian blocks and what the verdicts need of one equilibrium, from one
    integration per leg: work = (r_all, A_all, B_all, C_all, D_all, Y, W) gets what
    evaluate(want_jac=True, want_L=True) gives (the same arithmetic); cps (n, MAXCP),
    ncp (n,): each leg's conjugate points with its ends held (_leg_conjugate_points);
    centres (n, nsteps + 1, 3): the centrelines at the grid points (m, base frame);
    peaks (n, NPEAK): each leg's largest bending curvature and strains on the grid, and
    where (layout's PK_ slots). Returns the balance residual (6,)."""
    n = Pm.shape[0]
    r_all, A_all, B_all, C_all, D_all, Y, W = work
    Dc = np.zeros((6, 7))
    rec = np.zeros((0, ST))
    bal = np.zeros(6)
    for i in range(6):
        for c in range(n + 6):
            D_all[i, c] = 0.0
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        rec_all = np.zeros((nsteps + 1, k + 2, ST))
        P = Pm[leg]
        _eval_leg(P, leg_flags[leg], L[leg], X[leg], pc, Rp, scales, nsteps, scheme, np.bool_(True),
                  np.bool_(True), Y, W, rec, r_all[leg], A_all[leg], B_all[leg], C_all[leg],
                  Dc, rec_all)
        for i in range(6):
            bal[i] += r_all[leg, k + i]
            D_all[i, leg] = Dc[i, 0]
            for c in range(6):
                D_all[i, n + c] += Dc[i, 1 + c]
        arc = L[leg] + P[P_LOFF]  # the rod's arc length
        ncp[leg] = _leg_conjugate_points(P, leg_flags[leg], arc, X[leg], nsteps, scheme,
                                         scales, rec_all, cps[leg])
        _leg_peaks(P, arc, X[leg], nsteps, rec_all, centres[leg], peaks[leg])
    Dp = np.zeros((6, 6))
    _platform_terms(load, pc, Rp, scales, bal, Dp)
    for i in range(6):
        for c in range(6):
            D_all[i, n + c] += Dp[i, c]
    _hold(load, pc, Rp, scales, bal, C_all, D_all, np.bool_(True), n)
    return bal


@njit(cache=True)
def verdict_scan(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, J, r, cps, ncp,
                 centres, peaks):
    """Everything the verdicts on an equilibrium need, from one integration per leg
    (scan_state), with the Jacobian dense: J, r the residual and full Jacobian as
    jacobian_dense (rows: leg residuals, then the balance; columns: leg unknowns, then
    [L_1..L_n], pc, psi); cps, ncp, centres, peaks as scan_state's."""
    work = eval_work(Pm.shape[0])
    r_all, A_all, B_all, C_all, D_all, _, _ = work
    bal = scan_state(Pm, leg_flags, L, X, pc, Rp, load, scales, nsteps, scheme, work, cps, ncp,
                     centres, peaks)
    _assemble_dense(leg_flags, leg_unknowns(leg_flags), r_all, A_all, B_all, C_all, D_all, bal, r, J)


@njit(cache=True)
def _segment_distance(A, a, B, b):
    """Shortest distance between the segments A[a]-A[a+1] and B[b]-B[b+1] (3-D; A, B are
    (k, 3) polylines), in scalars (no temporaries)."""
    d1x = A[a + 1, 0] - A[a, 0]
    d1y = A[a + 1, 1] - A[a, 1]
    d1z = A[a + 1, 2] - A[a, 2]
    d2x = B[b + 1, 0] - B[b, 0]
    d2y = B[b + 1, 1] - B[b, 1]
    d2z = B[b + 1, 2] - B[b, 2]
    rx = A[a, 0] - B[b, 0]
    ry = A[a, 1] - B[b, 1]
    rz = A[a, 2] - B[b, 2]
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if aa <= 1e-300 and e <= 1e-300:
        return np.sqrt(rx * rx + ry * ry + rz * rz)
    if aa <= 1e-300:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= 1e-300:
            t = 0.0
            s = min(max(-c / aa, 0.0), 1.0)
        else:
            bb = d1x * d2x + d1y * d2y + d1z * d2z
            den = aa * e - bb * bb
            s = min(max((bb * f - c * e) / den, 0.0), 1.0) if den > 1e-300 * aa * e else 0.0
            t = (bb * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / aa, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((bb - c) / aa, 0.0), 1.0)
    wx = rx + s * d1x - t * d2x
    wy = ry + s * d1y - t * d2y
    wz = rz + s * d1z - t * d2z
    return np.sqrt(wx * wx + wy * wy + wz * wz)


@njit(cache=True)
def rod_gaps(centres, radii, gaps, where):
    """Surface gaps between every pair of rods: gaps (n, n), gaps[i, j] = the shortest
    distance between the centreline polylines of rods i and j (centres (n, k, 3), m,
    base frame) minus radii[i] + radii[j] (negative: the rods interpenetrate); the
    diagonal is inf. where (n, n, 2): the arc-length indices of the closest segments."""
    n = centres.shape[0]
    k = centres.shape[1]
    # bounding spheres of the segments: a pair is skipped when their spheres are
    # farther apart than the closest pair found so far
    mid = np.zeros((n, k - 1, 3))
    rad = np.zeros((n, k - 1))
    for i in range(n):
        for a in range(k - 1):
            d2 = 0.0
            for c in range(3):
                mid[i, a, c] = 0.5 * (centres[i, a, c] + centres[i, a + 1, c])
                d = centres[i, a + 1, c] - centres[i, a, c]
                d2 += d * d
            rad[i, a] = 0.5 * np.sqrt(d2)
    for i in range(n):
        gaps[i, i] = np.inf
        for j in range(i + 1, n):
            best = np.inf
            bi = 0
            bj = 0
            for a in range(k - 1):
                for b in range(k - 1):
                    wx = mid[i, a, 0] - mid[j, b, 0]
                    wy = mid[i, a, 1] - mid[j, b, 1]
                    wz = mid[i, a, 2] - mid[j, b, 2]
                    if np.sqrt(wx * wx + wy * wy + wz * wz) - rad[i, a] - rad[j, b] >= best:
                        continue
                    d = _segment_distance(centres[i], a, centres[j], b)
                    if d < best:
                        best = d
                        bi = a
                        bj = b
            g = best - radii[i] - radii[j]
            gaps[i, j] = g
            gaps[j, i] = g
            where[i, j, 0] = bi
            where[i, j, 1] = bj
            where[j, i, 0] = bj
            where[j, i, 1] = bi


@njit(cache=True)
def polylines_touch(centres, radii, coarse):
    """Whether two rods' centreline polylines (centres (n, k, 3), m) come closer than the
    sum of their radii (rod_gaps < 0), measured first on every coarse-th point, then on
    every coarse/2-th, and so on: when a sub-polyline stays farther than its chord error
    (curvature (c h)^2 / 8 per rod at stride c) from contact, the full polylines cannot
    touch either, and finer strides are not measured."""
    n = centres.shape[0]
    k = centres.shape[1]
    if n < 2:
        return False
    # each rod's longest segment and largest turning angle per length (its curvature)
    hmax = np.zeros(n)
    kmax = np.zeros(n)
    for i in range(n):
        for a in range(k - 1):
            h = 0.0
            for c in range(3):
                d = centres[i, a + 1, c] - centres[i, a, c]
                h += d * d
            h = np.sqrt(h)
            hmax[i] = max(hmax[i], h)
            if a > 0 and h > 0.0:
                # turning angle between the unit tangents of segments a - 1 and a
                hp = 0.0
                t = 0.0
                for c in range(3):
                    d = centres[i, a, c] - centres[i, a - 1, c]
                    hp += d * d
                hp = np.sqrt(hp)
                if hp > 0.0:
                    for c in range(3):
                        e = ((centres[i, a + 1, c] - centres[i, a, c]) / h
                             - (centres[i, a, c] - centres[i, a - 1, c]) / hp)
                        t += e * e
                    kmax[i] = max(kmax[i], np.sqrt(t) / h)
    gaps = np.zeros((n, n))
    where = np.zeros((n, n, 2), dtype=np.int64)
    stride = coarse
    while stride > 1:
        m = (k - 1) // stride + 1
        if (k - 1) % stride != 0:
            m += 1
        sub = np.zeros((n, m, 3))
        for i in range(n):
            for a in range(m):
                p = min(a * stride, k - 1)
                for c in range(3):
                    sub[i, a, c] = centres[i, p, c]
        rod_gaps(sub, radii, gaps, where)
        near = False
        for i in range(n):
            for j in range(i + 1, n):
                sag_i = kmax[i] * (stride * hmax[i]) ** 2 / 8.0
                sag_j = kmax[j] * (stride * hmax[j]) ** 2 / 8.0
                if gaps[i, j] - sag_i - sag_j < 0.0:
                    near = True
        if not near:
            return False
        stride //= 2
    rod_gaps(np.ascontiguousarray(centres), radii, gaps, where)
    for i in range(n):
        for j in range(i + 1, n):
            if gaps[i, j] < 0.0:
                return True
    return False


@njit(cache=True)
def frames_geometry(rods, radii, base_points, base_axes, tips, tip_axes, coarse, base_out,
                    plat_out, touch):
    """The geometry of k time steps in one call: for frame f, plate_depths of its rod
    centrelines rods[f] (n, N, 3) (m, base frame) with the attachments at tips[f] (n, 3)
    and their axes tip_axes[f] (n, 3) into base_out[f], plat_out[f] (n,); touch[f] <-
    polylines_touch(rods[f], radii, coarse)."""
    for f in range(rods.shape[0]):
        plate_depths(rods[f], base_points, base_axes, tips[f], tip_axes[f], base_out[f],
                     plat_out[f])
        touch[f] = polylines_touch(rods[f], radii, coarse)


@njit(cache=True)
def plate_depths(centres, base_points, base_axes, tips, tip_axes, base_out, plat_out):
    """How far each rod's centreline (centres (n, k, 3), m) reaches beyond the plane of
    its base hole (through base_points (n, 3), normal base_axes (n, 3), the rods' side
    positive) and beyond that of its attachment (tips (n, 3), normal tip_axes (n, 3),
    pointing away from the rod): base_out, plat_out (n,) m, >= 0."""
    n = centres.shape[0]
    for i in range(n):
        lo = 0.0
        hi = 0.0
        for a in range(centres.shape[1]):
            b = 0.0
            t = 0.0
            for c in range(3):
                b += (centres[i, a, c] - base_points[i, c]) * base_axes[i, c]
                t += (centres[i, a, c] - tips[i, c]) * tip_axes[i, c]
            lo = min(lo, b)
            hi = max(hi, t)
        base_out[i] = -lo
        plat_out[i] = hi
