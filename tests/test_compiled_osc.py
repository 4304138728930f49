"""The compiled loop's operational-space control and adaptive DLS equal the Python loop.

OSC (``mapping="osc"``: ``τ = Jᵀ Λ (ẍ_d + PID(e) − J̇ q̇) + C q̇ + g``, the joint damping in
the dynamically consistent null space) on position, pose and other task-row selections,
torque and PMDC plants, with and without limits, gravity and the Coriolis term; DLS with
the manipulability and the σ_min damping rules. Every series, the limit activity, the
metadata and the controller's state after the run are compared with the Python loop's to
1e-12 (helpers of ``tests/test_compiled.py``). The cases the compiled loop still does not
compute fall back to the Python loop with the reason in ``Result.meta["loop"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _arm,
    _assert_equal,
    _both,
    _close,
    _current_reference,
    needs_ext,
)
from test_compiled_pose import PANDA_Q0 as PANDA_POSE_Q0
from test_compiled_pose import UR5_Q0, _pose_move, _suggested, _task_arm

import taskspace as ts
from taskspace.limits import JointLimits
from taskspace.trajectories import MinJerk, paper_two_link, paper_two_link_start_q

pytestmark = pytest.mark.filterwarnings("ignore::taskspace.LimitWarning")  # runs without limits
POSE = (0, 1, 2, 3, 4, 5)
PANDA_Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
TWO_LINK_Q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])


def _panda(mapping: Any, pid: ts.PID, **ctrl_kw: Any) -> Any:
    """The Panda on a 60 mm minimum-jerk move; ``mapping``: a name or a factory."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("panda")
        x0 = arm.task_position(PANDA_Q0)
        traj = MinJerk(x0, x0 + np.array([0.05, -0.04, 0.03]), 0.2)
        m = mapping() if callable(mapping) else mapping
        return ts.Plant(arm), ts.TaskSpaceController(arm, pid, m, **ctrl_kw), traj

    return make


