"""Figures: rendered headless (Agg) and checked as pictures, and the rods are where the
model puts them."""

import matplotlib

matplotlib.use("Agg")

import types

import matplotlib.image
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from mpl_toolkits.mplot3d import proj3d

from pcm.app import plot
from pcm.solver import dynamics

from .test_dynamics import one_leg, pulse

CONFIG_4_MM = np.array([406, 406, 426, 406, 406, 426])


@pytest.fixture(scope="module")
def fk(prototype):
    return prototype.forward(CONFIG_4_MM * 1e-3).check()


@pytest.fixture(scope="module")
def ik(prototype):
    return prototype.inverse([0, 0, 0.4], np.radians([5, 0, 10])).check()


def assert_picture(path, most=0.85):
    """The PNG at ``path`` is a real picture: varied pixels, no single colour covering
    more than the fraction ``most`` of it (a line plot is mostly white paper), and some
    coloured data drawn (empty axes are only white, grey and black)."""
    img = matplotlib.image.imread(path)[..., :3]
    assert img.ndim == 3 and min(img.shape[:2]) > 100
    assert img.std() > 0.05
    q = np.round(img.reshape(-1, 3) * 255).astype(np.int64)
    _, counts = np.unique(q[:, 0] << 16 | q[:, 1] << 8 | q[:, 2], return_counts=True)
    assert counts.max() / counts.sum() < most
    assert (img.max(axis=-1) - img.min(axis=-1) > 0.25).mean() > 0.003


def render(fig):
    """Draw ``fig`` with Agg at its own dpi: (H, W, 3) RGB floats in [0, 1], row 0 on top."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3] / 255.0


def pixel_of(ax, point_mm, height):
    """(row, col) in the rendered buffer of a 3-D point (mm), via the axes' projection."""
    x, y, _ = proj3d.proj_transform(*point_mm, ax.get_proj())
    px, py = ax.transData.transform((x, y))     # display pixels, origin bottom left
    return int(round(height - py)), int(round(px))


def has_color(img, row, col, color, radius=2, tol=0.08):
    win = img[max(row - radius, 0):row + radius + 1, max(col - radius, 0):col + radius + 1]
    return bool(np.any(np.all(np.abs(win - np.asarray(color)) < tol, axis=-1)))


def test_figure_robot_png_is_a_real_picture(fk, tmp_path):
    fig = plot.figure_robot(fk, title="configuration 4")
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x (mm)", "y (mm)", "z (mm)")
    texts = {t.get_text() for t in ax.texts}
    assert {"1", "2", "3", "4", "5", "6"} <= texts
    path = tmp_path / "robot.png"
    plot.save(fig, path)
    assert_picture(path)


def test_rods_are_drawn_where_the_model_puts_them(fk):
    fig = plot.figure_robot(fk)
    ax = fig.axes[0]
    ax.view_init(elev=15, azim=-70)
    img = render(fig)
    h, w = img.shape[:2]
    assert (h, w) == (round(fig.get_figheight() * fig.dpi), round(fig.get_figwidth() * fig.dpi))
    background = to_rgb("white")
    for i, state in enumerate(fk.rod_states()):
        p = state["p"]
        for k in (len(p) // 3, len(p) // 2):           # two points along each rod
            row, col = pixel_of(ax, p[k] * 1e3, h)
            assert 0 <= row < h and 0 <= col < w
            assert has_color(img, row, col, to_rgb(plot.leg_color(i))), (i, k, row, col)
    # and the check discriminates: a point far from every rod is not leg-coloured
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[1]])
    row, col = pixel_of(ax, lo, h)
    assert not any(has_color(img, row, col, to_rgb(plot.leg_color(i)), radius=1)
                   for i in range(fk.design.n_legs))
    assert not has_color(img, 5, 5, to_rgb(plot.leg_color(0))) and has_color(img, 5, 5, background)


