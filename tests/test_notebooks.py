"""The notebooks of examples/notebooks/ run, each from a clean kernel, as a reader would
run them (issue 36): every notebook there is executed with nbclient in a fresh "python3"
kernel, and a cell that raises fails its test (with the cell and its traceback in the
message). The kernel inherits this process's environment (PYTHONPATH too), and each
notebook's first cell prints where it imported pcm from: the test checks that it is the
pcm under test. Committed notebooks carry no outputs and no execution counts.

nbclient, nbformat and ipykernel come with the ``test`` extra (and the ``notebooks``
extra); without them the execution tests are skipped, except under CI=true, where they
fail."""

import json
import os
import re
import sys
import time
from pathlib import Path

import pytest

import pcm

NOTEBOOKS_DIR = Path(__file__).resolve().parents[1] / "examples" / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
NAMES = [p.stem for p in NOTEBOOKS]
#: seconds a cell may take: a cold numba cache compiles the dynamics kernels (up to a
#: minute) and xdist's other worker shares the two cores
CELL_TIMEOUT = 600
#: what every notebook is (README.md there lists them): at least these
EXPECTED = {"01_first_session", "02_your_design", "03_buckling_stability",
            "04_dynamics_modes", "05_design_studies", "06_sensing_calibration"}


def _needs(*modules):
    """Import the notebook runner's packages, or skip (fail under CI=true)."""
    missing = []
    for name in modules:
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if not missing:
        return
    why = (f"{', '.join(missing)} not installed (the test extra: pip install -c "
           f"constraints.txt -e \".[test]\")")
    if os.environ.get("CI"):
        pytest.fail(f"{why}: in CI the notebooks must run")
    pytest.skip(why)


def test_the_notebooks_are_there():
    assert EXPECTED <= set(NAMES), f"missing: {sorted(EXPECTED - set(NAMES))}"
    readme = (NOTEBOOKS_DIR / "README.md").read_text()
    for p in NOTEBOOKS:
        assert p.name in readme, f"examples/notebooks/README.md does not describe {p.name}"


@pytest.mark.parametrize("name", NAMES)
def test_committed_notebook_has_no_outputs(name):
    """Outputs are made by running, never committed: no outputs, no execution counts
    (plain JSON, so this runs without nbformat)."""
    nb = json.loads((NOTEBOOKS_DIR / f"{name}.ipynb").read_text())
    assert nb["nbformat"] == 4
    assert nb["metadata"]["kernelspec"]["name"] == "python3"
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code, "a notebook without code"
    for i, c in enumerate(nb["cells"]):
        if c["cell_type"] == "code":
            assert c.get("outputs") == [], f"cell {i} has outputs: strip them"
            assert c.get("execution_count") is None, f"cell {i} has an execution count"
    first = "".join(code[0]["source"])
    assert "pcm.__file__" in first, "the first code cell prints where pcm comes from"


@pytest.mark.xdist_group("notebooks")
def test_the_python3_kernel_starts_from_this_environment():
    """ipykernel installs the "python3" kernelspec; jupyter_client runs it with this
    interpreter (a spec's "python" is this sys.executable)."""
    _needs("jupyter_client", "ipykernel")
    from jupyter_client.kernelspec import KernelSpecManager

    specs = KernelSpecManager().find_kernel_specs()
    assert "python3" in specs, f"no python3 kernel: {specs}"
    spec = KernelSpecManager().get_kernel_spec("python3")
    assert "ipykernel" in " ".join(spec.argv), spec.argv
    python = spec.argv[0]
    assert python in ("python", f"python{sys.version_info[0]}") or (
        Path(python).resolve() == Path(sys.executable).resolve()), (
        f"the python3 kernel ({spec.resource_dir}) runs {python}, not {sys.executable}")


@pytest.mark.xdist_group("notebooks")
@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs(name, tmp_path):
    """The notebook, every cell in order, in a fresh kernel whose working folder is a
    temporary one; a cell that raises fails the test."""
    _needs("nbclient", "nbformat", "ipykernel")
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(NOTEBOOKS_DIR / f"{name}.ipynb", as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    try:
        client.execute()
    except CellExecutionError as e:
        plain = re.sub(r"\x1b\[[0-9;]*m", "", str(e))     # the traceback without colours
        pytest.fail(f"{name}.ipynb: a cell raised {e.ename}: {e.evalue}\n{plain}",
                    pytrace=False)
    seconds = time.perf_counter() - t0
    first = next(c for c in nb.cells if c.cell_type == "code")
    text = "".join(o.get("text", "") for o in first.outputs if o.output_type == "stream")
    found = re.search(r" from (\S+)", text)
    assert found, f"first cell printed {text!r}"
    assert Path(found.group(1)).resolve() == Path(pcm.__file__).resolve(), (
        f"the kernel imported pcm from {found.group(1)}, the tests from {pcm.__file__}")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    print(f"{name}.ipynb ran in {seconds:.1f} s")
