"""From the loaded model to the arm's chain: the end-effector frame and the locked joints.

:func:`resolve_frame` finds the end-effector frame (a link wins over a joint of the same
name; unknown names get close matches). :func:`reduce_model` locks every joint that does
not move the end effector (fingers, other branches) and the joints the user names, keeping
mimic joints together with their leaders (Pinocchio's ``buildReducedModel``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence

import pinocchio as pin

from ..errors import FrameNotFoundError, UrdfError
from .read import excerpt


def resolve_frame(model: pin.Model, name: str | None) -> int:
    """Frame id of ``name``; a link (BODY frame) wins over a joint of the same name.

    ``None`` picks the last link of the model (the deepest body frame). A name that is a
    link is looked up by Pinocchio (``getFrameId(name, BODY)``: the first BODY frame of
    that name, as the scan below finds it); every other case scans the frames. A name that
    is not a string (a frame index, say) is a :class:`~taskspace.errors.FrameNotFoundError`
    that lists the links, not Boost's signature mismatch.
    """
    if name is not None and not isinstance(name, str):
        links = [f.name for f in model.frames if f.type == pin.BODY]
        raise FrameNotFoundError(
            f"ee must be a frame name (a str), not {type(name).__name__} "
            f"{repr(name)[:40]}{suggest_names('', links, 'links')}"
        )
    if name is not None and model.existFrame(name, pin.BODY):
        return int(model.getFrameId(name, pin.BODY))
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.BODY]
    if name is None:
        if len(bodies) < 2:
            raise FrameNotFoundError("the model has no link to use as end effector; pass ee=")
        return bodies[-1]
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        links = [model.frames[i].name for i in bodies]
        raise FrameNotFoundError(
            f"no frame named {excerpt(str(name), 60)}{suggest_names(str(name), links, 'links')}"
        )
    body_matches = [i for i in matches if model.frames[i].type == pin.BODY]
    return body_matches[0] if body_matches else matches[-1]


def suggest_names(name: str, known: list[str], what: str, shown: int = 3) -> str:
    """``; did you mean 'a', 'b'? N links: 'x', 'y', ..., 'z'`` (a short message)."""
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
    if len(known) <= 2 * shown:
        listed = ", ".join(excerpt(k) for k in known)
    else:
        ends = [*known[:shown], "...", *known[-shown:]]
        listed = ", ".join(k if k == "..." else excerpt(k) for k in ends)
    return f"{hint}; {len(known)} {what}: {listed}"


def support_joints(model: pin.Model, frame_id: int) -> list[int]:
    """Joint ids (excluding the universe) on the path from the base to a frame."""
    joint = model.frames[frame_id].parentJoint
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


def reduce_model(
    model: pin.Model,
    ee_id: int,
    lock_joints: Iterable[str] | Mapping[str, float] | None,
    unbuilt_mimics: Sequence[tuple[str, str]] = (),
    mimic_error: str = "",
) -> pin.Model:
    """Lock the joints that do not move the end effector, and those the user names.

    Locked joints are held at the value given in ``lock_joints`` (a mapping) or at
    their neutral value. ``unbuilt_mimics`` (from :class:`LoadedUrdf`) are followers
    Pinocchio could not build as mimic joints: they and their leaders must be locked,
    else this is a :class:`~taskspace.errors.UrdfError` (never a mimic moving freely).
    """
    keep = set(support_joints(model, ee_id))
    q_ref = pin.neutral(model)
    to_lock = {j for j in range(1, model.njoints) if j not in keep}
    named: Mapping[str, float | None] = (
        lock_joints if isinstance(lock_joints, Mapping) else dict.fromkeys(lock_joints or [])
    )
    for name, value in named.items():
        if not model.existJointName(name):
            raise FrameNotFoundError(
                f"cannot lock joint {excerpt(str(name), 60)}: no such joint"
                + suggest_names(str(name), list(model.names)[1:], "joints")
            )
        jid = model.getJointId(name)
        to_lock.add(jid)
        if value is not None:
            if model.joints[jid].nq != 1:
                raise UrdfError(
                    f"joint {name!r} has nq = {model.joints[jid].nq}; lock it at neutral"
                )
            q_ref[model.joints[jid].idx_q] = float(value)
    to_lock = _with_mimics(model, to_lock, keep, {model.getJointId(n) for n in named})
    _check_unbuilt_mimics(model, to_lock, unbuilt_mimics, mimic_error)
    if not to_lock:
        return model
    if len(to_lock) == model.njoints - 1:
        raise UrdfError("every joint would be locked: the end effector is not moved by any joint")
    model, renamed = _rename_clashing_joints(model, to_lock)
    try:
        reduced = pin.buildReducedModel(model, sorted(to_lock), q_ref)
    except Exception as err:  # Pinocchio's own reasons
        locked = ", ".join(model.names[j] for j in sorted(to_lock))
        raise UrdfError(
            f"could not lock the joints that do not move the end effector ({locked}): {err}; "
            "rename the clashing link or joint in the URDF"
        ) from err
    for frame in reduced.frames:  # the locked joints' frames get their URDF names back
        if frame.name in renamed:
            frame.name = renamed[frame.name]
    return reduced


def mimic_leaders(model: pin.Model) -> dict[int, int]:
    """``{mimic joint id: id of the joint it follows}`` (Pinocchio's mimic joints share
    their leader's configuration index)."""
    by_q = {j.idx_q: k for k, j in enumerate(model.joints) if k and j.nq > 0}
    return {
        k: by_q[j.idx_q]
        for k, j in enumerate(model.joints)
        if k and j.shortname() == "JointModelMimic"
    }


def _with_mimics(model: pin.Model, to_lock: set[int], path: set[int], user: set[int]) -> set[int]:
    """Lock a mimic joint exactly when its leader is locked.

    A joint the user locks takes its mimic partner with it (the follower then sits at
    ``multiplier × value + offset``). Otherwise a mimic joint and its leader are kept
    when either is on the end effector's path: the follower cannot move without the
    leader, and locking a follower of a moving leader would freeze a body that moves
    (its mass would ride on the wrong link).
    """
    to_lock = set(to_lock)
    for mimic, leader in mimic_leaders(model).items():
        if mimic in user or leader in user:
            to_lock |= {mimic, leader}
        elif mimic in path or leader in path:
            to_lock -= {mimic, leader}
    return to_lock


def _check_unbuilt_mimics(
    model: pin.Model, to_lock: set[int], pairs: Sequence[tuple[str, str]], reason: str
) -> None:
    for follower, leader in pairs:
        if not model.existJointName(follower):
            continue  # a fixed joint: its <mimic> is ignored (the loader warns), nothing moves
        ids = [model.getJointId(n) for n in (follower, leader) if model.existJointName(n)]
        if any(j not in to_lock for j in ids):
            raise UrdfError(
                f"joint {follower!r} mimics {leader!r}, but Pinocchio cannot build it as a "
                f"mimic joint ({reason}), and taskspace does not move a mimic joint "
                f"independently; choose an end effector that neither moves, or lock both "
                f"with lock_joints=[{follower!r}, {leader!r}]"
            )


def _rename_clashing_joints(
    model: pin.Model, to_lock: set[int]
) -> tuple[pin.Model, dict[str, str]]:
    """A copy whose joints to lock no longer share a name with another frame (a link).

    Pinocchio's reduction looks the locked joints' frames up by name and refuses a name
    two frames share (SO-ARM100's link and joint ``gripper``). The joint and its JOINT
    frame are renamed in a copy; returns it and ``{temporary name: URDF name}``.
    """
    counts: dict[str, int] = {}
    for frame in model.frames:
        counts[frame.name] = counts.get(frame.name, 0) + 1
    clashing = [j for j in sorted(to_lock) if counts.get(model.names[j], 0) > 1]
    if not clashing:
        return model, {}
    model = model.copy()
    renamed: dict[str, str] = {}
    for jid in clashing:
        name = model.names[jid]
        temporary = f"{name}#locked-joint-{jid}"
        model.names[jid] = temporary
        for frame in model.frames:
            if frame.name == name and frame.type == pin.JOINT and frame.parentJoint == jid:
                frame.name = temporary
        renamed[temporary] = name
    return model, renamed


__all__ = ["mimic_leaders", "reduce_model", "resolve_frame", "suggest_names", "support_joints"]
