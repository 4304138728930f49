"""Shared fixtures: example arms loaded once per test session, checked for mutation.

``arms(name, **kwargs)`` returns ``ts.Arm.from_example(name, **kwargs)`` from a
session-wide cache (one load per worker and per distinct arguments), and the named
fixtures ``ur5``, ``ur5_pose``, ``panda``, ``panda_position`` and ``two_link_arm`` are
the common ones. The arms are shared between tests, so a test must not change them:
after every test that used one, its kinematic and inertial parameters, end effector and
task are compared with a fingerprint taken when it was loaded, and a change fails the
test that made it. To modify an arm, work on ``arm.copy()`` or on an ``arm.with_*`` copy.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

import taskspace as ts

_CACHE: dict[tuple[Any, ...], tuple[ts.Arm, str]] = {}


def _fingerprint(arm: ts.Arm) -> str:
    """A digest of what a test could change: placements, inertias, limits, ee, task."""
    m = arm.model
    parts = [p.homogeneous.ravel() for p in m.jointPlacements]
    parts += [np.append(I.mass, np.append(I.lever, I.inertia.ravel())) for I in m.inertias]
    parts += [
        np.asarray(a, dtype=float).ravel()
        for a in (
            m.armature,
            m.lowerPositionLimit,
            m.upperPositionLimit,
            m.velocityLimit,
            m.effortLimit,
            m.gravity.linear,
            arm.task_rows,
        )
    ]
    parts += [m.frames[arm.ee_id].placement.homogeneous.ravel()]
    digest = hashlib.sha1(np.concatenate(parts).tobytes())
    digest.update(f"{arm.ee}|{arm.task}|{arm.name}|{m.nq}|{m.nv}".encode())
    return digest.hexdigest()


def _load(key: tuple[Any, ...], make: Callable[[], ts.Arm]) -> ts.Arm:
    if key not in _CACHE:
        arm = make()
        _CACHE[key] = (arm, _fingerprint(arm))
    return _CACHE[key][0]


@pytest.fixture
def arms(request: pytest.FixtureRequest) -> Iterator[Callable[..., ts.Arm]]:
    """``arms("ur5", task="pose")``: a shared example arm; fails the test if it changed it."""
    used: list[tuple[Any, ...]] = []

    def get(name: str, **kwargs: Any) -> ts.Arm:
        key = ("example", name, tuple(sorted(kwargs.items())))
        used.append(key)
        return _load(key, lambda: ts.Arm.from_example(name, **kwargs))

    yield get
    _check_unchanged(used)


def _check_unchanged(keys: list[tuple[Any, ...]]) -> None:
    for key in dict.fromkeys(keys):
        arm, before = _CACHE[key]
        if _fingerprint(arm) != before:
            del _CACHE[key]  # the next test gets a fresh one
            pytest.fail(
                f"this test changed the shared arm {key[1:]} of tests/conftest.py; work on "
                "arm.copy() instead",
                pytrace=False,
            )


@pytest.fixture
def ur5(arms: Callable[..., ts.Arm]) -> ts.Arm:
    """UR5, tool0 end effector, position task (3×6 J)."""
    return arms("ur5")


@pytest.fixture
def ur5_pose(arms: Callable[..., ts.Arm]) -> ts.Arm:
    """UR5 with the pose task (square 6×6 J)."""
    return arms("ur5", task="pose")


@pytest.fixture
def panda(arms: Callable[..., ts.Arm]) -> ts.Arm:
    """Panda (7 joints, fingers locked), position task (3×7 J)."""
    return arms("panda")


@pytest.fixture
def panda_position(arms: Callable[..., ts.Arm]) -> ts.Arm:
    """Panda with ``task="position"`` given explicitly (same arm as :func:`panda`)."""
    return arms("panda", task="position")


@pytest.fixture
def two_link_arm() -> Iterator[ts.Arm]:
    """The paper's two-link arm (l1 = 1 m, l2 = 0.5 m, task xy), shared."""
    key = ("two_link",)
    arm = _load(key, ts.Arm.two_link)
    yield arm
    _check_unchanged([key])
