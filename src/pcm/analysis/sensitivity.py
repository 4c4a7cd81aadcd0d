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

from .. import io
from ..solver import statics
from ..solver.statics import Solution
from ..solver.verdicts import compliance_from_jacobian

__all__ = ["Linearisation", "linearise", "body_jacobian", "compliance", "stiffness",
           "Stiffness", "ManipulatorJacobian", "manipulator_jacobian"]


@dataclass(frozen=True)
class Linearisation:
    """The FK residual's Jacobian at a solution, factorised (scaled units: see
    :func:`pcm.solver.statics.jacobian`)."""

    solution: Solution
    J: np.ndarray  # dr/dx, scaled: rows leg residuals then balance, columns x
    lu: tuple
    J_lengths: np.ndarray  # dr/dL, scaled
    n_unknowns: int  # leg unknowns; the pose (pc, psi) follows them
    scales: np.ndarray
    full: np.ndarray  # dr/d[x, L, pose], scaled, as pcm.solver.statics.jacobian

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
                         statics.scales(sol), J)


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


def _matrix(A, labels) -> str:
    return "\n".join(f"{lab:>12} " + " ".join(f"{x:10.4f}" for x in row)
                     for lab, row in zip(labels, A))


@dataclass(frozen=True, eq=False)
class Stiffness:
    """Output stiffness of the platform at a solution (SI units, base frame, at the
    platform origin).

    K3 : (3, 3) N/m, dF = K3 dp for a force with the platform free to rotate (no added
        moment): the paper's K.
    K3_rotation_held : (3, 3) N/m, the same with the platform's rotation held.
    K6 : (6, 6), [dF; dM] = K6 [dp; dphi], [translation; rotation], blocks N/m, N/rad,
        N m/m, N m/rad (the inverse of :func:`compliance`; dphi a base-frame rotation).
    ``K["K3"]`` reads a field by name, as the dict this once was.
    """

    K3: np.ndarray
    K3_rotation_held: np.ndarray
    K6: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        return getattr(self, name)

    @property
    def K6_user(self) -> np.ndarray:
        """K6 in user units: blocks N/mm, N/deg, N mm/mm, N mm/deg."""
        K = self.K6.copy()
        K[:3, :3] /= io.MM
        K[:3, 3:] /= io.DEG
        K[3:, 3:] *= io.NMM / io.DEG
        return K

    K6_UNITS = ("[dF (N); dM (N*mm)] = K6 [dp (mm); dphi (deg)], base frame, at the platform "
                "origin; blocks N/mm, N/deg, N*mm/mm, N*mm/deg")

    def to_dict(self) -> dict:
        """JSON-ready: K3_N_per_mm, K3_rotation_held_N_per_mm, K6 (user units) and
        K6_units; the names of the fields and of the CSV's matrices."""
        return {"K3_N_per_mm": io.to_list(self.K3 / io.MM),
                "K3_rotation_held_N_per_mm": io.to_list(self.K3_rotation_held / io.MM),
                "K6": io.to_list(self.K6_user), "K6_units": self.K6_UNITS}

    def text(self) -> str:
        """The three matrices for people (user units)."""
        rows = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
        return ("stiffness K3 (N/mm), platform free to rotate\n" + _matrix(self.K3 / io.MM, rows)
                + "\n\nstiffness K3_rotation_held (N/mm), platform rotation held\n"
                + _matrix(self.K3_rotation_held / io.MM, rows)
                + f"\n\nK6 ({self.K6_UNITS})\n" + _matrix(self.K6_user, rows))

    def to_csv(self, path) -> None:
        """One table: header matrix, row, x_mm .. rz_deg; rows Fx_N .. Fz_N of K3 and
        K3_rotation_held (rotation columns empty), then Fx_N .. Mz_Nmm of K6; each entry
        d(row)/d(column): N/mm, N/deg, N mm/mm, N mm/deg. Raises OSError."""
        rows = [["K3", r, *v, "", "", ""] for r, v in zip(io.WRENCH_ROWS, self.K3 / io.MM)]
        rows += [["K3_rotation_held", r, *v, "", "", ""]
                 for r, v in zip(io.WRENCH_ROWS, self.K3_rotation_held / io.MM)]
        rows += [["K6", r, *v] for r, v in zip(io.WRENCH_ROWS, self.K6_user)]
        io.write_csv(path, ["matrix", "row"] + io.POSE_COLUMNS, rows)


