"""The robotics viewer: the robot drawn in a viser server (``pcm.viewer``), from a script
or a notebook, still or live with pose sliders and a platform force.

It draws the same scene description as the zero-install page of ``pcm serve``
(:func:`pcm.app.html_view.scene_data`, the moves as :func:`pcm.app.html_view.frame_data`)
and, live, asks the same session (:class:`pcm.app.live.LiveSession`) for each move, so a
flagged or unreachable target keeps the last good state and says why, as the page does.
viser is an extra: ``pip install "pcm-robotics[viser]"`` (:mod:`pcm.app.extras`);
without it :func:`show` raises :class:`pcm.app.extras.MissingExtra` with that command.

Units: the scene description is in mm; the viser scene is in **metres** (viser's own
scale: its camera, grid and frames are sized for metres), base frame, z up. The GUI
takes mm, degrees and N, as the CLI and ``pcm serve`` do.

Scene nodes (names in viser's scene tree), kept as handles in :attr:`Scene.nodes`:
``/pcm/rods/leg<i>`` (line segments, per-segment colours), ``/pcm/plates/base`` and
``/pcm/plates/platform`` (meshes) with ``.../edge`` outlines, ``/pcm/labels/<i>`` (leg
numbers), ``/pcm/platform_frame`` (the platform frame's origin and axes) and
``/pcm/base_frame``.
"""

from __future__ import annotations

import re
import threading
import webbrowser
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import to_rgb

from . import extras
from .live import COLOR_BY, LiveSession

if TYPE_CHECKING:                 # viser is an extra: imported where a view is made
    from viser import GuiMarkdownHandle, GuiTextHandle

__all__ = ["show", "live", "Viewer", "Scene", "draw_scene"]

#: Metres per unit of the scene description (mm).
SCALE = 1e-3
ROD_PX = 4.0                 # rods' line thickness, screen pixels
EDGE_PX = 1.5                # plate outlines
AXES_M = 0.03                # the platform and base frames' axes, metres
HOST = "127.0.0.1"           # loopback unless the caller says otherwise


def _rgba(css: str) -> tuple[tuple[int, int, int], float]:
    """((r, g, b) 0-255, alpha) of ``rgba(r, g, b, a)`` (html_view's plate colours)."""
    m = re.fullmatch(r"rgba\(\s*([\d.]+),\s*([\d.]+),\s*([\d.]+),\s*([\d.]+)\)",
                     css.strip())
    if m is None:
        r, g, b = to_rgb(css)
        return (round(255 * r), round(255 * g), round(255 * b)), 1.0
    r, g, b = (int(round(float(v))) for v in m.groups()[:3])
    return (r, g, b), float(m.group(4))


def _uint8(hex_colors) -> np.ndarray:
    return np.round(255 * np.array([to_rgb(c) for c in hex_colors])).astype(np.uint8)


def _segments(points_mm, colors) -> tuple[np.ndarray, np.ndarray]:
    """A centreline (k, 3) mm as viser's (k - 1, 2, 3) segments in metres, and their
    colours (k - 1, 2, 3) uint8 from one hex colour or k - 1 of them."""
    p = np.asarray(points_mm, dtype=float) * SCALE
    seg = np.stack([p[:-1], p[1:]], axis=1)
    c = _uint8([colors] * len(seg) if isinstance(colors, str) else colors)
    return seg, np.repeat(c[:, None, :], 2, axis=1)


def _fan(poly_mm) -> tuple[np.ndarray, np.ndarray]:
    """A plate polygon (n, 3) mm as a triangle fan about its centroid (metres)."""
    p = np.asarray(poly_mm, dtype=float) * SCALE
    vertices = np.vstack([p.mean(axis=0), p])
    n = len(p)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)], dtype=np.uint32)
    return vertices, faces


def _outline(poly_mm) -> np.ndarray:
    p = np.asarray(poly_mm, dtype=float) * SCALE
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def _wxyz(rotation_deg) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_rotvec(np.asarray(rotation_deg, dtype=float),
                                degrees=True).as_quat(scalar_first=True)


