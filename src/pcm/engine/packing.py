"""A design and a state in the compiled kernels' arrays, and back (solver layer).

The one place on the Python side that knows the kernels' layouts (named in
:mod:`pcm.engine.kernels.layout`): the per-leg parameter vectors and flags of a design, the
platform load array, the solver's scales, and the physical quantities held in the leg
unknowns (base force and moment, the base tangent, the tension). SI units, base frame.
"""

from __future__ import annotations

import copyreg
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from ..model import so3
from ..model.design import BASE_JOINTS, Design
from .kernels import layout as K
from ..model.rod import AIR_DENSITY

__all__ = ["Packed", "pack", "packed", "load_vector", "leg_inertia", "leg_damping",
           "platform_array", "set_platform_load", "step_unknown_scales", "step_options",
           "platform_motion", "perturbation_positions", "step_tensions", "rod_points",
           "scales", "leg_sizes", "plate_geometry", "base_forces"]


@dataclass(frozen=True, eq=False)
class Packed:
    """A design in the kernels' arrays, packed once (:func:`pack`): what the solver asks
    of a design, so that the design itself need not travel below the solver. Holds no
    reference to the design. Arrays read-only; SI units, base frame.

    P (n, NP) leg parameters; leg_flags (n, NFLAGS) int64 (joints, spin); weight
    (3,) platform weight (N); load0 (NLOAD,) the load array with no applied load
    (:meth:`load`); sizes each leg's number of base unknowns (= residuals), nx their
    sum; EI the mean bending stiffness (N m^2) of the force scale; Rb, Ra (n, 3, 3) each
    leg's base and tip frames (platform frame for Ra: the rod leaves its hole along
    Rb e3 and meets the platform along Ra e3); plates the plate and contact
    geometry (radii (n,) m, base points, hole axes, attachment points and axes in the
    platform frame); held (6,) bool, the pose coordinates a guide holds; yield_strain
    (n,) each leg's rod's yield strain (NaN where its rod sets none); memo: the
    solver's own per-design results (its reference configurations), kept as long as the
    design lives.
    """

    P: np.ndarray
    leg_flags: np.ndarray
    weight: np.ndarray
    load0: np.ndarray
    sizes: tuple
    EI: float
    Rb: np.ndarray
    Ra: np.ndarray
    plates: tuple
    held: np.ndarray
    yield_strain: np.ndarray
    memo: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        """Number of legs."""
        return self.P.shape[0]

    @property
    def nx(self) -> int:
        """Number of leg unknowns (the sum of ``sizes``)."""
        return sum(self.sizes)

    @property
    def spherical(self) -> np.ndarray:
        """(n,) bool: the legs with a spherical base joint."""
        return self.leg_flags[:, K.FL_BASE] == K.SPHERICAL

    def overstrained(self, equivalent) -> list[bool | None] | bool | None:
        """Per equilibrium, whether a leg's equivalent strain (..., n) exceeds its rod's
        yield strain (a list over the leading axis, or one value): None where no rod
        sets one (not tested), else a bool."""
        eq = np.asarray(equivalent, dtype=float)
        if np.isnan(self.yield_strain).all():
            return [None] * len(eq) if eq.ndim > 1 else None
        over = np.asarray((eq > self.yield_strain).any(axis=-1))  # NaN compares False
        return [bool(o) for o in over] if eq.ndim > 1 else bool(over)

    @property
    def arrays(self) -> tuple:
        """(P, leg_flags, weight), as the kernels take them."""
        return self.P, self.leg_flags, self.weight

    def load(self, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The kernels' platform-load array (NLOAD,) with the applied force (N) and
        moment (N m) at the platform-frame origin, base frame (see :func:`load_vector`)."""
        a = self.load0.copy()
        a[K.LD_FORCE:K.LD_FORCE + 3] = force
        a[K.LD_MOMENT:K.LD_MOMENT + 3] = moment
        return a

    def scales(self, lengths) -> np.ndarray:
        """The solver's scales [ls, fs, ms] (..., 3) of leg lengths (..., n): length (the
        mean leg length, m), force (mean EI / ls^2, N) and moment (fs ls, N m). Residuals
        and unknowns are divided by them, so that every block is O(1); tolerances refer
        to them (kernels.sweeps._scales_of computes them the same way)."""
        ls = np.mean(np.asarray(lengths, dtype=float), axis=-1)
        fs = self.EI / ls**2
        return np.stack([ls, fs, fs * ls], axis=-1)

    def unknown_scales(self, lengths) -> np.ndarray:
        """(nx,) scale of each leg unknown in the solver's scaled vector (legs in order,
        each its ``sizes`` slots): force, moment or angle units of :meth:`scales`."""
        sc = self.scales(lengths)
        return np.array([kernels.unknown_scale(j, self.leg_flags[i, K.FL_BASE], sc)
                         for i, k in enumerate(self.sizes) for j in range(k)])

    def step_unknown_scales(self, sc) -> np.ndarray:
        """(n, NX) scale of each leg unknown of the time-stepping kernels (all NX slots
        are unknowns there, the spin included), from the scales [ls, fs, ms]."""
        return np.array([[kernels.unknown_scale(j, self.leg_flags[i, K.FL_BASE], sc)
                          for j in range(K.NX)] for i in range(self.n)])

    def base_moments(self, unknowns) -> np.ndarray:
        """(n, 3) internal moment m(0) at each leg's base (N m, base frame); zero about
        the tangent of a torsion-free base and zero for a spherical one."""
        X = np.asarray(unknowns, dtype=float)
        out = np.zeros((self.n, 3))
        for i in range(self.n):
            base = self.leg_flags[i, K.FL_BASE]
            if base == K.SPHERICAL:
                continue
            mu = X[i, K.X_MU:K.X_MU + 3].copy()
            if base != K.CLAMPED:
                mu[2] = 0.0
            out[i] = self.Rb[i] @ mu
        return out

    def base_tangents(self, unknowns) -> np.ndarray:
        """(..., n, 3) unit tangent of each rod at its base (base frame) from leg unknowns
        (..., n, NX): the hole's axis, or for a spherical base the tilted one."""
        X = np.asarray(unknowns, dtype=float)
        out = np.zeros(X.shape[:-1] + (3,))
        for i in range(self.n):
            if self.spherical[i]:
                for idx in np.ndindex(X.shape[:-2]):
                    a = X[idx + (i,)]
                    tilt = np.array([a[K.X_TILT], a[K.X_TILT + 1], 0.0])
                    out[idx + (i,)] = (self.Rb[i] @ so3.exp(tilt))[:, 2]
            else:
                out[..., i, :] = self.Rb[i][:, 2]
        return out

    def tensions(self, unknowns) -> np.ndarray:
        """(..., n) axial force at each leg's base, n(0) . tangent (N, positive =
        tension), from leg unknowns in the kernels' layout (..., n, NX): the one place it
        is computed."""
        return np.einsum("...j,...j->...", base_forces(unknowns),
                         self.base_tangents(unknowns))


