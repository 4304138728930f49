"""The compiled loop's plant extras equal the Python loop: current limit, RK4, stops, friction.

Each case is run by the compiled loop (forced) and by the Python loop (the reference) and
every logged series, the metadata and the controller's state are compared to 1e-12
(:func:`test_compiled._assert_equal`). The cases still not covered fall back to the Python
loop with their reason in ``Result.meta["loop"]``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from test_compiled import (  # the shared helpers (and the fixture comparing with the loop as it is)
    _arm,
    _assert_equal,
    _both,
    _close,
    _current_reference,  # noqa: F401
    _two_link,
    needs_ext,
)

import taskspace as ts
from taskspace.trajectories import paper_two_link, paper_two_link_start_q

MAPPINGS = ["transpose", "inverse", "pinv", "dls"]


def _limited_motor(max_current: float) -> ts.DCMotor:
    return dataclasses.replace(ts.DCMotor.paper_default(), max_current=max_current)


def _pmdc(
    mapping: str, max_current: float | None, anti_windup: str = "conditional", own: bool = False
) -> Any:
    """The paper case (PMDC motors, stiff gains, a 0.2/-0.3 rad start offset).

    ``own``: the controller's own motor models, without the plant's current limit.
    """

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("two_link")
        motor = ts.DCMotor.paper_default() if max_current is None else _limited_motor(max_current)
        plant = ts.Plant(arm, motors=[motor] * 2)
        pid = ts.PID(2000.0, 10000.0, 100.0, anti_windup=anti_windup)  # type: ignore[arg-type]
        nominal = [ts.DCMotor.paper_default()] * 2 if own else None
        ctrl = ts.TaskSpaceController(arm, pid, mapping, limits=False, motors=nominal)
        return plant, ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


_Q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.3])


def _pair(make: Any, duration: float, **kwargs: Any) -> tuple[ts.Result, ts.Result]:
    fast, slow = _both(make, duration, **kwargs)
    _assert_equal(fast, slow)
    return fast, slow


@needs_ext
@pytest.mark.parametrize("mapping", MAPPINGS)
def test_plant_current_limit_equals_python_loop(mapping: str) -> None:
    """The plant's motors clip |i| at 3 A each substep (the controller's models do not)."""
    anti_windup = "back_calculation" if mapping in ("inverse", "transpose") else "conditional"
    fast, _ = _pair(_pmdc(mapping, 3.0, anti_windup, own=True), 0.3, q0=_Q0)
    assert np.abs(fast.current).max() == 3.0  # the plant's limit acted (clipped exactly)


@needs_ext
def test_plant_and_controller_current_limits_equal_python_loop() -> None:
    """The controller's models (the plant's) clip i* at 3 A too: ratio and back-calculation."""
    _pair(_pmdc("inverse", 3.0, "back_calculation"), 0.3, q0=_Q0)


@needs_ext
@pytest.mark.parametrize("mapping", MAPPINGS)
def test_rk4_torque_plant_equals_python_loop(mapping: str) -> None:
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, _ = _pair(
        _two_link(mapping, False, joint_damping=0.3), 0.2, q0=q0, integrator="rk4", substeps=2
    )
    assert float(np.max(np.abs(fast.error[-20:]))) < 0.05  # it tracks


@needs_ext
@pytest.mark.parametrize(("mapping", "max_current"), [("transpose", None), ("dls", 3.0)])
def test_rk4_pmdc_plant_equals_python_loop(mapping: str, max_current: float | None) -> None:
    fast, _ = _pair(_pmdc(mapping, max_current, own=True), 0.2, q0=_Q0, integrator="rk4")
    if max_current is not None:
        assert np.abs(fast.current).max() == max_current  # the plant's limit acted


def _panda_damped() -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("panda")
        q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
        x0 = arm.task_position(q0)
        ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=2.0)
        return ts.Plant(arm), ctrl, x0 + np.array([0.03, -0.02, 0.02])

    return make


@needs_ext
def test_rk4_panda_with_plant_damping_equals_python_loop() -> None:
    """RK4 takes the URDF damping explicitly (not in the armature)."""
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    _pair(_panda_damped(), 0.05, q0=q0, integrator="rk4", substeps=2)


_PANDA_Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 2.85])  # joint 7 0.05 rad below its stop


def _falling_panda(friction: float) -> Any:
    """No torque but gravity off: the Panda falls; joint 7 reaches its upper stop."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = ts.Arm.from_example("panda")
        arm.model.friction = np.full(arm.nv, friction)
        ctrl = ts.TaskSpaceController(arm, ts.PID(0.0), "transpose", gravity=False, limits=False)
        return ts.Plant(arm), ctrl, arm.task_position(_PANDA_Q0)

    return make


def _on_stop(res: ts.Result) -> bool:
    """Did a joint end up on one of its stops (within 1e-9, the stop impulse acted)?"""
    model = ts.Arm.from_example("panda").model
    lo, up = model.lowerPositionLimit, model.upperPositionLimit
    return bool(np.any((res.q[1:] >= up - 1e-9) | (res.q[1:] <= lo + 1e-9)))


def _rests_on_stop(res: ts.Result) -> bool:
    """Did a joint rest on a stop (exactly still there: the locked period)?"""
    model = ts.Arm.from_example("panda").model
    lo, up = model.lowerPositionLimit, model.upperPositionLimit
    on = (res.q[1:] >= up - 1e-9) | (res.q[1:] <= lo + 1e-9)
    return bool(np.any(on & (res.v[1:] == 0.0)))


