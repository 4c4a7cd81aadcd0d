"""Independent reference solver for the 6-leg parallel continuum manipulator.

Cosserat-rod shooting method of Bryson & Rucker (ICRA 2014, Sec. III),
implemented with plain numpy + scipy only (no numba, nothing from `pcm`).

Implementation choices (deliberately simple / different from a fast engine):
  * each rod is integrated on a normalised arc length sigma = s / L in [0, 1]
    (so the rod length is just a multiplier of the right-hand side);
  * state per rod = [p (3), R (9, row-major), n (3), m (3)] = 18 numbers,
    R is *not* re-orthonormalised (DOP853 at rtol=1e-12 keeps it orthogonal
    to ~1e-12);
  * several rods are stacked into one vectorised ODE and integrated by a
    single scipy.integrate.solve_ivp(DOP853) call;
  * the boundary-value problem is solved with scipy.optimize.least_squares
    (method='lm', MINPACK) on scaled unknowns / residuals, with a
    finite-difference Jacobian that exploits the leg structure (a leg's
    unknowns only change that leg's tip state): the 6 nominal rods and all
    forward-difference perturbed rods are integrated together in ONE
    solve_ivp call, so all of them share the same adaptive step sequence.

Units: SI in and out (m, N, N m, rad, kg, m/s^2).
"""
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

# --------------------------------------------------------------------------
# prototype geometry and material (SI)
# --------------------------------------------------------------------------
WIRE_DIAMETER = 1.3e-3
YOUNG = 207e9
POISSON = 0.305
SHEAR = YOUNG / (2.0 * (1.0 + POISSON))
RADIUS_RING = 87e-3
BASE_ANGLES_DEG = np.array([-10.0, 10.0, 110.0, 130.0, 230.0, 250.0])
PLAT_ANGLES_DEG = np.array([-50.0, 50.0, 70.0, 170.0, 190.0, 290.0])


def ring_points(radius, angles_deg):
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)])


BASE_POINTS = ring_points(RADIUS_RING, BASE_ANGLES_DEG)      # b_i, global frame
PLATFORM_POINTS = ring_points(RADIUS_RING, PLAT_ANGLES_DEG)  # r_i, platform frame

# solver settings
RTOL = 1e-12
ATOL = 1e-14
FD_STEP = 1e-7          # forward-difference step on the scaled unknowns
RES_TOL = 1e-11         # required norm of the scaled residual vector
L_SCALE = 0.4           # length scale [m] used for scaling


MAX_RHS_EVALS = 20000  # a smooth rod needs ~200; far more means the iterate diverged


class NotConverged(RuntimeError):
    pass


class _Diverged(NotConverged):
    pass


# --------------------------------------------------------------------------
# SO(3) helpers
# --------------------------------------------------------------------------
def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def expm_so3(theta):
    """Rodrigues: exp(hat(theta)) for a rotation vector theta."""
    theta = np.asarray(theta, dtype=float)
    a = np.linalg.norm(theta)
    K = hat(theta)
    if a < 1e-6:
        A = 1.0 - a * a / 6.0 + a ** 4 / 120.0
        B = 0.5 - a * a / 24.0 + a ** 4 / 720.0
    else:
        A = np.sin(a) / a
        B = (1.0 - np.cos(a)) / (a * a)
    return np.eye(3) + A * K + B * (K @ K)


def logm_so3(R):
    """vee(log(R)) for R in SO(3) (principal branch, angle in [0, pi])."""
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # sin(a) * axis
    s = np.linalg.norm(w)
    c = 0.5 * (np.trace(R) - 1.0)
    a = np.arctan2(s, c)
    if a < 1e-5:
        # a / sin(a) = 1 + a^2/6 + 7 a^4/360
        return w * (1.0 + a * a / 6.0 + 7.0 * a ** 4 / 360.0)
    if a < np.pi - 1e-4:
        return w * (a / np.sin(a))
    # near pi: axis from the symmetric part  R = 2 k k^T - I  (+ small skew)
    S = 0.5 * (R + R.T)                          # = c I + (1 - c) k k^T
    B = (S - c * np.eye(3)) / (1.0 - c)          # = k k^T
    i = int(np.argmax(np.diag(B)))
    k = B[:, i] / np.sqrt(max(B[i, i], 1e-300))
    if np.dot(k, w) < 0.0:
        k = -k
    return a * k / np.linalg.norm(k)


