"""The session-wide arms of tests/conftest.py are shared, and a change to one is caught."""

from __future__ import annotations

import numpy as np
from conftest import _fingerprint


def test_the_same_arm_object_is_shared_between_requests(arms, ur5) -> None:
    assert arms("ur5") is ur5
    assert arms("ur5", task="pose") is not ur5 and arms("ur5", task="pose").task_dim == 6


def test_computing_with_a_shared_arm_does_not_change_its_fingerprint(ur5) -> None:
    before = _fingerprint(ur5)
    q = ur5.random_configuration(np.random.default_rng(1))
    ur5.jacobian(q), ur5.mass_matrix(q), ur5.task_position(q)
    ur5.with_link_errors(std=0.01, seed=0)  # a new arm, the shared one untouched
    assert _fingerprint(ur5) == before


def test_a_change_to_an_arm_changes_its_fingerprint(ur5) -> None:
    arm = ur5.copy()
    before = _fingerprint(arm)
    arm.model.jointPlacements[2].translation += np.array([0.0, 0.0, 1e-9])
    assert _fingerprint(arm) != before
    arm = ur5.copy()
    arm.model.armature[0] += 1e-6
    assert _fingerprint(arm) != before
