"""Pose trajectories on SO(3): world-frame ω, ω̇ against finite differences of R(t); pose inputs."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import taskspace as ts
from taskspace.errors import DimensionError, TrajectoryError
from taskspace.trajectories import (
    Circle,
    Fixed,
    MinJerk,
    Waypoints,
    as_trajectory,
    pose_vector,
    so3,
)


def _rot(axis: list[float], angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return np.asarray(pin.exp3(angle * a / np.linalg.norm(a)))


def _pose(p: list[float], R: np.ndarray) -> np.ndarray:
    return np.concatenate([p, pin.log3(R)])


R_NEAR_PI = _rot([1.0, -1.0, 0.03], 3.09)  # the UR5 tool at its preset start: |θ| ≈ π


def _waypoint_poses() -> Waypoints:
    rotations = [R_NEAR_PI, _rot([0, 0, 1], 2.0) @ R_NEAR_PI, _rot([1, 2, 3], 2.9), np.eye(3)]
    points = [_pose([0.4 + 0.1 * k, 0.1, 0.5 - 0.05 * k], R) for k, R in enumerate(rotations)]
    return Waypoints(points, [0.3, 1.2, 2.0, 3.1])


CASES = {
    "minjerk_wrist": lambda: MinJerk(
        _pose([0.8, 0.2, 0.0], R_NEAR_PI),
        _pose([0.8, 0.2, 0.0], R_NEAR_PI @ _rot([0, 0, 1], 0.6)),
        2.0,
    ),
    "minjerk_170_skew": lambda: MinJerk(
        _pose([0.5, 0.0, 0.4], R_NEAR_PI),
        _pose([0.6, 0.1, 0.3], R_NEAR_PI @ _rot([1, -1, 2], math.radians(170))),
        1.5,
    ),
    "minjerk_orientation_only": lambda: MinJerk(
        pin.log3(R_NEAR_PI), pin.log3(_rot([0, 1, 1], 2.5)), 1.0, orientation=True
    ),
    "circle_tilting": lambda: Circle(
        _pose([0.5, 0.0, 0.4], _rot([1, 0, 0], 2.8)),
        0.3,
        2.0,
        axes=[[1, 0, 0, 0, 0.5, 0], [0, 1, 0, 0.3, 0, 0.6]],
        ramp_time=0.7,
    ),
    "waypoints_poses": _waypoint_poses,
    "waypoints_orientation_only": lambda: Waypoints(
        [pin.log3(_rot([0, 0, 1], a)) for a in (0.0, 1.5, 3.0, 4.5)],
        [0.0, 1.0, 2.0, 3.0],
        orientation=True,
    ),
}


@pytest.fixture(params=sorted(CASES))
def traj(request: pytest.FixtureRequest) -> ts.Trajectory:
    return CASES[request.param]()


def _grid(traj: ts.Trajectory) -> np.ndarray:
    end = traj.duration if traj.duration is not None else 3.0
    return np.linspace(-0.2, end + 0.2, 37)


def test_angular_rates_are_world_frame_omega_of_the_rotation_path(traj: ts.Trajectory) -> None:
    """ω = vee(Ṙ Rᵀ) and ω̇ = dω/dt, Ṙ and dω/dt by central differences of R(t) = exp₃(x)."""
    ang = slice(traj.dim - 3, traj.dim)
    h = 1e-5
    for t in _grid(traj):
        ref = traj.sample(t)
        Rp, Rm = pin.exp3(traj.sample(t + h).x[ang]), pin.exp3(traj.sample(t - h).x[ang])
        R = pin.exp3(ref.x[ang])
        omega_fd = pin.log3(Rp @ Rm.T) / (2 * h)  # = vee(Ṙ Rᵀ) + O(h²)
        np.testing.assert_allclose(ref.xd[ang], omega_fd, atol=2e-6)
        skew = (Rp - Rm) / (2 * h) @ R.T
        np.testing.assert_allclose(skew, -skew.T, atol=1e-5)  # Ṙ Rᵀ is skew: a rotation path
        alpha_fd = (traj.sample(t + h).xd[ang] - traj.sample(t - h).xd[ang]) / (2 * h)
        np.testing.assert_allclose(ref.xdd[ang], alpha_fd, atol=2e-5)
        lin = slice(0, traj.dim - 3)
        xd_fd = (traj.sample(t + h).x[lin] - traj.sample(t - h).x[lin]) / (2 * h)
        np.testing.assert_allclose(ref.xd[lin], xd_fd, atol=1e-6)


def test_sample_many_equals_sample_on_so3(traj: ts.Trajectory) -> None:
    ts_ = _grid(traj)
    many = traj.sample_many(ts_)
    ang = slice(traj.dim - 3, traj.dim)
    for k, t in enumerate(ts_):
        one = traj.sample(t)
        np.testing.assert_allclose(pin.exp3(many.x[k, ang]), pin.exp3(one.x[ang]), atol=1e-12)
        np.testing.assert_allclose(many.xd[k], one.xd, atol=1e-10)
        np.testing.assert_allclose(many.xdd[k], one.xdd, atol=1e-9)


def test_minjerk_orientation_is_the_geodesic() -> None:
    """R(t) R₀ᵀ turns about one fixed world axis by s(t) · angle; the ends are R₀ and R₁."""
    R1 = R_NEAR_PI @ _rot([1, -1, 2], math.radians(170))
    traj = MinJerk(_pose([0, 0, 0], R_NEAR_PI), _pose([0, 0, 0], R1), 2.0)
    theta = pin.log3(R1 @ R_NEAR_PI.T)
    for t in np.linspace(0.0, 2.0, 21):
        s = ts.trajectories.min_jerk_profile(t, 2.0)[0]
        R = pin.exp3(traj.sample(t).x[3:])
        np.testing.assert_allclose(pin.log3(R @ R_NEAR_PI.T), s * theta, atol=1e-9)
    np.testing.assert_allclose(pin.exp3(traj.sample(5.0).x[3:]), R1, atol=1e-12)
    # the shortest way: 170° turned, not 190°, and the linear-rotvec path is not it
    assert np.linalg.norm(theta) == pytest.approx(math.radians(170), abs=1e-9)
    lin = MinJerk(_pose([0, 0, 0], R_NEAR_PI), _pose([0, 0, 0], R1), 2.0, orientation=False)
    off = lin.sample(1.0)
    assert np.linalg.norm(off.xd[3:] - traj.sample(1.0).xd[3:]) > 0.1


def test_waypoints_pass_through_every_rotation_and_rest_at_the_ends() -> None:
    traj = _waypoint_poses()
    for k, t in enumerate(traj.times):
        R = pin.exp3(traj.sample(t).x[3:])
        np.testing.assert_allclose(R, pin.exp3(traj.points[k, 3:]), atol=1e-9)
    for t in (traj.times[0], traj.times[-1]):
        ref = traj.sample(t)
        np.testing.assert_allclose(ref.xd, 0.0, atol=1e-12)
        np.testing.assert_allclose(ref.xdd, 0.0, atol=1e-9)
    # C² across the knots: ω̇ is continuous (left and right limits agree)
    for t in traj.times[1:-1]:
        left, right = traj.sample(t - 1e-9), traj.sample(t + 1e-9)
        np.testing.assert_allclose(left.xdd, right.xdd, atol=1e-5)


def test_waypoints_through_pi_turn_smoothly() -> None:
    """A turn about z through θ = π (0 → 4.5 rad): ω_z is the 1-D spline's rate, no 2π jump."""
    from scipy.interpolate import make_interp_spline

    traj = CASES["waypoints_orientation_only"]()
    rest = [(1, 0.0), (2, 0.0)]
    angle = make_interp_spline([0, 1, 2, 3], [0.0, 1.5, 3.0, 4.5], k=5, bc_type=(rest, rest))
    t = np.linspace(0.0, 3.0, 121)
    ref = traj.sample_many(t)
    np.testing.assert_allclose(ref.xd[:, 2], angle(t, nu=1), atol=1e-9)
    np.testing.assert_allclose(ref.xdd[:, 2], angle(t, nu=2), atol=1e-9)
    np.testing.assert_allclose(ref.xd[:, :2], 0.0, atol=1e-9)  # about z only


