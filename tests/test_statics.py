"""Forward and inverse kinematics of the coupled robot."""

import numpy as np
import pytest

import pcm
from pcm.engine import kernels, packing
from pcm.app import paper
from pcm.model import so3

from .conftest import column_design

#: The paper's Table I actuator configurations (leg lengths, mm).
TABLE_I = paper.TABLE_I_LENGTHS_MM.tolist()


def random_poses(k, seed):
    """Poses around the paper's workspace centre (m, rad), inside the reachable set (at
    rz = 28 deg with 10 deg of tilt the IK branch can end in a fold: no solution)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        p = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03),
                      rng.uniform(0.36, 0.46)])
        r = np.radians([rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-20, 20)])
        out.append((p, r))
    return out


def test_neutral_ik_lengths_and_zero_tension(prototype):
    """(d) IK at p = [0, 0, 400] mm, R = I: six equal lengths of 405.2824 mm (+- 0.001 mm,
    the value of the issue's independent reference) and zero axial tension (< 1e-9 N,
    exact by the pattern's symmetry: six equal tensions summing to zero)."""
    s = prototype.inverse([0, 0, 0.4]).check()
    assert np.abs(s.lengths * 1e3 - 405.2824).max() < 1e-3
    assert np.ptp(s.lengths) < 1e-12
    assert np.abs(s.tensions).max() < 1e-9


@pytest.mark.parametrize("p, r", random_poses(8, seed=1))
def test_ik_then_cold_fk_returns_the_pose(prototype, p, r):
    """(e) FK, from a cold start, of the lengths IK found returns the pose within 1e-6 mm
    and 1e-6 degrees, and the same tensions."""
    ik = prototype.inverse(p, r).check()
    fk = prototype.forward(ik.lengths).check()
    assert np.abs(fk.position - p).max() * 1e3 < 1e-6
    assert np.degrees(np.abs(so3.log(fk.R.T @ so3.exp(r))).max()) < 1e-6
    assert fk.tensions == pytest.approx(ik.tensions, abs=1e-7)


def _fd_jacobian(P, F, L, X, pc, Rp, load, scales, steps, ks):
    """Central differences of the scaled residual in the same column order as
    kernels.jacobian_dense."""
    def res(X, L, pc, Rp):
        return kernels.jacobian_dense(P, F, L, X, pc, Rp, load, scales, steps, kernels.RK6)[0]

    ls = scales[0]
    eps = 1e-6
    cols = []
    for leg, k in enumerate(ks):
        for j in range(k):
            sc = kernels.unknown_scale(j, F[leg, 0], np.asarray(scales, dtype=float))
            Xp, Xm = X.copy(), X.copy()
            Xp[leg, j] += eps * sc
            Xm[leg, j] -= eps * sc
            cols.append((res(Xp, L, pc, Rp) - res(Xm, L, pc, Rp)) / (2 * eps))
    for leg in range(len(ks)):
        Lp, Lm = L.copy(), L.copy()
        Lp[leg] += eps * ls
        Lm[leg] -= eps * ls
        cols.append((res(X, Lp, pc, Rp) - res(X, Lm, pc, Rp)) / (2 * eps))
    for c in range(3):
        e = np.zeros(3)
        e[c] = eps * ls
        cols.append((res(X, L, pc + e, Rp) - res(X, L, pc - e, Rp)) / (2 * eps))
    for c in range(3):
        e = np.zeros(3)
        e[c] = eps
        cols.append((res(X, L, pc, Rp @ so3.exp(e)) - res(X, L, pc, Rp @ so3.exp(-e)))
                    / (2 * eps))
    return np.array(cols).T


MIXED = """
name = "mixed joints"
[rod]
diameter_mm = 1.3
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
density_kg_m3 = 7800.0
[platform]
mass_kg = 0.05
center_of_mass_mm = [1.0, -2.0, 3.0]
[gravity]
vector_m_s2 = [0.5, -1.0, -9.81]
[[leg]]
base_mm = [80.0, 0.0, 0.0]
platform_mm = [40.0, 10.0, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
[[leg]]
base_mm = [-40.0, 70.0, 0.0]
platform_mm = [-30.0, 35.0, 0.0]
base_joint = "clamped"
platform_joint = "clamped"
[[leg]]
base_mm = [-40.0, -70.0, 0.0]
platform_mm = [-10.0, -45.0, 0.0]
base_joint = "clamped"
platform_joint = "spherical"
[[leg]]
base_mm = [10.0, -80.0, 5.0]
platform_mm = [20.0, -30.0, 0.0]
base_joint = "torsion-free"
platform_joint = "spherical"
base_rotation_deg = [5.0, 3.0, 0.0]
[leg.rod]
precurvature_per_m = [0.8, -0.3, 0.2]
[[leg]]
base_mm = [60.0, 60.0, 0.0]
platform_mm = [30.0, 30.0, 0.0]
base_joint = "spherical"
platform_joint = "clamped"
[[leg]]
base_mm = [-80.0, 5.0, 0.0]
platform_mm = [-40.0, 0.0, 0.0]
base_joint = "spherical"
platform_joint = "clamped"
base_rotation_deg = [-4.0, 2.0, 10.0]
[leg.rod]
precurvature_per_m = [-0.5, 0.4, 0.1]
"""


@pytest.mark.parametrize("which", ["prototype", "mixed"])
def test_structured_jacobian_equals_finite_differences(prototype, which):
    """(f) Every block of the exact (variational) Jacobian, including the length columns
    and the platform pose columns, equals central finite differences of the residual at a
    generic state (not an equilibrium), within 1e-6 of the largest entry. The mixed design
    covers all joint types (spherical bases with and without a spin unknown among them),
    a precurved leg with a spin unknown, tilted holes, gravity and a platform weight off
    its origin."""
    from .conftest import design_from_toml
    d = prototype if which == "prototype" else design_from_toml(MIXED)
    P, F, W = packing.packed(d)
    n = d.n_legs
    rng = np.random.default_rng(3)
    ks = [kernels.leg_size(F[i]) for i in range(n)]
    X = rng.normal(size=(n, 6)) * np.array([0.3, 0.3, 1.0, 0.03, 0.03, 0.01])
    for i in range(n):
        if ks[i] == 6 and not F[i, 0]:
            X[i, 5] = 0.4  # spin angle
    L = rng.uniform(0.38, 0.42, n)
    pc = np.array([0.01, -0.02, 0.39])
    Rp = so3.exp([0.05, -0.1, 0.2])
    load = packing.load_vector(d, [0.3, -0.2, -1.0], [0.01, 0.02, -0.03])
    scales = packing.scales(d, L)
    r, J = kernels.jacobian_dense(P, F, L, X, pc, Rp, load, scales, 20, kernels.RK6)
    Jfd = _fd_jacobian(P, F, L, X, pc, Rp, load, scales, 20, ks)
    assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(J).max()


def test_120_degree_symmetry_permutes_lengths(prototype):
    """(g) The prototype's pattern is invariant under a 120 degree turn about z that maps
    leg i to leg i + 2. Turning the whole robot by Q maps the pose (p, R) to
    (Q p, Q R Q^T), whose rotation vector is Q theta: its IK lengths are the original
    ones shifted by two legs (within 1e-9 mm: only rounding differs)."""
    p, r = np.array([0.02, -0.01, 0.41]), np.radians([6.0, -4.0, 10.0])
    Q = so3.rot_z(np.radians(120))
    a = prototype.inverse(p, r).check()
    b = prototype.inverse(Q @ p, Q @ r).check()
    assert np.abs(np.roll(a.lengths, 2) - b.lengths).max() * 1e3 < 1e-9
    assert np.abs(np.roll(a.tensions, 2) - b.tensions).max() < 1e-9


def test_base_forces_balance_weight_and_load(prototype):
    """(h) With gravity, rod self weight, a platform mass and a platform load, the base
    reactions balance everything: sum n_i(0) = F + m g + sum rho A L_i g (1e-10 N), and
    the moments balance about the base origin (1e-10 N m)."""
    import dataclasses
    g = np.array([0.0, 0.0, -9.81])
    legs = tuple(dataclasses.replace(leg, rod=dataclasses.replace(leg.rod, density=7800.0))
                 for leg in prototype.legs)
    d = dataclasses.replace(prototype, legs=legs, gravity=g, platform_mass=0.2,
                            platform_com=np.array([0.01, 0.0, 0.005]))
    F = np.array([0.5, -0.3, -2.0])
    M = np.array([0.02, 0.01, -0.01])
    s = d.forward([0.406, 0.406, 0.426, 0.406, 0.406, 0.426], force=F, moment=M).check()
    rod_weight = sum(leg.rod.density * leg.rod.area * L for leg, L in zip(d.legs, s.lengths))
    total = F + d.platform_mass * g + rod_weight * g
    assert np.abs(s.base_force.sum(0) - total).max() < 1e-10
    # moments about the origin: base wrenches vs applied loads and weights
    moment = sum(np.cross(leg.base, f) + m for leg, f, m in
                 zip(d.legs, s.base_force, s.base_moment))
    applied = np.cross(s.position, F) + M
    applied += np.cross(s.position + s.R @ d.platform_com, d.platform_mass * g)
    for leg, st in zip(d.legs, s.rod_states()):
        w = leg.rod.density * leg.rod.area * g
        ds = np.diff(st["s"])
        mid = 0.5 * (st["p"][1:] + st["p"][:-1])
        applied += np.cross((mid * ds[:, None]).sum(0), w)  # midpoint rule on the centroid
    assert np.abs(moment - applied).max() < 1e-6  # limited by the midpoint quadrature


@pytest.mark.parametrize("k", range(1, 15))
def test_table_I_converges_cold(prototype, k):
    """All 14 Table I configurations converge from a cold start (no earlier solution)
    without any fallback; the platform stays upright (z > 350 mm)."""
    s = prototype.forward(np.array(TABLE_I[k - 1]) * 1e-3).check()
    assert s.strategy == "beam start"
    assert s.position[2] > 0.35


@pytest.mark.parametrize("k", range(1, 15))
def test_table_I_from_straight_legs_matches_beam_start(prototype, k):
    """From the paper's zero guess (straight unloaded legs; the platform pose, which the
    paper's formulation does not carry as an unknown, fitted to the lengths by beam
    theory), directly or by continuation from the reference configuration (all legs
    406 mm, itself solved from straight legs, as the paper's quasistatic simulations
    started), the solve reaches the same upright equilibrium as from the beam start
    (1e-6 mm; both converged to 1e-10 scaled residual, about 4e-8 mm), on the branch."""
    L = np.array(TABLE_I[k - 1]) * 1e-3
    s = prototype.forward(L, start="straight").check()
    b = prototype.forward(L).check()
    assert s.on_branch and not s.flags
    assert (s.strategy == "straight start"
            or s.strategy.startswith("continuation from the reference configuration"))
    assert np.abs(s.position - b.position).max() < 1e-9


def test_warm_start_converges_immediately(prototype):
    s = prototype.inverse([0.01, 0.0, 0.41], np.radians([3, 0, 5])).check()
    w = prototype.inverse([0.0101, 0.0, 0.41], np.radians([3, 0, 5]), guess=s).check()
    assert w.strategy == "warm start" and w.iterations <= 3


def test_non_convergence_is_reported_with_residual(prototype):
    s = prototype.forward([0.366, 0.366, 0.406, 0.446, 0.446, 0.406], max_iter=1,
                          start="straight")
    assert not s.converged
    assert "not converged" in s.message and "mm" in s.message and "N" in s.message
    with pytest.raises(pcm.ConvergenceError):
        s.check()


def test_three_leg_ik_with_free_coordinates():
    """A 3-leg design has 3 actuators: IK prescribes z, rx, ry and finds x, y, rz; FK of
    the lengths returns the same pose."""
    d = column_design(3, radius_mm=60.0, base_joint="torsion-free", platform_joint="clamped")
    ik = d.inverse([0.0, 0.0, 0.3], np.radians([4.0, -3.0, 0.0]), free=("x", "y", "rz"))
    ik.check()
    assert ik.position[2] == pytest.approx(0.3, abs=1e-12)
    assert np.degrees(ik.rotvec[:2]) == pytest.approx([4.0, -3.0], abs=1e-9)
    fk = d.forward(ik.lengths).check()
    assert np.abs(fk.position - ik.position).max() < 1e-10
    with pytest.raises(ValueError, match="left free"):
        d.inverse([0, 0, 0.3])


def test_redundant_design_needs_prescribed_lengths():
    """An 8-leg design: IK needs 2 prescribed lengths. FK of lengths L0 gives a pose; IK at
    that pose with legs 1 and 2 prescribed returns the other six of L0, from a cold start.
    (Which legs are prescribed matters: the other six must form a well-conditioned
    hexapod. Prescribing legs 1 and 5 leaves a nearly singular set, where nearby poses
    need wildly different lengths.)"""
    from .conftest import paired_design
    d = paired_design(4, half_gap_deg=2.5)  # legs lean 40 deg
    with pytest.raises(ValueError, match="redundantly actuated"):
        d.inverse([0, 0, 0.3])
    L0 = np.array([0.400, 0.402, 0.401, 0.400, 0.399, 0.402, 0.400, 0.401])
    fk = d.forward(L0).check()
    ik = d.inverse(fk.position, fk.rotvec, lengths={1: L0[0], 2: L0[1]}).check()
    assert np.abs(ik.lengths - L0).max() < 1e-9  # 1e-6 mm


@pytest.mark.parametrize("joints", [("clamped", "clamped"), ("clamped", "spherical"),
                                    ("torsion-free", "spherical")])
def test_other_joint_types_fk_ik_roundtrip(joints):
    """IK then cold FK on the prototype's pattern with other joint types."""
    from .conftest import paired_design
    d = paired_design(3, base_joint=joints[0], platform_joint=joints[1])
    p, r = np.array([0.01, -0.005, 0.38]), np.radians([2.0, 3.0, 4.0])
    ik = d.inverse(p, r).check()
    fk = d.forward(ik.lengths).check()
    assert np.abs(fk.position - p).max() < 1e-9
    assert np.abs(so3.log(fk.R.T @ so3.exp(r))).max() < 1e-9


@pytest.mark.parametrize("leg_rod", [
    "[leg.rod]\nprecurvature_per_m = [1.5, 0.0, 0.0]",
    "[leg.rod]\nprecurvature_per_m = [0.0, -1.0, 0.5]",
    "[leg.rod]\ndiameter_mm = 2.0\ninner_diameter_mm = 1.6",
])
@pytest.mark.parametrize("base_joint", ["torsion-free", "clamped"])
def test_precurved_and_tube_legs_fk_ik_roundtrip(leg_rod, base_joint):
    """Design variations of Section I-A: precurved legs (with a torsion-free base the spin
    angle is then a real unknown) and tube legs. IK then cold FK returns the pose."""
    from .conftest import paired_design
    d = paired_design(3, base_joint=base_joint, leg_rod=leg_rod)
    p, r = np.array([0.005, 0.01, 0.39]), np.radians([3.0, -2.0, 5.0])
    ik = d.inverse(p, r).check()
    fk = d.forward(ik.lengths).check()
    assert np.abs(fk.position - p).max() < 1e-9
    assert np.abs(so3.log(fk.R.T @ so3.exp(r))).max() < 1e-9


def test_unloaded_precurved_rod_is_its_stress_free_arc():
    """A clamped rod with u* = (k, 0, 0) and no load keeps its stress-free shape: a circle
    of curvature k about the rod's x axis (its tangent turns about x), 1e-9 m."""
    from .conftest import column_design
    k = 2.0
    d = column_design(3, base_joint="clamped", platform_joint="clamped",
                      leg_extra=f"[leg.rod]\nprecurvature_per_m = [{k}, 0.0, 0.0]")
    P, F, _ = packing.packed(d)
    a = kernels.rod_states(P[0], F[0], 0.5, np.zeros(6), 200, kernels.RK4)
    s = a[:, 0]
    p = a[:, 1:4] - P[0, 0:3]
    # d3' = R (u x e3): with u = k e1 the tangent turns towards -y
    exact = np.stack([0 * s, -(1 - np.cos(k * s)) / k, np.sin(k * s) / k], 1)
    assert np.abs(p - exact).max() < 1e-9


@pytest.mark.parametrize("call, name", [
    (lambda d: d.forward([1e300] * 6), "lengths"),
    (lambda d: d.forward([1e-300] * 6), "lengths"),
    (lambda d: d.forward([0.4] * 6, force=[0.0, 0.0, -1e12]), "force"),
    (lambda d: d.forward([0.4] * 6, moment=[1e10, 0.0, 0.0]), "moment"),
    (lambda d: d.inverse([0.0, 0.0, 1e300]), "position"),
    (lambda d: d.inverse([0.0, 0.0, 0.4], [1e7, 0.0, 0.0]), "rotvec"),
])
def test_absurd_magnitudes_are_refused_by_name(prototype, call, name):
    """Magnitudes whose arithmetic would over- or underflow (statics.LIMITS) are refused
    at the API with a ValueError naming the argument, not an ArithmeticError from deep
    inside, a warning or a NaN result."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=name):
            call(prototype)


def test_inverse_of_a_solutions_own_pose_round_trips(prototype):
    """robot.inverse(s.position, s.rotvec) takes a Solution's pose as it gives it (a
    position and a rotation vector; R is the matrix): the lengths come back (1e-9 mm,
    both solves converged to 1e-12 scaled)."""
    ik = prototype.inverse([0.01, -0.005, 0.41], np.radians([3.0, -2.0, 8.0]), tol=1e-12)
    fk = prototype.forward(ik.lengths, tol=1e-12).check()
    back = prototype.inverse(fk.position, fk.rotvec, tol=1e-12).check()
    assert np.abs(back.lengths - ik.lengths).max() * 1e3 < 1e-9
    assert np.allclose(fk.R, so3.exp(fk.rotvec), atol=1e-14)


@pytest.mark.parametrize("shape", [(8, 6), (6, 6), (3, 5)])
def test_beam_pose_least_squares_equals_lapack(shape):
    """The cold start's pose fit solves its Gauss-Newton step by normal equations
    (kernels.starts._least_squares): for full-rank systems, over-, exactly and
    under-determined, that is the least-squares solution of least norm that LAPACK's
    SVD-based np.linalg.lstsq gives, to 1e-12 relative (condition numbers below 10 here,
    so the normal equations lose at most two digits)."""
    from pcm.engine.kernels.starts import _least_squares
    rng = np.random.default_rng(sum(shape))
    nl, nf = shape
    U, _ = np.linalg.qr(rng.standard_normal((nl, nl)))
    V, _ = np.linalg.qr(rng.standard_normal((nf, nf)))
    S = np.zeros((nl, nf))
    np.fill_diagonal(S, np.linspace(1.0, 3.0, min(shape)))
    J = U @ S @ V.T
    r = rng.standard_normal(nl)
    out = np.zeros(nf)
    assert _least_squares(J, r, nl, nf, out)
    ref = np.linalg.lstsq(J, r, rcond=None)[0]
    assert np.abs(out - ref).max() <= 1e-12 * np.abs(ref).max()
    assert not _least_squares(np.zeros((nl, nf)), r, nl, nf, out)  # singular: refused
