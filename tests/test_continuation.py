"""Pseudo-arclength continuation, limit points and snap-through (issue 4), and the
agreement of the three ways pcm finds a critical load: the load sweep, `pcm buckle`
(sweep + bisection) and continuation."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.continuation import continuation
from pcm.analysis.loading import critical_load, load_sweep
from pcm.analysis.stability import stability
from pcm.app.cli import main
from pcm.app.paper import TABLE_I_LENGTHS_MM

ARCH = Path(__file__).parents[1] / "examples" / "buckling" / "snap_arch.toml"
DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def arch():
    d = pcm.load_design(ARCH)
    return d, continuation(d, d.nominal_lengths, DOWN, 60.0)


def test_path_goes_round_both_folds_of_the_arch(arch):
    """The shallow arch's path of equilibria rises to a limit point, falls (unstable)
    through the flat state, turns again at a second limit point and rises on the
    inverted, stable arch: load stepping cannot pass the first fold, continuation does.
    Stability (platform stiffness eigenvalues) is lost and regained exactly where the
    load turns (theory: at a fold of a load-controlled conservative system the tangent
    stiffness is singular), to 1e-3 of the fold load."""
    d, br = arch
    assert len(br.limit_points) == 2
    hi, lo = br.limit_points
    assert 25.0 < hi < 35.0 and 0.0 < lo < hi
    assert [c[1] for c in br.stability_changes] == ["lost", "regained"]
    lost, regained = br.stability_changes[0][0], br.stability_changes[1][0]
    assert lost == pytest.approx(hi, rel=1e-3)
    assert regained == pytest.approx(lo, rel=1e-3)
    assert br.position[-1, 2] < 0.0  # the arch is inverted at the end of the path
    assert all(s.converged for s in br.solutions)


def test_snap_through_target(arch):
    """At the limit point the robot jumps to the inverted arch at the same load: the jump
    target is stable, below the base line (z < 0), carries the fold's load, and `pcm
    buckle`'s own search (FK from the fold, or continuation round it) finds the same
    state."""
    d, br = arch
    j = br.jump
    assert j is not None and j.converged and stability(j).stable
    assert j.position[2] < 0.0
    assert float(j.force @ DOWN) == pytest.approx(br.stability_changes[0][0], rel=1e-9)
    c = critical_load(d, d.nominal_lengths, DOWN, 60.0)
    assert c.kind == "limit point"
    assert c.jump is not None
    # the same equilibrium at (nearly) the same load: on the inverted arch z changes by
    # 0.03 mm/N, so the two agree within 1e-6 mm plus 0.1 mm/N times their load gap
    dz = abs(c.jump.position[2] - j.position[2]) * 1e3
    dl = abs(float(c.jump.force @ DOWN) - float(j.force @ DOWN))
    assert dz < 1e-6 + 0.1 * dl


def test_three_methods_agree_on_the_arch(arch):
    """The critical load of the arch from continuation (where stability is lost), from
    bisection on warm-started FK solves (`pcm buckle`) and the bracket of a plain load
    sweep agree: the first two within 1e-3 relative, and the sweep's last stable step
    is below and its first failed step above them."""
    d, br = arch
    c = critical_load(d, d.nominal_lengths, DOWN, 60.0)
    lost = br.stability_changes[0][0]
    assert c.critical_load == pytest.approx(lost, rel=1e-3)
    sw = load_sweep(d, d.nominal_lengths, DOWN, 60.0, steps=30)
    ok = sw.converged & sw.stable
    k = int(np.argmin(ok))
    assert sw.loads[k - 1] <= c.critical_load <= sw.loads[k]
    assert not sw.converged[k]  # past the fold there is no equilibrium nearby


@pytest.mark.parametrize("config, kind, fmax", [(1, "bifurcation", 60.0),
                                                (4, "limit point", 30.0),
                                                (5, "bifurcation", 30.0)])
def test_table_I_critical_loads_agree(prototype, config, kind, fmax):
    """Table I configurations 1, 4 and 5 under a downward force through the platform
    origin: `pcm buckle`'s critical load and the load where continuation loses stability
    agree within 1e-3 relative, a plain 30-step load sweep brackets them, and the
    verdicts agree. Configuration 4 is a limit point (the path turns back: the prototype
    snaps); in configuration 5 stability is lost while the load still rises (a
    bifurcation), 0.11% below the fold that follows it; configuration 1 is a
    bifurcation with no fold near it."""
    L = TABLE_I_LENGTHS_MM[config - 1] * 1e-3
    c = critical_load(prototype, L, DOWN, fmax, steps=30)
    br = continuation(prototype, L, DOWN, 1.2 * c.critical_load, max_points=100)
    lost = next(lam for lam, what, _ in br.stability_changes if what == "lost")
    assert c.kind == kind
    assert c.critical_load == pytest.approx(lost, rel=1e-3)
    sw = load_sweep(prototype, L, DOWN, fmax, steps=30)
    k = int(np.argmin(sw.converged & sw.stable))
    assert sw.loads[k - 1] <= c.critical_load <= sw.loads[k]
    if config == 1:
        assert not any(abs(f - lost) < 0.05 * lost for f in br.limit_points)
        return
    # both paths have a fold just above: the refined loss of stability coincides with it
    # (1e-6 relative; measured 1e-11) at a limit point, and comes before it (measured by
    # 0.11%) at the bifurcation
    fold = min(f for f in br.limit_points if f >= lost * (1 - 1e-6))
    gap = (fold - lost) / fold
    assert gap < 1e-6 if kind == "limit point" else gap > 5e-4


def test_cli_load_continuation_json(capsys):
    """`pcm load --continuation --json`, in-process: the path, its limit points, the
    stability changes and the jump, in CLI units. The path passes the unstable stretch
    between the folds, so the result is flagged (exit 3), and the points flagged
    "unstable" are exactly those with stable false."""
    code = main(["load", "--design", str(ARCH), "--lengths", "100.124922", "100.124922",
                 "--direction", "0", "0", "-1", "--max", "60", "--continuation", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 3
    assert all(("unstable" in p["flags"]) == (not p["stable"]) for p in out["points"])
    assert any(not p["stable"] for p in out["points"])
    assert len(out["limit_points_N"]) == 2
    assert 25.0 < out["limit_points_N"][0] < 35.0
    assert out["jump"]["position_mm"][2] < 0.0
    assert out["points"][0]["load_N"] == 0.0 and out["points"][0]["stable"]


def test_cli_buckle_subprocess(tmp_path):
    """`pcm buckle` as a subprocess on the user's design file: the pinned-pinned column's
    critical load within 1e-3 of pi^2 EI / L^2, a mode figure written."""
    f = Path(__file__).parents[1] / "examples" / "buckling" / "euler_pinned_pinned.toml"
    png = tmp_path / "mode.png"
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "buckle", "--design", str(f),
                        "--lengths", "300", "--direction", "0", "0", "-1", "--max", "30",
                        "--json", "--out", str(png)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    EI = pcm.load_design(f).legs[0].rod.EI
    assert out["critical_load_N"] == pytest.approx(np.pi**2 * EI / 0.3**2, rel=1e-3)
    assert out["kind"] == "bifurcation" and out["legs_buckled"] == [1]
    assert png.stat().st_size > 10_000


def test_branch_switching_at_the_sway_arch_bifurcation():
    """The sway arch (examples/buckling/sway_arch.toml) loses stability at a symmetric
    bifurcation, not a fold: `pcm buckle` and continuation of the symmetric path agree on
    the load (1e-3) and the path still rises there. Switching branch along the buckling
    mode (a sideways sway with a tilt about x) gives a path off the symmetry plane
    (|y| > 1 mm) that starts just above the critical load and is stable (a supercritical
    pitchfork: Koiter's exchange of stability). The two directions of the mode give
    mirror images: y and rx change sign, the loads and z agree within 1e-9."""
    from pcm.analysis.continuation import switch_branch
    d = pcm.load_design(ARCH.with_name("sway_arch.toml"))
    L = d.nominal_lengths
    c = critical_load(d, L, DOWN, 100.0)
    assert c.kind == "bifurcation"
    main_path = continuation(d, L, DOWN, 100.0, max_points=40)
    lost = next(lam for lam, what, _ in main_path.stability_changes if what == "lost")
    assert c.critical_load == pytest.approx(lost, rel=1e-3)
    assert not any(abs(f - lost) < 0.05 * lost for f in main_path.limit_points)
    up = switch_branch(d, L, DOWN, c.solution, 100.0, ds=0.1, max_points=4)
    down = switch_branch(d, L, DOWN, c.solution, 100.0, ds=0.1, max_points=4, sign=-1.0)
    first = up.solutions[0]
    assert abs(first.position[1]) > 1e-3
    assert c.critical_load < up.loads[0] < 1.05 * c.critical_load
    assert up.stable.all()
    assert np.abs(up.loads - down.loads).max() < 1e-9 * up.loads.max()
    assert np.abs(up.position[:, 2] - down.position[:, 2]).max() * 1e3 < 1e-9
    assert np.abs(up.position[:, 1] + down.position[:, 1]).max() * 1e3 < 1e-9
    assert np.abs(up.rotvec[:, 0] + down.rotvec[:, 0]).max() < 1e-9


@pytest.mark.parametrize("path", sorted(ARCH.parent.glob("*.toml")), ids=lambda p: p.stem)
def test_buckling_examples_check(capsys, path):
    """Every design in examples/buckling/ passes `pcm design check`: forward kinematics
    at its nominal lengths returns its nominal pose (1e-3 mm; the guided ones get no IK,
    the others' IK lengths match the nominal ones within 1e-3 mm)."""
    assert main(["design", "check", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    m = info
    assert info["converged"]
    assert m["fk_position_minus_nominal_mm"] < 1e-3
    guided = bool(pcm.load_design(path).platform_held)
    assert (m["ik_lengths_minus_nominal_mm"] is None) == guided
    if not guided:
        assert m["ik_lengths_minus_nominal_mm"] < 1e-3


def test_cli_buckle_branch_json(capsys, tmp_path):
    """`pcm buckle --branch FIG.png --json` on the sway arch: a bifurcation, and the branch
    leaving it, stable, starting just above the critical load, off the symmetry plane;
    the figure is written."""
    sway = ARCH.with_name("sway_arch.toml")
    png = tmp_path / "branch.png"
    code = main(["buckle", "--design", str(sway), "--lengths", "101.980390", "101.980390",
                 "--direction", "0", "0", "-1", "--max", "100", "--branch", str(png),
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["kind"] == "bifurcation"
    b = out["branch"]["points"]
    assert out["critical_load_N"] < b[0]["load_N"] < 1.05 * out["critical_load_N"]
    assert all(p["stable"] for p in b) and abs(b[0]["position_mm"][1]) > 1.0
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("extra", [["--out", "no/such/dir/f.png"], ["--csv", ""],
                                   ["--branch", "no/such/dir/b.png"]])
def test_cli_loading_unwritable_outputs_exit_2_at_once(capsys, extra):
    """An output path in a missing folder is refused before the computation: exit 2,
    one line naming the flag."""
    cmd = "buckle" if extra[0] == "--branch" else "load"
    code = main([cmd, "--lengths"] + ["406"] * 6 + ["--direction", "0", "0", "-1",
                                                   "--max", "5", "--load-steps", "2"] + extra)
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and extra[0] in err


@pytest.mark.parametrize("m", [5, 54])
def test_tangent_is_the_svd_null_vector(m):
    """The path tangent with a previous one (an LU solve of [A; prev]) is A's unit null
    vector that LAPACK's SVD gives (numpy.linalg.svd, the last right singular vector),
    oriented along prev, for random (m, m + 1) matrices and a prev 60 degrees off it."""
    from pcm.analysis.continuation import _tangent
    rng = np.random.default_rng(m)
    A = rng.normal(size=(m, m + 1))
    null = np.linalg.svd(A)[2][-1]
    side = rng.normal(size=m + 1)
    side -= (side @ null) * null
    side /= np.linalg.norm(side)
    for sign in (1.0, -1.0):
        prev = sign * (0.5 * null + np.sqrt(0.75) * side)
        t = _tangent(A, prev)
        assert abs(np.linalg.norm(t) - 1.0) < 1e-14
        assert t @ prev > 0
        assert np.abs(t - sign * null).max() < 1e-12 * np.linalg.cond(A)
        assert np.abs(A @ t).max() < 1e-13 * np.abs(A).max() * m
