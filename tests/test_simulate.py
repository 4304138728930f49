"""simulate(): zero-order hold, substep convergence, sensors, errors, viewer, progress."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import taskspace as ts
from taskspace.trajectories import paper_two_link, paper_two_link_start_q


class TaskPD(ts.Controller):
    """τ = Jᵀ(Kp e + Kd ė) + g(q), as voltages through the plant's motors when it has them."""

    def __init__(self, arm: ts.Arm, kp: float = 2000.0, kd: float = 100.0) -> None:
        self.arm, self.kp, self.kd = arm, kp, kd

    def reset(self, plant: ts.Plant) -> None:
        self.m = plant.motor_arrays
        self.output = plant.output

    def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> np.ndarray:
        x, J = self.arm.task_position_and_jacobian(meas.q)
        f = self.kp * (ref.x - x) + self.kd * (ref.xd - J @ meas.v)
        tau = J.T @ f + self.arm.gravity(meas.q)
        return tau if self.m is None else self.m.voltage_for_torque(tau, meas.v)


class Recorder(ts.Controller):
    """Zero command; keeps every measurement it is given."""

    def __init__(self) -> None:
        self.seen: list[ts.Measurement] = []

    def reset(self, plant: ts.Plant) -> None:
        self.output = plant.output
        self.u = np.zeros(plant.nv)
        self.seen = []

    def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> np.ndarray:
        self.seen.append(ts.Measurement(meas.t, meas.q.copy(), meas.v.copy(), meas.x.copy()))
        return self.u


class Returns(ts.Controller):
    def __init__(self, value: object, output: str | None = None, after: float = -1.0) -> None:
        self.value, self.forced, self.after = value, output, after

    def reset(self, plant: ts.Plant) -> None:
        self.output = self.forced or plant.output
        self.zero = np.zeros(plant.nv)

    def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> object:  # type: ignore[override]
        return self.value if meas.t > self.after else self.zero


@pytest.fixture(scope="module")
def arm() -> ts.Arm:
    return ts.Arm.two_link()


@pytest.fixture(scope="module")
def motor_plant(arm: ts.Arm) -> ts.Plant:
    return ts.Plant(arm, [ts.DCMotor.paper_default()] * 2)


def paper_controller(arm: ts.Arm) -> ts.Controller:
    try:
        return ts.TaskSpaceController(arm, ts.PID(kp=2000, ki=10000, kd=100), mapping="transpose")
    except AttributeError:  # pragma: no cover - before the controller module lands
        return TaskPD(arm)


