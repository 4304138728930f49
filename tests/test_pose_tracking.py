"""Closed-loop pose tracking on the UR5 with geodesic references."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts

Q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.5708, 0.0])  # the preset start: tool |θ| ≈ 3.09 rad


@pytest.fixture(scope="module")
def ur5() -> ts.Arm:
    return ts.Arm.from_example("ur5", ee="tool0", task="pose")


def _turn(arm: ts.Arm, axis_tool: list[float], angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Start pose and the pose turned by ``angle`` about a tool-frame axis, as 6-vectors."""
    M = arm.frame_placement(Q0)
    a = np.asarray(axis_tool, dtype=float)
    R1 = M.rotation @ pin.exp3(angle * a / np.linalg.norm(a))
    return arm.task_position(Q0), np.concatenate([M.translation, pin.log3(R1)])


def _peak_orientation_error_deg(arm: ts.Arm, traj: ts.Trajectory, mapping: str) -> float:
    pid = ts.gains.suggest(arm, mapping, dt=1e-3)
    ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping)
    assert traj.duration is not None
    res = ts.simulate(ts.Plant(arm), ctrl, traj, duration=traj.duration + 0.3, dt=1e-3, q0=Q0)
    return float(np.degrees(np.linalg.norm(res.error[:, 3:], axis=1).max()))


@pytest.mark.parametrize("mapping", ["dls", "transpose"])
def test_ur5_wrist_turn_tracks_on_the_geodesic(ur5: ts.Arm, mapping: str) -> None:
    """0.6 rad about the tool z axis in 2 s from |θ| ≈ π: < 0.2° peak (issue: 7.6° / 4.7°)."""
    x0, x1 = _turn(ur5, [0.0, 0.0, 1.0], 0.6)
    peak = _peak_orientation_error_deg(ur5, ts.trajectories.MinJerk(x0, x1, 2.0), mapping)
    assert peak < 0.2


def test_ur5_wrist_turn_with_rotation_vector_rates_does_not_track(ur5: ts.Arm) -> None:
    """The old reference (d θ/dt handed over as ω) misses by degrees: the test above can fail."""
    x0, x1 = _turn(ur5, [0.0, 0.0, 1.0], 0.6)
    linear = ts.trajectories.MinJerk(x0, x1, 2.0, orientation=False)
    assert _peak_orientation_error_deg(ur5, linear, "dls") > 2.0


@pytest.mark.slow
@pytest.mark.parametrize("mapping", ["dls", "transpose"])
def test_ur5_170_degree_turn_about_a_skew_axis(ur5: ts.Arm, mapping: str) -> None:
    x0, x1 = _turn(ur5, [1.0, -1.0, 2.0], math.radians(170))
    peak = _peak_orientation_error_deg(ur5, ts.trajectories.MinJerk(x0, x1, 6.0), mapping)
    assert peak < 0.2
