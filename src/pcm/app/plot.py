"""Matplotlib figures of solutions, workspaces and load sweeps.

Object-oriented matplotlib only (``matplotlib.figure.Figure``, never pyplot), so every
function works headless and never opens a window. Inputs are the library's SI objects
(:class:`pcm.solver.statics.Solution`) or arrays already in plot units; plots are in mm,
degrees and N, and every axis label says its unit. Nothing here computes beyond reading
the data (and, for a simulation, taking its change from the start).
"""

from __future__ import annotations

import math
import os

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.colors import Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from ..model import so3

__all__ = ["draw_robot", "figure_robot", "figure_configurations", "figure_workspace",
           "figure_load_sweep", "figure_branch", "figure_mode", "save", "leg_color",
           "robot_geometry", "robot_bounds", "leg_label_points", "rod_segment_values",
           "plates", "figure_simulation", "figure_vibration_modes", "COLOR_BY",
           "AXIS_TICKS", "rotation_from_start", "SIM_MIN_HALF_SPAN"]

MM = 1e3                 # m -> mm
ROD_WIDTH = 2.5          # points
BASE_MARGIN = 0.23       # base plate drawn beyond the base points by this x its radius
TIP_MARGIN = 0.09        # platform plate beyond the rod tips by this x its radius
# (the prototype's 20 mm and 8 mm on 87 mm circles; scaled so a 5 mm robot looks the same)
VIEW = dict(elev=20.0, azim=-60.0)   # default view of draw_robot (degrees)
AXIS_TICKS = 4           # at most this many ticks per axis of a 3-D view
PLATE_GREYS = ("0.55", "0.35")       # base, platform plate (matplotlib grey levels)
PLATE_ALPHA = 0.25       # plate fill opacity (edges 0.8)
_LEG_CMAP = matplotlib.colormaps["tab10"]

#: color_by -> (colorbar label, colormap name, per-point value from a rod_states dict)
COLOR_BY = {
    "axial": ("axial force n·t (N)", "coolwarm",
              lambda st: np.einsum("kj,kj->k", st["R"][:, :, 2], st["n"])),
    "moment": ("bending/torsion moment |m| (N mm)", "viridis",
               lambda st: np.linalg.norm(st["m"], axis=1) * MM),
    "strain": ("equivalent strain (%)", "inferno",
               lambda st: 100.0 * st.strain["equivalent"]),
}
#: The strain colour scale's top (%) where no rod sets a yield_strain.
STRAIN_SCALE_PCT = 1.0


def strain_scale(design) -> float:
    """The top of the strain colour scale (%): the smallest yield_strain of the design's
    rods, or STRAIN_SCALE_PCT where none sets one (a strain beyond it shows as the top
    colour)."""
    limits = [leg.rod.yield_strain for leg in design.legs if leg.rod.yield_strain]
    return 100.0 * min(limits) if limits else STRAIN_SCALE_PCT


def leg_color(i: int):
    """RGBA colour of leg ``i`` (0-based), shared by every figure (tab10)."""
    return _LEG_CMAP(i % _LEG_CMAP.N)


def _coord_label(name: str) -> str:
    """Axis label for a pose coordinate: x, y, z in mm; rx, ry, rz in degrees."""
    if name in ("x", "y", "z"):
        return f"{name} (mm)"
    if name in ("rx", "ry", "rz"):
        return f"{name} (deg)"
    raise ValueError(f"unknown pose coordinate {name!r}: expected x, y, z, rx, ry or rz")


def _radius(points_mm: np.ndarray) -> float:
    """Largest distance (mm) of the points from their centroid (1 mm if they coincide)."""
    r = float(np.linalg.norm(points_mm - points_mm.mean(axis=0), axis=1).max())
    return r if r > 0 else 1.0


def _plate_polygon(points_mm: np.ndarray, margin: float) -> np.ndarray:
    """Vertices (n, 3) mm of a plate through ``points_mm`` (n, 3): ordered by angle in
    the points' best-fit plane and pushed outward from their centroid by ``margin``
    times their radius."""
    c = points_mm.mean(axis=0)
    margin_mm = margin * _radius(points_mm)
    d = points_mm - c
    e1, e2 = np.linalg.svd(d)[2][:2]          # in-plane basis of the best-fit plane
    order = np.argsort(np.arctan2(d @ e2, d @ e1))
    d = d[order]
    r = np.linalg.norm(d, axis=1, keepdims=True)
    return c + d * (1.0 + margin_mm / np.maximum(r, 1e-12))


def plates(design, rods_mm):
    """The base plate polygon (z = 0, through the base points plus ``BASE_MARGIN`` of
    their radius) and the platform plate polygon (through the rod tips, the last points
    of ``rods_mm``, plus ``TIP_MARGIN``), each (n, 3) mm."""
    base = _plate_polygon(design.base_points * MM, BASE_MARGIN)
    base[:, 2] = 0.0                          # the base plate lies in z = 0
    return base, platform_plate(rods_mm)


