"""Hostile inputs, round 2: arrays that are not configurations, overflowing
numbers, unbounded runs and foreign exceptions at the library boundary.

Every case ends in a specific taskspace error naming the argument; none returns NaN. The
cases that would allocate without bound run in one subprocess under an address-space
limit (``RLIMIT_AS``), so a regression fails the test instead of exhausting the machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import (
    DimensionError,
    NonFiniteError,
    NumericalError,
    NumericalOverflowError,
    ParameterError,
    SimulationError,
    TrajectoryError,
)

ARM = ts.Arm.two_link()
Q = np.array([0.3, 0.7])


def _controller() -> ts.TaskSpaceController:
    return ts.TaskSpaceController(ARM, ts.PID(kp=2000, ki=10000, kd=100), mapping="transpose")


def _simulate(**kwargs: Any) -> ts.Result:
    args: dict[str, Any] = {
        "plant": ts.Plant(ARM),
        "controller": _controller(),
        "trajectory": [1.0, 0.5],
        "duration": 0.01,
        "dt": 1e-3,
    }
    args.update(kwargs)
    return ts.simulate(**args)


# ------------------------------------------------ arrays that are not configurations
NOT_CONFIGURATIONS = {
    "bool array": (np.array([True, False]), "booleans"),
    "bool list": ([True, False], "booleans"),
    "bool mixed into floats": ([True, 0.5], "booleans"),
    "numpy bools in a list": ([np.bool_(True), 0.5], "booleans"),
    "numeric strings": (["0.3", "0.7"], "strings"),
    "numpy string array": (np.array(["0.3", "0.7"]), "strings"),
    "bytes strings": (np.array([b"0.3", b"0.7"]), "strings"),
    "one string": ("0.3 0.7", "a string"),
    "masked array": (np.ma.masked_array([0.3, 99.0], mask=[False, True]), "masked array"),
    "masked, nothing hidden": (np.ma.masked_array([0.3, 0.7]), "masked array"),
    "None inside": ([0.3, None], "None"),
    "huge Python int": ([10**400, 0], "too large for float64"),
    "complex": ([0.3 + 1j, 0.7], "complex"),
}


@pytest.mark.parametrize("case", sorted(NOT_CONFIGURATIONS))
@pytest.mark.parametrize("method", ["jacobian", "task_position", "gravity", "mass_matrix"])
def test_arrays_that_are_not_configurations_are_refused(case: str, method: str) -> None:
    value, fragment = NOT_CONFIGURATIONS[case]
    error = NonFiniteError if "large" in fragment else DimensionError
    with pytest.raises(error, match=fragment) as info:
        getattr(ARM, method)(value)
    assert str(info.value).startswith("q ")  # names the argument
    assert len(str(info.value)) < 300


def test_masked_velocity_is_refused_by_dynamics() -> None:
    v = np.ma.masked_array([0.0, 1e9], mask=[False, True])
    with pytest.raises(DimensionError, match=r"v must be .* masked array \(1 masked entries"):
        ARM.forward_dynamics(Q, v, np.zeros(2))


@pytest.mark.parametrize(
    "value", [True, "1e-3", np.ma.masked, np.ma.masked_array(1e-3), 10**400], ids=repr
)
def test_scalars_that_are_not_numbers_are_refused(value: Any) -> None:
    with pytest.raises(ParameterError, match=r"dt (must be a number|= .* too large)"):
        _simulate(dt=value)


def test_plain_lists_and_int_arrays_are_still_accepted() -> None:
    expected = ARM.task_position(Q)
    np.testing.assert_array_equal(ARM.task_position(Q.tolist()), expected)
    np.testing.assert_array_equal(
        ARM.task_position(np.array([0, 1])), ARM.task_position([0.0, 1.0])
    )


# --------------------------------------------------------------- numerical overflow
@pytest.mark.parametrize(
    ("method", "args", "name"),
    [
        ("rnea", (Q, np.full(2, 1e200), np.zeros(2)), "v"),
        ("rnea", (Q, np.zeros(2), np.full(2, 1e308)), "a"),
        ("forward_dynamics", (Q, np.full(2, 1e200), np.zeros(2)), "v"),
        ("forward_dynamics", (Q, np.zeros(2), np.full(2, 1e308)), "tau"),
        ("forward_dynamics", (Q, np.zeros(2), np.array([1e308, -1e308])), "tau"),
        ("rnea", (Q, np.array([1e155, -1e155]), np.zeros(2)), "v"),
    ],
)
def test_finite_but_overflowing_inputs_raise_instead_of_nan(
    method: str, args: tuple[np.ndarray, ...], name: str
) -> None:
    with pytest.raises(NumericalOverflowError, match=f"because {name} has entries up to") as info:
        getattr(ARM, method)(*args)
    assert isinstance(info.value, OverflowError) and isinstance(info.value, NumericalError)
    assert isinstance(info.value, ts.TaskspaceError)


def test_large_but_representable_inputs_still_compute() -> None:
    # v = 1e100 rad/s: v² = 1e200 is finite, so C(q, v) v is returned, with the v² scaling
    v = np.array([1e100, 0.0])
    tau = ARM.rnea(Q, v, np.zeros(2)) - ARM.gravity(Q)
    unit = ARM.rnea(Q, np.array([1.0, 0.0]), np.zeros(2)) - ARM.gravity(Q)
    np.testing.assert_allclose(tau, unit * 1e200, rtol=1e-9, atol=1e-9 * 1e200)
    C = ARM.coriolis(Q, v)  # linear in v: finite, so no error
    expected = ARM.coriolis(Q, [1.0, 0.0]) * 1e100
    np.testing.assert_allclose(C, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_overflowing_torque_command_is_blamed_on_the_controller() -> None:
    class Huge(ts.Controller):
        output = "torque"

        def reset(self, plant: ts.Plant) -> None:
            pass

        def step(self, meas: Any, ref: Any, dt: float) -> np.ndarray:
            return np.full(2, 1e308)

    with pytest.raises(SimulationError, match="Huge returned a float64-overflowing torque"):
        _simulate(controller=Huge())


# ------------------------------------------------------------------- bounded work
@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"duration": 1e9}, "1e+12 samples"),
        ({"duration": 1.0, "dt": 1e-300}, "1e+300 samples"),
        ({"duration": 3600.0, "dt": 1e-4}, "3.6e+07 samples"),
        ({"duration": 1e6, "dt": 1e6}, "physics substeps per control period exceed"),
        ({"duration": 1.0, "substeps": 10**7}, "physics substeps per control period exceed"),
        ({"duration": 1.0, "max_samples": 100}, "more than max_samples = 100"),
        ({"duration": 10**400}, "too large for a float"),
    ],
)
def test_unbounded_runs_are_refused_before_allocating(
    kwargs: dict[str, Any], fragment: str
) -> None:
    with pytest.raises(ParameterError, match=fragment.replace("+", r"\+")):
        _simulate(**kwargs)


def test_max_samples_allows_a_longer_run() -> None:
    result = _simulate(duration=0.2, max_samples=201)
    assert len(result) == 201
    with pytest.raises(ParameterError, match="max_samples must be an integer"):
        _simulate(max_samples=True)


# -------------------------------------------------------------- trajectories blamed
class _Shape(ts.Trajectory):
    dim, duration = 2, 1.0

    def sample(self, t: float) -> Any:
        return np.zeros(3), np.zeros(3), np.zeros(3)  # a 3-D target for a 2-D task


class _Late(ts.Trajectory):
    dim, duration = 2, 1.0

    def sample(self, t: float) -> Any:
        x = np.array([np.nan if t > 0.0045 else 1.0, 0.5])
        return x, np.zeros(2), np.zeros(2)


class _Many(ts.Trajectory):
    dim, duration = 2, 1.0

    def sample(self, t: float) -> Any:
        raise AssertionError("not used")

    def sample_many(self, ts_: Any) -> Any:
        n = len(ts_)
        return np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 3))


def test_trajectory_of_the_wrong_shape_is_a_trajectory_error() -> None:
    with pytest.raises(TrajectoryError, match=r"_Shape.sample failed .* each of shape \(2,\)"):
        _simulate(trajectory=_Shape())
    with pytest.raises(TrajectoryError, match=r"_Many returned xdd of shape \(3,\) per sample"):
        _simulate(trajectory=_Many())


def test_nan_from_the_trajectory_is_blamed_on_the_trajectory() -> None:
    with pytest.raises(
        TrajectoryError, match=r"_Late returned a non-finite x at t = 0.005 s"
    ) as info:
        _simulate(trajectory=_Late())
    assert "not the controller" in str(info.value)


# --------------------------------------- unbounded allocations under an address-space cap
_LIMITED = textwrap.dedent(
    """
    import json, resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (__CAP__, __CAP__))
    import numpy as np
    import taskspace as ts

    arm = ts.Arm.two_link()
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=2000, ki=10000, kd=100), mapping="transpose")

    def chain(n):
        links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
        joints = "".join(
            f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i+1}"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            for i in range(n))
        return f'<robot name="chain">{links}{joints}</robot>'

    cases = {
        "duration=1e9": lambda: ts.simulate(ts.Plant(arm), ctrl, [1.0, 0.5], 1e9),
        "dt=1e-300": lambda: ts.simulate(ts.Plant(arm), ctrl, [1.0, 0.5], 1.0, dt=1e-300),
        "2000-link chain": lambda: ts.Arm.from_urdf(chain(2000)),
        "100 MB of text": lambda: ts.Arm.from_urdf("<robot>" + " " * 100_000_000),
        "max_samples=10**12": lambda: ts.simulate(
            ts.Plant(arm), ctrl, [1.0, 0.5], 1e5, max_samples=10**12
        ),
    }
    out = {}
    for name, call in cases.items():
        try:
            call()
            out[name] = ["no error", ""]
        except Exception as err:
            out[name] = [type(err).__name__, str(err)[:300]]
    print(json.dumps(out))
    """
)
_CAP = 1536 * 2**20  # 1.5 GiB of address space: importing taskspace needs about 0.3 GiB


@pytest.fixture(scope="module")
def limited_results() -> dict[str, list[str]]:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _LIMITED.replace("__CAP__", str(_CAP))],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("case", "error", "fragment"),
    [
        ("duration=1e9", "ParameterError", "more than max_samples"),
        ("dt=1e-300", "ParameterError", "more than max_samples"),
        ("2000-link chain", "UrdfError", "2000 degrees of freedom exceed the limit"),
        ("100 MB of text", "UrdfError", "exceeds the limit of 16 MiB"),
        ("max_samples=10**12", "ParameterError", "does not fit in memory"),
    ],
)
def test_unbounded_cases_fail_cleanly_under_an_address_space_limit(
    limited_results: dict[str, list[str]], case: str, error: str, fragment: str
) -> None:
    kind, message = limited_results[case]
    assert kind == error, (kind, message)  # never MemoryError
    assert fragment in message