def rot_z(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------
# Rod model
# --------------------------------------------------------------------------
class Rod:
    def __init__(self, diameter=WIRE_DIAMETER, E=YOUNG, G=SHEAR):
        r = 0.5 * diameter
        self.A = np.pi * r ** 2
        self.I = np.pi * r ** 4 / 4.0
        self.J = 2.0 * self.I
        self.Kse = np.array([G * self.A, G * self.A, E * self.A])
        self.Kbt = np.array([E * self.I, E * self.I, G * self.J])
        self.EI = E * self.I


def _rhs_factory(lengths, rod, f_dist):
    """Vectorised Cosserat RHS on normalised arc length for len(lengths) rods."""
    Lcol = np.asarray(lengths, dtype=float)[:, None]
    N = Lcol.shape[0]
    kse_inv = 1.0 / rod.Kse
    kbt_inv = 1.0 / rod.Kbt
    e3 = np.array([0.0, 0.0, 1.0])
    n_dot = -np.broadcast_to(f_dist, (N, 3)) * Lcol   # n' = -f (times L)

    count = [0]

    def rhs(_t, y):
        count[0] += 1
        if count[0] > MAX_RHS_EVALS:
            raise _Diverged('rod integration needed more than %d RHS evaluations '
                            '(iterate has diverged to a wildly deformed state)' % MAX_RHS_EVALS)
        Y = y.reshape(N, 18)
        R = Y[:, 3:12].reshape(N, 3, 3)
        n = Y[:, 12:15]
        m = Y[:, 15:18]
        v = kse_inv * np.einsum('kji,kj->ki', R, n) + e3   # Kse^-1 R^T n + v*
        u = kbt_inv * np.einsum('kji,kj->ki', R, m)        # Kbt^-1 R^T m + u*
        p_s = np.einsum('kij,kj->ki', R, v)
        # R' = R hat(u), build hat(u) for every rod
        Uh = np.zeros((N, 3, 3))
        Uh[:, 0, 1] = -u[:, 2]; Uh[:, 0, 2] = u[:, 1]
        Uh[:, 1, 0] = u[:, 2];  Uh[:, 1, 2] = -u[:, 0]
        Uh[:, 2, 0] = -u[:, 1]; Uh[:, 2, 1] = u[:, 0]
        R_s = np.matmul(R, Uh)
        m_s = -np.cross(p_s, n)                            # l = 0
        out = np.empty((N, 18))
        out[:, 0:3] = p_s * Lcol
        out[:, 3:12] = R_s.reshape(N, 9) * Lcol
        out[:, 12:15] = n_dot
        out[:, 15:18] = m_s * Lcol
        return out.ravel()

    return rhs


def integrate_rods(y0s, lengths, rod, f_dist):
    """Integrate a stack of rods (y0s: (N,18)) from sigma=0 to 1; return tip states (N,18)."""
    y0s = np.atleast_2d(y0s)
    rhs = _rhs_factory(lengths, rod, f_dist)
    if not np.all(np.isfinite(y0s)):
        raise _Diverged('non-finite initial state')
    sol = solve_ivp(rhs, (0.0, 1.0), y0s.ravel(), method='DOP853', rtol=RTOL, atol=ATOL,
                    t_eval=[1.0])
    if not sol.success:
        raise _Diverged('solve_ivp failed: ' + sol.message)
    return sol.y[:, -1].reshape(y0s.shape[0], 18)


def base_state(b, n0, mx, my, theta):
    y = np.empty(18)
    y[0:3] = b
    y[3:12] = rot_z(theta).ravel()
    y[12:15] = n0
    y[15:18] = (mx, my, 0.0)           # torsional base moment m_z(0) = 0
    return y


# --------------------------------------------------------------------------
# Shooting problem (shared FK / IK machinery)
# --------------------------------------------------------------------------
class _Problem:
    """Unknown vector (scaled), per leg i (block of size k = 6 for FK, 7 for IK):
         [n0x, n0y, n0z] / F_s, [m0x, m0y] / M_s, theta_i  (rad)  [, L_i / L_s]
       with F_s = EI / L_s^2, M_s = EI / L_s, L_s = 0.4 m.
    """

    def __init__(self, mode, lengths, p_d, R_d, F, M, gravity, density, platform_mass,
                 base_points, platform_points, rod):
        self.mode = mode
        self.rod = rod
        self.b = np.asarray(base_points, dtype=float)
        self.r = np.asarray(platform_points, dtype=float)
        self.nlegs = self.b.shape[0]
        self.k = 6 if mode == 'fk' else 7
        self.lengths = None if lengths is None else np.asarray(lengths, dtype=float)
        self.p_d = None if p_d is None else np.asarray(p_d, dtype=float)
        self.R_d = None if R_d is None else np.asarray(R_d, dtype=float)
        g = np.asarray(gravity, dtype=float)
        self.F = np.asarray(F, dtype=float)
        self.M = np.asarray(M, dtype=float)
        self.W = platform_mass * g
        self.f_dist = density * rod.A * g
        self.Ls = L_SCALE
        self.Fs = rod.EI / L_SCALE ** 2
        self.Ms = rod.EI / L_SCALE

    # -- unpacking ---------------------------------------------------------
    def leg_inputs(self, x):
        X = x.reshape(self.nlegs, self.k)
        n0 = X[:, 0:3] * self.Fs
        m0 = X[:, 3:5] * self.Ms
        th = X[:, 5]
        L = self.lengths if self.mode == 'fk' else X[:, 6] * self.Ls
        return n0, m0, th, L

    def _y0_and_L(self, xleg, i):
        n0 = xleg[0:3] * self.Fs
        m0 = xleg[3:5] * self.Ms
        L = self.lengths[i] if self.mode == 'fk' else xleg[6] * self.Ls
        return base_state(self.b[i], n0, m0[0], m0[1], xleg[5]), L

    def tips(self, x):
        X = x.reshape(self.nlegs, self.k)
        y0s, Ls = zip(*(self._y0_and_L(X[i], i) for i in range(self.nlegs)))
        return integrate_rods(np.array(y0s), np.array(Ls), self.rod, self.f_dist)

    # -- boundary residual from the tip states -----------------------------
    def residual_from_tips(self, T):
        p = T[:, 0:3]
        R = T[:, 3:12].reshape(-1, 3, 3)
        n = T[:, 12:15]
        m = T[:, 15:18]
        if self.mode == 'fk':
            Rp = R[0]
            pc = p[0] - Rp @ self.r[0]
        else:
            Rp = self.R_d
            pc = self.p_d
        load = self.F + self.W
        res = [(n.sum(axis=0) - load) / self.Fs,
               (np.cross(p, n).sum(axis=0) + m.sum(axis=0) - np.cross(pc, load) - self.M) / self.Ms]
        if self.mode == 'fk':
            for i in range(1, self.nlegs):
                res.append(logm_so3(R[i].T @ R[0]))
                res.append((p[0] - p[i] - R[0] @ (self.r[0] - self.r[i])) / self.Ls)
        else:
            for i in range(self.nlegs):
                res.append(logm_so3(R[i].T @ self.R_d))
                res.append((self.p_d + self.R_d @ self.r[i] - p[i]) / self.Ls)
        return np.concatenate(res)

    def residual(self, x):
        return self.residual_from_tips(self.tips(x))

    def jacobian(self, x):
        """Forward differences; all nominal + perturbed rods in one solve_ivp call."""
        X = x.reshape(self.nlegs, self.k)
        y0s, Ls, owner = [], [], []
        for i in range(self.nlegs):
            y0, L = self._y0_and_L(X[i], i)
            y0s.append(y0); Ls.append(L); owner.append((i, -1))
            for j in range(self.k):
                xp = X[i].copy()
                xp[j] += FD_STEP
                y0, L = self._y0_and_L(xp, i)
                y0s.append(y0); Ls.append(L); owner.append((i, j))
        T_all = integrate_rods(np.array(y0s), np.array(Ls), self.rod, self.f_dist)
        nominal = np.array([T_all[q] for q, (i, j) in enumerate(owner) if j == -1])
        r0 = self.residual_from_tips(nominal)
        Jac = np.empty((r0.size, x.size))
        for q, (i, j) in enumerate(owner):
            if j == -1:
                continue
            T = nominal.copy()
            T[i] = T_all[q]
            Jac[:, i * self.k + j] = (self.residual_from_tips(T) - r0) / FD_STEP
        return Jac

    def solve(self, x0, max_nfev=100):
        try:
            sol = least_squares(self.residual, x0, jac=self.jacobian, method='lm',
                                xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=max_nfev)
            x = sol.x
            r = self.residual(x)
        except _Diverged as e:
            raise NotConverged(f'{self.mode.upper()} shooting diverged: {e}') from None
        # a couple of plain Newton polishing steps (MINPACK may stop on ftol first)
        for _ in range(4):
            if np.linalg.norm(r) < 0.1 * RES_TOL:
                break
            try:
                xn = x + np.linalg.solve(self.jacobian(x), -r)
                rn = self.residual(xn)
            except (_Diverged, np.linalg.LinAlgError):
                break
            if np.linalg.norm(rn) >= np.linalg.norm(r):
                break
            x, r = xn, rn
        rn = float(np.linalg.norm(r))
        if not np.isfinite(rn) or rn > RES_TOL:
            raise NotConverged(f'{self.mode.upper()} shooting did not converge: '
                               f'scaled residual norm = {rn:.3e} (tol {RES_TOL:.0e}), '
                               f'least_squares status {sol.status}: {sol.message}')
        return x, rn

    def pack_guess(self, guess, default_lengths=None):
        X = np.zeros((self.nlegs, self.k))
        if guess is None:
            if self.mode == 'ik':
                X[:, 6] = default_lengths / self.Ls
                # straight legs need R_i(L) = R_d: twist the base by the yaw of R_d
                X[:, 5] = np.arctan2(self.R_d[1, 0], self.R_d[0, 0])
            return X.ravel()
        if isinstance(guess, dict):
            X[:, 0:3] = np.asarray(guess['n0']) / self.Fs
            X[:, 3:5] = np.asarray(guess['m0'])[:, 0:2] / self.Ms
            X[:, 5] = np.asarray(guess['theta'])
            if self.mode == 'ik':
                X[:, 6] = np.asarray(guess['lengths']) / self.Ls
            return X.ravel()
        return np.asarray(guess, dtype=float).ravel().copy()

    def outputs(self, x):
        n0, m0xy, th, L = self.leg_inputs(x)
        m0 = np.column_stack([m0xy, np.zeros(self.nlegs)])
        return dict(lengths=np.array(L, dtype=float), n0=n0, m0=m0, theta=th.copy(),
                    tensions=n0[:, 2].copy(), x=x.copy())


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def inverse(p_d, R_d, F=np.zeros(3), M=np.zeros(3), gravity=np.zeros(3), density=0.0,
            platform_mass=0.0, guess=None, base_points=BASE_POINTS,
            platform_points=PLATFORM_POINTS, rod=None):
    """Inverse kinematics: platform centroid p_d [m] and orientation R_d given.

    Returns dict(lengths (6), n0 (6x3) [N], m0 (6x3) [N m], theta (6) [rad],
    tensions (6) [N], residual_norm, x). `guess` may be a previous result dict.
    Cold start (guess=None): n0 = 0, m0 = 0, L_i = |p_d + R_d r_i - b_i|,
    theta_i = yaw of R_d. Raises NotConverged if the scaled residual norm
    exceeds RES_TOL. A converged answer can still be a far-away branch
    (e.g. looped legs) -- check the lengths if you use a cold start.
    """
    rod = rod or Rod()
    prob = _Problem('ik', None, p_d, R_d, F, M, gravity, density, platform_mass,
                    base_points, platform_points, rod)
    tips_target = prob.p_d + prob.r @ prob.R_d.T
    L0 = np.linalg.norm(tips_target - prob.b, axis=1)
    x, rn = prob.solve(prob.pack_guess(guess, L0))
    out = prob.outputs(x)
    out['residual_norm'] = rn
    return out


def forward(lengths, F=np.zeros(3), M=np.zeros(3), gravity=np.zeros(3), density=0.0,
            platform_mass=0.0, guess=None, base_points=BASE_POINTS,
            platform_points=PLATFORM_POINTS, rod=None):
    """Forward kinematics: leg lengths [m] given.

    Returns dict(p_c [m], R (3x3), rotvec (3) [rad], n0, m0, theta, tensions,
    lengths, residual_norm, x). `guess` may be a previous result dict.
    Cold start (guess=None): n0 = 0, m0 = 0, theta = 0 (straight legs).
    """
    rod = rod or Rod()
    prob = _Problem('fk', lengths, None, None, F, M, gravity, density, platform_mass,
                    base_points, platform_points, rod)
    x, rn = prob.solve(prob.pack_guess(guess))
    out = prob.outputs(x)
    T = prob.tips(x)
    R1 = T[0, 3:12].reshape(3, 3)
    out['p_c'] = T[0, 0:3] - R1 @ prob.r[0]
    out['R'] = R1
    out['rotvec'] = logm_so3(R1)
    out['residual_norm'] = rn
    return out
