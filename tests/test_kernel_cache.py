"""numba's cache for pcm's kernels (pcm.engine.kernels.jit): compiled code goes to a folder
named by the digest of the kernel sources, so an edited kernel is never answered by code
compiled from its old text; a folder that cannot be written means compiling in memory,
said once on stderr, with the same answers."""

from __future__ import annotations

import os
import subprocess
import sys

from pcm.engine.kernels import binding

CALL = ("import numpy as np\nfrom pcm.engine import kernels\nfrom pcm.engine.kernels import binding, jit\n"
        "f = binding.jit_function('leg_size')\n"
        "print(f(np.array([kernels.CLAMPED, 0, 0], dtype=np.int64)), jit.cache_folder())\n")


def _run(cache: str):
    env = dict(os.environ, PCM_CACHE_DIR=cache, PCM_KERNELS="jit")
    return subprocess.run([sys.executable, "-c", CALL], capture_output=True, text=True,
                          env=env, timeout=600)


def test_compiled_code_goes_to_the_folder_of_these_sources(tmp_path):
    r = _run(str(tmp_path))
    assert r.returncode == 0, r.stderr
    answer, folder = r.stdout.split()
    assert answer == "6"
    assert folder == str(tmp_path / f"kernels-{binding.source_digest()[:16]}")
    files = [os.path.relpath(os.path.join(d, f), tmp_path)
             for d, _, fs in os.walk(tmp_path) for f in fs]
    assert files and all(f.startswith(f"kernels-{binding.source_digest()[:16]}" + os.sep)
                         for f in files), files
    assert any(f.endswith(".nbi") for f in files), files      # numba's index files
    again = _run(str(tmp_path))                                 # loads what it wrote
    assert again.returncode == 0 and again.stdout == r.stdout, again.stderr


def test_an_unwritable_cache_compiles_in_memory_and_says_so(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    r = _run(str(blocker))
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["6", "None"]
    assert r.stderr.count("cannot write the kernel cache") == 1, r.stderr
    assert "PCM_CACHE_DIR" in r.stderr
