"""The compiled loop with sensor models and acting joint limits equals the Python loop.

Sensors: encoder quantisation, camera noise, rate, latency and dropout; the noise is drawn
by the run's Generator beforehand, so both loops see the same draws and the Generator and
the frame queue end in the same state. Limits: the speed/position brake and the null-space
spring of :class:`~taskspace.limits.LimitShaper` act. What the compiled loop still does not
cover falls back to the Python loop with the reason in ``Result.meta["loop"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import taskspace as ts
import taskspace.simulate_loop as simulate_loop
from taskspace.limits import JointLimits
from taskspace.trajectories import paper_two_link, paper_two_link_start_q
from tests.test_compiled import _arm, _assert_equal, _both, _close, _current_reference, needs_ext

__all__ = ["_current_reference"]  # the fixture of test_compiled applies here too

_CAMERA = {"camera_noise": 1e-3, "camera_rate": 200.0, "camera_latency": 0.0035, "seed": 5}
SENSORS = {
    "encoders": {"encoder_resolution": 2 * np.pi / 4096, "seed": 2},
    "noise": {"camera_noise": 1e-3, "seed": 3},
    "latency": {"camera_latency": 0.002, "seed": 4},
    "rate_latency_noise": _CAMERA,
    "dropout": {"camera_dropout": 0.3, "seed": 1},
    "all": {**_CAMERA, "camera_dropout": 0.2, "encoder_resolution": 2 * np.pi / 65536},
}


def _two_link(mapping: str, motors: bool = False) -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("two_link")
        m = [ts.DCMotor.paper_default()] * 2 if motors else None
        ctrl = ts.TaskSpaceController(arm, ts.PID(400.0, 200.0, 40.0), mapping, joint_damping=0.3)
        return ts.Plant(arm, motors=m), ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


def _sensed_pair(make: Any, settings: dict[str, Any], duration: float, **kw: Any) -> Any:
    """Both loops with fresh, equal sensors; the results and the sensors after the runs."""
    fast_s, slow_s = ts.Sensors(**settings), ts.Sensors(**settings)
    plant, ctrl, traj = make()
    fast = ts.simulate(plant, ctrl, traj, duration, loop="compiled", sensors=fast_s, **kw)
    plant, ctrl, traj = make()
    slow = ts.simulate(plant, ctrl, traj, duration, loop="python", sensors=slow_s, **kw)
    return fast, slow, fast_s, slow_s


def _same_sensor_state(a: ts.Sensors, b: ts.Sensors) -> None:
    """The Generator, the frame queue, the held frame and the encoders' last reading."""
    assert a._rng.bit_generator.state == b._rng.bit_generator.state
    assert (a._step, a._next_frame) == (b._step, b._next_frame)
    assert [due for due, _ in a._queue] == [due for due, _ in b._queue]
    for (_, fa), (_, fb) in zip(a._queue, b._queue, strict=True):
        _close("queued frame", fa, fb)
    assert (a._held is None) == (b._held is None)
    if b._held is not None:
        _close("held frame", a._held, b._held)
    assert (a._q_prev is None) == (b._q_prev is None)
    if b._q_prev is not None:
        _close("encoder q", a._q_prev, b._q_prev)


@needs_ext
@pytest.mark.filterwarnings("ignore:camera gave no finite")
@pytest.mark.parametrize("name", list(SENSORS))
def test_sensor_models_equal_python_loop(name: str) -> None:
    settings = SENSORS[name]
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, slow, fs, ss = _sensed_pair(_two_link("transpose"), settings, 0.3, q0=q0)
    _assert_equal(fast, slow)
    _same_sensor_state(fs, ss)
    if "camera_dropout" in settings:
        assert np.isnan(fast.x_measured).any()  # frames were lost: the model FK was used
    if "camera_noise" in settings:
        assert not np.allclose(fast.x_measured, fast.x, equal_nan=True)  # the noise is in


@needs_ext
@pytest.mark.filterwarnings("ignore:camera gave no finite")
@pytest.mark.parametrize("mapping", ["inverse", "dls"])
def test_sensors_on_pmdc_plant_equal_python_loop(mapping: str) -> None:
    """Voltage-driven: the measured speed also feeds the back-EMF term of the voltages."""
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, slow, fs, ss = _sensed_pair(_two_link(mapping, True), SENSORS["all"], 0.2, q0=q0)
    _assert_equal(fast, slow)
    _same_sensor_state(fs, ss)


