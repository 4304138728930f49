"""The controller in a loop of your own: stable reset API, Recorder, Watchdog, threaded robot."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

import taskspace as ts
from taskspace.plants import SimulatedRobot

SERIES = (
    "t", "q", "v", "x", "x_des", "error", "torque", "voltage", "current",
    "det_j", "manipulability", "x_measured",
)  # fmt: skip
Q0_UR5 = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])


def assert_identical(a: ts.Result, b: ts.Result) -> None:
    for name in SERIES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def own_loop(robot, ctrl, refs, n, rec, current=False):
    for k in range(n + 1):
        meas = robot.read()
        ref = refs[k]
        u = ctrl.step(meas, ref, robot.dt)
        rec.record(meas, ref, u, current=robot.current if current else None)
        if k < n:
            robot.write(u)


@pytest.fixture(scope="module")
def ur5() -> ts.Arm:
    return ts.Arm.from_example("ur5", ee="tool0")


def circle(arm: ts.Arm) -> ts.trajectories.Circle:
    x0 = arm.task_position(Q0_UR5)
    return ts.trajectories.Circle(center=x0, radius=0.05, period=2.0, plane="xy", ramp_time=0.5)


@pytest.mark.slow  # ~11 s: two 10 s runs at 1 kHz
def test_ten_seconds_at_1khz_against_a_threaded_robot_equal_simulate(ur5: ts.Arm) -> None:
    dt, duration = 1e-3, 10.0
    n = round(duration / dt)
    pid = ts.gains.suggest(ur5, "transpose", dt=dt)
    traj = circle(ur5)
    sim = ts.simulate(
        ts.Plant(ur5),
        ts.TaskSpaceController(ur5, pid),
        traj,
        duration,
        dt,
        q0=Q0_UR5,
        loop="python",  # bit for bit: the Python loop (the compiled one agrees to 1e-12)
    )
    ctrl = ts.TaskSpaceController(ur5, pid)
    ctrl.reset(output="torque")  # no plant
    rec = ts.Recorder(ur5, dt)
    with SimulatedRobot(ts.Plant(ur5), dt, Q0_UR5) as robot:
        own_loop(robot, ctrl, ts.ReferenceStream(traj, dt, n + 1), n, rec)
    res = rec.result()
    assert len(res) == n + 1 == len(sim)
    assert_identical(res, sim)  # bit for bit, 10 001 samples
    settled = res.error_norm[res.t >= 2.0]  # it starts 5 cm off the circle (at its center)
    assert res.max_error() == pytest.approx(0.05, rel=1e-3) and settled.max() < 5e-3


def test_voltage_output_with_motors_and_no_plant() -> None:
    arm = ts.Arm.two_link()
    motors = [ts.DCMotor.paper_default()] * 2
    pid = ts.PID(kp=400.0, ki=100.0, kd=40.0)
    target, q0, dt, n = np.array([1.0, 0.6]), np.array([0.3, 0.9]), 1e-3, 300
    sim = ts.simulate(
        ts.Plant(arm, motors),
        ts.TaskSpaceController(arm, pid),
        target,
        n * dt,
        dt,
        q0=q0,
        loop="python",
    )
    ctrl = ts.TaskSpaceController(arm, pid)
    ctrl.reset(output="voltage", motors=motors)
    assert ctrl.output == "voltage"
    rec = ts.Recorder(arm, dt, motors=motors)
    with SimulatedRobot(ts.Plant(arm, motors), dt, q0) as robot:
        own_loop(robot, ctrl, ts.ReferenceStream(target, dt, n + 1), n, rec, current=True)
    res = rec.result()
    assert_identical(res, sim)
    assert np.isfinite(res.current).all() and np.isfinite(res.voltage).all()


def test_reset_api_errors() -> None:
    arm = ts.Arm.two_link()
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=1.0))
    with pytest.raises(ts.ParameterError, match="needs motor models"):
        ctrl.reset(output="voltage")
    with pytest.raises(ts.ParameterError, match="only serves output='voltage'"):
        ctrl.reset(output="torque", motors=[ts.DCMotor.paper_default()] * 2)
    with pytest.raises(ts.ParameterError, match="output must be 'torque' or 'voltage'"):
        ctrl.reset(output="current")
    with pytest.raises(ts.ParameterError, match="does not fit the plant"):
        ctrl.reset(ts.Plant(arm), output="voltage")
    with pytest.raises(ts.DimensionError, match="2 actuated joints"):
        ctrl.reset(output="voltage", motors=[ts.DCMotor.paper_default()])
    ctrl.reset()  # no plant: torque
    assert ctrl.output == "torque"
    ctrl.reset(motors=[ts.DCMotor.paper_default()] * 2)
    assert ctrl.output == "voltage"


# ----------------------------------------------------------------------- watchdog
def _meas(arm: ts.Arm, t: float, q: np.ndarray) -> ts.Measurement:
    return ts.Measurement(t, q, np.zeros(arm.nv), arm.task_position(q))


def test_watchdog_holds_or_zeros_and_freezes_the_integral() -> None:
    arm = ts.Arm.two_link()
    ref = ts.Reference(np.array([1.0, 0.6]), np.zeros(2), np.zeros(2))
    q = np.array([0.3, 0.9])
    plain = ts.TaskSpaceController(arm, ts.PID(kp=50.0, ki=200.0, kd=5.0))
    dog = ts.Watchdog(ts.TaskSpaceController(arm, ts.PID(kp=50.0, ki=200.0, kd=5.0)), 2.5e-3)
    plain.reset()
    dog.reset()
    dt = 1e-3
    u0 = dog.step(_meas(arm, 0.0, q), ref, dt)
    np.testing.assert_array_equal(u0, plain.step(_meas(arm, 0.0, q), ref, dt))
    with pytest.warns(ts.WatchdogWarning, match="stale measurement"):
        held = dog.step(_meas(arm, 0.0, q), ref, dt)  # the same sample again: repeated
    np.testing.assert_array_equal(held, u0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # one warning per stale episode, not per step
        dog.step(_meas(arm, 0.0, q), ref, dt)
    assert dog.stale_steps == 2 and dog.last_info["stale"]
    u1 = dog.step(_meas(arm, 1e-3, q), ref, dt)  # fresh again (age 2 ms <= 2.5 ms)
    np.testing.assert_array_equal(u1, plain.step(_meas(arm, 1e-3, q), ref, dt))  # no windup
    zero = ts.Watchdog(ts.TaskSpaceController(arm, ts.PID(kp=50.0)), 1e-3, action="zero")
    zero.reset()
    zero.step(_meas(arm, 0.0, q), ref, dt)
    with pytest.warns(ts.WatchdogWarning):
        np.testing.assert_array_equal(zero.step(_meas(arm, 0.0, q), ref, dt), np.zeros(2))


def test_watchdog_trips_and_checks_time() -> None:
    arm = ts.Arm.two_link()
    ref = ts.Reference(np.array([1.0, 0.6]), np.zeros(2), np.zeros(2))
    q = np.array([0.3, 0.9])
    now = [0.0]
    dog = ts.Watchdog(
        ts.TaskSpaceController(arm, ts.PID(kp=50.0)), 2e-3, clock=lambda: now[0], trip_after=3
    )
    dog.reset()
    u = dog.step(_meas(arm, 0.0, q), ref, 1e-3)
    now[0] = 0.01  # the newest sample is 10 ms old
    with pytest.warns(ts.WatchdogWarning, match="age 10 ms"):
        dog.step(_meas(arm, 0.0, q), ref, 1e-3)
        dog.step(_meas(arm, 0.0, q), ref, 1e-3)
        with pytest.raises(ts.WatchdogError, match="3 consecutive stale") as info:
            dog.step(_meas(arm, 0.0, q), ref, 1e-3)
    np.testing.assert_array_equal(info.value.command, u)
    assert dog.tripped
    with pytest.raises(ts.WatchdogError, match="tripped"):
        dog.step(_meas(arm, 0.01, q), ref, 1e-3)  # stays tripped until reset()
    dog.reset()
    dog.step(_meas(arm, 0.01, q), ref, 1e-3)
    with pytest.raises(ts.WatchdogError, match="went backwards"):
        dog.step(_meas(arm, 0.005, q), ref, 1e-3)
    with pytest.raises(ts.WatchdogError, match="must be finite"):
        dog.step(_meas(arm, float("nan"), q), ref, 1e-3)
    with pytest.raises(ts.WatchdogError, match="in the future"):
        dog.step(_meas(arm, 1.0, q), ref, 1e-3)
    with pytest.raises(ts.ParameterError, match="max_age"):
        ts.Watchdog(dog, -1.0)
    with pytest.raises(ts.ParameterError, match="action"):
        ts.Watchdog(dog, 1.0, action="brake")


def test_watchdog_is_transparent_in_simulate() -> None:
    arm = ts.Arm.two_link()
    args = (np.array([1.0, 0.6]), 0.2, 1e-3)
    plain = ts.simulate(
        ts.Plant(arm), ts.TaskSpaceController(arm, ts.PID(kp=50.0)), *args, loop="python"
    )  # the Watchdog wraps the controller: the Python loop, compared bit for bit
    dog = ts.Watchdog(ts.TaskSpaceController(arm, ts.PID(kp=50.0)), 1.5e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.WatchdogWarning)
        guarded = ts.simulate(ts.Plant(arm), dog, *args)
    assert_identical(guarded, plain)
    assert dog.stale_steps == 0


def test_watchdog_sees_a_slow_loop_on_a_free_running_robot() -> None:
    arm = ts.Arm.two_link()
    dt = 1e-3
    robot = SimulatedRobot(ts.Plant(arm), dt, [0.3, 0.9], lockstep=False)
    dog = ts.Watchdog(ts.TaskSpaceController(arm, ts.PID(kp=50.0)), 0.1, clock=robot.clock)
    dog.reset()
    ref = ts.Reference(np.array([1.0, 0.6]), np.zeros(2), np.zeros(2))
    with robot, pytest.warns(ts.WatchdogWarning):
        robot.write(dog.step(robot.read(), ref, dt))
        meas = robot.read()
        time.sleep(0.3)  # the loop stalls for 300 ms: the sample it holds is old
        robot.write(dog.step(meas, ref, dt))
    assert dog.stale_steps >= 1 and dog.last_age >= 0.3 - 1e-9
    assert robot.clock() >= 0.3


# ----------------------------------------------------------------------- recorder
def test_recorder_checks_shapes_grows_and_fills_x_measured() -> None:
    arm = ts.Arm.two_link()
    rec = ts.Recorder(arm, 1e-3)
    ref = ts.Reference(np.array([1.0, 0.6]), np.zeros(2), np.zeros(2))
    q = np.array([0.3, 0.9])
    for k in range(1500):  # past the first 1024-row block
        rec.record(ts.Measurement(k * 1e-3, q, np.zeros(2), None), ref, np.ones(2))
    res = rec.result({"note": "bench"})
    assert len(res) == 1500 and res.meta["note"] == "bench" and res.meta["source"] == "Recorder"
    np.testing.assert_array_equal(res.x_measured, res.x)  # no camera: x_measured = x(q)
    np.testing.assert_allclose(res.x[0], arm.task_position(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.error[0], ref.x - arm.task_position(q), atol=1e-15)
    assert res.det_j[0] == pytest.approx(np.linalg.det(arm.jacobian(q)), rel=1e-12)
    with pytest.raises(ts.DimensionError, match="u must be 2 numbers"):
        rec.record(ts.Measurement(2.0, q, np.zeros(2), None), ref, np.ones(3))


def test_simulated_robot_refuses_bad_commands() -> None:
    robot = SimulatedRobot(ts.Plant(ts.Arm.two_link()), 1e-3)
    with pytest.raises(ts.ParameterError, match="2 entries"):
        robot.write([1.0, 2.0, 3.0])
    with pytest.raises(ts.ParameterError, match="plant protocol"):
        SimulatedRobot(object(), 1e-3)  # type: ignore[arg-type]


def test_reference_stream_is_simulates_sampling() -> None:
    arm = ts.Arm.two_link()
    traj = ts.trajectories.paper_two_link()
    res = ts.simulate(ts.Plant(arm), ts.TaskSpaceController(arm, ts.PID(kp=50.0)), traj, 0.6)
    stream = ts.ReferenceStream(traj, 1e-3, len(res))
    x = np.array([stream[k].x for k in range(len(res))])
    np.testing.assert_array_equal(x, res.x_des)
    np.testing.assert_array_equal(stream[3].x, res.x_des[3])  # going back re-samples
    with pytest.raises(IndexError):
        stream[len(res)]
