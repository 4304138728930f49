"""The compiled closed loop on tasks with orientation rows equals the Python loop.

The pose error ``log₃(R_d Rᵀ)`` (all three angular rows), the wrapped angle difference
(some angular rows), the logged task position ``[p; log₃(R)][rows]`` and the references of
an SO(3) trajectory, for J⁻¹, J⁺, DLS and Jᵀ, on torque and PMDC-motor plants, with and
without limits; every series, the limit activity, the metadata and the controller's state
after the run to 1e-12 (helpers of ``tests/test_compiled.py``).

The start poses keep the end effector's rotation vector away from ``|θ| = π``: there
``log₃`` is ill-conditioned (a change of one ulp in q moves θ by ~100 ulp in both loops),
and the two loops, whose plants differ in the last bit, part by more than 1e-12.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.trajectories import MinJerk
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _assert_equal,
    _both,
    _close,
    _current_reference,
    needs_ext,
)
from tests.test_compiled_sense import _same_sensor_state, _sensed_pair

UR5_Q0 = np.array([1.0, -1.2, 1.5, -0.4, -1.5708, 0.0])
"""A well-conditioned UR5 start (cond J ≈ 8) whose tool rotation vector has |θ| ≈ 1.7 rad."""
PANDA_Q0 = np.array([0.8, -0.3, 0.0, -2.2, 0.0, 0.4, 1.8])  # |θ| ≈ 2.0 rad, cond J ≈ 10
_GAINS: dict[tuple[str, str, tuple[int, ...]], ts.PID] = {}
_TASK_ARMS: dict[tuple[str, tuple[int, ...]], ts.Arm] = {}


def _task_arm(name: str, task: tuple[int, ...]) -> ts.Arm:
    if (name, task) not in _TASK_ARMS:
        _TASK_ARMS[name, task] = ts.Arm.from_example(name, task=list(task))
    return _TASK_ARMS[name, task]


def _pose_move(arm: ts.Arm, q0: np.ndarray, duration: float) -> MinJerk:
    """A minimum-jerk move of 4 cm and a 0.15 rad turn (SO(3) geodesic) from x(q0)."""
    x0 = arm.task_position(q0)
    R0 = pin.exp3(x0[3:6]) if arm.task_dim == 6 else np.eye(3)
    x1 = x0.copy()
    x1[:3] += np.array([0.03, -0.02, 0.02])
    if arm.task_dim == 6:
        x1[3:] = pin.log3(pin.exp3(np.array([0.1, -0.05, 0.1])) @ R0)
    return MinJerk(x0, x1, duration)


def _ur5(mapping: str, motors: bool = False, limits: Any = True, **kw: Any) -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm_pose()
        m = [ts.DCMotor.paper_default()] * 6 if motors else None
        ctrl = ts.TaskSpaceController(arm, _suggested(mapping), mapping, limits=limits, **kw)
        return ts.Plant(arm, motors=m), ctrl, _pose_move(arm, UR5_Q0, 0.2)

    return make


def _suggested(mapping: str, arm: ts.Arm | None = None) -> ts.PID:
    """``gains.suggest``'s PID (default: the UR5 pose task; it may lower the bandwidth)."""
    arm = _arm_pose() if arm is None else arm
    key = (mapping, arm.name, tuple(arm.task_rows.tolist()))
    if key not in _GAINS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.ControlWarning)
            _GAINS[key] = ts.gains.suggest(arm, mapping)
    return _GAINS[key]


def _arm_pose() -> ts.Arm:
    return _task_arm("ur5", (0, 1, 2, 3, 4, 5))


@needs_ext
@pytest.mark.parametrize("mapping", ["transpose", "inverse", "pinv", "dls"])
@pytest.mark.parametrize("limits", [True, False])
def test_ur5_pose_torque_plant_equals_python_loop(mapping: str, limits: bool) -> None:
    fast, slow = _both(_ur5(mapping, limits=limits, joint_damping=0.5), 0.3, q0=UR5_Q0)
    _assert_equal(fast, slow)
    assert np.abs(fast.error[:, 3:]).max() > 1e-3  # the orientation moved (a real pose run)
    assert float(np.max(np.abs(fast.error[-20:]))) < 0.02  # and it tracks


