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

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .. import io
from ..engine import kernels as K

__all__ = ["Strain", "RodState", "strain_of", "along", "KINDS", "TYPICAL_LIMITS",
           "typical_limits_text"]

#: The strains reported, in the order of Strain's fields (and of the JSON's ``strain``).
KINDS = ("bending", "axial", "shear", "equivalent")

#: Typical elastic limits of the equivalent strain, (material, low, high), as context
#: where a design sets no ``yield_strain``: spring steel (music wire, ASTM A228: a
#: tensile yield of about 1,300 to 1,800 MPa at E = 207 GPa) and superelastic NiTi (the
#: end of its recoverable plateau, about 4 to 8%; less for a long fatigue life). Not
#: applied to any design: a design's own limit is its ``[rod] yield_strain``.
TYPICAL_LIMITS = (("spring steel", 0.006, 0.009), ("superelastic NiTi", 0.04, 0.08))


def typical_limits_text() -> str:
    """:data:`TYPICAL_LIMITS` in words, in percent."""
    return ", ".join(f"{name} about {100 * lo:g} to {100 * hi:g}%"
                     for name, lo, hi in TYPICAL_LIMITS)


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

    @classmethod
    def of_peaks(cls, peaks) -> "Strain":
        """From the verdicts' scan (peaks (..., n, NPEAK), the kernel layout's PK_ slots:
        one equilibrium, or a stack of them)."""
        p = np.asarray(peaks)
        return cls(bending=p[..., K.PK_BENDING], axial=p[..., K.PK_AXIAL],
                   shear=p[..., K.PK_SHEAR], equivalent=p[..., K.PK_EQUIVALENT],
                   at=p[..., K.PK_AT])

    def stacked(self) -> np.ndarray:
        """(..., n, 4) the four kinds of :data:`KINDS` stacked on a last axis."""
        return np.stack([getattr(self, k) for k in KINDS], axis=-1)

    def to_dict(self) -> dict:
        """JSON-ready: ``strain`` {bending, axial, shear, equivalent: a list over legs}
        and ``strain_at_mm`` (where along each leg the equivalent is largest, mm)."""
        return {"strain": {k: io.to_list(getattr(self, k)) for k in KINDS},
                "strain_at_mm": io.to_list(self.at * io.MM)}


class RodState(Mapping):
    """One leg's state along its arc length, at k grid points (SI units, base frame):
    ``s`` (k,) arc length from the base (m), ``p`` (k, 3) the centreline (m), ``R`` (k,
    3, 3) the rod frames, ``n`` (k, 3) the internal force (N) and ``m`` (k, 3) the
    internal moment (N m; the paper's eq. 3: what the material beyond s exerts on the
    material before it), and ``strain``: {kind: (k,)} of :data:`KINDS` at the outer
    surface (dimensionless), computed on first use. Read as attributes (``st.p``) or, as
    in pcm 0.1, as a mapping of s, p, R, n, m (``st["p"]``, ``dict(st)``)."""

    __slots__ = ("s", "p", "R", "n", "m", "_rod", "_strain")
    KEYS = ("s", "p", "R", "n", "m")

    def __init__(self, s, p, R, n, m, rod=None):
        self.s, self.p, self.R, self.n, self.m = s, p, R, n, m
        self._rod, self._strain = rod, None

    @property
    def strain(self) -> dict:
        """{kind: (k,)} the strains at each grid point (:func:`along`)."""
        if self._strain is None:
            if self._rod is None:
                raise AttributeError("strain: this rod state has no rod (a drawn shape)")
            self._strain = along(self._rod, self.R, self.n, self.m)
        return self._strain

    def __getitem__(self, key):
        if key not in self.KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self.KEYS)

    def __len__(self) -> int:
        return len(self.KEYS)

    def __repr__(self) -> str:
        return (f"RodState({len(self.s)} points, s 0..{self.s[-1] * 1e3:.4g} mm; "
                f"attributes s, p, R, n, m, strain)")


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
    out: dict[str, list[float]] = {k: [] for k in KINDS}
    at: list[float] = []
    for leg, st in zip(state.design.legs, state.rod_states(steps)):
        e = along(leg.rod, st["R"], st["n"], st["m"])
        for k in KINDS:
            out[k].append(float(e[k].max()))
        at.append(float(st["s"][int(np.argmax(e["equivalent"]))]))
    return Strain(**{k: np.array(v) for k, v in out.items()}, at=np.array(at))
