"""A self-contained interactive 3-D view of a solution: one HTML file that rotates in a
browser, and the same view as the live page of ``pcm serve``.

The page needs no network: the scene is embedded as JSON (mm, base frame) and drawn
with three.js (WebGL), whose vendored bundle (``vendor/three.min.js``, MIT, rebuilt by
``vendor/three/build.sh`` in the repository) is inlined with ``html_view.js`` and
``html_view.css`` beside this module. It draws what :func:`pcm.app.plot.draw_robot` draws,
from the same helpers: rods as tubes (leg colours, or coloured by axial force or
moment), base and platform plates, leg numbers, the platform origin, and x, y, z axes
in mm. Drag orbits the view (orthographic camera), the wheel zooms, right-drag pans, the
"reset view" button (or a double-click) returns to the PNG's view (elevation 20 deg,
azimuth -60 deg).

After the first draw the page sets ``document.body.dataset.rendered = "1"`` and writes
the number of rods drawn into ``#rod-count``, so a headless browser can check that it
rendered; a browser without WebGL gets a message instead (``rendered = "0"``).
"""

from __future__ import annotations

import html
import json
from importlib import resources

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import Normalize, to_hex, to_rgba
from matplotlib.ticker import MaxNLocator

from . import plot
from ..io import files

__all__ = ["html_string", "scene_data", "frame_data", "write_html", "animation_data",
           "write_animation", "live_page"]

COLORBAR_STOPS = 11      # colours sampled along the colormap for the legend's gradient


def _css_rgba(color, alpha: float) -> str:
    r, g, b, a = to_rgba(color, alpha)
    return f"rgba({round(255 * r)}, {round(255 * g)}, {round(255 * b)}, {a:.3g})"


def _toward(poly: np.ndarray, target: np.ndarray) -> list:
    """Unit normal (3,) of the plane through polygon ``poly`` (n, 3), on the side of
    ``target`` (3,): the page draws a plate behind the rods when the eye is on this side."""
    c = poly.mean(axis=0)
    normal = np.linalg.svd(poly - c)[2][2]
    return (normal if normal @ (target - c) >= 0 else -normal).tolist()


def _ticks(lo: float, hi: float) -> list:
    """Tick positions (mm) within lo..hi, chosen as the PNG's axes choose them."""
    t = MaxNLocator(plot.AXIS_TICKS).tick_values(lo, hi)
    eps = 1e-9 * max(hi - lo, 1.0)
    return [float(x) for x in t if lo - eps <= x <= hi + eps]


def _scene(owner, rods, base, top, lo, hi, origin, pose, title) -> dict:
    """The scene fields every page has: rods (list of (k, 3) mm, leg colours), plates,
    leg labels (of ``owner.design``), origin (mm), bounds and ticks (mm), view, pose."""
    rod_centre = np.vstack(rods).mean(axis=0)
    return {
        "title": title,
        "units": "mm",
        "rods": [{"leg": i + 1, "points": np.asarray(p).tolist(),
                  "color": to_hex(plot.leg_color(i))} for i, p in enumerate(rods)],
        "plates": [{"name": name, "points": poly.tolist(),
                    "fill": _css_rgba(grey, plot.PLATE_ALPHA), "edge": _css_rgba(grey, 0.8),
                    "toward_rods": _toward(poly, rod_centre)}
                   for name, poly, grey in zip(("base", "platform"), (base, top),
                                               plot.PLATE_GREYS)],
        "labels": [{"text": str(i + 1), "at": at.tolist()}
                   for i, at in enumerate(plot.leg_label_points(owner))],
        "origin": list(origin),
        "bounds": {"lo": lo.tolist(), "hi": hi.tolist()},
        "ticks": [_ticks(lo[k], hi[k]) for k in range(3)],
        "view": dict(plot.VIEW),
        "colorbar": None,
        "pose": pose,
    }


def _pose(position, rotvec, lengths, tensions, converged=True, flags=()) -> dict:
    """The panel's pose block (mm, deg, N) from SI values."""
    return {"converged": bool(converged), "flags": [str(f) for f in flags],
            "position_mm": (np.asarray(position) * plot.MM).tolist(),
            "rotation_deg": np.degrees(rotvec).tolist(),
            "lengths_mm": (np.asarray(lengths) * plot.MM).tolist(),
            "tensions_N": np.asarray(tensions).tolist()}


def _solution_pose(solution) -> dict:
    flags = [f.value for f in solution.flags] if solution.converged else []
    return _pose(solution.position, solution.rotvec, solution.lengths, solution.tensions,
                 solution.converged, flags)


