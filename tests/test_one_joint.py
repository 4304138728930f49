"""Arms with one joint (nv = 1): a pendulum, end to end, checked against its physics.

Pinocchio hands the one-column frame Jacobian of a one-joint model back as a (6,)
vector; every consumer must still see ``J`` as (task_dim, 1). The pendulum: a revolute
joint about y, a 1 kg link whose centre of mass is l_c = 0.25 m below the joint
(I_yy = 0.01 kg·m² about it) and a tip frame l = 0.5 m below the joint, so

    p_tip(q) = (−l sin q, 0, −l cos q),   g(q) = m g l_c sin q,   M = I_yy + m l_c².
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.viewer.shapes import camera_position
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _assert_equal,
    _close,
    _current_reference,
    needs_ext,
)

L, LC, MASS, IYY, G = 0.5, 0.25, 1.0, 0.01, 9.81
URDF = f"""<robot name="pendulum">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 -{LC}"/><mass value="{MASS}"/>
    <inertia ixx="{IYY}" iyy="{IYY}" izz="{IYY}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="f" type="fixed"><parent link="l1"/><child link="tip"/>
    <origin xyz="0 0 -{L}"/></joint>
</robot>
"""
MAPPINGS = ("inverse", "pinv", "dls", "transpose", "osc")
Q_TARGET = 0.4  # rad: the x row's target is x(0.4) = −l sin 0.4
Q0 = np.array([0.1])


@pytest.fixture(scope="module")
def urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pendulum") / "pendulum.urdf"
    path.write_text(URDF)
    return path


def _arm(urdf: Path, task: Any = (0,)) -> ts.Arm:
    return ts.Arm.from_urdf(str(urdf), ee="tip", task=task if isinstance(task, str) else list(task))


def _tip(q: float) -> np.ndarray:
    return np.array([-L * np.sin(q), 0.0, -L * np.cos(q)])


def test_shapes_of_a_one_joint_arm(urdf: Path) -> None:
    arm = _arm(urdf)
    q = np.array([0.3])
    assert (arm.nq, arm.nv, arm.task_dim) == (1, 1, 1)
    assert arm.frame_jacobian(q).shape == (6, 1)
    assert arm.jacobian(q).shape == (1, 1)
    x, J = arm.task_position_and_jacobian(q)
    assert x.shape == (1,) and J.shape == (1, 1)
    assert arm.mass_matrix(q).shape == (1, 1) and arm.gravity(q).shape == (1,)


@pytest.mark.parametrize("q", [-1.2, 0.0, 0.3, 2.0])
def test_pendulum_dynamics_and_kinematics(urdf: Path, q: float) -> None:
    """x(q), g(q) = m g l_c sin q and M = I_yy + m l_c² in closed form."""
    arm = _arm(urdf, "position")
    qv = np.array([q])
    np.testing.assert_allclose(arm.task_position(qv), _tip(q), atol=1e-15)
    np.testing.assert_allclose(arm.gravity(qv), [MASS * G * LC * np.sin(q)], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(arm.mass_matrix(qv), [[IYY + MASS * LC**2]], rtol=1e-12)
    np.testing.assert_allclose(arm.manipulability(qv), 0.0)  # 3 rows, 1 joint


@pytest.mark.parametrize("task", [(0,), (0, 2), "position", (0, 1, 2, 3, 4, 5)])
def test_jacobian_is_the_derivative_of_x(urdf: Path, task: Any) -> None:
    """J against a central difference of x(q) (the angular row ω_y = 1 for the pose)."""
    arm = _arm(urdf, task)
    h = 1e-6
    for q in (-0.7, 0.2, 1.4):
        J = arm.jacobian([q])
        fd = arm.task_difference(arm.task_position([q + h]), arm.task_position([q - h])) / (2 * h)
        assert J.shape == (arm.task_dim, 1)
        np.testing.assert_allclose(J[:, 0], fd, atol=1e-9)
        np.testing.assert_allclose(
            arm.frame_jacobian([q])[:, 0], [-L * np.cos(q), 0, L * np.sin(q), 0, 1, 0], atol=1e-15
        )


def _run(urdf: Path, mapping: str, loop: str, task: Any = (0,), duration: float = 2.0) -> Any:
    arm = _arm(urdf, task)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.ControlWarning)  # the wide task's warning
        pid = ts.gains.suggest(arm, mapping, dt=1e-3)
        ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping)
    target = arm.task_position([Q_TARGET])
    res = ts.simulate(ts.Plant(arm), ctrl, target, duration=duration, dt=1e-3, q0=Q0, loop=loop)
    return res, ctrl


@pytest.mark.parametrize("mapping", MAPPINGS)
def test_position_task_converges_with_every_mapping(urdf: Path, mapping: str) -> None:
    res, _ = _run(urdf, mapping, "python")
    assert res.status == "ok"
    assert abs(res.error[0, 0]) == pytest.approx(L * (np.sin(Q_TARGET) - np.sin(0.1)))
    assert abs(res.error[-1, 0]) < 2e-3  # from 0.145 m
    assert abs(res.q[-1, 0] - Q_TARGET) < 5e-3


@needs_ext
@pytest.mark.parametrize("mapping", MAPPINGS)
def test_compiled_loop_equals_python_loop(urdf: Path, mapping: str) -> None:
    (fast, cf), (slow, cs) = (
        _run(urdf, mapping, "compiled", duration=0.5),
        _run(urdf, mapping, "python", duration=0.5),
    )
    _assert_equal(fast, slow)
    for name in ("error", "error_rate", "integral"):
        _close(name, getattr(cf.pid, name), getattr(cs.pid, name))


@needs_ext
def test_auto_takes_the_compiled_loop(urdf: Path) -> None:
    res, _ = _run(urdf, "dls", "auto", duration=0.05)
    assert res.meta["loop"] == {"kind": "compiled", "reason": "the built-in controller and plant"}


def test_inverse_refuses_more_rows_than_joints(urdf: Path) -> None:
    """x and z of the pendulum: J is 2×1; J⁻¹ says which mappings to use instead."""
    arm = _arm(urdf, (0, 2))
    assert arm.jacobian([0.3]).shape == (2, 1)
    with pytest.raises(ts.MappingError, match=r"2x1.*'pinv', 'dls' or 'transpose'"):
        ts.TaskSpaceController(arm, ts.PID(kp=10, ki=0, kd=1), mapping="inverse")
    with pytest.raises(ts.MappingError, match="pinv"):
        ts.gains.suggest(arm, "inverse", dt=1e-3)


@pytest.mark.parametrize("mapping", ["pinv", "dls", "transpose", "osc"])
@pytest.mark.parametrize("loop", ["python", pytest.param("compiled", marks=needs_ext)])
def test_more_rows_than_joints_converges(urdf: Path, mapping: str, loop: str) -> None:
    """A reachable target of x and z: the one controllable direction takes q to it."""
    res, _ = _run(urdf, mapping, loop, task=(0, 2))
    assert res.meta["loop"]["kind"] == loop
    assert abs(res.q[-1, 0] - Q_TARGET) < 1e-2
    assert np.abs(res.error[-1]).max() < 5e-3


def test_lockstep_batch_equals_python_loop(urdf: Path) -> None:
    """The lock-step batch (with encoders: the model J per run) on the 2×1 "xy" task."""
    arm = _arm(urdf, "xy")
    maps = ("dls", "transpose", "pinv")
    target = arm.task_position([Q_TARGET])

    def make(m: str) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.ControlWarning)
            return ts.TaskSpaceController(arm, ts.PID(kp=50, ki=10, kd=5), mapping=m)

    for sensors in (None, lambda: ts.Sensors(encoder_resolution=1e-4)):
        batch = ts.simulate_batch(
            [ts.Plant(arm) for _ in maps],
            [make(m) for m in maps],
            [target] * len(maps),
            duration=0.3,
            q0=[Q0] * len(maps),
            sensors=None if sensors is None else [sensors() for _ in maps],
        )
        for m, res in zip(maps, batch, strict=True):
            assert res.meta["loop"]["kind"] == "lockstep", res.meta["loop"]
            one = ts.simulate(
                ts.Plant(arm),
                make(m),
                target,
                duration=0.3,
                q0=Q0,
                loop="python",
                sensors=None if sensors is None else sensors(),
            )
            np.testing.assert_array_equal(res.q, one.q)
            np.testing.assert_array_equal(res.torque, one.torque)


def test_dh_table_and_camera_of_a_pendulum(urdf: Path) -> None:
    arm = ts.Arm.from_urdf(str(urdf), "tip", "position")
    copy = ts.DH.from_arm(arm).to_arm()
    for q in (-0.5, 0.3):
        np.testing.assert_allclose(copy.task_position([q]), _tip(q), atol=1e-12)
    eye = camera_position(arm.model, arm.ee_id, arm.model.createData())
    assert abs(eye[1]) > 3 * abs(eye[0])  # seen along its joint axis, y


def _variant(urdf: Path, old: str, new: str, name: str) -> ts.Arm:
    """The pendulum with ``old`` replaced by ``new`` in its URDF."""
    assert old in URDF
    path = urdf.with_name(f"pendulum_{name}.urdf")
    path.write_text(URDF.replace(old, new))
    return _arm(path)


def _case(urdf: Path, case: str) -> tuple[ts.Plant, ts.TaskSpaceController, Any, dict[str, Any]]:
    """One-joint runs that exercise the plant's stops, the limits, motors and sensors."""
    kw: dict[str, Any] = {}
    limits: Any = True
    motors = None
    mapping = "dls"
    if case in ("stop", "limits"):  # the target q = 0.6 lies beyond the stop at 0.3 rad
        arm = _variant(urdf, 'lower="-3" upper="3"', 'lower="-0.3" upper="0.3"', "tight")
        limits = case == "limits"
    elif case == "saturated":  # 1 N·m and 0.5 rad/s
        arm = _variant(urdf, 'effort="50" velocity="5"', 'effort="1" velocity="0.5"', "weak")
        mapping = "transpose"
    elif case == "prismatic":  # x = q: J = [[1]], no gravity along x
        arm = _variant(
            urdf,
            'type="revolute"><parent link="base"/><child link="l1"/>\n    <axis xyz="0 1 0"/>',
            'type="prismatic"><parent link="base"/><child link="l1"/>\n    <axis xyz="1 0 0"/>',
            "slider",
        )
        mapping = "inverse"
    else:
        arm = _arm(urdf)
    if case == "motors":
        motors = [ts.DCMotor.paper_default()]
    if case == "sensors":
        kw["sensors"] = ts.Sensors(
            camera_noise=1e-3, camera_dropout=0.2, encoder_resolution=1e-4, seed=3
        )
    target = np.array([0.05]) if case == "prismatic" else arm.task_position([0.6])
    ctrl = ts.TaskSpaceController(
        arm, ts.PID(kp=200, ki=10, kd=20), mapping=mapping, limits=limits, motors=motors
    )
    return ts.Plant(arm, motors=motors), ctrl, target, kw


