"""The numbers urdfdom reads: which attributes, how many numbers, and their grammar.

urdfdom silently drops a whole ``<inertial>`` whose mass it cannot read, so every numeric
attribute it reads must hold the right count of plain finite decimal numbers.
"""

from __future__ import annotations

import re
import unicodedata
import xml.etree.ElementTree as ET

import numpy as np

from ._problems import Problems

NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
"""The strict float grammar: ASCII digits only (``\\d`` and :func:`float` also accept
Arabic-Indic, Devanagari, fullwidth... digits, which urdfdom cannot read: it would drop the
value, and with a mass the whole ``<inertial>``)."""

Spec = tuple[tuple[str, tuple[tuple[str, int, bool], ...]], ...]
"""(element path, ((attribute, number count, required), ...)) read by urdfdom."""

_POSE = (("xyz", 3, False), ("rpy", 3, False))
_LIMIT = (("lower", 1, False), ("upper", 1, False), ("effort", 1, True), ("velocity", 1, True))
_SAFETY = ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")
JOINT_NUMBERS: Spec = (
    ("origin", _POSE),
    ("axis", (("xyz", 3, False),)),
    ("limit", _LIMIT),
    ("dynamics", (("damping", 1, False), ("friction", 1, False))),
    ("mimic", (("multiplier", 1, False), ("offset", 1, False))),
    ("calibration", (("rising", 1, False), ("falling", 1, False))),
    ("safety_controller", tuple((a, 1, False) for a in _SAFETY)),
)
INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_GEOMETRY: Spec = (
    ("origin", _POSE),
    ("geometry/box", (("size", 3, True),)),
    ("geometry/cylinder", (("radius", 1, True), ("length", 1, True))),
    ("geometry/sphere", (("radius", 1, True),)),
    ("geometry/mesh", (("scale", 3, False),)),
    ("material/color", (("rgba", 4, True),)),
)
LINK_NUMBERS: Spec = (
    ("inertial/origin", _POSE),
    ("inertial/mass", (("value", 1, True),)),
    ("inertial/inertia", tuple((a, 1, True) for a in INERTIA)),
    *((f"{kind}/{path}", spec) for kind in ("visual", "collision") for path, spec in _GEOMETRY),
)


def check_numbers(owner: ET.Element, where: str, spec: Spec, problems: Problems) -> None:
    """Every numeric attribute urdfdom reads must hold the right count of finite numbers."""
    for path, attributes in spec:
        for elem in owner.iterfind(path):
            for attr, count, required in attributes:
                raw = elem.get(attr)
                if raw is None:
                    if required:
                        problems.errors.append(f"{where}: <{path}> has no {attr}= attribute")
                    continue
                problem = _number_problem(raw, count, "inertial" in path)
                problem = problem or _range_problem(path, attr, raw)
                if problem:
                    problems.errors.append(f"{where}: <{path} {attr}={raw!r}>{problem}")


MAX_LENGTH = 1e4
"""Largest |coordinate| accepted in an ``<origin xyz=...>`` [m] (10 km)."""
MAX_ANGLE = 1e3
"""Largest |angle| accepted in an ``<origin rpy=...>`` [rad] (sin and cos of larger
angles keep few correct digits; a URDF angle is within ±π)."""


def _range_problem(path: str, attr: str, raw: str) -> str | None:
    """Origins beyond MAX_LENGTH [m] or MAX_ANGLE [rad]: a unit or exponent typo."""
    if not path.endswith("origin"):
        return None
    bound, unit = (MAX_LENGTH, "m") if attr == "xyz" else (MAX_ANGLE, "rad")
    worst = max(abs(float(s)) for s in raw.split())
    if worst <= bound:
        return None
    return (
        f": |{worst:.3g}| {unit} is beyond the {bound:g} {unit} limit "
        "(taskspace.description.checks.values.MAX_LENGTH, MAX_ANGLE); check the unit and "
        "the exponent"
    )


def _number_problem(raw: str, count: int, inertial: bool) -> str | None:
    parts = raw.split() if count > 1 else [raw]
    if len(parts) != count:
        return f" needs {count} numbers, found {len(parts)}"
    bad = [s for s in parts if not NUMBER.match(s)]
    if not bad and all(np.isfinite(float(s)) for s in parts):
        return None
    word = bad[0] if bad else raw
    drop = " (urdfdom would silently drop the <inertial>)" if inertial else ""
    foreign = next((c for c in word if not c.isascii()), None)
    if foreign is not None:
        return (
            f": {word!r} holds the non-ASCII character U+{ord(foreign):04X} "
            f"({unicodedata.name(foreign, 'unnamed')}){drop}; write numbers with the ASCII "
            "digits 0-9"
        )
    return (
        f": {word!r} is not a finite number{drop};"
        " write plain decimal numbers without NaN, Inf or padding"
    )


def to_float(raw: str | None, default: float = float("nan")) -> float:
    """``raw`` as a float when it is a plain number, else ``default``."""
    if raw is None or not NUMBER.match(raw.strip()):
        return default
    return float(raw)


def to_vector(raw: str | None, default: tuple[float, ...]) -> np.ndarray:
    """``raw`` as a vector of ``len(default)`` numbers (NaN when it is not), or ``default``."""
    if raw is None:
        return np.array(default)
    values = [to_float(s) for s in raw.split()]
    return np.array(values if len(values) == len(default) else [float("nan")] * len(default))