class Scene:
    """The robot's nodes in one viser server, drawn from a scene description
    (:func:`pcm.app.html_view.scene_data`) and moved by frames
    (:func:`pcm.app.html_view.frame_data`). ``nodes`` maps each node's name (see the
    module doc) to its viser handle."""

    def __init__(self, server, scene: dict, root: str = "/pcm"):
        self.server, self.root = server, root
        self.nodes: dict = {}
        self.description = scene
        add = server.scene
        for rod in scene["rods"]:
            seg, col = _segments(rod["points"], rod.get("segment_colors", rod["color"]))
            self._keep(f"rods/leg{rod['leg']}", add.add_line_segments(
                f"{root}/rods/leg{rod['leg']}", seg, col, thickness=ROD_PX,
                thickness_units="screen"))
        for plate in scene["plates"]:
            vertices, faces = _fan(plate["points"])
            fill, alpha = _rgba(plate["fill"])
            edge, _ = _rgba(plate["edge"])
            name = f"plates/{plate['name']}"
            self._keep(name, add.add_mesh_simple(
                f"{root}/{name}", vertices, faces, color=fill, opacity=alpha, side="double",
                cast_shadow=False, receive_shadow=False))
            self._keep(f"{name}/edge", add.add_line_segments(
                f"{root}/{name}/edge", _outline(plate["points"]), edge, thickness=EDGE_PX,
                thickness_units="screen"))
        for label in scene["labels"]:
            self._keep(f"labels/{label['text']}", add.add_label(
                f"{root}/labels/{label['text']}", label["text"],
                position=np.asarray(label["at"], dtype=float) * SCALE,
                anchor="center-center"))
        self._keep("base_frame", add.add_frame(
            f"{root}/base_frame", axes_length=AXES_M, axes_radius=AXES_M / 30))
        self._keep("platform_frame", add.add_frame(
            f"{root}/platform_frame", axes_length=AXES_M, axes_radius=AXES_M / 30,
            position=np.asarray(scene["origin"], dtype=float) * SCALE,
            wxyz=_wxyz(scene["pose"]["rotation_deg"])))
        self.pose = scene["pose"]

    def _keep(self, name, handle):
        self.nodes[name] = handle

    def update(self, frame: dict) -> None:
        """Move the robot to ``frame`` (:func:`pcm.app.html_view.frame_data`): rods,
        their segment colours when given, the platform plate and frame."""
        colors = frame.get("segment_colors")
        with self.server.atomic():
            for i, points in enumerate(frame["rods"]):
                node = self.nodes[f"rods/leg{i + 1}"]
                seg, col = _segments(points, colors[i] if colors is not None else
                                     self.description["rods"][i]["color"])
                node.points = seg.astype(np.float32)
                node.colors = col
            vertices, _ = _fan(frame["platform"])
            self.nodes["plates/platform"].vertices = vertices.astype(np.float32)
            self.nodes["plates/platform/edge"].points = \
                _outline(frame["platform"]).astype(np.float32)
            pf = self.nodes["platform_frame"]
            pf.position = np.asarray(frame["origin"], dtype=float) * SCALE
            pf.wxyz = _wxyz(frame["pose"]["rotation_deg"])
        self.pose = frame["pose"]

    def remove(self) -> None:
        for node in self.nodes.values():
            node.remove()
        self.nodes.clear()


def draw_scene(server, scene: dict, root: str = "/pcm") -> Scene:
    """Draw a scene description (:func:`pcm.app.html_view.scene_data`) into a viser
    ``server`` under ``root``; the :class:`Scene` of its nodes."""
    return Scene(server, scene, root)


def _pose_text(pose: dict) -> str:
    def fmt(v, d):                               # + 0.0: no "-0.00"
        return ", ".join(f"{round(x, d) + 0.0:.{d}f}" for x in v)
    lines = [f"**position** (mm): {fmt(pose['position_mm'], 2)}",
             f"**rotation** (deg): {fmt(pose['rotation_deg'], 2)}",
             f"**lengths** (mm): {fmt(pose['lengths_mm'], 1)}",
             f"**tensions** (N): {fmt(pose['tensions_N'], 3)}"]
    if pose.get("flags"):
        lines.append(f"**flags**: {', '.join(pose['flags'])}")
    return "  \n".join(lines)


