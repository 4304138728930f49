"""DCMotor: parameter checks, steady-state formulas and the motor's step responses.

The "motor alone" cases drive one joint with a vertical axis (no gravity torque):
a near-infinite link inertia locks the rotor, a massless link leaves it unloaded.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.motor import stack_motors


def one_joint_arm(link_inertia: float) -> ts.Arm:
    """A single revolute joint about z with gravity along z (no gravity torque)."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    inertia = pin.Inertia(1e-9, np.zeros(3), np.diag([1e-9, 1e-9, link_inertia]))
    model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
    model.addFrame(
        pin.Frame("tip", j, 0, pin.SE3(np.eye(3), np.array([0.1, 0, 0])), pin.FrameType.OP_FRAME)
    )
    model.gravity.linear[:] = [0.0, 0.0, -9.81]
    return ts.Arm(model, "tip", task="xy")


class ConstantVoltage(ts.Controller):
    def __init__(self, volts: float) -> None:
        self.volts = volts

    def reset(self, plant: ts.Plant) -> None:
        self.output = plant.output
        self.u = np.full(plant.nv, self.volts)

    def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
        return self.u


def frictionless(**kw: float) -> ts.DCMotor:
    params = dict(
        resistance=2.0,
        inductance=5e-3,
        torque_constant=0.2,
        back_emf_constant=0.2,
        rotor_inertia=1e-4,
        viscous_friction=0.0,
        gear_ratio=50.0,
        max_voltage=40.0,
    )
    params.update(kw)
    return ts.DCMotor(**params)


def test_paper_default_is_valid_and_puma_class() -> None:
    m = ts.DCMotor.paper_default()
    assert 1e-3 <= m.electrical_time_constant <= 5e-3  # "a few ms"
    assert 50 <= m.gear_ratio <= 100
    assert m.rotor_inertia == pytest.approx(2e-4)
    assert m.reflected_inertia == pytest.approx(m.gear_ratio**2 * 2e-4)
    assert "DCMotor" in str(m)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("resistance", 0.0, "resistance must be finite and > 0"),
        ("inductance", -1e-3, "inductance"),
        ("torque_constant", float("nan"), "torque_constant"),
        ("back_emf_constant", "abc", "back_emf_constant must be a number"),
        ("rotor_inertia", -1.0, "rotor_inertia must be finite and >= 0"),
        ("viscous_friction", -1e-3, "viscous_friction"),
        ("gear_ratio", 0.02, "1/r = 50"),
        ("max_voltage", 0.0, "max_voltage"),
        ("max_current", -2.0, "max_current"),
    ],
)
def test_bad_parameters_are_refused(field: str, value: object, match: str) -> None:
    with pytest.raises(ts.ParameterError, match=match):
        frictionless(**{field: value})  # type: ignore[arg-type]


def test_steady_state_formulas_are_consistent() -> None:
    m = ts.DCMotor.paper_default()
    tau, qd = 7.5, 0.8
    i = m.current_for_torque(tau, qd)
    # N Km i - N² Bm q̇ = τ
    assert m.gear_ratio * m.torque_constant * i - m.reflected_friction * qd == pytest.approx(tau)
    volts = m.voltage_for_torque(tau, qd)
    assert volts == pytest.approx(m.resistance * i + m.back_emf_constant * m.gear_ratio * qd)
    # no-load speed: zero joint torque at that speed
    w = m.no_load_speed(10.0)
    assert m.voltage_for_torque(0.0, w) == pytest.approx(10.0)
    arrays = stack_motors([m, m], 2)
    np.testing.assert_allclose(
        arrays.voltage_for_torque(np.array([tau, -tau]), np.array([qd, -qd])), [volts, -volts]
    )


def test_stack_motors_refuses_wrong_count_and_type() -> None:
    m = ts.DCMotor.paper_default()
    with pytest.raises(ts.DimensionError, match=r"2 actuated joints .* 3 motors"):
        stack_motors([m, m, m], 2)
    with pytest.raises(ts.ParameterError, match=r"motors\[1\] must be a DCMotor"):
        stack_motors([m, "m"], 2)  # type: ignore[list-item]


