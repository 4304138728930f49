"""TaskSpaceController: the control law, its outputs, and closed-loop convergence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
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


def test_set_arm_swaps_the_model_and_keeps_the_pid_state() -> None:
    """The hook for on-line identification: J, FK and g from the new arm, integral kept."""
    old, new = ts.Arm.two_link(), ts.Arm.two_link(l1=1.03, l2=0.49)
    q, v = np.array([0.4, 1.1]), np.zeros(2)  # v = 0: e, ė (hence the PID state) do not
    ref = _reference(old.task_position(q) + 0.01)  # depend on the model, only J⁻¹ and g do

    def two_steps(first: ts.Arm, second: ts.Arm, x: np.ndarray) -> np.ndarray:
        ctrl = ts.TaskSpaceController(first, ts.PID(100.0, 50.0, 10.0), "inverse")
        ctrl.reset(ts.Plant(first))
        ctrl.step(Measurement(0.0, q, v, x), ref, 1e-3)
        ctrl.set_arm(second)
        assert ctrl.arm is second
        return ctrl.step(Measurement(1e-3, q, v, x), ref, 1e-3)

    x = old.task_position(q)  # the camera
    np.testing.assert_allclose(two_steps(old, new, x), two_steps(new, new, x), atol=1e-12)
    assert np.abs(two_steps(old, new, x) - two_steps(old, old, x)).max() > 1e-3
    # without the camera (NaN) the controller uses the forward kinematics of the new model
    meas = Measurement(0.0, q, v, np.full(2, np.nan))
    swapped, fresh = (ts.TaskSpaceController(a, ts.PID(100.0), "inverse") for a in (old, new))
    swapped.set_arm(new)
    for ctrl in (swapped, fresh):
        ctrl.reset(ts.Plant(new))
    np.testing.assert_allclose(swapped.step(meas, ref, 1e-3), fresh.step(meas, ref, 1e-3))


def test_set_arm_refuses_a_different_arm_or_task() -> None:
    ctrl = ts.TaskSpaceController(ts.Arm.two_link(), ts.PID(1.0), "transpose")
    with pytest.raises(ts.DimensionError, match="same joints and task"):
        ctrl.set_arm(_arm("ur5", "position"))


def test_inverse_refuses_rectangular_jacobian() -> None:
    arm = _arm("panda", "position")
    with pytest.raises(MappingError, match=r"square Jacobian.*3x7"):
        ts.TaskSpaceController(arm, ts.PID(1.0), "inverse")
    with pytest.raises(MappingError, match="valid names"):
        ts.TaskSpaceController(arm, ts.PID(1.0), "jinv")


# ------------------------------------------------------------------ closed-loop tests
ARMS = [("two_link", "xy"), ("ur5", "position"), ("ur5", "pose"), ("panda", "position")]
CASES = [(name, task, m) for name, task in ARMS for m in MAPPINGS]


def _step_target(arm: ts.Arm, q0: np.ndarray) -> np.ndarray:
    """5 cm along each position row (and 0.05 rad about each axis for a pose task)."""
    target = arm.task_position(q0)
    step = np.array([0.05, -0.05, 0.05])
    rows = np.asarray(arm.task_rows)
    lin, ang = np.flatnonzero(rows < 3), np.flatnonzero(rows >= 3)
    target[lin] += step[: lin.size]
    if ang.size == 3:  # rotate the target orientation by exp₃(step) in the world frame
        target[ang] = pin.log3(pin.exp3(step) @ pin.exp3(target[ang]))
    return target


@pytest.mark.parametrize(("name", "task", "mapping"), CASES)
def test_converges_to_task_target_with_suggested_gains(name: str, task: str, mapping: str) -> None:
    """Every mapping, every arm and task, gains from gains.suggest: e → 0 in 5 s.

    J⁻¹ on a rectangular task (UR5 "position" 3×6, Panda "position" 3×7) is refused, both
    by gains.suggest and by the controller.
    """
    arm = _arm(name, task)
    if mapping == "inverse" and arm.task_dim != arm.nv:
        with pytest.raises(MappingError, match="square"):
            ts.gains.suggest(arm, mapping)
        with pytest.raises(MappingError, match=rf"square Jacobian.*{arm.task_dim}x{arm.nv}"):
            ts.TaskSpaceController(arm, ts.PID(1.0), mapping)
        return
    q0 = np.array([0.3, 1.2]) if name == "two_link" else arm.random_configuration(3)
    target = _step_target(arm, q0)
    redundant = arm.task_dim < arm.nv
    res = _run(arm, mapping, q0, target, 5.0, joint_damping=1.0 if redundant else 0.0)
    err = np.linalg.norm(res.error, axis=1)
    assert np.isfinite(res.q).all()
    assert err[0] > 0.07
    assert err[-1] < 3e-3 * err[0], f"final error {err[-1]:.2e}"  # < 0.3 mm for 9 cm
    assert err[-500:].max() < 1e-2 * err[0]  # settled, not passing through zero
    assert err.max() < 1.5 * err[0]  # no large excursion on the way


def test_transpose_starting_exactly_at_singularity_stays_finite_and_converges() -> None:
    arm = _arm("two_link", "xy")
    q0 = np.array([0.3, 0.0])  # arm stretched: det J = 0 (eq. 13)
    assert abs(np.linalg.det(arm.jacobian(q0))) < 1e-12
    target = arm.task_position(np.array([0.5, 1.0]))
    res = _run(arm, "transpose", q0, target, 4.0)
    err = np.linalg.norm(res.error, axis=1)
    assert np.isfinite(res.torque).all() and np.isfinite(res.q).all()
    assert np.abs(res.torque).max() < 1e3  # bounded: Jᵀ needs no inverse
    assert err[0] > 0.7
    assert err[-1] < 1e-4 * err[0]
    with pytest.raises((SingularJacobianError, ts.SimulationError)):
        _run(arm, "inverse", q0, target, 0.1)


@pytest.mark.parametrize("voltage", [False, True], ids=["torque", "voltage"])
@pytest.mark.parametrize("mapping", MAPPINGS)
def test_regulation_with_gravity_compensation_has_zero_steady_state_error(
    mapping: str, voltage: bool
) -> None:
    """Section 5 / conclusion: in regulation the position error goes to zero."""
    arm = _arm("two_link", "xy")
    motors = [ts.DCMotor.paper_default()] * 2 if voltage else None
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    res = _run(arm, mapping, q0, target, 4.0, motors=motors)
    err = np.linalg.norm(res.error, axis=1)
    assert err[0] > 0.15
    assert err[-1] < 1e-4 * err[0]  # < 18 µm, and still falling:
    assert err[-1] < 0.3 * err[-1000]


@pytest.mark.parametrize("mapping", ["transpose", "inverse"])
def test_integral_removes_the_offset_of_a_wrong_gravity_model(mapping: str) -> None:
    """The model's m2 is 1 kg, the true arm's 1.5 kg: PD (k_i = 0) keeps a steady offset,
    the PID's integral drives it to zero (the zero steady-state error of section 5)."""
    model, true = _arm("two_link", "xy"), ts.Arm.two_link(m2=1.5)
    q0 = np.array([0.3, 1.2])
    target = model.task_position(q0)
    pid = ts.gains.suggest(model, mapping)
    pd = ts.PID(pid.kp, 0.0, pid.kd)
    finals = {}
    for key, gains in (("pid", pid), ("pd", pd)):
        res = _run(model, mapping, q0, target, 6.0, true_arm=true, pid=gains)
        finals[key] = np.linalg.norm(res.error[-300:], axis=1)
    assert finals["pd"].min() > 1e-3  # the gravity error Δg holds the arm off the target
    assert np.ptp(finals["pd"]) < 1e-3 * finals["pd"].max()  # ... steadily
    assert finals["pid"][-1] < 1e-3 * finals["pd"][-1]


