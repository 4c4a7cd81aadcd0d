"""Optional parts of pcm that a feature checks for, and the pip command that adds each
(pyproject.toml's extras): ``serve``, the live view (``pcm serve``,
:mod:`pcm.app.serve`): starlette, uvicorn and websockets; ``mesh``, the robot's meshes
(:func:`pcm.app.mesh.export_mesh`, ``pcm render --mesh``): trimesh; ``dask`` (checked by
``pcm study --executor dask``; for :func:`pcm.sweep` a Dask executor is the caller's);
``optimise``, ``pcm study --optimise``: optuna; ``viser``, the robotics viewer
(:mod:`pcm.app.viewer`, ``pcm.viewer.show``): viser.
"""

from __future__ import annotations

import importlib.util

__all__ = ["DISTRIBUTION", "EXTRAS", "MissingExtra", "require"]

#: pcm's name on the package index (the import name is ``pcm``).
DISTRIBUTION = "pcm-robotics"

#: Each extra a feature checks for, and the modules it brings.
EXTRAS = {"serve": ("starlette", "uvicorn", "websockets"), "mesh": ("trimesh",),
          "dask": ("dask", "distributed"), "optimise": ("optuna",),
          "viser": ("viser",)}


class MissingExtra(ImportError):
    """A feature needs an extra that is not installed (the message names the pip
    command that adds it; the CLI exits 2 with it)."""


def require(extra: str, feature: str) -> None:
    """Raise :class:`MissingExtra` unless every module of ``extra`` can be imported."""
    missing = [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]
    if missing:
        raise MissingExtra(f"{feature} needs the '{extra}' extra ({', '.join(missing)} "
                           f"not installed): pip install \"{DISTRIBUTION}[{extra}]\"")
