"""Operational-space control: J̇q̇, Λ, the exact task linearisation, gains and pose tracking."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import taskspace as ts
from taskspace.errors import ControlWarning, MappingError
from taskspace.mappings import OperationalSpace
from taskspace.osc import bias_acceleration, task_inertia

ZOO = "/work/shared/urdf-zoo"


def _quiet(load):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.UrdfWarning)  # meshes absent from the zoo
        return load()


@pytest.fixture(scope="module")
def iiwa() -> ts.Arm:
    return _quiet(
        lambda: ts.Arm.from_urdf(f"{ZOO}/iiwa14_no_collision.urdf", ee="iiwa_link_ee", task="pose")
    )


@pytest.fixture(scope="module")
def gen3() -> ts.Arm:
    return _quiet(lambda: ts.Arm.from_urdf(f"{ZOO}/gen3_lite.urdf", ee="tool_frame", task="pose"))


IIWA_Q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])


def test_bias_acceleration_is_jdot_qdot(iiwa: ts.Arm) -> None:
    rng = np.random.default_rng(1)
    q, v = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    h = 1e-6
    jdot = (iiwa.frame_jacobian(q + h * v) - iiwa.frame_jacobian(q - h * v)) / (2 * h)
    got = bias_acceleration(iiwa.model, iiwa.data, q, v, iiwa.ee_id)
    np.testing.assert_allclose(got, jdot @ v, atol=1e-7)


def test_task_inertia_is_the_inverse_away_from_singularities_and_bounded_near_them() -> None:
    arm = ts.Arm.from_example("ur5", ee="tool0", task="pose")
    q = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    J, M = arm.jacobian(q), arm.mass_matrix(q)
    np.testing.assert_allclose(
        task_inertia(J, M) @ (J @ np.linalg.solve(M, J.T)), np.eye(6), atol=1e-8
    )
    q[2] = 1e-7  # elbow stretched: rank J = 5
    J, M = arm.jacobian(q), arm.mass_matrix(q)
    A = J @ np.linalg.solve(M, J.T)
    Lam = task_inertia(J, M, threshold=1e-4)
    assert np.isfinite(Lam).all()
    bound = np.max(1.0 / np.diag(A)) / 1e-4
    assert np.linalg.norm(Lam, 2) <= bound * (1 + 1e-9)
    assert np.linalg.cond(A) > 1e10  # it really is singular there


def test_osc_law_gives_the_commanded_task_acceleration(iiwa: ts.Arm) -> None:
    """With the exact model, J q̈ + J̇ q̇ = ẍ_d + K_P e + K_D ė for the τ the controller sends."""
    rng = np.random.default_rng(2)
    kp, kd = 40.0, 9.0
    ctrl = ts.TaskSpaceController(iiwa, ts.PID(kp, 0.0, kd), mapping="osc")
    q, v = IIWA_Q0 + rng.uniform(-0.3, 0.3, 7), rng.uniform(-0.5, 0.5, 7)
    x, J = iiwa.task_position_and_jacobian(q)
    xd_ref = J @ v + rng.uniform(-0.1, 0.1, 6)
    ref = ts.Reference(x + rng.uniform(-0.02, 0.02, 6), xd_ref, rng.uniform(-1, 1, 6))
    ctrl.reset(ts.Plant(iiwa))
    tau = ctrl.step(ts.Measurement(0.0, q, v, x), ref, 1e-3)
    qdd = iiwa.forward_dynamics(q, v, tau - iiwa.model.damping * v)  # URDF damping 0.5
    xdd = J @ qdd + bias_acceleration(iiwa.model, iiwa.data, q, v, iiwa.ee_id)
    e, e_dot = iiwa.task_difference(ref.x, x), ref.xd - J @ v
    np.testing.assert_allclose(xdd, ref.xdd + kp * e + kd * e_dot, atol=1e-8)
    no_coriolis = ts.TaskSpaceController(
        iiwa, ts.PID(kp, 0.0, kd), mapping=OperationalSpace(coriolis=False)
    )
    no_coriolis.reset(ts.Plant(iiwa))
    tau_nc = no_coriolis.step(ts.Measurement(0.0, q, v, x), ref, 1e-3)
    assert np.linalg.norm(tau_nc - tau) > 1e-3  # C q̇ is a real term at this speed


def _linear_error(pid: ts.PID, t: np.ndarray) -> np.ndarray:
    """e(t)/e(0) of ë = −(k_p e + k_i ∫e + k_d ė), at rest at t = 0 (one unit-mass row)."""
    kp, ki, kd = (float(np.ravel(g)[0]) for g in (pid.kp, pid.ki, pid.kd))

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        integral, e, e_dot = y
        return [e, e_dot, -(kp * e + ki * integral + kd * e_dot)]

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 1.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12)
    return np.asarray(sol.y[1])


def test_osc_position_and_orientation_errors_decay_at_the_same_rate(iiwa: ts.Arm) -> None:
    """iiwa14 pose step: both normalised errors follow the one linear unit-mass model."""
    pid = ts.gains.suggest(iiwa, "osc", dt=1e-3)
    np.testing.assert_allclose(pid.kp, 100.0)  # ω² for every row: position and orientation
    M0 = iiwa.frame_placement(IIWA_Q0)
    target = pin.SE3(
        M0.rotation @ pin.exp3(np.array([0.05, -0.05, 0.08])),
        M0.translation + np.array([0.02, -0.015, 0.01]),
    )
    ctrl = ts.TaskSpaceController(iiwa, pid, mapping="osc", nullspace=ts.Posture(IIWA_Q0, 5.0, 2.0))
    plant = ts.Plant(iiwa)  # with the URDF joint damping, which the law cancels
    res = ts.simulate(plant, ctrl, target, duration=0.8, dt=1e-3, q0=IIWA_Q0)
    pos = np.linalg.norm(res.error[:, :3], axis=1)
    ori = np.linalg.norm(res.error[:, 3:], axis=1)
    pos, ori = pos / pos[0], ori / ori[0]
    model = np.abs(_linear_error(pid, res.t))
    np.testing.assert_allclose(pos, model, atol=0.02)
    np.testing.assert_allclose(ori, model, atol=0.02)
    assert pos[-1] < 0.1 and ori[-1] < 0.1


def _turn_tracks(arm: ts.Arm, q0: np.ndarray, mapping: str) -> float:
    """Peak orientation error [deg] of a 0.5 rad geodesic turn in 1.5 s, gains.suggest."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ControlWarning)
        pid = ts.gains.suggest(arm, mapping, dt=1e-3)
    M0 = arm.frame_placement(q0)
    end = pin.SE3(M0.rotation @ pin.exp3(np.array([0.3, -0.2, 0.35])), M0.translation)
    traj = ts.trajectories.MinJerk(M0, end, 1.5)
    null = ts.Posture(q0, 5.0, 1.0) if arm.nv > arm.task_dim else None
    ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping, nullspace=null)
    res = ts.simulate(ts.Plant(arm), ctrl, traj, duration=1.8, dt=1e-3, q0=q0)
    return float(np.degrees(np.linalg.norm(res.error[:, 3:], axis=1).max()))