@pytest.mark.parametrize(
    ("name", "task", "mapping"),
    [
        ("two_link", "xy", "transpose"),
        ("two_link", "xy", "inverse"),
        ("ur5", "position", "transpose"),
        ("ur5", "pose", "inverse"),
        ("panda", "position", "dls"),
        ("panda", "position", "transpose"),
    ],
)
def test_converges_with_link_errors_in_true_arm(name: str, task: str, mapping: str) -> None:
    """True arm: 1 cm / 0.01 rad placement errors; the controller keeps the nominal arm."""
    model = _arm(name, task)
    true = model.with_link_errors(std=0.01, seed=7)
    q0 = np.array([0.3, 1.2]) if name == "two_link" else model.random_configuration(3)
    target = _step_target(true, q0)
    res = _run(
        model,
        mapping,
        q0,
        target,
        5.0,
        true_arm=true,
        joint_damping=1.0 if model.task_dim < model.nv else 0.0,
    )
    err = np.linalg.norm(res.error, axis=1)  # measured (camera) error on the true arm
    # the model's forward kinematics is off by 2-7 cm: a loop closed on the model FK
    # could not get closer than that
    fk_offset = np.linalg.norm(true.task_position(res.q[-1]) - model.task_position(res.q[-1]))
    assert fk_offset > 0.02
    assert err[-1] < 5e-3 * err[0]
    assert err[-1] < 0.01 * fk_offset