def _two_link(mapping: Any, pid: ts.PID, motors: bool = False, **ctrl_kw: Any) -> Any:
    """The two-link arm on the paper's path; ``mapping``: a name or a factory."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("two_link")
        plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * 2 if motors else None)
        m = mapping() if callable(mapping) else mapping
        ctrl = ts.TaskSpaceController(arm, pid, m, **ctrl_kw)
        return plant, ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


# ---------------------------------------------------------------------------- OSC


@needs_ext
@pytest.mark.parametrize(
    ("gravity", "coriolis", "limits", "damping"),
    [
        (True, True, True, 2.0),
        (True, False, True, 2.0),
        (True, True, False, 0.0),
        (False, True, True, 0.0),
        (False, True, False, 2.0),
        (False, False, False, 2.0),
    ],
)
def test_osc_panda_position_task_equals_python_loop(
    gravity: bool, coriolis: bool, limits: bool, damping: float
) -> None:
    """7 joints (Λ 3×3, the damping projected), URDF damping in the model's C q̇ term.

    Without gravity compensation and joint damping the arm sags into its joint-speed brake.
    """
    make = _panda(
        lambda: ts.OperationalSpace(coriolis=coriolis),
        ts.PID(400.0, 100.0, 40.0),
        gravity=gravity,
        limits=limits,
        joint_damping=damping,
    )
    fast, slow = _both(make, 0.25 if gravity else 0.15, q0=PANDA_Q0)  # unheld, it falls
    _assert_equal(fast, slow)
    if gravity:  # it tracks (not a trivial run)
        assert float(np.max(np.abs(fast.error[-20:]))) < 2e-3
    elif limits:
        assert np.any(fast.limit_activity)  # the brake acted


@needs_ext
def test_osc_two_link_torque_plant_equals_python_loop() -> None:
    """A square J: Λ = J⁻ᵀ M J⁻¹ up to the damping, which is off here."""
    make = _two_link("osc", ts.PID(400.0, 200.0, 40.0), joint_damping=0.3)
    fast, slow = _both(make, 0.3, q0=TWO_LINK_Q0)
    _assert_equal(fast, slow)
    assert float(np.max(np.abs(fast.error[-50:]))) < 0.05


@needs_ext
@pytest.mark.parametrize("anti_windup", ["conditional", "back_calculation"])
def test_osc_pmdc_plant_with_saturated_voltages_equals_python_loop(anti_windup: str) -> None:
    """PMDC motors on their ±40 V rail: anti-windup, Δτ mapped back as J M⁻¹ Δτ."""
    pid = ts.PID(2000.0, 10000.0, 100.0, anti_windup=anti_windup)  # type: ignore[arg-type]
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.3])
    fast, slow = _both(_two_link("osc", pid, motors=True, limits=False), 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(np.abs(fast.voltage) >= 40.0 * (1 - 1e-12))  # the rail was hit


@needs_ext
def test_osc_effort_clip_with_back_calculation_equals_python_loop() -> None:
    """A low effort limit clips the OSC torque; the deficit J M⁻¹ Δτ feeds the integral."""
    arm = _arm("two_link")
    base = JointLimits.from_arm(arm)
    low = JointLimits(base.lower, base.upper, base.velocity, np.array([30.0, 8.0]), base.names)
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.2])
    pid = ts.PID(900.0, 300.0, 60.0, anti_windup="back_calculation")
    fast, slow = _both(_two_link("osc", pid, limits=low), 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(fast.limit_activity == 1)  # EFFORT acted


@needs_ext
def test_osc_with_sensor_models_and_rk4_equals_python_loop() -> None:
    """Quantised encoders, a noisy camera with dropouts (model FK then), RK4 substeps."""
    runs = []
    for loop in ("compiled", "python"):
        plant, ctrl, traj = _panda("osc", ts.PID(400.0, 100.0, 40.0), joint_damping=2.0)()
        sensors = ts.Sensors(1e-4, camera_noise=1e-4, camera_dropout=0.1, seed=3)
        res = ts.simulate(
            plant, ctrl, traj, 0.1, q0=PANDA_Q0, sensors=sensors, integrator="rk4", loop=loop
        )
        runs.append(res)
    _assert_equal(*runs)
    assert np.isnan(runs[0].x_measured).any()  # a dropout happened


@needs_ext
def test_osc_controller_state_after_the_run_equals_python_loop() -> None:
    """PID state, the task dynamics M, M⁻¹Jᵀ, Λ and the diagnostics, as Python leaves them."""
    runs = []
    for loop in ("compiled", "python"):
        plant, ctrl, traj = _panda("osc", ts.PID(400.0, 100.0, 40.0), joint_damping=2.0)()
        res = ts.simulate(plant, ctrl, traj, 0.1, q0=PANDA_Q0, loop=loop)
        assert res.meta["loop"]["kind"] == loop
        runs.append(ctrl)
    fast, slow = runs
    for name in ("error", "error_rate", "integral"):
        _close(name, getattr(fast.pid, name), getattr(slow.pid, name))
    assert fast._dyn is not None and slow._dyn is not None
    for name in ("M", "MinvJt", "Lam"):
        _close(name, getattr(fast._dyn, name), getattr(slow._dyn, name))
    for key in ("torque", "det_j", "manipulability"):
        _close(key, fast.last_info[key], slow.last_info[key])
    assert fast.last_info["saturated"] == slow.last_info["saturated"]


# ---------------------------------------------------------------------------- OSC, pose


def _ur5_osc(
    task: tuple[int, ...], motors: bool = False, pid: ts.PID | None = None, **kw: Any
) -> Any:
    """The UR5 on a 3 cm move and a 0.15 rad turn (the task rows ``task``)."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _task_arm("ur5", task)
        m = [ts.DCMotor.paper_default()] * 6 if motors else None
        gains = pid if pid is not None else _suggested("osc", arm)
        ctrl = ts.TaskSpaceController(arm, gains, "osc", **kw)
        return ts.Plant(arm, motors=m), ctrl, _pose_move(arm, UR5_Q0, 0.2)

    return make


@needs_ext
@pytest.mark.parametrize("limits", [True, False])
def test_osc_ur5_pose_task_equals_python_loop(limits: bool) -> None:
    """Λ 6×6 on the Jacobi-scaled J M⁻¹ Jᵀ, J̇q̇ with its angular rows, log₃ error."""
    fast, slow = _both(_ur5_osc(POSE, limits=limits, joint_damping=0.5), 0.3, q0=UR5_Q0)
    _assert_equal(fast, slow)
    assert np.abs(fast.x[:, 3:] - fast.x[0, 3:]).max() > 0.05  # the orientation moved
    assert float(np.max(np.abs(fast.error[-20:]))) < 0.02  # and it tracks


@needs_ext
@pytest.mark.parametrize("task", [(3, 4, 5), (5, 0, 1, 2), (0, 2, 4)])
def test_osc_task_row_selections_equal_python_loop(task: tuple[int, ...]) -> None:
    """Orientation only, position and yaw (unordered), non-contiguous rows."""
    make = _ur5_osc(task, pid=ts.PID(400.0, 100.0, 40.0), joint_damping=0.5)
    fast, slow = _both(make, 0.25, q0=UR5_Q0)
    _assert_equal(fast, slow)
    assert np.abs(fast.x - fast.x_des).max() > 1e-4  # a move, not a rest


