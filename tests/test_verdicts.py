"""Verdicts: every converged answer says whether it is stable, physically admissible and
on the branch followed, and the CLI's exit code follows them (0 ok, 3 flagged, 1 not
converged, 2 bad input).

The cases are the ones a new user met: answers that converged but that no roboticist
would accept, and one that was not even an equilibrium of the robot (a spurious root of
the orientation residual at a half turn)."""

import json

import numpy as np
import pytest

import pcm
from pcm.engine import kernels, packing
from pcm.app import paper
from pcm.model import so3
from pcm.solver import statics, verdicts
from pcm.analysis.continuation import continuation
from pcm.analysis.loading import critical_load, load_sweep
from pcm.app.cli import main
from pcm.solver.results import State, Status
from pcm.solver.verdicts import Flag

from .conftest import design_from_toml

CONFIG_4 = [406, 406, 426, 406, 406, 426]  # Table I #4 (mm): a limit point under -z load


def _cli(capsys, *argv):
    code = main([*argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_ik_below_the_base_is_flagged_through_base(capsys):
    """The platform 100 mm below the base plate: the only equilibrium found has every leg
    looping down through the plate (130 mm below it): converged, but exit 3, admissible
    false, through_base; the branch from the nominal pose ends on the way down, so it is
    also a distant branch."""
    code, out = _cli(capsys, "ik", "--position", "0", "0", "-100")
    assert code == 3
    assert out["converged"] and out["admissible"] is False
    assert "through_base" in out["flags"] and "distant_branch" in out["flags"]
    # the depth the verdict states, checked on the rod shapes: the lowest rod point
    sol = pcm.load_design().inverse([0, 0, -0.1])
    lowest = min(st["p"][:, 2].min() for st in sol.rod_states())
    assert lowest < -0.12 and sol.geometry.base_depth.max() == pytest.approx(-lowest, abs=1e-12)


def test_ik_twisted_90_degrees_is_flagged_unstable(capsys):
    """rz = 90 deg: legs 2, 4 and 6 in compression beyond their buckling loads with their
    ends held: exit 3, stable false (the unstable flag), still on the branch from the
    nominal pose (it is the equilibrium continuation reaches)."""
    code, out = _cli(capsys, "ik", "--position", "0", "0", "400", "--rotation", "0", "0", "90")
    assert code == 3
    assert out["stable"] is False and out["flags"] == ["unstable"]
    assert out["on_branch"] is True and "2, 4, 6" in out["verdict"]


def test_fk_past_the_fold_is_not_converged_and_says_where_the_branch_ends(capsys):
    """Configuration 4 under 16 N down: the branch from the unloaded robot ends at its
    fold, 15.17 N (94.8 % of the way), and no other start finds an equilibrium: exit 1
    (not converged), the message says where the branch ended. (The "answer" reported
    before, the platform at z = 185 mm, was the half-turn root of the next test.)"""
    code = main(["fk", "--lengths", *map(str, CONFIG_4), "--force", "0", "0", "-16"])
    err = capsys.readouterr().err
    assert code == 1
    assert "ends (a fold) 95% of the way" in err


def test_half_turn_root_of_the_tip_tangents_is_rejected():
    """Found in the wild: from straight legs, Newton on configuration 4 under 16 N drove the
    residuals to zero (1e-10 scaled) with every leg's tip tangent reversed (the tangent
    residual (E e3)_x, (E e3)_y vanishes at E e3 = -e3 too). It is rejected as FLIPPED, not
    reported as converged; the test checks the reversal on the rod shapes itself."""
    d = pcm.load_design()
    s = d.forward(np.array(CONFIG_4) * 1e-3, force=[0, 0, -16.0], start="straight")
    assert s.status is Status.FLIPPED and not s.converged
    assert s.residual <= 10 * s.tol  # a root of the residual equations ...
    for leg, st in zip(d.legs, s.rod_states()):  # ... with the tips upside down
        tip_axis = s.R @ so3.exp(leg.platform_rotation)[:, 2]
        assert st["R"][-1][:, 2] @ tip_axis == pytest.approx(-1.0, abs=1e-3)
    with pytest.raises(pcm.ConvergenceError, match="half turn"):
        s.check()


SINGLE = """
name = "single"
[rod]
diameter_mm = 1.3
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
[[leg]]
base_mm = [0.0, 0.0, 0.0]
platform_mm = [0.0, 0.0, 0.0]
base_joint = "clamped"
platform_joint = "clamped"
"""


def test_half_turn_root_of_a_clamped_tip_frame_is_rejected():
    """A constructed half-turn root: a straight, unloaded cantilever with the platform
    upside down (Rp = Rx(pi)). Its residual is exactly zero (vee(skew(Rx(pi))) = 0), so a
    Newton start there used to report convergence at iteration 0. The kernel now returns
    FLIPPED, and a solve from it returns the upright platform (the real equilibrium)."""
    d = design_from_toml(SINGLE)
    L = 0.3
    flipped = State(design=d, lengths=[L], position=[0, 0, L], R=so3.exp([np.pi, 0, 0]),
                    _x=np.zeros((1, 6)))
    P, F, _ = packing.packed(d)
    free = np.array([False, True, True, True, True, True, True])
    info, r, b = np.zeros(kernels.INFO), np.zeros((1, kernels.RW)), np.zeros(6)
    model = (P, F, packing.load_vector(d), packing.scales(d, np.array([L])), 20, 1)
    state = (np.zeros((1, 6)), np.array([L]), np.array([0, 0, L]), so3.exp([np.pi, 0, 0]),
             np.zeros(3))
    code = kernels.newton(model, (free, False), state, (1e-10, 60, np.inf), (info, r, b))
    assert code == kernels.FLIPPED and info[0] == 0 and info[1] < 1e-14
    s = d.forward([L], guess=flipped)
    assert s.converged and not s.flags
    assert np.abs(s.R - np.eye(3)).max() < 1e-9


def test_load_sweep_past_the_fold(capsys):
    """`pcm load` on configuration 4 up to 20 N: the critical load is the refined stability
    boundary, within 0.5 % of the fold that pseudo-arclength continuation finds (15.17 N),
    not the first unstable step; every step beyond it is marked (not converged, a jump
    to another branch, or flagged), and exit 1 since some did not converge."""
    code, out = _cli(capsys, "load", "--lengths", *map(str, CONFIG_4), "--direction", "0",
                     "0", "-1", "--max", "20", "--load-steps", "40")
    br = continuation(pcm.load_design(), np.array(CONFIG_4) * 1e-3, [0, 0, -1], 20.0,
                      max_points=60)
    fold = br.limit_points[0]
    assert fold == pytest.approx(15.17, abs=0.01)
    assert out["critical_load_N"] == pytest.approx(fold, rel=5e-3)
    assert out["critical_kind"] == "limit point"
    for step in out["steps"]:
        if step["load_N"] > fold:
            assert not step["converged"] or step["jump"] or step["flags"], step
        else:
            assert step["converged"] and step["stable"] and not step["flags"] and not step["jump"]
    assert code == 1


def test_load_sweep_marks_jumps_and_never_joins_them():
    """Past the fold the sweep's cold solves land on other branches: such a step is a jump
    (not connected to the step before) and the sweep continues along the new branch."""
    d = pcm.load_design()
    sw = load_sweep(d, np.array(CONFIG_4) * 1e-3, [0, 0, -1], 20.0, 40)
    assert sw.jump.any()
    for i in np.flatnonzero(sw.jump):
        assert sw.solutions[i].on_branch is False
        assert "distant_branch" in sw.flags[i]
    c = critical_load(d, np.array(CONFIG_4) * 1e-3, [0, 0, -1], 20.0, sweep=sw)
    assert c.kind == "limit point" and c.solution.stable and c.solution.on_branch


def test_fk_all_past_the_fold_with_nothing_found_exits_1(capsys):
    """18 N on configuration 4: no start converges to an equilibrium: exit 1 (a
    ConvergenceError, not bad input) with the message."""
    code = main(["fk", "--lengths", *map(str, CONFIG_4), "--force", "0", "0", "-18", "--all"])
    err = capsys.readouterr().err
    assert code == 1 and "no start converged" in err


@pytest.mark.parametrize("k", range(1, 15))
def test_table_I_configurations_exit_0_unflagged(capsys, k):
    """Every Table I configuration: a stable, admissible equilibrium on the branch of the
    reference configuration (all legs 406 mm): exit 0, no flags."""
    code, out = _cli(capsys, "fk", "--lengths", *map(str, paper.TABLE_I_LENGTHS_MM[k - 1]))
    assert code == 0 and out["flags"] == []
    assert out["stable"] is True and out["admissible"] is True and out["on_branch"] is True
    assert out["clearance_mm"] > 0


def test_neutral_pose_exits_0_unflagged(capsys):
    code, out = _cli(capsys, "ik", "--position", "0", "0", "400")
    assert code == 0 and out["flags"] == [] and out["stable"] and out["admissible"]
    # neighbouring rods at the base: holes 20 deg apart on an 87 mm circle, 30.2 mm
    # apart, minus two radii; the legs lean apart from there
    gap = 2 * 87 * np.sin(np.radians(10)) - 1.3
    assert out["clearance_mm"] == pytest.approx(gap, abs=0.01)


def test_flags_are_an_enum_with_string_values():
    # the vocabulary is an interface: a value is only ever added (overstrained: 0.2.0)
    assert {f.value for f in Flag} == {"unstable", "through_base", "through_platform",
                                       "rod_contact", "distant_branch", "overstrained"}
    assert Flag("unstable") is Flag.UNSTABLE and str(Flag.ROD_CONTACT) == "rod_contact"


def test_solutions_are_immutable(prototype):
    s = prototype.forward([0.406] * 6)
    with pytest.raises(ValueError):
        s.lengths[0] = 1.0
    with pytest.raises(ValueError):
        s._x[0, 0] = 1.0
    with pytest.raises(TypeError):
        s.residual_blocks["force_N"] = 0.0
    with pytest.raises(AttributeError):
        s.status = Status.MAX_ITER


def test_rod_contact_and_clearance_by_an_independent_distance():
    """Two legs bent towards each other until they touch: the verdict's clearance (the
    polyline distance, refined on a grid 8x finer near contact) equals the test's own
    brute-force distance between densely sampled centrelines minus the two radii, and
    rod_contact is flagged exactly when it is negative."""
    d = pcm.load_design()
    for position in ([0, 0, 0.4], [0.0, 0.0, 0.25]):
        s = d.inverse(position, np.radians([0, 0, 35.0]))
        if not s.converged:
            continue
        fine = s.rod_states(steps=400)
        r = d.legs[0].rod.diameter / 2
        best = np.inf
        for i in range(6):
            for j in range(i + 1, 6):
                a, b = fine[i]["p"], fine[j]["p"]
                dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min()
                best = min(best, dist - 2 * r)
        # the sampled distance over-estimates by at most the spacing (0.5 mm sampled);
        # the verdict's polyline distance lies between the true one and the sample's
        assert s.clearance == pytest.approx(best, abs=0.6e-3)
        assert (Flag.ROD_CONTACT in s.flags) == (s.clearance < 0)


def test_chain_schur_compliance_equals_the_full_dense_solve(prototype):
    """The platform compliance from a chain's compiled Schur complement (per-leg LU of
    the structured blocks in the kernels, pcm.engine.kernels.sweeps) equals the one this test
    solves from the dense Jacobian of the same state (jacobian_dense; the whole system
    [leg unknowns, pose] by numpy, lengths held), to 1e-9 relative, on an IK path with
    a load."""
    d = prototype
    first = d.inverse([0.0, 0.0, 0.4], force=[0.5, 0.0, -2.0])
    given = np.zeros((6, 12))
    given[:, 6:] = np.c_[np.linspace(0, 0.02, 6), np.zeros(6), np.linspace(0.4, 0.38, 6),
                         np.zeros((6, 2)), np.radians(np.linspace(0, 15, 6))]
    c = statics.chain(first, given, verdicts=True)
    assert c.converged.all()
    nx = int(sum(packing.leg_sizes(d)))
    for j in range(1, 6):
        st = c.state(j)
        _, J = statics.jacobian(st)
        Jx = np.c_[J[:, :nx], J[:, nx + 6:]]
        sc = packing.scales(d, st.lengths)
        dr = np.zeros((nx + 6, 6))
        dr[nx:nx + 3, :3] = -np.eye(3) / sc[1]
        dr[nx + 3:, 3:] = -np.eye(3) / sc[2]
        dx = -np.linalg.solve(Jx, dr)[nx:]
        ref = np.vstack([dx[:3] * sc[0], st.R @ dx[3:]])
        got = verdicts.compliance_from_schur(c.verdicts["schur"][j], d.held_mask,
                                             c.verdicts["scales"][j], c.R[j])
        assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()


def test_stability_of_schur_on_a_stack_and_alone():
    """The platform test on stacked Schur complements, against values worked by hand:
    S = I with scales [l, fs, ms] = [0.4 m, 2 N, 0.8 N m] gives the compliance diag(l /
    fs, 1 / ms) and the scaled stiffness diag(l^2 fs / l, ms) = diag(0.8, 0.8): stable;
    a singular S (a neutral mode) and a NaN one (a singular leg block) give 0 then NaN,
    not stable; a conjugate point makes the first unstable too. Each alone as in the
    stack."""
    sc = np.array([0.4, 2.0, 0.8])
    S = np.stack([np.eye(6), np.diag([1.0, 1, 1, 1, 1, 0]), np.full((6, 6), np.nan)])
    held = np.zeros(6, dtype=bool)
    stable, eig = verdicts.stability_of_schur(S, np.zeros((3, 6), int), held, sc, np.eye(3))
    assert stable.tolist() == [True, False, False]
    assert np.allclose(eig[0], 0.8, rtol=1e-14)
    for q in (1, 2):
        assert eig[q, 0] == 0.0 and np.isnan(eig[q, 1:]).all()
    ncp = np.zeros(6, int)
    ncp[2] = 1
    assert not verdicts.stability_of_schur(S[0], ncp, held, sc, np.eye(3))[0]
    for q in range(3):
        st, e = verdicts.stability_of_schur(S[q], np.zeros(6, int), held, sc, np.eye(3))
        assert st == stable[q] and np.array_equal(e, eig[q], equal_nan=True)
