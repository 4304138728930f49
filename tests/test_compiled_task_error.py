"""The logged task error ``x_des ⊖ x`` of a compiled run, computed in C++, is the Python loop's.

For a task with orientation rows the compiled loop returns ``Result.error`` itself
(``ext/src/pose.hpp``, the kernel of :meth:`~taskspace.tasks.TaskRows.difference`):
``log₃(R_d Rᵀ)`` on the three angular rows of a pose (in axis order x, y, z, wherever
they sit in the task vector), the difference wrapped to (−π, π] on fewer angular rows, a
subtraction on the position rows. A position-only task keeps Python's vectorized
``x_des − x``. Each kind of row set is checked against the Python loop to 1e-12, against
an independent numpy rotation-vector formula, and, for a known rotation offset, against
the known answer. :meth:`TaskRows.differences` (the Python loop's series kernel) is
checked to give :meth:`TaskRows.difference` row by row, bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
import taskspace.compiled as compiled
import taskspace.simulate_log as simulate_log
from taskspace.tasks import TaskRows
from taskspace.trajectories import Fixed, MinJerk
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _assert_equal,
    _close,
    _current_reference,
    needs_ext,
)
from tests.test_compiled_pose import UR5_Q0, _task_arm

TASKS = [
    (0, 1, 2, 3, 4, 5),  # the 6-D pose
    (3, 4, 5),  # orientation only
    (4, 0, 5, 1, 3, 2),  # all six rows, the angular ones not contiguous nor in axis order
    (0, 2, 4),  # non-contiguous: two position rows and one angular row (wrapped)
    (5, 0, 1, 2),  # position and one angular row, unordered
    (3, 5),  # two angular rows only (wrapped)
    (0, 1, 2),  # position only (Python's x_des - x)
    (0, 2),  # non-contiguous position rows only
]


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rotation(w: np.ndarray) -> np.ndarray:
    """Rodrigues' ``exp(ŵ)`` (numpy, independent of Pinocchio)."""
    theta = float(np.linalg.norm(w))
    if theta == 0.0:
        return np.eye(3)
    K = _skew(w / theta)
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """``θ u`` of R (well conditioned for 0 ≤ θ < π − 0.1: ``θ = atan2(|v|/2, (tr R − 1)/2)``)."""
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(v))
    if s == 0.0:
        return np.zeros(3)
    return np.arctan2(0.5 * s, 0.5 * (np.trace(R) - 1.0)) * v / s