def platform_plate(rods_mm):
    """The platform plate polygon of :func:`plates` alone, (n, 3) mm."""
    return _plate_polygon(np.array([p[-1] for p in rods_mm]), TIP_MARGIN)


def rod_centrelines(solution):
    """Rod centrelines: a list of (k, 3) mm, base frame, base end first."""
    return [st["p"] * MM for st in solution.rod_states()]


def robot_geometry(solution):
    """Rod centrelines (:func:`rod_centrelines`) and the plates of :func:`plates`."""
    rods = rod_centrelines(solution)
    return (rods, *plates(solution.design, rods))


def robot_bounds(solution):
    """(lo, hi) (3,) mm, base frame: the box holding the rods and both plates."""
    rods, base, top = robot_geometry(solution)
    pts = np.vstack(rods + [base, top])
    return pts.min(axis=0), pts.max(axis=0)


def _set_limits(ax, lo, hi):
    """Axis limits lo..hi (mm) with equal scale on x, y and z."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    span = np.maximum(hi - lo, 1e-3 * max(float(np.max(hi - lo)), 1.0))
    mid = 0.5 * (lo + hi)
    lo, hi = mid - span / 2, mid + span / 2
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(span)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(AXIS_TICKS))
    # in the default view the x axis's upper end meets the y axis's lower end at the
    # front corner: a label there would collide with the other axis's end label
    _drop_corner_label(ax.xaxis, lo[0], hi[0], upper=True)
    _drop_corner_label(ax.yaxis, lo[1], hi[1], upper=False)


def _drop_corner_label(axis, lo, hi, upper: bool) -> None:
    """Blank the tick label of ``axis`` nearest its upper (or lower) end when it lies in
    the outer 15% of the range [lo, hi] (mm)."""
    ticks = [t for t in axis.get_major_locator().tick_values(lo, hi) if lo <= t <= hi]
    if not ticks:
        return
    end = max(ticks) if upper else min(ticks)
    if (hi - end if upper else end - lo) > 0.15 * (hi - lo):
        return
    axis.set_major_formatter(FuncFormatter(
        lambda v, _pos, end=end: "" if abs(v - end) <= 1e-9 * (hi - lo)
        else f"{v:g}".replace("-", "\N{MINUS SIGN}")))


def leg_label_points(solution) -> np.ndarray:
    """(n, 3) mm, base frame: where leg number i + 1 is written, on the base plane z = 0
    beside base point i, 0.6 ``BASE_MARGIN`` of the base radius outward from the base
    points' centroid."""
    b = solution.design.base_points * MM
    d = b - b.mean(axis=0)
    d[:, 2] = 0.0
    at = b + 0.6 * BASE_MARGIN * _radius(b) * d / np.maximum(
        np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    at[:, 2] = 0.0
    return at


def rod_segment_values(solution, color_by):
    """Values to colour the rods by, one per centreline segment.

    ``color_by``: ``"axial"`` (axial force n · tangent, N, positive = tension),
    ``"moment"`` (|m|, N mm) or ``"strain"`` (the von Mises equivalent strain at the
    outer surface, %: :mod:`pcm.solver.strain`). Returns ``(label, cmap, values, (lo,
    hi))``: the colorbar label with its unit, the colormap name, a list with one (k - 1,)
    array per rod (the mean of the two end points' values of each segment of
    :func:`robot_geometry`'s centreline) and the colour range: symmetric about 0 for the
    axial force (so that white is no force), 0 to :func:`strain_scale` for the strain
    (the same for every state of a design, so that colours compare).
    """
    if color_by not in COLOR_BY:
        raise ValueError(f"color_by must be None or one of {', '.join(COLOR_BY)}, got "
                         f"{color_by!r}")
    label, cmap, value = COLOR_BY[color_by]
    vals = [value(st) for st in solution.rod_states()]
    seg_vals = [0.5 * (v[:-1] + v[1:]) for v in vals]
    allv = np.concatenate(seg_vals)
    lo, hi = float(allv.min()), float(allv.max())
    if color_by == "axial":
        lo, hi = -max(abs(lo), abs(hi), 1e-12), max(abs(lo), abs(hi), 1e-12)
    elif color_by == "strain":
        lo, hi = 0.0, strain_scale(solution.design)
        limited = any(leg.rod.yield_strain for leg in solution.design.legs)
        label += f", 0 to {'the yield strain' if limited else 'the scale'} ({hi:g}%)"
    return label, cmap, seg_vals, (lo, hi)


def draw_robot(ax, solution, *, title=None, label_legs=True, color_by=None):
    """Draw a solved manipulator on a 3-D axes (``fig.add_subplot(projection="3d")``).

    Legs are drawn as their centrelines from ``solution.rod_states()`` (mm), one tab10
    colour per leg (:func:`leg_color`), or, with ``color_by="axial"`` (axial force
    n · tangent, N, positive = tension) or ``"moment"`` (|m|, N mm), coloured along
    their length on one shared colormap with a colorbar. The base plate (z = 0, through
    the base points plus a margin) and the platform plate (through the rod tips) are
    translucent polygons; leg numbers (1-based) sit beside the base points and a black
    marker at the platform origin ``solution.position``. Axes are in mm with equal scale.
    Returns ``ax``.
    """
    rods, base, top = robot_geometry(solution)

    if color_by is None:
        for i, p in enumerate(rods):
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=leg_color(i), lw=ROD_WIDTH,
                    solid_capstyle="round")
    else:
        label, cmap, seg_vals, (lo, hi) = rod_segment_values(solution, color_by)
        segs = np.concatenate([np.stack([p[:-1], p[1:]], axis=1) for p in rods])
        lines = Line3DCollection(segs, cmap=cmap, norm=Normalize(lo, hi), lw=ROD_WIDTH)
        lines.set_array(np.concatenate(seg_vals))
        ax.add_collection3d(lines)
        ax.figure.colorbar(lines, ax=ax, shrink=0.6, pad=0.1, label=label)

    for poly, color in zip((base, top), PLATE_GREYS):
        ax.add_collection3d(Poly3DCollection([poly], facecolor=to_rgba(color, PLATE_ALPHA),
                                             edgecolor=to_rgba(color, 0.8), lw=0.8))

    if label_legs:
        for i, at in enumerate(leg_label_points(solution)):
            ax.text(*at, str(i + 1), ha="center", va="center", fontsize=9)

    x, y, z = np.asarray(solution.position) * MM
    ax.scatter([x], [y], [z], color="k", s=18, depthshade=False)

    _set_limits(ax, *robot_bounds(solution))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)", labelpad=14)   # clear of the z tick labels
    ax.view_init(**VIEW)
    if title:
        ax.set_title(title)
    return ax