@needs_ext
@pytest.mark.parametrize(
    ("mapping", "anti_windup"),
    [("inverse", "conditional"), ("transpose", "back_calculation"), ("dls", "back_calculation")],
)
def test_ur5_pose_pmdc_plant_equals_python_loop(mapping: str, anti_windup: str) -> None:
    """PMDC motors on every joint; a start off the path reaches the 40 V rail (anti-windup)."""
    pid = ts.PID(3000.0, 2000.0, 150.0, anti_windup=anti_windup)  # type: ignore[arg-type]

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm_pose()
        plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * 6)
        ctrl = ts.TaskSpaceController(arm, pid, mapping, limits=False)
        return plant, ctrl, _pose_move(arm, UR5_Q0, 0.1)

    q0 = UR5_Q0 + np.array([0.08, -0.08, 0.08, 0.08, -0.08, 0.08])  # off the path: a pull
    fast, slow = _both(make, 0.25, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(np.abs(fast.voltage) >= 40.0 * (1 - 1e-12))  # the rail was hit


@needs_ext
@pytest.mark.parametrize(
    "task",
    [
        (3, 4, 5),  # orientation only
        (5, 0, 1, 2),  # position and yaw (one angular row: wrapped difference), unordered
        (0, 2, 4),  # non-contiguous, one angular row
        (4, 0, 5, 1, 3, 2),  # all six in another order (log₃ on the rows of axes x, y, z)
    ],
)
def test_any_task_row_selection_equals_python_loop(task: tuple[int, ...]) -> None:
    arm = _task_arm("ur5", task)

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        x0 = arm.task_position(UR5_Q0)
        traj = MinJerk(x0, x0 + 0.03, 0.2, orientation=False)
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=1.0)
        return ts.Plant(arm), ctrl, traj

    fast, slow = _both(make, 0.25, q0=UR5_Q0)
    _assert_equal(fast, slow)
    assert np.abs(fast.x - fast.x_des).max() > 1e-3  # a move, not a rest


@needs_ext
def test_redundant_panda_pose_task_equals_python_loop() -> None:
    """Seven joints, six rows: J⁺ of a wide J; the URDF damping in the plant."""
    arm = _task_arm("panda", (0, 1, 2, 3, 4, 5))

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(arm, _suggested("pinv", arm), "pinv", joint_damping=2.0)
        return ts.Plant(arm), ctrl, _pose_move(arm, PANDA_Q0, 0.2)

    fast, slow = _both(make, 0.25, q0=PANDA_Q0)
    _assert_equal(fast, slow)


@needs_ext
@pytest.mark.parametrize("mapping", ["inverse", "transpose"])
def test_controller_state_after_a_pose_run_equals_python_loop(mapping: str) -> None:
    ctrls = []
    for loop in ("compiled", "python"):
        plant, ctrl, traj = _ur5(mapping, motors=True, limits=False)()
        res = ts.simulate(plant, ctrl, traj, 0.1, q0=UR5_Q0, loop=loop)
        assert res.meta["loop"]["kind"] == loop
        ctrls.append(ctrl)
    fast, slow = ctrls
    for name in ("error", "error_rate", "integral"):
        _close(name, getattr(fast.pid, name), getattr(slow.pid, name))
    for key in ("torque", "det_j", "manipulability", "saturation_ratio"):
        _close(key, fast.last_info[key], slow.last_info[key])
    assert fast.last_info["saturated"] == slow.last_info["saturated"]
    assert fast._k == slow._k


@needs_ext
def test_auto_takes_the_compiled_loop_for_a_pose_task() -> None:
    plant, ctrl, traj = _ur5("dls")()
    res = ts.simulate(plant, ctrl, traj, 0.02, q0=UR5_Q0)
    assert res.meta["loop"] == {"kind": "compiled", "reason": "the built-in controller and plant"}


@needs_ext
@pytest.mark.filterwarnings("ignore:camera gave no finite")
def test_pose_task_with_sensor_models_equals_python_loop() -> None:
    """Camera noise, rate, latency and dropouts on a pose (a dropout: the model's log₃ x)."""
    settings = {
        "camera_noise": 2e-4,
        "camera_rate": 250.0,
        "camera_latency": 0.004,
        "camera_dropout": 0.2,
        "encoder_resolution": 2 * np.pi / 65536,
        "seed": 3,
    }
    fast, slow, fast_s, slow_s = _sensed_pair(_ur5("dls"), settings, 0.2, q0=UR5_Q0)
    _assert_equal(fast, slow)
    _same_sensor_state(fast_s, slow_s)
    assert np.isnan(fast.x_measured[:, 3]).any()  # dropouts happened


