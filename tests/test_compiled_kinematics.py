"""The compiled loop's one kinematic pass per period, and its second pass where it needs one.

When the controller's model arm has the true arm's kinematics (``same_kinematics``), the
C++ loop gives the controller the frame Jacobian and placement of its measurement pass over
the true ``q`` (as the Python loop does), instead of a second pass; a model arm with other
link lengths, or a quantised encoder reading, takes a pass of its own. Every case equals
the Python loop to 1e-12.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.trajectories import paper_two_link, paper_two_link_start_q
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _MODULE,
    _assert_equal,
    _both,
    _current_reference,
    needs_ext,
)
from tests.test_compiled_sense import _same_sensor_state, _sensed_pair


def _make(model_l1: float, **sim: Any) -> Any:
    """The true two-link arm (l1 = 1 m) under a controller whose model has ``model_l1``."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        plant = ts.Plant(ts.Arm.two_link())
        model = ts.Arm.two_link(l1=model_l1)  # a distinct Arm object either way
        ctrl = ts.TaskSpaceController(model, ts.PID(400.0, 200.0, 40.0), "transpose", **sim)
        return plant, ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


def _shared_flag(monkeypatch: pytest.MonkeyPatch, make: Any, **kwargs: Any) -> bool:
    """The ``shared_kinematics`` entry the compiled loop was handed for ``make``'s run."""
    seen: dict[str, Any] = {}
    real = _MODULE.run

    def spy(plant: Any, ctrl: Any, run: Any) -> Any:
        seen.update(run)
        return real(plant, ctrl, run)

    monkeypatch.setattr(_MODULE, "run", spy)
    plant, ctrl, traj = make()
    res = ts.simulate(plant, ctrl, traj, 0.05, loop="compiled", **kwargs)
    assert res.meta["loop"]["kind"] == "compiled"
    return bool(seen["shared_kinematics"])


@needs_ext
@pytest.mark.parametrize(("model_l1", "shared"), [(1.0, True), (1.05, False)])
def test_shared_pass_only_for_the_true_arms_kinematics(
    monkeypatch: pytest.MonkeyPatch, model_l1: float, shared: bool
) -> None:
    assert _shared_flag(monkeypatch, _make(model_l1)) is shared


@needs_ext
@pytest.mark.parametrize("model_l1", [1.0, 1.05])
def test_model_arm_with_or_without_the_true_kinematics_equals_python_loop(
    model_l1: float,
) -> None:
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, slow = _both(_make(model_l1, joint_damping=0.3), 0.3, q0=q0)
    _assert_equal(fast, slow)
    if model_l1 != 1.0:  # the model's x(q) is not the true one: the two passes differ
        assert float(np.max(np.abs(fast.error[-50:]))) > 0.0


@needs_ext
@pytest.mark.parametrize(
    "settings",
    [
        {"camera_dropout": 0.3, "seed": 1},  # the true q: the shared pass, its FK on a dropout
        {"encoder_resolution": 2 * np.pi / 4096, "camera_dropout": 0.3, "seed": 2},  # own pass
    ],
)
def test_dropouts_and_encoders_on_the_true_kinematics_equal_python_loop(
    settings: dict[str, Any],
) -> None:
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, slow, fs, ss = _sensed_pair(_make(1.0, joint_damping=0.3), settings, 0.2, q0=q0)
    _assert_equal(fast, slow)
    _same_sensor_state(fs, ss)
    assert np.isnan(fast.x_measured).any()  # a dropout happened: the model's FK was used
