"""Plant: rotor-inertia coupling, holding torque, energy, free fall vs an independent model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import taskspace as ts

G = 9.81


class Constant(ts.Controller):
    """Holds a constant command (zero by default)."""

    def __init__(self, u: np.ndarray | None = None) -> None:
        self.u0 = u

    def reset(self, plant: ts.Plant) -> None:
        self.output = plant.output
        self.u = np.zeros(plant.nv) if self.u0 is None else np.asarray(self.u0, dtype=float)

    def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
        return self.u


class JointPDGravityVoltage(ts.Controller):
    """v = R i* + Kb N q̇, i* = (g(q) + Kp (q_d - q) - Kd q̇ + N² Bm q̇) / (N Km)."""

    def __init__(self, arm: ts.Arm, q_des: np.ndarray, kp: float = 400.0, kd: float = 40.0):
        self.arm, self.q_des, self.kp, self.kd = arm, q_des, kp, kd

    def reset(self, plant: ts.Plant) -> None:
        self.output = "voltage"
        assert plant.motor_arrays is not None
        self.m = plant.motor_arrays

    def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
        tau = self.arm.gravity(meas.q) + self.kp * (self.q_des - meas.q) - self.kd * meas.v
        return self.m.voltage_for_torque(tau, meas.v)


@pytest.fixture(scope="module")
def arm() -> ts.Arm:
    return ts.Arm.two_link()


@pytest.fixture(scope="module")
def motors() -> list[ts.DCMotor]:
    return [ts.DCMotor.paper_default()] * 2


def test_rotor_inertia_is_folded_into_aba(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    plant = ts.Plant(arm, motors)
    n2jm = np.array([m.reflected_inertia for m in motors])
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, tau = arm.random_configuration(rng), rng.normal(size=2), rng.normal(size=2) * 10
        M = arm.mass_matrix(q) + np.diag(n2jm)
        np.testing.assert_allclose(plant.arm.mass_matrix(q), M, rtol=1e-12)
        bias = arm.rnea(q, v, np.zeros(2))  # C v + g (armature does not enter)
        expected = np.linalg.solve(M, tau - bias)
        np.testing.assert_allclose(plant.arm.forward_dynamics(q, v, tau), expected, rtol=1e-10)
    assert np.all(np.asarray(arm.model.armature) == 0.0)  # the user's arm is untouched


def test_plant_properties_and_errors(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    plant = ts.Plant(arm, motors)
    assert plant.output == "voltage" and plant.nv == 2
    assert ts.Plant(arm).output == "torque"
    assert len(ts.Plant(arm, motors[0]).motors or []) == 2  # one motor → one per joint
    with pytest.raises(ts.DimensionError, match=r"2 actuated joints .* 1 motors"):
        ts.Plant(arm, motors[:1])
    with pytest.raises(ts.ParameterError, match=r"must be a taskspace\.Arm"):
        ts.Plant("arm", motors)  # type: ignore[arg-type]
    with pytest.raises(ts.ParameterError, match="integrator must be one of"):
        plant.step(plant.state0(), np.zeros(2), 1e-4, integrator="euler")
    with pytest.raises(ts.ParameterError, match=r"rk4.*unstable"):
        plant.step(plant.state0(), np.zeros(2), 1e-2, integrator="rk4")
    with pytest.raises(ts.ParameterError, match="voltage-driven"):
        ts.Plant(arm).joint_torque(ts.Plant(arm).state0())


def test_arm_held_still_needs_gravity_current(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    """At rest, i = g(q)/(N Km) and v = R i is an equilibrium of the motor-driven arm."""
    plant = ts.Plant(arm, motors)
    q = np.array([0.4, -0.7])
    ma = plant.motor_arrays
    assert ma is not None
    i_hold = arm.gravity(q) / ma.torque_gain
    state = plant.state0(q, current0=i_hold)
    for _ in range(2000):
        state = plant.step(state, ma.resistance * i_hold, 1e-4)
    np.testing.assert_allclose(state.q, q, atol=1e-12)
    np.testing.assert_allclose(state.v, 0.0, atol=1e-10)
    np.testing.assert_allclose(state.current, i_hold, rtol=1e-10)


def test_regulated_arm_settles_at_gravity_current(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    """A joint PD + gravity controller settles with i → g(q)/(N Km) and v → R i."""
    plant = ts.Plant(arm, motors)
    q_des = np.array([0.2, 0.9])
    res = ts.simulate(
        plant, JointPDGravityVoltage(arm, q_des), arm.task_position(q_des), 3.0, q0=[0.0, 0.5]
    )
    ma = plant.motor_arrays
    assert ma is not None
    np.testing.assert_allclose(res.q[-1], q_des, atol=1e-7)
    np.testing.assert_allclose(res.current[-1], arm.gravity(q_des) / ma.torque_gain, rtol=1e-6)
    np.testing.assert_allclose(res.voltage[-1], ma.resistance * res.current[-1], rtol=1e-6)
    np.testing.assert_allclose(res.torque[-1], arm.gravity(q_des), rtol=1e-6)


def test_unactuated_frictionless_arm_conserves_energy(arm: ts.Arm) -> None:
    """Free swing of the double pendulum for 10 s: total energy stays constant.

    The default scheme is second order, so its energy error scales with (ω h)² for the
    fastest motion ω; it is not symplectic, but over 10 s the error stays at the level of
    its local truncation error. We measured |ΔE| ≈ 1.6e-4 KE_max at h = 1 ms
    and 2e-6 KE_max at h = 0.1 ms, shrinking 3.4-4x per halving of h. The
    tolerances below are those values with a ~3x margin, and the convergence check
    confirms the error is the integrator's, not a modelling leak. Without stops (joint 2
    winds past the URDF's ±2π limits).
    """
    plant = ts.Plant(arm, stops=False)
    q0 = np.array([0.3, 0.5])
    errors = []
    for substeps in (1, 2, 10):
        res = ts.simulate(plant, Constant(), arm.task_position(q0), 10.0, q0=q0, substeps=substeps)
        energy = np.array(
            [
                plant.energy(ts.PlantState(q, v, np.zeros(0)))
                for q, v in zip(res.q, res.v, strict=True)
            ]
        )
        kinetic_max = energy[0] - min(
            plant.energy(ts.PlantState(q, 0 * q, np.zeros(0))) for q in res.q
        )
        errors.append(np.max(np.abs(energy - energy[0])) / kinetic_max)
    assert errors[0] < 5e-4
    assert errors[2] < 1e-5
    assert errors[0] / errors[1] > 3.0  # second order


def test_passive_motor_arm_never_gains_energy(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    """Zero voltage: back-EMF through R and friction only dissipate."""
    plant = ts.Plant(arm, motors)
    res = ts.simulate(plant, Constant(), np.zeros(2), 2.0, q0=[0.5, 0.3])
    e = [
        plant.energy(ts.PlantState(q, v, i))
        for q, v, i in zip(res.q, res.v, res.current, strict=True)
    ]
    assert np.all(np.diff(e) <= 1e-7 * e[0])  # dissipation, up to the integrator's O(h²)
    assert e[-1] < e[0] - 1.0


def analytic_two_link(arm: ts.Arm):  # type: ignore[no-untyped-def]
    """Lagrange equations of two uniform rods (parameters read back from the model)."""
    inertias = arm.model.inertias
    m1, m2 = inertias[1].mass, inertias[2].mass
    c1, c2 = inertias[1].lever[0], inertias[2].lever[0]
    i1, i2 = inertias[1].inertia[2, 2], inertias[2].inertia[2, 2]  # about the COM, z axis
    l1 = arm.model.jointPlacements[2].translation[0]
    assert (m1, m2, l1) == pytest.approx((2.0, 1.0, 1.0))
    assert (c1, c2) == pytest.approx((0.5, 0.25))
    assert i1 == pytest.approx(m1 * (3 * 0.02**2 + 1.0) / 12)  # rod of radius 2 cm
    assert np.allclose(arm.model.gravity.linear, [0, -G, 0])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q1, q2, w1, w2 = y
        M11 = i1 + m1 * c1**2 + i2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * np.cos(q2))
        M12 = i2 + m2 * (c2**2 + l1 * c2 * np.cos(q2))
        M22 = i2 + m2 * c2**2
        h = -m2 * l1 * c2 * np.sin(q2)
        coriolis = np.array([h * (2 * w1 * w2 + w2**2), -h * w1**2])
        gravity = np.array(
            [
                (m1 * c1 + m2 * l1) * G * np.cos(q1) + m2 * c2 * G * np.cos(q1 + q2),
                m2 * c2 * G * np.cos(q1 + q2),
            ]
        )
        acc = np.linalg.solve([[M11, M12], [M12, M22]], -coriolis - gravity)
        return np.array([w1, w2, acc[0], acc[1]])

    return rhs


def test_free_fall_matches_independent_integration(arm: ts.Arm) -> None:
    """Unactuated fall from rest vs scipy's DOP853 on the hand-derived equations.

    The gap must be the integrator's: it shrinks as h² (second-order scheme).
    """
    q0 = np.array([0.3, 0.5])
    gaps = []
    for substeps in (1, 2, 10):
        res = ts.simulate(ts.Plant(arm), Constant(), np.zeros(2), 1.5, q0=q0, substeps=substeps)
        sol = solve_ivp(
            analytic_two_link(arm),
            (0, 1.5),
            [*q0, 0, 0],
            method="DOP853",
            t_eval=res.t,
            rtol=1e-12,
            atol=1e-13,
        )
        gaps.append(np.max(np.abs(res.q - sol.y[:2].T)))
        np.testing.assert_allclose(res.v, sol.y[2:].T, atol=4 * 1e-3 / substeps**2)
    assert gaps[0] < 1e-3  # h = 1 ms (one substep per 1 ms control period)
    assert gaps[2] < 1e-5  # h = 0.1 ms
    assert gaps[0] / gaps[1] > 3.5


def test_rk4_free_fall_matches_independent_integration(arm: ts.Arm) -> None:
    q0 = np.array([0.3, 0.5])
    res = ts.simulate(
        ts.Plant(arm), Constant(), np.zeros(2), 1.0, q0=q0, substeps=2, integrator="rk4"
    )
    sol = solve_ivp(
        analytic_two_link(arm),
        (0, 1.0),
        [*q0, 0, 0],
        method="DOP853",
        t_eval=res.t,
        rtol=1e-11,
        atol=1e-12,
    )
    np.testing.assert_allclose(res.q, sol.y[:2].T, atol=1e-8)


@pytest.mark.parametrize("voltage_driven", [False, True])
def test_general_path_matches_fast_path(
    arm: ts.Arm, motors: list[ts.DCMotor], voltage_driven: bool
) -> None:
    """The matrix-folded substeps equal the plain per-joint implementation."""
    plant = ts.Plant(arm, motors if voltage_driven else None)
    state = plant.state0([0.3, -0.4])
    u = np.array([3.0, -2.0])
    fast = plant.stepper(1e-4, 25)
    slow = plant.stepper(1e-4, 25)
    slow._fast = False
    for s in (fast, slow):
        s.set_state(state)
        for _ in range(4):
            s.advance(u)
    a, b = fast.state(), slow.state()
    np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a.v, b.v, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(a.current, b.current, rtol=1e-10, atol=1e-13)


def test_rk4_and_default_agree_with_motors(arm: ts.Arm, motors: list[ts.DCMotor]) -> None:
    plant = ts.Plant(arm, motors)
    finals = []
    for integrator in ("semi-implicit", "rk4"):
        s = plant.stepper(1e-4, 10, integrator)
        s.set_state(plant.state0([0.3, -0.4]))
        for _ in range(200):
            s.advance(np.array([5.0, -3.0]))
        finals.append(s.state())
    np.testing.assert_allclose(finals[0].q, finals[1].q, atol=1e-7)
    np.testing.assert_allclose(finals[0].current, finals[1].current, atol=1e-6)


def test_current_limit_same_on_fast_and_general_paths(
    arm: ts.Arm, motors: list[ts.DCMotor]
) -> None:
    """|i| <= max_current after every substep, with τ recomputed from the clipped current."""
    limited = [dataclasses.replace(m, max_current=0.2) for m in motors]
    plant = ts.Plant(arm, limited)
    fast, slow = plant.stepper(1e-4, 10), plant.stepper(1e-4, 10)
    slow._fast = False
    u = np.array([12.0, -12.0])
    for s in (fast, slow):
        s.set_state(plant.state0([0.3, -0.4]))
        for _ in range(20):
            s.advance(u)
    a, b = fast.state(), slow.state()
    np.testing.assert_allclose(np.abs(a.current), 0.2, rtol=1e-12)  # held at the limit
    np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a.v, b.v, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(a.current, b.current, rtol=1e-10, atol=1e-13)