def test_nominal_motor_data_may_differ_from_the_plant() -> None:
    """Controller motors 20 % off in R and Km (voltage model wrong): still e → 0."""
    arm = _arm("two_link", "xy")
    true_motor = ts.DCMotor.paper_default()
    nominal = dataclasses.replace(
        true_motor,
        resistance=1.2 * true_motor.resistance,
        torque_constant=0.8 * true_motor.torque_constant,
    )
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    pid = ts.gains.suggest(arm, "transpose", motors=[nominal] * 2)
    ctrl = ts.TaskSpaceController(arm, pid, "transpose", motors=[nominal] * 2)
    res = ts.simulate(ts.Plant(arm, [true_motor] * 2), ctrl, target, 4.0, 1e-3, q0)
    err = np.linalg.norm(res.error, axis=1)
    assert ctrl.output == "voltage"
    assert err[-1] < 1e-4 * err[0]


def test_anti_windup_bounds_overshoot_after_voltage_saturation() -> None:
    """A 1.2 rad move on ±10 V motors: the rails saturate; without anti-windup the
    integral winds up (31 % overshoot, still 9 cm off after 4 s); conditional integration
    and back-calculation from the clipped voltages keep it below 1 % and converge."""
    arm = _arm("two_link", "xy")
    motor = dataclasses.replace(ts.DCMotor.paper_default(), max_voltage=10.0)
    q0 = np.array([0.3, 1.2])
    x0, target = arm.task_position(q0), arm.task_position(np.array([1.2, 0.6]))
    base = ts.gains.suggest(arm, "transpose", motors=[motor] * 2)
    overshoot, final = {}, {}
    for aw in ("none", "conditional", "back_calculation"):
        pid = ts.PID(base.kp, base.ki, base.kd, anti_windup=aw)  # type: ignore[arg-type]
        with pytest.warns(ts.SimulationWarning, match="saturated"):
            res = _run(arm, "transpose", q0, target, 4.0, motors=[motor] * 2, pid=pid)
        assert np.mean(np.abs(res.voltage) >= 10.0 - 1e-9) > 0.2  # the rails do saturate
        d = target - x0
        overshoot[aw] = float(((res.x - x0) @ d / (d @ d)).max() - 1.0)
        final[aw] = float(np.linalg.norm(res.error[-1]))
    assert overshoot["none"] > 0.2  # without anti-windup the integral winds up
    assert final["none"] > 0.02
    for aw in ("conditional", "back_calculation"):
        assert overshoot[aw] < 0.01, (aw, overshoot[aw])
        assert final[aw] < 1e-3, (aw, final[aw])


