"""Generate reference_prototype.json with the independent scipy shooting solver.

Run:  /work/venv/bin/python make_reference.py
"""
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import scipy_shooting as S  # noqa: E402

MM = 1e3
ZERO = np.zeros(3)
SEED = 20140531
N_RANDOM = 19          # random poses wanted (besides the neutral one)
MAX_DRAWS = 40         # give up drawing after this many

TABLE_I = [
    [406, 406, 406, 406, 406, 406], [386, 406, 386, 406, 386, 406],
    [426, 406, 426, 406, 426, 406], [406, 406, 426, 406, 406, 426],
    [406, 406, 386, 406, 406, 386], [406, 406, 366, 406, 406, 366],
    [406, 406, 406, 386, 386, 406], [406, 406, 406, 366, 366, 406],
    [406, 406, 406, 426, 426, 406], [406, 406, 406, 446, 446, 406],
    [426, 426, 406, 386, 386, 406], [446, 446, 406, 366, 366, 406],
    [386, 386, 406, 426, 426, 406], [366, 366, 406, 446, 446, 406],
]

METHOD = (
    "Independent Cosserat-rod shooting (Bryson & Rucker ICRA 2014, Sec. III), numpy+scipy only. "
    "Each rod integrated on normalised arc length s/L in [0,1] with scipy.integrate.solve_ivp "
    "(DOP853, rtol=1e-12, atol=1e-14), state [p, R (9 entries, not re-orthonormalised), n, m], "
    "v = Kse^-1 R^T n + e3, u = Kbt^-1 R^T m; base p=b_i, R=Rz(theta_i), m_z(0)=0. "
    "Boundary conditions solved with scipy.optimize.least_squares(method='lm', xtol=ftol=gtol=1e-15) "
    "plus up to 4 Newton polishing steps, forward-difference Jacobian (step 1e-7 on scaled unknowns; "
    "all nominal and perturbed rods integrated in one solve_ivp call). Unknowns scaled by "
    "F_s = EI/L_s^2 (forces), M_s = EI/L_s (moments), L_s = 0.4 m (lengths); residuals scaled the "
    "same way (positions / L_s, orientation errors vee(log(.)) in rad). Convergence required: "
    "2-norm of the scaled residual <= 1e-11 (i.e. positions better than ~4e-12 m). "
    "FK cold start: n0=0, m0=0, theta=0; IK cold start: n0=0, m0=0, L_i = |p_d + R_d r_i - b_i|, theta_i = yaw of R_d (atan2(R21, R11)). A converged solution is accepted only if plausible (IK: |L_i/straight-line - 1| <= 0.15; FK: platform above base, rotation < 90 deg); otherwise, or on non-convergence, continuation (5/10/20/40 equal steps) from a converged neighbouring solution (IK: neutral pose, or the unloaded solution at the same pose for loaded cases; FK: the unloaded solution at the same lengths, or Table I config 1) is used (the 'start' key of each case says which). "
    "Random IK poses: numpy default_rng(seed) uniform draws (x, y in [-40, 40] mm, z in [360, 460] mm, "
    "rotation-vector rx, ry in [-15, 15] deg, rz in [-30, 30] deg, drawn in that order); draws whose IK "
    "fails are listed under 'failures' and further poses are drawn until 19 random poses converged. "
    "residual_norm below is that scaled (dimensionless) 2-norm. Rotations are rotation vectors "
    "(R = exp(hat(rotation))). Rod: music wire d=1.3 mm, E=207 GPa, nu=0.305, G=E/(2(1+nu)), J=2I."
)


def rotvec_to_R(rv):
    return S.expm_so3(np.asarray(rv, dtype=float))


def lerp(a, b, t):
    return (1.0 - t) * np.asarray(a, dtype=float) + t * np.asarray(b, dtype=float)


def check_ik(sol, p, rv):
    """Reject converged-but-implausible branches (e.g. looped legs)."""
    R = rotvec_to_R(rv)
    Ls = np.linalg.norm(p + S.PLATFORM_POINTS @ R.T - S.BASE_POINTS, axis=1)
    dev = np.max(np.abs(sol['lengths'] / Ls - 1.0))
    if dev > 0.15 or np.max(np.abs(sol['theta'])) > np.pi:
        raise S.NotConverged(f'converged to an implausible branch: lengths {sol["lengths"] * MM} mm '
                             f'(straight-line {Ls * MM} mm)')
    return sol


