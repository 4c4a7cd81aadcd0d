"""What the Newton-like loops share, written once: Broyden's update of an inverse
Jacobian, Deuflhard's contraction monitor, and the counters they report.

The loops: solvers.newton_in (damped Newton, Levenberg-Marquardt), solvers.follow_tangent
(continuation, newton_in its corrector), chains._broyden (the quasi-Newton iterations of
chains.track_step and of sweeps.solve_chain), and dynamics.step_solve (a time step's
quasi-Newton iterations). Their residuals, steps and acceptance rules differ; the pieces
here do not depend on them. Units: whatever the caller's scaled unknowns and residuals
are (dimensionless in every caller).
"""

from __future__ import annotations

from .jit import njit
from .layout import I_ITER, I_JACOBIANS, I_RESIDUAL


@njit(cache=True)
def broyden_update(H, s, y, Hy, sH):
    """Broyden's "good" update of an approximate inverse Jacobian H (m, m), in place,
    after the step s (m,) changed the residual by y (m,): the least change of H that
    maps y to s,

        H <- H + (s - H y) (s^T H) / (s^T H y);

    skipped (H unchanged, returns False) when s^T H y is zero. Hy, sH (m,) are scratch
    (they hold H y and s^T H afterwards). The sums run in index order, as the loops that
    wrote this before did, so their results are unchanged to the bit."""
    m = H.shape[0]
    for i in range(m):
        v = 0.0
        for j in range(m):
            v += H[i, j] * y[j]
        Hy[i] = v
    den = 0.0
    for i in range(m):
        den += s[i] * Hy[i]
    if den == 0.0:
        return False
    for j in range(m):
        v = 0.0
        for i in range(m):
            v += s[i] * H[i, j]
        sH[j] = v
    for i in range(m):
        f = (s[i] - Hy[i]) / den
        for j in range(m):
            H[i, j] += f * sH[j]
    return True


@njit(cache=True, inline="always")
def contraction(theta, size, last):
    """The contraction monitor after one more step: the largest ratio so far of a step's
    length (``size``: the simplified correction in Newton, the next step in quasi-Newton)
    to the one before it (``last``), from ``theta`` the largest before; lengths in the
    scaled unknowns (2-norm). Below 1 the iteration contracts; see layout.I_THETA."""
    return max(theta, size / max(last, 1e-300))


@njit(cache=True, inline="always")
def report(info, iterations, residual, jacobians):
    """info (the INFO layout's first slots) <- what every loop reports: its iterations
    (I_ITER), the largest |scaled residual| it ended at (I_RESIDUAL) and the Jacobians
    it evaluated (I_JACOBIANS). Each loop adds its own slots (layout.INFO)."""
    info[I_ITER] = iterations
    info[I_RESIDUAL] = residual
    info[I_JACOBIANS] = jacobians
