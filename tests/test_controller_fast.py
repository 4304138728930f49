"""The controller's fast paths give the same bits as the checked / array reference paths.

* the pose error without re-validation (``TaskRows.difference``) against
  ``Arm.task_difference``, and a closed loop driven through the fast path against the same
  loop driven through the checked path;
* the joint-limit tests on Python floats (``LimitShaper.shape`` / ``clip``) against the
  array form written out here from the module's equations, over states that are idle,
  braked, near a position limit and effort-clipped;
* the Jacobian taken from the simulation's measurement pass over a true arm of the same
  kinematics against the controller's own pass (and its input checks), and never for a
  measurement the loop did not make;
* the OSC's symmetric M and damped Λ, and the SO(3) rates of the pose trajectories,
  against their array forms.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace._numerics import symmetric_from_upper
from taskspace.controller_base import Controller, Measurement
from taskspace.limits import (
    EFFORT,
    POSITION,
    POSITION_TIME_PERIODS,
    VELOCITY,
    VELOCITY_PERIODS,
    JointLimits,
    LimitShaper,
)
from taskspace.osc import THRESHOLD, damped_inverse
from taskspace.start import start_configuration
from taskspace.tasks import TaskRows
from taskspace.trajectories import Reference, so3


class _Checked(Controller):
    """Hands the inner controller its reference as lists: the checked pose-error path."""

    def __init__(self, inner: ts.TaskSpaceController) -> None:
        self.inner = inner

    def reset(self, plant: object) -> None:
        self.inner.reset(plant)
        self.output = self.inner.output

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        slow = Reference(ref.x.tolist(), ref.xd, ref.xdd)  # type: ignore[arg-type]
        return self.inner.step(meas, slow, dt)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_pose_loop_is_bit_identical_to_the_checked_path(arms, name: str) -> None:
    arm = arms(name, task="pose")
    q0 = start_configuration(arm)
    x0 = arm.task_position(q0)
    target = ts.trajectories.MinJerk(x0, x0 + np.array([0.05, -0.03, 0.04, 0.3, -0.2, 0.25]), 0.15)
    runs = []
    for wrap in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose", dt=1e-3))
        c: Controller = _Checked(ctrl) if wrap else ctrl
        runs.append(ts.simulate(ts.Plant(arm), c, target, 0.2, 1e-3, q0=q0, loop="python"))
    fast, checked = runs
    assert np.abs(fast.error).max() > 1e-3  # the loop really tracks a moving pose
    for field in ("q", "v", "torque", "error", "x"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(checked, field))


def test_pose_difference_equals_task_difference(arms) -> None:
    arm = arms("ur5", task="pose")
    rng = np.random.default_rng(3)
    for _ in range(50):
        xa, xb = arm.task_position(arm.random_configuration(rng)), rng.normal(size=6)
        xb[3:] *= 3.0 / np.linalg.norm(xb[3:])  # near π: log₃ chooses the branch
        expected = arm.task_difference(xa, xb)
        np.testing.assert_array_equal(arm.rows.difference(xa, xb), expected)
        out = np.empty(6)
        assert arm.rows.difference(xa, xb, out=out) is out
        np.testing.assert_array_equal(out, expected)
        # the error is the world rotation from b to a: exp(e_ω) R_b = R_a
        Ra = pin.exp3(xa[3:])
        np.testing.assert_allclose(pin.exp3(expected[3:]) @ pin.exp3(xb[3:]), Ra, atol=1e-12)


def test_pose_difference_with_permuted_angular_rows() -> None:
    """Rows [ωz, ωy, ωx] hold the rotation vector permuted: the error is permuted alike."""
    standard, permuted = TaskRows([0, 1, 2, 3, 4, 5]), TaskRows([0, 1, 2, 5, 4, 3])
    first = TaskRows([3, 4, 5, 0, 1, 2])  # orientation rows first
    order, swap = [0, 1, 2, 5, 4, 3], [3, 4, 5, 0, 1, 2]
    rng = np.random.default_rng(4)
    for _ in range(20):
        xa, xb = rng.normal(size=6), rng.normal(size=6)
        e = standard.difference(xa, xb)
        assert np.abs(e[3:] - (xa - xb)[3:]).max() > 1e-6  # log₃(R_a R_bᵀ), not θ_a − θ_b
        np.testing.assert_array_equal(permuted.difference(xa[order], xb[order]), e[order])
        np.testing.assert_array_equal(first.difference(xa[swap], xb[swap]), e[swap])


def test_pose_fast_path_still_rejects_a_bad_reference(arms) -> None:
    arm = arms("ur5", task="pose")
    ctrl = ts.TaskSpaceController(arm, ts.PID(10.0), limits=False)
    ctrl.reset(output="torque")
    q = start_configuration(arm)
    x = arm.task_position(q)
    meas = Measurement(0.0, q, np.zeros(arm.nv), x)
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(ts.errors.NonFiniteError, match="xa"):
        ctrl.step(meas, Reference(bad, np.zeros(6), np.zeros(6)), 1e-3)
    with pytest.raises(ts.errors.DimensionError):
        ctrl.step(meas, Reference(x[:5], np.zeros(6), np.zeros(6)), 1e-3)


# ----------------------------------------------------------------- limits, array form


def _clamp_reference(shaper, q, v, tau, a, a_lo, a_hi):
    """The acceleration clamp of the module docstring on arrays (np.ix_ sub-blocks)."""
    model, data = shaper.arm.model, shaper.arm.model.createData()
    nv = shaper.arm.nv
    held = np.zeros(nv, dtype=bool)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = np.array(pin.rnea(model, data, q, v, np.zeros(nv)))
    scale = np.maximum(a_hi - a_lo, 1e-12)
    for _ in range(nv):
        excess = np.where(held, 0.0, np.maximum(a - a_hi, a_lo - a) / scale)
        worst = int(np.argmax(excess))
        if excess[worst] <= 0.0:
            break
        held[worst] = True
        a[worst] = min(max(a[worst], a_lo[worst]), a_hi[worst])
        free = ~held
        if not free.any():
            break
        rhs = tau[free] - h[free] - M[np.ix_(free, held)] @ a[held]
        a[free] = np.linalg.solve(M[np.ix_(free, free)], rhs)
    return np.clip(a, a_lo, a_hi), held


def _shape_reference(shaper: LimitShaper, q, v, tau, J, dt):
    """Stages 1-2 on arrays; returns (tau, codes)."""
    codes = np.zeros(shaper.arm.nv, dtype=np.int8)
    model, data = shaper.arm.model, shaper.arm.model.createData()
    theta = q[shaper._q_all]
    pos = shaper._pos_v
    if shaper.redundant and pos.size:
        near = (theta[pos] < shaper._lo_in) | (theta[pos] > shaper._hi_in)
        if near.any():
            tau = tau + shaper._null_space_spring(q, theta[pos], v, near, J, dt)
            codes |= shaper.codes
    inv_tp = 1.0 / (POSITION_TIME_PERIODS * dt)
    vel = shaper.limits.velocity
    v_max = np.minimum(vel, (shaper._hi_all - theta) * inv_tp)
    v_min = np.maximum(-vel, (shaper._lo_all - theta) * inv_tp)
    t_v = VELOCITY_PERIODS * dt
    a = pin.aba(model, data, q, v, tau)
    reach = v + t_v * a
    if not ((reach > v_max) | (reach < v_min)).any():
        return tau, codes
    a_hi, a_lo = (v_max - v) / t_v, (v_min - v) / t_v
    clamped, hit = _clamp_reference(shaper, q, v, tau, np.array(a), a_lo, a_hi)
    by_position = (v_max < vel) | (v_min > -vel)
    codes[hit & by_position] |= POSITION
    codes[hit & ~by_position] |= VELOCITY
    return np.array(pin.rnea(model, data, q, v, clamped)), codes


def _states(arm: ts.Arm, rng: np.random.Generator):
    """(q, v, tau): idle, near a position limit, at the speed limit, huge torques."""
    lim = JointLimits.from_arm(arm)
    vel = np.where(np.isfinite(lim.velocity), lim.velocity, 3.0)
    g = arm.gravity(start_configuration(arm))
    for k in range(60):
        theta = rng.uniform(np.maximum(lim.lower, -3.0), np.minimum(lim.upper, 3.0))
        v = rng.uniform(-0.05, 0.05, arm.nv) * vel
        if k % 4 == 1:  # at a position limit and moving into it
            j = rng.integers(arm.nv)
            theta[j] = lim.upper[j] - rng.uniform(0.0, 0.05) if np.isfinite(lim.upper[j]) else 0.0
            v[j] = 0.9 * vel[j]
        if k % 4 == 2:  # near the speed limit
            v = rng.uniform(-0.99, 0.99, arm.nv) * vel
        scale = 300.0 if k % 4 == 3 else 3.0  # k % 4 == 3: beyond the effort limits
        yield arm.q_from_angles(theta), v, g + rng.normal(scale=scale, size=arm.nv)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_limit_shaper_equals_the_array_form(arms, name: str) -> None:
    arm = arms(name)
    shaper = LimitShaper(arm)
    rng = np.random.default_rng(7)
    seen = 0
    for q, v, tau in _states(arm, rng):
        J = arm.jacobian(q)
        shaper.codes[:] = 0  # the reference's null-space term writes its bits here
        expected, codes = _shape_reference(shaper, q, v, tau.copy(), J, 1e-3)
        got = shaper.shape(q, v, tau.copy(), J, 1e-3)
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(shaper.codes, codes)
        assert shaper.acted == bool(codes.any())
        bias = arm.gravity(q)
        wanted = expected.copy()
        clipped, s = shaper.clip(got, bias)
        eff = shaper.limits.effort
        over = np.abs(wanted) > eff
        if over.any():  # τ = bias + s (τ − bias), then per joint within ±effort
            d = wanted - bias
            room = np.where(d > 0, (eff - bias) / d, np.where(d < 0, (-eff - bias) / d, np.inf))
            s_ref = float(np.clip(np.min(room[over]), 0.0, 1.0))
            assert s == s_ref < 1.0
            np.testing.assert_array_equal(clipped, np.clip(bias + s_ref * d, -eff, eff))
            assert (shaper.codes[over] & EFFORT).all() and shaper.acted
        else:
            assert s == 1.0 and clipped is got
        seen |= int(np.bitwise_or.reduce(shaper.codes))
    assert seen == EFFORT | VELOCITY | POSITION  # every stage was exercised


# ------------------------------------------------------- OSC and SO(3) kernels, array form


def test_symmetric_from_upper_equals_the_triu_sum() -> None:
    rng = np.random.default_rng(11)
    for n in (1, 2, 6, 7):
        M = rng.normal(size=(n, n))
        M[rng.random((n, n)) < 0.3] = -0.0  # signed zeros become 0.0, as in the sum
        expected = np.triu(M) + np.triu(M, 1).T
        got = symmetric_from_upper(M)
        np.testing.assert_array_equal(got, expected)
        assert not np.signbit(got[got == 0.0]).any()
        np.testing.assert_array_equal(got, got.T)


def test_damped_inverse_equals_the_array_form() -> None:
    rng = np.random.default_rng(12)
    for scale in (1.0, 1e-4, 1e-7):  # exact, partly damped, all damped
        B = rng.normal(size=(6, 6))
        V = np.linalg.qr(B)[0]
        A = (V * np.array([1.0, 0.5, 0.2, scale, scale, 1e-9])) @ V.T
        d = np.sqrt(np.maximum(np.diag(A), 1e-300))
        dd = np.outer(d, d)
        s, W = np.linalg.eigh(A / dd)
        exact = 1.0 / np.maximum(s, THRESHOLD)
        inv = np.where(s >= THRESHOLD, exact, np.maximum(s, 0.0) / THRESHOLD**2)
        np.testing.assert_array_equal(damped_inverse(A), (W * inv) @ W.T / dd)


def _world_rates_reference(phi, phid, phidd):
    """ω, ω̇ of R = exp(φ) R₀ with both coefficient forms and np.where (the array form)."""
    theta = np.linalg.norm(phi, axis=1)
    small = theta < 0.1
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    c, s = np.cos(t), np.sin(t)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2**3 / 40320.0, (1.0 - c) / t**2)
    b = np.where(
        small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0, (t - s) / t**3
    )
    da = np.where(
        small,
        -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2**3 / 453600.0,
        (t * s - 2.0 * (1.0 - c)) / t**4,
    )
    db = np.where(
        small,
        -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2**3 / 4989600.0,
        ((1.0 - c) * t - 3.0 * (t - s)) / t**5,
    )
    a, b, da, db = (x[:, None] for x in (a, b, da, db))
    cross = np.cross(phi, phid)
    omega = phid + a * cross + b * np.cross(phi, cross)
    rate = np.einsum("ij,ij->i", phi, phid)[:, None]
    jdot = da * rate * cross + db * rate * np.cross(phi, cross) + b * np.cross(phid, cross)
    alpha = phidd + a * np.cross(phi, phidd) + b * np.cross(phi, np.cross(phi, phidd)) + jdot
    return omega, alpha


@pytest.mark.parametrize("angles", ["small", "large", "mixed"])
def test_world_rates_equal_the_array_form(angles: str) -> None:
    rng = np.random.default_rng(13)
    phi, phid, phidd = (rng.normal(size=(8, 3)) for _ in range(3))
    size = {"small": [0.05] * 8, "large": [2.0] * 8, "mixed": [0.05, 2.0] * 4}[angles]
    phi *= np.array(size)[:, None] / np.linalg.norm(phi, axis=1)[:, None]
    got, want = so3.world_rates(phi, phid, phidd), _world_rates_reference(phi, phid, phidd)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    one = so3.world_rates(phi[:1], phid[:1], phidd[:1])  # one sample, as a controller's loop
    np.testing.assert_array_equal(one[1], want[1][:1])


class _Unshared(ts.TaskSpaceController):
    """Never takes the loop's Jacobian: its own kinematic pass and the input checks."""

    def _share_measurement(self, kinematics: object, true_arm: ts.Arm) -> bool:
        return False


