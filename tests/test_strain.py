"""The strain along a leg against the beam theory of one column (examples/buckling/
euler_clamped_free.toml: a 2 mm steel rod, 300 mm, clamped at the base, its top the
free platform; EI = 0.1571 N m^2, EA = 6.283e5 N, GJ = 0.1208 N m^2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pcm

COLUMN = Path(__file__).resolve().parents[1] / "examples" / "buckling" / "euler_clamped_free.toml"
L = 0.3


@pytest.fixture(scope="module")
def column():
    return pcm.load_design(COLUMN)


def test_a_cantilevers_root_bending_strain_is_F_L_r_over_EI(column):
    """A lateral tip force F = 1 mN: the root moment is F times the tip's height, F L to
    (F L^2 / 3 EI)^2 ~ 4e-8 relative, so the bending strain at the root is F L r / EI
    within 1e-6 relative, largest there (s = 0), with no axial or torsional strain
    beyond the solve's noise."""
    F = 1e-3
    sol = column.forward([L], force=[F, 0.0, 0.0]).check()
    rod = column.legs[0].rod
    expected = F * L * (rod.diameter / 2) / rod.EI
    st = sol.strain
    assert st.bending[0] == pytest.approx(expected, rel=1e-6)
    assert st.at[0] == 0.0
    assert st.axial[0] < 1e-6 * expected and st.shear[0] < 1e-9 * expected
    assert st.equivalent[0] == pytest.approx(expected, rel=1e-6)


def test_an_axial_force_gives_F_over_EA(column):
    """A tension F = 10 N along the straight column: axial strain F / EA exactly (to the
    solve's tolerance, 1e-9 relative here), no bending."""
    sol = column.forward([L], force=[0.0, 0.0, 10.0]).check()
    rod = column.legs[0].rod
    assert sol.strain.axial[0] == pytest.approx(10.0 / rod.EA, rel=1e-9)
    assert sol.strain.bending[0] < 1e-9 * sol.strain.axial[0]


def test_torsion_gives_the_surface_shear_and_von_mises_sqrt3_tau(column):
    """A moment M = 1 mN m about the column's axis: surface shear strain r M / GJ, and
    the von Mises equivalent sqrt(3) tau / E with tau = M r / J (pure shear)."""
    M = 1e-3
    sol = column.forward([L], moment=[0.0, 0.0, M]).check()
    rod = column.legs[0].rod
    r = rod.diameter / 2
    assert sol.strain.shear[0] == pytest.approx(r * M / rod.GJ, rel=1e-9)
    tau = M * r / rod.polar_moment
    assert sol.strain.equivalent[0] == pytest.approx(np.sqrt(3) * tau / rod.youngs_modulus,
                                                     rel=1e-9)


def test_the_json_carries_the_strain_of_each_leg(prototype):
    """The solution JSON's strain lists: one value per leg for each kind, and where the
    equivalent is largest (mm, within the leg); the prototype at its nominal pose is
    symmetric, so its six legs carry equal strains (to 1e-9 relative)."""
    d = prototype.inverse([0, 0, 0.4]).check().to_dict()
    assert set(d["strain"]) == {"bending", "axial", "shear", "equivalent"}
    eq = np.array(d["strain"]["equivalent"])
    assert eq.shape == (6,) and np.ptp(eq) <= 1e-9 * eq.max()
    assert all(0.0 <= s <= 406.0 for s in d["strain_at_mm"])


def _niti(tmp_path, yield_strain=None) -> Path:
    """A robot of superelastic NiTi legs (issue 32's): six 0.8 mm legs, E 50 GPa, base
    radius 50 mm and platform radius 25 mm, pairs whose holes are 90 degrees apart at
    the base (30 at the platform), clamped bases, spherical platform joints, a 30 g
    plate, gravity on."""
    rows = []
    for k in range(3):
        c = np.radians(120 * k)
        for s in (-1, 1):
            b, p = c + s * np.radians(45), c + s * np.radians(15)
            rows.append(f'[[leg]]\nbase_mm = [{50 * np.cos(b):.9f}, {50 * np.sin(b):.9f}, 0]\n'
                        f'platform_mm = [{25 * np.cos(p):.9f}, {25 * np.sin(p):.9f}, 0]\n'
                        f'base_joint = "clamped"\nplatform_joint = "spherical"\n')
    limit = "" if yield_strain is None else f"yield_strain = {yield_strain}\n"
    path = tmp_path / f"niti_{yield_strain}.toml"
    path.write_text(f'name = "niti"\n[rod]\ndiameter_mm = 0.8\nyoungs_modulus_GPa = 50\n'
                    f'poisson_ratio = 0.33\n{limit}[platform]\nmass_kg = 0.03\n\n'
                    + "\n".join(rows))
    return path