class Viewer:
    """What :func:`show` returns: the viser ``server``, the robot's ``scene`` (its nodes),
    the ``url`` to open, and in live mode the ``session`` (a LiveSession), the GUI
    ``controls`` (name -> handle: ``x``, ``y``, ``z`` (mm), ``rx``, ``ry``, ``rz``
    (deg) or ``L1`` ... (mm) for a design driven by its lengths, ``fx``, ``fy``, ``fz``
    (N)) and ``status`` (the GUI text that says what the last move did). :meth:`stop`
    (or leaving a ``with`` block) stops the server. In a notebook the viewer displays
    as the page itself (an iframe)."""

    def __init__(self, server, scene: Scene, session: LiveSession | None = None):
        self.server, self.scene, self.session = server, scene, session
        self.controls: dict = {}
        self.status: GuiTextHandle | None = None
        self.info: GuiMarkdownHandle | None = None
        self.mode: str | None = None
        self.last_reply: dict | None = None
        self._lock = threading.Lock()
        self._last_target: str | None = None

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'localhost' if host in ('0.0.0.0', '::') else host}:{self.port}"

    def stop(self) -> None:
        self.server.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def _repr_html_(self) -> str:
        return (f'<iframe src="{self.url}" width="100%" height="560" '
                f'style="border: 0"></iframe>')

    # --- live mode ------------------------------------------------------------------
    def _build_gui(self, hello: dict) -> None:
        gui = self.server.gui
        pose = hello["scene"]["pose"]
        ranges = hello["ranges"]
        self.mode = "ik" if "ik" in hello["modes"] else "fk"
        with gui.add_folder("pose" if self.mode == "ik" else "lengths"):
            if self.mode == "ik":
                names = [("x", "position_mm", 0, 0.5), ("y", "position_mm", 1, 0.5),
                         ("z", "position_mm", 2, 0.5), ("rx", "rotation_deg", 0, 0.5),
                         ("ry", "rotation_deg", 1, 0.5), ("rz", "rotation_deg", 2, 0.5)]
            else:
                names = [(f"L{i + 1}", "lengths_mm", i, 0.5)
                         for i in range(len(pose["lengths_mm"]))]
            for name, key, k, step in names:
                lo, hi = ranges[key][k]
                value = float(pose[key][k])
                unit = "mm" if key.endswith("_mm") else "deg"
                self.controls[name] = gui.add_slider(
                    f"{name} ({unit})", min=float(min(lo, value)),
                    max=float(max(hi, value)), step=step, initial_value=round(value, 3))
        with gui.add_folder("platform force"):
            for name in ("fx", "fy", "fz"):
                self.controls[name] = gui.add_number(f"{name} (N)", 0.0, step=0.1)
        self.status = gui.add_text("status", hello["state"].get("verdict", "ok"),
                                   multiline=True, disabled=True)
        self.info = gui.add_markdown(_pose_text(pose))
        for handle in self.controls.values():
            handle.on_update(lambda _event: self.move())

    def _message(self) -> dict:
        c = {k: float(h.value) for k, h in self.controls.items()}
        force = [c["fx"], c["fy"], c["fz"]]
        if self.mode == "ik":
            return {"type": "ik", "position_mm": [c["x"], c["y"], c["z"]],
                    "rotation_deg": [c["rx"], c["ry"], c["rz"]], "force_N": force}
        n = sum(1 for k in c if k.startswith("L"))
        return {"type": "fk", "lengths_mm": [c[f"L{i + 1}"] for i in range(n)],
                "force_N": force}

    def move(self) -> dict | None:
        """Solve for the controls' current values and redraw (what a slider's or a
        force input's update calls); the session's reply, None when the target is the
        one last solved. An ``ok`` reply moves the robot; ``flagged`` or
        ``unreachable`` keeps the last good state and the status says why."""
        if self.session is None:
            raise RuntimeError("a still view has no controls: show(..., live=True)")
        # a live viewer's GUI is built by show() (Viewer._build_gui) before any move
        assert self.status is not None and self.info is not None, "no GUI built"
        with self._lock:                 # moves from several clients take turns
            msg = self._message()
            key = repr(msg)
            if key == self._last_target:  # a queued move already answered by a later one
                return None
            self._last_target = key
            reply = self.session.handle(msg)
            self.last_reply = reply
            if reply.get("type") != "state":
                _set_text(self.status, reply.get("error", str(reply)))
                return reply
            if "frame" in reply:
                self.scene.update(reply["frame"])
                self.info.content = _pose_text(reply["frame"]["pose"])
            text = reply["verdict"]                 # it starts with ok, flagged, ...
            if reply["status"] != "ok":
                text += " (the robot stays at the last good state)"
            _set_text(self.status, f"{text}\n{reply['solve_ms']:.0f} ms")
            return reply


