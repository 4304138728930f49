"""Numerical faults in the closed loop: detected, reported with the time, nothing silent.

Each fault either raises (with ``err.time`` and ``err.result``: the samples before the
fault) or completes with a :class:`~taskspace.SimulationWarning` whose message gives the
time; a completed run never holds NaN in a physical time series. Already covered in
``tests/test_simulate.py`` (not repeated here): a controller returning NaN
(``test_non_finite_command_stops_with_partial_result``) and a custom PD with absurd gains
(``test_diverging_simulation_raises_with_partial_result``).
"""

from __future__ import annotations

import re
import warnings
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.trajectories import Line

ARM = ts.Arm.two_link()
MOTOR = ts.DCMotor.paper_default()
Q_BENT = np.array([0.3, 1.2])
Q_STRETCHED = np.array([0.3, 0.0])  # q2 = 0: det J = l1 l2 sin q2 = 0 exactly (eq. 13)


def _physical(res: ts.Result, voltage_driven: bool) -> list[str]:
    """Names of the time series of a result that hold NaN/Inf (must be none)."""
    names = ["q", "v", "x", "x_des", "error", "torque", "det_j", "manipulability"]
    if voltage_driven:
        names += ["voltage", "current"]
    return [n for n in names if not np.isfinite(getattr(res, n)).all()]


def _run(
    mapping: Any,
    target: Any,
    duration: float,
    q0: np.ndarray = Q_BENT,
    *,
    motors: bool = False,
    pid: ts.PID | None = None,
    stops: bool = True,
    limits: bool = False,
    **kw: Any,
) -> ts.Result:
    """One run of the two-link arm. The controller's joint limits are off by default: the
    faults injected here (absurd gains, rails) are the simulator's to detect and report, and
    the limits' effort clip and brake would mask them (tests/test_limits.py covers those)."""
    plant = ts.Plant(ARM, [MOTOR] * 2 if motors else None, stops=stops)
    pid = pid or ts.PID(400.0, 0.0, 40.0)
    ctrl = ts.TaskSpaceController(ARM, pid, mapping=mapping, limits=limits)
    return ts.simulate(plant, ctrl, target, duration, 1e-3, q0, **kw)


def _simulation_warnings(record: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in record if issubclass(w.category, ts.SimulationWarning)]


def _times(message: str) -> list[float]:
    return [float(t) for t in re.findall(r"t = (-?[0-9.e+-]+) s", message)]


# ----------------------------------------------------------------------------- singularity
def test_inverse_at_an_exact_singularity_raises_with_time_and_empty_result() -> None:
    assert ARM.manipulability(Q_STRETCHED) == 0.0
    with pytest.raises(ts.SingularJacobianError, match="condition number") as info:
        _run("inverse", ARM.task_position(Q_BENT), 0.5, Q_STRETCHED)
    err = info.value
    assert err.time == 0.0  # type: ignore[attr-defined]
    assert isinstance(err.result, ts.Result) and len(err.result) == 0  # type: ignore[attr-defined]
    assert err.condition_number == np.inf or err.condition_number > 1e6


def _stretching_line() -> Line:
    """From the bent arm to a point beyond reach (r = 1.6 m > l1 + l2): the arm stretches."""
    x0 = ARM.task_position(Q_BENT)
    return Line(x0, 1.6 * x0 / np.linalg.norm(x0), 1.0)


def test_inverse_driven_into_the_singularity_keeps_the_run_before_it() -> None:
    mapping = ts.Inverse(max_condition=50.0)
    with pytest.raises(ts.SingularJacobianError) as info:
        _run(mapping, _stretching_line(), 3.0)
    err = info.value
    res, t = err.result, err.time  # type: ignore[attr-defined]
    assert 0.1 < t < 3.0
    assert len(res) == round(t / 1e-3) and res.t[-1] < t
    assert _physical(res, False) == []
    kappa = 1.0 / np.abs(np.sin(res.q[:, 1]))  # cond J grows as the elbow straightens
    assert kappa[-1] > 5.0 * kappa[0]
    assert "t = " in "".join(getattr(err, "__notes__", [f"t = {t}"]))