@needs_ext
def test_osc_ur5_pose_pmdc_plant_with_back_calculation_equals_python_loop() -> None:
    pid = ts.PID(3000.0, 2000.0, 150.0, anti_windup="back_calculation")
    q0 = UR5_Q0 + np.array([0.08, -0.08, 0.08, 0.08, -0.08, 0.08])  # off the path: a pull
    fast, slow = _both(_ur5_osc(POSE, motors=True, pid=pid, limits=False), 0.25, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(np.abs(fast.voltage) >= 40.0 * (1 - 1e-12))  # the rail was hit


@needs_ext
def test_osc_redundant_panda_pose_task_equals_python_loop() -> None:
    """Seven joints, six rows: the joint damping acts in the dynamic null space."""
    arm = _task_arm("panda", POSE)

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(arm, _suggested("osc", arm), "osc", joint_damping=2.0)
        return ts.Plant(arm), ctrl, _pose_move(arm, PANDA_POSE_Q0, 0.2)

    fast, slow = _both(make, 0.25, q0=PANDA_POSE_Q0)
    _assert_equal(fast, slow)


# ---------------------------------------------------------------------------- adaptive DLS


def _sigma_min(arm: ts.Arm, q: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.svd(arm.jacobian(qk), compute_uv=False)[-1] for qk in q])


@needs_ext
@pytest.mark.parametrize(
    ("name", "rule", "threshold"),
    [
        ("two_link", "manipulability", 0.25),
        ("two_link", "sigma", 0.165),
        ("panda", "manipulability", 0.121),
        ("panda", "sigma", 0.2515),
    ],
)
def test_adaptive_dls_equals_python_loop(name: str, rule: str, threshold: float) -> None:
    """λ grows below the threshold and is zero above it: the run crosses it both ways."""
    mapping = lambda: ts.DampedLeastSquares(damping=0.2, adaptive=rule, threshold=threshold)  # noqa: E731
    if name == "two_link":
        make, q0 = _two_link(mapping, ts.PID(400.0, 200.0, 40.0), joint_damping=0.3), TWO_LINK_Q0
    else:
        make, q0 = _panda(mapping, ts.PID(300.0, 50.0, 30.0), joint_damping=2.0), PANDA_Q0
    fast, slow = _both(make, 0.3, q0=q0)
    _assert_equal(fast, slow)
    measure = fast.manipulability if rule == "manipulability" else _sigma_min(_arm(name), fast.q)
    assert measure.min() < threshold < measure.max()  # both branches of the rule ran


@needs_ext
def test_adaptive_dls_last_damping_equals_python_loop() -> None:
    runs = []
    for loop in ("compiled", "python"):
        make = _two_link(
            lambda: ts.DampedLeastSquares(damping=0.2, adaptive="sigma", threshold=0.2),
            ts.PID(400.0, 200.0, 40.0),
        )
        plant, ctrl, traj = make()
        ts.simulate(plant, ctrl, traj, 0.1, q0=TWO_LINK_Q0, loop=loop)
        runs.append(ctrl.mapping)
    fast, slow = runs
    assert isinstance(fast, ts.DampedLeastSquares) and isinstance(slow, ts.DampedLeastSquares)
    assert 0.0 < slow.last_damping < 0.2
    assert fast.last_damping == pytest.approx(slow.last_damping, rel=1e-12)


# ---------------------------------------------------------------------------- fallbacks


@needs_ext
def test_osc_with_a_null_space_posture_equals_python_loop() -> None:
    """The posture (dynamic projector, the OSC's own Λ) is compiled too (posture.hpp)."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("panda")
        posture = ts.Posture(PANDA_Q0 + 0.1, 10.0, 2.0)
        ctrl = ts.TaskSpaceController(arm, ts.PID(100.0, 0.0, 20.0), "osc", nullspace=posture)
        return ts.Plant(arm), ctrl, arm.task_position(PANDA_Q0)

    fast, slow = _both(make, 0.05, q0=PANDA_Q0)
    _assert_equal(fast, slow)


@needs_ext
def test_a_near_singular_dls_gram_matrix_hands_over_to_python() -> None:
    """A stretched two-link arm with λ = 1e-9: Python may take least squares; C++ hands over."""
    arm = _arm("two_link")
    q0 = np.array([0.0, 1e-9])
    ctrl = ts.TaskSpaceController(arm, ts.PID(50.0, 0.0, 5.0), ts.DampedLeastSquares(1e-9))
    target = arm.task_position(np.array([0.3, 0.6]))
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.02, q0=q0)
    assert res.meta["loop"]["kind"] == "python"
    assert "Gram matrix is (near) singular; rerun by the Python loop" in res.meta["loop"]["reason"]
    ctrl = ts.TaskSpaceController(arm, ts.PID(50.0, 0.0, 5.0), ts.DampedLeastSquares(1e-9))
    ref = ts.simulate(ts.Plant(arm), ctrl, target, 0.02, q0=q0, loop="python")
    _close("q", res.q, ref.q)