def frame_data(solution, color_by=None) -> dict:
    """What changes from one state of a robot to the next, as the page's ``show`` takes
    it (JSON-ready, mm, base frame): ``rods`` (list of (k, 3) centrelines, 0.001 mm
    rounding), ``platform`` (the plate polygon), ``origin`` (platform frame origin) and
    ``pose`` (position mm, rotation vector deg, lengths mm, tensions N, converged,
    flags); with ``color_by`` (as :func:`scene_data`'s) ``segment_colors``, per rod its
    segments' colours."""
    rods = plot.rod_centrelines(solution)
    out = {"rods": [np.round(r, 3).tolist() for r in rods],
           "platform": np.round(plot.platform_plate(rods), 3).tolist(),
           "origin": (np.asarray(solution.position) * plot.MM).tolist(),
           "pose": _solution_pose(solution)}
    if color_by is not None:
        out["segment_colors"] = [c for _, c in _segment_colors(solution, color_by)[0]]
    return out


def _segment_colors(solution, color_by) -> tuple[list, dict]:
    """([(values, colours)] per rod, the colorbar) of :func:`plot.rod_segment_values`."""
    label, cmap_name, seg_vals, (vmin, vmax) = plot.rod_segment_values(solution, color_by)
    cmap, norm = colormaps[cmap_name], Normalize(vmin, vmax)
    rods = [(v.tolist(), [to_hex(c) for c in cmap(norm(v))]) for v in seg_vals]
    bar = {"label": label, "lo": vmin, "hi": vmax,
           "colors": [to_hex(c) for c in cmap(np.linspace(0, 1, COLORBAR_STOPS))]}
    return rods, bar


def scene_data(solution, color_by=None, title=None) -> dict:
    """The scene the page draws, as a JSON-ready dict; lengths in mm, base frame.

    ``rods``: one entry per leg with ``leg`` (1-based), ``points`` (k, 3) the centreline
    from base to tip, ``color`` (the leg colour) and, with ``color_by`` = ``"axial"`` (N),
    ``"moment"`` (N mm) or ``"strain"`` (%), ``segment_values`` (k - 1,) and
    ``segment_colors``, as in
    :func:`pcm.app.plot.rod_segment_values`; ``colorbar`` then gives the label, range and
    colours. ``plates`` (base, platform), ``labels`` (leg numbers), ``origin`` (platform
    frame origin), ``bounds``, ``ticks`` (per axis), ``view`` (degrees) and ``pose``
    (position mm, rotation vector deg, lengths mm, tensions N, converged, flags).
    """
    rods, base, top = plot.robot_geometry(solution)
    lo, hi = plot.robot_bounds(solution)
    design = solution.design
    scene = _scene(solution, rods, base, top, lo, hi,
                   np.asarray(solution.position) * plot.MM, _solution_pose(solution),
                   f"{design.name}: {solution.kind}" if title is None else title)
    if color_by is not None:
        rods, scene["colorbar"] = _segment_colors(solution, color_by)
        for entry, (values, colors) in zip(scene["rods"], rods):
            entry["segment_values"] = values
            entry["segment_colors"] = colors
    return scene


