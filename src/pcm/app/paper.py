"""Values printed in Bryson and Rucker, "Toward parallel continuum manipulators" (ICRA
2014), for reproducing them (report, tests). Units as printed: mm, degrees, N/mm."""

import numpy as np

__all__ = ["FIG4_LENGTHS_MM", "JACOBIAN_BODY", "STIFFNESS_BENDING", "STIFFNESS_NEUTRAL",
           "TABLE_I_ERROR_MM", "TABLE_I_ERROR_PERCENT", "TABLE_I_LENGTHS_MM"]

#: Table I: actuator configurations (leg lengths, mm, legs 1..6) and the measured model
#: error (mm, total Cartesian error in the x-z plane) and percent error.
TABLE_I_LENGTHS_MM = np.array([
    [406, 406, 406, 406, 406, 406], [386, 406, 386, 406, 386, 406],
    [426, 406, 426, 406, 426, 406], [406, 406, 426, 406, 406, 426],
    [406, 406, 386, 406, 406, 386], [406, 406, 366, 406, 406, 366],
    [406, 406, 406, 386, 386, 406], [406, 406, 406, 366, 366, 406],
    [406, 406, 406, 426, 426, 406], [406, 406, 406, 446, 446, 406],
    [426, 426, 406, 386, 386, 406], [446, 446, 406, 366, 366, 406],
    [386, 386, 406, 426, 426, 406], [366, 366, 406, 446, 446, 406],
], dtype=float)
TABLE_I_ERROR_MM = np.array([3.4, 6.1, 2.9, 8.8, 7.1, 5.4, 7.5, 10.4, 8.9, 7.6, 7.0, 10.4,
                             9.3, 11.7])
TABLE_I_ERROR_PERCENT = np.array([0.8, 1.6, 0.7, 2.1, 1.8, 1.4, 1.8, 2.7, 2.1, 1.8, 1.7, 2.6,
                                  2.3, 2.9])

#: Section IV: body Jacobian at all legs 406 mm; rows vx, vy, vz (mm/mm), wx, wy, wz
#: (deg/mm), printed to two decimals.
JACOBIAN_BODY = np.array([
    [-1.62, -1.62, 1.83, -0.21, -0.21, 1.83],
    [-1.18, 1.18, -0.82, -2.00, 2.00, 0.82],
    [0.17, 0.17, 0.17, 0.17, 0.17, 0.17],
    [-0.12, 0.12, 0.24, 0.12, -0.12, -0.24],
    [-0.20, -0.20, 0.00, 0.20, 0.20, 0.00],
    [-0.65, 0.65, -0.65, 0.65, -0.65, 0.65],
])

#: Section IV: output stiffness dF = K dp_c (N/mm), neutral and bending configurations.
STIFFNESS_NEUTRAL = np.diag([17.0, 17.0, 122.0])
STIFFNESS_BENDING = np.array([[12.7, 0.0, 12.8], [0.0, 0.5, 0.0], [12.8, 0.0, 14.5]])

#: Fig. 4 configurations (leg lengths, mm). The paper names the motions but prints no
#: lengths; these use its 20 mm actuation steps (as in Table I).
FIG4_LENGTHS_MM = {
    "neutral": [406, 406, 406, 406, 406, 406],
    "raised (all +20 mm)": [426, 426, 426, 426, 426, 426],
    "twist (legs 2, 4, 6 +20 mm)": [406, 426, 406, 426, 406, 426],
    "tilt (legs 4, 5 +40 mm)": [406, 406, 406, 446, 446, 406],
    "translation (legs 3, 6 +20 mm)": [406, 406, 426, 406, 406, 426],
    "bending (4, 5 +20 mm; 1, 2 -20 mm)": [386, 386, 406, 426, 426, 406],
}
