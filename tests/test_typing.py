"""The protocols the library's annotations name: what satisfies them and what they promise."""

from __future__ import annotations

import numpy as np

import taskspace as ts


class _Keeper:
    """A viewer of one's own: keeps every frame it is shown."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    def update(self, t: float, q: np.ndarray, x: np.ndarray, x_des: np.ndarray) -> None:
        self.frames.append((t, q, x, x_des))


def test_meshcat_viewer_and_a_class_with_update_are_viewers() -> None:
    assert issubclass(ts.MeshcatViewer, ts.Viewer)
    assert issubclass(ts.viewer.MeshcatViewer, ts.viewer.Viewer)
    assert isinstance(_Keeper(), ts.Viewer)
    assert not isinstance(object(), ts.Viewer)


def test_a_viewer_is_shown_copies_of_the_logged_samples(two_link_arm: ts.Arm) -> None:
    arm = two_link_arm
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose", motors=None, dt=1e-3))
    keeper = _Keeper()
    target = np.asarray(arm.task_position(arm.neutral() + 0.3))
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.3, q0=arm.neutral(), viewer=keeper)
    assert len(keeper.frames) >= 8  # every 1/30 s of simulated time
    for t, q, x, x_des in keeper.frames:
        k = int(np.argmin(np.abs(res.t - t)))
        assert res.t[k] == t
        np.testing.assert_array_equal(q, res.q[k])
        np.testing.assert_array_equal(x_des, res.x_des[k])
        np.testing.assert_array_equal(x, res.x[k])
    q_first, q_last = keeper.frames[0][1], keeper.frames[-1][1]
    assert not np.array_equal(q_first, q_last)  # copies: the arm moved, the kept frames differ


def test_the_typed_dicts_name_exactly_the_keys_the_code_fills(two_link_arm: ts.Arm) -> None:
    """Verdict details, joint layouts and fit fields carry the keys their TypedDicts declare."""
    import typing

    from taskspace import identify, joints, verdict
    from taskspace.identify._estimate import FitFields

    arm = two_link_arm
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose", motors=None, dt=1e-3))
    res = ts.simulate(ts.Plant(arm), ctrl, arm.task_position(arm.neutral() + 0.2), 0.2)
    details = res.verdict().details
    assert set(details) == set(typing.get_type_hints(verdict.VerdictDetails))
    part = details["tracking"]["position"]
    assert set(part) == set(typing.get_type_hints(verdict.TrackingPart))
    assert set(details["limits"]) <= set(typing.get_type_hints(verdict.LimitFindings))
    layout = joints.joint_layout(arm.model)
    assert all(set(e) == set(typing.get_type_hints(joints.JointEntry)) for e in layout)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, (12, arm.nq))
    x = np.array([arm.task_position(qi) for qi in q])
    fit = identify.kinematics(arm, q, x)
    fit_fields = {f for f in type(fit).__dataclass_fields__ if f not in ("arm", "dh")}
    assert set(typing.get_type_hints(FitFields)) == fit_fields