def test_paper_case_peak_error_converges_in_substeps(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    """Halving the substep changes the peak tracking error by far less than 1 %."""
    peaks = []
    for substeps in (10, 20, 40):
        res = ts.simulate(
            motor_plant,
            paper_controller(arm),
            paper_two_link(),
            2.0,
            q0=paper_two_link_start_q(),
            substeps=substeps,
        )
        assert res.meta["substeps"] == substeps
        peaks.append(res.max_error())
    assert abs(peaks[0] - peaks[1]) < 0.01 * peaks[1]
    assert abs(peaks[1] - peaks[2]) < 0.01 * peaks[2]
    # second order: each halving shrinks the change ~4x (allow for round-off)
    assert (
        abs(peaks[0] - peaks[1]) >= 2.5 * abs(peaks[1] - peaks[2])
        or abs(peaks[0] - peaks[1]) < 1e-12
    )


def test_motor_default_substeps_are_converged(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    """The default (2 substeps per 1 ms) is within 1 % of converged, and O(h²) from it."""
    peaks = {}
    for substeps in (None, 4, 40):
        res = ts.simulate(
            motor_plant,
            paper_controller(arm),
            paper_two_link(),
            1.0,
            q0=paper_two_link_start_q(),
            substeps=substeps,
        )
        peaks[res.meta["substeps"]] = res.max_error()
    assert sorted(peaks) == [2, 4, 40]
    converged = peaks[40]
    assert abs(peaks[2] - converged) < 0.01 * converged
    # second order: halving h (2 -> 4 substeps) shrinks the deviation about 4x
    ratio = abs(peaks[2] - converged) / abs(peaks[4] - converged)
    assert 3.0 < ratio < 5.0, ratio


def test_default_substeps(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    assert ts.simulate.__module__ == "taskspace.simulate"
    from taskspace.simulate import default_substeps

    assert default_substeps(motor_plant, 1e-3) == 2  # h <= 0.5 ms: the current is exact
    assert default_substeps(motor_plant, 5e-3) == 10
    assert default_substeps(motor_plant, 1e-4) == 2
    assert default_substeps(ts.Plant(arm), 1e-3) == 10  # h <= 0.1 ms: accurate free fall
    assert default_substeps(ts.Plant(arm), 4e-3) == 40
    assert default_substeps(ts.Plant(arm), 1e-4) == 1


def test_result_series_are_consistent(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    res = ts.simulate(motor_plant, TaskPD(arm), paper_two_link(), 1.0, q0=paper_two_link_start_q())
    n = 1001
    assert res.t.shape == (n,) and res.q.shape == (n, 2) and res.x.shape == (n, 2)
    np.testing.assert_allclose(res.t, np.arange(n) * 1e-3)
    np.testing.assert_allclose(res.x[7], arm.task_position(res.q[7]))
    np.testing.assert_allclose(res.error, res.x_des - res.x)
    np.testing.assert_allclose(res.det_j[5], np.linalg.det(arm.jacobian(res.q[5])))
    np.testing.assert_allclose(res.manipulability, np.abs(res.det_j), rtol=1e-9)
    ma = motor_plant.motor_arrays
    assert ma is not None
    np.testing.assert_allclose(
        res.torque, ma.torque_gain * res.current - ma.reflected_friction * res.v
    )
    assert np.all(np.abs(res.voltage) <= 40.0)
    assert res.max_error() < 0.05
    assert res.meta["output"] == "voltage" and res.meta["voltage_driven"] is True


def test_torque_plant_logs_torque_and_nan_voltage(arm: ts.Arm) -> None:
    res = ts.simulate(
        ts.Plant(arm), TaskPD(arm), paper_two_link(), 0.5, q0=paper_two_link_start_q()
    )
    assert np.isnan(res.voltage).all() and np.isnan(res.current).all()
    assert np.isfinite(res.torque).all()
    assert res.max_error() < 0.01


def test_fixed_target_array_and_regulation(arm: ts.Arm) -> None:
    target = arm.task_position([0.5, 0.8])
    res = ts.simulate(ts.Plant(arm), TaskPD(arm, kp=500, kd=60), target, 3.0, q0=[0.3, 0.6])
    np.testing.assert_allclose(res.x_des, np.broadcast_to(target, res.x_des.shape))
    assert np.linalg.norm(res.error[-1]) < 1e-6


def test_zero_order_hold(arm: ts.Arm) -> None:
    """The command stays constant over each period: torques change only at t_k."""

    class Ramp(ts.Controller):
        def reset(self, plant: ts.Plant) -> None:
            self.output = "torque"

        def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> np.ndarray:
            return np.array([30.0, 10.0]) if meas.t < 0.0105 else np.array([-30.0, 10.0])

    res = ts.simulate(ts.Plant(arm), Ramp(), np.zeros(2), 0.02, dt=1e-3)
    assert (res.torque[:11, 0] == 30.0).all() and (res.torque[11:, 0] == -30.0).all()


def test_controller_output_must_match_plant(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    with pytest.raises(
        ts.ParameterError, match="output is 'torque' but the plant expects 'voltage'"
    ):
        ts.simulate(motor_plant, Returns(np.zeros(2), output="torque"), np.zeros(2), 0.01)
    with pytest.raises(ts.ParameterError, match="must have reset"):
        ts.simulate(motor_plant, object(), np.zeros(2), 0.01)  # type: ignore[arg-type]


def test_bad_command_shape_is_a_dimension_error(arm: ts.Arm) -> None:
    with pytest.raises(
        ts.DimensionError, match=r"must return an \(2,\) array of torques.*shape \(3,\)"
    ):
        ts.simulate(ts.Plant(arm), Returns(np.zeros(3)), np.zeros(2), 0.01)
    res = ts.simulate(ts.Plant(arm), Returns([0.0, 0.0]), np.zeros(2), 0.01)  # a list is fine
    assert len(res) == 11


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 0.0105}, "whole number of control periods"),
        ({"duration": -1.0}, "duration must be finite and > 0"),
        ({"dt": 0.0}, "dt must be finite"),
        ({"substeps": 0}, "substeps must be a positive integer"),
        ({"substeps": 2.5}, "substeps must be a positive integer"),
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"sensors": "camera"}, "sensors must be a taskspace.Sensors"),
    ],
)
def test_bad_arguments(arm: ts.Arm, kwargs: dict, match: str) -> None:
    args = {"duration": 0.01, **kwargs}
    with pytest.raises(ts.ParameterError, match=match):
        ts.simulate(ts.Plant(arm), Returns(np.zeros(2)), np.zeros(2), **args)


