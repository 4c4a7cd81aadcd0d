"""Shared fixtures: designs built the way a user builds them (from TOML text)."""

import os
import tomllib

# One BLAS thread per process, set before numpy loads OpenBLAS: pytest-xdist already runs
# a process per core, and OpenBLAS's own threads on these tests' small matrices (at most
# ~60 x 60) only oversubscribe the cores: with the suite running, an SVD of a 54 x 55
# matrix took 7.7 ms with 2 threads against 2.3 ms with 1.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest
from hypothesis import settings

# Property and fuzz tests draw the same examples on every run (CI must not flake on a
# lucky draw); benchmarks/fuzz.py explores fresh random inputs at scale.
settings.register_profile("pcm", derandomize=True, database=None)
settings.load_profile("pcm")

import pcm
from pcm.model.design import design_from_dict


def pytest_configure(config):
    """Compile (or load) the kernels once before any test, in the main process: with a
    cold numba cache every pytest-xdist worker, and every subprocess a test starts
    before the cache is written, would otherwise compile them for itself (about 30 s
    each on 2 cores)."""
    if hasattr(config, "workerinput"):       # an xdist worker: the main process did it
        return
    if not config.getoption("numprocesses", None):   # one process: it compiles as it goes
        return
    import subprocess
    import sys
    from concurrent.futures import ThreadPoolExecutor
    # The statics run on the kernels compiled ahead of time (pcm.engine.kernels.aot; only a missing
    # or stale module makes this process compile them). The JIT's versions of those
    # entry points, which tests/test_aot.py replays,
    # compile in a subprocess meanwhile, from the same scenarios; this process compiles
    # the dynamics kernels (JIT only).
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    jit = subprocess.Popen([sys.executable, "-c", "from tests.test_aot import _scenarios; "
                            "_scenarios()"], cwd=root,
                           env=dict(os.environ, PCM_KERNELS="jit"))

    from pcm.solver import dynamics
    from pcm.analysis.loading import critical_load
    d = pcm.load_design()
    d.forward(np.full(6, 0.406))
    ik = d.inverse([0.0, 0.0, 0.4])
    pcm.Tracker(ik).inverse([0.0, 0.001, 0.4])
    with ThreadPoolExecutor(1) as pool:
        pcm.sweep(d, poses=np.array([[0, 0, 0.4, 0, 0, 0], [0, 0.001, 0.4, 0, 0, 0]]),
                  executor=pool)
    critical_load(d, np.full(6, 0.406), [0, 0, -1], 80.0, steps=2)
    dynamics.simulate(d, d.nominal_lengths, 1 / 120, 2 / 120)
    jit.wait()


@pytest.fixture(scope="session")
def prototype():
    return pcm.load_design()


def design_from_toml(text: str):
    return design_from_dict(tomllib.loads(text), source="test")


def column_design(n=3, radius_mm=20.0, base_joint="clamped", platform_joint="spherical",
                  diameter_mm=1.3, extra="", leg_extra=""):
    """n identical vertical legs on a circle, base points directly below the platform
    points: each leg is a straight column until loaded."""
    legs = []
    for i in range(n):
        a = 2 * np.pi * i / n
        x, y = radius_mm * np.cos(a), radius_mm * np.sin(a)
        legs.append(f"""
[[leg]]
base_mm = [{x:.15g}, {y:.15g}, 0.0]
platform_mm = [{x:.15g}, {y:.15g}, 0.0]
base_joint = "{base_joint}"
platform_joint = "{platform_joint}"
{leg_extra}""")
    return design_from_toml(f"""
name = "columns"
[rod]
diameter_mm = {diameter_mm}
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
{extra}
""" + "".join(legs))


def paired_design(pairs=3, radius_mm=87.0, half_gap_deg=10.0, base_joint="torsion-free",
                  platform_joint="clamped", leg_rod=""):
    """The prototype's pattern generalised to any number of leg pairs: base pair k at
    360 k / pairs -+ half_gap, platform pairs offset by half a period, so that the legs
    lean alternately left and right (a laterally stiff, Stewart-like structure)."""
    period = 360.0 / pairs
    legs = []
    for k in range(pairs):
        for sgn in (-1, 1):
            a = np.radians(k * period + sgn * half_gap_deg)
            b = np.radians(k * period + sgn * (period / 2 - half_gap_deg))
            legs.append(f"""
[[leg]]
base_mm = [{radius_mm * np.cos(a):.15g}, {radius_mm * np.sin(a):.15g}, 0.0]
platform_mm = [{radius_mm * np.cos(b):.15g}, {radius_mm * np.sin(b):.15g}, 0.0]
base_joint = "{base_joint}"
platform_joint = "{platform_joint}"
{leg_rod}""")
    return design_from_toml("""
name = "paired"
[rod]
diameter_mm = 1.3
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
""" + "".join(legs))
