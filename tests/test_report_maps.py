"""The design report's workspace maps grow until the workspace's boundary lies inside
them (issue 32, item 4), and their figures draw that boundary.

The workspace of a map is its usable points: converged and carrying no flag
(pcm.analysis.workspace.usable). Before this change the report drew fixed maps (the
prototype's over +-43 mm in x and y, +-60 mm in z and +-15 deg; the tripod's over
+-38 mm in z and +-15 deg) whose 81 points were all usable (measured at 1c553a4, all six
maps): they never showed where the workspace ends. The maps here run on 5 x 5 grids
(every other point of the report's 9 x 9: the same ranges, at a third of the solves).
"""

import types

import numpy as np
import pytest
from matplotlib.contour import ContourSet

import pcm
from pcm.analysis import workspace
from pcm.analysis.reference import with_reference
from pcm.analysis.workspace import open_coordinates, usable, workspace_slice_to_boundary
from pcm.app import design_report, plot
from pcm.app.report_writer import ReportWriter
from pcm.model.design import load_design

from .test_design_report import EXAMPLES, table_after

GRID = 5
TRIPOD = next(p for p in EXAMPLES if p.stem == "tripod")


def _maps(design):
    """{vary: the final slice} of the report's maps of ``design`` (its own plan, ranges
    and limits: design_report._map_args), on GRID x GRID grids."""
    design = with_reference(design, pose=True)
    free, pairs = design_report._map_plan(design)
    out = {}
    for vary in pairs:
        args, kw = design_report._map_args(design, vary, GRID, free, None)
        out[vary] = workspace_slice_to_boundary(*args, **kw)
    return design, out


@pytest.fixture(scope="module")
def prototype_maps():
    return _maps(pcm.load_design())


@pytest.fixture(scope="module")
def tripod_maps():
    return _maps(load_design(TRIPOD))


def _ring(a):
    """The border ring of a 2-D array (its first and last rows and columns)."""
    return np.concatenate([a[0], a[-1], a[1:-1, 0], a[1:-1, -1]])


def _half(values):
    return (values[-1] - values[0]) / 2


