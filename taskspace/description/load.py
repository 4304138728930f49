"""From a URDF file or string to a validated, reduced Pinocchio model.

The pipeline is: read (with a size limit; UTF-8, UTF-16 with a byte-order mark) →
:func:`~taskspace.description.checks.check_urdf_text` (one hardened parse: no DOCTYPE, no
entities, nothing is expanded or fetched; then the tree and every number) → Pinocchio's
parser, with urdfdom's console output captured at the file-descriptor level and forwarded
into the error or warning → :func:`~taskspace.description.checks.check_model` (Pinocchio
loads a zero joint axis, a negative mass or a NaN inertia silently) → end-effector frame
resolution → locking of the joints that do not move the end effector (fingers, other
branches).
"""

from __future__ import annotations

import contextlib
import difflib
import os
import re
import stat
import sys
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from defusedxml import ElementTree

from ..errors import FrameNotFoundError, UrdfError, UrdfWarning
from . import checks as urdf_checks
from .checks import gravity_hint
from .checks._problems import user_stacklevel

MAX_URDF_BYTES = urdf_checks.MAX_URDF_BYTES
_MAX_PATH = 4096  # longer strings are not file paths (PATH_MAX on Linux)
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_SOURCE_LINE = re.compile(r"at line \d+ in \S+\Z")  # urdfdom's C++ source positions
_BOMS = (
    (b"\xef\xbb\xbf", "utf-8-sig"),
    (b"\xff\xfe", "utf-16"),
    (b"\xfe\xff", "utf-16"),
)

__all__ = ["LoadedUrdf", "gravity_hint", "load_urdf", "read_urdf_text"]


class LoadedUrdf(NamedTuple):
    """What :func:`load_urdf` returns."""

    model: pin.Model
    text: str
    source: str
    gravity: np.ndarray | None
    package_dirs: list[str]
    unbuilt_mimics: tuple[tuple[str, str], ...] = ()
    """(follower, leader) pairs Pinocchio could not build as mimic joints (loaded as
    independent joints; :func:`reduce_model` refuses to keep them)."""
    mimic_error: str = ""


def read_urdf_text(path_or_text: str | Path) -> tuple[str, str]:
    """Return (text, source name) from a path or from URDF text itself.

    A string whose first character other than whitespace and a byte-order mark is ``<``
    is URDF text; any other string is a file path.

    Raises
    ------
    UrdfError
        A value that is neither; a path that does not exist, is a folder, a FIFO or
        another non-regular file, loops through symbolic links, is too long, or names a
        file that is too large or not text (UTF-8, or UTF-16 with a byte-order mark).
    """
    if isinstance(path_or_text, str):
        text = path_or_text.lstrip("\ufeff")
        if text.lstrip().startswith("<"):  # an XML declaration must come first: drop the rest
            return (text.lstrip() if text.lstrip().startswith("<?xml") else text), "<URDF string>"
        if len(path_or_text) > _MAX_PATH or "\n" in path_or_text:
            raise UrdfError(
                f"expected a URDF file path or URDF text, got a {len(path_or_text)}-character "
                f"string starting {_excerpt(path_or_text)}: URDF text starts with '<' and a "
                "path holds no newline and is at most 4096 characters"
            )
    elif not isinstance(path_or_text, Path):
        raise UrdfError(
            f"expected a URDF file path or URDF text, got {type(path_or_text).__name__}"
        )
    path = Path(path_or_text)
    _check_regular_file(path)
    return _decode(path.read_bytes(), path), str(path)


def _excerpt(text: str, size: int = 40) -> str:
    return repr(text[:size]) + ("..." if len(text) > size else "")


