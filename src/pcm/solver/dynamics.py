"""Time simulation of a robot: rods with inertia, material damping and air drag, the
platform a rigid body, leg lengths and the platform load given as functions of time (solver
layer). SI units, base frame.

Method (Till, Aloi and Rucker, IJRR 38(6), 2019): every time derivative is replaced by
the BDF-alpha formula ``y_t = c0 y + c1 y(i-1) + c2 y(i-2) + d1 y_t(i-1)`` (see
:func:`bdf_alpha`), so that each time step is a boundary-value problem in arc length,
solved by shooting on the compiled kernels (:mod:`pcm.engine.kernels.dynamics`): each leg's six
base unknowns and the platform's pose, quasi-Newton (one numba call per step,
kernels.dynamics.step_solve) on a difference Jacobian taken on half the rod steps
(forward differences, six integrations per leg, central ones where the step is
ill-conditioned; each leg's tip depends on its own unknowns only) kept over the steps
with Broyden updates while it contracts, started from a cubic extrapolation of the
last four steps, and stopped when every residual row means less than TOL ls of
displacement (:func:`residual_weights`). alpha in [-0.5, 0]: -0.5 is the trapezoidal
rule (second order, no numerical damping, so energy is kept; it shifts a frequency f
to (1 / (pi dt)) atan(pi f dt)), 0 is BDF2 (second order, damps the unresolved
frequencies strongly); the default -0.2, as in Till et al., damps what the time step
does not resolve and little of what it does.

Each rod is integrated by classical RK4 on ``steps`` equal steps, and the history is
kept at every stage (the stage values are the semi-discrete rod's unknowns, so a rod
at rest stays at rest to round-off). The rod feeds through its base: material keeps
its distance from the tip, and the history of a point is carried to where that
material is at the next step (:func:`pcm.engine.kernels.dynamics.carry_history`).

Limits of the method, measured: the step's problem is a beam on a "foundation" rho A
c0^2, whose bending boundary layers have the wavenumber k of
:func:`dynamic_wavenumbers`; the grid keeps k h <= 0.25 (:func:`grid_steps`), and past
k L of about 10 (for the prototype's 1.3 mm wires, dt below about 2 ms) single
shooting loses too many digits and steps stop converging (the message says so).

The initial state is the static equilibrium at the first input, solved on this same
grid (the kernels with c0 = 0 are the statics) from :func:`pcm.solver.statics.forward`'s
answer, with every rate zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import io
from ..engine import packing
from ..model.design import Design
from ..model.limits import MAX_FRAMES, check_frames, check_steps
from ..engine.kernels import dynamics as kd
from ..engine.kernels.jit import announce
from ..engine.kernels.layout import NPZ, NSINFO, NY_DYN, NZ_DYN, SI_ITER, SI_JAC, SI_OK, SI_RES
from .statics import forward
from .verdicts import frames_flags

__all__ = ["Simulation", "Table", "bdf_alpha", "simulate", "grid_steps",
           "dynamic_wavenumbers", "residual_weights", "DEFAULT_ALPHA", "MIN_STEPS",
           "STEPS_PER_WAVE", "MAX_FRAMES"]

#: The BDF-alpha parameter used unless one is given.
DEFAULT_ALPHA = -0.2
#: The fewest RK4 steps per rod (even: the potential energy is integrated by Simpson's
#: rule), and the steps per unit of k L, k the rods' dynamic wavenumber (see
#: grid_steps).
MIN_STEPS = 32
STEPS_PER_WAVE = 4.0
#: Newton tolerance on the convergence measure: the largest scaled residual (lengths /
#: ls, forces / fs, ...) with the platform's rows relative to its inertia
#: (:func:`residual_weights`): at ls = 0.5 m, 0.5 nm. On the reference scenario the path
#: is 6e-7 mm from a run at 1e-11 with no such weights.
TOL = 1e-9
#: ... or on the last Newton correction (scaled unknowns), for the residual's own
#: round-off: the inertial force m c0^2 c of a platform at c ~ 0.4 m with dt = 1 ms
#: is 1e5 times fs, so its round-off alone is 1e-10 scaled; a step is converged when
#: the correction is below STEP_TOL (4e-13 m at ls = 0.4 m) and the residual below
#: LOOSE.
STEP_TOL = 1e-12
LOOSE = 1e-7
MAX_ITER = 20
#: Past this k L (see dynamic_wavenumbers) a failed step's message says why.
KL_HARD = 10.0
#: Halvings of a step that raises the residual (on a fresh Jacobian) before giving up.
BACKTRACK = 6
#: The Jacobian's differences: forward with step EPS (scaled unknowns; error about
#: 1e-7 relative, six integrations per leg) while the rods' k L (dynamic_wavenumbers)
#: is below KL_CENTRAL, central with EPS_CENTRAL beyond (near the cube root of the
#: round-off: error about 1e-11, twelve integrations), where the step's conditioning
#: (1e8 and more) would turn the forward error into slow Newton convergence.
EPS = 1e-7
EPS_CENTRAL = 5e-6
KL_CENTRAL = 6.0
#: A Newton step that reduces the residual by less than this factor refreshes the
#: Jacobian.
SLOW = 0.5
#: Order of the extrapolation from the last steps that starts Newton: on the reference
#: scenario 1 (linear) gave 5.3 iterations and 0.47 Jacobians per step, 2 gave 5.0 and
#: 0.46, 3 gave 4.9 and 0.34, 4 and 5 no better.
PREDICT = 3
#: The extrapolation does not reach across a corner of the inputs: where the inputs'
#: second difference is more than KINK times both its neighbours' (and above 1e-12 in
#: SI units), a rate that jumps, the next step starts again from the corner's state
#: alone (on the reference scenario, the stop at t = 2.5 s; with the restart after a
#: step that needed its retry, below: Newton iterations 2,645 -> 2,523 and Jacobians
#: 193 -> 155 a run). Smooth inputs have second differences that change slowly.
KINK = 4.0


def dynamic_wavenumbers(design: Design, lengths, dt: float, alpha: float) -> np.ndarray:
    """(n,) k L of each leg: k = (rho A c0^2 / EI)^(1/4) (1/m) is the wavenumber of the
    bending boundary layers of one time step's problem (a beam on the "foundation"
    rho A c0^2), so its shooting matrix grows like exp(k L): past k L of about 10 the
    step's Newton loses its digits. ``lengths``: the commanded lengths (m); L is the
    rod's length (:meth:`~pcm.model.design.Design.rod_lengths`)."""
    c0 = bdf_alpha(dt, alpha)[0]
    return np.array([L * (leg.rod.density * leg.rod.area * c0**2 / leg.rod.EI) ** 0.25
                     for leg, L in zip(design.legs, design.rod_lengths(lengths))])