CASES = ("stop", "limits", "saturated", "motors", "sensors", "prismatic")


@needs_ext
@pytest.mark.parametrize("case", CASES)
def test_compiled_loop_equals_python_loop_on_limits_motors_sensors(urdf: Path, case: str) -> None:
    runs = []
    for loop in ("compiled", "python"):
        plant, ctrl, target, kw = _case(urdf, case)
        runs.append(ts.simulate(plant, ctrl, target, duration=0.5, q0=[0.0], loop=loop, **kw))
    fast, slow = runs
    _assert_equal(fast, slow)
    if case == "stop":  # held at the stop, at rest (a velocity-level stop: q ends just past it)
        assert slow.q[-1, 0] == pytest.approx(0.3, abs=1e-4) and slow.v[-1, 0] == 0.0
    if case == "limits":  # the controller's limits keep q inside [−0.3, 0.3]
        assert slow.q[:, 0].max() <= 0.3 + 1e-9
        assert np.any(slow.limit_activity != 0)
    if case == "saturated":
        assert np.abs(slow.torque).max() <= 1.0 + 1e-12
    if case == "prismatic":  # a 1 kg slider under x = q: reaches the target
        assert slow.q[-1, 0] == pytest.approx(0.05, abs=2e-3)


def test_continuous_joint_takes_the_python_loop(urdf: Path) -> None:
    """nq = 2, nv = 1 (cos q, sin q): J is 1×1; the compiled loop says why it is not used."""
    arm = _variant(urdf, 'type="revolute"', 'type="continuous"', "continuous")
    assert (arm.nq, arm.nv) == (2, 1)
    assert arm.jacobian(np.array([np.cos(0.3), np.sin(0.3)])).shape == (1, 1)
    pid = ts.gains.suggest(arm, "dls", dt=1e-3)
    ctrl = ts.TaskSpaceController(arm, pid, mapping="dls")
    target = np.array([-L * np.sin(Q_TARGET)])
    res = ts.simulate(ts.Plant(arm), ctrl, target, duration=2.0)
    assert res.meta["loop"]["kind"] == "python"
    assert "other than revolute/prismatic" in res.meta["loop"]["reason"]
    assert abs(np.arctan2(res.q[-1, 1], res.q[-1, 0]) - Q_TARGET) < 5e-3