def test_non_finite_command_stops_with_partial_result(arm: ts.Arm) -> None:
    ctrl = Returns(np.array([np.nan, 0.0]), after=0.0495)
    with pytest.raises(
        ts.SimulationError, match=r"non-finite torque command at t = 0.05 s"
    ) as info:
        ts.simulate(ts.Plant(arm), ctrl, np.zeros(2), 1.0, q0=[0.3, 0.5])
    err = info.value
    assert err.time == pytest.approx(0.05)
    assert isinstance(err.result, ts.Result)
    assert err.result.t[-1] == pytest.approx(0.05)
    assert np.isfinite(err.result.q).all()


def test_diverging_simulation_raises_with_partial_result(arm: ts.Arm) -> None:
    """Absurd gains at 1 kHz make the sampled loop unstable: the state blows up."""
    with pytest.raises(ts.SimulationError, match=r"diverged between t = .* s and t = .* s") as info:
        ts.simulate(ts.Plant(arm), TaskPD(arm, kp=1e7, kd=1e5), [1.0, 0.8], 5.0, q0=[0.3, 0.5])
    err = info.value
    res = err.result
    assert isinstance(res, ts.Result) and 1 < len(res) < 5001
    assert err.time == pytest.approx(res.t[-1] + 1e-3)
    assert np.isfinite(res.q).all() and np.isfinite(res.v).all()
    assert res.max_error() > 0.0


def test_seeded_sensors_are_reproducible(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    def run(seed: int) -> ts.Result:
        sensors = ts.Sensors(
            encoder_resolution=2 * np.pi / 4096,
            camera_noise=1e-3,
            camera_rate=100.0,
            camera_dropout=0.1,
            seed=seed,
        )
        with pytest.warns(ts.SimulationWarning, match="camera gave no finite"):
            return ts.simulate(
                motor_plant,
                TaskPD(arm),
                paper_two_link(),
                0.5,
                q0=paper_two_link_start_q(),
                sensors=sensors,
            )

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.x_measured, b.x_measured)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(np.nan_to_num(a.x_measured), np.nan_to_num(c.x_measured))


def test_encoder_quantization_and_difference_velocity(arm: ts.Arm) -> None:
    res_q = 2 * np.pi / 1000
    rec = Recorder()
    ts.simulate(
        ts.Plant(arm),
        rec,
        np.zeros(2),
        0.2,
        q0=[0.3, 0.5],
        sensors=ts.Sensors(encoder_resolution=res_q),
    )
    q = np.array([m.q for m in rec.seen])
    np.testing.assert_allclose(q / res_q, np.round(q / res_q), atol=1e-9)
    v = np.array([m.v for m in rec.seen])
    np.testing.assert_allclose(v[1:], np.diff(q, axis=0) / 1e-3)


