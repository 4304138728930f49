"""Checks on the loaded Pinocchio model, and on the link and joint physics it holds.

Pinocchio loads a zero joint axis, a negative mass or lower > upper limits silently, and
merges the inertias of links fixed to one another, so the links are checked on the parsed
URDF (one link at a time) and the model on what it holds.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ._problems import Problems
from .text import parse
from .values import INERTIA, to_float, to_vector

_MOVABLE = ("revolute", "continuous", "prismatic")
MAX_MASS = 1e6
"""Largest link mass accepted [kg] (1000 t); larger is a unit error or a typo."""
MIN_MASS = 1e-12
"""Smallest non-zero link mass accepted [kg] (a nanogram); smaller ones overflow M⁻¹."""
MAX_INERTIA = 1e6
"""Largest |inertia component| accepted [kg·m²]."""
_AXIS_TOL = 1e-4  # |‖axis‖ - 1| above this is reported; below it is print rounding


def check_model(model: pin.Model, text: str, source: str) -> None:
    """Refuse (UrdfError) or flag (UrdfWarning) a loaded model with invalid physics.

    Parameters
    ----------
    model :
        The model ``pin.buildModelFromXML(text)`` returned.
    text :
        The URDF it was built from (already passed by
        :func:`~taskspace.description.checks.check_urdf_text`).
    source :
        File path or label used in messages.

    Raises
    ------
    UrdfError
        No movable joint; a mass m < 0 [kg]; an inertia tensor I (about the centre of mass)
        with an eigenvalue < 0 [kg·m²]; a zero axis on a movable joint; lower > upper;
        NaN or Inf anywhere in the model.

    Warns
    -----
    UrdfWarning
        An axis whose norm is not 1 (Pinocchio normalises it); principal moments violating
        the triangle inequality I₁ + I₂ ≥ I₃ (no rigid body has them); a revolute or
        prismatic joint with lower = upper (it cannot move); a floating or planar joint
        (taskspace would drive its degrees of freedom as if actuated).
    """
    urdf = parse(text, source)
    problems = Problems(source)
    if model.nv == 0:
        count = len(urdf.joints)
        found = (
            f"{count} joint{'s' if count > 1 else ''}, all fixed" if count else "no joint at all"
        )
        problems.errors.append(
            f"no movable joint ({found}); task-space control needs at least one revolute, "
            "continuous or prismatic joint"
        )
    for link in urdf.links:
        _check_inertial(link, problems)
    for joint in urdf.joints:
        _check_joint(joint, problems)
    if not problems.errors:  # backstop: what reached the model must be finite and ordered
        _check_model_values(model, problems)
    problems.finish()


def _check_inertial(link: ET.Element, problems: Problems) -> None:
    """m >= 0 and I positive semi-definite (error); I₁ + I₂ >= I₃ (warning)."""
    inertial = link.find("inertial")
    if inertial is None:
        return
    name = link.get("name")
    mass_elem, inertia = inertial.find("mass"), inertial.find("inertia")
    mass = to_float(mass_elem.get("value") if mass_elem is not None else None, 0.0)
    if mass < 0:
        problems.errors.append(f"link {name!r}: mass {mass:g} kg is negative; a mass is >= 0 kg")
    elif mass > MAX_MASS or 0 < mass < MIN_MASS:
        problems.errors.append(
            f"link {name!r}: mass {mass:g} kg is outside [{MIN_MASS:g}, {MAX_MASS:g}] kg "
            "(taskspace.description.checks.model.MIN_MASS, MAX_MASS): the dynamics would "
            "overflow; check the unit (kg) and the exponent, or write 0 for a massless link"
        )
    if inertia is None:
        return
    xx, xy, xz, yy, yz, zz = (to_float(inertia.get(a), 0.0) for a in INERTIA)
    if max(abs(xx), abs(xy), abs(xz), abs(yy), abs(yz), abs(zz)) > MAX_INERTIA:
        problems.errors.append(
            f"link {name!r}: an inertia component exceeds {MAX_INERTIA:g} kg·m² "
            "(taskspace.description.checks.model.MAX_INERTIA); check the unit (kg·m²)"
        )
        return
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    if not np.isfinite(moments).all():
        return  # reported by check_urdf_text
    scale = float(np.abs(moments).max())
    shown = ", ".join(f"{m:.4g}" for m in moments)
    if moments[0] < -(1e-6 * scale + 1e-12):
        problems.errors.append(
            f"link {name!r}: inertia tensor is not positive semi-definite (principal moments "
            f"{shown} kg·m²); check the signs of ixx..izz and the size of ixy, ixz, iyz"
        )
    elif moments[0] + moments[1] < moments[2] - (1e-6 * moments.sum() + 1e-12):
        problems.warnings.append(
            f"link {name!r}: principal moments {shown} kg·m² violate the triangle inequality "
            "I1 + I2 >= I3, which every rigid body satisfies; the inertia is physically "
            "inconsistent"
        )


def _check_joint(joint: ET.Element, problems: Problems) -> None:
    """Axis of movable joints, limit order, unusual joint types."""
    name, kind = joint.get("name"), joint.get("type")
    if kind in ("floating", "planar"):
        problems.warnings.append(
            f"joint {name!r} is {kind} ({6 if kind == 'floating' else 3} degrees of freedom); "
            "taskspace drives every degree of freedom as if a motor acted on it"
        )
    if kind not in _MOVABLE:
        return
    _check_axis(joint, problems)
    if kind != "continuous":
        _check_limit_order(joint, problems)


def _check_axis(joint: ET.Element, problems: Problems) -> None:
    """A movable joint's axis is not zero (error) and has norm 1 (warning)."""
    name, kind = joint.get("name"), joint.get("type")
    axis_elem = joint.find("axis")
    axis = to_vector(axis_elem.get("xyz") if axis_elem is not None else None, (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-6:
        problems.errors.append(
            f"joint {name!r} ({kind}): axis {axis.tolist()} is zero; give the unit direction "
            "of the joint, e.g. xyz='0 0 1'"
        )
    elif abs(norm - 1.0) > _AXIS_TOL:
        problems.warnings.append(
            f"joint {name!r}: axis {axis.tolist()} has norm {norm:.6g}, not 1; Pinocchio "
            f"normalises it to {np.round(axis / norm, 6).tolist()}"
        )


def _check_limit_order(joint: ET.Element, problems: Problems) -> None:
    """lower <= upper (error); lower = upper leaves no range (warning)."""
    name, kind, limit = joint.get("name"), joint.get("type"), joint.find("limit")
    if limit is None:
        return
    lower, upper = to_float(limit.get("lower"), 0.0), to_float(limit.get("upper"), 0.0)
    if lower > upper:
        problems.errors.append(
            f"joint {name!r}: lower limit {lower:g} > upper limit {upper:g}; swap them"
        )
    elif lower == upper:
        missing = [a for a in ("lower", "upper") if limit.get(a) is None]
        why = f" ({' and '.join(missing)}= missing: urdfdom defaults to 0)" if missing else ""
        problems.warnings.append(
            f"joint {name!r} ({kind}) has lower = upper = {lower:g}{why}, so its position limits "
            "leave it no range; give its range, or use type='continuous' or 'fixed'"
        )


def _check_model_values(model: pin.Model, problems: Problems) -> None:
    """NaN/Inf in placements and inertias, lower > upper, negative effort or velocity."""
    names = list(model.names)
    for j in range(1, model.njoints):
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        if not (
            np.isfinite(placement.homogeneous).all()
            and np.isfinite(inertia.toDynamicParameters()).all()
        ):
            problems.errors.append(f"joint {names[j]!r}: NaN or Inf in its placement or inertia")
        elif inertia.mass < 0:
            problems.errors.append(f"joint {names[j]!r}: total body mass {inertia.mass:g} kg < 0")
        q = slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])
        v = slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
        lower, upper = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        if np.isnan(lower).any() or np.isnan(upper).any() or (lower > upper).any():
            problems.errors.append(f"joint {names[j]!r}: position limits {lower} > {upper} or NaN")
        for label, values in (
            ("effort", model.effortLimit[v]),
            ("velocity", model.velocityLimit[v]),
        ):
            if np.isnan(values).any() or (values < 0).any():
                problems.errors.append(f"joint {names[j]!r}: {label} limit {values} is NaN or < 0")
    for frame in model.frames:
        if not np.isfinite(frame.placement.homogeneous).all():
            problems.errors.append(f"frame {frame.name!r}: NaN or Inf in its placement")


