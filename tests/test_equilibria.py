"""Several equilibria of one actuation and load, each with its stability (issue 4),
checked against the path of equilibria that continuation traces independently."""

from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.continuation import continuation
from pcm.analysis.energy import strain_energy
from pcm.analysis.equilibria import equilibria, potential_energy
from pcm.analysis.stability import stability
from pcm.app.paper import TABLE_I_LENGTHS_MM

ARCH = Path(__file__).parents[1] / "examples" / "buckling" / "snap_arch.toml"
DOWN = np.array([0.0, 0.0, -1.0])


def _crossings(design, lengths, load, br):
    """Equilibria where the traced path crosses ``load`` (N): FK at that load from the
    nearer path point of each crossing."""
    out = []
    for j in range(br.loads.size - 1):
        a, b = br.loads[j] - load, br.loads[j + 1] - load
        if a * b <= 0 and a != b:
            near = br.solutions[j] if abs(a) < abs(b) else br.solutions[j + 1]
            out.append(design.forward(lengths, force=load * DOWN, guess=near).check())
    return out


def test_arch_has_three_equilibria_between_its_folds():
    """Pressed with 20 N (between its limit points, 3.0 and 30.2 N) the arch has three
    equilibria: the inverted arch (lowest energy, stable), the raised arch (stable) and
    the one between them (unstable, highest energy). The search finds exactly these,
    and they are the three crossings of 20 N on the continuation path (1e-6 mm)."""
    d = pcm.load_design(ARCH)
    L = d.nominal_lengths
    eqs = equilibria(d, L, force=20.0 * DOWN)
    assert len(eqs) == 3
    assert [e.report.stable for e in eqs] == [True, True, False]
    z = [e.solution.position[2] for e in eqs]
    assert z[0] < 0.0 < z[2] < z[1]  # inverted, raised, between
    br = continuation(d, L, DOWN, 60.0)
    ref = sorted(s.position[2] for s in _crossings(d, L, 20.0, br))
    assert len(ref) == 3
    assert np.abs(np.sort(z) - ref).max() * 1e3 < 1e-6
    assert [e.energy for e in eqs] == sorted(e.energy for e in eqs)


def test_prototype_fold_partner_is_found():
    """Table I configuration 4 under 14.5 N (below its 15.17 N limit point): the working
    equilibrium is stable and the lowest in energy, and the unstable one beyond the fold
    that continuation reaches at the same load is among those found (1e-6 mm)."""
    d = pcm.load_design()
    L = TABLE_I_LENGTHS_MM[3] * 1e-3
    eqs = equilibria(d, L, force=14.5 * DOWN)
    assert eqs[0].report.stable
    assert all(not e.report.stable for e in eqs[1:])
    br = continuation(d, L, DOWN, 20.0, max_points=60)
    partner = _crossings(d, L, 14.5, br)[1]  # the first crossing after the fold
    assert not stability(partner).stable
    gap = min(np.abs(e.solution.position - partner.position).max() for e in eqs)
    assert gap * 1e3 < 1e-6


def test_strain_energy_grows_by_the_work_of_the_load():
    """Along the path of equilibria of a conservative system dU = F d(delta): the strain
    energy grows by the load's work. For the arch pressed down by F, dU/dF = -F dz/dF,
    by central differences in F within 1e-6 relative; and the potential energy is the
    strain energy minus that work, U + F z."""
    d = pcm.load_design(ARCH)
    L = d.nominal_lengths
    F, h = 10.0, 1e-3
    sp, s0, sm = (d.forward(L, force=f * DOWN).check() for f in (F + h, F, F - h))
    dU = (strain_energy(sp) - strain_energy(sm)) / (2 * h)
    dz = (sp.position[2] - sm.position[2]) / (2 * h)
    assert dU == pytest.approx(-F * dz, rel=1e-6)
    assert potential_energy(s0) == pytest.approx(strain_energy(s0) + F * s0.position[2],
                                                 rel=1e-12)


def test_cli_fk_all(capsys):
    """`pcm fk --all --json` in-process and as a subprocess: the arch's three equilibria at
    20 N with their stability, lowest energy first, in mm."""
    import json
    import subprocess
    import sys

    from pcm.app.cli import main
    argv = ["fk", "--design", str(ARCH), "--lengths", "100.124922", "100.124922",
            "--force", "0", "0", "-20", "--all", "--json"]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)["equilibria"]
    assert [r["stable"] for r in rows] == [True, True, False]
    assert rows[0]["position_mm"][2] < 0 < rows[2]["position_mm"][2] < rows[1]["position_mm"][2]
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli"] + argv, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    sub = json.loads(r.stdout)["equilibria"]
    assert [x["position_mm"] for x in sub] == [x["position_mm"] for x in rows]
