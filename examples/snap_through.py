"""Buckling and snap-through of a shallow arch (examples/buckling/snap_arch.toml).

Pressed down, the arch's path of equilibria rises to a limit point, where a robot under
a growing load snaps to the inverted arch. Three ways to see it:

1. ``critical_load`` (what ``pcm buckle`` does): the load where the equilibrium stops
   being stable, and its type;
2. ``continuation``: the whole path, round both folds, and the jump target;
3. ``equilibria``: between the folds, the three shapes one load admits.

    python examples/snap_through.py [OUT.png]
"""

import sys
from pathlib import Path

import pcm
from pcm.app import plot
from pcm.analysis.continuation import continuation
from pcm.analysis.equilibria import equilibria
from pcm.analysis.loading import critical_load

out = sys.argv[1] if len(sys.argv) > 1 else "snap_through.png"
arch = pcm.load_design(Path(__file__).parent / "buckling" / "snap_arch.toml")
L = arch.nominal_lengths  # m
down = [0.0, 0.0, -1.0]

c = critical_load(arch, L, down, 60.0)
print(f"critical load {c.critical_load:.4f} N ({c.kind}); snaps to z = "
      f"{c.jump.position[2] * 1e3:.3f} mm")

path = continuation(arch, L, down, 60.0)
print(f"path: {path.loads.size} points, limit points at "
      f"{', '.join(f'{f:.4f}' for f in path.limit_points)} N; stability "
      + ", ".join(f"{what} at {lam:.4f} N" for lam, what, _ in path.stability_changes))

for e in equilibria(arch, L, force=[0.0, 0.0, -20.0]):
    print(f"at 20 N: z = {e.solution.position[2] * 1e3:7.3f} mm, "
          f"{'stable' if e.report.stable else 'unstable'}, energy {e.energy:.5f} J")

plot.save(plot.figure_branch(path, title="shallow arch pressed down"), out)
print("figure:", out)
