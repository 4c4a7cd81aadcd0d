"""Strain along the legs of an equilibrium: what the material is asked to take.

A rod's internal force n and moment m (base frame) at a section, turned into its own
frame (R^T n, R^T m), set the strains of its linear elastic law (Kse, Kbt: paper eq. 2)
at the outer surface, radius r = diameter / 2 (a tube's outer fibre too):

* bending: r |m_1,2| / EI, the curvature change times r (precurvature included: m is
  the change from the stress-free shape);
* axial: |n_3| / EA;
* shear: the torsional shear strain at the surface, r |m_3| / GJ;
* equivalent: the von Mises strain at the surface point where the normal strain is
  largest, sigma_vm / E with sigma = E (|axial| + bending) and tau = G shear:
  sqrt((|axial| + bending)^2 + 3 (G shear / E)^2). Its limit for a material is the
  tensile yield (or, for superelastic NiTi, the end of the recoverable plateau)
  strain.

Transverse shear (|n_1,2| / GA) is neglected: it vanishes at the fibre where bending is
largest and is O(r / L) smaller for slender legs. Dimensionless; arc length s in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import io

__all__ = ["Strain", "strain_of", "KINDS"]

#: The strains reported, in the order of Strain's fields (and of the JSON's ``strain``).
KINDS = ("bending", "axial", "shear", "equivalent")


@dataclass(frozen=True, eq=False)
class Strain:
    """The largest strains along each leg (n,) of an equilibrium, at the outer surface
    (dimensionless): ``bending``, ``axial``, ``shear`` (torsional) and ``equivalent``
    (von Mises), each the largest over the leg's grid points; ``at`` (n,) the arc length
    (m, from the base) where the equivalent strain is largest."""

    bending: np.ndarray
    axial: np.ndarray
    shear: np.ndarray
    equivalent: np.ndarray
    at: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready: ``strain`` {bending, axial, shear, equivalent: a list over legs}
        and ``strain_at_mm`` (where along each leg the equivalent is largest, mm)."""
        return {"strain": {k: io.to_list(getattr(self, k)) for k in KINDS},
                "strain_at_mm": io.to_list(self.at * io.MM)}


def along(rod, R, n, m) -> dict:
    """The strains of one leg at each of its k grid points: rod its
    :class:`pcm.model.rod.Rod`, R (k, 3, 3) the rod frames, n and m (k, 3) the internal
    force (N) and moment (N m), base frame; {kind: (k,)} for each of KINDS."""
    n_loc = np.einsum("kji,kj->ki", R, n)    # R^T n
    m_loc = np.einsum("kji,kj->ki", R, m)
    r = rod.diameter / 2.0
    bending = r * np.hypot(m_loc[:, 0], m_loc[:, 1]) / rod.EI
    axial = np.abs(n_loc[:, 2]) / rod.EA
    shear = r * np.abs(m_loc[:, 2]) / rod.GJ
    g_over_e = rod.shear_modulus / rod.youngs_modulus
    equivalent = np.sqrt((axial + bending) ** 2 + 3.0 * (g_over_e * shear) ** 2)
    return {"bending": bending, "axial": axial, "shear": shear, "equivalent": equivalent}


def strain_of(state, steps: int | None = None) -> Strain:
    """The largest strains along each leg of ``state`` (a converged Solution, or any
    State), from its rod states on the solve's grid (or ``steps`` steps)."""
    out = {k: [] for k in KINDS}
    at = []
    for leg, st in zip(state.design.legs, state.rod_states(steps)):
        e = along(leg.rod, st["R"], st["n"], st["m"])
        for k in KINDS:
            out[k].append(float(e[k].max()))
        at.append(float(st["s"][int(np.argmax(e["equivalent"]))]))
    return Strain(**{k: np.array(v) for k, v in out.items()}, at=np.array(at))
