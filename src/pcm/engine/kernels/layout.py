"""The compiled kernels' array layouts, named: the one place where slot numbers are
written (SI units, base frame unless said otherwise), and the bundles the entry points
take (tuples of what travels together):

    model = (Pm, leg_flags, load, scales, nsteps, scheme): the design's parameter
        vectors (n, NP) and leg flags (n, NFLAGS), the platform load (NLOAD), the scales
        [ls, fs, ms], the steps per leg and the scheme code;
    free = (gfree, rot_chart): which of [L_1..L_n, pc, rotation] are unknowns (n + 6
        bools), and whether the rotation unknowns are rotation-vector components;
    state = (X, L, pc, Rp, rotvec): leg unknowns (n, NX), lengths, platform position and
        rotation (matrix, and its rotation vector where given or charted), updated in
        place;
    opts = (tol, maxit[, theta_stop]); out = (info, r_out, bal_out).

Leg parameter vector ``P`` (NP floats), one per leg:
    P_BASE (3)      base point b
    P_RB (9)        base frame Rb, row-major: the rod leaves the base along Rb e3
    P_TIP (3)       platform attachment point r, platform frame
    P_RA (9)        tip frame in the platform frame Ra, row-major; clamped tip: R(L) = Rp Ra
    P_KSE_INV (3)   diag(Kse)^-1 = 1/(G A), 1/(G A), 1/(E A)
    P_KBT_INV (3)   diag(Kbt)^-1 = 1/(E I), 1/(E I), 1/(G J)
    P_VSTAR (3)     v*, rod frame
    P_USTAR (3)     u*, rod frame (1/m)
    P_FORCE (3)     distributed force f (N/m), global
    P_MOMENT (3)    distributed moment l (N m / m), global
    P_RADIUS (1)    the outer radius r (m): the surface where the strains are largest
    P_G_OVER_E (1)  G / E, the shear modulus over Young's modulus
    P_LOFF (1)      the length offset (m): the rod's arc length is the leg length plus
                    it. Lengths in the kernels' arrays (L) are the legs' commanded
                    lengths, as everywhere in pcm; the kernels add P_LOFF where the
                    arc length enters: every leg-level entry point (_eval_leg,
                    rod_states, leg_tangents_along, leg_transfer, integrate_leg,
                    energy, carry_histories, the scan's per-leg parts) and
                    beam_guess's estimate.

Leg flags (NFLAGS int64 per leg; ``leg_flags`` (n, NFLAGS) for the robot, ``flags`` for
one leg's row, in the kernels, packing and the solver alike): FL_BASE the base joint code
(TORSION_FREE, CLAMPED or SPHERICAL), FL_TIP 1 for a spherical tip, FL_SPIN 1 when the
spin about the tangent is an unknown.

Leg unknowns ``x`` (NX floats, physical units): X_N (3) n(0) (N, global), then
    clamped base: m(0) = Rb mu with mu = x[X_MU:X_MU + 3] (N m, hole frame), R(0) = Rb;
    torsion-free base: mu = (x[X_MU], x[X_MU + 1], 0), R(0) = Rb Rz(theta);
    spherical base: m(0) = 0 and the base tilt a = (x[X_TILT], x[X_TILT + 1], 0) (rad, a
        rotation vector in the hole frame), R(0) = Rb exp(hat(a)) Rz(theta);
with theta = x[X_SPIN] an unknown only when FL_SPIN is set (and the base not clamped).

Platform load array (NLOAD floats): LD_FORCE (3) F and LD_MOMENT (3) M at the
platform-frame origin (N, N m, base frame), LD_WEIGHT (3) the platform's weight (N) and
LD_COM (3) its point of application (m, platform frame); the guide: LD_HELD (6) a mask over
[x, y, z, rx, ry, rz] (1 = held), LD_HELD_POS (3) the position and LD_HELD_R (9, row-major)
the rotation it holds.

Per-leg residual rows (RW floats): the leg residual (k <= 6), its balance contribution
(6), and ALIGN: the cosine of the angle between the rod's tip frame (or tangent) and the
one the platform holds (1 for a spherical tip). The orientation residual vanishes at a
half turn too (sin = 0): ALIGN <= 0 marks that spurious root.

newton()'s info array (INFO floats): I_ITER iterations, I_RESIDUAL the largest |scaled
residual|, I_STEP the last step length (scaled), I_JACOBIANS Jacobian evaluations, I_LM
Levenberg-Marquardt steps, I_THETA the largest contraction |simplified correction| /
|correction| of the Newton steps (0 when the start met the tolerance, or each step met
it at once; inf when a step had to be damped or was Levenberg-Marquardt): Deuflhard's
convergence monitor, an estimate of half the Newton-Kantorovich quantity along the
iteration. follow() reuses the slots: I_ITER, I_RESIDUAL, I_T the fraction of the path
reached, I_JACOBIANS, I_ACCEPTED steps, I_THETA the largest accepted contraction;
track_step() puts its quasi-Newton iterations in I_QN.
"""

