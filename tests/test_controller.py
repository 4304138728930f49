"""TaskSpaceController: the control law, its outputs, and closed-loop convergence (issue 4)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import taskspace as ts
from taskspace.controller_base import Measurement
from taskspace.errors import MappingError, SingularJacobianError
from taskspace.trajectories import Reference

MAPPINGS = ["transpose", "inverse", "pinv", "dls"]
_ARMS: dict[tuple[str, str], ts.Arm] = {}


def _arm(name: str, task: str) -> ts.Arm:
    if (name, task) not in _ARMS:
        _ARMS[name, task] = (
            ts.Arm.two_link() if name == "two_link" else ts.Arm.from_example(name, task=task)
        )
    return _ARMS[name, task]


def _reference(x: np.ndarray) -> Reference:
    return Reference(x, np.zeros_like(x), np.zeros_like(x))


def _run(
    arm: ts.Arm,
    mapping: str,
    q0: np.ndarray,
    target: np.ndarray,
    duration: float,
    *,
    motors: list[ts.DCMotor] | None = None,
    true_arm: ts.Arm | None = None,
    pid: ts.PID | None = None,
    **kw: object,
) -> ts.Result:
    pid = pid or ts.gains.suggest(arm, mapping, motors=motors)
    ctrl = ts.TaskSpaceController(arm, pid, mapping, **kw)  # type: ignore[arg-type]
    return ts.simulate(ts.Plant(true_arm or arm, motors), ctrl, target, duration, 1e-3, q0)


# ----------------------------------------------------------------------------- the law
def test_zero_gains_give_model_gravity_minus_joint_damping() -> None:
    arm = _arm("ur5", "position")
    q = arm.random_configuration(0)
    v = np.linspace(-1.0, 1.0, arm.nv)
    ctrl = ts.TaskSpaceController(arm, ts.PID(0.0), "transpose", joint_damping=0.5)
    ctrl.reset(ts.Plant(arm))
    x = arm.task_position(q)
    tau = ctrl.step(Measurement(0.0, q, v, x), _reference(x), 1e-3)
    np.testing.assert_allclose(tau, arm.gravity(q) - 0.5 * v, atol=1e-12)


@pytest.mark.parametrize("mapping", MAPPINGS)
def test_torque_is_mapping_of_pid_output_plus_gravity(mapping: str) -> None:
    arm = _arm("two_link", "xy")
    q, v = np.array([0.4, 1.1]), np.array([0.2, -0.3])
    x = arm.task_position(q)
    target = x + np.array([0.01, -0.02])
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), mapping)
    ctrl.reset(ts.Plant(arm))
    tau = ctrl.step(Measurement(0.0, q, v, x), _reference(target), 1e-3)
    J = arm.jacobian(q)
    f = 100.0 * (target - x) + 10.0 * (0.0 - J @ v)  # e_dot = xd_des − J q̇
    expected = {
        "transpose": J.T @ f,
        "inverse": np.linalg.solve(J, f),
        "pinv": np.linalg.pinv(J) @ f,
        "dls": J.T @ np.linalg.solve(J @ J.T + 0.01**2 * np.eye(2), f),
    }
    u = expected[mapping]
    np.testing.assert_allclose(tau, u + arm.gravity(q), rtol=1e-6)
    info = ctrl.last_info
    assert info["det_j"] == pytest.approx(np.linalg.det(J))
    assert info["manipulability"] == pytest.approx(abs(np.linalg.det(J)))
    assert info["saturated"] is False


def test_voltage_output_uses_nominal_motor_model() -> None:
    arm = _arm("two_link", "xy")
    motor = ts.DCMotor.paper_default()
    q, v = np.array([0.4, 1.1]), np.array([0.2, -0.3])
    x = arm.task_position(q)
    ctrl = ts.TaskSpaceController(arm, ts.PID(0.0), "transpose")
    ctrl.reset(ts.Plant(arm, [motor] * 2))
    assert ctrl.output == "voltage"
    volts = ctrl.step(Measurement(0.0, q, v, x), _reference(x), 1e-3)
    g = arm.gravity(q)
    expected = [motor.voltage_for_torque(g[k], v[k]) for k in range(2)]
    np.testing.assert_allclose(volts, expected, rtol=1e-12)
    ctrl.reset(ts.Plant(arm))
    assert ctrl.output == "torque"


def test_voltage_is_clipped_and_reported_saturated() -> None:
    arm = _arm("two_link", "xy")
    motor = dataclasses.replace(ts.DCMotor.paper_default(), max_voltage=1.0)
    q = np.array([0.0, 0.5])
    x = arm.task_position(q)
    ctrl = ts.TaskSpaceController(arm, ts.PID(0.0), "transpose")
    ctrl.reset(ts.Plant(arm, [motor] * 2))
    volts = ctrl.step(Measurement(0.0, q, np.zeros(2), x), _reference(x), 1e-3)
    assert np.abs(volts).max() == pytest.approx(1.0)
    info = ctrl.last_info
    assert info["saturated"] is True
    assert 0.0 < info["saturation_ratio"] < 1.0


def test_camera_dropout_falls_back_to_model_kinematics() -> None:
    arm = _arm("two_link", "xy")
    q = np.array([0.4, 1.1])
    target = arm.task_position(q) + 0.01
    outs = []
    for x in (arm.task_position(q), np.full(2, np.nan)):
        ctrl = ts.TaskSpaceController(arm, ts.PID(100.0), "transpose")
        ctrl.reset(ts.Plant(arm))
        outs.append(ctrl.step(Measurement(0.0, q, np.zeros(2), x), _reference(target), 1e-3))
    np.testing.assert_allclose(outs[0], outs[1])


def test_inverse_refuses_rectangular_jacobian() -> None:
    arm = _arm("panda", "position")
    with pytest.raises(MappingError, match=r"square Jacobian.*3x7"):
        ts.TaskSpaceController(arm, ts.PID(1.0), "inverse")
    with pytest.raises(MappingError, match="valid names"):
        ts.TaskSpaceController(arm, ts.PID(1.0), "jinv")


# ------------------------------------------------------------------ closed-loop tests
CASES = [("two_link", "xy", m) for m in MAPPINGS] + [
    ("ur5", "position", "transpose"),
    ("ur5", "position", "pinv"),
    ("ur5", "position", "dls"),
    ("ur5", "pose", "transpose"),
    ("ur5", "pose", "inverse"),
    ("ur5", "pose", "pinv"),
    ("ur5", "pose", "dls"),
    ("panda", "position", "transpose"),
    ("panda", "position", "pinv"),
    ("panda", "position", "dls"),
]


@pytest.mark.parametrize(("name", "task", "mapping"), CASES)
def test_converges_to_task_target_with_suggested_gains(name: str, task: str, mapping: str) -> None:
    arm = _arm(name, task)
    q0 = np.array([0.3, 1.2]) if name == "two_link" else arm.random_configuration(3)
    target = arm.task_position(q0)
    target[: 3 if arm.task_dim >= 3 else 2] += np.array([0.05, -0.05, 0.05])[: min(3, arm.task_dim)]
    slow = task == "pose" and mapping != "transpose"  # scalar joint gains on a 150:1 inertia spread
    duration = 8.0 if slow else 4.0
    redundant = arm.task_dim < arm.nv
    res = _run(arm, mapping, q0, target, duration, joint_damping=1.0 if redundant else 0.0)
    err = np.linalg.norm(res.error, axis=1)
    assert np.isfinite(res.q).all()
    assert err[-1] < 2e-3, f"final error {err[-1]:.2e} m"
    assert err[-200:].max() < 0.05 * err[0]


def test_transpose_starting_exactly_at_singularity_stays_finite_and_converges() -> None:
    arm = _arm("two_link", "xy")
    q0 = np.array([0.3, 0.0])  # arm stretched: det J = 0 (eq. 13)
    assert abs(np.linalg.det(arm.jacobian(q0))) < 1e-12
    target = arm.task_position(np.array([0.5, 1.0]))
    res = _run(arm, "transpose", q0, target, 4.0)
    err = np.linalg.norm(res.error, axis=1)
    assert np.isfinite(res.torque).all() and np.isfinite(res.q).all()
    assert err[-1] < 2e-3
    with pytest.raises((SingularJacobianError, ts.SimulationError)):
        _run(arm, "inverse", q0, target, 0.1)


@pytest.mark.parametrize("voltage", [False, True], ids=["torque", "voltage"])
@pytest.mark.parametrize("mapping", ["transpose", "inverse"])
def test_regulation_with_gravity_compensation_has_zero_steady_state_error(
    mapping: str, voltage: bool
) -> None:
    arm = _arm("two_link", "xy")
    motors = [ts.DCMotor.paper_default()] * 2 if voltage else None
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    res = _run(arm, mapping, q0, target, 4.0, motors=motors)
    err = np.linalg.norm(res.error, axis=1)
    assert err[-1] < 1e-4
    assert err[-500:].max() < 1e-3


@pytest.mark.parametrize(
    ("name", "task", "mapping"),
    [
        ("two_link", "xy", "transpose"),
        ("two_link", "xy", "inverse"),
        ("ur5", "position", "transpose"),
        ("panda", "position", "dls"),
    ],
)
def test_converges_with_link_errors_in_true_arm(name: str, task: str, mapping: str) -> None:
    model = _arm(name, task)
    true = model.with_link_errors(std=0.02, seed=7)
    q0 = np.array([0.3, 1.2]) if name == "two_link" else model.random_configuration(3)
    target = true.task_position(q0)
    target[:2] += 0.04
    res = _run(
        model,
        mapping,
        q0,
        target,
        4.0,
        true_arm=true,
        joint_damping=1.0 if model.task_dim < model.nv else 0.0,
    )
    err = np.linalg.norm(res.error, axis=1)  # measured (camera) error on the true arm
    assert err[-1] < 2e-3


def test_anti_windup_bounds_overshoot_after_voltage_saturation() -> None:
    arm = _arm("two_link", "xy")
    motor = dataclasses.replace(ts.DCMotor.paper_default(), max_voltage=10.0)
    q0 = np.array([0.3, 1.2])
    x0, target = arm.task_position(q0), arm.task_position(np.array([1.2, 0.6]))
    base = ts.gains.suggest(arm, "transpose", motors=[motor] * 2)
    overshoot, final = {}, {}
    for aw in ("none", "conditional"):
        pid = ts.PID(base.kp, base.ki, base.kd, anti_windup=aw)  # type: ignore[arg-type]
        res = _run(arm, "transpose", q0, target, 4.0, motors=[motor] * 2, pid=pid)
        assert np.mean(np.abs(res.voltage) >= 10.0 - 1e-9) > 0.2  # the rails do saturate
        d = target - x0
        overshoot[aw] = float(((res.x - x0) @ d / (d @ d)).max() - 1.0)
        final[aw] = float(np.linalg.norm(res.error[-1]))
    assert overshoot["none"] > 0.2  # without anti-windup the integral winds up
    assert overshoot["conditional"] < 0.05
    assert final["conditional"] < 1e-3
