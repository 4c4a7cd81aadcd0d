"""The parameters a design study varies, and how each is applied to a design file's
contents (the parsed TOML: file units, mm, deg, GPa, kg).

A key is a design file's own number by its TOML path (``rod.diameter_mm``,
``platform.mass_kg``, ...) or a derived parameter the study applies itself:

* ``scale``: every length of the design times the factor (points, radii, rod diameters,
  the reference pose and lengths, the platform's centre of mass), curvatures divided by
  it, the platform's mass times its cube and its inertia times its fifth power, a
  distributed force (N/m) times it and a distributed moment (N m/m) times its square:
  the same robot made smaller or larger, of the same materials. Gravity is not scaled.
* ``pattern.base_radius_mm``, ``pattern.platform_radius_mm``, ``pattern.major_angle_deg``,
  ``pattern.platform_rotation_deg``: the ``[pattern]`` section's; a design given as
  ``[[leg]]`` tables that form a regular pattern (the prototype does) is rewritten as
  that pattern first, else these keys are refused.
* ``legs``: the leg count of the regular pattern (the major angle keeps its fraction of
  a pair's sector; an odd count is evenly spaced).
* ``height_mm``: the reference pose's height (``[nominal] position_mm``'s z).

Order: the TOML keys first, then ``legs``, the pattern keys, ``height_mm`` and ``scale``
last (so that ``scale`` scales a varied diameter too). A changed pattern, leg count or
height drops ``[nominal] lengths_mm``: the study's reference is the pose (see
:mod:`pcm.analysis.study.metrics`).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ...model.design import pattern_points

__all__ = ["TOML_KEYS", "DERIVED_KEYS", "VALID_KEYS", "INTEGER_KEYS", "check_key", "apply",
           "as_pattern"]

#: Numbers of a design file a study may set, by TOML path.
TOML_KEYS = ("rod.diameter_mm", "rod.inner_diameter_mm", "rod.youngs_modulus_GPa",
             "rod.poisson_ratio", "rod.density_kg_m3", "rod.yield_strain",
             "rod.viscosity_Pa_s", "rod.drag_coefficient", "platform.mass_kg")
PATTERN_KEYS = ("pattern.base_radius_mm", "pattern.platform_radius_mm",
                "pattern.major_angle_deg", "pattern.platform_rotation_deg")
#: Parameters the study derives and applies itself (see the module doc).
DERIVED_KEYS = ("scale", "legs", "height_mm") + PATTERN_KEYS
VALID_KEYS = TOML_KEYS + DERIVED_KEYS
#: Keys whose values are whole numbers.
INTEGER_KEYS = ("legs",)
_ORDER = {k: i for i, k in enumerate(TOML_KEYS + ("legs",) + PATTERN_KEYS
                                     + ("height_mm", "scale"))}


class KeyRefused(ValueError):
    """A key the study cannot apply to the base design (the message says why)."""


def check_key(key: str) -> None:
    """ValueError naming the valid keys unless ``key`` is one."""
    if key not in VALID_KEYS:
        raise ValueError(f"unknown study key {key!r}; valid keys: {', '.join(VALID_KEYS)}")


def as_pattern(data: dict) -> dict:
    """``data`` (a design file's contents) with a ``[pattern]`` section: its own, or the
    regular pattern its ``[[leg]]`` tables form (then the legs are replaced by it).
    KeyRefused when the legs form none (pcm.model.design.pattern_points' layout, to
    1e-6 mm, with one joint pair, no per-leg rod or rotation)."""
    if "pattern" in data:
        return data
    legs = data.get("leg") or []
    n = len(legs)
    why = "the design has no [pattern] and its [[leg]] tables are not a regular pattern"
    if n < 1 or any(set(t) - {"base_mm", "platform_mm", "base_joint", "platform_joint"}
                    for t in legs):
        raise KeyRefused(why)
    joints = {(t.get("base_joint"), t.get("platform_joint")) for t in legs}
    base = np.array([t["base_mm"] for t in legs], float)
    plat = np.array([t["platform_mm"] for t in legs], float)
    if len(joints) != 1 or np.abs(base[:, 2]).max() > 1e-9 or np.abs(plat[:, 2]).max() > 1e-9:
        raise KeyRefused(why)
    rb, rp = float(np.linalg.norm(base[0])), float(np.linalg.norm(plat[0]))
    ang = np.degrees(np.arctan2(plat[:, 1], plat[:, 0]))
    if n % 2 == 0:
        a = float((ang[1] - ang[0]) % 360.0)
        rot = float((ang[0] + ang[1]) / 2 if abs(ang[1] - ang[0]) < 180 else 0.0)
    else:
        a, rot = None, float(ang[0])
    bj, pj = joints.pop()
    try:
        b, p = pattern_points(n, rb, rp, a, rot)
    except ValueError:
        raise KeyRefused(why) from None
    if np.abs(b - base).max() > 1e-6 or np.abs(p - plat).max() > 1e-6:
        raise KeyRefused(why)
    out = {k: v for k, v in data.items() if k != "leg"}
    out["pattern"] = {"legs": n, "base_radius_mm": rb, "platform_radius_mm": rp,
                      "platform_rotation_deg": rot, "base_joint": bj, "platform_joint": pj}
    if a is not None:
        out["pattern"]["major_angle_deg"] = a
    return out


def _drop_lengths(data: dict) -> None:
    nominal = data.get("nominal")
    if isinstance(nominal, dict):
        nominal.pop("lengths_mm", None)


def _scaled(table: dict, keys: dict) -> None:
    for key, power in keys.items():
        if key in table:
            v = table[key]
            table[key] = [x * power for x in v] if isinstance(v, list) else v * power


def _scale(data: dict, s: float) -> None:
    rod = {"diameter_mm": s, "inner_diameter_mm": s, "precurvature_per_m": 1 / s,
           "distributed_force_N_per_m": s, "distributed_moment_Nm_per_m": s * s}
    _scaled(data.get("rod", {}), rod)
    for t in data.get("leg") or []:
        _scaled(t, {"base_mm": s, "platform_mm": s})
        _scaled(t.get("rod", {}), rod)
    _scaled(data.get("pattern", {}), {"base_radius_mm": s, "platform_radius_mm": s})
    p = data.get("platform", {})
    _scaled(p, {"mass_kg": s ** 3, "center_of_mass_mm": s})
    if "inertia_kg_m2" in p:
        p["inertia_kg_m2"] = (np.asarray(p["inertia_kg_m2"], float) * s ** 5).tolist()
    _scaled(data.get("nominal", {}), {"position_mm": s, "lengths_mm": s})


def _legs(data: dict, n: int) -> None:
    t = data["pattern"]
    old, a = t["legs"], t.pop("major_angle_deg", None)
    if n % 2 == 0 and old % 2 == 0 and a is not None:
        t["major_angle_deg"] = a * old / n      # the same fraction of a pair's sector
    t["legs"] = n
    if "leg" in data:
        data["leg"] = [o for o in data["leg"] if o.get("leg", 0) <= n]
    _drop_lengths(data)


def apply(base: dict, parameters: dict) -> dict:
    """A copy of the design file contents ``base`` with ``parameters`` {key: value}
    applied in the module doc's order. KeyRefused when a key cannot apply to it."""
    data = copy.deepcopy(base)
    for key in sorted(parameters, key=_ORDER.__getitem__):
        v = parameters[key]
        if key in TOML_KEYS:
            table, name = key.split(".")
            data.setdefault(table, {})[name] = float(v)
        elif key == "scale":
            if not v > 0:
                raise KeyRefused(f"scale: must be > 0, got {v:g}")
            _scale(data, float(v))
        elif key == "height_mm":
            nominal = data.setdefault("nominal", {})
            if "position_mm" not in nominal:
                raise KeyRefused("height_mm: the design has no [nominal] position_mm")
            nominal["position_mm"] = list(nominal["position_mm"][:2]) + [float(v)]
            _drop_lengths(data)
        else:
            data = as_pattern(data)
            if key == "legs":
                if not (float(v).is_integer() and v >= 1):
                    raise KeyRefused(f"legs: must be a whole number >= 1, got {v:g}")
                _legs(data, int(v))
            else:
                data["pattern"][key.split(".")[1]] = float(v)
                _drop_lengths(data)
    return data


def is_positive_number(values) -> bool:
    """Whether every value is a finite number > 0 (a power law can be fitted over it)."""
    return all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in values)