def check_moving_mass(model: pin.Model, source: str) -> None:
    """Warn (UrdfWarning) about joints that move nothing with mass or inertia.

    The diagonal of the joint-space inertia M(q) at the neutral configuration is
    Mᵢᵢ = Sᵢᵀ Iᶜᵢ Sᵢ, the inertia of the links joint i moves about (along) its axis. A
    zero Mᵢᵢ makes M singular: the kinematics still work, but gravity compensation is
    meaningless and ``forward_dynamics``/``simulate`` refuse the arm
    (:class:`~taskspace.errors.NumericalError`). Run on the model actually controlled
    (after the joints that do not move the end effector are locked).

    Parameters
    ----------
    model :
        The reduced Pinocchio model.
    source :
        File path or label used in messages.
    """
    if model.nv == 0:
        return
    M = pin.crba(model, model.createData(), pin.neutral(model))
    dead = [j for j in range(1, model.njoints) if _moves_nothing(model, M, j)]
    if not dead:
        return
    problems = Problems(source)
    joints = ", ".join(repr(model.names[j]) for j in dead[:8])
    more = f" and {len(dead) - 8} more" if len(dead) > 8 else ""
    problems.warnings.append(
        f"joint{'s' if len(dead) > 1 else ''} {joints}{more} "
        f"move{'' if len(dead) > 1 else 's'} links with zero total mass "
        "and inertia, so the mass matrix M(q) is singular: kinematics work, but "
        "forward_dynamics and simulate will refuse this arm; give the links an <inertial>"
    )
    problems.finish()


def _moves_nothing(model: pin.Model, M: np.ndarray, j: int) -> bool:
    v = slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
    diagonal = np.diag(M)[v]
    return model.nvs[j] > 0 and not bool((diagonal > 0).all())
