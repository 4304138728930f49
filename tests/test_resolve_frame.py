"""The end-effector frame found by Pinocchio's lookup is the one the frame scan finds."""

from __future__ import annotations

import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description.reduce import resolve_frame


def _scan(model: pin.Model, name: str) -> int:
    """The rule by a scan: the first BODY frame of that name, else the last frame of it."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    bodies = [i for i in matches if model.frames[i].type == pin.BODY]
    return bodies[0] if bodies else matches[-1]


def _shared_names() -> pin.Model:
    """Frames named alike: a joint frame and a body frame 'tip', two OP frames 'mark'."""
    model = ts.Arm.two_link().model.copy()
    parent = model.frames[len(model.frames) - 1]
    for name, kind in (("tip", pin.OP_FRAME), ("tip", pin.BODY), ("mark", pin.OP_FRAME)):
        frame = pin.Frame(name, parent.parentJoint, pin.SE3.Identity(), kind)
        model.addFrame(frame, False)
    model.addFrame(pin.Frame("mark", parent.parentJoint, pin.SE3.Random(), pin.OP_FRAME), False)
    return model


@pytest.mark.parametrize("which", ["two_link", "panda", "ur5", "shared"])
def test_every_frame_name_resolves_as_the_scan_does(which: str) -> None:
    if which == "shared":
        model = _shared_names()
    elif which == "two_link":
        model = ts.Arm.two_link().model
    else:
        model = ts.Arm.from_example(which).model
    names = {f.name for f in model.frames}
    assert names
    for name in sorted(names):
        assert resolve_frame(model, name) == _scan(model, name), name
    if which == "shared":
        assert model.frames[resolve_frame(model, "tip")].type == pin.BODY
        assert resolve_frame(model, "mark") == len(model.frames) - 1  # the last of them


@pytest.mark.parametrize("ee", [5, 2.0, b"link2", ["link2"]])
def test_an_end_effector_that_is_not_a_name_is_a_taskspace_error(ee: object) -> None:
    """A frame index or bytes for ``ee``: the error says what ``ee`` must be and lists links."""
    model = ts.Arm.two_link().model
    with pytest.raises(ts.FrameNotFoundError, match="ee must be a frame name") as info:
        ts.Arm(model, ee=ee)  # type: ignore[arg-type]
    links = [f.name for f in model.frames if f.type == pin.BODY]
    assert type(ee).__name__ in str(info.value) and links[-1] in str(info.value)
