"""Determinism: the same input gives bitwise the same output, within a process, across
fresh processes, and between a process-pool sweep and a serial one.

Outputs are compared as raw bytes (``ndarray.tobytes()``, hex in JSON across processes),
so a difference in the last bit of any float fails. Run as a script, this file prints the
outputs of :func:`outputs` as JSON {name: hex}; the tests start it in fresh processes.
(tests/test_aot.py compares the compiled module with the JIT call by call, to the bit.)
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import subprocess
import sys

import numpy as np

import pcm
from pcm.analysis.workspace import workspace_slice

#: Leg lengths (m) of an asymmetric FK case and an IK pose [x, y, z (m), rotvec (rad)].
FK_LENGTHS = np.array([406.0, 411.0, 426.0, 398.0, 406.0, 420.0]) * 1e-3
IK_POSE = np.r_[0.005, -0.003, 0.41, np.radians([2.0, -4.0, 6.0])]


def sweep_poses(n: int = 24) -> np.ndarray:
    """n poses along a path (m, rad): rising 30 mm while twisting 10 deg and tilting."""
    t = np.linspace(0.0, 1.0, n)
    poses = np.zeros((n, 6))
    poses[:, 0] = 0.01 * np.sin(2 * np.pi * t)
    poses[:, 2] = 0.39 + 0.03 * t
    poses[:, 3] = np.radians(3.0) * t
    poses[:, 5] = np.radians(-5.0 + 10.0 * t)
    return poses


def _solution_arrays(tag: str, s) -> dict[str, np.ndarray]:
    assert s.converged, s.message
    out = {f"{tag}.{k}": np.asarray(getattr(s, k)) for k in
           ("position", "R", "lengths", "tensions", "base_force", "base_moment")}
    for i, st in enumerate(s.rod_states()):
        for k in ("s", "p", "R", "n", "m"):
            out[f"{tag}.rod{i}.{k}"] = st[k]
    return out


def _sweep_arrays(tag: str, res) -> dict[str, np.ndarray]:
    return {f"{tag}.{k}": getattr(res, k) for k in
            ("lengths", "tensions", "position", "rotvec", "converged", "residual",
             "iterations")}


def outputs() -> dict[str, np.ndarray]:
    """FK, IK (pose, lengths, tensions, base unknowns, rod states), a serial 24-point IK
    sweep in 6-point chunks and a 3 x 3 workspace slice of the prototype."""
    d = pcm.load_design()
    out = _solution_arrays("fk", pcm.forward(d, FK_LENGTHS))
    out.update(_solution_arrays("ik", pcm.inverse(d, IK_POSE[:3], IK_POSE[3:])))
    with cf.ThreadPoolExecutor(1) as serial:
        out.update(_sweep_arrays("sweep", pcm.sweep(d, poses=sweep_poses(), chunk_size=6,
                                                    executor=serial)))
    ws = workspace_slice(d, ("x", "y"), (-0.01, 0.01), (-0.01, 0.01), grid=3)
    out.update({f"ws.{k}": getattr(ws, k) for k in ("lengths", "tensions", "converged",
                                                    "residual", "iterations")})
    return out


def _hex(arrays: dict[str, np.ndarray]) -> dict[str, str]:
    return {k: f"{v.dtype.str}{v.shape}:{v.tobytes().hex()}" for k, v in arrays.items()}


def test_same_process_twice_is_bitwise_equal():
    a, b = outputs(), outputs()
    assert a.keys() == b.keys() and len(a) > 40
    assert np.all(a["sweep.converged"]) and np.all(a["ws.converged"])
    assert [k for k in a if a[k].tobytes() != b[k].tobytes()] == []


def test_fresh_processes_are_bitwise_equal():
    """Two fresh interpreters with different hash seeds (numba code loaded from the
    cache) and this process."""
    runs = [subprocess.run([sys.executable, __file__], capture_output=True, text=True,
                           env=dict(os.environ, PYTHONHASHSEED=seed), timeout=600)
            for seed in ("1", "2")]
    for r in runs:
        assert r.returncode == 0, r.stderr
    first, second = (json.loads(r.stdout) for r in runs)
    here = _hex(outputs())
    assert [k for k in here if first[k] != here[k]] == []
    assert first == second


def test_process_pool_sweep_equals_serial(prototype):
    """The default process pool (fork, one task per 6-point chunk) and one thread give
    the same bits: each chunk's chain of warm starts does not depend on where it runs."""
    poses = sweep_poses()
    pooled = pcm.sweep(prototype, poses=poses, chunk_size=6)
    with cf.ThreadPoolExecutor(1) as serial:
        alone = pcm.sweep(prototype, poses=poses, chunk_size=6, executor=serial)
    assert pooled.n_failed == 0
    a, b = _sweep_arrays("s", pooled), _sweep_arrays("s", alone)
    assert [k for k in a if a[k].tobytes() != b[k].tobytes()] == []


def test_default_chunking_does_not_depend_on_the_core_count(prototype, monkeypatch):
    """Warm starts run along each chunk, so another chunking changes the last bits; the
    default chunk size must not follow os.cpu_count() (it used to: 25 points per chunk
    on 1 core, 16 on 8 for these 100 points)."""
    poses = sweep_poses(100)
    runs = []
    for cores in (1, 8):
        monkeypatch.setattr(os, "cpu_count", lambda c=cores: c)
        with cf.ThreadPoolExecutor(1) as serial:
            runs.append(_sweep_arrays("s", pcm.sweep(prototype, poses=poses,
                                                     executor=serial)))
    a, b = runs
    assert np.all(a["s.converged"])
    assert [k for k in a if a[k].tobytes() != b[k].tobytes()] == []


if __name__ == "__main__":
    print(json.dumps(_hex(outputs())))