#: The packed designs, by the design's identity, while the design lives.
_PACKED: dict[int, tuple[weakref.ref[Design], Packed]] = {}


def pack(design: Design) -> Packed:
    """The design in the kernels' arrays (:class:`Packed`), computed once per design (it
    is immutable) and kept while the design lives."""
    key = id(design)
    hit = _PACKED.get(key)
    if hit is not None and hit[0]() is design:
        return hit[1]
    out = _packed(design)
    _keep(design, out)
    return out


def _keep(design: Design, known: Packed) -> None:
    """Hold ``known`` as the packed arrays of ``design`` until the design is collected."""
    key = id(design)

    def forget(_: weakref.ref[Design]) -> None:
        _PACKED.pop(key, None)

    _PACKED[key] = (weakref.ref(design, forget), known)


def _reduce_design(design: Design):
    """Pickle a Design with its packed arrays and the solver's memo (its reference
    configurations) once they exist, so that a design sent to a worker process (a
    sweep's chunks, a report's jobs) is not packed and its references not solved again
    for every task, as when they were cached in the design's own ``__dict__``."""
    hit = _PACKED.get(id(design))
    known = hit[1] if hit is not None and hit[0]() is design else None
    return _restore_design, (type(design), dict(design.__dict__), known)


def _restore_design(cls, state: dict, known: Packed | None) -> Design:
    design = cls.__new__(cls)
    design.__dict__.update(state)
    if known is not None:
        _read_only(known)   # arrays come back from pickle writable
        _keep(design, known)
    return design