def residual_weights(design: Design, c0: float, sc) -> tuple[float, float]:
    """(wF, wM): the factors a time step's platform force and moment rows are divided by
    in Newton's residual measure, for BDF coefficient c0 (1/s) and scales sc [ls, fs,
    ms]. Displacing the platform by d (m) or turning it by a (rad) changes those rows by
    its inertia, m c0^2 d / fs and I c0^2 a / ms (I the largest principal inertia about
    the frame's origin), besides the legs' own stiffness; dividing by 1 + m c0^2 ls / fs
    and 1 + I c0^2 / ms makes every row's tolerance the same displacement, TOL ls, and
    rotation, TOL rad, as the legs' tip rows. Without it the force rows would be held
    to a displacement ls fs / (m c0^2) times smaller (1/2,700 on the reference scenario,
    0.2 pm), which took the last Newton iteration of most steps."""
    ls, fs, ms = (float(v) for v in sc)
    m = float(design.platform_mass)
    r = np.asarray(design.platform_com, dtype=float)
    I = np.asarray(design.platform_inertia, dtype=float) + m * (r @ r * np.eye(3)
                                                                - np.outer(r, r))
    return 1.0 + m * c0**2 * ls / fs, 1.0 + float(np.linalg.eigvalsh(I).max()) * c0**2 / ms