def test_camera_latency_rate_noise_and_dropout(arm: ts.Arm) -> None:
    plant = ts.Plant(arm)
    res = ts.simulate(
        plant, Recorder(), np.zeros(2), 0.1, q0=[0.3, 0.5], sensors=ts.Sensors(camera_latency=5e-3)
    )
    assert np.isnan(res.x_measured[:5]).all()
    np.testing.assert_allclose(res.x_measured[5:], res.x[:-5])
    res = ts.simulate(
        plant, Recorder(), np.zeros(2), 0.1, q0=[0.3, 0.5], sensors=ts.Sensors(camera_rate=100.0)
    )
    np.testing.assert_allclose(res.x_measured[:10], np.broadcast_to(res.x[0], (10, 2)))
    np.testing.assert_allclose(res.x_measured[10:20], np.broadcast_to(res.x[10], (10, 2)))
    res = ts.simulate(
        plant,
        Recorder(),
        np.zeros(2),
        1.0,
        q0=[0.3, 0.5],
        sensors=ts.Sensors(camera_noise=1e-3, seed=3),
    )
    noise = res.x_measured - res.x
    assert np.std(noise) == pytest.approx(1e-3, rel=0.1) and abs(np.mean(noise)) < 2e-4
    with pytest.warns(ts.SimulationWarning, match="camera gave no finite"):
        res = ts.simulate(
            plant,
            Recorder(),
            np.zeros(2),
            1.0,
            q0=[0.3, 0.5],
            sensors=ts.Sensors(camera_dropout=0.2, seed=4),
        )
    assert np.isnan(res.x_measured[:, 0]).mean() == pytest.approx(0.2, abs=0.05)
    assert np.isfinite(res.x).all()


def test_sensor_parameters_are_checked() -> None:
    with pytest.raises(ts.ParameterError, match="camera_dropout must be in"):
        ts.Sensors(camera_dropout=1.0)
    with pytest.raises(ts.ParameterError, match="encoder_resolution"):
        ts.Sensors(encoder_resolution=0.0)
    with pytest.raises(ts.ParameterError, match="camera_latency"):
        ts.Sensors(camera_latency=-1.0)
    assert ts.Sensors().ideal


def test_viewer_is_rate_limited_and_its_failure_only_warns(arm: ts.Arm) -> None:
    class Viewer:
        def __init__(self, fail: bool) -> None:
            self.calls: list[float] = []
            self.fail = fail

        def update(self, t: float, q: np.ndarray, x: np.ndarray, x_des: np.ndarray) -> None:
            self.calls.append(t)
            if self.fail:
                raise RuntimeError("socket closed")

    good = Viewer(fail=False)
    ts.simulate(ts.Plant(arm), Recorder(), np.zeros(2), 1.0, viewer=good)
    assert 25 <= len(good.calls) <= 35  # ~30 frames per simulated second
    bad = Viewer(fail=True)
    with pytest.warns(ts.ViewerWarning, match="socket closed") as record:
        res = ts.simulate(ts.Plant(arm), Recorder(), np.zeros(2), 1.0, viewer=bad)
    assert len(res) == 1001 and len(bad.calls) == 1
    assert len([w for w in record if issubclass(w.category, ts.ViewerWarning)]) == 1


def test_progress_bar_runs(arm: ts.Arm) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ts.simulate(ts.Plant(arm), Recorder(), np.zeros(2), 0.05, progress=True)
    assert len(res) == 51


def test_pose_task_and_rectangular_jacobian() -> None:
    """A 2-link arm with a 3-row task: no det J (NaN), manipulability still defined."""
    arm = ts.Arm.two_link().copy(task="position")
    res = ts.simulate(ts.Plant(arm), Recorder(), np.zeros(3), 0.05, q0=[0.3, 0.5])
    assert np.isnan(res.det_j).all()
    np.testing.assert_allclose(res.manipulability[0], arm.manipulability([0.3, 0.5]))


class SampleOnly(ts.Trajectory):
    """A trajectory with only ``sample`` (the base ``sample_many`` loops over it)."""

    dim, duration = 2, None

    def __init__(self) -> None:
        self.calls = 0

    def sample(self, t: float) -> ts.Reference:
        self.calls += 1
        s, c = np.sin(3.0 * t), np.cos(3.0 * t)
        return ts.Reference(
            np.array([1.0 + 0.1 * s, 0.5 * c]),
            np.array([0.3 * c, -1.5 * s]),
            np.array([-0.9 * s, -4.5 * c]),
        )


class RefRecorder(Recorder):
    def step(self, meas: ts.Measurement, ref: ts.Reference, dt: float) -> np.ndarray:
        self.refs.append(ref)
        return self.u

    def reset(self, plant: ts.Plant) -> None:
        super().reset(plant)
        self.refs: list[ts.Reference] = []