def check_fk(sol):
    ang = np.degrees(np.linalg.norm(sol['rotvec']))
    if sol['p_c'][2] <= 0.0 or ang > 90.0 or np.max(np.abs(sol['theta'])) > np.pi:
        raise S.NotConverged(f'converged to an implausible branch: p_c {sol["p_c"] * MM} mm, '
                             f'rotation angle {ang:.1f} deg')
    return sol


def solve_ik(p, rv, F=ZERO, M=ZERO, g=ZERO, rho=0.0, mp=0.0, anchor=None, steps=(5, 10, 20, 40)):
    """Cold start; if that fails, continuation from `anchor` (p, rv, F, M, g, rho, mp, sol)."""
    try:
        return check_ik(S.inverse(p, rotvec_to_R(rv), F, M, g, rho, mp), p, rv), 'cold start'
    except S.NotConverged as e:
        print('   IK cold start failed:', e)
        if anchor is None:
            raise
    a_p, a_rv, a_F, a_M, a_g, a_rho, a_mp, sol = anchor
    for nsteps in steps:
        try:
            s = sol
            for k in range(1, nsteps + 1):
                t = k / nsteps
                s = S.inverse(lerp(a_p, p, t), rotvec_to_R(lerp(a_rv, rv, t)), lerp(a_F, F, t),
                              lerp(a_M, M, t), lerp(a_g, g, t), lerp(a_rho, rho, t),
                              lerp(a_mp, mp, t), guess=s)
            return check_ik(s, p, rv), f'continuation from neighbouring solution in {nsteps} steps'
        except S.NotConverged as e:
            print(f'   IK continuation ({nsteps} steps) failed:', e)
    raise S.NotConverged('IK failed with cold start and continuation')


def solve_fk(L, F=ZERO, M=ZERO, g=ZERO, rho=0.0, mp=0.0, anchor=None):
    try:
        return check_fk(S.forward(L, F, M, g, rho, mp)), 'cold start'
    except S.NotConverged as e:
        print('   FK cold start failed:', e)
        if anchor is None:
            raise
    a_L, a_F, a_M, a_g, a_rho, a_mp, sol = anchor
    for nsteps in (5, 10, 20, 40):
        try:
            s = sol
            for k in range(1, nsteps + 1):
                t = k / nsteps
                s = S.forward(lerp(a_L, L, t), lerp(a_F, F, t), lerp(a_M, M, t), lerp(a_g, g, t),
                              lerp(a_rho, rho, t), lerp(a_mp, mp, t), guess=s)
            return check_fk(s), f'continuation from neighbouring solution in {nsteps} steps'
        except S.NotConverged as e:
            print(f'   FK continuation ({nsteps} steps) failed:', e)
    raise S.NotConverged('FK failed with cold start and continuation')


def load_inputs(F, M, g, rho, mp):
    return dict(force_N=list(map(float, F)), moment_Nmm=list(map(float, np.asarray(M) * MM)),
                gravity_m_s2=list(map(float, g)), density_kg_m3=float(rho),
                platform_mass_kg=float(mp))


def leg_outputs(sol):
    return dict(tensions_N=sol['tensions'].tolist(),
                base_force_N=sol['n0'].tolist(),
                base_moment_Nmm=(sol['m0'] * MM).tolist(),
                base_twist_deg=np.degrees(sol['theta']).tolist(),
                residual_norm=float(sol['residual_norm']))


def ik_record(name, p, rv, loads, sol, how, secs):
    rec = dict(name=name, kind='inverse', position_mm=(np.asarray(p) * MM).tolist(),
               rotation_deg=np.degrees(rv).tolist(), **load_inputs(*loads),
               lengths_mm=(sol['lengths'] * MM).tolist(), **leg_outputs(sol),
               start=how, solve_time_s=round(secs, 3))
    return rec


def fk_record(name, L, loads, sol, how, secs):
    rec = dict(name=name, kind='forward', lengths_mm=(np.asarray(L) * MM).tolist(),
               **load_inputs(*loads),
               position_mm=(sol['p_c'] * MM).tolist(),
               rotation_deg=np.degrees(sol['rotvec']).tolist(),
               rotation_matrix=sol['R'].tolist(), **leg_outputs(sol),
               start=how, solve_time_s=round(secs, 3))
    return rec


def pose_error(p, rv, fk):
    dp = np.linalg.norm(fk['p_c'] - p) * MM
    dr = np.degrees(np.linalg.norm(S.logm_so3(rotvec_to_R(rv).T @ fk['R'])))
    return dp, dr


