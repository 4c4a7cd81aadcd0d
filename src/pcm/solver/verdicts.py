"""Verdicts on an equilibrium: is it stable, is it physically admissible?

Computed once, when the solver layer (:mod:`pcm.solver.statics`) makes a Solution, from one
integration per leg (``kernels.verdict_scan``: the same variational equations that give
the exact Jacobian, recorded along each rod). The third verdict, whether the solution is
on the branch the user followed, comes from the solver's continuation and is decided in
:mod:`pcm.solver.statics`.

Stability (Till and Rucker, IEEE T-RO 33(3), 2017). The second variation of the total
potential energy is positive definite on all admissible variations exactly when

(a) no rod has a conjugate point on (0, L]: the matrix M(s) mapping the rod's base-unknown
    variations to the variations of its position and of its held tip condition at s (the
    frame, the tangent, or the moment, as its platform joint holds it) stays
    non-singular; and
(b) the platform's 6 x 6 tangent stiffness (the Schur complement: the response to a
    platform wrench, loads taken as dead loads) is positive definite, tested by its
    eigenvalues in the congruent scaling [dp / l; dphi] (with a symmetric design two can
    cross zero together and a determinant would keep its sign).

Admissibility (geometry of the rods, SI units, base frame), each rod on its solve's grid:

* ``through_base``: a rod point on the far side of the plane through the rod's own hole,
  normal to the hole's axis (the base plate around the hole), by more than
  PLATE_TOLERANCE of the rod's radius;
* ``through_platform``: a rod point beyond the plane through the rod's attachment point,
  normal to the attachment axis (the platform plate there), by the same tolerance;
* ``rod_contact``: two centrelines closer than the sum of the rods' radii (true 3-D
  distances between the polylines; where the answer is within the chord error of the
  polylines, the two rods are re-integrated on a grid 8x finer). ``clearance`` is the
  smallest surface gap over all pairs (m; negative: interpenetration; inf for one leg).

There is no contact model: a flagged state is an equilibrium of the model that the robot
cannot take.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from ..engine import kernels, packing

__all__ = ["Flag", "StabilityReport", "Geometry", "Assessment", "assess", "assess_chain",
           "flags_of", "frame_flags", "schur_from_jacobian", "compliance_from_schur",
           "compliance_from_jacobian", "platform_modes_from_jacobian", "stability_of_schur",
           "geometry_of_scan", "PLATE_TOLERANCE"]

#: A rod point may lie this fraction of the rod's radius beyond a plate's plane before it
#: counts as through the plate (round-off and the hole's edge).
PLATE_TOLERANCE = 0.1
#: Finer grid (x the solve's steps) on which two rods are re-integrated when their
#: polyline gap is within its chord error of zero.
CONTACT_REFINE = 8


class Flag(str, enum.Enum):
    """Why a converged solution is not one to accept as it is (strings in JSON)."""

    UNSTABLE = "unstable"  #: the equilibrium is not stable (a conjugate point, or the
    #: platform's tangent stiffness not positive definite)
    THROUGH_BASE = "through_base"  #: a rod passes through the base plate
    THROUGH_PLATFORM = "through_platform"  #: a rod passes through the platform plate
    ROD_CONTACT = "rod_contact"  #: two rods interpenetrate
    DISTANT_BRANCH = "distant_branch"  #: not connected to the branch followed (the
    #: reference configuration, or the guess), by continuation along the straight path
    OVERSTRAINED = "overstrained"  #: a leg's equivalent strain exceeds its rod's
    #: yield_strain (pcm.solver.strain; only where the design sets one)

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """stable: both conditions of the module doc hold. platform_eigenvalues: ascending,
    of the symmetric part of the scaled platform stiffness (N m per unit of
    [dp / l; dphi], l the mean leg length); 0 then NaN where the linearisation is
    singular (a neutral mode: not stable). conjugate_points: per leg, the arc lengths
    (m, from the base) where the leg with its ends held is critical."""

    stable: bool
    platform_eigenvalues: np.ndarray
    conjugate_points: list

    @property
    def message(self) -> str:
        """"stable", or "unstable: " and which condition fails (which legs, how many
        platform stiffness eigenvalues <= 0)."""
        if self.stable:
            return "stable"
        why = []
        bad = [i + 1 for i, c in enumerate(self.conjugate_points) if len(c)]
        if bad:
            why.append(f"leg(s) {', '.join(map(str, bad))} buckle with their ends held "
                       f"(conjugate point)")
        neg = int((self.platform_eigenvalues <= 0).sum())
        if np.isnan(self.platform_eigenvalues).any():
            why.append("the linearisation is singular (a neutral mode, such as a rod free "
                       "to spin between two spherical joints)")
        elif neg:
            why.append(f"{neg} platform stiffness eigenvalue(s) <= 0")
        return "unstable: " + "; ".join(why)


@dataclass(frozen=True, eq=False)
class Geometry:
    """clearance: smallest rod-rod surface gap (m; negative: interpenetration; inf with
    one leg). contact: the pair (leg numbers from 1) with that gap, or None.
    base_depth: (n,) how far each rod reaches beyond its hole's plate plane (m, >= 0);
    platform_depth: (n,) the same beyond its attachment's plate plane. flags: the
    admissibility flags these give."""

    clearance: float
    contact: tuple[int, int] | None
    base_depth: np.ndarray
    platform_depth: np.ndarray
    flags: tuple

    @property
    def admissible(self) -> bool:
        """No rod through a plate, no two rods interpenetrating."""
        return not self.flags


@dataclass(frozen=True, eq=False)
class Assessment:
    """The verdicts of one equilibrium: stability, geometry, and the scaled Jacobian
    (rows: leg residuals, balance; columns: leg unknowns, lengths, pc, psi) they came
    from, kept for the sensitivities; peaks (n, NPEAK): each leg's largest curvature and
    strains from the same scan (the kernel layout's PK_ slots), or None."""

    stability: StabilityReport
    geometry: Geometry
    jacobian: np.ndarray
    peaks: np.ndarray | None = None


def schur_from_jacobian(J: np.ndarray, n: int) -> np.ndarray:
    """The platform's 6 x 6 Schur complement (scaled) from the full Jacobian J (see
    :class:`Assessment`): the balance rows against the pose columns, the leg unknowns
    eliminated, leg lengths held. Raises LinAlgError when the legs' block is singular."""
    nx = J.shape[1] - n - 6
    pose = slice(nx + n, nx + n + 6)
    return J[nx:, pose] - J[nx:, :nx] @ np.linalg.solve(J[:nx, :nx], J[:nx, pose])


def compliance_from_schur(S, held, scales, R) -> np.ndarray:
    """Platform compliance C (..., 6, 6), [dp; dphi] (m, rad; base frame) per [dF; dM]
    (N, N m; base frame, at the platform origin), leg lengths held, loads dead, from the
    platform's Schur complements S (..., 6, 6) (scaled; see :func:`schur_from_jacobian`),
    with their scales (..., 3) and platform rotations R (..., 3, 3). Rows and columns of
    coordinates a guide holds (``held``, (6,) bool) are zero. Raises LinAlgError when an
    S is singular."""
    S = np.asarray(S, dtype=float)
    scales = np.asarray(scales, dtype=float)
    ls, fs, ms = (scales[..., q, None, None] for q in range(3))
    dr = np.zeros(S.shape)
    dr[..., 0:3, 0:3] = -np.eye(3) / fs
    dr[..., 3:6, 3:6] = -np.eye(3) / ms
    dr[..., np.asarray(held, dtype=bool), :] = 0.0
    dy = -np.linalg.solve(S, dr)
    return np.concatenate([dy[..., 0:3, :] * ls, np.asarray(R) @ dy[..., 3:6, :]], axis=-2)


def compliance_from_jacobian(J: np.ndarray, n: int, held: np.ndarray, scales,
                             R: np.ndarray) -> np.ndarray:
    """Platform compliance C (6, 6), as :func:`compliance_from_schur`, from the scaled
    full Jacobian J (see :class:`Assessment`)."""
    return compliance_from_schur(schur_from_jacobian(J, n), held, scales, R)


def _scaled_stiffness(C, held, ls) -> np.ndarray:
    """The symmetric part of S K S (..., k, k), S = diag(l I, I), K the platform
    stiffness in the k directions its guide leaves free, from compliances C (..., 6,
    6) and mean leg lengths ls (...)."""
    free = ~np.asarray(held, dtype=bool)
    C = np.asarray(C)[..., free, :][..., :, free]
    ls = np.asarray(ls, dtype=float)[..., None]
    d = np.where(np.arange(6)[free] < 3, ls, 1.0)
    Ks = d[..., :, None] * np.linalg.inv(C) * d[..., None, :]
    return 0.5 * (Ks + np.swapaxes(Ks, -1, -2))


def platform_modes_from_jacobian(J, n, held, scales, R) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and unit eigenvectors (6, k; zero in held directions) of
    the symmetric part of S K S, S = diag(l I, I), K the platform stiffness in the k
    directions its guide leaves free. Vectors are [dp / l; dphi (rad)], base frame, each
    signed so that its largest entry is positive."""
    free = ~np.asarray(held, dtype=bool)
    C = compliance_from_jacobian(J, n, held, scales, R)
    w, V = np.linalg.eigh(_scaled_stiffness(C, held, float(scales[0])))
    V = V * np.sign(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])])
    full = np.zeros((6, V.shape[1]))
    full[free] = V
    return w, full


def _singular_eigenvalues(k: int) -> np.ndarray:
    """The eigenvalues reported for a singular linearisation (a neutral mode): 0, then
    NaN (k of them)."""
    eig = np.full(k, np.nan)
    eig[0] = 0.0
    return eig


def stability_of_schur(S, ncp, held, scales, R) -> tuple[np.ndarray, np.ndarray]:
    """(stable (...,), platform eigenvalues (..., k) ascending) of equilibria from their
    platform Schur complements S (..., 6, 6) (NaN where a leg block was singular), their
    legs' conjugate-point counts ncp (..., n), scales (..., 3) and platform rotations R
    (..., 3, 3): stable when no leg has a conjugate point and every eigenvalue of the
    scaled platform stiffness is positive (conditions (a) and (b) of the module doc)."""
    S = np.asarray(S, dtype=float)
    if S.ndim == 2:  # one equilibrium
        stable, eig = stability_of_schur(S[None], np.asarray(ncp)[None], held,
                                         np.asarray(scales)[None], np.asarray(R)[None])
        return stable[0], eig[0]
    k = int((~np.asarray(held, dtype=bool)).sum())
    lead = S.shape[:-2]
    eig = np.empty(lead + (k,))
    ok = np.isfinite(S).all(axis=(-1, -2))
    eig[~ok] = _singular_eigenvalues(k)
    if ok.any():
        scales = np.broadcast_to(scales, lead + (3,))
        R = np.broadcast_to(R, lead + (3, 3))
        try:
            C = compliance_from_schur(S[ok], held, scales[ok], R[ok])
            eig[ok] = np.linalg.eigvalsh(_scaled_stiffness(C, held, scales[ok][..., 0]))
        except np.linalg.LinAlgError:  # one of them singular: each on its own
            for idx in zip(*np.nonzero(ok)):
                try:
                    C = compliance_from_schur(S[idx], held, scales[idx], R[idx])
                    eig[idx] = np.linalg.eigvalsh(_scaled_stiffness(C, held,
                                                                    scales[idx][0]))
                except np.linalg.LinAlgError:
                    eig[idx] = _singular_eigenvalues(k)
    with np.errstate(invalid="ignore"):
        stable = (eig.min(axis=-1) > 0) & ~np.asarray(ncp).any(axis=-1)
    return stable, eig


def _refined_gap(model, lengths, X, steps, scheme, i, j) -> float:
    """Surface gap of rods i and j on a grid CONTACT_REFINE times finer (model: the
    design packed, :class:`pcm.engine.packing.Packed`)."""
    P, leg_flags = model.P, model.leg_flags
    fine = steps * CONTACT_REFINE
    c = np.array([kernels.rod_states(P[q], leg_flags[q], float(lengths[q]), X[q].copy(), fine,
                                     scheme)[:, 1:4] for q in (i, j)])
    radii = model.plates[0][[i, j]]
    gaps = np.zeros((2, 2))
    kernels.rod_gaps(c, radii, gaps, np.zeros((2, 2, 2), dtype=np.int64))
    return float(gaps[0, 1])


def _plates(model, pc, Rp, centres):
    """(base_depth, plat_depth, gaps or None) of rod centrelines (n, k, 3): how far each
    rod reaches beyond its plates, and (two rods or more) the polylines' surface gaps."""
    n = model.n
    radii, base, axes, attach, attach_axes = model.plates
    base_depth, plat_depth = np.zeros(n), np.zeros(n)
    kernels.plate_depths(np.ascontiguousarray(centres), base, axes, pc + attach @ Rp.T,
                         attach_axes @ Rp.T, base_depth, plat_depth)
    return base_depth, plat_depth, _gaps(centres, radii) if n > 1 else None


def _through(base_depth, plat_depth, radii) -> tuple:
    """(through the base, through the platform): whether a rod reaches beyond its plate
    by more than PLATE_TOLERANCE of its radius, for depths (..., n) m (reduced over the
    last axis)."""
    tol = PLATE_TOLERANCE * radii
    return np.any(base_depth > tol, axis=-1), np.any(plat_depth > tol, axis=-1)


def _gaps(centres, radii):
    """(n, n) surface gaps of the polylines centres (n, k, 3) (m)."""
    n = centres.shape[0]
    g = np.zeros((n, n))
    kernels.rod_gaps(np.ascontiguousarray(centres), radii, g,
                     np.zeros((n, n, 2), dtype=np.int64))
    return g


def flags_of(stable, geometry_flags, on_branch, overstrained=None) -> tuple:
    """The flags of a converged equilibrium, in the vocabulary's order: UNSTABLE when
    ``stable`` is False, the geometry's flags, DISTANT_BRANCH when ``on_branch`` is
    False, OVERSTRAINED when ``overstrained`` is True (None: not tested, no flag)."""
    out = set(geometry_flags)
    if overstrained:
        out.add(Flag.OVERSTRAINED)
    if stable is False:
        out.add(Flag.UNSTABLE)
    if on_branch is False:
        out.add(Flag.DISTANT_BRANCH)
    return tuple(f for f in Flag if f in out)


#: frame_flags() first measures the gaps on every COARSE-th point of the polylines
#: (then every COARSE/2-th, ..., see kernels.scan.polylines_touch).
COARSE = 8


def frame_flags(design, centres, pc, Rp) -> tuple:
    """Admissibility flags of a configuration that is not an equilibrium (a time step),
    from its rod centrelines (n, k, 3) (m, base frame) and platform pose: rods through
    the plates, and rods whose polylines interpenetrate (no refinement: a gap within
    the chord error of zero counts as the polylines give it; measured on every
    COARSE-th point first, see kernels.scan.polylines_touch)."""
    return frames_flags(design, np.asarray(centres, dtype=float)[None],
                        np.asarray(pc, dtype=float)[None],
                        np.asarray(Rp, dtype=float)[None])[0]


def frames_flags(design, rods, pc, Rp) -> list:
    """frame_flags of many time steps at once: rods (f, n, k, 3) m, platform origins pc
    (f, 3) m and rotations Rp (f, 3, 3); a list of f tuples."""
    radii, base, axes, attach, attach_axes = packing.plate_geometry(design)
    rods = np.ascontiguousarray(rods, dtype=float)
    f, n = rods.shape[:2]
    # the attachments in the base frame, as _plates places them: pc + attach @ Rp^T
    tips = np.ascontiguousarray(np.asarray(pc, dtype=float)[:, None, :]
                                + np.einsum("fij,nj->fni", Rp, attach))
    tip_axes = np.ascontiguousarray(np.einsum("fij,nj->fni", Rp, attach_axes))
    base_depth, plat_depth = np.zeros((f, n)), np.zeros((f, n))
    touch = np.zeros(f, dtype=np.bool_)
    kernels.frames_geometry(rods, radii, base, axes, tips, tip_axes, COARSE, base_depth,
                            plat_depth, touch)
    through_base, through_plat = _through(base_depth, plat_depth, radii)
    return [tuple(flag for flag, on in ((Flag.THROUGH_BASE, b), (Flag.THROUGH_PLATFORM, p),
                                        (Flag.ROD_CONTACT, t)) if on)
            for b, p, t in zip(through_base, through_plat, touch)]


def geometry_of_scan(model, lengths, X, steps, scheme, base_depth, plat_depth, gaps,
                     curvature) -> tuple[list, np.ndarray, np.ndarray]:
    """The admissibility of k equilibria of the packed design ``model``
    (:class:`pcm.engine.packing.Packed`) from their scans: lengths (k, n) m, leg
    unknowns X (k, n, NX), the grid, each rod's depth beyond its plates (k, n) m, the
    polylines' surface gaps (k, n, n) m (updated where refined) and the rods' largest
    curvatures (k, n) 1/m. A pair whose polyline gap is within the polylines' chord error
    of zero (a curve of curvature <= c deviates from its chord of length h by at most
    c h^2 / 8) is re-integrated on a grid CONTACT_REFINE times finer. Returns (flags: k
    tuples of Flags, clearance (k,) m, contact (k, 2) leg numbers from 1 of the closest
    pair; inf and (0, 0) with one leg)."""
    n = model.n
    k = len(base_depth)
    radii = model.plates[0]
    through = _through(base_depth, plat_depth, radii)
    clearance = np.full(k, np.inf)
    contact = np.zeros((k, 2), dtype=int)
    if n > 1:
        sag = np.asarray(curvature) * (np.asarray(lengths) / steps) ** 2 / 8.0
        near = np.abs(gaps) <= sag[:, :, None] + sag[:, None, :]
        for p, i, j in zip(*np.nonzero(np.triu(near, 1))):
            gaps[p, i, j] = gaps[p, j, i] = _refined_gap(model, lengths[p], X[p], steps,
                                                         scheme, i, j)
        flat = gaps.reshape(k, n * n)
        at = np.argmin(flat, axis=1)
        clearance = flat[np.arange(k), at]
        contact = np.sort(np.c_[at // n, at % n], axis=1) + 1
    flags = [tuple(flag for flag, on in ((Flag.THROUGH_BASE, b), (Flag.THROUGH_PLATFORM, q),
                                         (Flag.ROD_CONTACT, c < 0.0)) if on)
             for b, q, c in zip(through[0], through[1], clearance)]
    return flags, clearance, contact


def _geometry(model, lengths, X, pc, Rp, steps, scheme, centres, curvature) -> Geometry:
    base_depth, plat_depth, gaps = _plates(model, pc, Rp, centres)
    if gaps is None:
        gaps = np.full((1, 1), np.inf)
    (found,), (clearance,), (pair,) = geometry_of_scan(
        model, lengths[None], np.asarray(X)[None], steps, scheme, base_depth[None],
        plat_depth[None], gaps[None], np.asarray(curvature)[None])
    pair = (int(pair[0]), int(pair[1])) if model.n > 1 else None
    return Geometry(float(clearance), pair, base_depth, plat_depth, found)


def assess_chain(model, chain, on_branch: bool | None) -> dict:
    """Every converged point's verdicts of a :func:`pcm.solver.statics.chain` run with
    verdicts (its compiled data; point 0 excepted): per point (N,) stable, admissible,
    clearance (m), and flags (N tuples, with the branch's verdict ``on_branch``, the
    caller's, for every point; OVERSTRAINED where a leg's equivalent strain from the
    scan exceeds its rod's yield_strain). Points that did not converge, and point 0,
    hold False, NaN and ()."""
    v = chain.verdicts
    N = chain.status.size
    ok = chain.converged.copy()
    ok[0] = False
    stable = np.zeros(N, dtype=bool)
    admissible = np.zeros(N, dtype=bool)
    clearance = np.full(N, np.nan)
    flags = [()] * N
    if ok.any():
        st, _ = stability_of_schur(v["schur"][ok], v["ncp"][ok], model.held,
                                   v["scales"][ok], chain.R[ok])
        geo, clr, _ = geometry_of_scan(model, chain.lengths[ok], chain.X[ok],
                                       chain.first.steps,
                                       kernels.SCHEME_NAMES.index(chain.first.scheme),
                                       v["base_depth"][ok], v["platform_depth"][ok],
                                       v["gaps"][ok],
                                       v["peaks"][ok][..., kernels.PK_CURVATURE])
        stable[ok] = st
        admissible[ok] = [not g for g in geo]
        clearance[ok] = clr
        over = model.overstrained(v["peaks"][ok][..., kernels.PK_EQUIVALENT])
        assert isinstance(over, list)   # a stack of equilibria: one value each
        for j, s_, g, o in zip(np.nonzero(ok)[0], st, geo, over):
            flags[j] = flags_of(bool(s_), g, on_branch, o)
    return {"stable": stable, "admissible": admissible, "clearance": clearance,
            "flags": flags}


def assess(model, lengths, X, pc, Rp, load, scales, steps: int, scheme: int) -> Assessment:
    """Stability and geometry of the equilibrium (lengths m, kernel leg unknowns X,
    platform origin pc m and rotation Rp, kernels' load array and scales, integration
    steps and scheme code) of the packed design ``model``
    (:class:`pcm.engine.packing.Packed`)."""
    P, leg_flags = model.P, model.leg_flags
    n = model.n
    nx = model.nx
    J = np.zeros((nx + 6, nx + n + 6))
    r = np.zeros(nx + 6)
    cps = np.zeros((n, kernels.MAXCP))
    ncp = np.zeros(n, dtype=np.int64)
    centres = np.zeros((n, steps + 1, 3))
    peaks = np.zeros((n, kernels.NPEAK))
    kernels.verdict_scan(P, leg_flags, np.array(lengths, dtype=float), np.array(X, dtype=float),
                         np.array(pc, dtype=float), np.array(Rp, dtype=float), load,
                         np.asarray(scales, dtype=float), steps, scheme, J, r, cps, ncp,
                         centres, peaks)
    curvature = peaks[:, kernels.PK_CURVATURE]
    points = [[float(v) for v in cps[i, :min(int(ncp[i]), kernels.MAXCP)]] for i in range(n)]
    try:
        S = schur_from_jacobian(J, n)
    except np.linalg.LinAlgError:            # singular: a neutral mode, never stable
        S = np.full((6, 6), np.nan)
    stable_of, eig = stability_of_schur(S, ncp, model.held, scales, Rp)
    stable = bool(stable_of)
    geometry = _geometry(model, lengths, X, pc, Rp, steps, scheme, centres, curvature)
    J.setflags(write=False)
    peaks.setflags(write=False)
    return Assessment(StabilityReport(stable, eig, points), geometry, J, peaks)
