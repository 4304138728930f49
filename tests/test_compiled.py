"""The compiled closed loop equals the Python loop; the fallbacks and their reasons.

Every logged series of a compiled run is compared with the Python loop's run of the same
simulation (``loop="python"``, the reference) to 1e-12 (relative to the series' size).
Without the extension ``taskspace_loop`` these tests skip, unless
``TASKSPACE_REQUIRE_COMPILED=1`` (CI builds the extension and sets it): then they fail.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest

import taskspace as ts
import taskspace.compiled as compiled
from taskspace.compiled import check_loop, extension, reference_fingerprint
from taskspace.limits import JointLimits
from taskspace.result import _ARRAYS
from taskspace.trajectories import MinJerk, paper_two_link, paper_two_link_start_q

_MODULE, _WHY = extension()
REQUIRED = os.environ.get("TASKSPACE_REQUIRE_COMPILED") == "1"
needs_ext = pytest.mark.skipif(
    _MODULE is None and not REQUIRED, reason=f"compiled loop unavailable: {_WHY}"
)
SERIES = _ARRAYS  # every series a Result logs
_ARMS: dict[str, ts.Arm] = {}
_CHECKED = compiled.CHECKED  # before the fixture below replaces it


@pytest.fixture(autouse=True)
def _current_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    """Compare with the Python loop as it is now, even before ``CHECKED`` is updated."""
    monkeypatch.setattr(compiled, "CHECKED", reference_fingerprint())


def test_the_checked_python_loop_is_the_current_one() -> None:
    """The compiled loop was confirmed against this Python loop (else "auto" uses Python)."""
    now = reference_fingerprint()
    assert _CHECKED == now or (_MODULE is None and not REQUIRED), (
        f"the Python loop's code changed (fingerprint {now}, checked {_CHECKED}): if "
        f"the equality tests in this file pass, set taskspace.compiled.CHECKED = {now!r}"
    )


def _arm(name: str) -> ts.Arm:
    if name not in _ARMS:
        _ARMS[name] = ts.Arm.two_link() if name == "two_link" else ts.Arm.from_example(name)
    return _ARMS[name]


def _close(name: str, a: np.ndarray, b: np.ndarray) -> None:
    """``a == b`` to 1e-12 of the series' size (NaN where the other is NaN)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, name
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
    finite = ~np.isnan(b)
    scale = 1.0 + (float(np.max(np.abs(b[finite]))) if finite.any() else 0.0)
    np.testing.assert_allclose(a[finite], b[finite], rtol=0.0, atol=1e-12 * scale, err_msg=name)


def _both(make: Any, *args: Any, **kwargs: Any) -> tuple[ts.Result, ts.Result]:
    """The same run by the compiled loop (forced) and by the Python loop."""
    plant, ctrl, traj = make()
    fast = ts.simulate(plant, ctrl, traj, *args, loop="compiled", **kwargs)
    plant, ctrl, traj = make()
    slow = ts.simulate(plant, ctrl, traj, *args, loop="python", **kwargs)
    return fast, slow


def _assert_equal(fast: ts.Result, slow: ts.Result) -> None:
    assert fast.meta["loop"]["kind"] == "compiled", fast.meta["loop"]
    assert slow.meta["loop"]["kind"] == "python"
    assert len(fast) == len(slow)
    for name in SERIES:
        _close(name, getattr(fast, name), getattr(slow, name))
    _close("limit_activity", fast.limit_activity, slow.limit_activity)
    _same_condition(fast.meta["max_condition"], slow.meta["max_condition"])
    _same_meta(
        {k: v for k, v in fast.meta.items() if k not in ("loop", "max_condition")},
        {k: v for k, v in slow.meta.items() if k not in ("loop", "max_condition")},
    )


def _same_condition(a: float | None, b: float | None) -> None:
    """The largest condition number κ of a run, to the accuracy both loops compute it with.

    Both take κ = sqrt(λ_max/λ_min) from the eigenvalues of J Jᵀ (numpy's LAPACK in the
    Python loop, Eigen in C++). An eigen-solver gives λ_min only to an absolute ~eps λ_max
    (and forming J Jᵀ rounds as much), so two solvers agree on κ to a relative
    ~eps κ²/2, not to eps: the tolerance is 1e-12 plus 16 eps κ² (κ = 10: 3.6e-13 more,
    κ = 10³: 3.6e-9; the bound holds for Gram matrices of up to 6 x 6 with room: the 2 x 2
    closed form of ``ext/src/measures.hpp`` was seen within 1.1 eps κ² of LAPACK's).
    """
    if b is None or b == 1e300:  # no finite sample, or a singular J: the same verdict
        assert a == b
        return
    assert a is not None
    rel = 1e-12 + 16.0 * np.finfo(float).eps * b * b
    assert a == pytest.approx(b, rel=rel), (a, b, rel)