def test_identification_of_a_pendulum(urdf: Path) -> None:
    """Link parameters from (q, x) samples; the one-link planar chain in closed form."""
    nominal = _arm(urdf, "position")
    true = nominal.with_link_errors([1.03], std=(0.005, 0.01), seed=4)
    q = np.linspace(-1.0, 1.0, 15)[:, None]
    x = np.array([true.task_position(qi) for qi in q])
    fit = ts.identify.kinematics(nominal, q, x)
    np.testing.assert_allclose([fit.arm.task_position(qi) for qi in q], x, atol=1e-12)
    planar = np.c_[0.7 * np.cos(q[:, 0]), 0.7 * np.sin(q[:, 0])]
    assert ts.identify.link_lengths(q, planar).parameters == pytest.approx([0.7], rel=1e-12)
    online = ts.identify.OnlineLinkLengths(forgetting=0.999, n_links=1)
    for qi, xi in zip(q, planar, strict=True):
        online.update(qi, xi)
    assert online.parameters == pytest.approx([0.7], rel=1e-3)


@pytest.mark.parametrize("loop", ["python", pytest.param("compiled", marks=needs_ext)])
def test_free_swing_keeps_energy_and_period(urdf: Path, loop: str) -> None:
    """No torque (zero gains, no gravity compensation): E = ½ M q̇² − m g l_c cos q is
    constant and the period is T₀ (1 + θ₀²/16 + 11 θ₀⁴/3072), T₀ = 2π √(M / (m g l_c))."""
    arm = _arm(urdf)
    ctrl = ts.TaskSpaceController(
        arm, ts.PID(kp=0, ki=0, kd=0), mapping="transpose", gravity=False, limits=False
    )
    theta0 = 0.05
    res = ts.simulate(
        ts.Plant(arm), ctrl, np.zeros(1), 2.0, 2e-3, q0=[theta0], loop=loop, integrator="rk4"
    )
    assert res.meta["loop"]["kind"] == loop
    q, v, t = res.q[:, 0], res.v[:, 0], res.t
    inertia = IYY + MASS * LC**2
    energy = 0.5 * inertia * v**2 - MASS * G * LC * np.cos(q)
    assert np.ptp(energy) < 1e-12
    k = np.flatnonzero(np.sign(q[:-1]) != np.sign(q[1:]))  # zero crossings, interpolated
    crossing = t[k] - q[k] * (t[k + 1] - t[k]) / (q[k + 1] - q[k])
    assert len(crossing) == 4  # at T/4, 3T/4, 5T/4, 7T/4
    t0 = 2 * np.pi * np.sqrt(inertia / (MASS * G * LC))
    period = t0 * (1 + theta0**2 / 16 + 11 * theta0**4 / 3072)
    np.testing.assert_allclose(np.diff(crossing), period / 2, rtol=1e-6)


