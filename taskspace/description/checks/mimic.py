"""Checks on ``<mimic>`` elements, before Pinocchio sees them (urdfdom refuses some with
console output only, and loads others that make no sense)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ._problems import Problems

_MOVABLE = ("revolute", "continuous", "prismatic")


def check_mimics(joints: list[ET.Element], problems: Problems) -> None:
    """Each mimic names another existing one-degree-of-freedom joint; chains end.

    Errors: no ``joint=``, a joint mimicking itself, a floating or planar joint mimicking,
    a joint mimicking one that is not revolute, continuous or prismatic, a cycle of mimics.
    Warnings: a missing target (urdfdom ignores the mimic), a *fixed* joint carrying a
    ``<mimic>`` (it cannot move, so the tag is ignored: real robots ship such tags, e.g.
    example-robot-data's Talos grippers), a prismatic joint mimicking a revolute one or the
    reverse (the multiplier converts between m and rad), a follower whose own
    ``<limit>`` does not hold the range its leader's limits give it (only the leader's
    limits are applied: :func:`_check_mimic_limits`).
    """
    joint_types = {j.get("name"): j.get("type") for j in joints}
    for joint in joints:
        _check_mimic(joint, joint_types, problems)
    _check_mimic_cycles(joints, problems)
    _check_mimic_limits(joints, problems)


def _range(joint: ET.Element) -> tuple[float, float] | None:
    """``(lower, upper)`` of a revolute or prismatic joint's ``<limit>``, if finite and ordered."""
    limit = joint.find("limit")
    if joint.get("type") not in ("revolute", "prismatic") or limit is None:
        return None
    try:
        lo, up = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
    except ValueError:
        return None  # reported by the number checks
    return (lo, up) if math.isfinite(lo) and math.isfinite(up) and lo < up else None


def _check_mimic_limits(joints: list[ET.Element], problems: Problems) -> None:
    """Warn where ``multiplier × [lower, upper] + offset`` of the leader leaves the follower's
    own ``[lower, upper]``: a mimic joint has no coordinate of its own, so the plant's stops
    and the controller's limits are the leader's, and the follower's own are not applied."""
    by_name = {j.get("name"): j for j in joints}
    for joint in joints:
        mimic = joint.find("mimic")
        leader = None if mimic is None else by_name.get(mimic.get("joint"))
        own = _range(joint)
        span = None if leader is None or leader is joint else _range(leader)
        if mimic is None or own is None or span is None:
            continue
        try:
            k, c = float(mimic.get("multiplier", "1")), float(mimic.get("offset", "0"))
        except ValueError:
            continue  # reported by the number checks
        lo, up = sorted((k * span[0] + c, k * span[1] + c))
        slack = 1e-9 * (1.0 + abs(own[0]) + abs(own[1]))
        if lo < own[0] - slack or up > own[1] + slack:
            problems.warnings.append(
                f"joint {joint.get('name')!r} mimics {mimic.get('joint')!r}, whose limits "
                f"[{span[0]:g}, {span[1]:g}] move it over [{lo:g}, {up:g}], beyond its own "
                f"[{own[0]:g}, {own[1]:g}]: a mimic joint's own limits are not applied (the "
                "plant's stops and the controller's limits are its leader's); narrow the "
                "leader's <limit> to keep it inside them"
            )


def _check_mimic(
    joint: ET.Element, joint_types: dict[str | None, str | None], problems: Problems
) -> None:
    """A mimic names another existing one-degree-of-freedom joint, of the same kind."""
    mimic = joint.find("mimic")
    if mimic is None:
        return
    name, kind, target = joint.get("name"), joint.get("type"), mimic.get("joint")
    if target is None:
        problems.errors.append(f"joint {name!r}: <mimic> has no joint= attribute")
    elif target == name:
        problems.errors.append(f"joint {name!r} mimics itself; name the joint it follows")
    elif target not in joint_types:
        problems.warnings.append(
            f"joint {name!r} mimics {target!r}, which is not a joint of this robot"
        )
    elif kind == "fixed":
        problems.warnings.append(
            f"joint {name!r} is fixed: its <mimic> of {target!r} is ignored (a fixed joint "
            "cannot move); make it revolute, continuous or prismatic to have it follow"
        )
    elif kind not in _MOVABLE or joint_types[target] not in _MOVABLE:
        problems.errors.append(
            f"joint {name!r} ({kind}) mimics {target!r} ({joint_types[target]}); only "
            "revolute, continuous and prismatic joints can mimic or be mimicked"
        )
    elif (kind == "prismatic") != (joint_types[target] == "prismatic"):
        problems.warnings.append(
            f"joint {name!r} ({kind}) mimics {target!r} ({joint_types[target]}): the "
            "multiplier converts between m and rad; check it"
        )


def _check_mimic_cycles(joints: list[ET.Element], problems: Problems) -> None:
    """Mimic chains must end at a joint that mimics nothing."""
    follows = {}
    for joint in joints:
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") not in (None, joint.get("name")):
            follows[joint.get("name")] = mimic.get("joint")
    reported: set[str | None] = set()
    for start in follows:
        chain, name = [start], follows[start]
        while name in follows and name not in chain:
            chain.append(name)
            name = follows[name]
        if name in chain and not reported & set(chain):
            reported.update(chain)
            loop = " -> ".join(repr(n) for n in [*chain[chain.index(name) :], name])
            problems.errors.append(f"mimic joints form a cycle ({loop}); one must lead")