def stiffness(sol: Solution, lin: Linearisation | None = None) -> Stiffness:
    """Output stiffness of the platform at a solution (:class:`Stiffness`, SI units, base
    frame). Refused (ValueError) for a design whose guide holds coordinates (infinitely
    stiff there: use :func:`compliance`)."""
    if sol.design.platform_held:
        held = ", ".join(sol.design.platform_held)
        raise ValueError(f"stiffness: the platform guide holds {held}"
                         f" (infinitely stiff there); use compliance() for the free directions")
    C = compliance(sol, lin)
    K6 = np.linalg.inv(C)
    return Stiffness(np.linalg.inv(C[:3, :3]), K6[:3, :3], K6)


@dataclass(frozen=True, eq=False)
class ManipulatorJacobian:
    """The body Jacobian J^b of a solution (Murray, Li and Sastry: the platform's body
    twist [v; w] = g^-1 g_dot, platform frame, per unit change of each leg length).

    J_body : (6, n), rows v (m/m) then w (rad/m), one column per leg.
    """

    J_body: np.ndarray

    def singular_values(self, length: float) -> np.ndarray:
        """(min(6, n),) singular values, descending, of J_body with its rotation rows
        times ``length`` (m), so that every row is dimensionless (m/m)."""
        J = np.array(self.J_body, dtype=float)
        J[3:] *= length
        return np.linalg.svd(J, compute_uv=False)

    def condition_number(self, length: float) -> float:
        """The ratio of the largest to the smallest of :meth:`singular_values` (1 for
        an isotropic robot, inf at a singularity)."""
        sv = self.singular_values(length)
        return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")

    @property
    def J_body_user(self) -> np.ndarray:
        """J_body in the paper's units: v in mm/mm, w in deg/mm."""
        J = self.J_body.copy()
        J[3:] *= io.DEG / io.MM
        return J

    def to_dict(self) -> dict:
        """JSON-ready: J_body (mm/mm, deg/mm), J_body_rows (names with units)."""
        return {"J_body": io.to_list(self.J_body_user), "J_body_rows": io.TWIST_ROWS,
                "J_body_units": "rows vx, vy, vz in mm/mm and wx, wy, wz in deg/mm "
                                "(platform frame), one column per leg"}

    def text(self) -> str:
        """J^b for people (mm/mm, deg/mm; columns: legs 1..n)."""
        rows = ["vx (mm/mm)", "vy (mm/mm)", "vz (mm/mm)", "wx (deg/mm)", "wy (deg/mm)",
                "wz (deg/mm)"]
        return "body Jacobian J^b (columns: legs 1..n)\n" + _matrix(self.J_body_user, rows)

    def to_csv(self, path) -> None:
        """One table: header matrix, row, L1_mm .. Ln_mm; rows vx_mm .. wz_deg; each
        entry d(row)/d(column): mm/mm, deg/mm. Raises OSError."""
        n = self.J_body.shape[1]
        io.write_csv(path, ["matrix", "row"] + io.length_columns(n),
                     [["J_body", r, *v] for r, v in zip(io.TWIST_ROWS, self.J_body_user)])


def manipulator_jacobian(sol: Solution, lin: Linearisation | None = None) -> ManipulatorJacobian:
    """:func:`body_jacobian` as a :class:`ManipulatorJacobian` result."""
    return ManipulatorJacobian(body_jacobian(sol, lin))
