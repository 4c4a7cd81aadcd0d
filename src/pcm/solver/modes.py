"""Natural frequencies and mode shapes of a robot linearised about an equilibrium
(solver layer). SI units, base frame.

The legs are Cosserat rods with inertia (rho A, rho J; J = diag(I, I, 2I) of the
section) and the platform a rigid body (``Design.platform_mass``, ``platform_com``,
``platform_inertia``). Small harmonic motion at omega about a converged static solution
is a linear boundary-value problem in arc length: each leg's six base perturbations are
carried to its tip by the linearised rod equations (:mod:`pcm.engine.kernels.modes`), and the
tip conditions and the platform's Newton-Euler equations give a square matrix
Z(lambda), lambda = omega^2, singular exactly at an eigenvalue. Z is an entire function
of lambda (no poles: the transfer is integrated from the base), found here by the method
of successive linear problems (Ruhe, SIAM J. Numer. Anal. 10, 1973): at lambda_k, the
generalised eigenproblem Z(lambda_k) v = -mu Z'(lambda_k) v gives the step mu to the
nearest eigenvalue, with quadratic convergence; repeated eigenvalues (symmetric designs)
show as several mu near zero. Starting points come from the same linear problem at
lambda marching up by MARCH, so that eigenvalues in between are not skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import io
from ..engine import kernels, packing
from ..model import so3
from ..model.limits import check_range
from .results import Drawing, Solution

__all__ = ["Modes", "modes"]

#: Relative step of the central difference of Z in lambda.
DLAMBDA = 1e-5
#: Ratio of successive expansion points of the search (in lambda), and their number.
MARCH = 1.3
MAX_MARCH = 200
#: A singular value of the scaled Z this small relative to the largest counts as zero.
SINGULAR = 1e-9
#: A start this close (relative) to an eigenvalue found is not refined again.
NEAR = 1e-3
#: Convergence of the successive linear problems: |mu| <= MODE_TOL * lambda.
MODE_TOL = 1e-11
#: Most modes searched for.
MAX_COUNT = 24


@dataclass(frozen=True)
class Modes:
    """The lowest natural vibrations of a robot about an equilibrium.

    frequencies_Hz : (k,) ascending natural frequencies (Hz), repeated ones listed once
        per mode.
    platform : (k, 6) each mode's platform motion [dx, dy, dz (m), dpsi (3, rad, a
        rotation vector in the base frame)], normalised to unit largest entry of the
        scaled mode vector; a mode without platform motion has zeros here.
    vectors : (k, 6n + 6) the scaled null vectors of Z (see kernels.modes.modal_matrix).
    residuals : (k,) smallest singular value of Z at each frequency relative to its
        largest: how singular the matrix is there (about 1e-10 or below when converged).
    solution : the equilibrium linearised about. steps : integration steps per leg of
    the search (mode shapes are drawn on that grid).
    """

    frequencies_Hz: np.ndarray
    platform: np.ndarray
    vectors: np.ndarray
    residuals: np.ndarray
    solution: Solution

    steps: int = 0

    def to_dict(self) -> dict:
        """Plain-data form (the CLI's JSON): frequencies (Hz), each mode's platform
        motion [dx, dy, dz (mm), drx, dry, drz (deg)] for a largest rod or platform
        displacement of 1 mm, and how singular Z is at each frequency."""
        plat = []
        for k in range(self.frequencies_Hz.size):
            a = self._unit(k)
            plat.append(np.r_[self.platform[k, :3] * a,
                              np.degrees(self.platform[k, 3:] * a * 1e-3)].tolist())
        return {"frequencies_Hz": self.frequencies_Hz.tolist(),
                "platform_mode_mm_deg": plat,
                "relative_singular_value": self.residuals.tolist()}

    def _rows(self) -> list[list]:
        return [[k + 1, f, *p] for k, (f, p) in enumerate(zip(
            self.frequencies_Hz, self.to_dict()["platform_mode_mm_deg"]))]

    def text(self) -> str:
        """The table for people: each mode's frequency (Hz) and platform motion (mm, deg
        per mm of largest displacement), under a title naming the equilibrium."""
        sol = self.solution
        return "\n".join([f"{sol.design.name}: natural modes about the FK equilibrium "
                          f"({sol.verdict})", "  mode  frequency (Hz)   platform motion "
                          "[x y z mm, rx ry rz deg] per mm of largest displacement"]
                         + [f"  {r[0]:4d}  {r[1]:14.5g}   " + " ".join(f"{v:8.4f}" for v in r[2:])
                            for r in self._rows()])

    def to_csv(self, path) -> None:
        """One row per mode: mode, frequency_Hz, dx_mm .. drz_deg (as :meth:`to_dict`)."""
        io.write_csv(path, ["mode", "frequency_Hz"] + [f"d{c}" for c in io.POSE_COLUMNS],
                     self._rows())

    def rod_displacements(self, k: int) -> list[np.ndarray]:
        """Mode k's displacement of each rod's centreline, (steps + 1, 3) per leg (m,
        base frame, on the grid the frequencies were found on), in the units of the
        mode vector (see :meth:`_unit` for a normalised one)."""
        sol = self.solution
        d = sol.design
        P, leg_flags, _ = packing.packed(d)
        inertia = packing.leg_inertia(d)
        lam = (2.0 * np.pi * self.frequencies_Hz[k]) ** 2
        usc = packing.step_unknown_scales(d, packing.scales(d, sol.lengths))
        scheme = kernels.SCHEME_NAMES.index(sol.scheme)
        out = []
        for i in range(d.n_legs):
            rec = np.zeros((self.steps + 1, kernels.NZ, 6))
            kernels.leg_transfer(P[i], leg_flags[i], float(sol.lengths[i]), sol._x[i].copy(),
                                 inertia[i], lam, self.steps, scheme,
                                 np.zeros((kernels.NZ, 6)), rec)
            a = self.vectors[k, 6 * i:6 * i + 6] * usc[i]
            out.append(packing.perturbation_positions(rec) @ a)
        return out

    def _unit(self, k: int) -> float:
        """The factor that makes mode k's largest rod or platform displacement 1 m."""
        big = max(float(np.linalg.norm(dp, axis=1).max()) for dp in self.rod_displacements(k))
        big = max(big, float(np.linalg.norm(self.platform[k, :3])))
        return 1.0 / big if big > 0 else 1.0

    def displaced(self, k: int, amplitude: float) -> Drawing:
        """For drawing (not an equilibrium): the robot moved along mode k so that its
        largest rod displacement is ``amplitude`` (m)."""
        sol = self.solution
        a = amplitude * self._unit(k)
        states = tuple(dict(st, p=st["p"] + a * dp) for st, dp in
                       zip(sol.rod_states(self.steps), self.rod_displacements(k)))
        return Drawing(design=sol.design, lengths=sol.lengths, force=sol.force,
                       moment=sol.moment, _x=sol._x,
                       position=sol.position + a * self.platform[k, :3],
                       R=so3.exp(a * self.platform[k, 3:]) @ sol.R, steps=self.steps,
                       scheme=sol.scheme, shapes=states)