class _Offset(ts.TaskSpaceController):
    """Steps on a measurement it changed (``q + 1e-3``): the loop's pass must not be used."""

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        return super().step(Measurement(meas.t, meas.q + 1e-3, meas.v, meas.x), ref, dt)


class _OffsetUnshared(_Offset, _Unshared):
    pass


def _share_case(name: str, arms) -> tuple[ts.Plant, ts.Arm, ts.Trajectory, np.ndarray, float]:
    if name == "panda":
        arm = arms("panda")
        q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        x0 = arm.task_position(q0)
        traj = ts.trajectories.MinJerk(x0, x0 + np.array([0.05, -0.03, 0.04]), 0.15)
        return ts.Plant(arm), arm, traj, q0, 2.0
    arm = ts.Arm.two_link()
    traj = ts.trajectories.paper_two_link()
    motors = [ts.DCMotor.paper_default()] * 2 if name == "pmdc" else None
    return ts.Plant(arm, motors), arm, traj, traj.start_q(), 0.0


@pytest.mark.parametrize("name", ["two_link", "pmdc", "panda"])
@pytest.mark.parametrize("limits", [False, True])
def test_shared_measurement_pass_is_bit_identical(arms, name: str, limits: bool) -> None:
    """J from the loop's pass over the true arm = the controller's own pass, bit for bit."""
    plant, arm, traj, q0, damping = _share_case(name, arms)
    runs = []
    for cls in (ts.TaskSpaceController, _Unshared):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pid = ts.gains.suggest(arm, "transpose") if name != "pmdc" else ts.PID(2000, 1e4, 100)
        ctrl = cls(arm, pid, joint_damping=damping, limits=limits)
        runs.append(ts.simulate(plant, ctrl, traj, 0.2, 1e-3, q0=q0, loop="python"))
        assert (ctrl._shared is None) == (cls is _Unshared)  # the loop's pass, or its own
    shared, own = runs
    assert np.abs(shared.error).max() > 1e-6
    for field in ("q", "v", "torque", "voltage", "current", "error", "x", "det_j"):
        np.testing.assert_array_equal(getattr(shared, field), getattr(own, field))


