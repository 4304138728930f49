"""Plant joint physics from the URDF: damping, Coulomb friction, position stops, accuracy."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import taskspace as ts
from taskspace.impulses import project_velocities
from taskspace.simulate import default_substeps

ZOO = Path(__file__).resolve().parents[2] / "shared" / "urdf-zoo"
IIWA = ZOO / "iiwa14_no_collision.urdf"
if not IIWA.is_file():
    IIWA = Path("/work/shared/urdf-zoo/iiwa14_no_collision.urdf")
G = 9.81


def pendulum_urdf(
    damping: float = 0.0,
    friction: float = 0.0,
    lower: float = -3.0,
    upper: float = 3.0,
    mass: float = 1.0,
    length: float = 0.5,
) -> str:
    """A point-like mass on a massless rod, hinge about y; q = 0 hangs straight down."""
    return f"""<robot name="pendulum">
  <link name="base"/>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="bob"/><axis xyz="0 1 0"/>
    <limit lower="{lower}" upper="{upper}" effort="100" velocity="50"/>
    <dynamics damping="{damping}" friction="{friction}"/>
  </joint>
  <link name="bob">
    <inertial><origin xyz="0 0 -{length}"/><mass value="{mass}"/>
      <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>"""


def iiwa() -> ts.Arm:
    if not IIWA.is_file():
        pytest.skip("urdf-zoo not available")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its meshes are not shipped
        return ts.Arm.from_urdf(IIWA, ee="iiwa_link_7")


def free_run(plant: ts.Plant, q0: np.ndarray, duration: float, substeps: int = 10, **kw):
    """Zero input for ``duration``: the states at every 1 ms period."""
    s = plant.stepper(1e-3 / substeps, substeps, **kw)
    s.set_state(plant.state0(q0))
    u = np.zeros(plant.nv)
    qs, vs = [s.q.copy()], [s.v.copy()]
    for _ in range(round(duration / 1e-3)):
        s.advance(u)
        qs.append(s.q.copy())
        vs.append(s.v.copy())
    return np.array(qs), np.array(vs)


def test_physics_read_from_urdf_with_switches() -> None:
    arm = ts.Arm.from_urdf(pendulum_urdf(damping=0.3, friction=0.2), ee="bob", task="position")
    p = ts.Plant(arm).physics
    assert p.damping.tolist() == [0.3] and p.friction.tolist() == [0.2]
    assert p.lower.tolist() == [-3.0] and p.upper.tolist() == [3.0]
    off = ts.Plant(arm, damping=False, friction=False, stops=False).physics
    assert not (off.has_damping or off.has_friction or off.has_stops)
    assert "damping, friction, 1 stops" in repr(ts.Plant(arm))
    with pytest.raises(ts.ParameterError, match="stops must be True or False"):
        ts.Plant(arm, stops="yes")  # type: ignore[arg-type]
    with pytest.raises(ts.ParameterError, match=r"hinge = 3\.5 not in \[-3, 3\].*stops=False"):
        ts.Plant(arm).state0([3.5])
    ts.Plant(arm, stops=False).state0([3.5])  # allowed without stops


def test_damped_pendulum_decays_like_the_analytic_solution() -> None:
    """Small swing: θ(t) = θ0 e^{-ζωt}(cos ω_d t + ζω/ω_d sin ω_d t) within 1 % of θ0."""
    m, length, d, theta0 = 1.0, 0.5, 0.2, 0.01
    arm = ts.Arm.from_urdf(pendulum_urdf(damping=d, mass=m, length=length), ee="bob")
    inertia = m * length**2 + 1e-3
    q, _ = free_run(ts.Plant(arm), np.array([theta0]), 3.0)
    t = np.arange(len(q)) * 1e-3
    w = np.sqrt(m * G * length / inertia)
    zeta = d / (2 * inertia * w)
    wd = w * np.sqrt(1 - zeta**2)
    exact = theta0 * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
    assert np.max(np.abs(q[:, 0] - exact)) < 0.01 * theta0
    assert np.abs(q[-1000:, 0]).max() < 0.6 * theta0  # it did decay (e^{-ζω·2 s} ≈ 0.45)
    undamped, _ = free_run(ts.Plant(arm, damping=False), np.array([theta0]), 3.0)
    assert np.abs(undamped[-1000:, 0]).max() > 0.99 * theta0  # the switch turns it off


def test_damped_pendulum_large_swing_matches_ode() -> None:
    """Damping 0.5, 1 rad (this swung on undamped at 1 rad before the plant applied D):
    vs scipy on I θ̈ = -m g l sin θ - D θ̇."""
    m, length, d, theta0 = 1.0, 0.5, 0.5, 1.0
    arm = ts.Arm.from_urdf(pendulum_urdf(damping=d, mass=m, length=length), ee="bob")
    inertia = m * length**2 + 1e-3
    q, _ = free_run(ts.Plant(arm), np.array([theta0]), 3.0)
    t = np.arange(len(q)) * 1e-3
    sol = solve_ivp(
        lambda _, y: [y[1], (-m * G * length * np.sin(y[0]) - d * y[1]) / inertia],
        (0, 3.0),
        [theta0, 0.0],
        t_eval=t,
        rtol=1e-11,
        atol=1e-12,
    )
    assert np.max(np.abs(q[:, 0] - sol.y[0])) < 1e-3 * theta0
    assert np.abs(q[-500:, 0]).max() < 0.2  # MuJoCo's 0.12 rad territory, not 1.0


@pytest.mark.parametrize("ratio", [0.8, 1.25])
def test_coulomb_friction_holds_below_breakaway_and_slides_above(ratio: float) -> None:
    """Horizontal pendulum, gravity torque m g l: held exactly if F > m g l, else it slides
    with I θ̈ = -m g l cos θ + F (sign against the motion), checked against scipy."""
    m, length = 1.0, 0.5
    tau_g = m * G * length
    friction = ratio * tau_g
    arm = ts.Arm.from_urdf(pendulum_urdf(friction=friction, mass=m, length=length), ee="bob")
    q0 = np.array([np.pi / 2])  # horizontal
    q, v = free_run(ts.Plant(arm), q0, 0.3)
    if friction > tau_g:
        assert np.all(q[:, 0] == q0[0]) and np.all(v == 0.0)  # exactly at rest: no creep
        return
    inertia = m * length**2 + 1e-3
    sol = solve_ivp(
        lambda _, y: [y[1], (-tau_g * np.sin(y[0]) + friction) / inertia],
        (0, 0.3),
        [q0[0], 0.0],
        t_eval=np.arange(len(q)) * 1e-3,
        rtol=1e-11,
        atol=1e-12,
    )
    assert np.all(v[1:, 0] < 0)  # falls, never sticks on the way
    np.testing.assert_allclose(q[:, 0], sol.y[0], atol=1e-5)


def test_friction_does_not_chatter_at_1khz_control() -> None:
    """A joint PD at 1 kHz against friction: the speed settles at exactly 0, no sign flips."""
    arm = ts.Arm.from_urdf(pendulum_urdf(friction=0.5), ee="bob", task="position")
    plant = ts.Plant(arm)
    s = plant.stepper(1e-4, 10)
    s.set_state(plant.state0([0.4]))
    speeds = []
    for _ in range(1000):
        q, v = s.q[0], s.v[0]
        tau = arm.gravity(s.q)[0] + 50.0 * (0.0 - q) - 5.0 * v
        s.advance(np.array([tau]))
        speeds.append(s.v[0])
    speeds_arr = np.array(speeds)
    assert np.all(speeds_arr[-300:] == 0.0)
    flips = np.count_nonzero(np.diff(np.sign(speeds_arr[speeds_arr != 0])))
    assert flips <= 3  # a damped approach, not chatter
    # stuck within the friction band: |K e| <= F (50 |q| <= 0.5)
    assert abs(s.q[0]) <= 0.5 / 50.0 + 1e-9


def test_iiwa_friction_holds_and_releases() -> None:
    """Seven coupled joints: F = 1.2 |g(q0)| holds the arm; F = 0.5 |g(q0)| does not."""
    arm = iiwa()
    q0 = np.array([0.4, 0.6, -0.3, -1.0, 0.5, 0.8, -0.2])
    g = np.abs(arm.gravity(q0))
    for scale, held in ((1.2, True), (0.5, False)):
        true = arm.copy()
        true.model.friction = scale * g + 1e-3
        q, v = free_run(ts.Plant(true), q0, 0.1)
        if held:
            assert np.all(v == 0.0) and np.all(q == q0)
        else:
            assert np.abs(q[-1] - q0).max() > 1e-2


def test_iiwa_free_fall_stays_within_its_limits() -> None:
    """No control, gravity on, 1.5 s: the joints hit their stops and stay at them."""
    arm = iiwa()
    plant = ts.Plant(arm)
    q0 = np.array([0.4, 0.6, -0.3, -1.0, 0.5, 0.8, -0.2])
    q, _ = free_run(plant, q0, 1.5)
    lower, upper = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    assert np.all(q >= lower - 1e-3) and np.all(q <= upper + 1e-3)
    assert np.abs(q - upper).min() < 1e-3 or np.abs(q - lower).min() < 1e-3  # a stop was hit
    q_free, _ = free_run(ts.Plant(arm, stops=False), q0, 1.5)
    assert np.any(q_free > upper + 0.1) or np.any(q_free < lower - 0.1)  # without: through


def test_energy_never_grows_with_stops() -> None:
    """Undamped double pendulum hitting ±0.6 rad stops: E_k <= E_0 (+ scheme error)."""
    arm = ts.Arm.two_link()  # the paper's arm, with tight stops
    arm.model.lowerPositionLimit = np.full(2, -0.6)
    arm.model.upperPositionLimit = np.full(2, 0.6)
    plant = ts.Plant(arm)
    q, v = free_run(plant, np.array([0.5, -0.5]), 0.6)
    energy = np.array(
        [plant.energy(ts.PlantState(a, b, np.zeros(0))) for a, b in zip(q, v, strict=True)]
    )
    scale = energy[0] - plant.energy(ts.PlantState(np.zeros(2), np.zeros(2), np.zeros(0)))
    hit = np.isclose(np.abs(q), 0.6, atol=1e-3)
    assert hit[:, 0].any() and hit[:, 1].any()  # both joints hit a stop
    assert np.max(energy - energy[0]) < 1e-4 * abs(scale)
    assert np.all(np.diff(energy) < 1e-5 * abs(scale))  # never a jump up
    assert energy[-1] < energy[0] - 0.05 * abs(scale)  # inelastic: impacts dissipate
    assert np.all(np.abs(q) <= 0.6 + 1e-3)  # within h |q̇| / 2 of the stop


@pytest.mark.parametrize("seed", range(40))
def test_projection_satisfies_its_optimality_conditions(seed: int) -> None:
    """Random SPD W, friction and bounds: every joint's impulse agrees with its velocity."""
    rng = np.random.default_rng(seed)
    n = 6
    A = rng.normal(size=(n, n))
    W = A @ A.T + 0.1 * np.eye(n)
    v_free = rng.normal(size=n)
    hf = np.abs(rng.normal(size=n)) * (rng.random(n) < 0.7)
    v_low = np.where(rng.random(n) < 0.3, -np.abs(rng.normal(size=n)) * 0.3, -np.inf)
    v_high = np.where(rng.random(n) < 0.3, np.abs(rng.normal(size=n)) * 0.3, np.inf)
    v = project_velocities(W, v_free, hf, v_low, v_high)
    p = np.linalg.solve(W, v - v_free)
    tol = 1e-9
    assert np.all(v >= v_low - tol) and np.all(v <= v_high + tol)
    for i in range(n):
        on_high, on_low = abs(v[i] - v_high[i]) < tol, abs(v[i] - v_low[i]) < tol
        if abs(v[i]) < tol:
            lo = -np.inf if on_high else -hf[i]
            hi = np.inf if on_low else hf[i]
            assert lo - tol <= p[i] <= hi + tol
        elif on_high:
            assert p[i] <= -hf[i] + tol
        elif on_low:
            assert p[i] >= hf[i] - tol
        else:
            assert p[i] == pytest.approx(-hf[i] * np.sign(v[i]), abs=tol)
    # maximal dissipation: kinetic energy (W⁻¹ metric) never grows
    assert v @ np.linalg.solve(W, v) <= v_free @ np.linalg.solve(W, v_free) + tol