def _check_regular_file(path: Path) -> None:
    """The path names an existing regular file of at most MAX_URDF_BYTES (UrdfError)."""
    shown = _excerpt(str(path), 200)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise UrdfError(
            f"URDF file {shown} does not exist (text not starting with '<' is read as a "
            "file path); check the path, or pass the URDF XML itself"
        ) from None
    except (OSError, RuntimeError, ValueError, UnicodeError) as err:  # ELOOP, ENAMETOOLONG...
        raise UrdfError(f"URDF path {shown} cannot be read: {_os_reason(err)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise UrdfError(f"URDF path {shown} is a directory; pass the .urdf file inside it")
    if not stat.S_ISREG(info.st_mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "not a regular file"
        raise UrdfError(
            f"URDF path {shown} is {kind}; taskspace reads URDFs from regular files only "
            "(read the stream yourself and pass the text)"
        )
    if info.st_size > MAX_URDF_BYTES:
        raise UrdfError(
            f"{path}: {info.st_size / 1e6:.1f} MB is larger than the "
            f"{MAX_URDF_BYTES / 1e6:.0f} MB limit for a URDF; is this the right file?"
        )


def _os_reason(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return err.strerror.lower()
    return str(err) or type(err).__name__


def _decode(raw: bytes, path: Path) -> str:
    """UTF-8 (optionally with a BOM) or UTF-16 with a BOM; anything else is refused."""
    for bom, codec in _BOMS:
        if raw.startswith(bom):
            try:
                return raw.decode(codec)
            except UnicodeDecodeError as err:
                raise UrdfError(f"{path}: not valid {codec.upper()} text ({err})") from None
    if raw[:2] in (b"<\x00", b"\x00<"):
        raise UrdfError(
            f"{path}: UTF-16 text without a byte-order mark; save it as UTF-8 (or UTF-16 "
            "with a BOM)"
        )
    if b"\x00" in raw[:8192]:
        raise UrdfError(f"{path}: binary data, not a URDF (XML text) file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UrdfError(
            f"{path}: not UTF-8 text ({err}); a URDF must be an XML text file"
        ) from None


def default_package_dirs(source: str) -> list[str]:
    """The folder of a URDF file and three above it (for ``package://`` paths); none for text."""
    if not os.path.isfile(source):
        return []
    folder = Path(source).resolve().parent
    return [str(d) for d in [folder, *list(folder.parents)[:3]]]


def load_urdf(path_or_text: str | Path, package_dirs: Sequence[str] | None = None) -> LoadedUrdf:
    """Read, check and parse a URDF into a full (unreduced) Pinocchio model.

    ``package_dirs=None`` searches the file's folder and the three above it.
    """
    text, source = read_urdf_text(path_or_text)
    dirs = default_package_dirs(source) if package_dirs is None else list(package_dirs)
    urdf_checks.check_urdf_text(text, source)
    model, unbuilt, mimic_error = _build_model(text, source)
    urdf_checks.check_model(model, text, source)
    urdf_checks.check_mesh_paths(text, dirs, source)
    return LoadedUrdf(model, text, source, gravity_hint(text, source), dirs, unbuilt, mimic_error)


_MIMIC = re.compile(r"<\s*mimic\b")


def _build_model(text: str, source: str) -> tuple[pin.Model, tuple[tuple[str, str], ...], str]:
    """``pin.buildModelFromXML`` with urdfdom's console output turned into the message.

    A URDF with ``<mimic>`` tags is built with Pinocchio's mimic joints. If Pinocchio
    cannot build them (e.g. a gripper's closed chain whose leader comes later in its
    tree), the model is built with the followers as independent joints and the
    ``(follower, leader)`` pairs are returned with Pinocchio's reason, so that
    :func:`reduce_model` can refuse to move them independently.
    """
    mimic = _MIMIC.search(text) is not None
    model, failure, said = _parse(text, mimic)
    unbuilt: tuple[tuple[str, str], ...] = ()
    mimic_error = ""
    if failure is not None and mimic:
        plain, plain_failure, plain_said = _parse(text, False)
        if plain_failure is None:
            model, unbuilt, mimic_error = plain, _mimic_pairs(text), str(failure)
            failure, said = None, plain_said
    if failure is not None:
        extra = f"; urdfdom said: {said}" if said else ""
        raise UrdfError(
            f"{source}: Pinocchio could not parse this URDF: {failure}{extra}"
        ) from failure
    if said:
        warnings.warn(
            f"{source}: urdfdom reported while parsing: {said}",
            UrdfWarning,
            stacklevel=user_stacklevel(),
        )
    assert model is not None
    return model, unbuilt, mimic_error


def _parse(text: str, mimic: bool) -> tuple[pin.Model | None, Exception | None, str]:
    """Pinocchio's model (or its exception) and what urdfdom printed meanwhile."""
    model: pin.Model | None = None
    failure: Exception | None = None
    with _captured_output() as output:
        try:
            model = (
                pin.buildModelFromXML(text, mimic=True) if mimic else pin.buildModelFromXML(text)
            )
        except Exception as err:  # Pinocchio/urdfdom raise bare ValueError/RuntimeError
            failure = err
    return model, failure, _meaningful(output)


def _mimic_pairs(text: str) -> tuple[tuple[str, str], ...]:
    """``(follower, leader)`` of every ``<mimic>`` (the text has passed the URDF checks)."""
    root = ElementTree.fromstring(text)
    joints = {joint.get("name") for joint in root.iter("joint")}
    return tuple(  # a mimic of a joint that does not exist is ignored by urdfdom (a warning)
        (str(joint.get("name")), str(mimic.get("joint")))
        for joint in root.iter("joint")
        if (mimic := joint.find("mimic")) is not None and mimic.get("joint") in joints
    )


@contextlib.contextmanager
def _captured_output() -> Iterator[list[str]]:
    """Redirect file descriptors 1 and 2 (where urdfdom's C++ code prints) to a temporary
    file; the captured text is in the yielded list after the block."""
    output: list[str] = []
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no such descriptors (e.g. a daemon): nothing can reach a terminal
        yield output
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield output
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            output.append(sink.read(1 << 16).decode("utf-8", "replace"))


def _meaningful(output: list[str], limit: int = 500) -> str:
    """The captured lines, without colour codes and blank lines, joined and shortened."""
    lines = [_ANSI.sub("", line).strip() for text in output for line in text.splitlines()]
    said = " | ".join(line for line in lines if line and not _SOURCE_LINE.match(line))
    return said if len(said) <= limit else said[:limit] + " ..."


def resolve_frame(model: pin.Model, name: str | None) -> int:
    """Frame id of ``name``; a link (BODY frame) wins over a joint of the same name.

    ``None`` picks the last link of the model (the deepest body frame).
    """
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.BODY]
    if name is None:
        if len(bodies) < 2:
            raise FrameNotFoundError("the model has no link to use as end effector; pass ee=")
        return bodies[-1]
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        links = [model.frames[i].name for i in bodies]
        raise FrameNotFoundError(
            f"no frame named {_excerpt(str(name), 60)}{suggest_names(str(name), links, 'links')}"
        )
    body_matches = [i for i in matches if model.frames[i].type == pin.BODY]
    return body_matches[0] if body_matches else matches[-1]


def suggest_names(name: str, known: list[str], what: str, shown: int = 3) -> str:
    """``; did you mean 'a', 'b'? N links: 'x', 'y', ..., 'z'`` (a short message)."""
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
    if len(known) <= 2 * shown:
        listed = ", ".join(_excerpt(k) for k in known)
    else:
        ends = [*known[:shown], "...", *known[-shown:]]
        listed = ", ".join(k if k == "..." else _excerpt(k) for k in ends)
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
                f"cannot lock joint {_excerpt(str(name), 60)}: no such joint"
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
