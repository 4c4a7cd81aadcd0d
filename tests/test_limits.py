"""The checks the CLI used to make itself, reached from Python: every range is refused by
the library function that takes it, with a ParameterError (a ValueError) naming the
keyword; the free-set policy, the metres hint and the mm/deg/N*mm conversions are
library calls (issue 31 item 4)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.continuation import continuation
from pcm.analysis.freesets import ik_free
from pcm.analysis.loading import critical_load, load_sweep
from pcm.analysis.workspace import workspace_slice
from pcm.io import files, not_converged, units
from pcm.model.limits import MAX_STEPS, ParameterError, PcmWarning, UnitsHint, check_steps
from pcm.solver.statics import forward, inverse

EXAMPLES = Path(__file__).parents[1] / "examples" / "designs"
L0 = np.full(6, 0.406)


def _refused(param, match, call, *a, **kw):
    with pytest.raises(ParameterError, match=match) as e:
        call(*a, **kw)
    assert e.value.param == param and isinstance(e.value, ValueError)
    assert str(e.value).startswith(f"{param}: ")
    return e.value


@pytest.mark.parametrize("steps", [0, -3, MAX_STEPS + 1])
def test_forward_and_inverse_refuse_steps_out_of_range(prototype, steps):
    e = _refused("steps", f"must be 1..{MAX_STEPS}, got {steps}", forward, prototype, L0,
                 steps=steps)
    assert e.named("--steps") == f"--steps: must be 1..{MAX_STEPS}, got {steps}"
    _refused("steps", "must be 1", inverse, prototype, [0, 0, 0.4], steps=steps)


def test_forward_names_the_leg_count(prototype):
    _refused("lengths", "'prototype' has 6 legs, got 2 lengths", forward, prototype, [0.4, 0.4])


def test_inverse_checks_prescribed_lengths_and_free_coordinates(prototype):
    octo = pcm.load_design(EXAMPLES / "octo.toml")
    p = [0.0, 0.0, 0.3]
    for given, words in [((), "give 2 lengths"), ([(7, 0.3)], "got 1"),
                         ([(9, 0.3), (8, 0.3)], "numbered 1..8, got 9"),
                         ([(7, 0.3), (7, 0.31)], "leg 7 given twice"),
                         ({7: -1.0, 8: 0.3}, "leg 7 length must be finite and > 0")]:
        e = _refused("lengths", words, inverse, octo, p, lengths=given)
        assert "lengths={" not in str(e)
    e = _refused("lengths", "redundantly actuated", inverse, octo, p)
    assert "give 2 --fixed-length" in e.named("--fixed-length")
    _refused("lengths", "more than 6 legs", inverse, prototype, [0, 0, 0.4], lengths={1: 0.4})
    e = _refused("free", "fewer than 6 legs", inverse, octo, p, free=("x",))
    assert "free=" not in str(e)
    # (leg, length) pairs are as good as a dict
    a = inverse(octo, p, lengths=[(7, 0.3), (8, 0.3)], verdicts=False)
    b = inverse(octo, p, lengths={7: 0.3, 8: 0.3}, verdicts=False)
    assert a.converged and np.array_equal(a.lengths, b.lengths)


def test_ik_free_checks_and_warns():
    quad = pcm.load_design(EXAMPLES / "quad.toml")
    assert ik_free(quad) == ("x", "y")
    _refused("free", "exactly 2 pose coordinates free, got rz", ik_free, quad, ("rz",))
    _refused("free", "exactly 2", ik_free, quad, ("x", "x"))
    _refused("free", "6 legs, so inverse", ik_free, pcm.load_design(), ("x",))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert ik_free(quad, ("rz", "x")) == ("rz", "x")
    (w,) = [w for w in caught if issubclass(w.category, PcmWarning)]
    assert w.message.param == "free" and "condition number" in str(w.message)
    assert w.message.named("--free").startswith("--free rz x: the lengths control")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ik_free(quad, ("x", "y")) == ("x", "y")        # well controlled: silent


def test_analyses_refuse_their_ranges(prototype):
    _refused("grid", "expected 2..201 points, got 1", workspace_slice, prototype, ("x", "y"),
             (-0.01, 0.01), (-0.01, 0.01), 1)
    _refused("grid", "got 202", workspace_slice, prototype, ("x", "y"), (-0.01, 0.01),
             (-0.01, 0.01), 202)
    _refused("steps", "must be 1", workspace_slice, prototype, ("x", "y"), (-0.01, 0.01),
             (-0.01, 0.01), 2, steps=0)
    down = [0.0, 0.0, -1.0]
    for steps in (0, 10_001):
        _refused("steps", f"expected 1..10000, got {steps}", load_sweep, prototype, L0, down,
                 1.0, steps)
        _refused("steps", "expected 1..10000", critical_load, prototype, L0, down, 1.0, steps)
    _refused("max_points", "expected 2..100000, got 1", continuation, prototype, L0, down, 1.0,
             max_points=1)


def test_modes_count_and_dynamics_steps(prototype):
    from pcm.solver import dynamics
    from pcm.solver.modes import modes
    sol = forward(prototype, L0, verdicts=False)
    for count in (0, 25):
        _refused("count", f"expected 1..24, got {count}", modes, sol, count)
    _refused("steps", "must be even, 2..1000, got 7", check_steps, 7, even=True)
    _refused("steps", "must be even", dynamics.simulate, prototype, L0, 0.01, 0.02, steps=2000)


def test_report_and_serve_refuse_before_doing_anything(tmp_path):
    from pcm.app import serve
    from pcm.app.report import build_report
    out = tmp_path / "never"
    _refused("grid", "expected 2..201, got 1", build_report, out, grid=1)
    _refused("grid", "expected 2..201, got 202", build_report, out, grid=202)
    _refused("load_steps", "expected 1..10000, got 0", build_report, out, load_steps=0)
    _refused("jobs", "expected at least 1, got 0", build_report, out, jobs=0)
    assert not out.exists()
    _refused("port", "expected 0..65535, got 70000", serve.run, pcm.load_design(), port=70000)


def test_units_in_one_place(prototype):
    assert units.m_from_mm([406.0]) == pytest.approx([0.406])
    assert units.moment_from_Nmm([0, 0, 50]) == pytest.approx([0, 0, 0.05])
    assert units.moment_from_Nmm(None) is None
    assert units.pose_from_mm_deg(np.array([[1, 2, 400, 180, 0, 90]])) == pytest.approx(
        np.array([[1e-3, 2e-3, 0.4, np.pi, 0, np.pi / 2]]))
    assert units.load_from_N_Nmm([1, 2, 3, 1000, 0, 0]) == pytest.approx([1, 2, 3, 1, 0, 0])
    assert units.pose_coordinate_from_user("rx", [90.0]) == pytest.approx([np.pi / 2])
    assert units.fixed_lengths_from_mm([(7.0, 300.0)]) == [(7, 0.3)]
    assert units.fixed_lengths_from_mm(None) is None
    _refused("lengths", "leg 7 length must be > 0 mm, got -3", units.fixed_lengths_from_mm,
             [(7.0, -3.0)])


def test_the_metres_hint(prototype):
    with pytest.warns(UnitsHint) as caught:
        assert units.lengths_from_mm([0.406] * 6, prototype) == pytest.approx([0.406e-3] * 6)
    hint = caught[0].message
    assert hint.param == "lengths" and hint.named("--lengths").startswith(
        "--lengths is in mm, and these values look like metres")
    assert "did you mean --lengths 406 406" in hint.named("--lengths")
    assert units.metres_hint("position", [0, 0, 400], prototype) is None
    assert units.metres_hint("position", [0.5, 0, 400], prototype) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        units.lengths_from_mm([406.0] * 6, prototype)


def test_files_and_failures_name_their_parameter(tmp_path):
    _refused("csv", "cannot write", files.writing, "csv", tmp_path / "no" / "t.csv",
             lambda p: open(p, "w"))
    _refused("poses", "cannot read", files.reading, "poses", lambda: open(tmp_path / "none"))
    _refused("out", "no such folder", files.check_folders, {"out": str(tmp_path / "no" / "f.png"),
                                                            "csv": None})
    assert not_converged([True, True], "rows") is None
    assert not_converged([True, False, False], "rows", True, "went on") == \
        "2 of 3 rows did not converge (rows 2, 3; marked in the output, went on)"
