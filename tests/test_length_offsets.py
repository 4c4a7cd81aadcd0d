"""Each leg's length offset (design file ``length_offset_mm``), honoured by every command.

The physics is exact: a leg whose rod is ``delta`` longer than its commanded length is the
same rod as a leg without an offset commanded ``delta`` longer. So a design with offsets
at commanded lengths L must give what the same design without offsets gives at L +
delta: the same pose, forces, strains, verdicts, Jacobian, stiffness, vibration modes,
motion and sensed wrench; and inverse kinematics must answer lengths shorter by delta.
The offsets enter the compiled kernels (the rods' arc length) and a few Python places
(starts, the Euler load, the rods' mass); the design without offsets passes through none
of that arithmetic (its offsets are zero), so these comparisons check it. Tolerances:
both sides are converged Newton solves (the solver's tolerance is about 1e-10 of the
scales: 0.4 m, 1 N), so they agree to 1e-8 and better; where both sides run the same
steps from the same start they agree to rounding.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import pcm
from pcm.analysis import calibration, loading, sensing, sensitivity
from pcm.app.cli import main
from pcm.model.design import DesignError, design_from_dict, design_to_toml, load_design
from pcm.solver import dynamics, modes

DELTA = np.array([1.5, -2.0, 0.7, 0.0, -0.4, 2.0]) * 1e-3   # m, legs 1..6
POSE = ([0.010, -0.020, 0.390], [0.05, 0.02, -0.10])          # m, rad
LOAD = dict(force=[1.0, 2.0, -3.0], moment=[0.02, -0.01, 0.03])  # N, N m


def with_offsets(design, delta):
    return dataclasses.replace(design, legs=tuple(
        dataclasses.replace(leg, length_offset=float(o)) for leg, o in zip(design.legs, delta)))


@pytest.fixture(scope="module")
def pair():
    nominal = load_design()
    return nominal, with_offsets(nominal, DELTA)


def test_the_design_file_key_reads_writes_and_is_checked(tmp_path):
    text = design_to_toml(with_offsets(load_design(), DELTA))
    assert text.count("length_offset_mm = ") == 5   # leg 4's offset is zero: not written
    path = tmp_path / "off.toml"
    path.write_text(text)
    back = load_design(path)
    assert back.length_offsets == pytest.approx(DELTA, abs=1e-15)
    data = {"name": "tri", "rod": {"diameter_mm": 1.0, "youngs_modulus_GPa": 200.0,
                                   "poisson_ratio": 0.3},
            "pattern": {"legs": 3, "base_radius_mm": 60.0, "base_joint": "clamped",
                        "platform_joint": "spherical"},
            "leg": [{"leg": 2, "length_offset_mm": -1.25}]}
    assert design_from_dict(data).length_offsets == pytest.approx([0.0, -1.25e-3, 0.0])
    data["leg"][0]["length_offset_mm"] = float("nan")
    with pytest.raises(DesignError, match=r"leg\[2\]\.length_offset_mm"):
        design_from_dict(data)
    data["leg"][0]["length_offset_mm"] = "1"
    with pytest.raises(DesignError, match=r"leg\[2\]\.length_offset_mm"):
        design_from_dict(data)


def test_forward_kinematics_is_the_shifted_design(pair):
    nominal, off = pair
    L = np.full(6, 0.406) + np.array([3, -2, 1, 0, 2, -1]) * 1e-3
    a = nominal.forward(L + DELTA, **LOAD)
    b = off.forward(L, **LOAD)
    assert a.converged and b.converged
    assert b.position == pytest.approx(a.position, abs=1e-10)
    assert b.rotvec == pytest.approx(a.rotvec, abs=1e-9)
    assert b.tensions == pytest.approx(a.tensions, abs=1e-7)
    assert b.lengths == pytest.approx(L, abs=0) and b.rod_lengths == pytest.approx(L + DELTA)
    for kind in ("bending", "axial", "shear", "equivalent"):
        assert getattr(b.strain, kind) == pytest.approx(getattr(a.strain, kind), rel=1e-7)
    assert b.strain.at == pytest.approx(a.strain.at, abs=1e-6)   # m along the rod
    assert (b.stable, b.admissible, b.flags) == (a.stable, a.admissible, a.flags)
    assert b.clearance == pytest.approx(a.clearance, abs=1e-9)
    for ra, rb in zip(a.rod_states(), b.rod_states()):  # the shapes, base to platform
        assert rb.s[-1] == pytest.approx(ra.s[-1], abs=1e-15)
        assert rb.p == pytest.approx(ra.p, abs=1e-9)


def test_inverse_kinematics_answers_the_commanded_lengths(pair):
    nominal, off = pair
    a, b = nominal.inverse(*POSE, **LOAD), off.inverse(*POSE, **LOAD)
    assert a.converged and b.converged
    assert b.lengths == pytest.approx(a.lengths - DELTA, abs=1e-11)
    assert b.tensions == pytest.approx(a.tensions, abs=1e-7)
    for start in ("beam", "straight"):    # cold starts estimate commanded lengths too
        c = off.inverse(*POSE, start=start)
        assert c.converged and c.lengths == pytest.approx(
            nominal.inverse(*POSE).lengths - DELTA, abs=1e-11)


def test_jacobian_stiffness_and_euler_load(pair):
    nominal, off = pair
    a, b = nominal.inverse(*POSE), off.inverse(*POSE)
    Ja, Jb = sensitivity.manipulator_jacobian(a), sensitivity.manipulator_jacobian(b)
    assert Jb.J_body == pytest.approx(Ja.J_body, rel=1e-6, abs=1e-9)
    Ka, Kb = sensitivity.stiffness(a).K6, sensitivity.stiffness(b).K6
    assert Kb == pytest.approx(Ka, rel=1e-6, abs=1e-6 * np.abs(Ka).max())
    assert loading.euler_load(off, b.lengths) == pytest.approx(
        loading.euler_load(nominal, a.lengths), rel=1e-12)


def test_paths_modes_and_motion(pair):
    nominal, off = pair
    poses = np.array([[0.0, 0.0, 0.40, 0, 0, 0], [0.01, 0.0, 0.395, 0, 0.05, 0],
                      [0.02, 0.01, 0.39, 0.03, 0.05, -0.05]])
    pa, pb = pcm.solve_path(nominal, poses=poses), pcm.solve_path(off, poses=poses)
    assert pb.lengths == pytest.approx(pa.lengths - DELTA, abs=1e-10)
    assert pb.strain == pytest.approx(pa.strain, rel=1e-7)
    Lpath = pa.lengths - DELTA
    fa = pcm.solve_path(nominal, lengths=pa.lengths)
    fb = pcm.solve_path(off, lengths=Lpath)
    assert fb.position == pytest.approx(fa.position, abs=1e-9)
    a, b = nominal.inverse(*POSE), off.inverse(*POSE)
    ma, mb = modes.modes(a, count=3), modes.modes(b, count=3)
    assert mb.frequencies_Hz == pytest.approx(ma.frequencies_Hz, rel=1e-7)
    ramp = lambda L0: (lambda t: L0 + 1e-3 * min(t / 0.02, 1.0))       # noqa: E731
    sa = dynamics.simulate(nominal, ramp(a.lengths), 0.005, 0.03)
    sb = dynamics.simulate(off, ramp(b.lengths), 0.005, 0.03)
    assert sa.completed and sb.completed
    assert sb.position == pytest.approx(sa.position, abs=1e-9)
    assert sb.tensions == pytest.approx(sa.tensions, abs=1e-6)


def test_sensing_reads_the_commanded_lengths(pair):
    nominal, off = pair
    a = nominal.forward(np.full(6, 0.406) + DELTA, **LOAD)
    s = sensing.sense(off, a.lengths - DELTA, a.tensions)
    assert s.force == pytest.approx(LOAD["force"], rel=1e-6, abs=1e-6)
    assert s.moment == pytest.approx(LOAD["moment"], rel=1e-6, abs=1e-8)


def test_calibration_starts_from_and_writes_the_offsets(pair):
    _, off = pair
    values = {"length_offsets": DELTA * 1e3 + 0.5}
    moved, _ = calibration.apply_parameters(off, values)
    assert moved.length_offsets == pytest.approx(DELTA + 0.5e-3)
    space = calibration._Space(off, ["length_offsets"])
    assert space.values(np.zeros(6))["length_offsets"] == pytest.approx(DELTA * 1e3)


def _cli(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_every_command_takes_and_gives_commanded_lengths(pair, tmp_path, capsys):
    nominal, off = pair
    path = tmp_path / "off.toml"
    path.write_text(design_to_toml(off))
    L = np.array([406.0, 404.0, 407.0, 405.0, 408.0, 403.0])   # mm, commanded
    mm = lambda a: [repr(float(x)) for x in a]                 # noqa: E731
    assert main(["fk", "--design", str(path), "--lengths", *mm(L)]) == 0
    assert "lengths as commanded; each rod is longer by its leg's length offset (mm): " \
        "1.5000 -2.0000 0.7000 0.0000 -0.4000 2.0000" in capsys.readouterr().out
    fk_off = _cli(capsys, ["fk", "--design", str(path), "--lengths", *mm(L), "--json"])
    fk_nom = _cli(capsys, ["fk", "--lengths", *mm(L + DELTA * 1e3), "--json"])
    assert fk_off["position_mm"] == pytest.approx(fk_nom["position_mm"], abs=1e-7)
    assert fk_off["lengths_mm"] == pytest.approx(L, abs=1e-12)
    pose = ["--position", "10", "-20", "390", "--rotation", "2", "1", "-5"]
    ik_off = _cli(capsys, ["ik", "--design", str(path), *pose, "--json"])
    ik_nom = _cli(capsys, ["ik", *pose, "--json"])
    assert np.array(ik_off["lengths_mm"]) == pytest.approx(
        np.array(ik_nom["lengths_mm"]) - DELTA * 1e3, abs=1e-8)
    T = fk_nom["tensions_N"]
    s = _cli(capsys, ["sense", "--design", str(path), "--lengths", *mm(L), "--forces",
                      *mm(T), "--json"])
    assert s["force_N"] == pytest.approx([0, 0, 0], abs=1e-7)
    chk = _cli(capsys, ["design", "check", str(path), "--json"])
    assert [g["length_offset_mm"] for g in chk["legs"]] == pytest.approx(DELTA * 1e3)
    assert main(["design", "check", str(path)]) == 0
    assert "length offsets (mm; rod length = commanded length + offset; L/r_g uses the " \
        "rod's): 1.5000 -2.0000 0.7000 0.0000 -0.4000 2.0000" in capsys.readouterr().out