@pytest.mark.parametrize("color_by, unit", [("axial", "(N)"), ("moment", "(N mm)")])
def test_color_by_adds_a_colorbar_with_unit(ik, tmp_path, color_by, unit):
    fig = plot.figure_robot(ik, color_by=color_by)
    assert len(fig.axes) == 2                            # the 3-D axes and the colorbar
    assert fig.axes[1].get_ylabel().endswith(unit)
    plot.save(fig, tmp_path / "c.png")
    assert_picture(tmp_path / "c.png")


def test_color_by_unknown_is_refused(ik):
    with pytest.raises(ValueError, match="color_by"):
        plot.figure_robot(ik, color_by="stress")


def test_figure_configurations_shares_limits(fk, ik, tmp_path):
    fig = plot.figure_configurations([fk, ik, fk], ["configuration 4", "IK", "again"])
    axes = fig.axes
    assert len(axes) == 3 and [a.get_title() for a in axes] == ["configuration 4", "IK", "again"]
    for get in ("get_xlim", "get_ylim", "get_zlim"):
        assert all(np.allclose(getattr(a, get)(), getattr(axes[0], get)()) for a in axes)
    plot.save(fig, tmp_path / "configs.png")
    assert_picture(tmp_path / "configs.png")


def workspace(converged):
    a = np.array([-20.0, 0.0, 20.0])                    # x, mm
    b = np.array([-10.0, 0.0, 10.0])                    # rz, deg
    A, B = np.meshgrid(a, b, indexing="ij")
    legs = np.arange(6)
    lengths = 406 + 0.2 * A[..., None] * np.cos(legs) + 0.3 * B[..., None] * np.sin(legs)
    tensions = 0.05 * A[..., None] * np.sin(legs) - 0.1 * B[..., None] * np.cos(legs)
    return types.SimpleNamespace(vary=("x", "rz"), a_values=a, b_values=b,
                                 lengths_mm=lengths, tensions_N=tensions, converged=converged)


def test_figure_workspace_masks_unconverged_points(tmp_path):
    ok = np.ones((3, 3), bool)
    assert "all 9 points converged" in plot.figure_workspace(workspace(ok)).get_suptitle()
    ok[2, 2] = False
    ws = workspace(ok)
    ws.lengths_mm[2, 2] = 1e5                           # garbage at the unconverged point
    ws.tensions_N[2, 2] = -1e5
    fig = plot.figure_workspace(ws)
    assert "1 of 9 did not converge" in fig.get_suptitle()
    maps = [ax for ax in fig.axes if ax.get_title()]
    bars = [ax for ax in fig.axes if not ax.get_title()]
    assert [ax.get_title() for ax in maps] == [f"leg {i}" for i in range(1, 7)] * 2
    assert [ax.get_ylabel() for ax in bars] == ["leg length (mm)", "tension (N)"]
    assert bars[0].get_ylim()[1] < 500 and bars[1].get_ylim()[0] > -100   # masked out
    assert (maps[0].get_xlabel(), maps[0].get_ylabel()) == ("x (mm)", "rz (deg)")
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["not converged",
                                                                   "workspace boundary"]
    plot.save(fig, tmp_path / "ws.png")
    assert_picture(tmp_path / "ws.png")


def test_figure_workspace_hatches_flagged_regions(tmp_path):
    ok = np.ones((3, 3), bool)
    ws = workspace(ok)
    ws.flags = [[[] for _ in range(3)] for _ in range(3)]
    ws.flags[0][0] = ["unstable"]
    ws.flags[1][2] = ["through_base"]
    fig = plot.figure_workspace(ws)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["unstable", "inadmissible (through a plate, rods in contact)",
                      "workspace boundary"]
    hatches = {h for ax in fig.axes for c in ax.collections
               for h in getattr(c, "hatches", [None]) if h}
    assert hatches == {"////", "xx"}