@pytest.mark.parametrize("which", ["prototype_maps", "tripod_maps"])
def test_the_maps_end_inside_the_workspace_boundary(which, request):
    """The built-in prototype (6 legs: x-y, x-z, rx-ry) and the 3-leg tripod example
    (rx-ry, z-rx, z-ry): every final map holds usable and unusable points, and some
    unusable points lie on its border ring, so the boundary between them is inside the
    map. Each map grew past its starting range along some coordinate (the starting maps
    were all usable: the module's docstring), and a coordinate still open (its edges all
    usable) has reached its limit (design_report._map_limits). Measured on 5 x 5: the
    prototype's x-y ends at +-172 mm in both, the tripod's rx-ry at the 90 deg limit."""
    design, maps = request.getfixturevalue(which)
    assert len(maps) == 3
    for vary, ws in maps.items():
        good = usable(ws)
        assert good.any() and not good.all(), vary
        assert not _ring(good).all(), vary
        assert good[GRID // 2, GRID // 2], vary          # the nominal pose is usable
        (ra, _), (rb, _) = design_report._slice_ranges(design, vary)
        start = ((ra[1] - ra[0]) / 2, (rb[1] - rb[0]) / 2)
        halves = (_half(ws.a), _half(ws.b))
        assert any(h > 1.5 * s for h, s in zip(halves, start)), vary
        limits = design_report._map_limits(design, vary)
        for is_open, h, limit in zip(open_coordinates(ws), halves, limits):
            assert not is_open or h == pytest.approx(limit), vary
        assert design_report._boundary(ws).startswith("inside the map"), vary


def test_the_growth_doubles_only_open_coordinates_up_to_their_limits(monkeypatch):
    """workspace_slice_to_boundary on a synthetic workspace |a| <= 0.3 (b unbounded),
    starting at +-0.1 x +-0.1 on 5 x 5 grids, limits 1 x 1, 4 growths. By hand: +-0.1 and
    +-0.2 are all usable, so both grow; at +-0.4 the a edges (a = +-0.4) are unusable
    while b's edges are usable but for their corners, so only b grows: +-0.8, then the
    limit 1.0, where it stops open. With 1 growth: +-0.2 x +-0.2, both still open."""
    ranges = []

    def fake(design, vary, a_range, b_range, grid, **kw):
        ranges.append((a_range[1], b_range[1]))
        a = np.linspace(*a_range, grid)
        ok = np.repeat((np.abs(a) <= 0.3 + 1e-12)[:, None], grid, axis=1)
        return types.SimpleNamespace(converged=ok, flags=None, vary=vary,
                                     a=a, b=np.linspace(*b_range, grid))

    monkeypatch.setattr(workspace, "workspace_slice", fake)
    ws = workspace_slice_to_boundary(None, ("x", "y"), (-0.1, 0.1), (-0.1, 0.1), 5,
                                     limits=(1.0, 1.0), growths=4)
    assert np.allclose(ranges, [(0.1, 0.1), (0.2, 0.2), (0.4, 0.4), (0.4, 0.8),
                                (0.4, 1.0)])
    assert open_coordinates(ws) == (False, True) and ws.b[-1] == pytest.approx(1.0)
    ranges.clear()
    ws = workspace_slice_to_boundary(None, ("x", "y"), (-0.1, 0.1), (-0.1, 0.1), 5,
                                     limits=(1.0, 1.0), growths=1)
    assert np.allclose(ranges, [(0.1, 0.1), (0.2, 0.2)])
    assert open_coordinates(ws) == (True, True)


def test_usable_points_and_open_coordinates():
    """Any flag makes a point unusable (distant_branch and overstrained too), as does
    not converging. A corner alone closes no coordinate on a 3 x 3 grid (it lies on both
    coordinates' edges); a middle edge point closes its own; on 2 x 2 an edge is its
    corners."""
    ok = np.ones((3, 3), bool)
    flags = [[() for _ in range(3)] for _ in range(3)]
    ws = types.SimpleNamespace(converged=ok.copy(), flags=flags)
    assert usable(ws).all() and open_coordinates(ws) == (True, True)
    flags[0][0] = ("distant_branch",)                    # a corner
    assert not usable(ws)[0, 0] and open_coordinates(ws) == (True, True)
    flags[1][2] = ("overstrained",)                      # the middle of a b edge
    assert open_coordinates(ws) == (True, False)
    ws.converged[2, 1] = False                           # the middle of an a edge
    assert open_coordinates(ws) == (False, False)
    small = types.SimpleNamespace(converged=np.array([[True, True], [True, False]]),
                                  flags=None)
    assert open_coordinates(small) == (False, False)


def test_the_map_section_says_where_the_boundary_is(tripod_maps, tmp_path, monkeypatch):
    """The report's map section on the tripod (its maps taken from the fixture): the
    table's "workspace boundary" column says "inside the map" for each map (the test
    above), its ranges are the final slices' (rx-ry: the 90 deg limit, MAX_TILT_DEG), the
    text states the growth rule and the summary counts 3 of 3 maps with the boundary
    inside."""
    design, maps = tripod_maps
    monkeypatch.setattr(design_report, "workspace_slice_to_boundary",
                        lambda d, vary, *a, progress=None, **kw: maps[vary])
    r = ReportWriter.start(tmp_path, design, None)
    r.shared["grid"] = GRID
    r.run("Workspace maps", design_report._workspace_maps)
    r.run("Design summary", design_report._summary)
    r.write()                       # swaps the report's new folder in: none left behind
    md = "\n".join(r.md)
    assert "Not computed" not in md
    rows = table_after(md, "| map | range")
    assert [row[0] for row in rows] == ["rx-ry", "z-rx", "z-ry"]
    assert all(row[5] == "inside the map" for row in rows)
    assert rows[0][1] == "-90 to 90 deg x -90 to 90 deg"
    assert "its half-range doubles, up to 4 times" in md
    assert "the workspace's boundary inside 3 of 3 maps" in md
    assert len(r.figs) == 3


def test_the_figure_draws_the_boundary_on_every_panel(prototype_maps):
    """figure_workspace on the prototype's final x-y map: a legend entry "workspace
    boundary" and, on each of the 12 panels (6 legs, lengths and tensions), one line
    contour at 0.5 of the usable mask; a map with every point usable draws none."""
    _, maps = prototype_maps
    ws = maps[("x", "y")]
    fig = plot.figure_workspace(ws)
    assert "workspace boundary" in [t.get_text() for t in fig.legends[0].get_texts()]
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == 12
    for ax in panels:
        lines = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled]
        assert len(lines) == 1 and list(lines[0].levels) == [0.5]
    all_good = types.SimpleNamespace(vary=ws.vary, a_values=ws.a_values,
                                     b_values=ws.b_values, lengths_mm=ws.lengths_mm,
                                     tensions_N=ws.tensions_N,
                                     converged=np.ones(ws.converged.shape, bool))
    all_good.lengths_mm = np.nan_to_num(all_good.lengths_mm, nan=400.0)
    all_good.tensions_N = np.nan_to_num(all_good.tensions_N)
    fig = plot.figure_workspace(all_good)
    assert not fig.legends
    assert not any(isinstance(c, ContourSet) and not c.filled
                   for ax in fig.axes for c in ax.collections)


def test_every_usable_point_is_the_cold_solution_at_its_pose(prototype):
    """A slice continues each point only from the grid neighbour visited just before it:
    on the prototype's rx-ry slice over +-30 deg (a third of it unreachable), every
    usable point's lengths are those of a cold inverse kinematics at its pose, to
    1e-6 mm. Continued from the last point that converged, beyond a gap, a point there
    followed another branch round the gap (rx = -22.5, ry = -15 deg: leg 1 at 1426 mm,
    unflagged, where the robot's own answer is 459.8 mm)."""
    ws = workspace.workspace_slice(prototype, ("rx", "ry"), np.radians([-30, 30]),
                                   np.radians([-30, 30]), 9)
    good = usable(ws)
    assert 0 < good.sum() < good.size
    for i, j in zip(*np.nonzero(good)):
        pose = ws.inputs[i, j]
        cold = prototype.inverse(pose[:3], pose[3:]).check()
        assert np.abs(ws.lengths_mm[i, j] - cold.lengths * 1e3).max() <= 1e-6