def test_iiwa14_pose_task_tracks_orientation_with_osc_but_not_with_dls(iiwa: ts.Arm) -> None:
    assert _turn_tracks(iiwa, IIWA_Q0, "osc") < 0.1
    assert _turn_tracks(iiwa, IIWA_Q0, "dls") > 1.0  # the soft scalar gain of the issue


@pytest.mark.slow
def test_gen3_lite_and_panda_pose_tasks_track_orientation_with_osc(gen3: ts.Arm) -> None:
    q_gen3 = np.array([0.0, 0.4, 2.0, 0.0, 0.8, 0.0])
    assert _turn_tracks(gen3, q_gen3, "osc") < 0.1
    panda = ts.Arm.from_example("panda", task="pose")
    assert _turn_tracks(panda, np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785]), "osc") < 0.1


def test_suggest_warns_when_it_lowers_the_bandwidth(iiwa: ts.Arm) -> None:
    with pytest.warns(ControlWarning, match="lowered"):
        ts.gains.suggest(iiwa, "dls", bandwidth=30.0, dt=1e-3)
    with pytest.warns(ControlWarning, match="lowered to 300"):
        pid = ts.gains.suggest(iiwa, "osc", bandwidth=400.0, dt=1e-3)
    np.testing.assert_allclose(pid.kp, 300.0**2)  # ω T = 0.3
    with warnings.catch_warnings():
        warnings.simplefilter("error", ControlWarning)
        pid = ts.gains.suggest(iiwa, "osc", bandwidth=30.0, dt=1e-3)  # no warning: not lowered
    np.testing.assert_allclose([pid.kp, pid.kd], [[900.0] * 6, [2 * 0.7 * 30.0] * 6])


def test_osc_as_a_bare_mapping_needs_the_inertia(iiwa: ts.Arm) -> None:
    osc = ts.make_mapping("osc")
    assert isinstance(osc, OperationalSpace) and "osc" in ts.mappings.MAPPING_NAMES
    J = iiwa.jacobian(IIWA_Q0)
    with pytest.raises(MappingError, match="inertia"):
        osc(J, np.ones(6))
    M = iiwa.mass_matrix(IIWA_Q0)
    osc.prepare(M)  # type: ignore[attr-defined]
    np.testing.assert_allclose(osc(J, np.ones(6)), J.T @ task_inertia(J, M) @ np.ones(6))
    with pytest.raises(ts.ParameterError, match="threshold"):
        OperationalSpace(threshold=0.0)
