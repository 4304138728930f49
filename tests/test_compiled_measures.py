"""The Jacobian measures of a compiled run: ``det J``, manipulability and condition number.

The compiled loop computes them per sample in C++ (``ext/src/measures.hpp``) from the true
arm's task Jacobian; the Python loop per block in numpy (``_TaskKinematics._reduce``).
Both are checked against each other (every series and the metadata, helpers of
``tests/test_compiled.py``) and against values computed here independently: the two-link
arm's closed forms (det J = l₁ l₂ sin q₂) and, for any shape of J, the singular values of
``arm.jacobian(q)`` (manipulability = ∏σ for m ≤ nv, 0 for m > nv; κ = σ_max/σ_min).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace._run_report import CONDITION_TIE
from taskspace.trajectories import MinJerk, paper_two_link, paper_two_link_start_q
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _assert_equal,
    _both,
    _close,
    _current_reference,
    _same_condition,
    needs_ext,
)
from tests.test_compiled_pose import UR5_Q0, _pose_move

L1, L2 = 1.0, 0.5  # ts.Arm.two_link() defaults
_ARMS: dict[str, ts.Arm] = {}


def _arm(name: str) -> ts.Arm:
    """The arms of the shapes of J tested here (m x nv)."""
    if name not in _ARMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ts.ControlWarning)  # m > nv: said once, here
            _ARMS[name] = {
                "two_link": lambda: ts.Arm.two_link(),  # 2 x 2
                "two_link_x": lambda: ts.Arm.two_link().copy(task=[0]),  # 1 x 2
                "two_link_xyz": lambda: ts.Arm.two_link().copy(task="position"),  # 3 x 2
                "panda": lambda: ts.Arm.from_example("panda"),  # 3 x 7
                "ur5_pose": lambda: ts.Arm.from_example("ur5", task="pose"),  # 6 x 6
                "ur5_xz_yaw": lambda: ts.Arm.from_example("ur5", task=[0, 2, 5]),  # 3 x 6
                "ur5_5_pose": lambda: ts.Arm.from_example(  # 6 x 5
                    "ur5", task="pose", lock_joints={"wrist_3_joint": 0.3}
                ),
            }[name]()
    return _ARMS[name]


def _two_link_kappa(q2: np.ndarray) -> np.ndarray:
    """σ_max/σ_min of the two-link J: the eigenvalues of J Jᵀ from its trace and det.

    tr(J Jᵀ) = ‖J‖²_F = l₁² + 2 l₂² + 2 l₁ l₂ cos q₂, det(J Jᵀ) = (l₁ l₂ sin q₂)²;
    λ_min = 2 det / (tr + √(tr² − 4 det)) (no cancellation).
    """
    tr = L1**2 + 2 * L2**2 + 2 * L1 * L2 * np.cos(q2)
    d = (L1 * L2 * np.sin(q2)) ** 2
    root = np.sqrt(tr**2 - 4 * d)
    lam_max, lam_min = (tr + root) / 2, 2 * d / (tr + root)
    return np.sqrt(lam_max / lam_min)


def _check_kappa_meta(res: ts.Result, kappa: np.ndarray) -> None:
    """``max_condition`` is the largest κ of the run, timed at a sample that has it."""
    _same_condition(res.meta["max_condition"], float(kappa.max()))
    k = round(res.meta["max_condition_time"] / res.meta["dt"])
    tie = CONDITION_TIE + 16 * np.finfo(float).eps * kappa.max() ** 2
    assert kappa[k] >= kappa.max() * (1 - tie), (k, kappa[k], kappa.max())


def _check_two_link(res: ts.Result) -> None:
    """det J = l₁ l₂ sin q₂ (eq. 13), manipulability |det J|, κ from the closed form."""
    q2 = res.q[:, 1]
    _close("det_j", res.det_j, L1 * L2 * np.sin(q2))
    _close("manipulability", res.manipulability, np.abs(L1 * L2 * np.sin(q2)))
    _check_kappa_meta(res, _two_link_kappa(q2))


def _two_link_run(mapping: str, traj: Any) -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("two_link")
        ctrl = ts.TaskSpaceController(arm, ts.PID(400.0, 0.0, 40.0), mapping, limits=False)
        return ts.Plant(arm), ctrl, traj

    return make


@needs_ext
@pytest.mark.parametrize("mapping", ["dls", "transpose"])
def test_two_link_measures_are_the_closed_forms(mapping: str) -> None:
    q0 = paper_two_link_start_q(1.0, 0.5)
    fast, slow = _both(_two_link_run(mapping, paper_two_link(1.0, 0.5, 1.0)), 1.0, q0=q0)
    _assert_equal(fast, slow)
    for res in (fast, slow):
        _check_two_link(res)
    assert np.ptp(fast.det_j) > 0.05  # the measures moved: not a constant match


@needs_ext
@pytest.mark.parametrize(("mapping", "kappa"), [("dls", 150.0), ("transpose", 1e4)])
def test_near_singular_measures_equal_python_loop_and_the_closed_forms(
    mapping: str, kappa: float
) -> None:
    """A move towards q₂ = 0.05 (J⁺'s DLS stays near it; Jᵀ overshoots through q₂ = 0).

    κ reaches the hundreds and the ten thousands: ``max_condition`` then agrees between
    the loops only to ~eps κ² (``_same_condition``), every series still to 1e-12.
    """
    arm = _arm("two_link")
    q0 = np.array([0.3, 1.2])
    traj = MinJerk(arm.task_position(q0), arm.task_position([0.3, 0.05]), 0.8)
    fast, slow = _both(_two_link_run(mapping, traj), 1.0, q0=q0)
    _assert_equal(fast, slow)
    for res in (fast, slow):
        _check_two_link(res)
    assert fast.meta["max_condition"] > kappa  # near the singularity
    assert fast.manipulability.min() < 0.1 * fast.manipulability[0]


def _svd_measures(arm: ts.Arm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """det J (square J, else NaN), manipulability and κ per sample, from an SVD of J."""
    J = np.array([arm.jacobian(qk) for qk in q])
    m, nv = J.shape[1:]
    s = np.linalg.svd(J, compute_uv=False)
    det = np.linalg.det(J) if m == nv else np.full(len(q), np.nan)
    manip = np.prod(s, axis=1) if m <= nv else np.zeros(len(q))
    return det, manip, s[:, 0] / s[:, -1]


def _shape_case(name: str) -> Any:
    """A short well-conditioned move of arm ``name`` with J⁺ (any shape of J)."""
    arm = _arm(name)
    if name.startswith("two_link"):
        q0 = np.array([0.3, 1.2])
        x0 = arm.task_position(q0)
        traj: Any = MinJerk(x0, x0 + 0.05, 0.2)
    elif name == "panda":
        q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
        x0 = arm.task_position(q0)
        traj = MinJerk(x0, x0 + np.array([0.03, -0.02, 0.02]), 0.2)
    else:
        q0 = UR5_Q0[: arm.nv].copy()
        traj = _pose_move(arm, q0, 0.2)

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        pid = ts.PID(100.0, 0.0, 20.0)
        return ts.Plant(arm), ts.TaskSpaceController(arm, pid, "pinv", limits=False), traj

    return make, q0


@needs_ext
@pytest.mark.parametrize(
    "name",
    ["two_link", "two_link_x", "two_link_xyz", "panda", "ur5_pose", "ur5_xz_yaw", "ur5_5_pose"],
)
def test_measures_of_every_shape_of_j_equal_python_loop_and_the_svd(name: str) -> None:
    """Square (det J), fewer rows than joints (also rows 0, 2, 5: not a prefix of the
    frame Jacobian's) and more (manipulability 0: rank J <= nv < m)."""
    make, q0 = _shape_case(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.ControlWarning)  # m > nv: not all rows controlled
        fast, slow = _both(make, 0.2, q0=q0)
    _assert_equal(fast, slow)
    arm = _arm(name)
    det, manip, kappa = _svd_measures(arm, slow.q)
    for res in (fast, slow):
        _close("det_j", res.det_j, det)
        _close("manipulability", res.manipulability, manip)
        _check_kappa_meta(res, kappa)
    if arm.task_dim > arm.nv:
        assert (fast.manipulability == 0.0).all()
        assert np.isnan(fast.det_j).all()
    else:
        assert fast.manipulability.min() > 1e-3  # a real, non-zero measure was compared
    assert np.abs(fast.q[-1] - fast.q[0]).max() > 1e-4  # the arm moved