def _same_meta(a: Any, b: Any) -> None:
    """Equal metadata; floats derived from the series (e.g. max_condition) to 1e-12."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and a.keys() == b.keys()
        for key in b:
            _same_meta(a[key], b[key])
    elif isinstance(b, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same_meta(x, y)
    elif isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12, nan_ok=True)
    else:
        assert a == b


def _two_link(mapping: str, motors: bool, nominal: Any = None, **ctrl_kw: Any) -> Any:
    """The two-link arm on the paper's path; ``nominal``: the controller's motor models."""

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("two_link")
        m = [ts.DCMotor.paper_default()] * 2 if motors else None
        plant = ts.Plant(arm, motors=m)
        pid = ctrl_kw.pop("pid", None) or ts.PID(400.0, 200.0, 40.0)
        ctrl = ts.TaskSpaceController(arm, pid, mapping, motors=nominal, **ctrl_kw)
        ctrl_kw["pid"] = pid
        return plant, ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


@needs_ext
@pytest.mark.parametrize("mapping", ["transpose", "inverse", "pinv", "dls"])
def test_two_link_torque_plant_equals_python_loop(mapping: str) -> None:
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])
    fast, slow = _both(_two_link(mapping, False, joint_damping=0.3), 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert float(np.max(np.abs(fast.error[-50:]))) < 0.05  # it tracks (not a trivial run)


@needs_ext
@pytest.mark.parametrize(
    ("mapping", "anti_windup"),
    [("transpose", "conditional"), ("inverse", "back_calculation"), ("dls", "none")],
)
def test_pmdc_plant_with_saturated_voltages_equals_python_loop(
    mapping: str, anti_windup: str
) -> None:
    """The paper's case: PMDC motors; a 40 mm start offset with stiff gains hits the rail."""
    pid = ts.PID(2000.0, 10000.0, 100.0, anti_windup=anti_windup)  # type: ignore[arg-type]
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.3])
    make = _two_link(mapping, True, pid=pid, limits=False)
    fast, slow = _both(make, 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(np.abs(fast.voltage) >= 40.0 * (1 - 1e-12))  # the rail was hit: anti-windup


@needs_ext
def test_nominal_current_limit_and_transpose_back_calculation_equal_python_loop() -> None:
    """The controller's motor models clip the current (ratio) and Jᵀ maps Δτ back by lstsq."""
    import dataclasses

    limited = [dataclasses.replace(ts.DCMotor.paper_default(), max_current=2.0)] * 2
    pid = ts.PID(2000.0, 10000.0, 100.0, anti_windup="back_calculation")
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.3])
    make = _two_link("transpose", True, pid=pid, limits=False, nominal=limited)
    fast, slow = _both(make, 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert 1.9 < np.abs(fast.current).max() < 2.1  # held near the 2 A the models allow


def _panda(mapping: str, limits: Any = True) -> Any:
    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        arm = _arm("panda")
        q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
        x0 = arm.task_position(q0)
        traj = MinJerk(x0, x0 + np.array([0.05, -0.04, 0.03]), 0.2)
        gains = ts.PID(1500.0, 100.0, 80.0) if mapping == "transpose" else ts.PID(300.0, 50.0, 30.0)
        ctrl = ts.TaskSpaceController(arm, gains, mapping, joint_damping=2.0, limits=limits)
        return ts.Plant(arm), ctrl, traj

    return make


@needs_ext
@pytest.mark.parametrize("mapping", ["transpose", "pinv", "dls"])
def test_panda_position_task_equals_python_loop(mapping: str) -> None:
    """7 joints, URDF damping in the plant, stops present but not reached, limits on."""
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    fast, slow = _both(_panda(mapping), 0.25, q0=q0)
    _assert_equal(fast, slow)
    assert ts.Plant(_arm("panda")).physics.has_damping


@needs_ext
def test_effort_clip_equals_python_loop() -> None:
    """A low effort limit clips the torque: limit codes and anti-windup as in Python."""
    arm = _arm("two_link")
    base = JointLimits.from_arm(arm)
    low = JointLimits(base.lower, base.upper, base.velocity, np.array([30.0, 8.0]), base.names)
    q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.2, -0.2])
    fast, slow = _both(_two_link("inverse", False, limits=low), 0.3, q0=q0)
    _assert_equal(fast, slow)
    assert np.any(fast.limit_activity == 1)  # EFFORT acted