@needs_ext
def test_a_handover_redraws_the_same_noise() -> None:
    """A run handed over mid-way is redone by the Python loop with the Generator put back."""
    arm = _arm("two_link")
    q0 = np.array([0.3, 1.2])  # towards the stretched arm: J⁻¹ passes its max_condition
    traj = ts.trajectories.MinJerk(
        arm.task_position(q0), arm.task_position(np.array([0.3, 0.15])), 0.2
    )
    runs = []
    for loop in ("auto", "python"):
        mapping = ts.Inverse(max_condition=20.0, fallback=ts.Transpose())
        ctrl = ts.TaskSpaceController(arm, ts.PID(400.0, 0.0, 40.0), mapping)
        sens = ts.Sensors(camera_noise=1e-3, seed=7)
        runs.append(ts.simulate(ts.Plant(arm), ctrl, traj, 0.3, q0=q0, loop=loop, sensors=sens))
    fast, slow = runs
    assert "max_condition; rerun by the Python loop" in fast.meta["loop"]["reason"]
    np.testing.assert_array_equal(fast.x_measured, slow.x_measured)


@needs_ext
def test_auto_takes_the_compiled_loop_with_sensors_on() -> None:
    plant, ctrl, traj = _two_link("transpose")()
    res = ts.simulate(plant, ctrl, traj, 0.05, sensors=ts.Sensors(camera_noise=1e-3, seed=1))
    assert res.meta["loop"] == {"kind": "compiled", "reason": "the built-in controller and plant"}


class _OffsetCamera(ts.Sensors):
    """A user's camera model: every reading 1 cm off in X1 (code the C++ loop cannot run)."""

    def measure_task(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float) + np.array([0.01, 0.0])

    @property
    def ideal(self) -> bool:
        return False


@needs_ext
def test_a_sensors_subclass_takes_the_python_loop_and_its_own_model() -> None:
    runs = []
    for loop in ("auto", "python"):
        plant, ctrl, traj = _two_link("transpose")()
        runs.append(ts.simulate(plant, ctrl, traj, 0.05, loop=loop, sensors=_OffsetCamera()))
    auto, python = runs
    assert auto.meta["loop"]["kind"] == "python"
    assert "the sensors are a _OffsetCamera, not a taskspace.Sensors" in auto.meta["loop"]["reason"]
    np.testing.assert_array_equal(auto.x_measured[:, 0], auto.x[:, 0] + 0.01)
    np.testing.assert_array_equal(auto.x_measured, python.x_measured)
    with pytest.raises(ts.ParameterError, match="the sensors are a _OffsetCamera"):
        plant, ctrl, traj = _two_link("transpose")()
        ts.simulate(plant, ctrl, traj, 0.05, loop="compiled", sensors=_OffsetCamera())


class _LoudPID(ts.PID):
    """A user's PID: the textbook law, twice as strong (code the C++ loop cannot run)."""

    def update(self, *args: Any, **kwargs: Any) -> Any:
        return 2.0 * super().update(*args, **kwargs)


@needs_ext
def test_a_pid_subclass_takes_the_python_loop() -> None:
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, _LoudPID(400.0, 200.0, 40.0), "transpose")
    res = ts.simulate(ts.Plant(arm), ctrl, paper_two_link(1.0, 0.5, 2.0), 0.05)
    assert res.meta["loop"]["kind"] == "python"
    assert "the controller's PID is a _LoudPID, not a taskspace.PID" in res.meta["loop"]["reason"]


def _panda_near(q0: np.ndarray, move: np.ndarray, limits: Any = True) -> Any:
    """The Panda from ``q0`` to ``x(q0) + move`` in 0.2 s; the controller's joint limits on."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("panda")
        x0 = arm.task_position(q0)
        traj = ts.trajectories.MinJerk(x0, x0 + move, 0.2)
        ctrl = ts.TaskSpaceController(
            arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=2.0, limits=limits
        )
        return ts.Plant(arm), ctrl, traj

    return make


@needs_ext
def test_null_space_spring_equals_python_loop() -> None:
    """Joint 7 starts inside the zone of its upper limit: the spring pushes it out."""
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 2.75])
    fast, slow = _both(_panda_near(q0, np.array([0.05, -0.04, 0.03])), 0.25, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(fast.limit_activity[:, 6] == 4)  # POSITION on joint 7
    assert fast.q[-1, 6] < q0[6]  # pushed away from the limit


@needs_ext
def test_speed_brake_equals_python_loop() -> None:
    """A low URDF speed limit on a stiff two-link move: the brake clamps both joints."""
    arm = _arm("two_link")
    base = JointLimits.from_arm(arm)
    slow_joints = JointLimits(base.lower, base.upper, np.array([0.5, 0.6]), base.effort, base.names)

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(
            arm, ts.PID(400.0, 200.0, 40.0), "inverse", limits=slow_joints
        )
        return ts.Plant(arm), ctrl, paper_two_link(1.0, 0.5, 2.0)

    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.2])
    fast, slow = _both(make, 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(fast.limit_activity == 2)  # VELOCITY acted
    assert np.abs(fast.v).max() < 0.7


@needs_ext
@pytest.mark.filterwarnings("ignore::taskspace.SimulationWarning")
def test_panda_circle_reaching_a_joint_limit_stays_compiled() -> None:
    """The 10 cm circle about the Panda's home pose: its limits start acting after ~5 s."""
    arm = _arm("panda")
    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    center = arm.task_position(home) - np.array([0.1, 0.0, 0.0])
    circle = ts.trajectories.Circle(center=center, radius=0.1, period=2.0, plane="xy")

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        pid = ts.gains.suggest(arm, "transpose")
        ctrl = ts.TaskSpaceController(arm, pid, "transpose", joint_damping=2.0, limits=True)
        return ts.Plant(arm), ctrl, circle

    fast, slow = _both(make, 5.3, q0=home)
    _assert_equal(fast, slow)
    codes = fast.limit_activity
    assert np.any(codes == 2) and np.any(codes == 4)  # the speed and the position brake