@pytest.mark.parametrize("n_legs, columns", [(3, 3), (4, 4), (6, 3), (8, 4)])
def test_figure_workspace_fills_its_rows(n_legs, columns):
    ws = workspace(np.ones((3, 3), bool))
    ws.lengths_mm = ws.lengths_mm[..., [i % 6 for i in range(n_legs)]]
    ws.tensions_N = ws.tensions_N[..., [i % 6 for i in range(n_legs)]]
    maps = [ax for ax in plot.figure_workspace(ws).axes if ax.get_title()]
    assert len(maps) == 2 * n_legs
    assert len({ax.get_position().x0.round(3) for ax in maps}) == columns


def test_figure_load_sweep(tmp_path):
    loads = np.linspace(0.0, 3.0, 31)
    disp = np.c_[0.1 * loads, 0.0 * loads, -2.0 * loads**2]
    ok = np.ones(31, bool)
    ok[[5, 25]] = False
    fig = plot.figure_load_sweep(loads, disp, ok, stable=loads < 2.2, critical_N=2.2,
                                 title="sweep")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "load (N)" and ax.get_ylabel() == "centroid displacement (mm)"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:3] == ["x", "y", "z"] and "not converged" in labels
    assert any(lab.startswith("critical load 2.2") for lab in labels)
    assert any(line.get_linestyle() == "--" and np.isfinite(line.get_ydata()).any()
               for line in ax.get_lines()[:6])          # unstable stretches dashed
    plot.save(fig, tmp_path / "sweep.png")
    assert_picture(tmp_path / "sweep.png", most=0.95)
    # without stability or critical load: three solid curves only
    fig = plot.figure_load_sweep(loads, disp, np.ones(31, bool))
    assert [line.get_linestyle() for line in fig.axes[0].get_lines()] == ["-"] * 3


def drawn_tick_labels(axis, limits):
    """The major tick labels of ``axis`` that are drawn: those inside its view ``limits``
    (matplotlib keeps labels for locator ticks beyond the limits, undrawn)."""
    lo, hi = sorted(limits)
    span = 1e-9 * (hi - lo)
    return [label for loc, label in zip(axis.get_majorticklocs(), axis.get_majorticklabels())
            if lo - span <= loc <= hi + span]


def text_boxes(fig):
    """Window extents of every visible, non-empty text of ``fig`` a reader must read:
    the suptitle, each axes' title, axis labels and tick labels (3-D axes: their title
    only, since matplotlib places their projected labels itself) and legend entries."""
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()
    texts = [fig._suptitle] if fig._suptitle else []
    for ax in fig.axes:
        texts += [ax.title] + list(ax.texts)          # ax.texts: e.g. the leg numbers
        if ax.name != "3d":
            texts += [ax.xaxis.label, ax.yaxis.label]
            texts += drawn_tick_labels(ax.xaxis, ax.get_xlim())
            texts += drawn_tick_labels(ax.yaxis, ax.get_ylim())
        legend = ax.get_legend()
        texts += legend.get_texts() if legend else []
    for legend in fig.legends:
        texts += legend.get_texts()
    return [(t.get_text(), t.get_window_extent(renderer)) for t in texts
            if t.get_visible() and t.get_text().strip()]


def assert_no_text_overlap(fig):
    boxes = text_boxes(fig)
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1:]:
            shrunk = box_b.expanded(0.98, 0.98)        # touching edges are not overlaps
            assert not box_a.overlaps(shrunk), f"{a!r} overlaps {b!r}"


@pytest.fixture(scope="module")
def swaying_leg():
    """A real short run (about 0.2 s of computing): the single 250 mm wire of
    tests/test_dynamics.py under a 20 g platform, pushed sideways by a 0.05 s load pulse
    (0.05 N along x, 0.02 N along y), 0.1 s at dt = 1/400 s, no gravity."""
    sim = dynamics.simulate(one_leg(), [0.25], 1 / 400, 0.1, alpha=-0.5,
                            load=pulse([0.05, 0.02, 0, 0, 0, 0], 0.05))
    assert sim.completed, sim.message
    return sim


