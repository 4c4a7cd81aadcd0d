"""A design and a state in the compiled kernels' arrays, and back (solver layer).

The one place on the Python side that knows the kernels' layouts (named in
:mod:`pcm.engine.kernels.layout`): the per-leg parameter vectors and flags of a design, the
platform load array, the solver's scales, and the physical quantities held in the leg
unknowns (base force and moment, the base tangent, the tension). SI units, base frame.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from ..model import so3
from ..model.design import BASE_JOINTS, Design
from .kernels import layout as K
from ..model.rod import AIR_DENSITY

__all__ = ["packed", "load_vector", "leg_inertia", "leg_damping", "platform_array",
           "set_platform_load", "step_unknown_scales", "step_options", "platform_motion",
           "perturbation_positions", "step_tensions", "rod_points",
           "scales", "leg_sizes", "unknown_scales", "frames", "plate_geometry", "base_forces",
           "base_moments",
           "base_tangents", "tensions"]


def packed(design: Design):
    """Kernel arrays of a design: (P (n, NP) leg parameters, flags (n, NFLAGS) int64,
    platform weight (3,) N). Computed once per design (it is immutable) and read-only."""
    cached = design.__dict__.get("_packed")
    if cached is None:
        cached = _pack(design)
        design.__dict__["_packed"] = cached
    for a in cached:
        # read-only always: a design unpickled in a worker process brings its arrays
        # back writable, and numba would compile every kernel again for that type
        if a.flags.writeable:
            a.setflags(write=False)
    return cached


def _pack(design: Design):
    n = design.n_legs
    P = np.zeros((n, K.NP))
    # leg_flags (n, NFLAGS) int64: per leg its base joint code, spherical tip, spin unknown
    leg_flags = np.zeros((n, K.NFLAGS), dtype=np.int64)
    for i, leg in enumerate(design.legs):
        rod = leg.rod
        P[i, K.P_BASE:K.P_BASE + 3] = leg.base
        P[i, K.P_RB:K.P_RB + 9] = so3.exp(leg.base_rotation).ravel()
        P[i, K.P_TIP:K.P_TIP + 3] = leg.platform
        P[i, K.P_RA:K.P_RA + 9] = so3.exp(leg.platform_rotation).ravel()
        P[i, K.P_KSE_INV:K.P_KSE_INV + 3] = 1.0 / rod.kse
        P[i, K.P_KBT_INV:K.P_KBT_INV + 3] = 1.0 / rod.kbt
        P[i, K.P_VSTAR:K.P_VSTAR + 3] = (0.0, 0.0, 1.0)
        P[i, K.P_USTAR:K.P_USTAR + 3] = rod.precurvature
        P[i, K.P_FORCE:K.P_FORCE + 3] = rod.line_force(design.gravity)
        P[i, K.P_MOMENT:K.P_MOMENT + 3] = rod.distributed_moment
        leg_flags[i, K.FL_BASE] = (K.TORSION_FREE, K.CLAMPED, K.SPHERICAL)[
            BASE_JOINTS.index(leg.base_joint)]
        leg_flags[i, K.FL_TIP] = leg.platform_joint == "spherical"
        leg_flags[i, K.FL_SPIN] = leg.spin_unknown
    return P, leg_flags, np.array(design.platform_mass * design.gravity)


def load_vector(design: Design, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The kernels' platform-load array (NLOAD,): applied force F (N) and moment M (N m)
    at the platform-frame origin (base frame), the platform weight (N, base frame) and
    its point of application (m, platform frame), then the guide: a held mask over the
    pose coordinates and the pose it holds (nominal position, rotation matrix)."""
    a = np.zeros(K.NLOAD)
    a[K.LD_FORCE:K.LD_FORCE + 3] = force
    a[K.LD_MOMENT:K.LD_MOMENT + 3] = moment
    a[K.LD_WEIGHT:K.LD_WEIGHT + 3] = design.platform_mass * design.gravity
    a[K.LD_COM:K.LD_COM + 3] = design.platform_com
    a[K.LD_HELD:K.LD_HELD + 6] = design.held_mask
    a[K.LD_HELD_POS:K.LD_HELD_POS + 3] = design.held_pose[:3]
    a[K.LD_HELD_R:K.LD_HELD_R + 9] = so3.exp(design.held_pose[3:]).ravel()
    return a


def leg_inertia(design: Design) -> np.ndarray:
    """(n, NINERTIA) per leg, for the vibration kernels: rho A (kg/m) and the diagonal
    of rho J (kg m, rod frame: rho I, rho I, rho 2I)."""
    out = np.zeros((design.n_legs, K.NINERTIA))
    for i, leg in enumerate(design.legs):
        r = leg.rod
        out[i, K.IN_RHOA] = r.density * r.area
        out[i, K.IN_RHOJ:K.IN_RHOJ + 3] = r.density * np.array(
            [r.second_moment, r.second_moment, r.polar_moment])
    return out


