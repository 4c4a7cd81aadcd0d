"""CI's check of a built wheel, run by the Python of a fresh virtual environment that has
only the wheel installed (no extras) and no C compiler on PATH:

- the first `pcm ik --position 0 0 400 --json`, with empty caches, exits 0 within 1 s
  wall (MAX_FIRST_S) and compiles nothing (the cache folders stay empty, no notice on
  stderr, `pcm --version` names the compiled kernels);
- the wheel's kernel module holds no AVX-512 instruction (no zmm register in
  `objdump -d`, $OBJDUMP or objdump on PATH; on x86-64 under CI=true it must run);
- the wheel holds pcm/app/cli/commands.toml (the CLI's table; `pcm ik` reads it);
- neither starlette, uvicorn, websockets nor dask is installed, and `pcm serve` exits 2
  naming the pip command that adds the extra.

    python .ci/wheel_check.py WHEEL
"""

import glob
import json
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from importlib import metadata, util

MAX_FIRST_S = 1.0


def check(ok, what):
    print(f"{'ok' if ok else 'FAILED'}: {what}", flush=True)
    if not ok:
        sys.exit(1)


def main(wheel):
    cc = sysconfig.get_config_var("CC") or "cc"
    check(all(shutil.which(c) is None for c in (cc.split()[0], "cc", "gcc", "clang")),
          f"no C compiler on PATH ({os.environ.get('PATH')})")
    bindir = os.path.dirname(sys.executable)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PCM_CACHE_DIR=os.path.join(cache, "pcm"),
                   NUMBA_CACHE_DIR=os.path.join(cache, "numba"))
        env.pop("PCM_KERNELS", None)
        t = time.perf_counter()
        r = subprocess.run([os.path.join(bindir, "pcm"), "ik", "--position", "0", "0", "400",
                            "--json"], capture_output=True, text=True, env=env, timeout=600,
                           cwd=cache)
        wall = time.perf_counter() - t
        check(r.returncode == 0, f"first pcm ik exits 0 (got {r.returncode}; {r.stderr})")
        lengths = json.loads(r.stdout)["lengths_mm"]
        check(abs(lengths[0] - 405.2824) < 1e-3, f"its lengths are right ({lengths[0]} mm)")
        check(wall <= MAX_FIRST_S, f"first pcm ik with empty caches took {wall:.3f} s "
              f"(at most {MAX_FIRST_S} s)")
        check(r.stderr == "", f"nothing on stderr (no JIT notice): {r.stderr!r}")
        compiled = [f for f in glob.glob(os.path.join(cache, "**", "*"), recursive=True)
                    if os.path.isfile(f)]
        check(compiled == [], f"nothing compiled into the caches ({compiled[:3]})")
        v = subprocess.run([os.path.join(bindir, "pcm"), "--version"], capture_output=True,
                           text=True, env=env, timeout=600)
        check("kernels: ahead-of-time" in v.stdout, f"pcm --version: {v.stdout.strip()!r}")
    with zipfile.ZipFile(wheel) as z, tempfile.TemporaryDirectory() as out:
        check("pcm/app/cli/commands.toml" in z.namelist(),
              "the wheel holds the CLI's command table (pcm/app/cli/commands.toml)")
        names = [n for n in z.namelist() if "/kernels/_compiled" in n]
        check(len(names) == 1, f"the wheel holds the kernel module ({names})")
        path = z.extract(names[0], out)
        objdump = os.environ.get("OBJDUMP") or shutil.which("objdump")
        if objdump and platform.machine().lower() in ("x86_64", "amd64"):
            dis = subprocess.run([objdump, "-d", path], capture_output=True, text=True,
                                 check=True).stdout
            check(dis.count("%ymm") > 0 and "%zmm" not in dis,
                  f"{names[0]}: no AVX-512 (zmm) instruction; {dis.count('%ymm')} use ymm")
        else:
            check(os.environ.get("CI") != "true" or platform.machine().lower() not in
                  ("x86_64", "amd64"), "the AVX-512 check needs objdump (OBJDUMP=path)")
            print("skipped: the AVX-512 check (no objdump, or not x86-64)")
    extras = [m for m in ("starlette", "uvicorn", "websockets", "dask", "distributed")
              if util.find_spec(m) is not None]
    check(extras == [], f"no extra's package installed ({extras})")
    check(metadata.version("pcm-robotics") == wheel.split("-")[1],
          f"installed pcm-robotics {metadata.version('pcm-robotics')}")
    s = subprocess.run([os.path.join(bindir, "pcm"), "serve", "--port", "0"],
                       capture_output=True, text=True, timeout=600)
    check(s.returncode == 2 and 'pip install "pcm-robotics[serve]"' in s.stderr,
          f"pcm serve without the extra exits 2 naming the pip command ({s.returncode}: "
          f"{s.stderr.strip()})")


if __name__ == "__main__":
    main(sys.argv[1])
