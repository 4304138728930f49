"""Task-space PID (eq. 16/21): gains, integration, anti-windup, reset, errors."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import DimensionError, ParameterError


def test_pid_output_is_kp_e_plus_ki_integral_plus_kd_edot() -> None:
    pid = ts.PID(kp=2.0, ki=3.0, kd=0.5)
    e = np.array([0.1, -0.2])
    e_dot = np.array([1.0, 2.0])
    dt = 0.01
    out = pid.update(e, e_dot, dt).copy()
    np.testing.assert_allclose(out, 2.0 * e + 3.0 * e * dt + 0.5 * e_dot)
    out2 = pid.update(e, e_dot, dt)
    np.testing.assert_allclose(out2, 2.0 * e + 3.0 * 2 * e * dt + 0.5 * e_dot)


def test_per_axis_gains_are_diagonal_matrices() -> None:
    kp, ki, kd = np.array([1.0, 10.0, 100.0]), np.array([0.0, 1.0, 2.0]), np.array([3.0, 0.0, 1.0])
    pid = ts.PID(kp, ki, kd)
    rng = np.random.default_rng(0)
    e, e_dot = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(
        pid(e, e_dot, 0.1), np.diag(kp) @ e + np.diag(ki) @ e * 0.1 + np.diag(kd) @ e_dot
    )


def test_integral_of_constant_error_grows_linearly_and_reset_clears_it() -> None:
    pid = ts.PID(kp=0.0, ki=1.0)
    e = np.array([0.5])
    for _ in range(100):
        out = pid.update(e, np.zeros(1), 0.01)
    np.testing.assert_allclose(out, [0.5])
    pid.reset()
    np.testing.assert_allclose(pid.integral, [0.0])
    np.testing.assert_allclose(pid.update(e, np.zeros(1), 0.01), [0.005])


def test_conditional_integration_freezes_windup_but_allows_unwinding() -> None:
    pid = ts.PID(kp=0.0, ki=1.0, anti_windup="conditional")
    pid.update(np.array([1.0, -1.0]), np.zeros(2), 1.0)
    # saturated: +1 axis would wind further (frozen), −1 axis now unwinds (integrates)
    pid.update(np.array([1.0, 1.0]), np.zeros(2), 1.0, saturated=True)
    np.testing.assert_allclose(pid.integral, [1.0, 0.0])


def test_back_calculation_bleeds_integral_when_saturated() -> None:
    pid = ts.PID(kp=1.0, ki=1.0, anti_windup="back_calculation", tracking_time=0.1)
    pid.update(np.array([1.0]), np.zeros(1), 0.01)
    free = ts.PID(kp=1.0, ki=1.0, anti_windup="back_calculation", tracking_time=0.1)
    free.update(np.array([1.0]), np.zeros(1), 0.01)
    for _ in range(50):
        pid.update(np.array([1.0]), np.zeros(1), 0.01, saturated=True, ratio=0.2)
        free.update(np.array([1.0]), np.zeros(1), 0.01)
    assert pid.integral[0] < 0.5 * free.integral[0]
    assert pid.integral[0] > 0.0


def test_integral_limit_clamps_each_axis() -> None:
    pid = ts.PID(kp=0.0, ki=1.0, integral_limit=0.3, anti_windup="none")
    for _ in range(10):
        pid.update(np.array([1.0, -1.0]), np.zeros(2), 0.1)
    np.testing.assert_allclose(pid.integral, [0.3, -0.3])


def test_default_tracking_time_is_sqrt_ti_td() -> None:
    pid = ts.PID(kp=2000.0, ki=10000.0, kd=100.0)
    assert pid.tracking_time == pytest.approx(np.sqrt((2000 / 10000) * (100 / 2000)))


def test_bad_gains_are_rejected() -> None:
    with pytest.raises(ParameterError, match="kp"):
        ts.PID(kp=-1.0)
    with pytest.raises(ParameterError, match="ki"):
        ts.PID(kp=1.0, ki=float("nan"))
    with pytest.raises(DimensionError, match="equal lengths"):
        ts.PID(kp=[1.0, 2.0], kd=[1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="anti_windup"):
        ts.PID(kp=1.0, anti_windup="magic")  # type: ignore[arg-type]


def test_per_axis_gains_refuse_another_task_dimension() -> None:
    pid = ts.PID(kp=[1.0, 2.0])
    with pytest.raises(DimensionError, match="3 rows"):
        pid.reset(3)


def test_zero_copy_inputs_give_the_same_output() -> None:
    a, b = ts.PID(3.0, 2.0, 1.0), ts.PID(3.0, 2.0, 1.0)
    a.reset(2)
    b.reset(2)
    e, e_dot = np.array([0.1, 0.2]), np.array([-1.0, 0.5])
    a.error[:] = e
    a.error_rate[:] = e_dot
    np.testing.assert_allclose(
        a.update(a.error, a.error_rate, 0.01), b.update(e, e_dot, 0.01), rtol=1e-15
    )


def test_back_calculation_from_the_undelivered_command() -> None:
    """İ = e + Δv / (k_i T_t), Δv = v_sat − v (per axis; axes with k_i = 0 untouched)."""
    ki, tt, dt = np.array([2.0, 0.0]), 0.5, 0.01
    pid = ts.PID(kp=1.0, ki=ki, anti_windup="back_calculation", tracking_time=tt)
    e, deficit = np.array([0.3, 0.3]), np.array([-4.0, -4.0])
    pid.update(e, np.zeros(2), dt)
    before = pid.integral.copy()
    pid.update(e, np.zeros(2), dt, saturated=True, ratio=0.5, deficit=deficit)
    np.testing.assert_allclose(pid.integral - before, [(0.3 - 4.0 / (2.0 * tt)) * dt, 0.3 * dt])
    # in steady saturation the integral term k_i I settles where the deficit balances e:
    # e + Δv/(k_i T_t) = 0 with Δv = v_sat − (k_p e + k_i I)
    pid = ts.PID(kp=1.0, ki=2.0, anti_windup="back_calculation", tracking_time=tt)
    v_sat, e1 = 1.0, np.array([0.3])
    out = pid.update(e1, np.zeros(1), dt).copy()
    for _ in range(3000):
        out = pid.update(e1, np.zeros(1), dt, True, 0.5, np.array([v_sat]) - out).copy()
    np.testing.assert_allclose(out, v_sat + 2.0 * tt * e1, rtol=1e-6)