def test_own_loop_with_a_threaded_robot_equals_simulate(urdf: Path) -> None:
    """ctrl.step in a loop of one's own (SimulatedRobot, Recorder), bit for bit simulate."""
    from taskspace.plants import SimulatedRobot

    arm = _arm(urdf, (0, 2))
    pid, dt, n = ts.PID(kp=50.0, ki=10.0, kd=5.0), 1e-3, 200
    target = arm.task_position([Q_TARGET])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.ControlWarning)
        sim_ctrl = ts.TaskSpaceController(arm, pid, mapping="pinv")
        ctrl = ts.TaskSpaceController(arm, pid, mapping="pinv")
    sim = ts.simulate(ts.Plant(arm), sim_ctrl, target, n * dt, dt, q0=Q0, loop="python")
    ctrl.reset(output="torque")
    rec = ts.Recorder(arm, dt)
    refs = ts.ReferenceStream(target, dt, n + 1)
    with SimulatedRobot(ts.Plant(arm), dt, Q0) as robot:
        for k in range(n + 1):
            meas = robot.read()
            u = ctrl.step(meas, refs[k], dt)
            rec.record(meas, refs[k], u)
            if k < n:
                robot.write(u)
    res = rec.result()
    for name in ("q", "v", "x", "error", "torque", "manipulability"):
        np.testing.assert_array_equal(getattr(res, name), getattr(sim, name), err_msg=name)


