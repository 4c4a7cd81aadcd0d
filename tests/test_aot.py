"""The kernels compiled ahead of time (pcm.engine.kernels.aot, bound by pcm.engine.kernels.binding)
compute the same bits as numba's JIT from the same sources, are used only when they
match these sources and this CPU can run them, say on stderr when the JIT answers
instead, and never see arguments of other types than declared.

The JIT is the reference: every call the solver layer makes into an AOT entry point
during kinematics, tracking, a chain, the verdicts, rod shapes, a Jacobian and modes of
three designs (the prototype, three columns on spherical base joints, three leg pairs
with clamped bases and spherical tips) is recorded and replayed on both; outputs and
every array the call writes must agree to the bit.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig

import numpy as np
import pytest

import pcm
from pcm.engine import kernels
from pcm.solver import statics
from pcm.engine.kernels import binding
from pcm.solver.modes import modes as natural_modes
from .conftest import column_design, paired_design

pytestmark = pytest.mark.xdist_group("aot")


def _aot_module():
    """The AOT module, or a skip/failure that says why it is not in use: missing is a
    failure where a C compiler exists (the install should have built it), stale is a
    failure always (rebuild: pip install -e . or python -m pcm.engine.kernels.aot)."""
    kind, why = binding.backend()
    if kind == "aot":
        return binding._state["module"]
    if os.environ.get("PCM_KERNELS", "").lower() == "jit" or \
            os.environ.get("PCM_AOT") == "0":
        pytest.skip(f"AOT kernels not in use: {why}")
    cc = sysconfig.get_config_var("CC") or "cc"
    if "not built" in why and shutil.which(cc.split()[0]) is None:
        pytest.skip(f"no C compiler ({cc}): {why}")
    pytest.fail(f"the AOT kernels should be in use: {why}")


def _copy(x):
    if isinstance(x, tuple):
        return tuple(_copy(v) for v in x)
    if isinstance(x, np.ndarray):
        c = x.copy()
        c.flags.writeable = x.flags.writeable
        return c
    return x


def _arrays(x):
    if isinstance(x, tuple):
        for v in x:
            yield from _arrays(v)
    elif isinstance(x, np.ndarray):
        yield x


def _same(x, y) -> bool:
    """Equal to the bit: tuples item by item, arrays by shape and bytes, scalars by value
    (NaN equal to NaN)."""
    if isinstance(x, tuple):
        return isinstance(y, tuple) and len(x) == len(y) and all(map(_same, x, y))
    if isinstance(x, np.ndarray):
        return (isinstance(y, np.ndarray) and x.shape == y.shape
                and x.tobytes() == y.tobytes())
    return x == y or (x != x and y != y)


def _scenarios():
    """Kinematics, tracking, a chain, verdicts, rod shapes, a Jacobian and modes on three
    designs (solved through the binding)."""
    d = pcm.load_design()
    s = d.inverse([0.01, -0.005, 0.4], [0.05, 0.0, 0.0], force=[0.0, 1.0, -2.0])
    d.forward(s.lengths, force=[0.0, 1.0, -2.0])
    s.rod_states(steps=7)
    statics.jacobian(statics.beam_state(d, s.lengths, s.position, [0.05, 0.0, 0.0]))
    m = natural_modes(s, count=2, steps=10)
    m.rod_displacements(0)
    path = np.array([[*s.lengths, *s.position, *s.rotvec],
                     [*s.lengths, 0.011, -0.005, 0.4, *s.rotvec],  # a tangent step
                     [*s.lengths, 0.03, 0.01, 0.39, *s.rotvec]])   # follow()
    assert statics.chain(s, path, verdicts=True).converged.all()
    assert statics.chain(s, path).converged.all()
    tr = pcm.Tracker(s)
    for k in range(1, 6):
        tr.inverse([0.01 + 0.001 * k, -0.005, 0.4])
    c = column_design(3, base_joint="spherical")
    c.forward(np.full(3, 0.25), force=[0.1, 0.0, -0.5])
    p = paired_design(3, base_joint="clamped", platform_joint="spherical")
    sp = p.inverse([0.0, 0.003, 0.38])
    pcm.Tracker(sp, mode="forward").forward(sp.lengths * 1.001)


@pytest.fixture(scope="module")
def recorded():
    """(name, arguments before the call) of every AOT entry point call in _scenarios."""
    calls = []
    mp = pytest.MonkeyPatch()
    real_prepared = kernels.prepared
    for name in binding.AOT:
        fn = getattr(kernels, name)

        def spy(*args, _fn=fn, _name=name):
            calls.append((_name, _copy(args)))
            return _fn(*args)
        mp.setattr(kernels, name, spy)

    def prepared(name, *args):
        call = real_prepared(name, *args)

        def spy():
            calls.append((name, _copy(args)))
            return call()
        return spy
    mp.setattr(kernels, "prepared", prepared)
    try:
        _scenarios()
    finally:
        mp.undo()
    return calls


def test_every_entry_point_is_exercised(recorded):
    _aot_module()
    assert {name for name, _ in recorded} == set(binding.AOT)


def test_aot_and_jit_agree_to_the_bit(recorded):
    """Each recorded call on the AOT function and on the JIT dispatcher, from identical
    copies of its arguments: same return value, same bytes in every argument array."""
    mod = _aot_module()
    assert len(recorded) > 50
    for i, (name, args) in enumerate(recorded):
        assert binding.checker(binding.AOT[name][0])(*args), f"call {i} of {name}"
        a, j = _copy(args), _copy(args)
        ra = getattr(mod, name)(*a)
        rj = binding.jit_function(name)(*j)
        assert _same(ra, rj), f"call {i} of {name}: returned {ra} != {rj}"
        for k, (x, y) in enumerate(zip(_arrays(a), _arrays(j))):
            assert x.tobytes() == y.tobytes(), f"call {i} of {name}: array {k} differs"


def test_the_solver_layer_never_falls_back(recorded):
    _aot_module()
    assert binding.fallbacks() == {}


def test_undeclared_arguments_go_to_the_jit():
    """A float array where int64 is declared, a 2-D array where 1-D is, a strided or a
    read-only one where a writable C array is, a float where an int is: the AOT code
    would misread each of them; the guard sends them to the JIT (right answer) and
    counts them."""
    _aot_module()
    before = binding.fallbacks().get("leg_size", 0)
    flags = np.array([kernels.CLAMPED, 0, 0], dtype=np.int64)
    assert kernels.leg_size(flags) == 6  # as declared: no fallback
    assert binding.fallbacks().get("leg_size", 0) == before
    assert kernels.leg_size(flags.astype(float)) == 6
    wide = np.zeros(6, dtype=np.int64)
    wide[::2] = [kernels.TORSION_FREE, 0, 0]
    assert kernels.leg_size(wide[::2]) == 5
    assert binding.fallbacks()["leg_size"] == before + 2
    check = binding.checker(binding.AOT["unknown_scale"][0])
    sc = np.array([1.0, 2.0, 3.0])
    assert check(0, 1, sc) and not check(0.5, 1, sc)
    ro = sc.copy()
    ro.flags.writeable = False
    assert not check(0, 1, ro) and not check(0, 1, np.zeros((3, 1))) and \
        not check(0, 1, np.zeros(6)[::2])
    assert kernels.unknown_scale(0, 1, ro) == 2.0  # n(0): the force scale, scales[1]


def _run(code, **env):
    e = dict(os.environ)
    e.pop("PCM_KERNELS", None)
    e.update(env)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=e, timeout=600)


def test_a_fresh_process_solves_without_numba():
    """With the AOT module, `pcm ik` loads no numba (its import alone is ~0.4 s), and the
    answer is byte-identical to the JIT's."""
    _aot_module()
    code = ("import sys, io, contextlib\nfrom pcm.app.cli import main\nbuf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf):\n"
            "    main(['ik', '--position', '0', '0', '400', '--json'])\n"
            "print('numba' in sys.modules)\nprint(buf.getvalue())")
    aot, jit = _run(code), _run(code, PCM_KERNELS="jit")
    assert aot.returncode == 0 and jit.returncode == 0, aot.stderr + jit.stderr
    a_numba, a_out = aot.stdout.split("\n", 1)
    j_numba, j_out = jit.stdout.split("\n", 1)
    assert (a_numba, j_numba) == ("False", "True")
    assert a_out == j_out


