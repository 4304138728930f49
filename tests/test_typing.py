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