def main():
    t_start = time.time()
    out = dict(method=METHOD,
               units='positions/lengths mm, rotations deg (rotation vectors), forces N, moments N*mm, '
                     'gravity m/s^2, density kg/m^3, mass kg; base_force_N / base_moment_Nmm are '
                     'n_i(0), m_i(0) in the global frame; tensions_N = n_i(0).e_z (positive = tension); '
                     'base_twist_deg = theta_i with R_i(0) = Rz(theta_i)',
               geometry=dict(base_points_mm=(S.BASE_POINTS * MM).tolist(),
                             platform_points_mm=(S.PLATFORM_POINTS * MM).tolist(),
                             base_angles_deg=S.BASE_ANGLES_DEG.tolist(),
                             platform_angles_deg=S.PLAT_ANGLES_DEG.tolist(),
                             ring_radius_mm=S.RADIUS_RING * MM,
                             wire_diameter_mm=S.WIRE_DIAMETER * MM,
                             young_modulus_Pa=S.YOUNG, poisson=S.POISSON, shear_modulus_Pa=S.SHEAR),
               seed=SEED)
    no_load = (ZERO, ZERO, ZERO, 0.0, 0.0)
    consistency = []
    failures = []

    # ---------------- IK: neutral + random poses ----------------
    print('IK poses')
    rng = np.random.default_rng(SEED)

    def draw():
        p = np.array([rng.uniform(-40, 40), rng.uniform(-40, 40), rng.uniform(360, 460)]) / MM
        rv = np.radians([rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(-30, 30)])
        return p, rv

    p_neutral = np.array([0.0, 0.0, 0.4])
    ik_cases = []
    neutral = None
    k = 0
    n_random_ok = 0
    while n_random_ok < N_RANDOM and k <= MAX_DRAWS:
        p, rv = (p_neutral, np.zeros(3)) if k == 0 else draw()
        t0 = time.time()
        anchor = None if neutral is None else (p_neutral, np.zeros(3), *no_load, neutral)
        try:
            sol, how = solve_ik(p, rv, anchor=anchor, steps=(5, 20))
        except S.NotConverged as e:
            failures.append(f'IK random draw {k} (position_mm {np.round(p * MM, 4).tolist()}, '
                            f'rotation_deg {np.round(np.degrees(rv), 4).tolist()}): {e}')
            print('  FAILED draw', k, e)
            k += 1
            continue
        secs = time.time() - t0
        if k == 0:
            neutral = sol
            name = 'neutral'
        else:
            n_random_ok += 1
            name = f'random_draw_{k:02d}'
        rec = ik_record(name, p, rv, no_load, sol, how, secs)
        rec['draw_index'] = k
        ik_cases.append(rec)
        # round trip: FK of the IK lengths
        fk, how_fk = solve_fk(sol['lengths'])
        dp, dr = pose_error(p, rv, fk)
        consistency.append(dict(case=name, position_error_mm=dp, rotation_error_deg=dr,
                                tension_diff_N=float(np.abs(fk['tensions'] - sol['tensions']).max()),
                                fk_start=how_fk))
        print(f'  {name}: L = {np.round(sol["lengths"] * MM, 4)}  res {sol["residual_norm"]:.1e}  '
              f'roundtrip {dp:.1e} mm {dr:.1e} deg  ({secs:.2f} s, {how})')
        k += 1
    out['inverse_unloaded'] = ik_cases

    # ---------------- FK: Table I ----------------
    print('FK Table I')
    fk_cases = []
    base_fk = None
    for c, Lmm in enumerate(TABLE_I, start=1):
        L = np.array(Lmm, dtype=float) / MM
        t0 = time.time()
        anchor = None if base_fk is None else (np.full(6, 0.406), *no_load, base_fk)
        try:
            sol, how = solve_fk(L, anchor=anchor)
        except S.NotConverged as e:
            failures.append(f'FK Table I config {c}: {e}')
            print('  FAILED', c, e)
            continue
        secs = time.time() - t0
        if c == 1:
            base_fk = sol
        rec = fk_record(f'table1_config_{c:02d}', L, no_load, sol, how, secs)
        rec['config'] = c
        fk_cases.append(rec)
        print(f'  config {c:2d}: p = {np.round(sol["p_c"] * MM, 4)} rot = '
              f'{np.round(np.degrees(sol["rotvec"]), 4)} T = {np.round(sol["tensions"], 4)}  '
              f'res {sol["residual_norm"]:.1e} ({secs:.2f} s, {how})')
    out['forward_table1'] = fk_cases

    # ---------------- loaded + gravity cases (IK, then FK of the IK lengths) ----------------
    print('Loaded / gravity cases')
    F = np.array([1.0, 0.0, -2.0])
    Mo = np.array([0.0, 0.05, 0.0])
    grav = np.array([0.0, 0.0, -9.81])
    specs = [
        ('loaded', 'load_neutral', np.array([0.0, 0.0, 0.4]), np.zeros(3), (F, Mo, ZERO, 0.0, 0.0)),
        ('loaded', 'load_offset', np.array([0.010, -0.005, 0.420]), np.radians([5.0, -3.0, 10.0]),
         (F, Mo, ZERO, 0.0, 0.0)),
        ('gravity', 'gravity_neutral', np.array([0.0, 0.0, 0.4]), np.zeros(3),
         (ZERO, ZERO, grav, 7800.0, 0.1)),
    ]
    sections = dict(loaded=[], gravity=[])
    for sec, name, p, rv, loads in specs:
        t0 = time.time()
        try:
            # continuation anchor: the unloaded IK solution at the same pose
            sol_unloaded, _ = solve_ik(p, rv, anchor=(p_neutral, np.zeros(3), *no_load, neutral))
            sol, how = solve_ik(p, rv, *loads, anchor=(p, rv, *no_load, sol_unloaded))
        except S.NotConverged as e:
            failures.append(f'IK {name}: {e}')
            print('  FAILED', name, e)
            continue
        secs = time.time() - t0
        sections[sec].append(ik_record(name + '_ik', p, rv, loads, sol, how, secs))
        print(f'  {name}_ik: L = {np.round(sol["lengths"] * MM, 4)} T = {np.round(sol["tensions"], 4)} '
              f'res {sol["residual_norm"]:.1e} ({secs:.2f} s, {how})')
        t0 = time.time()
        try:
            fk, how_fk = solve_fk(sol['lengths'], *loads,
                                  anchor=(sol['lengths'], *no_load, S.forward(sol['lengths'])))
        except S.NotConverged as e:
            failures.append(f'FK {name}: {e}')
            print('  FAILED', name, e)
            continue
        secs = time.time() - t0
        sections[sec].append(fk_record(name + '_fk', sol['lengths'], loads, fk, how_fk, secs))
        dp, dr = pose_error(p, rv, fk)
        consistency.append(dict(case=name, position_error_mm=dp, rotation_error_deg=dr,
                                tension_diff_N=float(np.abs(fk['tensions'] - sol['tensions']).max()),
                                fk_start=how_fk))
        print(f'  {name}_fk: p = {np.round(fk["p_c"] * MM, 4)} rot = {np.round(np.degrees(fk["rotvec"]), 4)} '
              f'res {fk["residual_norm"]:.1e} roundtrip {dp:.1e} mm {dr:.1e} deg ({secs:.2f} s, {how_fk})')
    # one extra gravity FK case straight from Table I config 1 lengths
    L1 = np.full(6, 0.406)
    loads = (ZERO, ZERO, grav, 7800.0, 0.1)
    t0 = time.time()
    try:
        fk, how_fk = solve_fk(L1, *loads, anchor=(L1, *no_load, base_fk))
        sections['gravity'].append(fk_record('gravity_table1_config_01_fk', L1, loads, fk, how_fk,
                                             time.time() - t0))
        print(f'  gravity config 1 fk: p = {np.round(fk["p_c"] * MM, 4)} T = {np.round(fk["tensions"], 4)}')
    except S.NotConverged as e:
        failures.append(f'FK gravity config 1: {e}')
    out['loaded'] = sections['loaded']
    out['gravity'] = sections['gravity']

    out['ik_fk_consistency'] = consistency
    out['failures'] = failures
    total = time.time() - t_start
    out['generation_time_s'] = round(total, 1)
    with open(os.path.join(HERE, 'reference_prototype.json'), 'w') as fh:
        json.dump(out, fh, indent=1)
    mp = max(c['position_error_mm'] for c in consistency)
    mr = max(c['rotation_error_deg'] for c in consistency)
    print(f'IK->FK consistency over {len(consistency)} pairs: max position error {mp:.2e} mm, '
          f'max rotation error {mr:.2e} deg')
    print('failures:', failures if failures else 'none')
    print(f'total time {total:.1f} s')


if __name__ == '__main__':
    main()