@needs_ext
def test_controller_state_after_the_run_equals_python_loop() -> None:
    runs = []
    for loop in ("compiled", "python"):
        plant, ctrl, traj = _two_link("dls", False)()
        ts.simulate(plant, ctrl, traj, 0.1, loop=loop)
        runs.append(ctrl)
    fast, slow = runs
    for name in ("error", "error_rate", "integral"):
        _close(name, getattr(fast.pid, name), getattr(slow.pid, name))
    for key in ("torque", "det_j", "manipulability"):
        _close(key, fast.last_info[key], slow.last_info[key])
    assert fast.last_info["saturated"] == slow.last_info["saturated"]


@needs_ext
def test_model_hands_over_exactly() -> None:
    """The text serialization reads back to the same model (doubles round-trip)."""
    assert _MODULE is not None
    for name in ("two_link", "panda"):
        text = ts.Plant(_arm(name), motors=None).arm.model.saveToString()
        assert _MODULE.roundtrip(text) == text


@needs_ext
def test_auto_picks_the_compiled_loop() -> None:
    plant, ctrl, traj = _two_link("transpose", False)()
    res = ts.simulate(plant, ctrl, traj, 0.05)
    assert res.meta["loop"] == {"kind": "compiled", "reason": "the built-in controller and plant"}


class _MyController(ts.TaskSpaceController):
    """A user's own controller (a subclass may change step): always the Python loop."""


@needs_ext
def test_a_users_controller_runs_in_python_with_the_reason() -> None:
    arm = _arm("two_link")
    ctrl = _MyController(arm, ts.PID(100.0), "transpose")
    res = ts.simulate(ts.Plant(arm), ctrl, arm.task_position(np.array([0.3, 0.4])), 0.01)
    assert res.meta["loop"]["kind"] == "python"
    assert "_MyController, not a taskspace.TaskSpaceController" in res.meta["loop"]["reason"]
    with pytest.raises(ts.ParameterError, match=r"loop='compiled' cannot run.*_MyController"):
        ts.simulate(
            ts.Plant(arm), ctrl, arm.task_position(np.array([0.3, 0.4])), 0.01, loop="compiled"
        )


class _Viewer:
    """A viewer that shows nothing (the compiled loop does not call viewers)."""

    def update(self, t: float, q: np.ndarray, x: np.ndarray, x_des: np.ndarray) -> None:
        pass


@needs_ext
@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"viewer": _Viewer()}, "a viewer is attached"),
    ],
)
def test_unsupported_features_fall_back_with_the_reason(change: dict, reason: str) -> None:
    plant, ctrl, traj = _two_link("transpose", False)()
    res = ts.simulate(plant, ctrl, traj, 0.02, **change)
    assert res.meta["loop"]["kind"] == "python"
    assert reason in res.meta["loop"]["reason"]
    with pytest.raises(ts.ParameterError, match=f"cannot run this simulation: {reason}"):
        ts.simulate(plant, ctrl, traj, 0.02, loop="compiled", **change)


@needs_ext
def test_a_changed_python_loop_is_not_replaced_unchecked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(compiled, "CHECKED", "0" * 16)
    plant, ctrl, traj = _two_link("transpose", False)()
    res = ts.simulate(plant, ctrl, traj, 0.02)
    assert res.meta["loop"]["kind"] == "python"
    assert "the Python loop changed" in res.meta["loop"]["reason"]


def test_loop_names_are_checked() -> None:
    assert check_loop("auto") == "auto"
    with pytest.raises(ts.ParameterError, match="loop must be one of"):
        check_loop("fast")
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, ts.PID(10.0), "transpose")
    with pytest.raises(ts.ParameterError, match="loop must be one of"):
        ts.simulate(ts.Plant(arm), ctrl, arm.task_position(np.zeros(2)), 0.01, loop="c++")


def test_python_loop_when_asked_for() -> None:
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, ts.PID(10.0), "transpose")
    res = ts.simulate(ts.Plant(arm), ctrl, arm.task_position(np.zeros(2)), 0.01, loop="python")
    assert res.meta["loop"] == {"kind": "python", "reason": "loop='python' was asked for"}


@pytest.mark.skipif(_MODULE is not None, reason="the extension is installed")
def test_without_the_extension_auto_is_python_and_compiled_raises() -> None:
    arm = _arm("two_link")
    ctrl = ts.TaskSpaceController(arm, ts.PID(10.0), "transpose")
    res = ts.simulate(ts.Plant(arm), ctrl, arm.task_position(np.zeros(2)), 0.01)
    assert res.meta["loop"]["kind"] == "python" and "not installed" in res.meta["loop"]["reason"]
    with pytest.raises(ts.ParameterError, match="not installed"):
        ts.simulate(ts.Plant(arm), ctrl, arm.task_position(np.zeros(2)), 0.01, loop="compiled")
