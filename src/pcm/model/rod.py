"""A leg's rod: cross-section, material, stress-free shape and distributed loads.

SI units throughout (m, Pa, kg/m^3, 1/m, N/m). The constitutive law is the paper's
eq. (4): n = R Kse (v - v*), m = R Kbt (u - u*) with Kse = diag(GA, GA, EA) and
Kbt = diag(EI, EI, GJ) for a solid round wire or a round tube.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Rod", "AIR_DENSITY"]

#: Density of air (kg/m^3) at 20 degC and 1 atm, for the rods' drag.
AIR_DENSITY = 1.204


def _vec3(v) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class Rod:
    """Elastic rod of round (solid or hollow) cross-section.

    Attributes
    ----------
    diameter : outer diameter (m).
    youngs_modulus : E (Pa).
    poisson_ratio : nu, in (-1, 0.5); the shear modulus is G = E / (2 (1 + nu)).
    inner_diameter : bore of a tube (m); 0 for a solid wire.
    density : mass density (kg/m^3); with gravity it gives the self weight rho A g.
    viscosity : Kelvin-Voigt material damping eta (Pa s), the shear viscosity; only the
        dynamics use it (Bse = eta diag(A, A, 3A), Bbt = eta diag(3I, 3I, J)).
    drag_coefficient : C_d of the rod in cross flow (about 1.2 for a cylinder at low
        Reynolds numbers; 0: no air drag); the dynamics apply rho_air C_d D |v_n| v_n / 2
        per length, v_n the velocity across the rod, rho_air = AIR_DENSITY.
    precurvature : u*, the stress-free curvature in the rod's own frame (1/m); x and y
        components bend, z twists. Zero for a straight rod.
    distributed_force : extra force per unit length f (N/m), base frame, constant.
    distributed_moment : moment per unit length l (N m / m), base frame, constant.
    """

    diameter: float
    youngs_modulus: float
    poisson_ratio: float
    inner_diameter: float = 0.0
    density: float = 0.0
    viscosity: float = 0.0
    drag_coefficient: float = 0.0
    precurvature: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distributed_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distributed_moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yield_strain: float | None = None

    def __post_init__(self):
        for name in ("precurvature", "distributed_force", "distributed_moment"):
            object.__setattr__(self, name, _vec3(getattr(self, name)))
        for name in ("diameter", "youngs_modulus", "poisson_ratio", "inner_diameter",
                     "density", "viscosity", "drag_coefficient"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"rod {name} must be finite, got {v!r}")
            object.__setattr__(self, name, v)
        if not self.diameter > 0.0:
            raise ValueError(f"rod diameter must be > 0, got {self.diameter!r} m")
        if not (0.0 <= self.inner_diameter < self.diameter):
            raise ValueError(
                f"rod inner diameter must be >= 0 and smaller than the outer diameter "
                f"{self.diameter!r} m, got {self.inner_diameter!r} m")
        if not self.youngs_modulus > 0.0:
            raise ValueError(f"Young's modulus must be > 0, got {self.youngs_modulus!r} Pa")
        if not (-1.0 < self.poisson_ratio < 0.5):
            raise ValueError(f"Poisson ratio must be in (-1, 0.5), got {self.poisson_ratio!r}")
        if not self.density >= 0.0:
            raise ValueError(f"density must be >= 0, got {self.density!r} kg/m^3")
        if not self.viscosity >= 0.0:
            raise ValueError(f"viscosity must be >= 0, got {self.viscosity!r} Pa s")
        if self.yield_strain is not None:
            object.__setattr__(self, "yield_strain", float(self.yield_strain))
            if not 0.0 < self.yield_strain < 1.0:
                raise ValueError(f"yield strain must be in (0, 1), got {self.yield_strain!r}")
        if not self.drag_coefficient >= 0.0:
            raise ValueError(f"drag coefficient must be >= 0, got {self.drag_coefficient!r}")
        for name in ("precurvature", "distributed_force", "distributed_moment"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"rod {name} must be finite, got {getattr(self, name)!r}")
        # The solver divides by EA, GA, EI and GJ: they must be normal positive floats
        # (a diameter of 1e200 m overflows d**4, one of 1e-100 m underflows it to 0).
        try:
            stiff = (self.EA, self.GA, self.EI, self.GJ)
        except OverflowError:
            stiff = (np.inf,)
        if not all(np.isfinite(k) and k >= np.finfo(float).tiny for k in stiff):
            raise ValueError(
                f"rod section stiffness out of range (EA, GA, EI, GJ must be finite and "
                f"> 0; diameter {self.diameter!r} m, Young's modulus "
                f"{self.youngs_modulus!r} Pa)")

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def area(self) -> float:
        """Cross-section area A (m^2)."""
        return np.pi / 4.0 * (self.diameter**2 - self.inner_diameter**2)

    @property
    def second_moment(self) -> float:
        """Second moment of area I about a diameter (m^4)."""
        return np.pi / 64.0 * (self.diameter**4 - self.inner_diameter**4)

    @property
    def polar_moment(self) -> float:
        """Polar moment J = 2 I (m^4), exact for round sections."""
        return 2.0 * self.second_moment

    @property
    def EA(self) -> float:
        """Axial stiffness (N)."""
        return self.youngs_modulus * self.area

    @property
    def GA(self) -> float:
        """Shear stiffness (N)."""
        return self.shear_modulus * self.area

    @property
    def EI(self) -> float:
        """Bending stiffness (N m^2)."""
        return self.youngs_modulus * self.second_moment

    @property
    def GJ(self) -> float:
        """Torsional stiffness (N m^2)."""
        return self.shear_modulus * self.polar_moment

    @property
    def kse(self) -> np.ndarray:
        """diag(Kse) = (GA, GA, EA) (N)."""
        return np.array([self.GA, self.GA, self.EA])

    @property
    def kbt(self) -> np.ndarray:
        """diag(Kbt) = (EI, EI, GJ) (N m^2)."""
        return np.array([self.EI, self.EI, self.GJ])

    @property
    def spin_symmetric(self) -> bool:
        """True when spinning the rod about its tangent leaves it unchanged (round section
        and no bending precurvature): a torsion-free base's spin angle then drops out."""
        return self.precurvature[0] == 0.0 and self.precurvature[1] == 0.0

    def line_force(self, gravity) -> np.ndarray:
        """Distributed force per unit length (N/m, base frame): self weight rho A g plus
        the extra distributed force."""
        return self.density * self.area * np.asarray(gravity, dtype=float) + np.asarray(
            self.distributed_force)
