"""The robot at an equilibrium as triangle meshes, for CAD, a renderer or a collision
check: :func:`robot_meshes` and :func:`export_mesh` (binary glTF ``.glb``, ``.obj`` or
``.stl``, chosen by the suffix, written by trimesh: the ``mesh`` extra), and a simulated
motion as one OBJ a frame (:func:`export_frames`), the numbered sequence Blender's
stop-motion OBJ import and most renderers read.

Every rod is a closed tube of its outer radius around its centreline, whose rings lie
in the rod's own cross-section (the rod frame's d1, d2 axes at each grid point of the
solve), with flat caps at both ends; the plates are the polygons the figures draw
(:func:`pcm.app.plot.plates`: the base plate below z = 0, the platform plate above its
attachment plane, on the platform's side away from the rods), PLATE_THICKNESS of their
radius thick. Coordinates in the base frame, in metres by default (glTF's unit) or in
millimetres (``units="mm"``); each mesh carries its leg colour (the figures' tab10).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import files
from . import plot
from .extras import require

__all__ = ["robot_meshes", "export_mesh", "export_frames", "MESH_SUFFIXES", "SIDES",
           "PLATE_THICKNESS"]

#: File suffixes export_mesh writes, and trimesh's name of each format.
MESH_SUFFIXES = {".glb": "glb", ".obj": "obj", ".stl": "stl"}
#: Vertices around each ring of a rod's tube.
SIDES = 16
#: A plate's thickness, as a fraction of its radius.
PLATE_THICKNESS = 0.03
_UNITS = {"m": 1.0, "mm": 1e3}


def _tube(p, R, radius, sides=SIDES):
    """(vertices (k sides + 2, 3), faces) of a closed tube of ``radius`` around the
    centreline p (k, 3), its rings spanned by the rod frames' first two columns R (k, 3,
    3): the last two vertices are the end caps' centres."""
    t = 2 * np.pi * np.arange(sides) / sides
    ring = np.cos(t)[None, :, None] * R[:, None, :, 0] + np.sin(t)[None, :, None] * R[:, None, :, 1]
    v = (p[:, None, :] + radius * ring).reshape(-1, 3)
    k = len(p)
    i, j = np.meshgrid(np.arange(k - 1), np.arange(sides), indexing="ij")
    a, b = i * sides + j, i * sides + (j + 1) % sides
    c, d = a + sides, b + sides
    faces = [np.c_[a.ravel(), b.ravel(), d.ravel()], np.c_[a.ravel(), d.ravel(), c.ravel()]]
    start, end = k * sides, k * sides + 1
    j = np.arange(sides)
    faces.append(np.c_[np.full(sides, start), (j + 1) % sides, j])            # base cap
    last = (k - 1) * sides
    faces.append(np.c_[np.full(sides, end), last + j, last + (j + 1) % sides])  # tip cap
    return np.vstack([v, p[0], p[-1]]), np.vstack(faces)


def _slab(polygon, normal, thickness):
    """(vertices, faces) of a plate: the star-shaped polygon (m, 3) (ordered by angle
    about its centroid) extruded by ``thickness`` along the unit ``normal``."""
    m = len(polygon)
    c = polygon.mean(axis=0)
    top = polygon + thickness * normal
    v = np.vstack([polygon, top, c, c + thickness * normal])
    j = np.arange(m)
    nxt = (j + 1) % m
    lo, hi = 2 * m, 2 * m + 1
    faces = np.vstack([np.c_[np.full(m, lo), nxt, j],                  # the face on the rods
                       np.c_[np.full(m, hi), m + j, m + nxt],          # the far face
                       np.c_[j, nxt, m + nxt], np.c_[j, m + nxt, m + j]])
    return v, faces


def _transported(p):
    """(k, 3, 3) frames along the polyline p (k, 3) whose third column is the tangent
    and whose first two are carried from point to point by the smallest rotation
    (parallel transport): a tube's cross-sections where the rod frames are not known."""
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = np.eye(3)[np.argmin(np.abs(t[0]))]
    d1 = np.cross(t[0], a)
    d1 /= np.linalg.norm(d1)
    R = np.zeros((len(p), 3, 3))
    for q in range(len(p)):
        if q:
            d1 = d1 - np.dot(d1, t[q]) * t[q]
            d1 /= np.linalg.norm(d1)
        R[q] = np.column_stack([d1, np.cross(t[q], d1), t[q]])
    return R


