"""The model text remembered by content is always the model's own ``saveToString``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace import _model_text
from taskspace.provenance import describe_arm


@pytest.fixture(scope="module")
def panda() -> ts.Arm:
    return ts.Arm.from_example("panda")


def _mass(m: pin.Model) -> None:
    inertia = m.inertias[3]
    inertia.mass = float(np.nextafter(inertia.mass, 2 * inertia.mass))  # one ulp
    m.inertias[3] = inertia


def _placement(m: pin.Model) -> None:
    placement = m.jointPlacements[2]
    placement.translation = placement.translation + np.array([0.0, 1e-15, 0.0])
    m.jointPlacements[2] = placement


def _gravity(m: pin.Model) -> None:
    g = m.gravity
    g.linear = np.array([0.0, 0.0, -9.80665])
    m.gravity = g


def _frame_name(m: pin.Model) -> None:
    frame = m.frames[len(m.frames) - 1]
    frame.name = frame.name + "_renamed"
    m.frames[len(m.frames) - 1] = frame


def _joint_name(m: pin.Model) -> None:
    m.names[1] = m.names[1] + "_renamed"


def _vector(field: str) -> Callable[[pin.Model], None]:
    def change(m: pin.Model) -> None:
        value = np.array(getattr(m, field), dtype=float)
        value[-1] += 0.125
        setattr(m, field, value)

    return change


MUTATIONS: dict[str, Callable[[pin.Model], None]] = {
    "mass by one ulp": _mass,
    "a joint placement": _placement,
    "gravity": _gravity,
    "a frame name": _frame_name,
    "a joint name": _joint_name,
    **{f: _vector(f) for f in ("armature", "damping", "friction", "effortLimit")},
    **{f: _vector(f) for f in ("velocityLimit", "lowerPositionLimit", "upperPositionLimit")},
}


@pytest.mark.parametrize("what", sorted(MUTATIONS))
def test_a_model_changed_in_place_gets_its_new_text(panda: ts.Arm, what: str) -> None:
    model = panda.model.copy()
    before = _model_text.model_text(model)
    assert before == model.saveToString()
    assert _model_text.model_text(model) is before  # remembered: the same string object
    MUTATIONS[what](model)
    after = _model_text.model_text(model)
    assert after != before and after == model.saveToString()


@pytest.mark.parametrize("name", ["two_link", "panda", "ur5"])
def test_the_binary_archive_holds_everything_the_text_holds(name: str) -> None:
    """Binary → model → text gives the same text: equal bytes cannot hide a field."""
    arm = ts.Arm.two_link() if name == "two_link" else ts.Arm.from_example(name)
    key = _model_text.binary_archive(arm.model)
    assert key is not None
    back = pin.Model()
    buffer = pin.serialization.StreamBuffer()
    arm.model.saveToBinary(buffer)
    back.loadFromBinary(buffer)
    assert back.saveToString() == arm.model.saveToString() == _model_text.model_text(arm.model)


def test_describe_arm_follows_a_mutation(panda: ts.Arm) -> None:
    arm = panda.copy()
    first = describe_arm(arm)
    _mass(arm.model)
    second = describe_arm(arm)
    assert second["model"] == arm.model.saveToString() != first["model"]
    assert second["model_sha256"] != first["model_sha256"]


def test_the_cache_is_bounded() -> None:
    _model_text.clear()
    model = ts.Arm.two_link().model
    for k in range(_model_text.CACHE_SIZE + 5):
        model.armature = np.full(model.nv, 0.01 * k)
        assert _model_text.model_text(model) == model.saveToString()
    assert len(_model_text._texts) == _model_text.CACHE_SIZE


def test_run_meta_and_labels_follow_a_mutation_and_are_fresh(panda: ts.Arm) -> None:
    """The limits, joint layout and labels remembered by content: new after a change,
    and a caller changing the returned meta changes nothing remembered."""
    from taskspace._run_report import run_meta
    from taskspace.joint_limits import JointLimits
    from taskspace.joints import joint_layout
    from taskspace.result_files import arm_labels

    plant = ts.Plant(panda.copy())
    arm = plant.arm
    first, labels = run_meta(plant, None, None), arm_labels(arm)
    first["limits"]["upper"][0] = 99.0
    first["joint_layout"][0]["name"] = "changed by the caller"
    labels["labels"]["q"][0] = "changed by the caller"
    again = run_meta(plant, None, None)
    assert again["limits"] == JointLimits.from_arm(arm).to_meta()
    assert again["joint_layout"] == joint_layout(arm.model)
    assert arm_labels(arm)["labels"]["q"][0] == arm.model.names[1]
    upper = np.array(arm.model.upperPositionLimit)
    upper[2] -= 0.25
    arm.model.upperPositionLimit = upper
    _joint_name(arm.model)
    changed = run_meta(plant, None, None)
    assert changed["limits"] == JointLimits.from_arm(arm).to_meta() != again["limits"]
    assert changed["joint_layout"] == joint_layout(arm.model) != again["joint_layout"]
    assert arm_labels(arm)["labels"]["q"][0] == arm.model.names[1] == "panda_joint1_renamed"
