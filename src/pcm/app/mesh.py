"""The robot at an equilibrium as triangle meshes, for CAD, a renderer or a collision
check: :func:`robot_meshes` and :func:`export_mesh` (binary glTF ``.glb``, ``.obj`` or
``.stl``, chosen by the suffix, written by trimesh: the ``mesh`` extra).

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

from . import plot
from .extras import require

__all__ = ["robot_meshes", "export_mesh", "MESH_SUFFIXES", "SIDES", "PLATE_THICKNESS"]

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


def robot_meshes(solution, units: str = "m") -> dict:
    """{name: (vertices (k, 3), faces (f, 3) int, RGBA colour)} of the robot at
    ``solution`` (any State with rod states): ``"leg 1"`` .. ``"leg n"`` (tubes of each
    rod's outer radius), ``"base plate"`` and ``"platform plate"``; base frame, in
    ``units`` ("m" or "mm")."""
    if units not in _UNITS:
        raise ValueError(f"units: expected m or mm, got {units!r}")
    s = _UNITS[units]
    out = {}
    for i, (leg, st) in enumerate(zip(solution.design.legs, solution.rod_states())):
        v, f = _tube(st.p, st.R, leg.rod.diameter / 2)
        out[f"leg {i + 1}"] = (v * s, f, plot.leg_color(i))
    rods_mm = plot.rod_centrelines(solution)
    base, top = (q / plot.MM for q in plot.plates(solution.design, rods_mm))
    up = np.asarray(solution.R)[:, 2]                    # the platform's normal, outward
    for name, poly, normal, grey in (("base plate", base, np.array([0.0, 0.0, -1.0]),
                                      plot.PLATE_GREYS[0]),
                                     ("platform plate", top, up, plot.PLATE_GREYS[1])):
        radius = float(np.linalg.norm(poly - poly.mean(axis=0), axis=1).max())
        v, f = _slab(poly, normal, PLATE_THICKNESS * radius)
        g = float(grey)
        out[name] = (v * s, f, (g, g, g, 1.0))
    return out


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
    require("mesh", "pcm.export_mesh (meshes of the robot)")
    import trimesh
    parts = []
    for name, (v, f, rgba) in robot_meshes(solution, units).items():
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
        mesh.visual.face_colors = np.round(255 * np.asarray(rgba)).astype(np.uint8)
        parts.append((name, mesh))
    if kind == "stl":
        data = trimesh.util.concatenate([m for _, m in parts]).export(file_type="stl")
    else:
        scene = trimesh.Scene()
        for name, mesh in parts:
            scene.add_geometry(mesh, node_name=name, geom_name=name)
        data = scene.export(file_type=kind)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path