from __future__ import annotations

NP = 45
P_BASE = 0
P_RB = 3
P_TIP = 12
P_RA = 15
P_KSE_INV = 24
P_KBT_INV = 27
P_VSTAR = 30
P_USTAR = 33
P_FORCE = 36
P_MOMENT = 39
P_RADIUS = 42
P_G_OVER_E = 43
P_LOFF = 44

NFLAGS = 3
FL_BASE = 0
FL_TIP = 1
FL_SPIN = 2

NX = 6
X_N = 0
X_MU = 3
X_TILT = 3
X_SPIN = 5

NLOAD = 30
LD_FORCE = 0
LD_MOMENT = 3
LD_WEIGHT = 6
LD_COM = 9
LD_HELD = 12
LD_HELD_POS = 18
LD_HELD_R = 21

RW = 13
ALIGN = 12

# Perturbation state per column of the vibration kernels (modes.py): dp (3, from slot
# ZP), dth (3), dn (3), dm (3).
NZ = 12
ZP = 0

# Per-leg inertia array (NINERTIA floats) of the vibration kernels (modes.py): rho A
# (kg/m), then the diagonal of rho J (kg m, rod frame: rho I, rho I, rho 2I).
NINERTIA = 4
IN_RHOA = 0
IN_RHOJ = 1

# Per-leg damping array (NDAMP floats) of the time-stepping kernels (dynamics.py): the
# diagonals of the Kelvin-Voigt Bse (N s, rod frame) and Bbt (N m^2 s), and the air
# drag coefficient DA_DRAG = rho_air C_d D / 2 (N s^2 / m^3: the drag per length is
# DA_DRAG |v_n| v_n, v_n the velocity across the rod).
NDAMP = 7
DA_BSE = 0
DA_BBT = 3
DA_DRAG = 6

# Platform array (NPLAT floats) of the time-stepping kernels: mass (kg), centre of mass
# (m, platform frame), inertia about it (kg m^2, platform frame, row-major), the
# reference rotation R_ref (row-major: Rp = R_ref exp(hat(psi)), psi the unknowns), the
# weight (N, base frame) and the applied force and moment at the platform-frame origin
# (N, N m, base frame) at the current time step.
NPLAT = 31
PL_MASS = 0
PL_COM = 1
PL_INERTIA = 4
PL_RREF = 13
PL_WEIGHT = 22
PL_FORCE = 25
PL_MOMENT = 28

# Time-stepping state (dynamics.py). Per rod point, the time-differentiated quantities
# (NZ_DYN floats): v (3), u (3), q (3, linear velocity, rod frame), w (3, angular
# velocity, rod frame). The integrated rod state (NY_DYN floats): p (3), R (9,
# row-major), n (3), m (3), q (3), w (3). Per leg, the base joint's angles (3): a
# spherical base's tilt (2) and the spin about the hole's axis (1). The platform's
# time-differentiated quantities (NPZ floats): centre of mass c (3, m), its velocity V
# (3, m/s), psi (3, rad), body angular velocity Omega (3, rad/s).
NZ_DYN = 12
NY_DYN = 24
DY_P = 0
DY_R = 3
DY_N = 12
DY_M = 15
DY_Q = 18
DY_W = 21
NPZ = 12

# step_solve()'s options (NSOPT floats): tolerance on the largest scaled residual, on the
# last correction (with the loose residual bound), the contraction below which the
# Jacobian is refreshed, the iteration limit, the difference step and kind (1: central),
# the halvings of a step that raises the residual, and the factors the platform's force
# and moment rows are divided by in the residual measure (see dynamics.residual_weights).
# Its info (NSINFO floats): iterations, that residual, converged (1) or not (0),
# Jacobians taken; the iterations, the residual and the Jacobians in INFO's slots
# (I_ITER, I_RESIDUAL, I_JACOBIANS: iteration.report writes them for every loop).
NSOPT = 10
SO_TOL = 0
SO_STEP_TOL = 1
SO_LOOSE = 2
SO_SLOW = 3
SO_MAXIT = 4
SO_EPS = 5
SO_CENTRAL = 6
SO_BACKTRACK = 7
SO_WF = 8
SO_WM = 9
NSINFO = 4
SI_OK = 2  # (SI_ITER, SI_RES and SI_JAC: after INFO's slots below)

