"""MuJoCoPlant: the same arm in MuJoCo agrees with ts.Plant (RK4 vs RK4), open and closed loop."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts

mujoco = pytest.importorskip("mujoco")
from taskspace.plants import MuJoCoPlant  # noqa: E402

ARMS = {  # example, ee, a configuration away from singularities
    "ur5": ("tool0", np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])),
    "panda": ("panda_hand", np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])),
}


def bare(arm: ts.Arm) -> ts.Arm:
    """A copy with no joint damping, friction or position limits: the effects that each
    simulator models its own way are off in both, explicitly."""
    out = arm.copy()
    model = out.model
    model.damping[:] = 0.0
    model.friction[:] = 0.0
    model.lowerPositionLimit[:] = -np.inf
    model.upperPositionLimit[:] = np.inf
    return out


def PLANT(arm: ts.Arm, **effects: bool) -> ts.Plant:
    """ts.Plant with its effect switches given explicitly (all off unless named)."""
    switches = {"damping": False, "friction": False, "stops": False, **effects}
    return ts.Plant(arm, **switches)


def with_rotors(arm: ts.Arm) -> ts.Arm:
    """Armature (reflected rotor inertia) on every joint: both plants must carry it."""
    return arm.with_armature(0.05 + 0.01 * np.arange(arm.nv))


class OpenLoop(ts.Controller):
    """Torques fixed in advance: u_k = 0.9 g(q0) + 0.3 sin(3 t_k + j)."""

    def __init__(self, arm: ts.Arm, q0: np.ndarray) -> None:
        self.g0, self.phase = 0.9 * arm.gravity(q0), np.arange(arm.nv)

    def reset(self, plant: object) -> None:
        self.output = "torque"

    def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
        return self.g0 + 0.3 * np.sin(3.0 * meas.t + self.phase)


@pytest.fixture(scope="module", params=sorted(ARMS))
def case(request: pytest.FixtureRequest) -> tuple[str, ts.Arm, np.ndarray]:
    name = request.param
    ee, q0 = ARMS[name]
    return name, with_rotors(bare(ts.Arm.from_example(name, ee=ee))), q0


def test_open_loop_trajectories_agree_to_1e_8_rad(case) -> None:
    name, arm, q0 = case
    runs = [
        ts.simulate(P, OpenLoop(arm, q0), arm.task_position(q0), 1.0, 1e-3, q0=q0,
                    substeps=1, integrator="rk4")
        for P in (PLANT(arm), MuJoCoPlant(arm, damping=False, friction=False, limits=False))
    ]  # fmt: skip
    a, b = runs
    moved = np.abs(a.q[-1] - q0).max()
    assert moved > 0.05  # the arm really moved (it is not at rest under 0.9 g)
    assert np.abs(a.q - b.q).max() < 1e-8, name
    assert np.abs(a.v - b.v).max() < 1e-7, name


def test_viscous_damping_on_in_both_agrees_to_1e_8_rad(case) -> None:
    name, arm, q0 = case
    damped = arm.copy()
    damped.model.damping[:] = 0.2 + 0.05 * np.arange(arm.nv)  # N·m·s/rad, both plants
    runs = [
        ts.simulate(P, OpenLoop(damped, q0), damped.task_position(q0), 1.0, 1e-3, q0=q0,
                    substeps=1, integrator="rk4")
        for P in (PLANT(damped, damping=True),
                  MuJoCoPlant(damped, damping=True, friction=False, limits=False))
    ]  # fmt: skip
    undamped = ts.simulate(PLANT(damped), OpenLoop(damped, q0), damped.task_position(q0), 1.0,
                           1e-3, q0=q0, substeps=1, integrator="rk4")  # fmt: skip
    assert np.abs(runs[0].q - undamped.q).max() > 1e-3  # damping changes the motion
    assert np.abs(runs[0].q - runs[1].q).max() < 1e-8, name


def test_closed_loop_agrees_to_1e_6(case) -> None:
    name, arm, q0 = case
    x0 = arm.task_position(q0)
    traj = ts.trajectories.Circle(center=x0, radius=0.05, period=2.0, plane="xy", ramp_time=0.5)
    pid = ts.gains.suggest(arm, "transpose", dt=1e-3)
    runs = [
        ts.simulate(P, ts.TaskSpaceController(arm, pid, joint_damping=2.0), traj, 1.0, 1e-3,
                    q0=q0, substeps=1, integrator="rk4")
        for P in (PLANT(arm), MuJoCoPlant(arm, damping=False, friction=False, limits=False))
    ]  # fmt: skip
    a, b = runs
    assert np.abs(a.q - b.q).max() < 1e-6, name
    assert np.abs(a.x - b.x).max() < 1e-6, name
    assert abs(a.max_error() - b.max_error()) < 1e-6
    assert b.error_norm[b.t >= 0.8].max() < 0.01  # and it tracks in MuJoCo too


def test_mapping_is_explicit() -> None:
    arm = ts.Arm.from_example("panda", ee="panda_hand").with_armature(np.full(7, 0.1))
    plant = MuJoCoPlant(arm)
    m, pm = plant.mj_model, arm.model
    np.testing.assert_array_equal(m.dof_armature, pm.armature)
    np.testing.assert_array_equal(m.dof_damping, pm.damping)  # URDF <dynamics damping>
    np.testing.assert_array_equal(m.dof_frictionloss, pm.friction)
    np.testing.assert_array_equal(m.jnt_range[:, 0], pm.lowerPositionLimit)
    np.testing.assert_array_equal(m.jnt_range[:, 1], pm.upperPositionLimit)
    assert m.jnt_limited.all() and m.opt.gravity.tolist() == pm.gravity.linear.tolist()
    np.testing.assert_allclose(m.body_mass[1:], [pm.inertias[j].mass for j in range(1, 8)])
    off = MuJoCoPlant(arm, damping=False, friction=False, limits=False).mj_model
    assert not off.dof_damping.any() and not off.jnt_limited.any()
    assert "panda" in repr(plant) and "damping" in repr(plant)


def test_damping_in_mujoco_dissipates_exactly_d_qdot_squared() -> None:
    """Two-link arm, gravity off, damping d on joint 1 only, no input: the energy balance is
    E(0) − E(T) = ∫ d q̇₁² dt (energy from Pinocchio, motion from MuJoCo's RK4)."""
    arm = ts.Arm.two_link(l1=1.0, l2=0.5, m1=2.0, m2=1.0)
    arm.model.gravity.linear[:] = 0.0
    arm.model.damping[:] = [0.4, 0.0]
    arm.model.lowerPositionLimit[:] = -np.inf
    arm.model.upperPositionLimit[:] = np.inf
    plant = MuJoCoPlant(arm, friction=False)
    st = plant.stepper(1e-4, 1, "rk4")
    q0 = np.array([0.0, 0.0])
    st.set_state(ts.PlantState(q0, np.array([1.0, 0.0]), np.zeros(0)))
    pin_plant = ts.Plant(arm)
    e = [pin_plant.energy(st.state())]
    loss = 0.0
    for _ in range(2000):
        v1 = st.state().v[0]
        s = st.advance(np.zeros(2))
        loss += 0.5 * 1e-4 * 0.4 * (v1**2 + s[2] ** 2)  # trapezoid ∫ d q̇₁² dt
        e.append(pin_plant.energy(st.state()))
    assert e[-1] < e[0] - 0.01  # it lost energy
    assert e[0] - e[-1] == pytest.approx(loss, rel=1e-5)


def test_refusals() -> None:
    arm = ts.Arm.two_link()
    with pytest.raises(ts.ParameterError, match="torque-driven"):
        MuJoCoPlant(arm, motors=[ts.DCMotor.paper_default()] * 2)
    with pytest.raises(ts.ParameterError, match=r"must be a taskspace\.Arm"):
        MuJoCoPlant("arm.urdf")  # type: ignore[arg-type]
    with pytest.raises(ts.ParameterError, match="integrator"):
        MuJoCoPlant(arm).stepper(1e-3, 1, "euler")
    assert isinstance(MuJoCoPlant(arm), ts.PlantProtocol)
    assert isinstance(ts.Plant(arm), ts.PlantProtocol)


def test_continuous_joints_map_to_an_angle() -> None:
    arm = bare(ts.Arm.from_example("double_pendulum_continuous"))
    plant = MuJoCoPlant(arm)
    q = arm.random_configuration(1)
    st = plant.stepper(1e-3, 1, "rk4")
    st.set_state(plant.state0(q))
    np.testing.assert_allclose(st.physical_state()[: arm.nq], q, atol=1e-15)
    a = ts.simulate(ts.Plant(arm), OpenLoop(arm, q), arm.task_position(q), 0.5, q0=q,
                    substeps=1, integrator="rk4")  # fmt: skip
    b = ts.simulate(plant, OpenLoop(arm, q), arm.task_position(q), 0.5, q0=q,
                    substeps=1, integrator="rk4")  # fmt: skip
    assert np.abs(a.q - b.q).max() < 1e-8
