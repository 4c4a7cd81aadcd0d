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
    assert st.strain["equivalent"].max() == sol.strain.equivalent[0]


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