INFO = 6
I_ITER = 0
I_RESIDUAL = 1
I_STEP = 2
I_T = 2
I_JACOBIANS = 3
I_LM = 4
I_ACCEPTED = 4
I_QN = 4  # track_step(): quasi-Newton iterations
I_THETA = 5
SI_ITER = I_ITER
SI_RES = I_RESIDUAL
SI_JAC = I_JACOBIANS

#: Solutions kept for track_step()'s predictor (its history bundle). On the trajectory
#: benchmark's 1.4 mm steps the predictor's median residual was 3e-5 with 3 solutions
#: (quadratic, 2.4 quasi-Newton iterations per solve), 4e-7 with 4 (1.25) and, with the
#: stored solutions polished (see track_step), 2e-7 with 5 (0.75: a third of the
#: solves need no iteration) and 3e-7 with 6 (degree 5): the stored solutions' errors
#: (median 2.5e-9), amplified by the interpolating polynomial (noise gain 16 for 5
#: nodes, 30 for 6), then dominate. A least-squares quartic through more nodes damps
#: them (gain 4.7 for 8 nodes): median 6e-8 with 8 in an offline replay of the
#: tracker's history (9 to 12 nodes gained no more), and in the tracker 72% of the
#: predictions meet the benchmark's tolerance 1e-7 by themselves (37% with 5).
HISTORY = 8
MAXDIR = 7  # NX base unknowns + the length: tangent rows integrated beside the state
ST = 15  # integrated state: p (3), R (9, row-major), m (3)

# Base joint codes (flag FL_BASE).
TORSION_FREE = 0
CLAMPED = 1
SPHERICAL = 2

# Status codes of newton() and follow(); statics.Status gives them words.
CONVERGED = 0
MAX_ITER = 1
STALLED = 2
SINGULAR = 3
NONFINITE = 4
FLIPPED = 5  # the residual vanished at a tip frame (or the guide) turned by a half turn
PATH_ENDED = 6  # follow(): the path could not be followed to its end

# Explicit Runge-Kutta scheme codes (the model bundle's scheme; rod.py holds the
# tableaus).
RK4 = 0
RK6 = 1
SCHEME_NAMES = ("rk4", "rk6")

#: Conjugate points stored per leg by verdict_scan (more are counted, not stored).
MAXCP = 8

# Per-leg peaks recorded by the verdicts' scan (NPEAK floats per leg, ``peaks``): the
# largest bending curvature |u_x, u_y| (1/m, PK_CURVATURE: the polylines' chord error),
# the largest strains at the outer surface (dimensionless; pcm.solver.strain defines
# them): PK_BENDING r |m_x, m_y| / EI, PK_AXIAL |n_z| / EA, PK_SHEAR r |m_z| / GJ and
# PK_EQUIVALENT the von Mises equivalent, and PK_AT the arc length (m, from the base)
# where the equivalent is largest; moment and force in the rod frame.
NPEAK = 6
PK_CURVATURE = 0
PK_BENDING = 1
PK_AXIAL = 2
PK_SHEAR = 3
PK_EQUIVALENT = 4
PK_AT = 5

#: Largest contraction THETA accepted by follow(): a step whose Newton iteration takes
#: full steps, each contracting by at least 4x, starts inside the Newton-Kantorovich ball
#: of the last equilibrium, where the root is unique and moves continuously with the
#: parameters along the step; otherwise the step is halved.
THETA_MAX = 0.5
#: Scaled residual to which follow() solves the points on the way (the end: tol).
FOLLOW_TOL = 1e-7
#: Scaled residual to which a sweep chain's point is solved on the coarse grid before its
#: polish on the full grid: about that grid's own discretisation error (8 RK6 steps for
#: 20: ~1e-2 mm on the prototype, 2.5e-5 of a leg's length), below which a coarse
#: solution comes no closer to the fine one.
COARSE_TOL = 1e-5