def test_a_stale_module_is_not_used(tmp_path):
    """An AOT module whose fingerprint is not these sources' (an edit after the build):
    auto takes the JIT and says why; PCM_KERNELS=aot refuses with that reason."""
    mod = _aot_module()
    fake = tmp_path / "pcm" / "kernels"
    fake.mkdir(parents=True)
    stale = "def built_for():\n    return 12345\n"
    (fake / "_compiled.py").write_text(stale)
    code = ("import sys; sys.modules.pop('pcm.engine.kernels._compiled', None)\n"
            f"import importlib.util as u; spec = u.spec_from_file_location("
            f"'pcm.engine.kernels._compiled', {str(fake / '_compiled.py')!r})\n"
            "m = u.module_from_spec(spec); spec.loader.exec_module(m)\n"
            "sys.modules['pcm.engine.kernels._compiled'] = m\n"
            "from pcm.engine.kernels import binding\nprint(binding.backend())")
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert "'jit'" in r.stdout and "other kernel sources" in r.stdout
    r = _run(code, PCM_KERNELS="aot")
    assert r.returncode != 0 and "AotUnavailable" in r.stderr
    assert "other kernel sources" in r.stderr
    assert mod.built_for() == binding.fingerprint()


def test_the_fingerprint_follows_the_kernel_sources(tmp_path, monkeypatch):
    """Changing one byte of a kernel source changes the fingerprint; the binding's and
    the build's own files do not enter it."""
    src = tmp_path / "kernels"
    shutil.copytree(binding._HERE, src, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    monkeypatch.setattr(binding, "_HERE", src)
    binding.source_digest.cache_clear()
    try:
        base, digest = binding.fingerprint(), binding.source_digest()
        assert binding.fingerprint("host") != base     # the target enters it
        (src / "aot.py").write_text("# edited\n")
        (src / "binding.py").write_text("# edited\n")
        binding.source_digest.cache_clear()
        assert (binding.fingerprint(), binding.source_digest()) == (base, digest)
        rod = src / "rod.py"
        rod.write_bytes(rod.read_bytes() + b"\n")
        binding.source_digest.cache_clear()
        assert binding.fingerprint() != base and binding.source_digest() != digest
    finally:
        binding.source_digest.cache_clear()


IK = ("import sys, io, contextlib\nfrom pcm.app.cli import main\n"
      "for z in ('400', '401'):\n"
      "    buf = io.StringIO()\n"
      "    with contextlib.redirect_stdout(buf):\n"
      "        code = main(['ik', '--position', '0', '0', z, '--json'])\n"
      "    assert code == 0, code\n"
      "from pcm.engine.kernels import binding\nprint(binding.backend()[0])\n")


def test_a_cpu_without_the_baseline_gets_the_jit_and_is_told():
    """The portable module on a CPU that lacks the baseline's features (the check forced:
    no features at all) is not called, which would crash on the first AVX2 instruction:
    the JIT answers, and stderr says once why, what it costs and how to fix it."""
    mod = _aot_module()
    if mod.built_for() != binding.fingerprint("portable"):
        pytest.skip("the installed module is a host build (PCM_AOT_CPU=host)")
    r = _run("from pcm.engine.kernels import binding\n"
             "binding.cpu_features = lambda: frozenset()\n" + IK)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["jit"]
    assert r.stderr.count("lacks") == 1, r.stderr
    assert "x86-64-v3" in r.stderr or "generic" in r.stderr
    assert "about a minute" in r.stderr and "PCM_AOT_CPU=host pip install ." in r.stderr


def test_a_missing_module_is_told_once_on_stderr():
    """No AOT module at all (a platform without a wheel, no compiler at install): the
    statics run on the JIT, and the first solve of the process says so, once."""
    r = _run("import sys; sys.modules['pcm.engine.kernels._compiled'] = None\n" + IK)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["jit"]
    assert r.stderr.count("pcm: ") == 1, r.stderr
    assert "not installed" in r.stderr and "numba's JIT" in r.stderr


def test_forcing_the_jit_is_silent():
    r = _run(IK, PCM_KERNELS="jit")
    assert r.returncode == 0 and r.stdout.split() == ["jit"] and r.stderr == "", r.stderr


@pytest.mark.skipif(not sys.platform.startswith("linux") or
                    binding.baseline()[0] == "generic", reason="Linux x86-64 only")
def test_cpuinfo_flags_agree_with_llvm():
    """The baseline check reads /proc/cpuinfo (no import); LLVM's own detection, which
    the check uses elsewhere, finds the same baseline features on this machine."""
    import llvmlite.binding as ll
    llvm = {k for k, v in ll.get_host_cpu_features().items() if v}
    needed = binding.baseline()[1]
    assert binding.cpu_features() & needed == llvm & needed


def test_no_private_numba_interface_is_used():
    """src/ reaches numba only through njit, numba.config's cache folder, numba.types and
    numba.pycc: none of numba.core's classes, its dispatchers' internals or codegen."""
    import re
    from pathlib import Path
    src = Path(pcm.__file__).parent
    used = set()
    for f in src.rglob("*.py"):
        text = f.read_text()
        used |= set(re.findall(r"numba((?:\.\w+)+)", text))
        used |= {f"from.{m}" for m in re.findall(r"from numba\.(\w+)", text)}
    assert used <= {".njit", ".config", ".config.CACHE_DIR", ".pycc", ".pycc.CC",
                    "from.pycc"}, used


def test_an_unpickled_array_is_accepted():
    """A process pool's worker gets its arrays unpickled, with dtype objects equal to,
    not identical with, numpy's own: the check must accept them (else every sweep
    chunk would fall back to the JIT and compile)."""
    import pickle
    check = binding.checker(binding.AOT["unknown_scale"][0])
    sc = pickle.loads(pickle.dumps(np.array([1.0, 2.0, 3.0])))
    assert sc.dtype is not np.dtype(np.float64) and check(0, 1, sc)