@pytest.mark.parametrize(
    "mapping",
    [
        ts.Transpose(),
        ts.DampedLeastSquares(damping=0.05),
        ts.Inverse(max_condition=50.0, fallback=ts.DampedLeastSquares(damping=0.05)),
    ],
    ids=["transpose", "dls", "inverse+fallback"],
)
def test_other_mappings_continue_through_the_singularity(mapping: ts.Mapping) -> None:
    """Jᵀ, DLS and the documented J⁻¹ fallback run to the end: finite, stretched arm.

    Their joint speeds stay bounded near the singularity (Jᵀ and DLS have bounded gains),
    so where the arm ends is determined, not luck.
    """
    res = _run(mapping, _stretching_line(), 3.0)
    assert len(res) == 3001
    assert _physical(res, False) == []
    assert np.abs(np.sin(res.q[-1, 1])) < 0.2  # ended (nearly) stretched towards the target
    if isinstance(mapping, ts.Inverse):
        assert mapping.used_fallback


def test_pinv_through_the_singularity_is_finite_and_reported() -> None:
    """J⁺ with a hard cut-off runs to the end with every sample finite, and says where it was.

    Through the singularity J⁺ is chaotic: near σ_min = rcond σ_max the commanded joint
    speed jumps (the elbow whips at hundreds of rad/s), so which side the elbow ends on
    depends on rounding and is not asserted. What J⁺ guarantees is asserted: a bounded,
    finite command (‖u‖ ≤ ‖f‖ / (rcond σ_max)), hence a complete finite run, and the
    passage reported in the result: det J = l1 l2 sin q2 (eq. 13) and the manipulability
    |det J| at every sample, falling as the arm stretches.
    """
    res = _run(ts.PseudoInverse(rcond=1e-3), _stretching_line(), 3.0)
    assert len(res) == 3001
    assert _physical(res, False) == []
    l1, l2 = 1.0, 0.5  # ts.Arm.two_link() defaults
    np.testing.assert_allclose(res.det_j, l1 * l2 * np.sin(res.q[:, 1]), atol=1e-9)
    np.testing.assert_allclose(res.manipulability, np.abs(res.det_j), atol=1e-9)
    assert res.manipulability.min() < 0.2 * res.manipulability[0]  # driven to the singularity


def test_transpose_from_the_exact_singularity_is_finite() -> None:
    res = _run("transpose", ARM.task_position(Q_BENT), 2.0, Q_STRETCHED)
    assert _physical(res, False) == []
    assert res.error_norm[-1] < 0.1 * res.error_norm[0]


# ----------------------------------------------------------------------------- sensors
def test_camera_dropouts_are_reported_with_times_and_bridged() -> None:
    sensors = ts.Sensors(camera_dropout=0.3, seed=4)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run("transpose", ARM.task_position(np.array([0.6, 0.9])), 1.0, sensors=sensors)
    lost = ~np.isfinite(res.x_measured).all(axis=1)
    assert 200 < lost.sum() < 400  # ≈ 30 % of 1001 frames
    (message,) = [m for m in _simulation_warnings(record) if "camera" in m]
    assert f"at {lost.sum()} of 1001 control instants" in message
    first = _times(message)[0]
    assert first == pytest.approx(res.t[np.argmax(lost)])
    assert _physical(res, False) == []  # the controller used the model FK meanwhile
    assert res.error_norm[-1] < 0.2 * res.error_norm[0]


def test_camera_latency_alone_does_not_warn() -> None:
    """NaN before the first frame arrives is by design (latency), not a dropout."""
    sensors = ts.Sensors(camera_latency=0.02, seed=0)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run("transpose", ARM.task_position(Q_BENT), 0.2, sensors=sensors)
    assert not np.isfinite(res.x_measured[:20]).any()
    assert np.isfinite(res.x_measured[20:]).all()
    assert _simulation_warnings(record) == []