def test_left_jacobian_small_angle_series_matches_closed_form() -> None:
    """world_rates is continuous across the series threshold θ = 0.1 rad."""
    rng = np.random.default_rng(5)
    d, dd = rng.normal(size=(1, 3)), rng.normal(size=(1, 3))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    below = so3.world_rates((0.1 - 1e-9) * axis[None], d, dd)
    above = so3.world_rates((0.1 + 1e-9) * axis[None], d, dd)
    for lo, hi in zip(below, above, strict=True):
        np.testing.assert_allclose(lo, hi, atol=1e-8)


# ---------------------------------------------------------------------------- pose inputs

P = [0.4, -0.1, 0.6]
R_T = _rot([1.0, 2.0, -0.5], 2.2)
VEC = np.concatenate([P, pin.log3(R_T)])
QUAT = Rotation.from_matrix(R_T).as_quat()  # (x, y, z, w)

POSES = {
    "se3": lambda: pin.SE3(R_T, np.array(P)),
    "matrix": lambda: (P, R_T),
    "quat_xyzw": lambda: (np.array(P), QUAT),
    "pin_quaternion": lambda: (P, pin.Quaternion(R_T)),
    "scipy_rotation": lambda: (P, Rotation.from_matrix(R_T)),
}


@pytest.mark.parametrize("kind", sorted(POSES))
def test_pose_targets_equal_the_six_vector(kind: str) -> None:
    pose = POSES[kind]()
    np.testing.assert_allclose(pose_vector(pose), VEC, atol=1e-12)
    np.testing.assert_allclose(as_trajectory(pose, 6).sample(0.0).x, VEC, atol=1e-12)
    np.testing.assert_allclose(Fixed(pose).x, VEC, atol=1e-12)
    start = pin.SE3(np.eye(3), np.zeros(3))
    a, b = MinJerk(start, pose, 1.5), MinJerk(np.zeros(6), VEC, 1.5)
    for t in (0.2, 0.7, 1.3):
        for fa, fb in zip(a.sample(t), b.sample(t), strict=True):
            np.testing.assert_allclose(fa, fb, atol=1e-12)