def _parts(design, rods, frames, R_platform, units):
    """The parts of :func:`robot_meshes` from the rods' centrelines (m) and frames (each
    (k, 3) and (k, 3, 3)) and the platform's rotation."""
    if units not in _UNITS:
        raise ValueError(f"units: expected m or mm, got {units!r}")
    s = _UNITS[units]
    out = {}
    for i, (leg, p, R) in enumerate(zip(design.legs, rods, frames)):
        v, f = _tube(np.asarray(p), R, leg.rod.diameter / 2)
        out[f"leg {i + 1}"] = (v * s, f, plot.leg_color(i))
    base, top = (q / plot.MM for q in plot.plates(design, [np.asarray(p) * plot.MM
                                                           for p in rods]))
    up = np.asarray(R_platform)[:, 2]                    # the platform's normal, outward
    for name, poly, normal, grey in (("base plate", base, np.array([0.0, 0.0, -1.0]),
                                      plot.PLATE_GREYS[0]),
                                     ("platform plate", top, up, plot.PLATE_GREYS[1])):
        radius = float(np.linalg.norm(poly - poly.mean(axis=0), axis=1).max())
        if len(poly) < 3 or radius <= 0.0:       # one or two legs: no plate to draw
            continue
        v, f = _slab(poly, normal, PLATE_THICKNESS * radius)
        g = float(grey)
        out[name] = (v * s, f, (g, g, g, 1.0))
    return out


def robot_meshes(solution, units: str = "m") -> dict:
    """{name: (vertices (k, 3), faces (f, 3) int, RGBA colour)} of the robot at
    ``solution`` (any State with rod states): ``"leg 1"`` .. ``"leg n"`` (tubes of each
    rod's outer radius, rings in the rod frames' cross-sections), ``"base plate"`` and
    ``"platform plate"`` (where three or more legs span one); base frame, in ``units``
    ("m" or "mm")."""
    states = solution.rod_states()
    return _parts(solution.design, [st.p for st in states], [st.R for st in states],
                  solution.R, units)


def _trimesh(parts):
    require("mesh", "pcm.app.mesh (meshes of the robot)")
    import trimesh
    out = []
    for name, (v, f, rgba) in parts.items():
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
        mesh.visual.face_colors = np.round(255 * np.asarray(rgba)).astype(np.uint8)
        out.append((name, mesh))
    return trimesh, out


def export_frames(sim, folder, units: str = "m", every: int = 1) -> list[Path]:
    """Write a simulated motion (:class:`pcm.solver.dynamics.Simulation`) as one Wavefront
    OBJ a frame into ``folder`` (made if missing): ``frame_0000.obj``, ``frame_0001.obj``,
    ... (every ``every``-th time step, the first included), each the robot of
    :func:`robot_meshes` at that step, one object a part; the rods' tubes follow their
    centrelines with parallel-transported cross-sections (a simulation keeps no rod
    frames). Returns the paths written. Needs the ``mesh`` extra."""
    from scipy.spatial.transform import Rotation
    if int(every) < 1:
        raise ValueError(f"every: expected a step count >= 1, got {every!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for k in range(0, len(sim.times), int(every)):
        rods = [np.asarray(r) for r in sim.rods[k]]
        parts = _parts(sim.design, rods, [_transported(r) for r in rods],
                       Rotation.from_rotvec(np.array(sim.rotvec[k])).as_matrix(), units)
        trimesh, meshes = _trimesh(parts)
        scene = trimesh.Scene()
        for name, mesh in meshes:
            scene.add_geometry(mesh, node_name=name, geom_name=name)
        path = folder / f"frame_{len(paths):04d}.obj"
        files.write_text(path, scene.export(file_type="obj"))
        paths.append(path)
    return paths


def export_mesh(solution, path, units: str = "m") -> Path:
    """Write the robot at ``solution`` (:func:`robot_meshes`) to ``path``: binary glTF
    (``.glb``: one mesh per part, named, with its colour), Wavefront ``.obj`` (one object
    per part) or ``.stl`` (one mesh: STL has no parts or colours), chosen by
    the suffix (:data:`MESH_SUFFIXES`). Returns the path. Needs the ``mesh`` extra
    (trimesh); ValueError for another suffix; OSError if it cannot be written."""
    path = Path(path)
    kind = MESH_SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise ValueError(f"mesh file {path.name!r}: the suffix chooses the format, one of "
                         f"{', '.join(MESH_SUFFIXES)}")
    trimesh, parts = _trimesh(robot_meshes(solution, units))
    if kind == "stl":
        data = trimesh.util.concatenate([m for _, m in parts]).export(file_type="stl")
    else:
        scene = trimesh.Scene()
        for name, mesh in parts:
            scene.add_geometry(mesh, node_name=name, geom_name=name)
        data = scene.export(file_type=kind)
    with files.atomic_open(path, "wb") as f:          # whole or absent
        f.write(data if isinstance(data, bytes) else data.encode())
    return path
