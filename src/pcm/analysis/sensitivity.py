"""Sensitivities of an equilibrium by the implicit function theorem.

At a converged solution the residual r(x, q) = 0, with x the unknowns of forward
kinematics (every leg's base values and the platform pose) and q a parameter (the leg
lengths, the applied wrench). Then dx/dq = -(dr/dx)^-1 dr/dq: one factorisation of the
exact Jacobian the solver already uses, and no extra solves.

Frames and units (SI): the platform pose change is reported either as a body twist
[v; w] (g^-1 dg, platform frame: Murray, Li and Sastry's body velocity, as the paper's
J^b) or as a spatial displacement [dp; dphi] in the base frame with R <- exp(hat(dphi)) R
(the platform origin's displacement and a base-frame small rotation). Wrenches [F; M] act
at the platform-frame origin, base frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .. import packing, statics
from ..statics import Solution
from ..verdicts import compliance_from_jacobian

__all__ = ["Linearisation", "linearise", "body_jacobian", "compliance", "stiffness"]


@dataclass(frozen=True)
class Linearisation:
    """The FK residual's Jacobian at a solution, factorised (scaled units: see
    :func:`pcm.statics.jacobian`)."""

    solution: Solution
    J: np.ndarray  # dr/dx, scaled: rows leg residuals then balance, columns x
    lu: tuple
    J_lengths: np.ndarray  # dr/dL, scaled
    n_unknowns: int  # leg unknowns; the pose (pc, psi) follows them
    scales: np.ndarray
    full: np.ndarray  # dr/d[x, L, pose], scaled, as pcm.statics.jacobian

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """-(dr/dx)^-1 rhs: the unknowns' response to a residual perturbation."""
        return -scipy.linalg.lu_solve(self.lu, rhs)


def linearise(sol: Solution) -> Linearisation:
    """Factorise dr/dx at a converged forward or inverse kinematics solution (the
    Jacobian computed with its verdicts, or computed now)."""
    sol.check()
    d = sol.design
    _, J = statics.jacobian(sol)
    n = d.n_legs
    nx = J.shape[1] - n - 6
    cols = np.r_[0:nx, nx + n:nx + n + 6]
    Jx = J[:, cols]
    return Linearisation(sol, Jx, scipy.linalg.lu_factor(Jx), J[:, nx:nx + n], nx,
                         packing.scales(d, sol.lengths), J)


def _pose_rows(lin: Linearisation, dx: np.ndarray):
    """Split the pose part of a scaled response into (dp (3, k) m, dpsi (3, k) rad)."""
    ls = lin.scales[0]
    nx = lin.n_unknowns
    return dx[nx:nx + 3] * ls, dx[nx + 3:nx + 6]


def body_jacobian(sol: Solution, lin: Linearisation | None = None) -> np.ndarray:
    """Manipulator Jacobian J^b (6, n): the platform's body twist [v; w] per unit change of
    each leg length, v in m/m (platform frame), w in rad/m. As the paper's J^b (which
    prints w in deg/mm)."""
    lin = linearise(sol) if lin is None else lin
    ls = lin.scales[0]
    dx = lin.solve(lin.J_lengths)  # per scaled length change (ls)
    dp, dpsi = _pose_rows(lin, dx)
    R = sol.R
    return np.vstack([R.T @ dp / ls, dpsi / ls])


def compliance(sol: Solution, lin: Linearisation | None = None) -> np.ndarray:
    """Platform compliance C (6, 6): [dp; dphi] (m, rad; base frame, dphi a base-frame
    rotation vector) per unit [dF; dM] (N, N m; base frame, at the platform origin), leg
    lengths held, loads dead. The platform is free to move in all six directions, except
    those its guide holds (``design.platform_held``): their rows and columns are zero."""
    lin = linearise(sol) if lin is None else lin
    return compliance_from_jacobian(lin.full, sol.design.n_legs, sol.design.held_mask,
                                    lin.scales, sol.R)


def stiffness(sol: Solution, lin: Linearisation | None = None) -> dict:
    """Output stiffness of the platform at a solution (SI units, base frame).

    Returns a dict with
    ``K3``: (3, 3) N/m, dF = K3 dp for a force at the platform origin with the platform
        free to rotate (no added moment) - the paper's K;
    ``K3_rotation_fixed``: (3, 3) N/m, the same with the platform's rotation held;
    ``K6``: (6, 6), [dF; dM] = K6 [dp; dphi], ordering [translation; rotation], units
        N/m, N/rad, N m/m, N m/rad (the inverse of :func:`compliance`).
    """
    if sol.design.platform_held:
        raise ValueError(f"stiffness: the platform guide holds {', '.join(sol.design.platform_held)}"
                         f" (infinitely stiff there); use compliance() for the free directions")
    C = compliance(sol, lin)
    K6 = np.linalg.inv(C)
    return {"K3": np.linalg.inv(C[:3, :3]), "K3_rotation_fixed": K6[:3, :3], "K6": K6}