def grid_steps(design: Design, lengths, dt: float, alpha: float) -> int:
    """RK4 steps per rod for time step dt: even, at least MIN_STEPS and STEPS_PER_WAVE
    k L (k h <= 0.25). Measured on a 1 mm, 250 mm wire under a 20 g platform with the
    trapezoidal rule (no numerical damping): k h = 0.39 grows an instability of the
    discrete rod within 700 steps, k h = 0.2 keeps the energy to 2e-7 over 1,000; and
    the dynamic boundary layers need k h small for accuracy too."""
    kl = float(dynamic_wavenumbers(design, lengths, dt, alpha).max())
    return max(MIN_STEPS, 2 * int(np.ceil(STEPS_PER_WAVE * kl / 2.0)))


def bdf_alpha(dt: float, alpha: float) -> tuple[float, float, float, float]:
    """Coefficients (c0, c1, c2, d1) of y_t(i) = c0 y(i) + c1 y(i-1) + c2 y(i-2) +
    d1 y_t(i-1) for time step dt (s) and alpha in [-0.5, 0]."""
    if not dt > 0.0 or not np.isfinite(dt):
        raise ValueError(f"dt: must be > 0 s, got {dt!r}")
    if not -0.5 <= alpha <= 0.0:
        raise ValueError(f"alpha: must be in [-0.5, 0], got {alpha!r}")
    c0 = (1.5 + alpha) / (dt * (1.0 + alpha))
    c1 = -2.0 / dt
    c2 = (0.5 + alpha) / (dt * (1.0 + alpha))
    d1 = alpha / (1.0 + alpha)
    return c0, c1, c2, d1