def test_locked_rotor_current_and_electrical_time_constant() -> None:
    """Locked rotor: i(t) = v/R (1 - exp(-t R/L)), so i(L/R) = 0.632 v/R and i(∞) = v/R."""
    motor = frictionless()
    plant = ts.Plant(one_joint_arm(link_inertia=1e12), [motor])
    volts, tau_e = 12.0, motor.electrical_time_constant
    res = ts.simulate(plant, ConstantVoltage(volts), np.zeros(2), duration=0.05, dt=1e-4)
    assert np.max(np.abs(res.v)) < 1e-9  # locked
    expected = volts / motor.resistance * (1.0 - np.exp(-res.t / tau_e))
    # the held rotor makes the exponential update exact
    np.testing.assert_allclose(res.current[:, 0], expected, rtol=1e-9, atol=1e-12)
    k = round(tau_e / 1e-4)
    assert res.current[k, 0] == pytest.approx((1 - math.exp(-1)) * volts / motor.resistance)
    assert res.current[-1, 0] == pytest.approx(volts / motor.resistance, rel=1e-4)


def test_no_load_speed_without_friction() -> None:
    """No load, no friction: the joint speed settles at v / (Kb N) and the current at 0."""
    motor = frictionless()
    plant = ts.Plant(one_joint_arm(link_inertia=1e-9), [motor])
    volts = 6.0
    res = ts.simulate(plant, ConstantVoltage(volts), np.zeros(2), duration=1.0, dt=1e-3)
    w = volts / (motor.back_emf_constant * motor.gear_ratio)
    assert res.v[-1, 0] == pytest.approx(w, rel=1e-6)
    assert motor.no_load_speed(volts) == pytest.approx(w)
    assert abs(res.current[-1, 0]) < 1e-6


def test_no_load_speed_with_friction_matches_formula() -> None:
    motor = frictionless(viscous_friction=2e-4)
    plant = ts.Plant(one_joint_arm(link_inertia=1e-9), [motor])
    res = ts.simulate(plant, ConstantVoltage(6.0), np.zeros(2), duration=1.0, dt=1e-3)
    assert res.v[-1, 0] == pytest.approx(motor.no_load_speed(6.0), rel=1e-6)


def test_current_limit_is_respected() -> None:
    motor = frictionless(max_current=1.5)
    plant = ts.Plant(one_joint_arm(link_inertia=1e12), [motor])
    res = ts.simulate(plant, ConstantVoltage(30.0), np.zeros(2), duration=0.05, dt=1e-3)
    assert np.max(np.abs(res.current)) <= 1.5 + 1e-12
    assert res.current[-1, 0] == pytest.approx(1.5)


def test_voltage_is_clipped_to_max_voltage() -> None:
    motor = frictionless(max_voltage=24.0)
    plant = ts.Plant(one_joint_arm(link_inertia=1e12), [motor])
    res = ts.simulate(plant, ConstantVoltage(100.0), np.zeros(2), duration=0.05, dt=1e-3)
    np.testing.assert_array_equal(res.voltage[:, 0], 24.0)
    assert res.current[-1, 0] == pytest.approx(24.0 / motor.resistance, rel=1e-4)


def test_motor_equations_at_the_joints_invert_each_other_and_are_the_odes_steady_state() -> None:
    """τ(i) and i*(τ) are inverses; v(τ) holds di/dt = 0; τ(v) inverts v(τ)."""
    rng = np.random.default_rng(3)
    m = ts.DCMotor.paper_default()
    arrays = stack_motors([m, replace(m, gear_ratio=30.0, viscous_friction=1e-3)], 2)
    tau, qd = rng.normal(0.0, 20.0, 2), rng.normal(0.0, 2.0, 2)
    i = arrays.current_for_torque(tau, qd)
    np.testing.assert_allclose(arrays.torque(i, qd), tau, rtol=1e-12)
    u = arrays.voltage_for_torque(tau, qd)
    np.testing.assert_allclose(arrays.di_dt(u, i, qd), 0.0, atol=1e-9)
    np.testing.assert_allclose(arrays.torque_for_voltage(u, qd), tau, rtol=1e-12)
    # by hand for joint 0: N Km i - N² Bm q̇ and R i + Kb N q̇
    n = m.gear_ratio
    assert arrays.torque(i, qd)[0] == pytest.approx(
        n * m.torque_constant * i[0] - n * n * m.viscous_friction * qd[0]
    )
    assert u[0] == pytest.approx(m.resistance * i[0] + m.back_emf_constant * n * qd[0])
    assert m.voltage_for_torque(tau[0], qd[0]) == pytest.approx(u[0])