@needs_ext
def test_rk4_reaching_a_stop_equals_python_loop() -> None:
    """RK4 takes the stop impulses substep by substep (no hand-over)."""
    fast, _ = _pair(_falling_panda(0.0), 0.3, q0=_PANDA_Q0, integrator="rk4", substeps=2)
    assert _on_stop(fast)


@needs_ext
def test_friction_with_a_stop_reached_equals_python_loop() -> None:
    """RK4: friction and stops are both impulses of the substep."""
    fast, _ = _pair(_falling_panda(0.02), 0.5, q0=_PANDA_Q0, integrator="rk4", substeps=2)
    assert _on_stop(fast)


def _sticking(mapping: str, motors: bool, friction: float, max_current: float | None) -> Any:
    """The two-link arm with Coulomb friction on the paper path (it sticks and slips)."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = ts.Arm.two_link()
        arm.model.friction = np.full(arm.nv, friction)
        motor = ts.DCMotor.paper_default() if max_current is None else _limited_motor(max_current)
        plant = ts.Plant(arm, motors=[motor] * 2 if motors else None)
        nominal = [ts.DCMotor.paper_default()] * 2 if motors else None
        ctrl = ts.TaskSpaceController(arm, ts.PID(400.0, 0.0, 40.0), mapping, motors=nominal)
        return plant, ctrl, paper_two_link(1.0, 0.5, 0.6)

    return make


def _stuck_samples(res: ts.Result) -> int:
    """Samples after the start with a joint exactly at rest (friction holding it)."""
    return int(np.count_nonzero(res.v[1:] == 0.0))


_Q0_OFF = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])


@needs_ext
@pytest.mark.parametrize("mapping", MAPPINGS)
def test_coulomb_friction_rk4_torque_plant_equals_python_loop(mapping: str) -> None:
    make = _sticking(mapping, False, 3.0, None)
    fast, _ = _pair(make, 0.7, q0=_Q0_OFF, integrator="rk4", substeps=2)
    assert _stuck_samples(fast) > 0  # it stuck (stick-slip, not only sliding)


@needs_ext
@pytest.mark.parametrize(("mapping", "max_current"), [("transpose", None), ("pinv", 3.0)])
def test_coulomb_friction_rk4_pmdc_plant_equals_python_loop(
    mapping: str, max_current: float | None
) -> None:
    make = _sticking(mapping, True, 3.0, max_current)
    fast, _ = _pair(make, 0.7, q0=_Q0_OFF, integrator="rk4")
    if max_current is None:
        assert _stuck_samples(fast) > 0
    else:
        assert np.abs(fast.current).max() == max_current  # the plant's limit acted


@needs_ext
def test_coulomb_friction_with_the_default_scheme_falls_back_with_the_reason() -> None:
    """The default scheme's stopped joints keep a rounding-size q̇_n whose sign picks the
    sliding friction of the next midpoint: not reproducible to 1e-12, so Python runs it."""
    plant, ctrl, traj = _sticking("transpose", False, 3.0, None)()
    res = ts.simulate(plant, ctrl, traj, 0.02, q0=_Q0_OFF)
    reason = "the plant has Coulomb joint friction with integrator='semi-implicit'"
    assert res.meta["loop"] == {"kind": "python", "reason": reason}
    with pytest.raises(ts.ParameterError, match="Coulomb joint friction"):
        ts.simulate(plant, ctrl, traj, 0.02, q0=_Q0_OFF, loop="compiled")


@needs_ext
def test_a_stop_reached_and_rested_on_equals_python_loop() -> None:
    """The default scheme: the period across the stop redone substep by substep, the
    periods near it substep-wise, then the joint resting on it (the locked model)."""
    fast, _ = _pair(_falling_panda(0.0), 0.5, q0=_PANDA_Q0)
    assert _rests_on_stop(fast)


@needs_ext
def test_continuous_joints_fall_back_with_the_reason() -> None:
    arm = ts.Arm.from_example("double_pendulum_continuous")
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0), "transpose")
    target = arm.task_position(arm.neutral())
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.02)
    assert res.meta["loop"]["kind"] == "python"
    assert "joints other than revolute/prismatic" in res.meta["loop"]["reason"]
    with pytest.raises(ts.ParameterError, match="joints other than revolute/prismatic"):
        ts.simulate(ts.Plant(arm), ctrl, target, 0.02, loop="compiled")


@needs_ext
def test_a_case_met_mid_run_hands_over_to_python() -> None:
    """J⁻¹ past its max_condition mid-run (its fallback then maps): redone by Python."""
    arm = _arm("two_link")
    q0 = np.array([0.3, 1.2])  # towards the stretched arm
    traj = ts.trajectories.MinJerk(
        arm.task_position(q0), arm.task_position(np.array([0.3, 0.15])), 0.2
    )
    runs = []
    for loop in ("auto", "python"):
        mapping = ts.Inverse(max_condition=20.0, fallback=ts.Transpose())
        ctrl = ts.TaskSpaceController(arm, ts.PID(400.0, 0.0, 40.0), mapping)
        runs.append(ts.simulate(ts.Plant(arm), ctrl, traj, 0.3, q0=q0, loop=loop))
    res, ref = runs
    assert res.meta["loop"]["kind"] == "python"
    assert "max_condition; rerun by the Python loop" in res.meta["loop"]["reason"]
    assert "t = 0.2" in res.meta["loop"]["reason"]  # mid-run, not at the start
    _close("q", res.q, ref.q)
