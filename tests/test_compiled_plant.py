"""The compiled loop's plant extras equal the Python loop: motor current limit, RK4.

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


@needs_ext
def test_rk4_reaching_a_stop_hands_over_to_python() -> None:
    arm = _arm("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 2.85])  # joint 7 0.05 rad below its stop
    ctrl = ts.TaskSpaceController(arm, ts.PID(0.0), "transpose", gravity=False, limits=False)
    target = arm.task_position(q0)
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.3, q0=q0, integrator="rk4", substeps=2)
    assert res.meta["loop"]["kind"] == "python"
    assert "position stop; rerun by the Python loop" in res.meta["loop"]["reason"]
    ref = ts.simulate(
        ts.Plant(arm), ctrl, target, 0.3, q0=q0, integrator="rk4", substeps=2, loop="python"
    )
    _close("q", res.q, ref.q)


@needs_ext
def test_coulomb_friction_falls_back_with_the_reason() -> None:
    arm = ts.Arm.two_link()
    arm.model.friction = np.full(arm.nv, 0.05)
    ctrl = ts.TaskSpaceController(arm, ts.PID(100.0), "transpose")
    target = arm.task_position(np.array([0.3, 0.4]))
    res = ts.simulate(ts.Plant(arm), ctrl, target, 0.02)
    assert res.meta["loop"] == {
        "kind": "python",
        "reason": "the plant has Coulomb joint friction",
    }
    with pytest.raises(ts.ParameterError, match="Coulomb joint friction"):
        ts.simulate(ts.Plant(arm), ctrl, target, 0.02, loop="compiled")