def test_shared_pass_only_for_the_measurement_it_was_made_for(arms) -> None:
    """A step on a changed ``q`` computes its own J (the loop's would be at the true q)."""
    plant, arm, traj, q0, damping = _share_case("panda", arms)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pid = ts.gains.suggest(arm, "transpose")
    runs = []
    for cls in (_Offset, _OffsetUnshared):
        ctrl = cls(arm, pid, joint_damping=damping)
        runs.append(ts.simulate(plant, ctrl, traj, 0.1, 1e-3, q0=q0, loop="python"))
    for field in ("q", "torque"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))


def test_same_kinematics_ignores_the_armature_not_the_links() -> None:
    from taskspace._controller_setup import same_kinematics

    arm = ts.Arm.two_link()
    assert same_kinematics(arm, ts.Plant(arm).arm)
    assert same_kinematics(arm, ts.Plant(arm, [ts.DCMotor.paper_default()] * 2).arm)
    assert not same_kinematics(arm, ts.Arm.two_link(l2=0.505))
    assert not same_kinematics(arm, ts.Arm.two_link(task=[0]))
    ctrl = ts.TaskSpaceController(arm, ts.PID(1.0))
    longer = ts.Plant(ts.Arm.two_link(l2=0.505))
    ts.simulate(longer, ctrl, ts.trajectories.paper_two_link(), 0.01, 1e-3, loop="python")
    assert ctrl._shared is None  # the true arm differs: the controller's own pass