def test_waypoints_and_circle_take_poses() -> None:
    poses = [pin.SE3(np.eye(3), np.zeros(3)), (P, QUAT), pin.SE3(R_T, np.array([0.0, 0.3, 0.2]))]
    vecs = [pose_vector(p) for p in poses]
    a, b = Waypoints(poses, [0, 1, 2]), Waypoints(vecs, [0, 1, 2])
    np.testing.assert_allclose(a.sample_many([0.3, 1.4]).xd, b.sample_many([0.3, 1.4]).xd)
    c = Circle((P, R_T), 0.1, 2.0, plane="xy")
    np.testing.assert_allclose(c.sample(0.4).x[3:], VEC[3:], atol=1e-12)
    np.testing.assert_allclose(c.sample(0.4).xd[3:], 0.0)  # positional circle: fixed R


def test_simulated_se3_target_equals_six_vector_target() -> None:
    arm = ts.Arm.from_example("ur5", ee="tool0", task="pose")
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])
    M = arm.frame_placement(q0)
    M.rotation = M.rotation @ _rot([0, 0, 1], 0.1)
    pid = ts.gains.suggest(arm, "transpose", dt=1e-3)
    runs = []
    for target in (M, pose_vector(M)):
        ctrl = ts.TaskSpaceController(arm, pid, mapping="transpose")
        runs.append(ts.simulate(ts.Plant(arm), ctrl, target, duration=0.05, dt=1e-3, q0=q0))
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    assert np.linalg.norm(runs[0].error[0, 3:]) == pytest.approx(0.1, abs=1e-9)


@pytest.mark.parametrize(
    ("pose", "match"),
    [
        ((P, 1.01 * R_T), "not a rotation matrix"),
        ((P, np.diag([1.0, 1.0, -1.0])), "det"),
        ((P, 2.0 * QUAT), "norm 1"),
        ((P, [0.0, 0.0, np.nan, 1.0]), "NaN"),
    ],
)
def test_bad_rotations_are_refused(pose: object, match: str) -> None:
    with pytest.raises(TrajectoryError, match=match):
        pose_vector(pose)


def test_pose_for_a_position_task_is_refused() -> None:
    with pytest.raises(DimensionError, match="task='pose'"):
        as_trajectory(pin.SE3.Identity(), 3)
    with pytest.raises(DimensionError, match="dim 3 or 6"):
        MinJerk([0, 0, 0, 0], [1, 1, 1, 1], 1.0, orientation=True)
