"""The joint limits (``limits=True``) on arms with URDF ``<mimic>`` joints.

Pinocchio's ABA does not take mimic joints; the limit shaper predicts the accelerations
with the plant's own forward dynamics (:func:`taskspace.joint_physics.dynamics_functions`):
ABA for an arm without mimics (bit for bit as before), ``M⁻¹(τ − C q̇ − g)`` with one.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from test_mimic_and_names import MULTIPLIER, OFFSET, gripper_urdf, needs_mimic

import taskspace as ts
from taskspace.compiled import extension
from taskspace.limits import EFFORT, POSITION, LimitShaper
from taskspace.studies.paper_stability import plant_jacobians

LEADER = (-0.1, 0.1)  # finger_left's URDF limits [m]
FOLLOWER = (-0.3, 0.3)  # finger_right's own URDF limits [m]
SHOULDER = (-3.0, 3.0)
Q0 = np.array([0.3, 0.02])


def _arm(text: str | None = None) -> ts.Arm:
    return ts.Arm.from_urdf(gripper_urdf() if text is None else text, ee="right", task=[0, 2])


def _strong_fingers() -> str:
    """The gripper with 1000 N finger efforts (see the test that pushes past the limits)."""
    return gripper_urdf().replace('effort="10" velocity="1"', 'effort="1000" velocity="1"')


def _run(arm: ts.Arm, target_q: list[float], duration: float, *, limits: bool, stops: bool = True):
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), "pinv", limits=limits)
    ref = ts.trajectories.Fixed(arm.task_position(target_q))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.LimitWarning)
        return ts.simulate(ts.Plant(arm, stops=stops), ctrl, ref, duration, 1e-3, q0=Q0)


@needs_mimic
def test_the_shaper_predicts_with_the_plant_dynamics() -> None:
    """FD of the shaper = the plant's FD: ABA itself without mimics, the mimic model's M⁻¹."""
    plain = ts.Arm.from_urdf(gripper_urdf(""), ee="left", lock_joints=["finger_right"])
    assert LimitShaper(plain)._fd is pin.aba  # non-mimic arms: the same call, the same bits
    arm = _arm()
    shaper = LimitShaper(arm)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, v, tau = rng.normal(size=2) * [1.0, 0.05], rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_array_equal(
            shaper._fd(arm.model, shaper._data, q, v, tau), arm.forward_dynamics(q, v, tau)
        )


@needs_mimic
def test_the_brake_keeps_the_predicted_speed_inside_its_window() -> None:
    """At the leader's upper limit, moving out at 0.5 m/s: the shaped torque's acceleration
    (on the mimic dynamics) brings q̇ back to the window edge ``(u − q)/T_p`` within ``T_v``;
    the shoulder, not braked, keeps its commanded torque."""
    arm, dt = _arm(_strong_fingers()), 1e-3
    shaper = LimitShaper(arm)
    q, v = np.array([0.3, 0.099]), np.array([0.0, 0.5])
    tau = arm.gravity(q) + np.array([0.0, 5.0])
    shaped = shaper.shape(q, v, tau.copy(), None, dt)
    assert shaper.codes[1] & POSITION
    a = arm.forward_dynamics(q, v, shaped)
    edge = (LEADER[1] - q[1]) / (20.0 * dt)  # POSITION_TIME_PERIODS
    np.testing.assert_allclose(v[1] + 2.0 * dt * a[1], edge, rtol=1e-9)  # VELOCITY_PERIODS
    np.testing.assert_allclose(shaped[0], tau[0], rtol=1e-9)  # the free shoulder: its own τ


@needs_mimic
@pytest.mark.parametrize("target", [[0.3, -0.25], [0.3, 0.3]])
def test_limits_hold_the_mimic_gripper_when_the_reference_pushes_past_them(
    target: list[float],
) -> None:
    """The reference asks for a leader at ±0.25-0.3 m, beyond its ±0.1 m; the plant's stops
    are off, so only the controller's limits hold it. The follower sits at
    ``MULTIPLIER q + OFFSET`` (the plant models no stop of its own: Pinocchio keeps only the
    leader's coordinate), inside its URDF limits. The fingers' effort is raised to 1000 N:
    with the URDF's 10 N the leader's inertia ``0.2 + MULTIPLIER² 0.3 = 1.4 kg`` cannot
    be stopped from 1 m/s inside the window (the effort limit wins, as it should)."""
    arm = _arm(_strong_fingers())
    free = _run(arm, target, 0.5, limits=False, stops=False)
    assert free.q[:, 1].min() < LEADER[0] - 0.05 or free.q[:, 1].max() > LEADER[1] + 0.05
    r = _run(arm, target, 0.5, limits=True, stops=False)
    tol = 1e-6
    assert LEADER[0] - tol <= r.q[:, 1].min() and r.q[:, 1].max() <= LEADER[1] + tol
    assert SHOULDER[0] <= r.q[:, 0].min() and r.q[:, 0].max() <= SHOULDER[1]
    follower = MULTIPLIER * r.q[:, 1] + OFFSET
    assert FOLLOWER[0] <= follower.min() and follower.max() <= FOLLOWER[1]
    assert abs(abs(r.q[-1, 1]) - LEADER[1]) < 1e-4  # it rests on the limit it was pushed to
    codes = np.asarray(r.limit_activity).astype(int)
    assert (codes[:, 1] & POSITION).any()


@needs_mimic
def test_with_the_urdf_effort_the_heavy_leader_overshoots_while_effort_saturates() -> None:
    """The counterpart of the test above at the URDF's 10 N: the brake asks for more than
    the effort, the saturation (bit 1) wins while the leader runs past its limit, and it
    is then held at the limit (docs/guide/limits.md)."""
    r = _run(_arm(), [0.3, -0.25], 0.5, limits=True, stops=False)
    codes = np.asarray(r.limit_activity).astype(int)[:, 1]
    past = r.q[:, 1] < LEADER[0] - 1e-3
    assert 0.01 < LEADER[0] - r.q[:, 1].min() < 0.03
    assert (codes[past] & EFFORT).any() and (codes[past] & POSITION).any()
    assert abs(r.q[-1, 1] - LEADER[0]) < 1e-4


@needs_mimic
def test_a_reachable_target_converges_with_limits_on() -> None:
    arm = _arm()  # the URDF's own efforts
    r = _run(arm, [0.5, 0.05], 1.5, limits=True)
    assert np.abs(r.error[-1]).max() < 2e-4
    np.testing.assert_allclose(
        arm.task_position(r.q[-1]), arm.task_position([0.5, 0.05]), atol=2e-4
    )
    assert LEADER[0] <= r.q[:, 1].min() and r.q[:, 1].max() <= LEADER[1]


@needs_mimic
def test_the_batch_runs_a_mimic_arm_with_limits_as_simulate_does() -> None:
    arm = _arm()
    ctrls = [
        ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), "pinv") for _ in range(2)
    ]  # limits on: the default
    ref = ts.trajectories.Fixed(arm.task_position(Q0) + 0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.LimitWarning)
        batch = ts.simulate_batch([ts.Plant(arm) for _ in ctrls], ctrls, ref, 0.1, 1e-3, [Q0, Q0])
        one = ts.simulate(
            ts.Plant(arm),
            ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), "pinv"),
            ref,
            0.1,
            1e-3,
            q0=Q0,
        )
    assert batch.reasons == ["the lock-step batch does not cover mimic joints"] * 2
    for r in batch:
        np.testing.assert_array_equal(r.q, one.q)


def _gen3_text() -> str:
    path = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo" / "gen3_2f85.urdf"
    path = path if path.is_file() else Path("/work/shared/urdf-zoo/gen3_2f85.urdf")
    if not path.is_file():
        pytest.skip("urdf-zoo not available")
    return path.read_text()


def test_gen3_2f85_runs_with_limits_on() -> None:
    """Kinova Gen3 + Robotiq 2F-85 as shipped (Pinocchio cannot build the finger mimics
    of its closed chain: the gripper loads locked) and with the closed chain's four
    continuous mimics made fixed, which leaves the right knuckle a built mimic joint
    (``-1 ×`` the left knuckle): 0.2 s with limits on, inside the URDF limits."""
    text = _gen3_text()
    rigid = text
    for j in ("left_inner_knuckle", "right_inner_knuckle", "left_finger_tip", "right_finger_tip"):
        rigid = re.sub(
            rf'<joint name="gen3_robotiq_85_{j}_joint" type="continuous">(.*?)<mimic[^>]*/>',
            rf'<joint name="gen3_robotiq_85_{j}_joint" type="fixed">\1',
            rigid,
            flags=re.S,
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its meshes are not shipped
        arms = [
            ts.Arm.from_urdf(text),
            ts.Arm.from_urdf(rigid, ee="gen3_robotiq_85_right_finger_tip_link"),
        ]
    mimic = arms[1]
    assert mimic.joint_names[-1] == "gen3_robotiq_85_left_knuckle_joint"
    assert [j.shortname() for j in mimic.model.joints].count("JointModelMimic") == 1
    for arm in arms:
        q0 = pin.neutral(arm.model)
        if arm is mimic:
            q0[-1] = 0.75  # near the knuckle's upper limit 0.8
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.ControlWarning)  # the bandwidth lowered for dt
            pid = ts.gains.suggest(arm, "pinv", q0)
        ctrl = ts.TaskSpaceController(arm, pid, "pinv", limits=True)
        ref = ts.trajectories.Fixed(arm.task_position(q0) + np.array([0.0, 0.0, 0.02]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.LimitWarning)
            r = ts.simulate(ts.Plant(arm, stops=False), ctrl, ref, 0.2, 1e-3, q0=q0)
        assert np.isfinite(r.q).all() and r.t[-1] == pytest.approx(0.2)
        if arm is mimic:
            knuckle = r.q[:, -1]
            assert 0.0 <= knuckle.min() and knuckle.max() <= 0.8  # the right one: -knuckle
            reason = r.meta["loop"]["reason"]
            if extension()[0] is not None:
                assert "mimic joints (gen3_robotiq_85_right_knuckle_joint)" in reason


@needs_mimic
def test_the_loop_record_names_the_mimic_joints() -> None:
    if extension()[0] is None:
        pytest.skip("the compiled loop is not installed: the reason is its absence")
    arm = _arm()
    r = _run(arm, list(Q0), 0.01, limits=True)
    assert r.meta["loop"] == {
        "kind": "python",
        "reason": "the arm has mimic joints (finger_right), which the compiled loop does not take",
    }
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 10.0), "pinv")
    with pytest.raises(ts.ParameterError, match=r"mimic joints \(finger_right\)"):
        ts.simulate(
            ts.Plant(arm),
            ctrl,
            ts.trajectories.Fixed(arm.task_position(Q0)),
            0.01,
            q0=Q0,
            loop="compiled",
        )


@needs_mimic
@pytest.mark.parametrize("mimic_in", ["controller", "plant"])
def test_a_mimic_model_arm_on_a_plain_plant_runs_in_python(mimic_in: str) -> None:
    """Model and true arm of the same layout, one with the mimic: the compiled loop (which
    takes no mimic joints, and crashed on a controller's) leaves it to the Python loop,
    whose result it is, with the reason."""
    if extension()[0] is None:
        pytest.skip("the compiled loop is not installed: the reason is its absence")
    mimic = _arm()
    plain = ts.Arm.from_urdf(gripper_urdf(""), ee="left", task=[0, 2], lock_joints=["finger_right"])
    assert plain.joint_names == mimic.joint_names
    model, true = (mimic, plain) if mimic_in == "controller" else (plain, mimic)
    ref = ts.trajectories.Fixed(model.task_position(Q0) + 0.01)
    runs = []
    for loop in ("auto", "python"):
        ctrl = ts.TaskSpaceController(model, ts.PID(100.0, 0.0, 10.0), "pinv")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.LimitWarning)
            runs.append(ts.simulate(ts.Plant(true), ctrl, ref, 0.02, 1e-3, q0=Q0, loop=loop))
    owner = "the controller's model arm" if mimic_in == "controller" else "the arm"
    assert runs[0].meta["loop"] == {
        "kind": "python",
        "reason": f"{owner} has mimic joints (finger_right), which the compiled loop does not take",
    }
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].torque, runs[1].torque)


@needs_mimic
def test_the_frozen_pose_linearisation_takes_a_mimic_plant() -> None:
    """``∂q̈/∂i = M⁻¹ diag(N K_m)`` (the plant's mimic dynamics), no Pinocchio error."""
    arm = _arm()
    motor = ts.DCMotor(
        resistance=2.0,
        inductance=5e-3,
        torque_constant=0.2,
        back_emf_constant=0.2,
        rotor_inertia=1e-6,
        viscous_friction=0.0,
        gear_ratio=10.0,
        max_voltage=40.0,
    )
    plant = ts.Plant(arm, motor)
    assert plant.motor_arrays is not None
    A, _ = plant_jacobians(plant, Q0, np.zeros(2))
    expected = np.linalg.solve(plant.arm.mass_matrix(Q0), np.diag(plant.motor_arrays.torque_gain))
    np.testing.assert_allclose(A[2:4, 4:6], expected, rtol=1e-6)


def test_a_follower_whose_own_limits_its_leader_overruns_is_warned_about() -> None:
    """finger_right's own ±0.15 m against ``−2 × [−0.1, 0.1] + 0.01 = [−0.19, 0.21]``: the
    loader says that only the leader's limits apply; the URDF's own ±0.3 m holds it."""
    narrow = gripper_urdf().replace('lower="-0.3" upper="0.3"', 'lower="-0.15" upper="0.15"')
    with pytest.warns(
        ts.UrdfWarning, match=r"over \[-0.19, 0.21\], beyond its own \[-0.15, 0.15\]"
    ):
        ts.Arm.from_urdf(narrow, ee="right")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.UrdfWarning)
        ts.Arm.from_urdf(gripper_urdf(), ee="right")