def test_references_are_sample_at_k_dt_across_blocks(arm: ts.Arm) -> None:
    """The loop samples ahead in blocks; each step still gets sample(k dt), kept intact."""
    traj, ctrl = SampleOnly(), RefRecorder()
    res = ts.simulate(ts.Plant(arm), ctrl, traj, 0.6, q0=[0.3, 0.5])  # 601 > two blocks
    assert len(ctrl.refs) == 601 and traj.calls == 601
    for k in (0, 255, 256, 511, 512, 600):
        want = traj.sample(k * 1e-3)
        for got, exp in zip(ctrl.refs[k], want, strict=True):
            np.testing.assert_array_equal(got, exp)
        np.testing.assert_array_equal(res.x_des[k], want.x)
    # references handed out earlier are not overwritten by later blocks
    np.testing.assert_array_equal(ctrl.refs[3].xd, traj.sample(3e-3).xd)


@pytest.mark.parametrize("task", ["xy", "position"])
def test_det_j_and_manipulability_at_every_sample(arm: ts.Arm, task: str) -> None:
    """Computed per block of samples from the loop's Jacobians: equal to arm.jacobian(q)."""
    true = arm.copy(task=task)
    res = ts.simulate(ts.Plant(true), TaskPD(true, 50.0, 5.0), true.task_position([0.9, 1.2]),
                      0.6, q0=[0.3, 0.5])  # fmt: skip
    for k in (0, 1, 255, 256, 257, 600):
        J = true.jacobian(res.q[k])
        if task == "xy":
            assert res.det_j[k] == pytest.approx(np.linalg.det(J), rel=1e-12, abs=1e-15)
        else:
            assert np.isnan(res.det_j[k])
        assert res.manipulability[k] == pytest.approx(true.manipulability(res.q[k]), rel=1e-12)
        np.testing.assert_allclose(res.x[k], true.task_position(res.q[k]), atol=1e-15)


def test_non_finite_voltage_stops_with_partial_result(arm: ts.Arm, motor_plant: ts.Plant) -> None:
    """NaN voltages pass the clip as NaN; the run stops at that instant, as for torques."""
    ctrl = Returns(np.array([0.0, np.nan]), after=0.0195)
    with pytest.raises(ts.SimulationError, match=r"non-finite voltage command at t = 0.02 s"):
        ts.simulate(motor_plant, ctrl, np.zeros(2), 0.1, q0=[0.3, 0.5])


def test_non_finite_command_at_the_last_instant(arm: ts.Arm) -> None:
    ctrl = Returns(np.array([np.inf, 0.0]), after=0.0095)
    with pytest.raises(
        ts.SimulationError, match=r"non-finite torque command at t = 0.01 s"
    ) as info:
        ts.simulate(ts.Plant(arm), ctrl, np.zeros(2), 0.01, q0=[0.3, 0.5])
    assert len(info.value.result) == 11


@pytest.mark.parametrize("task", ["pose", "position"])
def test_one_kinematic_pass_logs_the_arms_own_task_position(task: str) -> None:
    """x logged from the Jacobian's pass equals arm.task_position(q) bit for bit, and the
    task error equals arm.task_difference row by row (pose rows without re-validation)."""
    arm = ts.Arm.from_example("panda", task=task)
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    x0 = arm.task_position(q0)
    target = x0.copy()
    target[:3] += [0.02, -0.01, 0.01]
    if task == "pose":
        target[3:] += [0.05, -0.03, 0.02]
    pid = ts.gains.suggest(arm, "transpose")
    ctrl = ts.TaskSpaceController(arm, pid, mapping="transpose", joint_damping=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ts.simulate(ts.Plant(arm), ctrl, target, 0.05, q0=q0, substeps=2)
    x = np.array([arm.task_position(q) for q in res.q])
    assert np.array_equal(res.x, x)
    error = np.array([arm.task_difference(a, b) for a, b in zip(res.x_des, res.x, strict=True)])
    assert np.array_equal(res.error, error)
    assert np.abs(res.error).max() > 0.01  # a real error, not a zero that always matches