def figure_robot(solution, title=None, color_by=None) -> Figure:
    """One 3-D view (6 x 6 in) of ``solution``; see :func:`draw_robot`."""
    fig = Figure(figsize=(6, 6))
    draw_robot(fig.add_subplot(projection="3d"), solution, title=title, color_by=color_by)
    return fig


def figure_mode(mode, amplitude_mm: float | None = None, title=None) -> Figure:
    """The buckling mode (:class:`pcm.analysis.stability.BucklingMode`): the robot moved
    by ``amplitude_mm`` (largest rod displacement, mm; default 15% of the mean leg
    length) along the mode, in leg colours, over the equilibrium's rods in dashed grey.

    ``title`` is the figure's title; the caption (the amplitude, what the dashes are) is
    the axes' title beneath it, above the 3-D box, where the projected axis and tick
    labels cannot reach."""
    sol = mode.solution
    a = 0.15 * float(np.mean(sol.lengths)) * 1e3 if amplitude_mm is None else amplitude_mm
    fig = Figure(figsize=(6, 6.3))
    ax = fig.add_subplot(projection="3d")
    moved = mode.displaced(a * 1e-3)
    draw_robot(ax, moved)
    for p in robot_geometry(sol)[0]:
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="0.55", lw=1.0, ls="--")
    lo = np.minimum(robot_bounds(sol)[0], robot_bounds(moved)[0])
    hi = np.maximum(robot_bounds(sol)[1], robot_bounds(moved)[1])
    _set_limits(ax, lo, hi)
    ax.set_title(f"mode x {a:.3g} mm (dashed: equilibrium)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=12, y=0.97)
    return fig


def _grid_3d(count: int, titled: bool = False) -> tuple[Figure, list]:
    """A figure with ``count`` 3-D axes in a grid of up to 3 columns, 4.2 in a cell,
    spaced in inches so that a cell's title clears the projected axis labels of the cell
    above (they reach about half an inch below a 3-D box); ``titled`` leaves room on top
    for a suptitle. save crops the figure to what is drawn."""
    ncols = min(3, count)
    nrows = math.ceil(count / ncols)
    cell, gap, top, bottom = 4.2, 0.9, 0.45 + 0.35 * titled, 0.75   # inches
    width, height = cell * ncols, nrows * cell + (nrows - 1) * gap + top + bottom
    fig = Figure(figsize=(width, height))
    grid = fig.add_gridspec(nrows, ncols, left=0.15 / width, right=1.0 - 0.45 / width,
                            bottom=bottom / height, top=1.0 - top / height,
                            hspace=gap / cell, wspace=0.6 / cell)
    axes = [fig.add_subplot(grid[k // ncols, k % ncols], projection="3d")
            for k in range(count)]
    return fig, axes


def figure_configurations(solutions, titles=None) -> Figure:
    """A grid (up to 3 columns) of 3-D views, one per solution, with shared axis limits
    (mm) so that sizes compare (the paper's Fig. 4)."""
    solutions = list(solutions)
    titles = [None] * len(solutions) if titles is None else list(titles)
    if len(titles) != len(solutions):
        raise ValueError(f"{len(solutions)} solutions but {len(titles)} titles")
    fig, axes = _grid_3d(len(solutions))
    bounds = np.array([robot_bounds(s) for s in solutions])     # (k, 2, 3)
    lo, hi = bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)
    for ax, sol, title in zip(axes, solutions, titles):
        draw_robot(ax, sol, title=title)
        _set_limits(ax, lo, hi)
    return fig


def _convergence_note(converged) -> str:
    """'all N points converged' or 'k of N did not converge'."""
    converged = np.asarray(converged, bool)
    bad = int((~converged).sum())
    if bad == 0:
        return f"all {converged.size} points converged"
    return f"{bad} of {converged.size} did not converge"


def figure_workspace(ws) -> Figure:
    """Leg lengths (mm) and base axial tensions (N) over a 2-D workspace slice (the
    paper's Fig. 5) as 2-D contour maps: one column per leg, lengths on the top row and
    tensions below, each row on one colour scale; the regions where the solve did not
    converge are grey, and hatching marks the unstable, inadmissible (through a plate,
    rods in contact) and distant-branch points' regions. A black line on every panel, the
    "workspace boundary", is the 0.5 contour between the points in the workspace
    (converged and unflagged: :func:`pcm.analysis.workspace.usable`) and the others; it is
    drawn when the slice has both.

    ``ws`` has ``vary`` (two names of x, y, z, rx, ry, rz), ``a_values``, ``b_values``
    (1-D; mm for x, y, z, degrees for rx, ry, rz), ``lengths_mm`` and ``tensions_N``
    (na, nb, n_legs), ``converged`` (na, nb) bool and optionally ``flags`` (nested lists
    of flag names); unconverged points are left out and counted in the title.
    """
    a_name, b_name = ws.vary
    A, B = np.meshgrid(np.asarray(ws.a_values, float), np.asarray(ws.b_values, float),
                       indexing="ij")
    ok = np.asarray(ws.converged, bool)
    n_legs = np.shape(ws.lengths_mm)[2]
    cols = math.ceil(n_legs / math.ceil(n_legs / 4))   # at most 4 columns, rows filled evenly
    rows = 2 * math.ceil(n_legs / cols)
    # a fixed layout (inches), one draw to save: constrained layout drew each map three
    # times (2 s of a report's map figure on a 2-core VM, against 0.8 s)
    width, height = 3.1 * cols + 1.6, 2.7 * rows + 1.1
    marks = _flag_marks(ws, ok)
    good = _workspace_mask(ws, ok)
    edge = bool(good.any() and not good.all())
    handles: list[Artist] = ([Patch(facecolor="0.75", label="not converged")]
                             if (~ok).any() else [])
    handles += [Patch(facecolor="none", edgecolor="k", hatch=h, label=lab)
                for (mask, h, _), lab in zip(marks, _FLAG_LABELS) if mask.any()]
    if edge:
        handles.append(Line2D([], [], color="k", lw=BOUNDARY_WIDTH,
                              label="workspace boundary"))
    legend = bool(handles)
    fig = Figure(figsize=(width, height))
    setattr(fig, FIXED_LAYOUT, True)
    grid = fig.add_gridspec(rows, cols, left=0.75 / width, right=1.0 - 1.2 / width,
                            bottom=(0.6 + 0.3 * legend) / height, top=1.0 - 0.75 / height,
                            wspace=0.35, hspace=0.55)
    for r, (label, data) in enumerate((("leg length (mm)", ws.lengths_mm),
                                       ("tension (N)", ws.tensions_N))):
        data = np.where(ok[:, :, None], np.asarray(data, float), np.nan)
        lo, hi = (float(np.nanmin(data)), float(np.nanmax(data))) if ok.any() else (0, 1)
        if hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1.0):  # a flat map: a unit range
            lo, hi = lo - 0.5, lo + 0.5
        levels = MaxNLocator(12).tick_values(lo, hi)      # round contour levels
        axes = []
        for i in range(n_legs):
            ax = fig.add_subplot(grid[r * (rows // 2) + i // cols, i % cols])
            axes.append(ax)
            filled = ax.contourf(A, B, np.ma.masked_invalid(data[:, :, i]), levels=levels,
                                 cmap="viridis" if r == 0 else "coolwarm")
            if (~ok).any():
                ax.contourf(A, B, (~ok).astype(float), levels=[0.5, 1.5], colors=["0.75"])
            for (mask, hatch, _), _label in zip(marks, _FLAG_LABELS):
                if mask.any():
                    ax.contourf(A, B, mask.astype(float), levels=[0.5, 1.5], colors="none",
                                hatches=[hatch])
            if edge:
                ax.contour(A, B, good.astype(float), levels=[0.5], colors="k",
                           linewidths=BOUNDARY_WIDTH)
            ax.set_title(f"leg {i + 1}", fontsize=9)
            ax.set_xlabel(_coord_label(a_name), fontsize=8)
            ax.set_ylabel(_coord_label(b_name), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(4))
        half = rows // 2
        block = grid[r * half:(r + 1) * half, :].get_position(fig)  # the row's panels
        cax = fig.add_axes((block.x1 + 0.2 / width, block.y0, 0.15 / width, block.height))
        fig.colorbar(filled, cax=cax, label=label)
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=len(handles),
                   frameon=False, fontsize=8, bbox_to_anchor=(0.5, 0.1 / height))
    fig.suptitle(f"workspace over {a_name}, {b_name}: {_convergence_note(ok)}")
    return fig


_FLAG_LABELS = ("unstable", "inadmissible (through a plate, rods in contact)",
                "distant branch", "overstrained (beyond the yield strain)")


#: Line width (points) of the workspace boundary on a workspace map.
BOUNDARY_WIDTH = 1.5


def _workspace_mask(ws, ok):
    """(na, nb) bool: the converged points without a flag (any flag, ``ws.flags`` when
    the slice has them), as :func:`pcm.analysis.workspace.usable`."""
    flags = getattr(ws, "flags", None)
    if flags is None:
        return ok
    return ok & np.array([[not f for f in row] for row in flags], bool).reshape(ok.shape)


def _flag_marks(ws, ok):
    """(mask, hatch, colour) per kind of flagged grid point (see _FLAG_LABELS); none
    when the slice carries no verdicts."""
    flags = getattr(ws, "flags", None)
    if flags is None:
        return []
    F = [[set(f) for f in row] for row in flags]

    def mask(names):
        return np.array([[bool(f & names) for f in row] for row in F]) & ok

    return [(mask({"unstable"}), "////", "k"),
            (mask({"through_base", "through_platform", "rod_contact"}), "xx", "C3"),
            (mask({"distant_branch"}), "..", "C4"),
            (mask({"overstrained"}), "\\\\", "C1")]


def figure_load_sweep(loads_N, displacement_mm, converged, stable=None, critical_N=None,
                      title=None, jump=None, inadmissible=None) -> Figure:
    """Centroid displacement (mm) against load (N) for a quasistatic sweep (paper Fig. 7).

    ``loads_N`` (k,), ``displacement_mm`` (k, 3) x, y, z displacement, ``converged`` (k,)
    bool: unconverged steps are left out of the curves and marked by grey crosses on the
    load axis. ``stable`` (k,) bool, if given: unstable stretches are dashed.
    ``jump`` (k,) bool, if given: a step not connected to the one before is never joined
    to it (a new curve starts there, its first point ringed). ``inadmissible`` (k,)
    bool, if given: steps with rods through a plate or through each other, crossed in
    red. ``critical_N``, if given: a labelled vertical dashed line at that load.
    """
    loads = np.asarray(loads_N, float)
    ok = np.asarray(converged, bool)
    disp = np.where(ok[:, None], np.asarray(displacement_mm, float), np.nan)
    jumped = np.zeros_like(ok) if jump is None else np.asarray(jump, bool)
    fig, ax = _displacement_curves(loads, disp, np.ones_like(ok) if stable is None
                                   else np.asarray(stable, bool), jumped)
    if jumped.any():
        for c in range(3):
            ax.plot(loads[jumped], disp[jumped, c], "o", mfc="none", color=f"C{c}", ms=8)
        ax.plot([], [], "o", mfc="none", color="0.3", label="jump (another branch)")
    _mark_inadmissible(ax, loads, disp, inadmissible)
    if (~ok).any():
        ax.plot(loads[~ok], np.full((~ok).sum(), 0.03), "x", color="0.5", ms=7,
                transform=ax.get_xaxis_transform(), clip_on=False, label="not converged")
    if critical_N is not None:
        ax.axvline(critical_N, ls="--", color="C3", lw=1.2,
                   label=f"critical load {critical_N:.4g} N")
    return _finish_load_axes(fig, ax, title)


def _mark_inadmissible(ax, loads, disp, inadmissible) -> None:
    """Red crosses on the x, y, z curves where ``inadmissible`` (k,) is set."""
    if inadmissible is None or not np.any(inadmissible):
        return
    bad = np.asarray(inadmissible, bool)
    for c in range(3):
        ax.plot(loads[bad], disp[bad, c], "x", color="C3", ms=6)
    ax.plot([], [], "x", color="C3", label="inadmissible (rods through a plate or each other)")


def _displacement_curves(loads, disp, stable, jumped=None):
    """A figure of x, y, z centroid displacement (mm, (k, 3)) against load (N, (k,)) in
    the given order, solid where ``stable`` (k,) and dashed where not; a point where
    ``jumped`` (k,) is not joined to the one before it."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    unstable = ~stable
    near = unstable.copy()                   # dashed stretches join the solid ones
    near[1:] |= unstable[:-1]
    near[:-1] |= unstable[1:]
    # a jump: NaN rows between the point before it and it break every line there
    cut = np.flatnonzero(np.zeros(len(loads), bool) if jumped is None else jumped)
    ins = np.insert(np.arange(len(loads), dtype=float), cut, np.nan)
    idx = np.where(np.isnan(ins), 0, ins).astype(int)
    gap = np.isnan(ins)
    x = np.where(gap, np.nan, loads[idx])
    for c, name in enumerate("xyz"):
        y = np.where(gap, np.nan, disp[idx, c])
        ax.plot(x, np.where(stable[idx] & ~gap, y, np.nan), "-", color=f"C{c}", label=name)
        if unstable.any():
            ax.plot(x, np.where(near[idx] & ~gap, y, np.nan), "--", color=f"C{c}")
    if unstable.any():
        ax.plot([], [], "--", color="0.3", label="unstable")
    return fig, ax


def _finish_load_axes(fig, ax, title, note=None):
    """Labels, grid, legend (titled by ``note`` if given) and title of a load figure."""
    ax.set_xlabel("load (N)")
    ax.set_ylabel("centroid displacement (mm)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", title=note, title_fontsize=7)
    if title:
        ax.set_title(title)
    return fig


def figure_branch(branch, title=None) -> Figure:
    """A traced path of equilibria (:class:`pcm.analysis.continuation.Branch`): centroid
    displacement (mm, x, y, z, from the path's first point) against load (N), as curves in
    path order, so that they turn back at limit points (marked). Unstable stretches are
    dashed, inadmissible points crossed in red; a snap-through (``branch.jump``) is a
    dotted arrow from the fold to the state the robot jumps to."""
    loads = np.asarray(branch.loads, float)
    disp = (branch.position - branch.position[0]) * MM
    fig, ax = _displacement_curves(loads, disp, np.asarray(branch.stable, bool))
    inadmissible = [s.admissible is False for s in branch.solutions]
    _mark_inadmissible(ax, loads, disp, inadmissible)
    for k, lam in enumerate(branch.limit_points):
        ax.axvline(lam, ls=":", color="C3", lw=1.0,
                   label="limit point" if k == 0 else None)
    if branch.jump is not None and branch.limit_points:
        j = int(np.argmin(np.abs(loads - branch.limit_points[0])))
        to = (branch.jump.position - branch.position[0]) * MM
        lam = float(branch.jump.force @ branch.direction)
        span = max(float(np.ptp(disp)), 1e-9)
        for c in range(3):
            if abs(to[c] - disp[j, c]) < 0.02 * span:
                continue  # no visible jump in this component
            ax.annotate("", xy=(lam, to[c]), xytext=(loads[j], disp[j, c]),
                        arrowprops=dict(arrowstyle="->", ls=":", color=f"C{c}"))
        ax.plot([], [], ":", color="0.3", label="snap-through")
    note = _clip_to_admissible(ax, disp, inadmissible)
    return _finish_load_axes(fig, ax, title, note)


def _clip_to_admissible(ax, disp, inadmissible) -> str | None:
    """Scale the displacement axis to the admissible states of a path, when some states
    are not (a continuation can run on through the base plate to hundreds of mm, which
    would flatten the physical response to a line); returns the note that says so."""
    bad = np.asarray(inadmissible, bool)
    if not bad.any() or bad.all():
        return None
    shown = disp[~bad]
    lo, hi = float(np.nanmin(shown)), float(np.nanmax(shown))
    pad = 0.08 * max(hi - lo, 1e-3)
    if np.nanmin(disp) >= lo - pad and np.nanmax(disp) <= hi + pad:
        return None
    ax.set_ylim(lo - pad, hi + pad)
    return (f"axis scaled to the admissible states;\nthe path runs on over "
            f"{np.nanmin(disp):.0f} to {np.nanmax(disp):.0f} mm")


def figure_lines(x, series: dict, xlabel: str, ylabel: str, title=None, logy=False,
                 hline=None) -> Figure:
    """Curves y(x), one per entry of ``series`` ({label: y}); labels carry units.
    hline = (value, label) draws a dotted reference line."""
    fig = Figure(figsize=(6, 3.6))
    ax = fig.add_subplot()
    for label, y in series.items():
        ax.plot(x, y, "o-", label=label)
    if hline is not None:
        ax.axhline(hline[0], color="grey", ls=":", label=hline[1])
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


#: The least half-span (mm, deg) of a simulation's change-from-start axis: a coordinate
#: that does not move (round-off, ~1e-10 mm) is drawn flat, not magnified into noise.
SIM_MIN_HALF_SPAN = 1e-3


def _floor_span(ax, values, least: float) -> None:
    """Autoscaled y limits of ``ax``, widened about the data's middle to at least
    +-``least`` (the data's unit)."""
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    mid, half = 0.5 * (values.max() + values.min()), 0.5 * (values.max() - values.min())
    if half < least:
        ax.set_ylim(mid - least, mid + least)


#: A legend in the title row of its axes, at the left (clear of the curves).
_LEGEND_ABOVE = dict(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                     frameon=False, borderaxespad=0.1, handlelength=1.5, columnspacing=1.0)


def _fixed3(v: float) -> str:
    """``v`` with 3 decimals, never '-0.000'."""
    return f"{round(float(v), 3) + 0.0:.3f}"


def rotation_from_start(rotvec) -> np.ndarray:
    """(k, 3) deg: the rotation vector of R(t) R(0)^T for each frame's platform rotation
    R(t) = exp(hat(rotvec[t])) (rotvec (k, 3), rad): the rotation since frame 0, about
    the base frame's axes. It is rotvec - rotvec[0] when the start is not rotated."""
    R = np.array([so3.exp(r) for r in np.asarray(rotvec, float)])
    return np.degrees(so3.log(R @ R[0].T))


def figure_simulation(sim) -> Figure:
    """A simulated motion (:class:`pcm.solver.dynamics.Simulation`) against time (s),
    one panel each, sharing the time axis: the platform-frame origin's x, y and z moves
    from the start (position - position at t = 0, mm, base frame; the start position in
    each panel's title), the platform's rotation since the start (the rotation vector of
    R(t) R(0)^T about the base x, y, z axes, deg; see :func:`rotation_from_start`; the
    start's rotation vector in its title), and each leg's base tension (N, leg colours).
    Each panel is autoscaled, to at least +-SIM_MIN_HALF_SPAN (mm or deg). A run that
    stopped early says where."""
    fig = Figure(figsize=(7, 10), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True, height_ratios=[1, 1, 1, 1.2, 1.5])
    t = sim.times
    position = np.asarray(sim.position, float) * MM
    for k, (ax, name) in enumerate(zip(axes, "xyz")):
        moved = position[:, k] - position[0, k]
        ax.plot(t, moved, color=f"C{k}")
        ax.set_ylabel(f"{name} - {name}(0) (mm)")
        ax.set_title(f"{name}(0) = {_fixed3(position[0, k])} mm", loc="right", fontsize=8)
        _floor_span(ax, moved, SIM_MIN_HALF_SPAN)
    ax = axes[3]
    turned = rotation_from_start(sim.rotvec)
    for k, name in enumerate("xyz"):
        ax.plot(t, turned[:, k], label=f"about {name}")
    ax.set_ylabel("rotation since t = 0 (deg)")
    r0 = ", ".join(_fixed3(v) for v in np.degrees(np.asarray(sim.rotvec[0], float)))
    ax.set_title(f"(rx, ry, rz)(0) = ({r0}) deg", loc="right", fontsize=8)
    ax.legend(**_LEGEND_ABOVE, ncol=3)
    _floor_span(ax, turned, SIM_MIN_HALF_SPAN)
    ax = axes[4]
    for i in range(sim.tensions.shape[1]):
        ax.plot(t, sim.tensions[:, i], color=leg_color(i), label=f"leg {i + 1}")
    ax.set_ylabel("tension (N)")
    ax.set_xlabel("time (s)")
    ax.legend(**_LEGEND_ABOVE, ncol=min(6, sim.tensions.shape[1]))
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.align_ylabels(axes)
    title = f"{sim.design.name}: simulated, dt = {sim.dt:g} s, alpha = {sim.alpha:g}"
    if not sim.completed:
        title += f"\nstopped at t = {t[-1]:.4g} s (a step did not converge)"
    fig.suptitle(title, fontsize=10)
    return fig


def figure_vibration_modes(drawings, frequencies_Hz, amplitude_mm) -> Figure:
    """A grid (up to 3 columns) of 3-D views, one per natural mode: the robot displaced
    along the mode (``drawings``, each a State to draw, e.g. pcm.solver.modes.Modes.displaced)
    with its frequency (Hz) in the title, over shared axis limits (mm)."""
    drawings = list(drawings)
    fig, axes = _grid_3d(len(drawings), titled=True)
    bounds = np.array([robot_bounds(s) for s in drawings])
    lo, hi = bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)
    for k, (ax, dr, f) in enumerate(zip(axes, drawings, frequencies_Hz)):
        draw_robot(ax, dr, title=f"mode {k + 1}: {f:.4g} Hz", label_legs=False)
        _set_limits(ax, lo, hi)
    fig.suptitle(f"natural modes (largest rod displacement {amplitude_mm:.3g} mm)",
                 fontsize=10, y=1.0 - 0.15 / fig.get_figheight(), va="top")
    return fig


#: Attribute set on a Figure whose layout is fixed in inches (see save).
FIXED_LAYOUT = "_pcm_fixed_layout"


def save(fig: Figure, path) -> None:
    """Write ``fig`` to ``path`` (format from the extension) at 120 dpi, tightly cropped;
    a figure with constrained layout or a fixed one (FIXED_LAYOUT set) is already fitted
    to its canvas, and is written as laid out (cropping would draw it twice). The file
    is whole or absent (pcm.io.files.atomic_open) and is ``path`` itself: a name without
    an extension is a PNG of that name (matplotlib would add ".png")."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    from ..io.files import atomic_open
    fitted = (isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
              or getattr(fig, FIXED_LAYOUT, False))
    ext = os.path.splitext(os.fspath(path))[1][1:].lower() or "png"
    if ext not in fig.canvas.get_supported_filetypes():
        raise ValueError(f"{path}: unknown figure format {ext!r}; expected one of "
                         f"{', '.join(sorted(fig.canvas.get_supported_filetypes()))}")
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format=ext, dpi=120, bbox_inches=None if fitted else "tight")



def figure_sweep(sweep, critical_N=None, title=None) -> Figure:
    """:func:`figure_load_sweep` of a :class:`pcm.analysis.loading.LoadSweep` (flagged
    steps: unstable dashed, jumps, inadmissible ones marked)."""
    return figure_load_sweep(sweep.loads, sweep.displacement * 1e3, sweep.converged,
                             stable=sweep.stable, jump=sweep.jump, critical_N=critical_N,
                             title=title,
                             inadmissible=[s.admissible is False for s in sweep.solutions])


def figure_modes(modes, fraction: float = 0.1) -> Figure:
    """:func:`figure_vibration_modes` of a :class:`pcm.solver.modes.Modes`: every mode
    drawn displaced by ``fraction`` of the mean leg length."""
    amp = fraction * float(np.mean(modes.solution.lengths))
    return figure_vibration_modes([modes.displaced(k, amp)
                                   for k in range(modes.frequencies_Hz.size)],
                                  modes.frequencies_Hz, amp * 1e3)


def figure_calibration(result, title=None) -> Figure:
    """Residuals of a :class:`pcm.analysis.calibration.CalibrationResult` per measurement
    (file row), before and after the fit: position error (mm) above, orientation error
    (deg) below; held-out rows hollow, outliers circled, failed rows marked on the axis."""
    rows = result.rows
    fig = Figure(figsize=(8, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    x = np.array([r["row"] for r in rows])
    for ax, what, unit in ((axes[0], "position", "mm"), (axes[1], "orientation", "deg")):
        for when, color in (("before", "tab:gray"), ("after", "tab:blue")):
            y = np.array([r[f"{what}_{when}_{unit}"] for r in rows], dtype=float)
            for use, face in (("fit", color), ("holdout", "none")):
                m = np.array([r["use"] == use for r in rows])
                if m.any():
                    ax.scatter(x[m], y[m], s=18, facecolors=face, edgecolors=color,
                               label=f"{when}{' (held out)' if use == 'holdout' else ''}")
        out = [r["row"] for r in rows if r["outlier"]]
        if out:
            out_y = [r[f"{what}_after_{unit}"] for r in rows if r["outlier"]]
            ax.scatter(out, out_y, s=90, facecolors="none", edgecolors="tab:red",
                       label="outlier")
        bad = [r["row"] for r in rows if r["use"] == "failed"]
        if bad:
            ax.plot(bad, [0.03] * len(bad), "x", color="tab:red", label="no equilibrium",
                    transform=ax.get_xaxis_transform())
        ax.set_yscale("log")
        ax.set_ylabel(f"{what} error ({unit})")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[1].set_xlabel("measurement (row of the file)")
    fig.suptitle(title or f"{result.design.name}: calibration residuals")
    fig.tight_layout()
    return fig