def test_no_text_overlaps_in_any_figure(fk, ik, swaying_leg):
    loads = np.linspace(0.0, 3.0, 31)
    disp = np.c_[0.1 * loads, 0.0 * loads, -2.0 * loads**2]
    figures = [plot.figure_robot(fk, title="configuration 4"),
               plot.figure_configurations([fk, ik, fk, ik], ["a", "b", "c", "d"]),
               plot.figure_workspace(workspace(np.ones((3, 3), bool))),
               plot.figure_load_sweep(loads, disp, np.ones(31, bool), critical_N=2.2,
                                      title="sweep"),
               plot.figure_lines(loads, {"a (mm)": loads, "b (mm)": loads ** 2},
                                 "load (N)", "length (mm)", title="lines"),
               plot.figure_simulation(swaying_leg)]
    ws = workspace(np.ones((3, 3), bool))
    ws.lengths_mm = ws.lengths_mm[..., [0, 1, 2, 3, 4, 5, 0, 1]]
    ws.tensions_N = ws.tensions_N[..., [0, 1, 2, 3, 4, 5, 0, 1]]
    figures.append(plot.figure_workspace(ws))
    for fig in figures:
        assert len(text_boxes(fig)) >= 7
        assert_no_text_overlap(fig)


def test_overlap_check_sees_crowded_ticks():
    from matplotlib.figure import Figure
    fig = Figure(figsize=(1.5, 1.5))
    ax = fig.add_subplot()
    ax.plot([0, 1000], [0, 1])
    ax.set_xticks(np.linspace(0, 1000, 21))            # 21 labels in an inch: they collide
    with pytest.raises(AssertionError, match="overlaps"):
        assert_no_text_overlap(fig)


def fake_branch(admissible):
    """A folding path: load up to 2 N and back while the centroid sinks, in metres, and
    per point an admissibility verdict."""
    s = np.linspace(0.0, 1.0, len(admissible))
    loads = 2.0 * np.sin(np.pi * s * 0.8)
    position = np.c_[0 * s, 0 * s, 0.4 - 0.05 * s - 0.6 * s ** 8]
    return types.SimpleNamespace(
        loads=loads, position=position, stable=s < 0.4, limit_points=[2.0], jump=None,
        direction=np.array([0, 0, -1.0]),
        solutions=[types.SimpleNamespace(admissible=bool(a)) for a in admissible])


def test_figure_branch_scales_to_the_admissible_states(tmp_path):
    ok = np.arange(40) < 25                         # the last 15 states through the base
    fig = plot.figure_branch(fake_branch(ok), title="branch")
    ax = fig.axes[0]
    disp_mm = (fake_branch(ok).position[:, 2] - 0.4) * 1e3
    lo, hi = ax.get_ylim()
    assert lo > disp_mm.min() / 2 and lo < disp_mm[ok].min() and hi > disp_mm[ok].max()
    assert "runs on over -650 to 0 mm" in ax.get_legend().get_title().get_text()
    assert_no_text_overlap(fig)
    plot.save(fig, tmp_path / "branch.png")
    assert_picture(tmp_path / "branch.png", most=0.95)
    # every state admissible: the axis holds the whole path
    fig = plot.figure_branch(fake_branch(np.ones(40, bool)))
    assert fig.axes[0].get_ylim()[0] <= disp_mm.min()
    assert not fig.axes[0].get_legend().get_title().get_text()


def test_robot_view_leaves_out_the_labels_that_meet_at_the_front_corner(fk):
    """In the default view the x axis's upper end meets the y axis's lower end; the
    prototype's x = 100 and y = -100 labels sat on each other there."""
    fig = plot.figure_robot(fk)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    x = [t.get_text() for t in drawn_tick_labels(ax.xaxis, ax.get_xlim())]
    y = [t.get_text() for t in drawn_tick_labels(ax.yaxis, ax.get_ylim())]
    assert x[-1] == "" and y[0] == "" and all(x[:-1]) and all(y[1:])
    assert x[0] == "\N{MINUS SIGN}50" and y[-1] == "100"