def animation_data(sim, title=None, check=None) -> dict:
    """The scene of a simulated motion (:class:`pcm.solver.dynamics.Simulation`), as
    :func:`scene_data` gives it for its first frame, plus ``frames``: per time step the
    time ``t`` (s), the rods' centrelines and the platform plate (mm, 0.001 mm
    rounding), the platform ``origin`` and the ``pose`` (with the frame's flags); the
    bounds hold every frame, ``frame_dt_s`` is the time step (the page plays at real
    time). check : called with no argument before each frame is converted (twice a
    frame); it may raise to stop the conversion (the live view's cancel)."""
    design = sim.design
    check = check or (lambda: None)
    rods_all = np.round(np.asarray(sim.rods) * plot.MM, 3)      # (k, n, m, 3)
    base, top0 = plot.plates(design, list(rods_all[0]))
    tops = [check() or plot.plates(design, list(r))[1] for r in rods_all]
    pts = np.vstack([rods_all.reshape(-1, 3), base, np.vstack(tops)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)

    def pose(k):
        return _pose(sim.position[k], sim.rotvec[k], sim.lengths[k], sim.tensions[k],
                     flags=sim.flags[k])

    scene = _scene(sim, list(rods_all[0]), base, top0, lo, hi, sim.position[0] * plot.MM,
                   pose(0), title or f"{design.name}: simulated motion ({sim.realtime:g} s)")
    scene["frame_dt_s"] = float(sim.dt)
    scene["frames"] = [check() or {"t": float(sim.times[k]), "rods": rods_all[k].tolist(),
                        "platform": np.round(tops[k], 3).tolist(),
                        "origin": (sim.position[k] * plot.MM).tolist(), "pose": pose(k)}
                       for k in range(len(sim.times))]
    return scene


def write_animation(sim, path, title=None) -> None:
    """Write the animated page of a simulated motion to ``path`` (see
    :func:`animation_data`): the interactive view with a time slider and a play
    button. Raises ``OSError`` if the file cannot be written (then ``path`` keeps what
    it had: pcm.io.files.atomic_open)."""
    text = _page(animation_data(sim, title=title))
    files.write_text(path, text)        # whole or absent


def _asset(name: str) -> str:
    return resources.files("pcm.app").joinpath(name).read_text(encoding="utf-8")


def _inline(text: str, tag: str) -> str:
    """``text`` safe inside <tag>...</tag>: no closing tag can end it early."""
    return text.replace(f"</{tag}", f"<\\/{tag}")


def html_string(solution, color_by=None, title=None) -> str:
    """The page for ``solution`` (see :func:`scene_data`) as one HTML string: data, script
    and style inline, no external resource."""
    return _page(scene_data(solution, color_by=color_by, title=title))


def live_page(hello: dict, nonce: str | None = None) -> str:
    """The live page of ``pcm serve`` from a :class:`pcm.app.live.LiveSession` "hello" reply:
    the view of its scene with the live controls (``html_live.js``), which talk to the
    server over its WebSocket (at ``/ws``, with the ``token`` of the page's own URL).
    nonce : the Content-Security-Policy nonce its inline scripts and style carry (none
    by default)."""
    st = hello["state"]
    data = dict(hello["scene"], live={"modes": hello["modes"], "ranges": hello["ranges"],
                                      "start": {"status": st["status"],
                                                "verdict": st["verdict"],
                                                "flags": st.get("flags", [])}})
    # the axes span the targets' x and y ranges, where the platform may go
    lo, hi = np.array(data["bounds"]["lo"]), np.array(data["bounds"]["hi"])
    reach = np.array(hello["ranges"]["position_mm"][:2], dtype=float)
    lo[:2], hi[:2] = np.minimum(lo[:2], reach[:, 0]), np.maximum(hi[:2], reach[:, 1])
    data["bounds"] = {"lo": lo.tolist(), "hi": hi.tolist()}
    data["ticks"] = [_ticks(lo[k], hi[k]) for k in range(3)]
    return _page(data, scripts=("html_view.js", "html_live.js"), nonce=nonce)


def _page(data: dict, scripts=("html_view.js",), nonce: str | None = None) -> str:
    """The page drawing the scene ``data``, as one HTML string: three.js, then
    ``scripts`` (assets beside this module), inline; with ``nonce``, each script and
    style carries it (a Content-Security-Policy nonce)."""
    attr = "" if nonce is None else f' nonce="{html.escape(nonce)}"'
    # "<" escaped as in JSON strings: no "</script>" or "<!--" can end or bend the block
    payload = json.dumps(data, allow_nan=False).replace("<", "\\u003c")
    code = "\n".join(f"<script{attr}>\n{_inline(_asset(name), 'script')}\n</script>"
                     for name in ("vendor/three.min.js", *scripts))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(data["title"])}</title>
<style{attr}>
{_inline(_asset("html_view.css"), "style")}
</style>
</head>
<body>
<div id="view" aria-label="3-D view of the manipulator (drag to rotate, wheel to zoom)">
</div>
<div id="panel">
<h1 id="title"></h1>
<div id="pose"></div>
<table id="legs"></table>
<div id="colorbar"></div>
<p class="hint">units: mm &middot; <span id="rod-count"></span> rods drawn<br>
drag: rotate &middot; right-drag: pan &middot; wheel: zoom &middot;
<button id="reset" type="button">reset view</button></p>
</div>
<script type="application/json" id="pcm-data"{attr}>{payload}</script>
{code}
</body>
</html>
"""


def write_html(solution, path, color_by=None, title=None) -> None:
    """Write the interactive view of ``solution`` to ``path`` (UTF-8); see
    :func:`html_string`. Raises ``OSError`` if the file cannot be written (then ``path``
    keeps what it had: pcm.io.files.atomic_open)."""
    text = html_string(solution, color_by=color_by, title=title)
    files.write_text(path, text)        # whole or absent