@pytest.mark.parametrize("mapping", ["transpose", "inverse"])
def test_back_calculation_deficit_is_the_undelivered_task_command(mapping: str) -> None:
    """T(J) (v + Δv) + g(q) equals the torque the clipped voltages deliver (nominal motor)."""
    arm = _arm("two_link", "xy")
    motor = dataclasses.replace(ts.DCMotor.paper_default(), max_voltage=2.0)
    q, v = np.array([0.4, 1.1]), np.array([0.2, -0.3])
    x = arm.task_position(q)
    pid = ts.PID(300.0, 50.0, 20.0, anti_windup="back_calculation")
    ctrl = ts.TaskSpaceController(arm, pid, mapping)
    ctrl.reset(ts.Plant(arm, [motor] * 2))
    volts = ctrl.step(Measurement(0.0, q, v, x), _reference(x + np.array([0.05, -0.05])), 1e-3)
    info = ctrl.last_info
    assert info["saturated"] and info["task_deficit"] is not None
    n, km, kb = motor.gear_ratio, motor.torque_constant, motor.back_emf_constant
    r = motor.resistance
    delivered = n * km * (volts - kb * n * v) / r - motor.reflected_friction * v  # steady state
    np.testing.assert_allclose(
        [motor.voltage_for_torque(delivered[k], v[k]) for k in range(2)], volts, rtol=1e-12
    )
    J, g = arm.jacobian(q), arm.gravity(q)
    f = ts.make_mapping(mapping).matrix(J)  # T(J)
    f_cmd = np.linalg.solve(f, info["torque"] - g)  # the PID output v
    np.testing.assert_allclose(f @ (f_cmd + info["task_deficit"]) + g, delivered, rtol=1e-9)


def test_more_task_rows_than_joints_warns_that_only_n_directions_are_controlled() -> None:
    """Tryout 2: a 6×2 J (two-link, pose) has rank ≤ 2, so 4 of the 6 error rows cannot be
    driven to zero; the controller says so instead of running silently."""
    import warnings

    arm = ts.Arm.two_link(task="pose")
    assert np.linalg.matrix_rank(arm.jacobian(np.array([0.3, 0.8]))) == 2 < arm.task_dim
    with pytest.warns(ts.ControlWarning, match=r"6 rows but the arm has 2 joints: J is 6×2"):
        ts.TaskSpaceController(arm, ts.PID(1.0, 0.0, 0.0), mapping="pinv")
    assert issubclass(ts.ControlWarning, ts.TaskspaceWarning)
    with warnings.catch_warnings():  # square or redundant: nothing to say
        warnings.simplefilter("error", ts.ControlWarning)
        ts.TaskSpaceController(ts.Arm.two_link(), ts.PID(1.0, 0.0, 0.0), mapping="inverse")
        ts.TaskSpaceController(_arm("ur5", "position"), ts.PID(1.0, 0.0, 0.0))


def test_the_controller_copies_the_pid_it_is_given_and_leaves_the_callers_alone() -> None:
    arm = ts.Arm.two_link()
    pid = ts.PID(kp=[100.0, 200.0], ki=10.0, kd=5.0)
    pid.integral[:] = [0.5, -0.25]  # the caller's state, e.g. from an earlier loop
    ctrl = ts.TaskSpaceController(arm, pid, mapping="transpose")
    assert ctrl.pid is not pid
    np.testing.assert_array_equal(pid.integral, [0.5, -0.25])  # not reset
    np.testing.assert_array_equal(ctrl.pid.kp, pid.kp)
    assert ctrl.pid.anti_windup == pid.anti_windup
    assert ctrl.pid.tracking_time == pid.tracking_time
    np.testing.assert_array_equal(ctrl.pid.integral, 0.0)
    # two controllers from one PID integrate independently
    other = ts.TaskSpaceController(arm, pid, mapping="transpose")
    q = arm.neutral() + 0.3
    meas = ts.Measurement(0.0, q, np.zeros(2), arm.task_position(q))
    ref = ts.trajectories.Fixed(arm.task_position(q) + 0.01).sample(0.0)
    for _ in range(3):
        ctrl.step(meas, ref, 1e-3)
    assert np.abs(ctrl.pid.integral).max() > 0
    np.testing.assert_array_equal(other.pid.integral, 0.0)
    np.testing.assert_array_equal(pid.integral, [0.5, -0.25])
