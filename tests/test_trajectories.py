"""Tests of taskspace.trajectories: derivatives, continuity, boundary conditions, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import DimensionError, NonFiniteError, TrajectoryError
from taskspace.trajectories import (
    Circle,
    Fixed,
    Line,
    MinJerk,
    Waypoints,
    as_trajectory,
    min_jerk_profile,
    paper_two_link,
    paper_two_link_start_q,
    two_link_ik,
)

L2_READINGS = [0.5, 5.0]  # the paper's "l2 is 5m" and the likelier 0.5 m


def _waypoints() -> Waypoints:
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.5, 0.5, size=(5, 3))
    return Waypoints(points, [0.2, 1.0, 1.7, 3.0, 3.5])


CASES = {
    "fixed": lambda: Fixed([0.3, -0.2, 0.5]),
    "minjerk": lambda: MinJerk([0.1, 0.2, 0.3], [0.5, -0.4, 0.9], 2.0),
    "circle_xy": lambda: Circle([0.5, 0.2], 0.15, 2.0, phase=0.3),
    "circle_ramp_normal": lambda: Circle(
        [0.4, 0.0, 0.6], 0.1, 1.5, normal=[1.0, 1.0, 2.0], ramp_time=1.2
    ),
    "circle_axes_pose": lambda: Circle(
        [0.4, 0.0, 0.6, 0.1, 0.2, 0.3],
        0.1,
        2.5,
        axes=[[0, 1, 0, 0, 0, 0], [0, 0.3, 1, 0, 0, 0]],
        ramp_time=0.8,
    ),
    "waypoints": _waypoints,
    "paper_l2_0.5": lambda: paper_two_link(1.0, 0.5),
    "paper_l2_5": lambda: paper_two_link(1.0, 5.0),
}


def _time_grid(traj: ts.Trajectory, n: int) -> np.ndarray:
    end = traj.duration if traj.duration is not None else 4.0
    return np.linspace(-0.3, end + 0.3, n)


@pytest.fixture(params=sorted(CASES))
def traj(request: pytest.FixtureRequest) -> ts.Trajectory:
    return CASES[request.param]()


def test_velocity_and_acceleration_match_central_differences(traj: ts.Trajectory) -> None:
    h = 1e-5
    for t in _time_grid(traj, 97):
        ref = traj.sample(t)
        plus, minus = traj.sample(t + h), traj.sample(t - h)
        scale = 1.0 + np.abs(ref.x).max()
        np.testing.assert_allclose(ref.xd, (plus.x - minus.x) / (2 * h), atol=1e-6 * scale)
        np.testing.assert_allclose(ref.xdd, (plus.xd - minus.xd) / (2 * h), atol=1e-5 * scale)


def test_sample_many_equals_sample(traj: ts.Trajectory) -> None:
    ts_ = _time_grid(traj, 41)
    many = traj.sample_many(ts_)
    for field in many:
        assert field.shape == (ts_.size, traj.dim)
    for k, t in enumerate(ts_):
        one = traj.sample(t)
        for a, b in zip(one, many, strict=True):
            assert a.shape == (traj.dim,)
            np.testing.assert_allclose(a, b[k], rtol=1e-12, atol=1e-12)


def _step_ratios(traj: ts.Trajectory) -> np.ndarray:
    """Largest step of x, ẋ, ẍ between dense samples, at half spacing over full spacing.

    About 1/2 for a continuous signal; about 1 where it jumps (the step stays the jump).
    """

    def max_steps(n: int) -> np.ndarray:
        ref = traj.sample_many(_time_grid(traj, n))
        return np.array([np.abs(np.diff(f, axis=0)).max() for f in ref])

    return max_steps(40_001) / (max_steps(20_001) + 1e-300)


def test_no_jumps_in_position_velocity_acceleration(traj: ts.Trajectory) -> None:
    if isinstance(traj, Fixed):
        pytest.skip("constant")
    assert np.all(_step_ratios(traj) <= 0.55)


def test_jump_detector_flags_an_acceleration_jump() -> None:
    class Kick(ts.Trajectory):  # x = t²/2 for t > 0: ẍ jumps from 0 to 1 at t = 0
        dim, duration = 1, None

        def sample(self, t: float) -> ts.Reference:
            tp = max(t, 0.0)
            return ts.Reference(np.array([tp * tp / 2]), np.array([tp]), np.array([float(t > 0)]))

    ratios = _step_ratios(Kick())
    assert np.all(ratios[:2] <= 0.55) and ratios[2] > 0.9


def test_before_start_and_after_end_hold_at_rest(traj: ts.Trajectory) -> None:
    if traj.duration is None:
        pytest.skip("periodic trajectory")
    start, end = traj.sample(-1.0), traj.sample(traj.duration + 1.0)
    np.testing.assert_allclose(start.x, traj.sample(0.0).x, atol=1e-12)
    np.testing.assert_allclose(end.x, traj.sample(traj.duration).x, atol=1e-12)
    for ref in (start, end, traj.sample(0.0), traj.sample(traj.duration)):
        np.testing.assert_allclose(ref.xd, 0.0, atol=1e-12)
        np.testing.assert_allclose(ref.xdd, 0.0, atol=1e-12)


# --------------------------------------------------------------------------- min-jerk


def test_min_jerk_boundary_conditions_and_peak_speed() -> None:
    a, b, T = np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.4, 0.9]), 2.0
    line = MinJerk(a, b, T)
    assert Line is MinJerk and line.duration == T
    np.testing.assert_allclose(line.sample(0.0).x, a, atol=1e-15)
    np.testing.assert_allclose(line.sample(T).x, b, atol=1e-15)
    mid = line.sample(T / 2)
    np.testing.assert_allclose(mid.x, (a + b) / 2, atol=1e-15)
    np.testing.assert_allclose(mid.xd, 1.875 * (b - a) / T, rtol=1e-12)  # peak speed 15/8 Δ/T
    np.testing.assert_allclose(mid.xdd, 0.0, atol=1e-12)
    # straight line: every sample is on the segment
    ref = line.sample_many(np.linspace(0, T, 201))
    s = (ref.x - a) @ (b - a) / ((b - a) @ (b - a))
    np.testing.assert_allclose(ref.x, a + np.outer(s, b - a), atol=1e-14)
    assert np.all(np.diff(s) >= 0)


def test_min_jerk_profile_is_the_quintic() -> None:
    tau = np.linspace(0, 1, 11)
    s, sd, sdd = min_jerk_profile(tau * 3.0, 3.0)
    np.testing.assert_allclose(s, 10 * tau**3 - 15 * tau**4 + 6 * tau**5, atol=1e-15)
    np.testing.assert_allclose(sd, (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / 3.0, atol=1e-15)
    np.testing.assert_allclose(sdd, (60 * tau - 180 * tau**2 + 120 * tau**3) / 9.0, atol=1e-14)
    assert min_jerk_profile(1.5, 3.0) == pytest.approx(min_jerk_profile(np.array(1.5), 3.0))


# --------------------------------------------------------------------------- circle


@pytest.mark.parametrize("ramp_time", [0.0, 1.3])
def test_circle_radius_plane_and_speed_invariants(ramp_time: float) -> None:
    c, R, P, n = np.array([0.4, -0.1, 0.7]), 0.12, 1.7, np.array([0.2, -1.0, 0.5])
    circ = Circle(c, R, P, normal=n, phase=0.4, ramp_time=ramp_time)
    ref = circ.sample_many(np.linspace(0.0, 6.0, 3001))
    rel = ref.x - c
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), R, rtol=1e-13)
    np.testing.assert_allclose(rel @ n, 0.0, atol=1e-14)  # in the plane ⟂ n
    np.testing.assert_allclose(np.einsum("ij,ij->i", rel, ref.xd), 0.0, atol=1e-14)
    after = ts_after = np.linspace(ramp_time + 0.01, ramp_time + 3.0, 50)
    full = circ.sample_many(after)
    omega = 2 * math.pi / P
    np.testing.assert_allclose(np.linalg.norm(full.xd, axis=1), R * omega, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(full.xdd, axis=1), R * omega**2, rtol=1e-12)
    np.testing.assert_allclose(circ.sample_many(ts_after + P).x, full.x, atol=1e-13)
    # counter-clockwise about n: (x - c) × ẋ is along +n
    assert np.all(np.cross(rel[1:], ref.xd[1:]) @ n > 0)


def test_circle_smooth_start_is_at_rest_on_the_circle() -> None:
    circ = Circle([0.5, 0.2], 0.15, 2.0, phase=0.3, ramp_time=1.0)
    start = circ.sample(0.0)
    np.testing.assert_allclose(start.x, [0.5 + 0.15 * math.cos(0.3), 0.2 + 0.15 * math.sin(0.3)])
    np.testing.assert_allclose(start.xd, 0.0, atol=1e-15)
    np.testing.assert_allclose(start.xdd, 0.0, atol=1e-15)
    # after the ramp the angle lags the unramped one by ω T_r / 2
    unramped = Circle([0.5, 0.2], 0.15, 2.0, phase=0.3 - math.pi * 1.0 / 2.0)
    np.testing.assert_allclose(circ.sample(2.7).x, unramped.sample(2.7).x, atol=1e-14)


def test_circle_planes_in_two_and_three_dimensions() -> None:
    ref = Circle([0.0, 0.0, 1.0], 0.2, 1.0, plane="xz", phase=math.pi / 2).sample(0.0)
    np.testing.assert_allclose(ref.x, [0.0, 0.0, 1.2], atol=1e-15)
    assert Circle([0.0, 0.0], 1.0, 1.0).dim == 2


# --------------------------------------------------------------------------- waypoints


def test_waypoints_pass_through_points() -> None:
    wp = _waypoints()
    for p, t in zip(wp.points, wp.times, strict=True):
        np.testing.assert_allclose(wp.sample(t).x, p, atol=1e-12)
    assert wp.duration == 3.5
    # interior waypoints are passed without stopping
    assert np.linalg.norm(wp.sample(wp.times[2]).xd) > 1e-3


def test_two_waypoints_are_the_min_jerk_line() -> None:
    a, b = [0.0, 1.0], [2.0, -1.0]
    wp, line = Waypoints([a, b], [0.0, 1.5]), MinJerk(a, b, 1.5)
    t = np.linspace(0.0, 1.5, 31)
    for u, v in zip(wp.sample_many(t), line.sample_many(t), strict=True):
        np.testing.assert_allclose(u, v, atol=1e-12)


# --------------------------------------------------------------------------- paper path


def _jacobian_det(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """det of eq. (7) evaluated from the joint angles (not from the closed form)."""
    q1, q2 = q[..., 0], q[..., 1]
    s1, s12, c1, c12 = np.sin(q1), np.sin(q1 + q2), np.cos(q1), np.cos(q1 + q2)
    return (-l1 * s1 - l2 * s12) * (l2 * c12) - (-l2 * s12) * (l1 * c1 + l2 * c12)


def _fk(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    q1, q2 = q[..., 0], q[..., 1]
    return np.stack(
        [l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2)], -1
    )


@pytest.mark.parametrize("l2", L2_READINGS)
def test_paper_path_reachable_with_margin(l2: float) -> None:
    l1 = 1.0
    path = paper_two_link(l1, l2)
    assert path.dim == 2 and path.duration == 5.0
    r = np.linalg.norm(path.sample_many(np.linspace(0, 5, 2001)).x, axis=1)
    assert r.max() <= (l1 + l2) - 0.04  # outer edge, where det J → 0 (stretched arm)
    assert r.min() >= abs(l1 - l2) + 0.5  # inner edge (folded arm)


@pytest.mark.parametrize("l2", L2_READINGS)
@pytest.mark.parametrize("elbow", ["down", "up"])
def test_paper_path_det_j_bounded_away_from_zero_and_lowest_at_start(l2: float, elbow) -> None:
    l1 = 1.0
    path = paper_two_link(l1, l2)
    t = np.linspace(0.0, 5.0, 1001)
    xs = path.sample_many(t).x
    q = np.array([two_link_ik(x, l1, l2, elbow) for x in xs])
    np.testing.assert_allclose(_fk(q, l1, l2), xs, atol=1e-12)
    det = _jacobian_det(q, l1, l2)
    sign = 1.0 if elbow == "down" else -1.0
    np.testing.assert_allclose(det, path.det_j(t, elbow), atol=1e-10)
    d = sign * det
    assert d.min() >= 0.5 * l1 * l2 - 1e-9  # = l1 l2 sin 30°, never near 0
    assert d.argmin() == 0 and np.all(d[1:] > d[0])  # lowest at the start
    np.testing.assert_allclose(d[0], 0.5 * l1 * l2, rtol=1e-12)
    np.testing.assert_allclose(d[-1], l1 * l2, rtol=1e-12)  # q2 = 90° at the end


@pytest.mark.parametrize("l2", L2_READINGS)
def test_paper_start_configuration_is_on_the_path_at_rest(l2: float) -> None:
    path = paper_two_link(1.0, l2)
    start = path.sample(0.0)
    np.testing.assert_allclose(start.xd, 0.0, atol=1e-15)
    np.testing.assert_allclose(start.xdd, 0.0, atol=1e-15)
    for elbow, sign in (("down", 1.0), ("up", -1.0)):
        q0 = paper_two_link_start_q(1.0, l2, elbow)
        np.testing.assert_allclose(q0, path.start_q(elbow))
        np.testing.assert_allclose(_fk(q0, 1.0, l2), start.x, atol=1e-13)
        assert q0[1] == pytest.approx(sign * math.pi / 6)


def test_paper_start_configuration_on_the_pinocchio_arm() -> None:
    """Same conventions as ts.Arm.two_link: FK of start_q is x(0), det J > 0 elbow down."""
    for l2 in L2_READINGS:
        arm = ts.Arm.two_link(l1=1.0, l2=l2)
        path = paper_two_link(1.0, l2)
        q0 = path.start_q("down")
        np.testing.assert_allclose(arm.task_position(q0), path.sample(0.0).x, atol=1e-12)
        det = np.linalg.det(arm.jacobian(q0))
        np.testing.assert_allclose(det, path.det_j([0.0])[0], rtol=1e-9)


def test_paper_path_options() -> None:
    path = paper_two_link(1.0, 0.5, 3.0, start_elbow=0.4, end_elbow=2.0, theta_sweep=-1.0)
    d = path.det_j(np.linspace(0, 3, 301))
    assert d.argmin() == 0 and d[0] == pytest.approx(0.5 * math.sin(0.4))
    assert path.sample(3.0).x @ [1.0, 0.0] > 0 > path.sample(3.0).x[1]  # turned clockwise


# --------------------------------------------------------------------------- as_trajectory, errors


def test_as_trajectory_arrays_become_fixed_targets() -> None:
    traj = as_trajectory([0.4, 0.2], 2)
    assert isinstance(traj, Fixed) and traj.duration is None
    ref = traj.sample(12.0)
    np.testing.assert_array_equal(ref.x, [0.4, 0.2])
    np.testing.assert_array_equal(ref.xd, 0.0)
    np.testing.assert_array_equal(ref.xdd, 0.0)
    with pytest.raises(ValueError):
        ref.x[0] = 1.0  # read-only: the target cannot be altered through a sample
    circ = Circle([0, 0], 1.0, 1.0)
    assert as_trajectory(circ, 2) is circ
    assert ts.Reference is ts.trajectories.Reference
    assert ts.Trajectory is ts.trajectories.Trajectory


def test_as_trajectory_errors() -> None:
    with pytest.raises(DimensionError, match=r"shape \(2,\)"):
        as_trajectory([0.1, 0.2, 0.3], 2)
    with pytest.raises(NonFiniteError, match="NaN"):
        as_trajectory([0.1, float("nan")], 2)
    with pytest.raises(TrajectoryError, match="dim 3 but the task has 2 rows"):
        as_trajectory(MinJerk([0, 0, 0], [1, 1, 1], 1.0), 2)
    with pytest.raises(TrajectoryError, match="subclass"):
        as_trajectory(lambda t: t, 2)
    with pytest.raises(DimensionError, match="array of numbers"):
        as_trajectory("home", 2)


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: MinJerk([0, 0], [1, 1], -1.0), TrajectoryError, "duration"),
        (lambda: MinJerk([0, 0], [1, 1], 0.0), TrajectoryError, "duration"),
        (lambda: MinJerk([0, 0], [1, 1, 1], 1.0), DimensionError, "end"),
        (lambda: MinJerk([0, np.nan], [1, 1], 1.0), NonFiniteError, "start"),
        (lambda: Circle([0, 0], -0.1, 1.0), TrajectoryError, "radius"),
        (lambda: Circle([0, 0], 0.1, -1.0), TrajectoryError, "period"),
        (lambda: Circle([0, 0], 0.1, 1.0, ramp_time=-1), TrajectoryError, "ramp_time"),
        (lambda: Circle([0, 0], 0.1, 1.0, normal=[0, 0, 1]), DimensionError, "normal"),
        (lambda: Circle([0, 0, 0], 0.1, 1.0, normal=[0, 0, 0]), TrajectoryError, "non-zero"),
        (lambda: Circle([0, 0, 0], 0.1, 1.0, plane="ab"), TrajectoryError, "plane"),
        (lambda: Circle([0, 0], 0.1, 1.0, plane="xz"), DimensionError, "dim >= 3"),
        (lambda: Circle([0, 0, 0], 0.1, 1.0, dim=2), DimensionError, "center"),
        (lambda: Waypoints([[0, 0], [1, 1], [2, 2]], [0, 1, 1]), TrajectoryError, "strictly"),
        (lambda: Waypoints([[0, 0], [1, 1], [2, 2]], [0, 2, 1]), TrajectoryError, "strictly"),
        (lambda: Waypoints([[0, 0], [1, 1]], [0, 1, 2]), DimensionError, "one time per point"),
        (lambda: Waypoints([[0, 0]], [0]), TrajectoryError, "at least 2"),
        (lambda: Waypoints([[0, 0], [1, 1]], [-1, 1]), TrajectoryError, ">= 0"),
        (lambda: Waypoints([[0, 0], [1, np.inf]], [0, 1]), NonFiniteError, "points"),
        (lambda: paper_two_link(duration=-5.0), TrajectoryError, "duration"),
        (lambda: paper_two_link(l2=0.0), TrajectoryError, "l2"),
        (lambda: paper_two_link(end_elbow=3.0), TrajectoryError, "det J is lowest"),
        (lambda: two_link_ik([3.0, 0.0], 1.0, 0.5), TrajectoryError, "outside the reachable"),
        (lambda: two_link_ik([1.0, 0.0], 1.0, 0.5, "left"), TrajectoryError, "elbow"),
        (lambda: Fixed([0.0, 1.0]).sample(float("nan")), TrajectoryError, "finite"),
        (lambda: MinJerk([0], [1], 1.0).sample_many([0.0, np.nan]), TrajectoryError, "finite"),
    ],
)
def test_bad_parameters_raise_clear_errors(build, error, match) -> None:
    with pytest.raises(error, match=match):
        build()