class Table:
    """A function of time given by rows: ``values`` (k, m) at ascending ``times`` (k,)
    seconds, linear in between, the first row before and the last after."""

    def __init__(self, times, values):
        t = np.asarray(times, dtype=float).reshape(-1)
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if t.size == 0 or v.shape[0] != t.size:
            raise ValueError(f"a table needs as many rows of values as times, got "
                             f"{t.size} times and {v.shape[0]} rows")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("a table's times and values must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("a table's times must be strictly increasing")
        self.times = t
        self.values = v

    @property
    def end(self) -> float:
        """The last time (s)."""
        return float(self.times[-1])

    def sample(self, times) -> np.ndarray:
        """(k, m) the values at each of the times (k,) s, as __call__ gives them."""
        t = np.asarray(times, dtype=float).reshape(-1)
        return np.column_stack([np.interp(t, self.times, col) for col in self.values.T])

    def __call__(self, t: float) -> np.ndarray:
        k = int(np.searchsorted(self.times, t, side="right"))
        if k == 0:
            return self.values[0].copy()
        if k == self.times.size:
            return self.values[-1].copy()
        f = (t - self.times[k - 1]) / (self.times[k] - self.times[k - 1])
        return (1.0 - f) * self.values[k - 1] + f * self.values[k]


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated motion: one frame per time step, the initial equilibrium first.

    times : (k,) s. lengths : (k, n) m. position : (k, 3) the platform-frame origin (m).
    rotvec : (k, 3) platform rotation vectors (rad). velocity : (k, 3) of the platform's
    centre of mass (m/s). angular_velocity : (k, 3) the platform's, in its own frame
    (rad/s). tensions : (k, n) axial force at each base (N). energy : (k,) mechanical
    energy (J; see kernels.dynamics.energy). residual : (k,) each step's Newton
    convergence measure (the largest scaled residual, the platform's rows weighted by
    :func:`residual_weights`); iterations : (k,) its Newton iterations. rods : (k, n,
    steps + 1, 3) centrelines (m). flags : per frame, the admissibility flags (pcm.solver.verdicts.Flag
    values: a rod through a plate, rods interpenetrating); a time step has no stability
    verdict (stability is a property of equilibria).
    completed : False when a step did not converge; the frames up to it are kept and
    ``message`` says where and with which residual.
    """

    design: Design
    dt: float
    alpha: float
    steps: int
    times: np.ndarray
    lengths: np.ndarray
    position: np.ndarray
    rotvec: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    tensions: np.ndarray
    energy: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    rods: np.ndarray
    flags: list = field(default_factory=list)
    jacobian_evaluations: int = 0
    completed: bool = True
    message: str = ""

    @property
    def realtime(self) -> float:
        """Simulated time (s) of the frames."""
        return float(self.times[-1] - self.times[0])

    def to_csv(self, path) -> None:
        """One row per frame in user units: time_s, the pose x_mm .. rz_deg, the lengths
        L1_mm .. Ln_mm, the tensions T1_N .. Tn_N, energy_J, residual, iterations and
        flags (names joined by '+')."""
        n = self.lengths.shape[1]
        head = (["time_s"] + io.POSE_COLUMNS + io.length_columns(n)
                + io.tension_columns(n)
                + ["energy_J", "residual", "iterations", "flags"])
        rows = [[t, *io.pose_user(p, r), *(L * 1e3), *T, e, res, int(it),
                 "+".join(str(f) for f in fl)]
                for t, p, r, L, T, e, res, it, fl in zip(
                    self.times, self.position, self.rotvec, self.lengths, self.tensions,
                    self.energy, self.residual, self.iterations, self.flags)]
        io.write_csv(path, head, rows)

    def text(self) -> str:
        """A summary: frames, the platform at the start and the end, the extremes of the
        tensions, the worst residual, the frames flagged, and how the run ended."""
        n_flag = sum(1 for f in self.flags if f)
        lines = [f"{self.design.name}: simulated {io.count(len(self.times) - 1, 'step')} of "
                 f"{self.dt:g} s ({self.realtime:g} s), alpha {self.alpha:g}, "
                 f"{self.steps} RK4 steps per rod",
                 f"platform origin at t = 0: {io.vector(self.position[0] * 1e3, 3)} mm",
                 f"platform origin at t = {self.times[-1]:g} s: "
                 f"{io.vector(self.position[-1] * 1e3, 3)} mm, rotation "
                 f"{io.vector(np.degrees(self.rotvec[-1]), 3)} deg",
                 f"tensions: {self.tensions.min():.4g} .. {self.tensions.max():.4g} N",
                 f"largest scaled residual {self.residual.max():.2e}; "
                 f"{self.iterations[1:].mean() if len(self.times) > 1 else 0:.2f} Newton "
                 f"iterations per step",
                 f"frames flagged (a rod through a plate, rods in contact): {n_flag}"]
        lines.append("completed" if self.completed else f"STOPPED: {self.message}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data in the CLI's units (mm, degrees, N)."""
        return {"times_s": self.times.tolist(),
                "lengths_mm": (self.lengths * 1e3).tolist(),
                "position_mm": (self.position * 1e3).tolist(),
                "rotation_deg": np.degrees(self.rotvec).tolist(),
                "tensions_N": self.tensions.tolist(),
                "energy_J": self.energy.tolist(),
                "residual": self.residual.tolist(),
                "iterations": self.iterations.tolist(),
                "flags": [[str(f) for f in fl] for fl in self.flags],
                "completed": self.completed, "message": self.message,
                "dt_s": self.dt, "alpha": self.alpha, "steps_per_rod": self.steps}


class _Stepper:
    """The time-stepping state of one simulation: the kernels' arrays and histories."""

    def __init__(self, design: Design, L0, force0, steps: int, alpha: float, dt: float):
        announce("dynamics")
        self.d = design
        n = design.n_legs
        self.n = n
        self.N = steps
        self.P, self.leg_flags, _ = packing.packed(design)
        self.B = packing.leg_damping(design)
        self.I = packing.leg_inertia(design)
        self.coef = bdf_alpha(dt, alpha)
        self.L = np.array(L0, dtype=float)
        self.kl = float(dynamic_wavenumbers(design, self.L, dt, alpha).max())
        self.sc = packing.scales(design, self.L)
        self.usc = packing.step_unknown_scales(design, self.sc)
        self.H = np.zeros((n, kd.STAGES * steps, NZ_DYN))
        self.G = np.zeros((n, 3))
        self.ph = np.zeros(NPZ)
        self.Lh = np.zeros(n)
        sol = forward(design, self.L, force=force0[:3], moment=force0[3:], verdicts=False)
        sol.check()
        self.R_ref = np.array(sol.R)
        self.plat = packing.platform_array(design, self.R_ref)
        packing.set_platform_load(self.plat, force0[:3], force0[3:])
        z = np.zeros(6 * n + 6)
        z[:6 * n] = (np.asarray(sol._x, dtype=float) / self.usc).ravel()
        z[6 * n:6 * n + 3] = sol.position / self.sc[0]
        m = 6 * n + 6
        self.Jinv = np.zeros((m, m))
        self.have = np.zeros(1, dtype=np.int64)  # 0: Jinv must be (re)computed
        self.jacobians = 0
        self.info = np.zeros(NSINFO)
        options = (TOL, STEP_TOL, LOOSE, SLOW, MAX_ITER, self.kl > KL_CENTRAL, EPS,
                   EPS_CENTRAL, BACKTRACK)
        self.opt = packing.step_options(*options)  # the statics: no inertia
        self.Y = np.zeros((n, steps + 1, NY_DYN))  # the last step's rods (step_solve)
        self.Z = np.zeros((n, kd.STAGES * steps, NZ_DYN))
        self.g = np.zeros((n, 3))
        # the equilibrium on this grid: c0 = 0 and no history is the statics
        self.c0 = 0.0
        self.Lt = np.zeros(n)
        z, res, it, ok = self.newton(z)
        if not ok:
            raise RuntimeError(f"the initial equilibrium did not converge on the dynamics' "
                               f"grid (residual {res:.2e} after {it} iterations)")
        self.z = z
        self.zq = np.zeros(NPZ)
        kd.platform_state(z[6 * n:], self.plat, self.ph, 0.0, self.sc, self.zq)
        # at rest before t = 0: y(-1) = y(0), y_t(0) = 0, so the history is h = -c0 y
        self.c0 = c0 = self.coef[0]
        self.opt = packing.step_options(*options, weights=residual_weights(design, c0,
                                                                           self.sc))
        self.have[0] = 0  # the statics' Jacobian: the first step makes its own
        self.coef_a = np.asarray(self.coef)
        self.A = np.zeros_like(self.Z)
        self.Zc = self.Z.copy()
        self.G = -c0 * self.g
        self.gprev = self.g.copy()
        self.ph = -c0 * self.zq
        self.zqprev = self.zq.copy()
        self.Lh = -c0 * self.L
        self.L_prev = self.L.copy()
        kd.next_histories(self.coef_a, self.Z, -c0 * self.Z, self.Zc, self.A, self.g,
                          self.G, self.gprev, self.zq, self.ph, self.zqprev, self.L,
                          self.Lh, self.L_prev)
        self.Zp = np.zeros_like(self.Z)
        self.past = [z.copy()]
        self.first = (z.copy(), res, it)

    def newton(self, z):
        """Quasi-Newton from z (kernels.dynamics.step_solve: the kept inverse Jacobian
        with Broyden updates, refreshed by differences when a step contracts by less
        than SLOW): (z, largest scaled residual, iterations, converged)."""
        z = z.copy()
        kd.step_solve(self.P, self.leg_flags, self.B, self.I, self.L, self.Lt, self.G, self.H,
                      self.plat, self.ph, self.c0, self.sc, self.N, z, self.Jinv, self.have,
                      self.opt, self.info, self.Y, self.Z, self.g)
        self.jacobians += int(self.info[SI_JAC])
        return z, float(self.info[SI_RES]), int(self.info[SI_ITER]), self.info[SI_OK] == 1.0

    def step(self, L_new, wrench, restart=False):
        """Advance one time step to lengths L_new (m) and platform load wrench (6,): returns
        (z, residual, iterations, converged). restart: the inputs turn a corner at the
        last step, so the start is extrapolated from it alone."""
        n = self.n
        c0 = self.c0
        # the rods' last stage values and their history, carried to the new grid
        kd.carry_histories(self.P, self.Zc, self.A, self.L_prev, L_new, self.Zp, self.H)
        self.L = np.array(L_new, dtype=float)
        self.Lt = c0 * self.L + self.Lh
        packing.set_platform_load(self.plat, wrench[:3], wrench[3:])
        p = self.past[-1:] if restart else self.past
        # the polynomial through the last order + 1 steps, one step on (equal steps):
        # z0 = sum_j (-1)^(j+1) C(order + 1, j) z(i - j)
        order = min(len(p) - 1, PREDICT)
        z0 = np.zeros_like(p[-1])
        for j in range(1, order + 2):
            z0 += (-1.0) ** (j + 1) * math.comb(order + 1, j) * p[-j]
        z, res, it, ok = self.newton(z0)
        if not ok:  # again from the last step's solution, on a fresh Jacobian
            self.have[0] = 0
            z, res2, it2, ok = self.newton(p[-1])
            it += it2
            if not ok:
                return z, min(res, res2), it, False
            res = res2
            p = []  # the extrapolation failed here: it starts again from this step
        self.z = z
        self.past = (p + [z])[-(PREDICT + 1):]
        kd.platform_state(z[6 * n:], self.plat, self.ph, c0, self.sc, self.zq)
        # the histories for the next step; Zp then holds this step's stage values
        kd.next_histories(self.coef_a, self.Z, self.H, self.Zp, self.A, self.g, self.G,
                          self.gprev, self.zq, self.ph, self.zqprev, self.L, self.Lh,
                          self.L_prev)
        self.Zc, self.Zp = self.Zp, self.Zc
        return z, res, it, True

    def poses(self, zs):
        """(position (k, 3) m, R (k, 3, 3), rotation vector (k, 3) rad) of the platform
        for k steps' unknowns zs (k, 6 n + 6)."""
        k = zs.shape[0]
        pos, R, rv = np.zeros((k, 3)), np.zeros((k, 3, 3)), np.zeros((k, 3))
        kd.platform_poses(np.ascontiguousarray(zs[:, 6 * self.n:]), self.plat, self.sc,
                          pos, R, rv)
        return pos, R, rv

    def energy(self) -> float:
        return float(kd.energy(self.P, self.I, self.L, self.Y, self.Z, self.zq, self.plat))


def _series(f, times, n, name) -> np.ndarray:
    """(k, n) values of an input at the times (k,) s: a :class:`Table` sampled, a
    function of time called at each, or n constants repeated; each row finite."""
    if isinstance(f, Table):
        v = f.sample(times)
    elif callable(f):
        rows = [np.asarray(f(t), dtype=float).reshape(-1) for t in times]
        for t, row in zip(times, rows):
            if row.shape != (n,):
                raise ValueError(f"{name} at t = {t:g} s: expected {n} values, got "
                                 f"{row!r}")
        v = np.array(rows)
    else:
        a = np.asarray(f, dtype=float).reshape(-1)
        if a.shape != (n,):
            raise ValueError(f"{name}: expected {n} values or a function of time, got "
                             f"shape {a.shape}")
        v = np.repeat(a[None, :], len(times), axis=0)
    if v.shape[1] != n:
        raise ValueError(f"{name}: expected {n} values a row, got {v.shape[1]}")
    bad = np.flatnonzero(~np.all(np.isfinite(v), axis=1))
    if bad.size:
        raise ValueError(f"{name} at t = {times[bad[0]]:g} s: expected {n} finite values, "
                         f"got {v[bad[0]]!r}")
    return v


def _corners(V) -> np.ndarray:
    """(k,) bool: True at step i when the input rows V (k, m) turn a corner at step i - 1:
    there, their largest second difference is above 1e-12 and KINK times both its
    neighbours' (a rate that jumps, as at a row of a piecewise-linear Table)."""
    out = np.zeros(len(V), dtype=bool)
    if len(V) >= 3:
        d2 = np.abs(np.diff(V, n=2, axis=0)).max(axis=1)
        near = np.maximum(np.r_[0.0, d2[:-1]], np.r_[d2[1:], 0.0])
        out[2:] = (d2 > KINK * near) & (d2 > 1e-12)
    return out


def simulate(design: Design, lengths, dt: float, duration: float | None = None, *,
             load=None, alpha: float = DEFAULT_ALPHA, steps: int | None = None,
             progress=None) -> Simulation:
    """Simulate the robot from rest at its static equilibrium at t = 0.

    lengths : the leg lengths (m) as a function of time t (s) returning (n,), a
        :class:`Table` (then ``duration`` defaults to its end) or (n,) constants.
    dt : time step (s). duration : simulated time (s), rounded to whole steps; at most
        :data:`pcm.model.limits.MAX_FRAMES` steps (a ParameterError ``duration`` above).
    load : the applied platform load [fx, fy, fz (N), mx, my, mz (N m)] at the platform
        origin, base frame: a function of time, a Table or 6 constants (default zero).
    alpha : BDF-alpha parameter in [-0.5, 0] (-0.5: no numerical damping).
    steps : RK4 steps per rod (even, >= 2); default :func:`grid_steps` at the first
        lengths.
    progress : a callback progress(done, total) (see pcm.io.progress).

    Needs every rod's density (inertia); viscosity (damping) is optional. A step that
    does not converge ends the simulation: the result then has ``completed`` False and
    a message with the time and residual, and keeps the frames before it. Raises
    ConvergenceError when the initial static equilibrium cannot be solved.
    """
    n = design.n_legs
    for i, leg in enumerate(design.legs):
        if not leg.rod.density > 0.0:
            raise ValueError(f"leg {i + 1}: a simulation needs the rod's density "
                             f"(density_kg_m3 > 0)")
    bdf_alpha(dt, alpha)  # validates dt and alpha
    if duration is None:
        if not isinstance(lengths, Table):
            raise ValueError("duration: give it (s) unless the lengths are a Table")
        duration = lengths.end
    if not (np.isfinite(duration) and duration >= 0.0):
        raise ValueError(f"duration: must be >= 0 s, got {duration!r}")
    count = check_frames(dt, duration)       # before the frames are allocated
    times = np.arange(count + 1) * dt
    # every input at every step first: a bad value is reported before any work
    Ls = _series(lengths, times, n, "lengths")
    Fs = _series(np.zeros(6) if load is None else load, times, 6, "load")
    steps = grid_steps(design, Ls[0], dt, alpha) if steps is None else int(steps)
    check_steps(steps, even=True)
    corner = _corners(Ls) | _corners(Fs)
    st = _Stepper(design, Ls[0], Fs[0], steps, alpha, dt)
    frames = []
    completed, message = True, ""

    def keep(t, res, it):
        # what each step leaves; poses, tensions and flags are computed for all at the end
        frames.append((t, st.L.copy(), st.z.copy(), st.zq.copy(), st.Y[:, 0].copy(),
                       packing.rod_points(st.Y).copy(), st.energy(), res, it))

    keep(0.0, *st.first[1:])
    for i in range(1, count + 1):
        t = times[i]
        z, res, it, ok = st.step(Ls[i], Fs[i], corner[i])
        if not ok:
            completed = False
            kl = float(dynamic_wavenumbers(design, st.L, dt, alpha).max())
            hint = (f"; k L = {kl:.1f} > {KL_HARD:g}: a time step this short makes the "
                    f"step's shooting ill-conditioned for these rods, try a longer dt"
                    if kl > KL_HARD else "")
            message = (f"the time step to t = {t:.6g} s did not converge: residual "
                       f"measure {res:.2e} after {it} Newton iterations (tolerance "
                       f"{TOL:g}); {len(frames)} frames kept, up to t = {t - dt:.6g} s"
                       + hint)
            break
        keep(t, res, it)
        if progress is not None:
            progress(i, count)
    t, L, z, zq, base, rods, energy, res, it = (np.array(c) for c in zip(*frames))
    pos, R, rv = st.poses(z)
    _, V, _, Om = packing.platform_motion(zq)
    return Simulation(design=design, dt=float(dt), alpha=float(alpha), steps=steps,
                      times=t, lengths=L, position=pos, rotvec=rv,
                      velocity=V, angular_velocity=Om,
                      tensions=packing.step_tensions(base), energy=energy, residual=res,
                      iterations=it, rods=rods, flags=frames_flags(design, rods, pos, R),
                      jacobian_evaluations=st.jacobians, completed=completed,
                      message=message)