class _Problem:
    """Z(lambda) of one equilibrium, scaled, with its derivative by central differences."""

    def __init__(self, sol: Solution, steps: int):
        d = sol.design
        P, leg_flags, _ = packing.packed(d)
        self.args = (P, leg_flags, sol.lengths, sol._x, sol.position, sol.R,
                     packing.load_vector(d, sol.force, sol.moment), packing.leg_inertia(d),
                     float(d.platform_mass), np.asarray(d.platform_inertia, dtype=float),
                     packing.scales(d, sol.lengths))
        self.steps = steps
        self.scheme = kernels.SCHEME_NAMES.index(sol.scheme)

    def Z(self, lam: float) -> np.ndarray:
        return kernels.modal_matrix(*self.args, float(lam), self.steps, self.scheme)

    def steps_to_roots(self, lam: float, ref: float) -> np.ndarray:
        """The real mu of Z(lam) v = -mu Z'(lam) v, by |mu| ascending (Z' by central
        differences)."""
        import scipy.linalg
        h = DLAMBDA * max(abs(lam), ref)
        dZ = (self.Z(lam + h) - self.Z(lam - h)) / (2.0 * h)
        mu = scipy.linalg.eigvals(self.Z(lam), -dZ)
        mu = mu[np.isfinite(mu)]
        real = mu[np.abs(mu.imag) <= 1e-6 * np.abs(mu)].real
        return real[np.argsort(np.abs(real))]


