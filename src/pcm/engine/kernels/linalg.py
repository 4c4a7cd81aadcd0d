"""Dense LU for the small blocks, the Schur complement over the per-leg blocks, and
Levenberg-Marquardt steps on the dense system.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .counts import leg_size, leg_unknowns


@njit(cache=True)
def _lu_factor(A, n, piv):
    """LU factorisation with partial pivoting of A[:n, :n], in place (pivots in piv).

    Returns False when a pivot is zero, not finite, or below 1e-14 of the largest entry
    (numerically singular).
    """
    amax = 0.0
    for i in range(n):
        for j in range(n):
            v = abs(A[i, j])
            if v > amax:
                amax = v
    if not (amax > 0.0) or not np.isfinite(amax):
        return False
    for c in range(n):
        p = c
        best = abs(A[c, c])
        for i in range(c + 1, n):
            v = abs(A[i, c])
            if v > best:
                best = v
                p = i
        if not (best > 1e-14 * amax):
            return False
        piv[c] = p
        if p != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[c, c]
        for i in range(c + 1, n):
            f = A[i, c] * inv
            A[i, c] = f
            if f != 0.0:
                for j in range(c + 1, n):
                    A[i, j] -= f * A[c, j]
    return True


@njit(cache=True)
def _lu_apply(A, n, piv, Bm, nr):
    """Solve with the factors from _lu_factor: Bm[:n, :nr] <- A^-1 Bm, in place.

    The factors satisfy P A = L U with every row swap applied to the whole rows, so all
    swaps are applied to Bm first, then the forward substitution.
    """
    for c in range(n):
        p = piv[c]
        if p != c:
            for j in range(nr):
                tmp = Bm[c, j]
                Bm[c, j] = Bm[p, j]
                Bm[p, j] = tmp
    for c in range(n):
        for i in range(c + 1, n):
            f = A[i, c]
            if f != 0.0:
                for j in range(nr):
                    Bm[i, j] -= f * Bm[c, j]
    for c in range(n - 1, -1, -1):
        inv = 1.0 / A[c, c]
        for j in range(nr):
            v = Bm[c, j]
            for i in range(c + 1, n):
                v -= A[c, i] * Bm[i, j]
            Bm[c, j] = v * inv


@njit(cache=True)
def _lu_solve(A, Bm, n, nr):
    """Solve A[:n,:n] X = Bm[:n,:nr] in place (A overwritten). False if singular."""
    piv = np.zeros(n, dtype=np.int64)
    if not _lu_factor(A, n, piv):
        return False
    _lu_apply(A, n, piv, Bm, nr)
    return True


@njit(cache=True)
def _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all):
    """d(leg residual i)/d(free global variable c) (scaled)."""
    gc = gidx[c]
    if gc < n:
        return B_all[leg, i, 0] if gc == leg else 0.0
    if gc < n + 3 or not rot_chart:
        return B_all[leg, i, 1 + gc - n]
    kk = gc - n - 3
    v = 0.0
    for q in range(3):
        v += B_all[leg, i, 4 + q] * Jr[q, kk]
    return v


@njit(cache=True)
def _balance_col(i, c, gidx, n, rot_chart, Jr, D_all):
    """d(balance i)/d(free global variable c) (scaled)."""
    gc = gidx[c]
    if gc >= n + 3 and rot_chart:
        kk = gc - n - 3
        v = 0.0
        for q in range(3):
            v += D_all[i, n + 3 + q] * Jr[q, kk]
        return v
    return D_all[i, gc]


@njit(cache=True)
def _schur_factor(leg_flags, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all, piv_all,
                  Z_all, S, Spiv):
    """Factor the structured Jacobian: LU of each leg block A_i, Z_i = A_i^-1 B_i, and the
    LU of the 6 x 6 Schur complement S = D - sum C_i Z_i. False if any is singular."""
    if not _schur_complement(leg_flags, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all,
                             piv_all, Z_all, S):
        return False
    return _lu_factor(S, np.int64(6), Spiv)


@njit(cache=True)
def _schur_complement(leg_flags, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all,
                      piv_all, Z_all, S):
    """S <- the 6 x 6 Schur complement D - sum C_i A_i^-1 B_i of the structured Jacobian
    in the free globals gidx (Af_all, piv_all: the legs' LU factors; Z_i = A_i^-1 B_i).
    False if a leg block is singular."""
    n = leg_flags.shape[0]
    for i in range(6):
        for c in range(6):
            S[i, c] = _balance_col(i, c, gidx, n, rot_chart, Jr, D_all)
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        Af = Af_all[leg]
        Z = Z_all[leg]
        for i in range(k):
            for c in range(k):
                Af[i, c] = A_all[leg, i, c]
            for c in range(6):
                Z[i, c] = _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all)
        if not _lu_factor(Af, k, piv_all[leg]):
            return False
        _lu_apply(Af, k, piv_all[leg], Z, np.int64(6))
        for i in range(6):
            for q in range(k):
                cq = C_all[leg, i, q]
                if cq != 0.0:
                    for c in range(6):
                        S[i, c] -= cq * Z[q, c]
    return True


@njit(cache=True)
def _schur_apply(leg_flags, r_all, bal, C_all, Af_all, piv_all, Z_all, S, Spiv, dX, dy):
    """Newton correction -J^-1 r from the factors of _schur_factor. Returns its 2-norm
    (scaled unknowns)."""
    n = leg_flags.shape[0]
    z0 = np.zeros((6, 1))
    rhs = np.zeros((6, 1))
    for i in range(6):
        rhs[i, 0] = -bal[i]
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            z0[i, 0] = r_all[leg, i]
        _lu_apply(Af_all[leg], k, piv_all[leg], z0, np.int64(1))
        for i in range(k):
            dX[leg, i] = z0[i, 0]
        for i in range(6):
            for q in range(k):
                rhs[i, 0] += C_all[leg, i, q] * z0[q, 0]
    _lu_apply(S, np.int64(6), Spiv, rhs, np.int64(1))
    norm2 = 0.0
    for c in range(6):
        dy[c] = rhs[c, 0]
        norm2 += dy[c] * dy[c]
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        Z = Z_all[leg]
        for i in range(k):
            v = -dX[leg, i]
            for c in range(6):
                v -= Z[i, c] * dy[c]
            dX[leg, i] = v
            norm2 += v * v
    return np.sqrt(norm2)


@njit(cache=True)
def _dense_free(leg_flags, r_all, bal, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, J, r):
    """Square Jacobian in the free unknowns: rows leg residuals then balance, columns
    leg unknowns then the 6 free globals. Returns its size."""
    n = leg_flags.shape[0]
    nx = leg_unknowns(leg_flags)
    m = nx + 6
    for i in range(m):
        for c in range(m):
            J[i, c] = 0.0
    off = 0
    for leg in range(n):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            for c in range(k):
                J[off + i, off + c] = A_all[leg, i, c]
            for c in range(6):
                J[off + i, nx + c] = _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all)
        for i in range(6):
            for c in range(k):
                J[nx + i, off + c] = C_all[leg, i, c]
        off += k
    for i in range(6):
        for c in range(6):
            J[nx + i, nx + c] = _balance_col(i, c, gidx, n, rot_chart, Jr, D_all)
    _pack_residual(leg_flags, r_all, bal, r)
    return m


@njit(cache=True)
def _lm_step(leg_flags, J, r, m, lam, dX, dy):
    """Levenberg step (J^T J + lam I) d = -J^T r in the scaled unknowns. False if singular."""
    G = np.zeros((m, m))
    g = np.zeros((m, 1))
    for i in range(m):
        for c in range(i, m):
            v = 0.0
            for q in range(m):
                v += J[q, i] * J[q, c]
            G[i, c] = v
            G[c, i] = v
        v = 0.0
        for q in range(m):
            v += J[q, i] * r[q]
        g[i, 0] = -v
        G[i, i] += lam
    if not _lu_solve(G, g, m, np.int64(1)):
        return False
    _unpack_step(leg_flags, g[:, 0], dX, dy)
    return True


@njit(cache=True)
def _pack_residual(leg_flags, r_all, bal, r):
    """Dense residual vector in the layout of _dense_free: leg residuals, then balance."""
    off = 0
    for leg in range(leg_flags.shape[0]):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            r[off + i] = r_all[leg, i]
        off += k
    for i in range(6):
        r[off + i] = bal[i]
    return off + 6


@njit(cache=True)
def _unpack_step(leg_flags, u, dX, dy):
    off = 0
    for leg in range(leg_flags.shape[0]):
        k = leg_size(leg_flags[leg])
        for i in range(k):
            dX[leg, i] = u[off + i]
        off += k
    for c in range(6):
        dy[c] = u[off + c]


@njit(cache=True)
def _det(M, k):
    """Determinant of M[:k, :k] by LU with partial pivoting (M is overwritten)."""
    d = 1.0
    for c in range(k):
        p = c
        best = abs(M[c, c])
        for i in range(c + 1, k):
            if abs(M[i, c]) > best:
                best = abs(M[i, c])
                p = i
        if best == 0.0:
            return 0.0
        if p != c:
            d = -d
            for j in range(k):
                tmp = M[c, j]
                M[c, j] = M[p, j]
                M[p, j] = tmp
        d *= M[c, c]
        for i in range(c + 1, k):
            f = M[i, c] / M[c, c]
            for j in range(c + 1, k):
                M[i, j] -= f * M[c, j]
    return d