def test_motor_voltage_on_floats_equals_the_array_form() -> None:
    """The voltage law joint by joint on floats: the same u and delivered share, bit for bit."""
    from taskspace._controller_drive import motor_rows, motor_voltage
    from taskspace.motor import stack_motors

    rng = np.random.default_rng(7)
    motors = [ts.DCMotor.paper_default(), ts.DCMotor.paper_default(), ts.DCMotor.paper_default()]
    m = stack_motors(motors, 3)._replace(
        max_voltage=np.array([40.0, 1e-3, np.inf])
    )  # > 0 (DCMotor)
    rows = motor_rows(m)
    clipped = 0
    for scale in (1e-3, 1.0, 30.0, 1e3, 1e6):
        for _ in range(300):
            tau, v = rng.standard_normal(3) * scale, rng.standard_normal(3) * scale
            if rng.random() < 0.05:
                tau[rng.integers(3)] = np.nan
            u_ref, share_ref = motor_voltage(tau, v, m, False)
            u, share = motor_voltage(tau, v, m, False, rows)
            np.testing.assert_array_equal(u, u_ref)
            assert np.signbit(u).tolist() == np.signbit(u_ref).tolist()
            assert share == share_ref
            clipped += share < 1.0
    assert clipped > 100  # the clip and the share were exercised