def _refine(prob: _Problem, lam: float, ref: float, max_iter: int = 40):
    """Successive linear problems from lam: (eigenvalue, multiplicity, singular values
    of Z there, right singular vectors as rows) or None."""
    for _ in range(max_iter):
        mu = prob.steps_to_roots(lam, ref)
        if mu.size == 0:
            return None
        new = lam + mu[0]
        if new <= 0.0:
            return None
        if abs(mu[0]) <= MODE_TOL * new:
            # multiplicity: the singular values of Z that vanish there
            _, sv, Vh = np.linalg.svd(prob.Z(new))
            return new, max(int(np.sum(sv <= SINGULAR * sv[0])), 1), sv, Vh
        lam = new
    return None


def modes(sol: Solution, count: int = 6, steps: int | None = None) -> Modes:
    """The ``count`` lowest natural frequencies and modes of the robot about ``sol`` (a
    converged static solution, checked), with ``steps`` integration steps per leg
    (default: 5 times the solution's).

    Raises ValueError if a leg has no density (``density_kg_m3``), and RuntimeError when
    no eigenvalue can be found."""
    sol.check()
    d = sol.design
    check_range("count", count, 1, MAX_COUNT)
    for i, leg in enumerate(d.legs):
        if not leg.rod.density > 0.0:
            raise ValueError(f"leg {i + 1}: modes need the rod's density (density_kg_m3 > 0)")
    prob = _Problem(sol, 5 * sol.steps if steps is None else int(steps))
    # the eigenvalue scale: the lowest estimate of the linear problem at zero
    mu0 = prob.steps_to_roots(0.0, 1.0)
    pos = np.sort(mu0[mu0 > 0.0])
    if pos.size == 0:
        raise RuntimeError("no vibration eigenvalue found (is the equilibrium stable?)")
    ref = float(pos[0])
    found: list[tuple] = []  # (eigenvalue, multiplicity, singular values, vectors)
    # march the expansion point e up by MARCH: the linear problem at e gives the
    # eigenvalues near e, refined from there; a fine march leaves none between
    e = 0.25 * ref
    for _ in range(MAX_MARCH):
        for m in prob.steps_to_roots(e, ref)[:3]:
            lam0 = e + float(m)
            if lam0 <= 0.0 or abs(m) > 0.5 * e:
                continue
            if any(abs(f[0] - lam0) <= NEAR * f[0] for f in found):
                continue  # it would converge to that one (a repeated root shows there)
            got = _refine(prob, lam0, ref)
            if got is not None and not any(abs(f[0] - got[0]) <= 1e-7 * got[0]
                                           for f in found):
                found.append(got)
        found.sort(key=lambda f: f[0])
        if sum(f[1] for f in found) >= count:
            top = found[count - 1][0] if len(found) >= count else found[-1][0]
            if e > top * MARCH:
                break
        e *= MARCH
    if not found:
        raise RuntimeError("the successive linear problems did not converge to any "
                           "eigenvalue")
    lams: list[float] = []
    vecs = []
    rel = []
    for lam, mult, s, Vh in found:
        for j in range(mult):
            lams.append(lam)
            v = Vh[-1 - j]
            vecs.append(v / np.abs(v).max())
            rel.append(s[-1 - j] / s[0])
        if len(lams) >= count:
            break
    lams_a = np.array(lams[:count])
    V = np.array(vecs[:count])
    n = d.n_legs
    ls = packing.scales(d, sol.lengths)[0]
    plat = V[:, 6 * n:6 * n + 6].copy()
    plat[:, :3] *= ls
    return Modes(frequencies_Hz=np.sqrt(lams_a) / (2.0 * np.pi), platform=plat, vectors=V,
                 residuals=np.array(rel[:count]), solution=sol, steps=prob.steps)
