"""Null-space posture task: projector identities, no task disturbance, Panda drift."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import DimensionError, ParameterError
from taskspace.nullspace import dynamic_projector, kinematic_projector
from taskspace.osc import bias_acceleration

Q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785])


@pytest.fixture(scope="module")
def panda() -> ts.Arm:
    return ts.Arm.from_example("panda", task="position")


def _states(arm: ts.Arm, n: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    return [(Q0 + rng.uniform(-0.4, 0.4, 7), rng.uniform(-0.5, 0.5, 7)) for _ in range(n)]


def test_projectors_are_projectors_onto_the_null_space(panda: ts.Arm) -> None:
    for q, _ in _states(panda):
        J, M = panda.jacobian(q), panda.mass_matrix(q)
        Nk, Nd = kinematic_projector(J), dynamic_projector(J, M)
        for N in (Nk, Nd):
            np.testing.assert_allclose(N @ N, N, atol=1e-9)  # idempotent
            assert np.linalg.matrix_rank(N, tol=1e-8) == 7 - 3  # the 4-D self-motion
        np.testing.assert_allclose(Nk, Nk.T, atol=1e-12)
        np.testing.assert_allclose(J @ Nk, 0.0, atol=1e-12)  # J (I − J⁺J) = 0
        np.testing.assert_allclose(J @ np.linalg.solve(M, Nd), 0.0, atol=1e-10)  # J M⁻¹ N = 0
        assert np.abs(J @ np.linalg.solve(M, Nk)).max() > 1e-3  # the kinematic one is not


@pytest.mark.parametrize("mapping", ["transpose", "osc"])
def test_dynamic_posture_leaves_the_task_acceleration_unchanged(
    panda: ts.Arm, mapping: str
) -> None:
    """Same state, with and without posture: q̈ differs, ẍ = J q̈ + J̇ q̇ does not."""
    pid = ts.PID(400.0, 0.0, 40.0) if mapping == "transpose" else ts.PID(100.0, 0.0, 14.0)
    posture = ts.Posture(Q0 + 0.3, kp=30.0, kd=4.0)
    for q, v in _states(panda):
        x = panda.task_position(q)
        ref = ts.Reference(x + 0.01, np.zeros(3), np.zeros(3))
        accel = []
        for null in (None, posture):
            # limits=False: the invariant is the posture's; the limits' brake may act on q̈
            ctrl = ts.TaskSpaceController(panda, pid, mapping, nullspace=null, limits=False)
            ctrl.reset(ts.Plant(panda))
            tau = ctrl.step(ts.Measurement(0.0, q, v, x), ref, 1e-3)
            accel.append(panda.forward_dynamics(q, v, tau))
        J = panda.jacobian(q)
        assert np.linalg.norm(accel[1] - accel[0]) > 1.0  # the posture acts
        jdot_v = bias_acceleration(panda.model, panda.data, q, v, panda.ee_id)[:3]
        xdd = [J @ a + jdot_v for a in accel]
        np.testing.assert_allclose(xdd[1], xdd[0], atol=1e-8 * (1 + np.abs(xdd[0]).max()))


def test_osc_joint_damping_acts_on_the_self_motion_only(panda: ts.Arm) -> None:
    """mapping='osc': −D q̇ is projected, J M⁻¹ Δτ = 0 (no task acceleration from it)."""
    q, v = _states(panda, 1)[0]
    x = panda.task_position(q)
    ref = ts.Reference(x + 0.01, np.zeros(3), np.zeros(3))
    taus = []
    for damping in (0.0, 3.0):
        ctrl = ts.TaskSpaceController(
            panda, ts.PID(100.0, 0.0, 14.0), mapping="osc", joint_damping=damping
        )
        ctrl.reset(ts.Plant(panda))
        taus.append(ctrl.step(ts.Measurement(0.0, q, v, x), ref, 1e-3))
    d_tau = taus[1] - taus[0]
    assert np.linalg.norm(d_tau) > 0.1
    J, M = panda.jacobian(q), panda.mass_matrix(q)
    np.testing.assert_allclose(J @ np.linalg.solve(M, d_tau), 0.0, atol=1e-9)


def test_kinematic_posture_moves_no_task_coordinate(panda: ts.Arm) -> None:
    """DLS: the posture torque lies in the null space of J (statically: no task force)."""
    q, v = _states(panda, 1)[0]
    x = panda.task_position(q)
    ref = ts.Reference(x + 0.01, np.zeros(3), np.zeros(3))
    taus = []
    for null in (None, ts.Posture(Q0 + 0.3, 30.0, 4.0)):
        pid = ts.PID(50.0, 0.0, 5.0)  # limits=False: the posture torque alone
        ctrl = ts.TaskSpaceController(panda, pid, "dls", nullspace=null, limits=False)
        assert null is None or ctrl._null_kind == "kinematic"
        ctrl.reset(ts.Plant(panda))
        taus.append(ctrl.step(ts.Measurement(0.0, q, v, x), ref, 1e-3))
    d_tau = taus[1] - taus[0]
    assert np.linalg.norm(d_tau) > 1.0
    np.testing.assert_allclose(panda.jacobian(q) @ d_tau, 0.0, atol=1e-10)


def _three_circles(arm: ts.Arm, mapping: str, **options: object) -> tuple[float, float]:
    """(joint drift [rad], peak task error [m]) over three 2 s circles after a 1 s ramp."""
    x0 = arm.task_position(Q0)
    period, ramp = 2.0, 1.0
    axes = [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    circle = ts.trajectories.Circle(
        x0 + np.array([0, 0.1, 0]), 0.1, period, axes=axes, ramp_time=ramp
    )
    pid = ts.gains.suggest(arm, mapping, dt=1e-3)
    ctrl = ts.TaskSpaceController(arm, pid, mapping=mapping, **options)  # type: ignore[arg-type]
    duration = ramp / 2 + 3 * period  # φ = ω (t − T_r/2): back at x0 after each period
    res = ts.simulate(ts.Plant(arm), ctrl, circle, duration=duration + 1e-3, dt=1e-3, q0=Q0)
    back = [round((ramp / 2 + k * period) / 1e-3) for k in (1, 2, 3)]
    return float(np.abs(res.q[back] - Q0).max()), res.max_error()


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::taskspace.ControlWarning")
@pytest.mark.parametrize("mapping", ["transpose", "dls"])
def test_panda_three_circles_do_not_drift_with_the_posture_task(
    panda: ts.Arm, mapping: str
) -> None:
    drift_d, err_d = _three_circles(panda, mapping, joint_damping=2.0)
    drift_p, err_p = _three_circles(panda, mapping, nullspace=ts.Posture(Q0, 20.0, 5.0))
    assert drift_d > 0.1  # the issue: joint damping alone lets the self-motion wander
    assert drift_p < 0.05
    assert err_p <= err_d * 1.02


def test_posture_checks_its_input(panda: ts.Arm) -> None:
    pid = ts.PID(1.0, 0.0, 0.1)
    with pytest.raises(DimensionError):
        ts.TaskSpaceController(panda, pid, nullspace=ts.Posture(np.zeros(6), 1.0, 1.0))
    with pytest.raises(DimensionError, match=r"\(7,\)"):
        ts.TaskSpaceController(panda, pid, nullspace=ts.Posture(Q0, [1.0, 2.0], 1.0))
    with pytest.raises(ParameterError, match="kp"):
        ts.Posture(Q0, -1.0, 1.0)
    with pytest.raises(ParameterError, match="q_ref"):
        ts.Posture([0.0, np.nan], 1.0, 1.0)
    with pytest.raises(ParameterError, match="projector"):
        ts.Posture(Q0, 1.0, 1.0, projector="magic")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="Posture"):
        ts.TaskSpaceController(panda, pid, nullspace=Q0)  # type: ignore[arg-type]


def test_mid_range_posture_sits_between_the_limits(panda: ts.Arm) -> None:
    posture = ts.Posture.mid_range(panda, 1.0, 0.5)
    lo, hi = panda.model.lowerPositionLimit, panda.model.upperPositionLimit
    np.testing.assert_allclose(posture.q_ref, 0.5 * (lo + hi))