def _independent_error(rows: tuple[int, ...], x_des: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x_des ⊖ x`` from the definitions, sample by sample."""
    r = np.array(rows)
    e = x_des - x
    angular = np.flatnonzero(r >= 3)
    if angular.size == 3:
        order = angular[np.argsort(r[angular])]  # the rows of axes x, y, z
        for k in range(len(x)):
            Rd, R = _rotation(x_des[k, order]), _rotation(x[k, order])
            e[k, order] = _rotation_vector(Rd @ R.T)
    else:
        e[:, angular] = np.mod(e[:, angular] + np.pi, 2 * np.pi) - np.pi
    return e


def _move(arm: ts.Arm) -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        x0 = arm.task_position(UR5_Q0)
        traj = MinJerk(x0, x0 + 0.03, 0.15, orientation=False)
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=1.0)
        return ts.Plant(arm), ctrl, traj

    return make


def _no_python_errors(*args: Any) -> np.ndarray:
    raise AssertionError("the compiled run should have logged the task error itself")


def _compiled_run(make: Any, duration: float, has_angular: bool) -> tuple[ts.Result, list[bool]]:
    """The compiled run; whether its output carried the error (Python's is barred if so)."""
    carried: list[bool] = []
    fill = compiled._fill_log

    def spy(run: Any, out: dict[str, Any], refs: dict[str, Any], n_steps: int) -> None:
        carried.append("task_error" in out)
        fill(run, out, refs, n_steps)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(compiled, "_fill_log", spy)
        if has_angular:
            patch.setattr(simulate_log, "_task_errors", _no_python_errors)
        plant, ctrl, traj = make()
        fast = ts.simulate(plant, ctrl, traj, duration, q0=UR5_Q0, loop="compiled")
    return fast, carried


@needs_ext
@pytest.mark.parametrize("task", TASKS)
def test_compiled_task_error_equals_python_loop(
    task: tuple[int, ...],
) -> None:
    arm = _task_arm("ur5", task)
    make = _move(arm)
    plant, ctrl, traj = make()
    slow = ts.simulate(plant, ctrl, traj, 0.2, q0=UR5_Q0, loop="python")
    fast, carried = _compiled_run(make, 0.2, arm.rows.has_angular)
    assert carried == [arm.rows.has_angular]  # C++ logs it exactly when it needs log₃ or a wrap
    _assert_equal(fast, slow)
    _close("error", fast.error, slow.error)
    if not arm.rows.has_angular:
        np.testing.assert_array_equal(fast.error, fast.x_des - fast.x)
    indep = _independent_error(task, fast.x_des, fast.x)
    np.testing.assert_allclose(fast.error, indep, rtol=0.0, atol=1e-12)
    assert np.abs(fast.error).max() > 1e-3  # a move: the error is not trivially zero


def _offset_target(arm: ts.Arm, dp: np.ndarray, w: np.ndarray) -> np.ndarray:
    """x(q0) moved by dp and turned by the world-frame rotation exp₃(w): R_d = exp₃(w) R₀."""
    x = arm.task_position(UR5_Q0).copy()
    rows = arm.task_rows.tolist()
    R0 = pin.exp3(x[[rows.index(3), rows.index(4), rows.index(5)]])
    w_d = pin.log3(pin.exp3(w) @ R0)
    for j, r in enumerate(rows):
        x[j] = x[j] + dp[r] if r < 3 else w_d[r - 3]
    return x


@needs_ext
@pytest.mark.parametrize("task", [(0, 1, 2, 3, 4, 5), (3, 4, 5), (4, 0, 5, 1, 3, 2)])
def test_a_known_rotation_offset_gives_its_rotation_vector(
    task: tuple[int, ...],
) -> None:
    """Target R_d = exp₃(w) R(q0): the first logged error is w (world frame), not Rᵀ w."""
    arm = _task_arm("ur5", task)
    dp, w = np.array([0.02, -0.01, 0.03]), np.array([0.12, -0.25, 0.18])
    target = _offset_target(arm, dp, w)

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=1.0)
        return ts.Plant(arm), ctrl, Fixed(target)

    fast, carried = _compiled_run(make, 0.05, True)
    assert carried == [True]
    want = np.array([dp[r] if r < 3 else w[r - 3] for r in task])
    np.testing.assert_allclose(fast.error[0], want, rtol=0.0, atol=1e-12)
    R0 = pin.exp3(arm.task_position(UR5_Q0)[[task.index(3), task.index(4), task.index(5)]])
    body = R0.T @ w  # the body-frame vector log₃(Rᵀ R_d): a wrong convention
    assert np.abs(body - w).max() > 0.05
    plant, ctrl, traj = make()
    slow = ts.simulate(plant, ctrl, traj, 0.05, q0=UR5_Q0, loop="python")
    _assert_equal(fast, slow)


@needs_ext
def test_one_angular_row_wraps_a_full_turn() -> None:
    """A target 2π − 0.2 rad ahead on the one angular row: the logged error is −0.2 rad."""
    task = (0, 1, 2, 5)
    arm = _task_arm("ur5", task)
    target = arm.task_position(UR5_Q0).copy()
    target[3] += 2 * np.pi - 0.2

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=1.0)
        return ts.Plant(arm), ctrl, Fixed(target)

    fast, carried = _compiled_run(make, 0.05, True)
    assert carried == [True]
    np.testing.assert_allclose(fast.error[0], [0.0, 0.0, 0.0, -0.2], rtol=0.0, atol=1e-12)
    assert np.all(np.abs(fast.error[:, 3]) <= np.pi)
    plant, ctrl, traj = make()
    slow = ts.simulate(plant, ctrl, traj, 0.05, q0=UR5_Q0, loop="python")
    _assert_equal(fast, slow)


@pytest.mark.parametrize("task", [*TASKS, (1,), (3,), (2, 5, 3, 1, 4)])
def test_series_difference_is_the_row_difference_bit_for_bit(task: tuple[int, ...]) -> None:
    """TaskRows.differences (the Python loop's logged error) = difference per row, exactly."""
    rows = TaskRows(task)
    rng = np.random.default_rng(len(task))
    xa, xb = rng.normal(0.0, 1.5, (2, 300, len(task)))
    want = np.array([rows.difference(a, b) for a, b in zip(xa, xb, strict=True)])
    got = rows.differences(xa, xb)
    np.testing.assert_array_equal(got, want)
    assert rows.differences(xa[:0], xb[:0]).shape == (0, len(task))


@needs_ext
def test_a_handed_over_pose_run_logs_the_python_loops_error() -> None:
    """A pose run the compiled loop hands over keeps no C++ error: the Python loop logs it."""
    arm = _task_arm("ur5", (0, 1, 2, 3, 4, 5))
    runs = []
    for loop in ("auto", "python"):
        mapping = ts.Inverse(max_condition=5.0, fallback=ts.Transpose())  # cond J(q0) ≈ 8
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), mapping)
        traj = MinJerk(arm.task_position(UR5_Q0), arm.task_position(UR5_Q0) + 0.03, 0.1)
        runs.append(ts.simulate(ts.Plant(arm), ctrl, traj, 0.1, q0=UR5_Q0, loop=loop))
    fast, slow = runs
    assert "max_condition; rerun by the Python loop" in fast.meta["loop"]["reason"]
    np.testing.assert_array_equal(fast.error, slow.error)
    np.testing.assert_array_equal(slow.error, simulate_log._task_errors(arm, slow.x_des, slow.x))