def leg_damping(design: Design) -> np.ndarray:
    """(n, NDAMP) per leg, for the time-stepping kernels: the Kelvin-Voigt diagonals
    Bse = eta (A, A, 3A) (N s) and Bbt = eta (3I, 3I, J) (N m^2 s), eta the rod's
    viscosity (Pa s; an incompressible material's extensional viscosity is 3 eta)."""
    out = np.zeros((design.n_legs, K.NDAMP))
    for i, leg in enumerate(design.legs):
        r = leg.rod
        out[i, K.DA_BSE:K.DA_BSE + 3] = r.viscosity * r.area * np.array([1.0, 1.0, 3.0])
        out[i, K.DA_BBT:K.DA_BBT + 3] = r.viscosity * np.array(
            [3.0 * r.second_moment, 3.0 * r.second_moment, r.polar_moment])
        out[i, K.DA_DRAG] = 0.5 * AIR_DENSITY * r.drag_coefficient * r.diameter
    return out


def platform_array(design: Design, R_ref) -> np.ndarray:
    """(NPLAT,) the platform of the time-stepping kernels: mass, centre of mass, inertia
    (platform frame), the reference rotation R_ref of its rotation unknowns (Rp = R_ref
    exp(hat(psi))), its weight; the applied load is zero (see set_platform_load)."""
    a = np.zeros(K.NPLAT)
    a[K.PL_MASS] = design.platform_mass
    a[K.PL_COM:K.PL_COM + 3] = design.platform_com
    a[K.PL_INERTIA:K.PL_INERTIA + 9] = np.asarray(design.platform_inertia).ravel()
    a[K.PL_RREF:K.PL_RREF + 9] = np.asarray(R_ref, dtype=float).ravel()
    a[K.PL_WEIGHT:K.PL_WEIGHT + 3] = design.platform_mass * design.gravity
    return a


def set_platform_load(plat: np.ndarray, force, moment) -> None:
    """Put the applied force (N) and moment (N m) at the platform-frame origin (base
    frame) into a platform array, in place."""
    plat[K.PL_FORCE:K.PL_FORCE + 3] = force
    plat[K.PL_MOMENT:K.PL_MOMENT + 3] = moment


def step_unknown_scales(design: Design, sc) -> np.ndarray:
    """(n, NX) scale of each leg unknown of the time-stepping kernels (all NX slots are
    unknowns there, the spin included), from the scales [ls, fs, ms]."""
    _, leg_flags, _ = packed(design)
    return np.array([[kernels.unknown_scale(j, leg_flags[i, K.FL_BASE], sc) for j in range(K.NX)]
                     for i in range(design.n_legs)])


def platform_motion(zq) -> tuple:
    """(c (..., 3) m, V (..., 3) m/s, psi (..., 3) rad, Omega (..., 3) rad/s) from the
    kernels' platform quantities (..., NPZ): centre of mass, its velocity, the rotation
    unknowns and the body angular velocity."""
    zq = np.asarray(zq)
    return (zq[..., 0:3].copy(), zq[..., 3:6].copy(), zq[..., 6:9].copy(),
            zq[..., 9:12].copy())


def perturbation_positions(rec) -> np.ndarray:
    """(k, 3, 6) the centreline displacement rows dp of recorded vibration columns
    (k, NZ, 6) (kernels.modes.leg_transfer): dp per unit of each base unknown."""
    return np.asarray(rec)[:, K.ZP:K.ZP + 3, :]


def step_options(tol, step_tol, loose, slow, max_iter, central, eps, eps_central,
                 backtrack, weights=(1.0, 1.0)) -> np.ndarray:
    """(NSOPT,) the options of the time-stepping Newton (kernels.dynamics.step_solve):
    tolerances (scaled residual; correction, with its loose residual bound), the
    contraction that refreshes the Jacobian, the iteration limit, the kind of
    differences (central or forward) with their step, the halvings of a step, and the
    factors (force, moment) dividing the platform's rows in the residual measure."""
    a = np.zeros(K.NSOPT)
    a[K.SO_TOL] = tol
    a[K.SO_STEP_TOL] = step_tol
    a[K.SO_LOOSE] = loose
    a[K.SO_SLOW] = slow
    a[K.SO_MAXIT] = max_iter
    a[K.SO_CENTRAL] = 1.0 if central else 0.0
    a[K.SO_EPS] = eps_central if central else eps
    a[K.SO_BACKTRACK] = backtrack
    a[K.SO_WF], a[K.SO_WM] = weights
    return a


def step_tensions(Y0) -> np.ndarray:
    """(..., n) axial force at each base (N, positive = tension), n(0) . R(0) e3, from the
    time-step rods' base states Y0 (..., n, NY_DYN)."""
    Y0 = np.asarray(Y0)
    n0 = Y0[..., K.DY_N:K.DY_N + 3]
    t0 = Y0[..., K.DY_R:K.DY_R + 9].reshape(Y0.shape[:-1] + (3, 3))[..., 2]
    return np.einsum("...j,...j->...", n0, t0)