@pytest.mark.parametrize("task", [(0,), (0, 2), "position"])
def test_suggested_gains_place_the_pendulum_mode(urdf: Path, task: Any) -> None:
    """One joint, one mode: J⁺ gives u ≈ k δq, so k_p = M ω², k_d = 2 ζ ω M for every task;
    with Jᵀ on x and z (|J|² = l² at every q) k_p = M ω² / l². A task with more rows than
    joints has m − 1 zero eigenvalues of A = J M⁻¹ T(J) (directions the pendulum cannot
    move): they are no slow mode and do not stiffen the gains."""
    arm, w, zeta, inertia = _arm(urdf, task), 10.0, 0.7, IYY + MASS * LC**2
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.ControlWarning)  # the full bandwidth fits dt
        pid = ts.gains.suggest(arm, "pinv", dt=1e-3)
        assert pid.kp == pytest.approx(inertia * w * w, rel=1e-12)
        assert pid.kd == pytest.approx(2 * zeta * w * inertia, rel=1e-12)
        modes = ts.gains.task_modes(arm, "pinv")
        assert modes.low == pytest.approx(modes.high, rel=1e-12)  # = 1 / M
        assert modes.high == pytest.approx([1 / inertia], rel=1e-12)
        if task != (0,):  # x and z rows: |J|² = l²
            pid = ts.gains.suggest(arm, "transpose", dt=1e-3)
            assert pid.kp == pytest.approx(inertia * w * w / L**2, rel=1e-12)


def test_a_one_dimensional_jacobian_is_refused_with_the_fix(urdf: Path) -> None:
    """Pinocchio's (6,) one-joint J handed to a mapping: the error says how to shape it."""
    import pinocchio as pin

    arm = _arm(urdf, (0, 2))
    raw = pin.computeFrameJacobian(arm.model, arm.data, Q0, arm.ee_id, pin.LOCAL_WORLD_ALIGNED)
    assert raw.shape == (6,)  # what every consumer must not rely on
    for mapping in (ts.PseudoInverse(), ts.Transpose(), ts.DampedLeastSquares(damping=0.01)):
        with pytest.raises(ts.DimensionError, match=r"shape \(2,\).*reshape\(-1, 1\)"):
            mapping(raw[[0, 2]], [1.0, 2.0])
        tau = mapping(raw[[0, 2]].reshape(-1, 1), [1.0, 2.0])
        np.testing.assert_allclose(
            tau, mapping.task_to_joint(arm.jacobian(Q0), np.array([1.0, 2.0]))
        )
