"""Random valid design files for tests: n legs from a base circle to a smaller platform
circle (see _angles), each joint type, tubes, precurved rods, gravity with a
platform mass and rod weight. Deterministic per seed."""

import numpy as np

#: (seed, legs, base joints, platform joints, tube, precurved, gravity): together they
#: cover 3 to 8 legs, every base and platform joint type (one design mixes them leg by
#: leg), tubes, precurvature and gravity.
CASES = [
    (1, 3, ["torsion-free"], ["clamped"], True, False, False),
    (2, 4, ["clamped"], ["spherical"], False, True, False),
    (3, 5, ["spherical"], ["clamped"], False, False, True),
    (4, 7, ["clamped"], ["spherical"], False, True, True),
    (5, 8, ["clamped", "torsion-free", "spherical"], ["clamped", "spherical"], True, False,
     True),
]


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:.6f}" for x in v) + "]"


def _angles(rng, n, twist):
    """(base angle, platform angle) in rad per leg. Fewer than 6 legs: spread round the
    circle, the platform angles twisted (alternately for even n) and jittered on their
    own (platform points similar to the base points, a rotated and scaled copy, would
    make the pattern architecturally singular). Six or more: the first six a paired
    Stewart pattern (base pairs 120 deg apart, each pair's platform points shared with
    the neighbouring pairs), as a redundant design needs a well-conditioned hexapod
    among its legs; the others anywhere, their platform angle near their base angle."""
    if n < 6:
        out = []
        for i in range(n):
            a = np.radians(360.0 * i / n + rng.uniform(-5.0, 5.0))
            off = (twist * (-1) ** i if n % 2 == 0 else twist) + rng.uniform(-8.0, 8.0)
            out.append((a, a + np.radians(off)))
        return out
    gap = rng.uniform(8.0, 20.0)                      # half the base pair's spread, deg
    pgap = rng.uniform(40.0, 55.0)                    # half the platform pair's, deg
    out = []
    for k in range(3):
        c = 120.0 * k
        out += [(np.radians(c - gap), np.radians(c - pgap)),
                (np.radians(c + gap), np.radians(c + pgap))]
    for _ in range(n - 6):
        a = rng.uniform(0.0, 360.0)
        out.append((np.radians(a), np.radians(a + rng.uniform(-10.0, 10.0))))
    return out


def random_design_toml(seed, n, base_joints, platform_joints, tube, precurved,
                       gravity) -> str:
    """The text of a design file; joints cycle through the given lists leg by leg."""
    rng = np.random.default_rng(seed)
    rb = rng.uniform(50.0, 90.0)                       # base radius, mm
    rp = rb * rng.uniform(0.5, 0.8)                    # platform radius, mm
    height = rng.uniform(220.0, 320.0)                 # nominal height, mm
    d = rng.uniform(0.9, 1.5)                          # wire diameter, mm
    twist = rng.uniform(20.0, 35.0)                    # platform point offset, deg
    text = [f'name = "random {seed}"',
            f'description = "random test design: {n} legs, seed {seed}"', "", "[rod]",
            f"diameter_mm = {d:.4f}",
            f"inner_diameter_mm = {0.6 * d if tube else 0.0:.4f}",
            f"youngs_modulus_GPa = {rng.uniform(150.0, 210.0):.2f}",
            "poisson_ratio = 0.3", "density_kg_m3 = 7800.0"]
    if precurved:
        text.append(f"precurvature_per_m = {_vec([rng.uniform(0.5, 2.0), 0.0, 0.0])}")
    if gravity:
        text += ["", "[platform]", f"mass_kg = {rng.uniform(0.02, 0.08):.4f}", "",
                 "[gravity]", "vector_m_s2 = [0.0, 0.0, -9.81]"]
    text += ["", "[nominal]", f"position_mm = [0.0, 0.0, {height:.3f}]"]
    for i, (a, pa) in enumerate(_angles(rng, n, twist)):
        text += ["", "[[leg]]", f"base_mm = {_vec([rb * np.cos(a), rb * np.sin(a), 0.0])}",
                 f"platform_mm = {_vec([rp * np.cos(pa), rp * np.sin(pa), 0.0])}",
                 f'base_joint = "{base_joints[i % len(base_joints)]}"',
                 f'platform_joint = "{platform_joints[i % len(platform_joints)]}"']
    return "\n".join(text) + "\n"