def rod_points(Y) -> np.ndarray:
    """(..., 3) centreline points (m, base frame) of recorded time-step rod states
    (..., NY_DYN)."""
    return np.asarray(Y)[..., K.DY_P:K.DY_P + 3]


def scales(design: Design, lengths) -> np.ndarray:
    """The solver's scales [ls, fs, ms] (..., 3) of leg lengths (..., n): length (the
    mean leg length, m), force (mean EI / ls^2, N) and moment (fs ls, N m). Residuals and
    unknowns are divided by them, so that every block is O(1); tolerances refer to them
    (kernels.sweeps._scales_of computes them the same way)."""
    ls = np.mean(np.asarray(lengths, dtype=float), axis=-1)
    fs = design.bending_stiffness / ls**2
    return np.stack([ls, fs, fs * ls], axis=-1)


def leg_sizes(design: Design) -> list[int]:
    """Number of base unknowns of each leg (equal to its number of residuals)."""
    _, leg_flags, _ = packed(design)
    return [int(kernels.leg_size(leg_flags[i])) for i in range(design.n_legs)]


def unknown_scales(design: Design, lengths) -> np.ndarray:
    """(nx,) scale of each leg unknown in the solver's scaled vector (legs in order, each
    its leg_sizes() slots): force, moment or angle units of :func:`scales`."""
    _, leg_flags, _ = packed(design)
    sc = scales(design, lengths)
    return np.array([kernels.unknown_scale(j, leg_flags[i, K.FL_BASE], sc)
                     for i, k in enumerate(leg_sizes(design)) for j in range(k)])


def base_forces(unknowns) -> np.ndarray:
    """(..., n, 3) internal force n(0) at each leg's base (N, base frame), from leg
    unknowns in the kernels' layout (..., n, NX)."""
    return np.array(unknowns)[..., K.X_N:K.X_N + 3].copy()


def base_moments(design: Design, unknowns) -> np.ndarray:
    """(n, 3) internal moment m(0) at each leg's base (N m, base frame); zero about the
    tangent of a torsion-free base and zero for a spherical one."""
    X = np.asarray(unknowns, dtype=float)
    Rb = frames(design)[0]
    out = np.zeros((design.n_legs, 3))
    for i, leg in enumerate(design.legs):
        if leg.base_joint == "spherical":
            continue
        mu = X[i, K.X_MU:K.X_MU + 3].copy()
        if leg.base_joint != "clamped":
            mu[2] = 0.0
        out[i] = Rb[i] @ mu
    return out


def frames(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3, 3) each leg's base frame Rb and tip frame Ra (platform frame): the rod
    leaves its hole along Rb e3 and meets the platform along Ra e3. Read-only, from
    :func:`packed`."""
    P, _, _ = packed(design)
    n = design.n_legs
    return (P[:, K.P_RB:K.P_RB + 9].reshape(n, 3, 3), P[:, K.P_RA:K.P_RA + 9].reshape(n, 3, 3))


def plate_geometry(design: Design) -> tuple:
    """(radii (n,) m, base points (n, 3), hole axes (n, 3), attachment points (n, 3,
    platform frame), attachment axes (n, 3, platform frame)): what the plate and contact
    verdicts read, computed once per design (it is immutable)."""
    cached = design.__dict__.get("_plate_geometry")
    if cached is None:
        Rb, Ra = frames(design)
        cached = (np.array([leg.rod.diameter / 2 for leg in design.legs]),
                  np.ascontiguousarray(design.base_points),
                  np.ascontiguousarray(Rb[:, :, 2]),
                  np.ascontiguousarray(design.platform_points),
                  np.ascontiguousarray(Ra[:, :, 2]))
        for a in cached:
            a.setflags(write=False)
        design.__dict__["_plate_geometry"] = cached
    return cached


def base_tangents(design: Design, unknowns) -> np.ndarray:
    """(..., n, 3) unit tangent of each rod at its base (base frame) from leg unknowns
    (..., n, NX): the hole's axis, or for a spherical base the tilted one."""
    X = np.asarray(unknowns, dtype=float)
    Rb = frames(design)[0]
    out = np.zeros(X.shape[:-1] + (3,))
    for i, leg in enumerate(design.legs):
        if leg.base_joint == "spherical":
            for idx in np.ndindex(X.shape[:-2]):
                a = X[idx + (i,)]
                tilt = np.array([a[K.X_TILT], a[K.X_TILT + 1], 0.0])
                out[idx + (i,)] = (Rb[i] @ so3.exp(tilt))[:, 2]
        else:
            out[..., i, :] = Rb[i][:, 2]
    return out


def tensions(design: Design, unknowns) -> np.ndarray:
    """(..., n) axial force at each leg's base, n(0) . tangent (N, positive = tension),
    from leg unknowns in the kernels' layout (..., n, NX): the one place it is computed."""
    return np.einsum("...j,...j->...", base_forces(unknowns), base_tangents(design, unknowns))
