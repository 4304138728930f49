"""Controller limits (taskspace.limits) and the verdict on a run (taskspace.verdict)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace.description.two_link import two_link_urdf
from taskspace.limits import EFFORT, POSITION, VELOCITY, JointLimits, LimitShaper
from taskspace.verdict import FINAL_SHARE, POSITION_TOLERANCE, tracking

ZOO = Path("/work/shared/urdf-zoo")
_WIDE = 'lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="20"'
_TIGHT = 'lower="-0.3" upper="0.3" effort="5" velocity="0.5"'


@pytest.fixture(scope="module")
def tight() -> ts.Arm:
    """Two-link arm with ±0.3 rad, 0.5 rad/s, 5 N·m (light links: g(q) ≤ 3.3 N·m < effort)."""
    return ts.Arm.from_urdf(two_link_urdf(m1=0.3, m2=0.15).replace(_WIDE, _TIGHT), "tip", "xy")


def _run(arm: ts.Arm, limits: bool, mapping: str = "transpose", duration: float = 1.5):
    ctrl = ts.TaskSpaceController(
        arm, ts.gains.suggest(arm, mapping, dt=1e-3), mapping=mapping, limits=limits
    )
    target = arm.task_position(np.array([1.2, 0.9]))  # outside the ±0.3 rad box
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plant = ts.Plant(arm, stops=False)  # the controller alone keeps the limits
        res = ts.simulate(plant, ctrl, target, duration, 1e-3, q0=np.array([0.1, 0.2]))
    return res, [w for w in caught if issubclass(w.category, ts.LimitWarning)]


def test_tight_limits_are_kept(tight: ts.Arm) -> None:
    res, caught = _run(tight, limits=True)
    assert res.q.min() >= -0.3 - 0.02 and res.q.max() <= 0.3 + 0.02
    assert np.abs(res.torque).max() <= 5.0 + 1e-9
    assert np.abs(res.v).max() <= 0.5 * 1.1
    assert caught, "a LimitWarning is expected"
    text = str(caught[0].message)
    assert "joint1" in text and "t = " in text and "%" in text
    codes = res.limit_activity.astype(int)
    assert ((codes & POSITION) != 0).any() and ((codes & EFFORT) != 0).any()
    assert ((codes & VELOCITY) != 0).any()
    assert res.status == "limited"  # the target is outside the limits: held there


def test_without_limits_the_same_run_violates_them(tight: ts.Arm) -> None:
    res, caught = _run(tight, limits=False)
    assert res.q.max() > 1.0  # far beyond +0.3 rad
    assert np.abs(res.torque).max() > 50.0 and np.abs(res.v).max() > 2.0
    assert res.status == "limit violated"
    assert "beyond its upper limit 0.3" in str(caught[0].message)
    assert not res.limit_activity.any()


def test_effort_clip_keeps_the_acceleration_direction(tight: ts.Arm) -> None:
    """τ = bias + s (τ − bias) with the largest s ≤ 1 within ±effort."""
    shaper = LimitShaper(tight)
    bias = np.array([3.0, 0.3])
    tau, ratio = shaper.clip(np.array([23.0, -9.7]), bias)
    s = (5.0 - 3.0) / 20.0  # joint 1 binds first
    np.testing.assert_allclose(tau, bias + s * np.array([20.0, -10.0]))
    assert ratio == pytest.approx(s)  # the delivered share, for the PID's anti-windup
    assert shaper.clip(np.array([1.0, -2.0]), bias) == (pytest.approx([1.0, -2.0]), 1.0)


def test_acceleration_clamp_brakes_a_fast_joint(tight: ts.Arm) -> None:
    """A joint at its speed limit gets no further acceleration: q̈ = (v_max − q̇)/T_v."""
    shaper = LimitShaper(tight)
    q, v, dt = np.array([0.0, 0.0]), np.array([0.5, 0.0]), 1e-3
    tau0 = tight.gravity(q) + np.array([2.0, 0.0])  # accelerates joint 1 further
    tau = shaper.shape(q, v, tau0.copy(), tight.jacobian(q), dt)
    a = tight.forward_dynamics(q, v, tau)
    assert a[0] == pytest.approx(0.0, abs=1e-9)  # held at the limit speed (v_max − v = 0)
    assert shaper.codes[0] & VELOCITY
    # joint 2 (free) moves under its own commanded torque: M_22 q̈_2 = τ_2 − h_2 − M_21 q̈_1
    M = tight.mass_matrix(q)
    h = tight.rnea(q, v, np.zeros(2))
    assert M[1, 1] * a[1] == pytest.approx(tau0[1] - h[1] - M[1, 0] * a[0], rel=1e-9)


def test_limits_from_the_urdf_and_json(tight: ts.Arm) -> None:
    gen3 = _gen3()
    lim = JointLimits.from_arm(gen3)
    assert lim.effort.tolist() == [39, 39, 39, 39, 9, 9, 9]
    assert np.isinf(lim.lower).sum() == 4  # continuous joints: no position limit
    again = JointLimits.from_meta(lim.to_meta())
    np.testing.assert_array_equal(again.lower, lim.lower)
    np.testing.assert_array_equal(again.velocity, lim.velocity)
    free = JointLimits.from_arm(ts.Arm.from_example("double_pendulum_continuous"))
    assert np.isinf(free.effort).all() and np.isinf(free.velocity).all()  # URDF gives 0


def _gen3() -> ts.Arm:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ts.errors.UrdfWarning)
        return ts.Arm.from_urdf(ZOO / "gen3_2f85.urdf", ee="gen3_end_effector_link")


def test_tracked_run_is_ok_and_tolerances_scale(tight: ts.Arm) -> None:
    arm = ts.Arm.two_link()
    q0 = np.array([0.4, 0.8])
    target = arm.task_position(q0) + np.array([0.05, 0.0])
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "pinv", dt=1e-3), mapping="pinv")
    res = ts.simulate(ts.Plant(arm), ctrl, target, 2.0, 1e-3, q0=q0)
    ok, parts = tracking(res)
    p = parts["position"]
    assert p["scale"] == pytest.approx(0.05, rel=1e-9)
    assert p["final_tolerance"] == pytest.approx(max(POSITION_TOLERANCE, FINAL_SHARE * 0.05))
    assert ok and res.status == "ok", res.verdict().message
    short = res.truncated(50)  # 49 ms: still on the way
    assert short.status == "not converged"
    assert "did not track" in short.verdict().message


def test_gen3_lite_pinv_from_the_singular_neutral_is_not_ok() -> None:
    """The issue's case: pinv at Gen3-lite's straight-up neutral (σ_min ≈ 1e-17)."""
    from taskspace.studies.compare import compare_mappings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = ts.Arm.from_urdf(ZOO / "gen3_lite.urdf", ee="end_effector_link", task="pose")
        comp = compare_mappings(
            arm, mappings=["pinv"], duration=3.0, q0=arm.neutral(), limits=False
        )
    row = comp.rows[0]
    assert row.peak_joint_speed > 100.0 and row.final_error > 1.0  # it blew up
    assert row.status == "diverged"
    assert "near-singular Jacobian" in row.message and "dls" in row.message


def test_singular_start_with_inverse_is_singular() -> None:
    arm = ts.Arm.two_link()
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "inverse", dt=1e-3), "inverse")
    with pytest.raises(ts.SingularJacobianError) as info:
        ts.simulate(ts.Plant(arm), ctrl, [1.0, 0.5], 0.1, 1e-3, q0=np.zeros(2))
    res = info.value.result  # type: ignore[attr-defined]
    assert res.meta["stopped"]["error"] == "SingularJacobianError"
    assert res.status == "singular"


def test_saved_result_keeps_its_verdict(tight: ts.Arm, tmp_path: Path) -> None:
    res, _ = _run(tight, limits=True, duration=0.3)
    back = ts.Result.load(res.save(tmp_path / "run"))
    np.testing.assert_array_equal(back.limit_activity, res.limit_activity)
    assert back.status == res.status
