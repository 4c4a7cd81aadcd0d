"""Property-based tests (hypothesis) of the statics on random, well-posed designs.

Random designs (strategy ``cases``): paired Stewart-like patterns of 2, 3 or 4 leg pairs
(4, 6, 8 legs; tests/conftest.py::paired_design with the half gap drawn as 3-20 % of
the period) and a 3-leg family (base and platform triangles, platform turned by
15-60 deg); base and platform radii 40-120 mm, wire diameter 0.8-2 mm, E 50-210 GPa,
Poisson ratio 0-0.45, base joints torsion-free/clamped/spherical and platform joints
clamped/spherical, all pairs but spherical-spherical (one kind for all legs, or mixed
leg by leg), optionally gravity with
rod self-weight and a platform mass. Poses: height 4.3-4.7 base radii, tilt <= 5 deg,
twist <= 10 deg, offset <= 10 % of the base radius. IK is made square as the library
requires: 3 legs free=("x", "y", "rz"), 4 legs free=("x", "y"), 8 legs prescribe legs 1
and 2 (a pair). Well-posed means: every load (platform weight, rod weight, applied
loads) stays below 5 % of the legs' cantilever Euler loads, and the 8-leg prescribed
lengths are chosen for a small self-stress (see ``_prescribed_lengths``). Each
example's repr is a ``make_case(**{...})`` call that rebuilds it.

A cold solve may legitimately fail; hypothesis then discards the example (assume), but
every solve is counted, and each test requires >= 90 % of its cold solves to have
converged directly from the beam start (``converged``; a fallback start or
continuation counts as a failure, since it may have found another branch).

1. FK inverts IK: cold FK of the IK lengths returns the IK pose (free coordinates
   included) within 1e-6 mm and 1e-6 deg. Both solve the same equations with residuals
   <= 1e-10 (scaled), i.e. ~1e-8 mm. Caveat: FK can have several equilibria; if cold FK
   lands on another one, the IK pose must still be an equilibrium (warm FK from the IK
   solution stays within 1e-6 mm / 1e-6 deg), and such cases must stay rare (<= 3 %).
2. Platform balance: under a random load F (|F| < 1 N), M (|M| < 0.02 N m) at the
   platform origin (scaled to the safe load for soft designs), sum n_i(L) = F + W and
   sum((p_i(L) - p_c) x n_i(L) + m_i(L)) = M + (R c) x W, W the platform weight at its
   centre of mass c, within 1e-9 N and 1e-9 N m: the platform's equilibrium, which the
   solver enforces to 1e-10 of the force unit EI / L^2 (~0.01-1 N).
3. Rotating the whole design about z by Q (base and platform points, centre of mass,
   loads; pose (p, R) -> (Q p, Q R Q^T)) leaves the IK lengths and tensions unchanged
   (1e-7 mm, 1e-7 N) and rotates the free pose coordinates with it: the rod equations
   are frame-invariant, gravity is along z, and for round, straight rods spinning the
   clamped end frames by the same angle changes nothing.
4. Doubling E (G = E / 2(1 + nu) doubles with it) without gravity or loads doubles every
   force and moment (tensions, base forces and moments, to 1e-6 of the largest, or of
   the force unit when all are tiny) and leaves the shape (lengths, 1e-7 mm) unchanged:
   Kse and Kbt double, so the same strains satisfy the same equations with twice the
   internal forces, and zero external load stays zero.
5. The leg order in the design does not matter: permuting the legs (and renumbering the
   prescribed ones) permutes the IK lengths and tensions (1e-7 mm, 1e-7 N) and leaves
   the pose unchanged: the equations are a set of legs.

Every converged cold solve with no flags (what the CLI exits 0 for) is also admissible by
the test's own check (tests/geometry_check.py: densely sampled centrelines, its own
distances and plate planes).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from hypothesis import assume, event, given, note, settings
from hypothesis import strategies as st

from pcm.engine import kernels, packing
from pcm.model import so3
from pcm.model.design import Design, Leg
from pcm.model.rod import Rod

from .geometry_check import admissible_by_sampling

#: Examples per property (derandomized: the same ones on every run). 100 since the
#: suite's time became an issue (200 took 350 s of the suite's 1,500 worker-seconds);
#: benchmarks/fuzz.py draws fresh random designs at any scale.
EXAMPLES = 100
#: Smallest fraction of cold solves that must converge, per property.
MIN_CONVERGED = 0.90
#: Largest fraction of examples in which cold FK may land on another equilibrium than
#: the IK pose (property 1; each such case is verified to be a second equilibrium).
MAX_OTHER_EQUILIBRIA = 0.03
# database=None: no .hypothesis/ directory; a failure prints its example (make_case(...))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, database=None)
GRAVITY = np.array([0.0, 0.0, -9.81])
#: (base, platform) joint pairs of a leg: every combination but a strut pinned at both
#: ends (spherical-spherical), which carries only axial force and leaves designs of fewer
#: than six legs a mechanism.
JOINT_PAIRS = (("torsion-free", "clamped"), ("torsion-free", "spherical"),
               ("clamped", "clamped"), ("clamped", "spherical"), ("spherical", "clamped"))


# ----------------------------------------------------------------------------- designs

@dataclass(frozen=True, eq=False)
class Case:
    """A design, a pose to reach and the IK options that make the problem square."""

    params: dict                      # the make_case arguments (printed by hypothesis)
    design: Design
    position: np.ndarray              # m
    rotvec: np.ndarray                # rad
    free: tuple                       # pose coordinates left free (n < 6)
    prescribed: dict                  # {leg (from 1): length (m)} (n > 6)
    capacity: float                   # N, a safe load: 5 % of the legs' Euler loads

    def __repr__(self):
        return "make_case(**" + repr(self.params) + ")"

    @property
    def n(self):
        return self.design.n_legs

    def ik(self, design=None, position=None, rotvec=None, prescribed=None, **kw):
        return (self.design if design is None else design).inverse(
            self.position if position is None else position,
            self.rotvec if rotvec is None else rotvec, free=self.free,
            lengths=(self.prescribed if prescribed is None else prescribed) or None, **kw)


def _circle(radius, deg):
    a = np.radians(deg)
    return np.array([radius * np.cos(a), radius * np.sin(a), 0.0])


def _pattern(legs, rb, rp, shape):
    """Base and platform points (m). 3 legs: two triangles, the platform's turned by
    ``shape`` deg. 4, 6, 8 legs: paired_design's pattern (tests/conftest.py), half gap
    ``shape`` times the period, so that the legs lean alternately left and right."""
    if legs == 3:
        return ([_circle(rb, 90 + 120 * k) for k in range(3)],
                [_circle(rp, 90 + 120 * k + shape) for k in range(3)])
    pairs = legs // 2
    period = 360.0 / pairs
    gap = shape * period
    base, plat = [], []
    for k in range(pairs):
        for sgn in (-1, 1):
            base.append(_circle(rb, k * period + sgn * gap))
            plat.append(_circle(rp, k * period + sgn * (period / 2 - gap)))
    return base, plat


def make_case(legs, rb, rp, shape, diameter, E, nu, joints, height, offset, rotvec,
              density=0.0, mass=0.0, com=(0.0, 0.0, 0.0), slack=(0.0, 0.0)):
    """Build a Case from plain numbers (SI units, angles in rad except ``shape``).

    joints: one (base_joint, platform_joint) pair per leg. height: platform height in
    base radii. offset: (x, y) in base radii. density, mass: the rods' density and the
    platform's mass as fractions of safe values (steel's 7800 kg/m^3 and 0.1 kg at
    most; gravity is on when either is > 0). slack: the tensions of the prescribed
    legs 1 and 2 (8 legs), as fractions of the safe load per leg: the self-stress.
    """
    params = dict(legs=legs, rb=rb, rp=rp, shape=shape, diameter=diameter, E=E, nu=nu,
                  joints=joints, height=height, offset=offset, rotvec=rotvec,
                  density=density, mass=mass, com=com, slack=slack)
    base, plat = _pattern(legs, rb, rp, shape)
    h = height * rb
    rod = Rod(diameter=diameter, youngs_modulus=E, poisson_ratio=nu)
    # Safe load: 5 % of n Euler loads of cantilevers (torsion-free base, spherical tip:
    # effective length 2 h). Thin soft wires carry only ~0.01 N each. The rods' own
    # weight counts against it: density is a fraction of steel's, capped to half of it.
    capacity = 0.05 * legs * np.pi**2 * rod.EI / h**2
    density = density * min(7800.0, 0.5 * capacity / (legs * rod.area * 9.81 * h))
    rod = dataclasses.replace(rod, density=density)
    gravity = mass > 0 or density > 0
    design = Design(name=f"random {legs}-leg",
                    legs=tuple(Leg(base=b, platform=p, rod=rod, base_joint=bj,
                                   platform_joint=pj)
                               for b, p, (bj, pj) in zip(base, plat, joints)),
                    platform_mass=mass * min(0.1, capacity / 9.81),
                    platform_com=np.array(com), gravity=GRAVITY if gravity else np.zeros(3))
    position = np.array([offset[0] * rb, offset[1] * rb, h])
    rotvec = np.array(rotvec)
    free, prescribed = (), {}
    if legs == 3:
        free = ("x", "y", "rz")
    elif legs == 4:
        free = ("x", "y")
    elif legs > 6:
        prescribed = _prescribed_lengths(design, position, rotvec,
                                         np.array(slack) * capacity / legs)
    return Case(params, design, position, rotvec, free, prescribed, capacity)


def _prescribed_lengths(design, position, rotvec, target, delta=1e-6):
    """Lengths of legs 1 and 2 (a pair: the other six then form a good hexapod) for an
    8-leg IK at this pose, chosen so that their tensions are ``target`` (N).

    An 8-leg robot has 2 self-stress states; the tensions of legs 1 and 2 parametrise
    them. Prescribed lengths that are off by 0.1 mm (the beam estimate's error) lock
    newtons of self-stress into stiff legs, past the buckling load of thin ones, where
    forward kinematics has several equilibria. So: start from the linear-beam lengths
    and take two Newton steps on (T1, T2), with finite-difference slopes from warm
    solves. If a solve fails, the last lengths are kept (the property will see it)."""
    n = design.n_legs
    X, Lb = np.zeros((n, 6)), np.zeros(n)
    P, F, _ = packing.packed(design)
    kernels.beam_guess(P, F, np.concatenate([position, rotvec]), X, Lb)
    L = Lb[:2].copy()

    def solve(L, guess=None):
        return design.inverse(position, rotvec, lengths={1: L[0], 2: L[1]}, guess=guess)

    sol = solve(L)
    for _ in range(2):
        if not sol.converged:
            break
        J = np.zeros((2, 2))
        for k in range(2):
            dL = np.zeros(2)
            dL[k] = delta
            nxt = solve(L + dL, guess=sol)
            if not nxt.converged:
                return {1: L[0], 2: L[1]}
            J[:, k] = (nxt.tensions[:2] - sol.tensions[:2]) / delta
        L = L + np.linalg.solve(J, target - sol.tensions[:2])
        sol = solve(L, guess=sol)
    return {1: float(L[0]), 2: float(L[1])}


def _f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def cases(draw, loaded=True):
    """A random design of 3, 4, 6 or 8 legs and a comfortable pose for it (height 4.3-4.7
    base radii, tilt <= 5 deg, twist <= 10 deg, offset <= 0.1 base radius).

    loaded=False: no gravity and no platform mass."""
    legs = draw(st.sampled_from([3, 4, 6, 8]))
    shape = (draw(_f(15.0, 60.0)) * draw(st.sampled_from([-1, 1])) if legs == 3
             else draw(_f(0.03, 0.20)))
    joint = st.sampled_from(JOINT_PAIRS)
    if draw(st.booleans()):
        joints = [draw(joint)] * legs                          # one kind for all legs
    else:
        joints = draw(st.lists(joint, min_size=legs, max_size=legs))   # mixed
    off, off_dir = draw(_f(0.0, 0.1)), draw(_f(0.0, 2 * np.pi))
    tilt, tilt_dir = np.radians(draw(_f(0.0, 5.0))), draw(_f(0.0, 2 * np.pi))
    kw = {}
    if loaded and draw(st.booleans()):
        kw = dict(density=draw(st.sampled_from([0.0, 1.0])), mass=draw(_f(0.0, 1.0)),
                  com=(draw(_f(-0.01, 0.01)), draw(_f(-0.01, 0.01)), draw(_f(0.0, 0.01))))
    return make_case(
        legs=legs, rb=draw(_f(0.040, 0.120)), rp=draw(_f(0.040, 0.120)), shape=shape,
        diameter=draw(_f(0.8e-3, 2.0e-3)), E=draw(_f(50e9, 210e9)), nu=draw(_f(0.0, 0.45)),
        joints=joints, height=draw(_f(4.3, 4.7)),
        offset=(off * np.cos(off_dir), off * np.sin(off_dir)),
        rotvec=(tilt * np.cos(tilt_dir), tilt * np.sin(tilt_dir),
                np.radians(draw(_f(-10.0, 10.0)))),
        slack=(draw(_f(-1, 1)), draw(_f(-1, 1))) if legs > 6 else (0.0, 0.0), **kw)


@st.composite
def loads(draw, case):
    """A platform force |F| < 1 N and moment |M| < 0.02 N m, both scaled down to the
    design's safe load when that is smaller."""
    scale = min(1.0, case.capacity)
    vec = st.tuples(_f(-1, 1), _f(-1, 1), _f(-1, 1)).map(np.array)
    F, M = draw(vec), draw(vec)
    F = F / max(1.0, np.linalg.norm(F)) * draw(_f(0.0, 0.999)) * scale
    M = M / max(1.0, np.linalg.norm(M)) * draw(_f(0.0, 0.999)) * 0.02 * scale
    return F, M


# ----------------------------------------------------------------- convergence tallies

TALLY: dict[str, list] = {}


def converged(prop: str, solution) -> bool:
    """Record a cold solve of property ``prop``; True if it converged from the beam
    start, the equilibrium connected to the linear-beam estimate (a solve that needed a
    fallback start or continuation counts as a failure: it may be another branch)."""
    ok = solution.converged and solution.strategy == "beam start"
    if solution.converged and not solution.flags:
        # exit 0: admissible by the test's own distance computation too
        fine, details = admissible_by_sampling(solution)
        assert fine, (details, solution.verdict)
    TALLY.setdefault(prop, []).append(ok)
    event(f"{solution.kind}: " + ("converged" if ok else "converged: " + solution.strategy
                                  if solution.converged else "not converged"))
    if not ok:
        note(f"{solution.message} [{solution.strategy}]")
    return ok


def run_property(prop, body):
    """Run a hypothesis property, then require that most of its cold solves converged
    (hypothesis discards the rest through assume())."""
    TALLY[prop] = []
    body()
    done = TALLY[prop]
    rate = np.mean(done)
    print(f"{prop}: {sum(done)}/{len(done)} cold solves converged ({100 * rate:.1f} %)")
    assert len(done) >= EXAMPLES
    assert rate >= MIN_CONVERGED, f"{prop}: only {100 * rate:.1f} % of the solves converged"


def rot_err_deg(R1, R2):
    return float(np.degrees(np.linalg.norm(so3.log(R1.T @ R2))))


# -------------------------------------------------------------------------- properties

OTHER_EQUILIBRIA: list = []


@SETTINGS
@given(case=cases())
def _fk_inverts_ik(case):
    ik = case.ik()
    assume(converged("fk_ik", ik))
    fk = case.design.forward(ik.lengths)
    assume(converged("fk_ik", fk))
    dp = np.abs(fk.position - ik.position).max() * 1e3
    dr = rot_err_deg(fk.R, ik.R)
    if dp > 1e-6 or dr > 1e-6:
        # Cold FK found an equilibrium other than the IK pose: acceptable only if both
        # are equilibria for these lengths (warm FK from the IK solution stays there).
        warm = case.design.forward(ik.lengths, guess=ik).check()
        assert np.abs(warm.position - ik.position).max() * 1e3 < 1e-6
        assert rot_err_deg(warm.R, ik.R) < 1e-6
        OTHER_EQUILIBRIA.append((case, dp, dr, ik.strategy, fk.strategy))
        event("cold FK found another equilibrium")
        return
    assert dp < 1e-6 and dr < 1e-6


def test_fk_inverts_ik():
    OTHER_EQUILIBRIA.clear()
    run_property("fk_ik", _fk_inverts_ik)
    for case, dp, dr, s_ik, s_fk in OTHER_EQUILIBRIA:
        print(f"  cold FK: another equilibrium {dp:.3g} mm / {dr:.3g} deg away "
              f"(IK: {s_ik}; FK: {s_fk}): {case!r}")
    assert len(OTHER_EQUILIBRIA) <= MAX_OTHER_EQUILIBRIA * EXAMPLES


@SETTINGS
@given(data=st.data(), case=cases())
def _platform_balance(data, case):
    F, M = data.draw(loads(case), label="F, M")
    ik = case.ik(force=F, moment=M)
    assume(converged("balance", ik))
    d = case.design
    W = d.platform_mass * d.gravity
    arm = ik.R @ d.platform_com
    states = ik.rod_states()
    tip_p = np.array([s["p"][-1] for s in states])
    n_tip = ik.tip_force
    m_tip = ik.tip_moment
    force = n_tip.sum(0)
    moment = (np.cross(tip_p - ik.position, n_tip) + m_tip).sum(0)
    note(f"force error {force - F - W} N, moment error {moment - M - np.cross(arm, W)} N m")
    assert np.abs(force - (F + W)).max() < 1e-9
    assert np.abs(moment - (M + np.cross(arm, W))).max() < 1e-9


def test_platform_balance():
    run_property("balance", _platform_balance)


def _rotated(design: Design, Q) -> Design:
    legs = tuple(dataclasses.replace(leg, base=Q @ leg.base, platform=Q @ leg.platform)
                 for leg in design.legs)
    return dataclasses.replace(design, legs=legs, platform_com=Q @ design.platform_com,
                               gravity=Q @ design.gravity)


@SETTINGS
@given(case=cases(), angle=_f(-np.pi, np.pi))
def _rotation_about_z(case, angle):
    Q = so3.exp([0.0, 0.0, angle])
    ik = case.ik()
    assume(converged("rotation", ik))
    rot = case.ik(design=_rotated(case.design, Q), position=Q @ case.position,
                  rotvec=so3.log(Q @ so3.exp(case.rotvec) @ Q.T))
    assume(converged("rotation", rot))
    assert np.abs(rot.lengths - ik.lengths).max() * 1e3 < 1e-7
    assert np.abs(rot.tensions - ik.tensions).max() < 1e-7
    # and the free pose coordinates (n < 6) rotate with the design
    assert np.abs(rot.position - Q @ ik.position).max() * 1e3 < 1e-6
    assert rot_err_deg(rot.R, Q @ ik.R @ Q.T) < 1e-6


def test_rotation_about_z():
    run_property("rotation", _rotation_about_z)


@SETTINGS
@given(case=cases(loaded=False))
def _doubling_E(case):
    stiff = dataclasses.replace(case.design, legs=tuple(
        dataclasses.replace(leg, rod=dataclasses.replace(
            leg.rod, youngs_modulus=2 * leg.rod.youngs_modulus))
        for leg in case.design.legs))
    ik = case.ik()
    assume(converged("E", ik))
    ik2 = case.ik(design=stiff)
    assume(converged("E", ik2))
    assert np.abs(ik2.lengths - ik.lengths).max() * 1e3 < 1e-7
    assert np.abs(ik2.position - ik.position).max() * 1e3 < 1e-7
    # forces relative to the largest one, or to the solver's force unit EI / L^2 when
    # every force is tiny (a symmetric pose)
    unit = stiff.bending_stiffness / np.mean(ik.lengths) ** 2
    for f1, f2 in ((ik.tensions, ik2.tensions), (ik.base_force, ik2.base_force)):
        assert np.abs(f2 - 2 * f1).max() <= 1e-6 * max(np.abs(f2).max(), unit)
    m1, m2 = ik.base_moment, ik2.base_moment
    assert np.abs(m2 - 2 * m1).max() <= 1e-6 * max(np.abs(m2).max(), unit * np.mean(ik.lengths))


def test_doubling_E():
    run_property("E", _doubling_E)


@SETTINGS
@given(data=st.data(), case=cases())
def _leg_order(data, case):
    perm = np.array(data.draw(st.permutations(range(case.n)), label="new order"))
    d = case.design
    permuted = dataclasses.replace(d, legs=tuple(d.legs[j] for j in perm))
    # the same physical legs prescribed, under their new numbers
    where = {int(j): k for k, j in enumerate(perm)}
    prescribed = {where[leg - 1] + 1: v for leg, v in case.prescribed.items()}
    ik = case.ik()
    assume(converged("order", ik))
    ik2 = case.ik(design=permuted, prescribed=prescribed)
    assume(converged("order", ik2))
    assert np.abs(ik2.lengths - ik.lengths[perm]).max() * 1e3 < 1e-7
    assert np.abs(ik2.tensions - ik.tensions[perm]).max() < 1e-7
    assert np.abs(ik2.position - ik.position).max() * 1e3 < 1e-6
    assert rot_err_deg(ik2.R, ik.R) < 1e-6


def test_leg_order():
    run_property("order", _leg_order)


# ------------------------------------------- exit 0 means stable, by an energy Hessian

@st.composite
def three_leg_loaded(draw):
    """A random 3-leg design (the 3-leg family of ``cases``, no gravity) under a random
    platform force below its safe load (no moment: tests/discrete_rod.py takes dead
    forces only)."""
    case = draw(cases(loaded=False).filter(lambda c: c.n == 3))
    F = np.array([draw(_f(-1, 1)) for _ in range(3)])
    F = F / max(1.0, np.linalg.norm(F)) * draw(_f(0.0, 0.999)) * min(1.0, case.capacity)
    return case, F


@settings(max_examples=12, deadline=None, database=None)
@given(data=three_leg_loaded())
def test_unflagged_answers_are_stable_by_an_energy_hessian(data):
    """Any answer the CLI would exit 0 for (converged, no flags) is a stable equilibrium by
    an independent check: the finite-difference Hessian of the total potential energy of
    a coarse discrete model of the same robot (tests/discrete_rod.py, 8 segments per leg,
    numpy only) is positive definite at its equilibrium next to pcm's (the two differ by
    the discretisation, O(h^2): under 2 mm here)."""
    from .discrete_rod import discrete_stability
    case, F = data
    ik = case.ik()
    assume(ik.converged)
    fk = case.design.forward(ik.lengths, force=F)
    assume(fk.converged and not fk.flags)
    r = discrete_stability(fk, segments=8)
    assert r["converged"], r
    assert r["max_shape_difference_m"] < 2e-3, r
    assert r["min_eigenvalue"] > 0, (r["eigenvalues"][:4], fk.verdict)