def _panda_posture(mapping: str, projector: str, **kw: Any) -> Any:
    """The redundant Panda on a position move; a posture pulls the self-motion to mid-range."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _task_arm("panda", (0, 1, 2))
        x0 = arm.task_position(PANDA_Q0)
        traj = MinJerk(x0, x0 + np.array([0.04, -0.03, 0.03]), 0.2)
        posture = ts.Posture.mid_range(arm, 20.0, 2.0, projector=projector)  # type: ignore[arg-type]
        gains = _suggested(mapping, arm)
        ctrl = ts.TaskSpaceController(arm, gains, mapping, nullspace=posture, **kw)
        return ts.Plant(arm), ctrl, traj

    return make


@needs_ext
@pytest.mark.parametrize(
    ("mapping", "projector"),
    [
        ("pinv", "auto"),  # kinematic
        ("dls", "kinematic"),
        ("transpose", "auto"),  # dynamic
        ("pinv", "dynamic"),
        ("osc", "auto"),  # dynamic, with the OSC's own Λ
        ("osc", "kinematic"),
    ],
)
def test_panda_null_space_posture_equals_python_loop(mapping: str, projector: str) -> None:
    fast, slow = _both(_panda_posture(mapping, projector), 0.25, q0=PANDA_Q0)
    _assert_equal(fast, slow)
    plant, ctrl, traj = _panda_posture(mapping, projector)()
    off = ts.simulate(plant, ctrl, traj, 0.25, q0=PANDA_Q0, loop="python")
    assert off.meta["loop"]["kind"] == "python"
    # the posture acts: the joints move differently from the same run without it
    arm = _task_arm("panda", (0, 1, 2))
    plain = ts.TaskSpaceController(arm, _suggested(mapping, arm), mapping)
    free = ts.simulate(ts.Plant(arm), plain, traj, 0.25, q0=PANDA_Q0)
    assert np.abs(free.q[-1] - fast.q[-1]).max() > 1e-3


@needs_ext
@pytest.mark.parametrize("projector", ["kinematic", "dynamic"])
def test_posture_controller_state_after_the_run_equals_python_loop(projector: str) -> None:
    ctrls = []
    for loop in ("compiled", "python"):
        plant, ctrl, traj = _panda_posture("pinv", projector, joint_damping=1.0)()
        res = ts.simulate(plant, ctrl, traj, 0.1, q0=PANDA_Q0, loop=loop)
        assert res.meta["loop"]["kind"] == loop
        ctrls.append(ctrl)
    fast, slow = ctrls
    for name in ("error", "error_rate", "integral"):
        _close(name, getattr(fast.pid, name), getattr(slow.pid, name))
    _close("torque", fast.last_info["torque"], slow.last_info["torque"])
    assert (fast._dyn is None) == (slow._dyn is None) == (projector == "kinematic")
    if slow._dyn is not None:
        for name in ("M", "MinvJt", "Lam"):
            _close(name, getattr(fast._dyn, name), getattr(slow._dyn, name))


@needs_ext
def test_a_pose_run_the_compiled_loop_lacks_falls_back_with_the_reason() -> None:
    """Coulomb joint friction (not compiled): a pose run with it runs in Python, and says so."""
    arm = ts.Arm.from_example("ur5", task="pose")  # its own model: the friction is changed
    arm.model.friction[:] = 0.5
    ctrl = ts.TaskSpaceController(arm, _suggested("dls"), "dls")
    target = arm.task_position(UR5_Q0)
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.02, q0=UR5_Q0)
    reason = "the plant has Coulomb joint friction with integrator='semi-implicit'"
    assert res.meta["loop"] == {"kind": "python", "reason": reason}
    with pytest.raises(ts.ParameterError, match=f"cannot run this simulation: {reason}"):
        ts.simulate(ts.Plant(arm), ctrl, target, 0.02, q0=UR5_Q0, loop="compiled")