def test_default_integration_is_accurate_on_iiwa() -> None:
    """1 s of free fall, undamped, stops off (the smooth dynamics: across an impact any
    scheme is first order): the default scheme is within 1e-3 rad of RK4 at 4 substeps
    (itself converged to 1e-8); one substep per 1 ms control period is 0.05 rad off."""
    arm = iiwa()
    plant = ts.Plant(arm, damping=False, stops=False)
    q0 = np.array([0.4, 0.6, -0.3, -1.0, 0.5, 0.8, -0.2])
    n = default_substeps(plant, 1e-3)
    q, _ = free_run(plant, q0, 1.0, substeps=n)
    reference, _ = free_run(plant, q0, 1.0, 4, integrator="rk4")
    assert np.abs(q[-1] - reference[-1]).max() < 1e-3
    coarse, _ = free_run(plant, q0, 1.0, substeps=1)
    assert np.abs(coarse[-1] - reference[-1]).max() > 1e-2


def test_resting_contact_shortcut_agrees_with_impulses() -> None:
    """A joint resting on its stop is held through a heavy-armature fast pass; the run
    equals the substep-by-substep impulse treatment (double pendulum on ±0.6 rad stops)."""
    arm = ts.Arm.two_link()
    arm.model.lowerPositionLimit = np.full(2, -0.6)
    arm.model.upperPositionLimit = np.full(2, 0.6)
    plant = ts.Plant(arm)
    runs = []
    for lockable in (True, False):
        s = plant.stepper(1e-4, 10)
        s._lockable = lockable
        s.set_state(plant.state0([0.5, -0.5]))
        locked, qs = 0, []
        for _ in range(800):
            locked += s._lockable and s._resting() is not None
            s.advance(np.zeros(2))
            qs.append(s.q.copy())
        runs.append((np.array(qs), locked))
    (q_a, n_locked), (q_b, _) = runs
    assert n_locked > 100  # the shortcut ran
    assert np.abs(q_a - q_b).max() < 1e-9  # released at the same substep: the same motion