copyreg.pickle(Design, _reduce_design)


def packed(design: Design):
    """Kernel arrays of a design: (P (n, NP) leg parameters, leg_flags (n, NFLAGS) int64,
    platform weight (3,) N); :attr:`Packed.arrays` of :func:`pack`."""
    return pack(design).arrays


def _packed(design: Design) -> Packed:
    P, leg_flags, weight = _pack(design)
    n = design.n_legs
    # read-only always: numba compiles a kernel once per array type, and a writable
    # array is another type (the compiled module declares read-only ones)
    for a in (P, leg_flags, weight):
        a.setflags(write=False)
    Rb = P[:, K.P_RB:K.P_RB + 9].reshape(n, 3, 3)
    Ra = P[:, K.P_RA:K.P_RA + 9].reshape(n, 3, 3)
    plates = (np.array([leg.rod.diameter / 2 for leg in design.legs]),
              np.ascontiguousarray(design.base_points), np.ascontiguousarray(Rb[:, :, 2]),
              np.ascontiguousarray(design.platform_points),
              np.ascontiguousarray(Ra[:, :, 2]))
    load0 = np.zeros(K.NLOAD)
    load0[K.LD_WEIGHT:K.LD_WEIGHT + 3] = design.platform_mass * design.gravity
    load0[K.LD_COM:K.LD_COM + 3] = design.platform_com
    load0[K.LD_HELD:K.LD_HELD + 6] = design.held_mask
    load0[K.LD_HELD_POS:K.LD_HELD_POS + 3] = design.held_pose[:3]
    load0[K.LD_HELD_R:K.LD_HELD_R + 9] = so3.exp(design.held_pose[3:]).ravel()
    out = Packed(P=P, leg_flags=leg_flags, weight=weight, load0=load0,
                 sizes=tuple(int(kernels.leg_size(leg_flags[i])) for i in range(n)),
                 EI=design.bending_stiffness, Rb=Rb, Ra=Ra, plates=plates,
                 held=np.array(design.held_mask, dtype=bool),
                 yield_strain=design.yield_strains)
    _read_only(out)
    return out


def _read_only(p: Packed) -> None:
    """Make the arrays of ``p`` read-only (numba compiles a kernel once per array type,
    a writable array being another type, and the compiled module declares read-only
    ones)."""
    for a in (p.P, p.leg_flags, p.weight, p.load0, p.Rb, p.Ra, p.held, p.yield_strain,
              *p.plates):
        if a.flags.writeable:
            a.setflags(write=False)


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
        P[i, K.P_RADIUS] = rod.diameter / 2.0
        P[i, K.P_G_OVER_E] = rod.shear_modulus / rod.youngs_modulus
        P[i, K.P_LOFF] = leg.length_offset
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
    return pack(design).load(force, moment)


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
    """:meth:`Packed.step_unknown_scales` of the design."""
    return pack(design).step_unknown_scales(sc)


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
    """:meth:`Packed.scales` of the design: [ls, fs, ms] (..., 3) of lengths (..., n)."""
    return pack(design).scales(lengths)


def leg_sizes(design: Design) -> list[int]:
    """Number of base unknowns of each leg (equal to its number of residuals)."""
    return list(pack(design).sizes)


def base_forces(unknowns) -> np.ndarray:
    """(..., n, 3) internal force n(0) at each leg's base (N, base frame), from leg
    unknowns in the kernels' layout (..., n, NX)."""
    return np.array(unknowns)[..., K.X_N:K.X_N + 3].copy()


def plate_geometry(design: Design) -> tuple:
    """:attr:`Packed.plates` of the design: (radii (n,) m, base points (n, 3), hole axes
    (n, 3), attachment points (n, 3, platform frame), attachment axes (n, 3, platform
    frame)), what the plate and contact verdicts read."""
    return pack(design).plates