def test_figure_simulation_plots_each_coordinate_from_the_start(swaying_leg):
    """One axes each for x, y and z, sharing the time axis with the tensions: the curve
    is the simulation's own position - position at t = 0 (mm), and the panel's title
    gives the start. z(0) = 250.000 mm is the wire's length (clamped upright, no gravity,
    no load at t = 0); the sway is millimetres (x about 1.5 mm by 0.1 s), so an axis
    autoscaled to the change, not to 0-250 mm, spans less than 10 mm."""
    sim = swaying_leg
    fig = plot.figure_simulation(sim)
    tension_ax = next(ax for ax in fig.axes if ax.get_ylabel() == "tension (N)")
    moved = (sim.position - sim.position[0]) * 1e3
    starts = {}
    for k, name in enumerate("xyz"):
        (ax,) = [a for a in fig.axes if a.get_ylabel() == f"{name} - {name}(0) (mm)"]
        (line,) = ax.get_lines()
        assert np.array_equal(line.get_xdata(), sim.times)
        assert np.allclose(line.get_ydata(), moved[:, k], rtol=0, atol=1e-12)
        assert ax.get_shared_x_axes().joined(ax, tension_ax)
        lo, hi = ax.get_ylim()
        assert lo <= moved[:, k].min() and moved[:, k].max() <= hi and hi - lo < 10.0
        starts[name] = ax.get_title(loc="right")
    assert starts["z"] == "z(0) = 250.000 mm"
    assert starts["x"] == starts["x"].replace("-", "") == "x(0) = 0.000 mm"   # no -0.000
    assert np.ptp(moved[:, 0]) > 1.0                     # it did sway: the check bites
    for i, line in enumerate(tension_ax.get_lines()):
        assert np.array_equal(line.get_ydata(), sim.tensions[:, i])
    (rot_ax,) = [a for a in fig.axes if a.get_ylabel() == "rotation since t = 0 (deg)"]
    assert [t.get_text() for t in rot_ax.get_legend().get_texts()] == \
        ["about x", "about y", "about z"]
    turned = np.c_[[line.get_ydata() for line in rot_ax.get_lines()]].T
    assert np.allclose(turned, np.degrees(sim.rotvec - sim.rotvec[0]), rtol=0, atol=1e-9)