class _Bar:
    """Records a progress bar's updates (the interface of tqdm the loops use)."""

    def __init__(self, log: list[list[int]]) -> None:
        self.n, self.updates = 0, []
        log.append(self.updates)

    def update(self, k: int) -> None:
        self.n += k
        self.updates.append(k)

    def close(self) -> None:
        self.updates.append(-1)


@needs_ext
def test_a_progress_bar_stays_compiled(monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled loop updates the bar as the Python loop does: every 1 % of the run."""
    bars: list[list[int]] = []
    monkeypatch.setattr(simulate_loop._Run, "_bar", lambda self, total: _Bar(bars))
    fast, slow = _both(_two_link("transpose"), 0.2, progress=True)
    _assert_equal(fast, slow)
    assert bars[0] == bars[1] == [2] * 100 + [0, -1]  # 200 periods, chunks of 2, closed


@pytest.mark.parametrize(
    "settings",
    [
        {"camera_noise": 1e-3, "seed": 3},
        {"camera_noise": 1e-3, "camera_latency": 0.0035, "seed": 3},
        {"camera_dropout": 0.4, "camera_latency": 0.002, "seed": 8},
        {"camera_latency": 0.05, "seed": 1},  # longer than the run: no frame arrives
    ],
)
def test_the_one_draw_camera_equals_the_call_per_sample(settings: dict[str, Any]) -> None:
    """A frame every period: one array draw gives the calls' readings and end state."""
    from taskspace import _compiled_sense

    n, dt, m = 40, 1e-3, 3
    one, calls = ts.Sensors(**settings), ts.Sensors(**settings)
    one.reset(dt)
    calls.reset(dt)
    src, offset = _compiled_sense.every_period(one, n, m)
    ref_src, ref_offset = _compiled_sense._by_measure_task(calls, n, dt, m)
    np.testing.assert_array_equal(src, ref_src)
    np.testing.assert_array_equal(offset, ref_offset)
    assert one._rng.bit_generator.state == calls._rng.bit_generator.state
    assert (one._step, one._next_frame) == (calls._step, calls._next_frame)
    assert [due for due, _ in one._queue] == [due for due, _ in calls._queue]
    for (_, a), (_, b) in zip(one._queue, calls._queue, strict=True):
        np.testing.assert_array_equal(a, b)
    assert (one._held is None) == (calls._held is None)
    if calls._held is not None:
        np.testing.assert_array_equal(one._held, calls._held)


@needs_ext
def test_a_non_finite_encoder_reading_hands_over_with_the_reason() -> None:
    """q / res overflows once |q| > 1.8e-2 rad: the Python loop reruns and raises."""
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, ts.PID(10.0), "transpose")
    target = arm.task_position(np.array([0.3, 0.4]))
    sens = ts.Sensors(encoder_resolution=1e-310)
    with pytest.raises(ts.SimulationError, match="encoders gave a non-finite reading") as err:
        ts.simulate(ts.Plant(arm), ctrl, target, 0.3, q0=np.zeros(2), sensors=sens)
    loop = err.value.result.meta["loop"]
    assert loop["kind"] == "python"
    assert "the encoders gave a non-finite reading; rerun by the Python loop" in loop["reason"]


@needs_ext
def test_a_non_finite_acceleration_in_the_brake_hands_over_with_the_reason() -> None:
    """An overflowing command (kp = 1e308) gives FD = ±inf: the Python brake takes it."""
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, ts.PID(1e308), "transpose")
    target = arm.task_position(np.array([0.3, 0.4]))
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.01, q0=np.zeros(2))
    loop = res.meta["loop"]
    assert loop["kind"] == "python"
    assert "a non-finite acceleration in the limits' speed/position brake" in loop["reason"]