def test_a_leg_beyond_its_yield_strain_is_flagged_overstrained(tmp_path, capsys):
    """With [rod] yield_strain = 0.03, the NiTi robot low and tilted (z = 30 mm, rx =
    15 deg: its legs bent to about 3.4% equivalent strain, stable and admissible) is
    flagged overstrained and pcm ik exits 3; high up (z = 150 mm, 0.16%) it is not;
    without a yield strain nothing is flagged and the verdict is ok."""
    import json

    from pcm.app.cli import main
    low = ["--position", "0", "0", "30", "--rotation", "15", "0", "0", "--json"]
    d = pcm.load_design(_niti(tmp_path, 0.03))
    sol = d.inverse([0, 0, 0.03], np.radians([15, 0, 0])).check()
    assert sol.strain.equivalent.max() > 0.03 and sol.overstrained
    assert [f.value for f in sol.flags] == ["overstrained"]
    assert main(["ik", "--design", str(_niti(tmp_path, 0.03)), *low]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["flags"] == ["overstrained"] and max(out["strain"]["equivalent"]) > 0.03
    assert not d.inverse([0, 0, 0.15]).check().flags
    free = pcm.load_design(_niti(tmp_path))
    unlimited = free.inverse([0, 0, 0.03], np.radians([15, 0, 0])).check()
    assert unlimited.overstrained is None and not unlimited.flags
    assert main(["ik", "--design", str(_niti(tmp_path)), *low]) == 0


def test_a_yield_strain_outside_0_1_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(COLUMN.read_text().replace("poisson_ratio = 0.3",
                                              "poisson_ratio = 0.3\nyield_strain = 1.5"))
    with pytest.raises(pcm.DesignError, match="yield_strain: must be in"):
        pcm.load_design(bad)


def test_rod_states_are_records_that_read_as_dicts_too(prototype):
    """rod_states() gives records with attributes (s, p, R, n, m, strain), read as
    0.1's dicts as well; the largest of a record's equivalent strains is the leg's
    (Solution.strain), and its arc length ends at the leg's length."""
    sol = prototype.inverse([0, 0, 0.4]).check()
    st = sol.rod_states()[0]
    assert st.p is st["p"] and set(dict(st)) == {"s", "p", "R", "n", "m"}
    assert st.p.shape == (sol.steps + 1, 3) and st.s[-1] == pytest.approx(sol.lengths[0])
    assert st.strain["equivalent"].max() == pytest.approx(sol.strain.equivalent[0],
                                                         rel=1e-12)   # NumPy vs kernel


def test_a_drawings_rod_states_are_records_too(prototype):
    """A Drawing (a mode displaced, for the figures) gives RodState records like any
    State: attributes and dict reading alike, its shapes' values; no strain (no rod)."""
    from pcm.analysis.stability import buckling_mode
    from pcm.solver.strain import RodState
    sol = prototype.inverse([0, 0, 0.4]).check()
    drawing = buckling_mode(sol).displaced(1e-3)
    states = drawing.rod_states()
    assert len(states) == sol.design.n_legs
    for st, shape in zip(states, drawing.shapes):
        assert isinstance(st, RodState)
        assert st.p is st["p"] and st.p is shape["p"] and set(dict(st)) == set(shape)
    with pytest.raises(AttributeError, match="no rod"):
        states[0].strain


def test_reprs_are_one_line(prototype):
    sol = prototype.inverse([0, 0, 0.4]).check()
    for r in (repr(sol), repr(prototype), repr(sol.rod_states()[0])):
        assert "\n" not in r and len(r) < 300
    assert "lengths_mm=[405.282" in repr(sol) and "6 legs" in repr(prototype)


def test_design_check_notes_a_plate_without_inertia_and_no_strain_limit(tmp_path):
    """The NiTi robot's 30 g plate has no inertia and its rods no yield strain: design
    check says both (text and JSON notes); with a yield strain and an inertia, neither."""
    from pcm.app import designinfo
    d = pcm.load_design(_niti(tmp_path))
    notes = designinfo.notes(d)
    assert len(notes) == 2 and "no inertia" in notes[0] and "yield_strain" in notes[1]
    info, _ = designinfo.check(d)
    assert info["notes"] == notes and "note: the platform has a mass" in \
        designinfo.check_text(info)
    path = _niti(tmp_path, 0.03)
    path.write_text(path.read_text().replace("mass_kg = 0.03", "mass_kg = 0.03\n"
                    "inertia_kg_m2 = [[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, 2e-5]]"))
    assert designinfo.notes(pcm.load_design(path)) == []


NITI = Path(__file__).resolve().parents[1] / "examples" / "designs" / "niti_pattern.toml"
#: The low pose of issue 32's NiTi robot (examples/designs/niti_pattern.toml: its
#: [pattern] with major angle 90 deg, yield_strain = 0.04): z = 22 mm, rx = 10 deg,
#: stable and admissible with its legs bent to about 4.7% equivalent strain.
LOW = ([0.0, 0.0, 0.022], np.radians([10.0, 0.0, 0.0]))


def test_the_niti_robot_low_is_overstrained_and_exits_3(capsys):
    """Issue 32's robot written as a pattern with yield_strain = 0.04: at its low pose
    (stable, admissible) the only flag is overstrained, and pcm ik exits 3 with it in
    the JSON; at its nominal pose (z = 60 mm, 0.86%) it exits 0."""
    import json

    from pcm.app.cli import main
    d = pcm.load_design(NITI)
    sol = d.inverse(*LOW).check()
    assert sol.stable and sol.admissible and sol.strain.equivalent.max() > 0.04
    assert [f.value for f in sol.flags] == ["overstrained"]
    code = main(["ik", "--design", str(NITI), "--position", "0", "0", "22",
                 "--rotation", "10", "0", "0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 3 and out["flags"] == ["overstrained"]
    assert main(["ik", "--design", str(NITI), "--position", "0", "0", "60"]) == 0


def _strain_rows(e) -> np.ndarray:
    return np.stack([getattr(e, k) for k in pcm.solver.strain.KINDS], axis=-1)


def test_a_paths_strain_is_each_points_own(prototype):
    """A path's strains, as a Solution's, come from the compiled scan of its verdicts
    (kernels.scan _leg_peaks); strain_of takes them from the rod states in NumPy
    (pcm.solver.strain.along): two codings of the same definitions on the same grid,
    equal to round-off (1e-10 relative; the shear, ~1e-14 here, to 1e-15 absolute), and
    where along each leg the equivalent is largest, to 1e-9 mm."""
    from pcm.solver.strain import strain_of
    poses = np.array([[0.02 * t, 0.01, 0.38, 0.12 * t, 0.05, -0.1 * t]
                      for t in np.linspace(0.0, 1.0, 4)])
    path = pcm.solve_path(prototype, poses=poses)
    assert path.converged.all()
    d = path.to_dict()
    assert set(d["strain"]) == set(pcm.solver.strain.KINDS)
    assert np.shape(d["strain"]["equivalent"]) == (4, 6)
    for j, pose in enumerate(poses):
        sol = prototype.inverse(pose[:3], pose[3:]).check()
        own = strain_of(sol)                                   # NumPy, from rod_states
        for kernel in (path.strain[j], _strain_rows(sol.strain)):
            np.testing.assert_allclose(kernel, _strain_rows(own), rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(path.strain_at[j], own.at, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sol.strain.at, own.at, rtol=0, atol=1e-12)


def test_a_path_flags_overstrained_where_single_solves_do():
    """The NiTi robot lowered from its nominal pose to its low one in a path: each
    point's flags are those of the same pose solved alone (overstrained from about
    z = 25 mm down), the last point's being overstrained only."""
    d = pcm.load_design(NITI)
    t = np.linspace(0.0, 1.0, 7)
    poses = np.c_[np.zeros((7, 2)), 0.06 - 0.038 * t, np.radians(10.0) * t, np.zeros((7, 2))]
    path = pcm.solve_path(d, poses=poses)
    assert path.converged.all()
    alone = [tuple(f.value for f in d.inverse(p[:3], p[3:]).check().flags) for p in poses]
    assert [tuple(f) for f in path.flags] == alone
    assert alone[0] == () and alone[-1] == ("overstrained",)


def test_the_strain_limit_of_a_cantilever_is_yield_EI_over_L_r(tmp_path):
    """The column (clamped base, free top, 300 mm) with yield_strain = 1e-5 under a
    growing lateral tip force: its root strain reaches the limit at F = y EI / (L r)
    (5.2 mN; small deflection, 0.3 mm: the moment arm's shortening is ~1e-6 relative),
    found by strain_limit to 1e-5 relative; the column never buckles, so the safe load
    is the strain limit."""
    from pcm.analysis.loading import critical_load, load_sweep, safe_load, strain_limit
    path = tmp_path / "column.toml"
    path.write_text(COLUMN.read_text().replace("poisson_ratio = 0.3",
                                               "poisson_ratio = 0.3\nyield_strain = 1e-5"))
    column = pcm.load_design(path)
    rod = column.legs[0].rod
    expected = 1e-5 * rod.EI / (L * rod.diameter / 2)
    sweep = load_sweep(column, [L], [1.0, 0.0, 0.0], 4 * expected, steps=8)
    limit = strain_limit(sweep, tol=1e-7)
    assert limit.reached and limit.leg == 1
    assert limit.load_N == pytest.approx(expected, rel=1e-5)
    assert limit.strain == pytest.approx(1e-5, rel=1e-5)
    crit = critical_load(column, [L], [1.0, 0.0, 0.0], 4 * expected, steps=8, sweep=sweep)
    assert safe_load(crit, limit) == (pytest.approx(limit.load_N), "strain")


def test_the_safe_payload_is_the_smaller_limit_and_says_which(tmp_path):
    """The NiTi robot under a load along -z at its nominal lengths: its legs carry 0.85%
    unloaded, less at first (the load straightens them), and 1.01% at the critical load
    (a bifurcation at 11.8 N, with the steps of 4.2 N: the limit lies between the last
    stable step and the critical state). With yield_strain = 0.04 stability binds; with
    0.0095 (between the two) the strain does, at a load below the
    critical one where a solve of its own finds the strain at the limit (1e-3 relative);
    the design report's payload sentence names the binding limit."""
    from pcm.analysis.loading import critical_load, safe_load, strain_limit
    from pcm.app.design_report import _payload
    d = pcm.load_design(NITI)
    L = d.inverse([0, 0, 0.06]).check().lengths
    crit = critical_load(d, L, [0, 0, -1], 100.0, steps=24)
    assert crit.kind == "bifurcation"
    load, binds = safe_load(crit, strain_limit(crit.sweep, critical=crit))
    assert binds == "stability" and load == crit.critical_load
    assert "set by the stability limit" in _payload(d, crit, 100.0)
    path = tmp_path / "tight.toml"
    path.write_text(NITI.read_text().replace("yield_strain = 0.04", "yield_strain = 0.0095"))
    tight = pcm.load_design(path)
    crit = critical_load(tight, L, [0, 0, -1], 100.0, steps=24)
    limit = strain_limit(crit.sweep, critical=crit)
    load, binds = safe_load(crit, limit)
    assert binds == "strain" and 0.0 < load < crit.critical_load
    at = tight.forward(L, force=[0, 0, -load]).check()
    assert at.strain.equivalent.max() == pytest.approx(0.0095, rel=1e-3)
    assert "set by the strain limit" in _payload(tight, crit, 100.0)