def test_rotation_from_start_is_the_rotation_since_frame_0():
    """From a tilted start the change of rotation vector is not the rotation since the
    start: the expected value is scipy's composition R(t) R(0)^-1, as a rotation vector
    in degrees (an implementation independent of pcm.model.so3)."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(3)
    rotvec = np.radians([5.0, 0.0, 10.0]) + 0.05 * rng.standard_normal((7, 3))
    want = (Rotation.from_rotvec(rotvec) * Rotation.from_rotvec(rotvec[0]).inv()).as_rotvec(
        degrees=True)
    got = plot.rotation_from_start(rotvec)
    assert np.allclose(got, want, rtol=0, atol=1e-10) and np.all(got[0] == 0)
    assert np.abs(np.degrees(rotvec - rotvec[0]) - want).max() > 0.01   # they differ


def test_figure_simulation_draws_a_still_coordinate_flat(swaying_leg):
    """A coordinate that moves only by round-off (here y set to 1e-13 m of noise) is
    drawn on +-SIM_MIN_HALF_SPAN = 0.001 mm, not autoscaled into a band of noise; a
    moving one (x) keeps its autoscaled limits."""
    import dataclasses
    noise = 1e-13 * np.sin(np.arange(len(swaying_leg.times)))
    sim = dataclasses.replace(swaying_leg, position=swaying_leg.position * [1, 0, 1]
                              + np.c_[0 * noise, noise, 0 * noise])
    axes = {ax.get_ylabel(): ax for ax in plot.figure_simulation(sim).axes}
    assert axes["y - y(0) (mm)"].get_ylim() == pytest.approx((-1e-3, 1e-3), rel=1e-9)
    assert axes["x - x(0) (mm)"].get_ylim()[1] > 1.0


def drawn_3d_labels(fig, renderer):
    """(text, window extent) of every axis label and drawn tick label of the 3-D axes of
    ``fig``, as placed by the last draw. The tick labels are read off ``axis.majorTicks``
    for the ticks inside the view limits: ``get_majorticklabels`` would first reset
    their positions to the tick values (2-D placement), not the projected ones."""
    out = []
    for ax in fig.axes:
        if ax.name != "3d":
            continue
        for axis, limits in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim()),
                             (ax.zaxis, ax.get_zlim())):
            lo, hi = sorted(limits)
            span = 1e-9 * (hi - lo)
            texts = [axis.label] + [t.label1 for t in axis.majorTicks
                                    if lo - span <= t.get_loc() <= hi + span]
            out += [(t.get_text(), t.get_window_extent(renderer)) for t in texts
                    if t.get_visible() and t.get_text().strip()]
    return out


def titles_and_captions(fig):
    """The suptitle, every axes title (any of its three places) and 2-D texts placed in
    axes coordinates (captions), non-empty."""
    texts = [fig._suptitle] if fig._suptitle else []
    for ax in fig.axes:
        texts += [ax.title, ax._left_title, ax._right_title]
        texts += [t for t in ax.texts if t.get_transform() == ax.transAxes]
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


def overlaps_with_3d_labels(fig):
    """Render ``fig`` with Agg; the (caption, label) pairs whose window extents meet
    (touching edges are not overlaps), and how many labels were measured."""
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()
    labels = drawn_3d_labels(fig, renderer)
    hits = [(t.get_text(), name) for t in titles_and_captions(fig)
            for name, box in labels
            if t.get_window_extent(renderer).overlaps(box.expanded(0.98, 0.98))]
    return hits, len(labels)


def test_mode_caption_clears_the_axis_labels(fk):
    """figure_mode's caption (the amplitude, what the dashes are) and title, rendered, do
    not meet any projected axis label or tick label: geometry of the drawn picture. And
    the check bites: a caption where it used to be (axes corner 0.02, 0.02) sat on the
    x tick labels."""
    from pcm.analysis.stability import buckling_mode
    title = "Table I #4: buckling mode (limit, 2.47 N)"
    fig = plot.figure_mode(buckling_mode(fk), title=title)
    captions = [t.get_text() for t in titles_and_captions(fig)]
    assert any(c.startswith("mode x ") and "dashed: equilibrium" in c for c in captions)
    assert title in captions
    hits, measured = overlaps_with_3d_labels(fig)
    assert measured >= 12 and hits == []
    ax = fig.axes[0]
    ax.text2D(0.02, 0.02, "mode x 61.9 mm (dashed: equilibrium)", transform=ax.transAxes,
              fontsize=8)
    hits, _ = overlaps_with_3d_labels(fig)
    assert hits and all(c == "mode x 61.9 mm (dashed: equilibrium)" for c, _ in hits)


def test_grid_titles_clear_the_labels_of_the_row_above(fk, ik):
    """In the 3-D grids (natural modes, configurations) with two rows, no cell's title
    nor the suptitle meets any cell's projected axis or tick labels (before, the second
    row's titles sat on the first row's 'x (mm)' and 'y (mm)')."""
    from pcm.solver.modes import modes
    long = [f"Table I #{k}: configuration {k}" for k in range(1, 5)]
    for fig in (plot.figure_modes(modes(fk, count=4)),
                plot.figure_configurations([fk, ik, fk, ik], long)):
        assert len(fig.axes) == 4
        hits, measured = overlaps_with_3d_labels(fig)
        assert measured >= 4 * 12 and hits == []
