"""From a URDF file or string to a validated, reduced Pinocchio model.

The pipeline is: read (with a size limit; UTF-8, UTF-16 with a byte-order mark) →
:func:`~taskspace.description.checks.check_urdf_text` (one hardened parse: no DOCTYPE, no
entities, nothing is expanded or fetched; then the tree and every number) → Pinocchio's
parser, with urdfdom's console output captured at the file-descriptor level and forwarded
into the error or warning → :func:`~taskspace.description.checks.check_model` (Pinocchio
loads a zero joint axis, a negative mass or a NaN inertia silently) → end-effector frame
resolution → locking of the joints that do not move the end effector (fingers, other
branches). Reading lives in :mod:`~taskspace.description.read`, the frame lookup and the
joint locking in :mod:`~taskspace.description.reduce`.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from defusedxml import ElementTree

from ..errors import UrdfError, UrdfWarning
from . import checks as urdf_checks
from .checks import MAX_URDF_BYTES, gravity_hint
from .checks._problems import user_stacklevel
from .read import default_package_dirs, read_urdf_text
from .reduce import reduce_model, resolve_frame

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_SOURCE_LINE = re.compile(r"at line \d+ in \S+\Z")  # urdfdom's C++ source positions

__all__ = [
    "MAX_URDF_BYTES",
    "LoadedUrdf",
    "default_package_dirs",
    "gravity_hint",
    "load_urdf",
    "read_urdf_text",
    "reduce_model",
    "resolve_frame",
]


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
_NO_MIMIC = (
    "Pinocchio {version} has no mimic joints: its URDF parser takes no mimic option; "
    "a newer pin has them (taskspace is tested with pin 4.1)"
)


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


PIN_HAS_MIMIC = "mimic" in (pin.buildModelFromXML.__doc__ or "")
"""Whether this Pinocchio's URDF parser builds ``<mimic>`` joints (its ``mimic=`` option;
pin 3.3 has none): without it every real mimic joint is refused unless locked."""


def _parse(text: str, mimic: bool) -> tuple[pin.Model | None, Exception | None, str]:
    """Pinocchio's model (or its exception) and what urdfdom printed meanwhile."""
    model: pin.Model | None = None
    failure: Exception | None = None
    if mimic and not PIN_HAS_MIMIC:
        return None, RuntimeError(_NO_MIMIC.format(version=pin.__version__)), ""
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