def _set_text(handle: GuiTextHandle, text: str) -> None:
    """Show ``text`` in a viser text box (synchronised to every client)."""
    # viser's value setter is not right after its getter, which mypy needs to see the
    # property as writable (python/mypy#1465); viser documents it as assignable
    handle.value = text  # type: ignore[misc]


def show(design, solution=None, *, port: int | None = None, host: str = HOST,
         block: bool = False, color_by: str | None = None, live: bool = False,
         open_browser: bool = False) -> Viewer:
    """Show ``design`` in a viser server: at ``solution`` (a Solution), else at the
    design's reference state (its nominal forward kinematics, else inverse kinematics,
    as ``pcm serve`` starts). Returns a :class:`Viewer` (``.server``, ``.scene``,
    ``.url``, ``.stop()``).

    port : the port to listen on (default viser's 8080, or the next free one; 0 picks a
    free one); host : loopback unless given. block : serve until Ctrl-C, then stop.
    color_by : ``"axial"``, ``"moment"`` or ``"strain"`` colours the rods as
    :func:`pcm.app.html_view.scene_data` does. live : add pose sliders (x, y, z mm; rx,
    ry, rz deg; leg lengths for a design that is not a 6-leg one with a free platform)
    and a platform force (N): each change re-solves (a warm-started Tracker, through
    :class:`pcm.app.live.LiveSession`) and redraws; the rods are coloured by strain, as
    on ``pcm serve``'s page. open_browser : open the page in a browser.
    """
    extras.require("viser", "pcm.viewer")
    import viser

    if live and color_by not in (None, COLOR_BY):
        raise ValueError(f"color_by: the live view colours by {COLOR_BY!r}, "
                         f"got {color_by!r}")
    server = viser.ViserServer(host=host, port=8080 if port is None else port,
                               label=f"pcm: {design.name}")
    try:
        if live:
            session = LiveSession(design, start=solution)
            hello = session.handle({"type": "hello"})
            viewer = Viewer(server, draw_scene(server, hello["scene"]), session)
            viewer._build_gui(hello)
            viewer._last_target = repr(viewer._message())
        else:
            if solution is None:
                solution = LiveSession(design).good
            from .html_view import scene_data
            scene = scene_data(solution, color_by=color_by, title=design.name)
            viewer = Viewer(server, draw_scene(server, scene))
            viewer.info = server.gui.add_markdown(_pose_text(scene["pose"]))
            if scene["colorbar"] is not None:
                bar = scene["colorbar"]
                server.gui.add_markdown(f"**colour**: {bar['label']}, "
                                        f"{bar['lo']:.3g} to {bar['hi']:.3g}")
        _look_at(server, viewer.scene.description)
    except BaseException:
        server.stop()
        raise
    if open_browser:
        webbrowser.open(viewer.url)
    if block:
        try:
            server.sleep_forever()
        except KeyboardInterrupt:
            pass
        finally:
            server.stop()
    return viewer


def live(design, solution=None, **kwargs) -> Viewer:
    """:func:`show` with ``live=True``: pose sliders and a platform force."""
    return show(design, solution, live=True, **kwargs)


def _look_at(server, scene: dict) -> None:
    """New clients' camera: at the robot's bounds' centre, from the PNG's view
    (elevation and azimuth of the scene's ``view``)."""
    lo = np.asarray(scene["bounds"]["lo"], dtype=float) * SCALE
    hi = np.asarray(scene["bounds"]["hi"], dtype=float) * SCALE
    centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    view = scene.get("view") or {}
    elev, azim = np.radians(view.get("elev", 20.0)), np.radians(view.get("azim", -60.0))
    eye = centre + 1.1 * size * np.array([np.cos(elev) * np.cos(azim),
                                          np.cos(elev) * np.sin(azim), np.sin(elev)])
    cam = server.initial_camera
    cam.look_at = centre
    cam.position = eye
    cam.up = (0.0, 0.0, 1.0)