class _PartlyBlindCamera(ts.Sensors):
    """A camera whose X2 reads NaN (one component only) from t = 0.1 s to 0.15 s."""

    def measure_task(self, t: float, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        if 0.1 <= t < 0.15 - 1e-9:
            out[1] = np.nan
        return out

    @property
    def ideal(self) -> bool:
        return False


def test_partial_nan_from_the_camera_counts_as_a_dropout() -> None:
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run(
            "transpose", ARM.task_position(np.array([0.6, 0.9])), 0.3, sensors=_PartlyBlindCamera()
        )
    assert _physical(res, False) == []
    (message,) = _simulation_warnings(record)
    assert "at 50 of 301 control instants" in message
    assert _times(message)[:3] == pytest.approx([0.1, 0.1, 0.15])


class _FailingEncoder(ts.Sensors):
    """Encoders that read NaN from t = 0.25 s on (a broken cable)."""

    def measure_joints(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._t = getattr(self, "_t", -1e-3) + 1e-3
        if self._t >= 0.25 - 1e-9:
            return np.full_like(q, np.nan), v
        return q, v

    @property
    def ideal(self) -> bool:
        return False


def test_nan_from_the_encoders_stops_the_run_with_its_time() -> None:
    with pytest.raises(
        ts.SimulationError, match=r"encoders gave a non-finite reading at t = 0.25 s"
    ) as info:
        _run("transpose", ARM.task_position(np.array([0.6, 0.9])), 1.0, sensors=_FailingEncoder())
    err = info.value
    assert err.time == pytest.approx(0.25)
    assert len(err.result) == 250 and err.result.t[-1] == pytest.approx(0.249)
    assert _physical(err.result, False) == []


# ----------------------------------------------------------------------------- saturation
def test_voltage_saturation_for_seconds_is_reported_with_its_window() -> None:
    """Gains 50 x the paper's on a far target: the 40 V rail holds for seconds."""
    pid = ts.PID(1e5, 0.0, 5e3)
    target = ARM.task_position(np.array([1.4, 0.6]))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run("transpose", target, 4.0, motors=True, pid=pid)
    assert _physical(res, True) == []
    at_rail = (np.abs(res.voltage) >= MOTOR.max_voltage * (1 - 1e-12)).any(axis=1)
    assert at_rail.sum() * 1e-3 > 1.0  # more than a second at the rail
    (message,) = _simulation_warnings(record)
    assert "saturated" in message
    first, start, end = _times(message)[:3]
    assert first == pytest.approx(res.t[np.argmax(at_rail)])
    assert end - start > 0.5
    assert at_rail[round(start / 1e-3) : round(end / 1e-3)].all()


def test_a_short_saturation_transient_does_not_warn() -> None:
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run("transpose", ARM.task_position(Q_BENT + 0.05), 1.0, motors=True)
    assert _physical(res, True) == []
    assert _simulation_warnings(record) == []


# ----------------------------------------------------------------------------- instability
@pytest.mark.parametrize("mapping", ["transpose", "inverse"])
def test_unstable_gains_raise_with_time_and_finite_partial_result(mapping: str) -> None:
    """K_P far beyond the sampled loop's stability limit (dt = 1 ms): the state blows up
    (without the ±2π stops, which would hold the arm's excursion)."""
    pid = ts.PID(5e7, 0.0, 0.0)
    with pytest.raises(ts.SimulationError, match=r"diverged between t = .* s and t = .* s") as info:
        _run(mapping, ARM.task_position(np.array([0.6, 0.9])), 2.0, pid=pid, stops=False)
    err = info.value
    res = err.result
    assert 0.0 < err.time < 2.0
    assert err.time == pytest.approx(res.t[-1] + 1e-3)
    assert _physical(res, False) == []


def test_unstable_gains_with_motors_saturate_and_are_reported() -> None:
    """With motors the rail bounds the input: no divergence, but a saturation warning."""
    pid = ts.PID(5e7, 0.0, 0.0)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = _run("transpose", ARM.task_position(np.array([0.6, 0.9])), 2.0, motors=True, pid=pid)
    assert _physical(res, True) == []
    (message,) = _simulation_warnings(record)
    assert "saturated" in message and "longest from t = 0 s to t = 2 s" in message
