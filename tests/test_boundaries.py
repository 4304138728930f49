"""Arrays and numbers at the library boundary: accepted where sensible, refused clearly otherwise.

Every *target* below is one argument of one public call, with a float64 contiguous
reference input. Its **accepted** variants (lists, tuples, integer and float32 dtypes of
the same values, big-endian, strided and negative-stride views, read-only arrays,
Fortran order, a single row/column matrix for a vector) must give exactly the result of
the reference. Its **refused** variants (wrong length or rank, 0-d, empty, NaN, ±Inf,
strings, complex, ragged, None) must raise a specific :class:`~taskspace.TaskspaceError`
whose message names the argument (and, for a shape error, the expected shape); never a
bare numpy / Pinocchio error, never a NaN result.

``pytest --collect-only -q tests/test_boundaries.py`` counts the cases: ``test_accepted``
and ``test_refused`` ids.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.controller_base import Measurement
from taskspace.errors import (
    DimensionError,
    NonFiniteError,
    ParameterError,
    TaskspaceError,
    TrajectoryError,
)
from taskspace.trajectories import Reference

ARM = ts.Arm.two_link()
Q = np.array([0.0, 1.0])  # integer-valued, so integer dtypes hold the same numbers
V = np.array([1.0, -2.0])
A = np.array([2.0, 1.0])
X = np.array([1.0, 0.5])
J = np.array([[1.0, 2.0], [-3.0, 0.5]])  # well-conditioned square Jacobian
F = np.array([2.0, -1.0])
RNG = np.random.default_rng(0)
QS = RNG.integers(-3, 4, size=(12, 2)).astype(float)  # integer-valued joint samples [rad]
XS = np.array([ARM.task_position(q) for q in QS])


# ------------------------------------------------------------------------------ variants
def _readonly(x: np.ndarray) -> np.ndarray:
    y = np.array(x)
    y.setflags(write=False)
    return y


def _strided(x: np.ndarray) -> np.ndarray:
    """A non-contiguous view with the values of x (every other element of a bigger array)."""
    big = np.repeat(x, 2, axis=-1)
    return big[..., ::2]


def vector_accepted(x: np.ndarray) -> Iterator[tuple[str, Any]]:
    yield "list", x.tolist()
    yield "tuple", tuple(x.tolist())
    if np.array_equal(x, np.round(x)):  # integer dtypes only where they hold the same values
        yield "int64", x.astype(np.int64)
        yield "int32", x.astype(np.int32)
    if np.array_equal(x.astype(np.float32), x):
        yield "float32", x.astype(np.float32)
    yield "big-endian", x.astype(">f8")
    yield "strided", _strided(x)
    yield "negative-stride", x[::-1].copy()[::-1]
    yield "readonly", _readonly(x)
    yield "column", x.reshape(-1, 1)
    yield "fortran-row", np.asfortranarray(x.reshape(1, -1))


def vector_refused(x: np.ndarray) -> Iterator[tuple[str, Any, str]]:
    """(id, value, kind): kind "shape" or "finite"."""
    n = x.shape[0]
    yield "short", x[:-1], "shape"
    yield "long", np.append(x, 0.0), "shape"
    yield "square", np.tile(x, (n, 1)), "shape"
    yield "0-d", np.float64(0.5), "shape"
    yield "empty", np.zeros(0), "shape"
    yield "string", "0.5 1.0", "shape"
    yield "complex", x + 1j, "shape"
    yield "ragged", [[0.0, 1.0], [2.0]], "shape"
    yield "None", None, "shape"
    # arrays that are not numbers, whatever numpy would make of them
    yield "bools", np.ones(n, dtype=bool), "shape"
    yield "numeric-strings", [repr(float(v)) for v in x], "shape"
    yield "masked", np.ma.masked_array(x, mask=[True] + [False] * (n - 1)), "shape"
    yield "huge-int", [10**400, *x.tolist()[1:]], "finite"
    for k, bad in enumerate((np.nan, np.inf, -np.inf)):
        y = x.copy()
        y[-1] = bad
        yield ("nan", "inf", "-inf")[k], y, "finite"


def matrix_accepted(x: np.ndarray) -> Iterator[tuple[str, Any]]:
    yield "list", x.tolist()
    yield "fortran", np.asfortranarray(x)
    yield "strided-rows", np.repeat(x, 2, axis=0)[::2]
    yield "strided-cols", _strided(x)
    yield "transposed-view", np.ascontiguousarray(x.T).T
    yield "readonly", _readonly(x)
    yield "big-endian", x.astype(">f8")
    if np.array_equal(x, np.round(x)):
        yield "int64", x.astype(np.int64)


def matrix_refused(x: np.ndarray, wrong_cols: bool = True) -> Iterator[tuple[str, Any, str]]:
    yield "1-d", x[:, 0].copy(), "shape"
    yield "3-d", x[None], "shape"
    if wrong_cols:
        yield "extra-column", np.hstack([x, x[:, :1]]), "shape"
    yield "string", "abc", "shape"
    yield "complex", x + 1j, "shape"
    yield "bools", np.ones(x.shape, dtype=bool), "shape"
    yield "masked", np.ma.masked_array(x, mask=np.eye(*x.shape, dtype=bool)), "shape"
    for k, bad in enumerate((np.nan, np.inf)):
        y = x.copy()
        y[-1, -1] = bad
        yield ("nan", "inf")[k], y, "finite"


def scalar_accepted(x: float) -> Iterator[tuple[str, Any]]:
    """x must be exactly representable in float32 (a dyadic number)."""
    yield "float32", np.float32(x)
    yield "0-d", np.array(x)
    if float(x).is_integer():
        yield "int", int(x)
        yield "np.int64", np.int64(int(x))


def scalar_refused(x: float, negative: bool = True) -> Iterator[tuple[str, Any, str]]:
    yield "nan", float("nan"), "value"
    yield "inf", float("inf"), "value"
    if negative:
        yield "negative", -abs(x), "value"
    yield "string", str(x), "value"
    yield "bool", True, "value"
    yield "complex", complex(x, 1.0), "value"
    yield "masked", np.ma.masked, "value"
    yield "huge-int", 10**400, "value"
    yield "vector", np.array([x, x]), "value"


# ------------------------------------------------------------------------------ targets
def _values(out: Any) -> np.ndarray:
    """The numbers of a call's result, for comparing accepted variants with the reference."""
    if isinstance(out, ts.Result):
        return np.concatenate([out.q.ravel(), out.v.ravel(), out.torque.ravel()])
    if hasattr(out, "parameters"):  # identify.Fit
        return np.asarray(out.parameters)
    if isinstance(out, Reference):
        return np.concatenate([np.ravel(a) for a in out])
    if isinstance(out, tuple):
        return np.concatenate([np.ravel(np.asarray(a, dtype=float)) for a in out])
    return np.asarray(out, dtype=float)


@dataclass
class Target:
    """One argument of one public call: ``call(value)`` with the others at their reference."""

    name: str  #: test id prefix
    arg: str  #: the argument's name, which the error message must contain
    call: Callable[[Any], Any]
    reference: Any
    kind: str  #: "vector", "matrix" or "scalar"
    errors: dict[str, Any] = field(
        default_factory=lambda: {"shape": DimensionError, "finite": NonFiniteError}
    )
    refused: Callable[[], Iterator[tuple[str, Any, str]]] | None = None
    accepted: Callable[[], Iterator[tuple[str, Any]]] | None = None
    flat_only: bool = False  #: a (1, n) / (n, 1) matrix is refused, not flattened

    def accepted_variants(self) -> Iterator[tuple[str, Any]]:
        ref = self.reference
        if self.accepted is not None:
            return self.accepted()
        if self.kind == "vector":
            return (
                (i, v)
                for i, v in vector_accepted(ref)
                if not (self.flat_only and v is not None and np.ndim(v) == 2)
            )
        if self.kind == "matrix":
            return matrix_accepted(ref)
        return scalar_accepted(ref)

    def refused_variants(self) -> Iterator[tuple[str, Any, str]]:
        if self.refused is not None:
            return self.refused()
        if self.kind == "vector":
            return self._vector_refused()
        if self.kind == "matrix":
            return matrix_refused(self.reference)
        return scalar_refused(self.reference)

    def _vector_refused(self) -> Iterator[tuple[str, Any, str]]:
        yield from vector_refused(self.reference)
        if self.flat_only:
            yield "column", self.reference.reshape(-1, 1), "shape"


def _arm_targets() -> Iterator[Target]:
    one_q = {
        "task_position": ARM.task_position,
        "jacobian": ARM.jacobian,
        "frame_jacobian": ARM.frame_jacobian,
        "gravity": ARM.gravity,
        "mass_matrix": ARM.mass_matrix,
        "manipulability": ARM.manipulability,
    }
    for name, fn in one_q.items():
        yield Target(f"Arm.{name}", "q", fn, Q, "vector")
    three = {
        "rnea": (ARM.rnea, ("q", "v", "a")),
        "forward_dynamics": (ARM.forward_dynamics, ("q", "v", "tau")),
    }
    for name, (fn, args) in three.items():
        refs = (Q, V, A)
        for k, arg in enumerate(args):

            def call(x: Any, fn: Any = fn, k: int = k, refs: Any = refs) -> Any:
                xs = list(refs)
                xs[k] = x
                return fn(*xs)

            yield Target(f"Arm.{name}", arg, call, refs[k], "vector")
    yield Target("Arm.integrate", "q", lambda x: ARM.integrate(x, V), Q, "vector")
    yield Target("Arm.integrate", "dq", lambda x: ARM.integrate(Q, x), V, "vector")
    yield Target("Arm.coriolis", "v", lambda x: ARM.coriolis(Q, x), V, "vector")
    yield Target("Arm.task_difference", "xa", lambda x: ARM.task_difference(x, X), X, "vector")
    yield Target(
        "Arm.with_armature", "armature", lambda x: ARM.with_armature(x).model.armature, A, "vector"
    )


def _without(cases: Iterator[tuple[str, Any, str]], *idents: str) -> Iterator[tuple[str, Any, str]]:
    return ((i, v, k) for i, v, k in cases if i not in idents)


def _controller_step(q: Any = Q, v: Any = V, x: Any = X, dt: Any = 0.5, damping: Any = 0.0) -> Any:
    ctrl = ts.TaskSpaceController(ARM, ts.PID(100.0, 10.0, 20.0), joint_damping=damping)
    ctrl.reset(ts.Plant(ARM))
    ref = Reference(np.array([1.0, 0.25]), np.zeros(2), np.zeros(2))
    return ctrl.step(Measurement(0.0, q, v, x), ref, dt).copy()


def _x_refused() -> Iterator[tuple[str, Any, str]]:
    """The measured x may hold NaN (a dropout); only its shape and type are refused."""
    for ident, value, kind in vector_refused(X):
        if kind == "shape" and ident not in ("None",):  # None means "no camera": model FK
            yield ident, value, kind
    yield "column", X.reshape(-1, 1), "shape"


def _control_targets() -> Iterator[Target]:
    yield Target("PID()", "e_dot", lambda x: ts.PID(100.0, 10.0, 20.0)(F, x, 0.5), V, "vector")
    yield Target(
        "PID()",
        "dt",
        lambda x: ts.PID(100.0, 10.0, 20.0)(F, V, x),
        0.5,
        "scalar",
        {"value": ParameterError},
    )
    for gain in ("kp", "ki", "kd"):

        def make(x: Any, gain: str = gain) -> Any:
            kw = {"kp": 1.0, "ki": 2.0, "kd": 0.5}
            kw[gain] = x
            return ts.PID(**kw)(F, V, 0.5)

        def refused_gain() -> Iterator[tuple[str, Any, str]]:
            yield "nan", float("nan"), "value"
            yield "inf", float("inf"), "value"
            yield "negative", -1.0, "value"
            yield "string", "abc", "value"
            yield "complex", 1.0 + 1.0j, "value"
            yield "matrix", np.ones((2, 2)), "shape"
            yield "per-axis-wrong-length", np.ones(3), "shape"

        yield Target(
            "PID",
            gain,
            make,
            np.array([4.0, 2.0]),
            "vector",
            {"value": ParameterError, "shape": DimensionError},
            refused_gain,
            flat_only=True,
        )
    for mapping in (ts.Transpose(), ts.Inverse(), ts.PseudoInverse(), ts.DampedLeastSquares(0.1)):
        label = f"{type(mapping).__name__}()"
        yield Target(
            label,
            "J",
            lambda x, m=mapping: m(x, F),
            J,
            "matrix",
            refused=lambda: matrix_refused(J, False),
        )
        yield Target(label, "f", lambda x, m=mapping: m(J, x), F, "vector")
    yield Target("TaskSpaceController.step", "q", lambda x: _controller_step(q=x), Q, "vector")
    yield Target("TaskSpaceController.step", "v", lambda x: _controller_step(v=x), V, "vector")
    yield Target(
        "TaskSpaceController.step",
        "x",
        lambda x: _controller_step(x=x),
        X,
        "vector",
        refused=_x_refused,
        flat_only=True,
    )
    yield Target(
        "TaskSpaceController",
        "joint_damping",
        lambda x: _controller_step(damping=x),
        A,
        "vector",
        {"shape": (DimensionError, ParameterError), "finite": ParameterError},
        lambda: _without(vector_refused(A), "0-d", "column"),  # a scalar is a valid damping
        flat_only=True,
    )


def _identify_targets() -> Iterator[Target]:
    idf = ts.identify
    yield Target(
        "identify.link_lengths",
        "q",
        lambda x: idf.link_lengths(x, XS),
        QS,
        "matrix",
        refused=lambda: matrix_refused(QS, False),  # more columns = more links, not an error
    )
    yield Target("identify.link_lengths", "x", lambda x: idf.link_lengths(QS, x), XS, "matrix")
    yield Target("identify.kinematics", "q", lambda x: idf.kinematics(ARM, x, XS), QS, "matrix")
    yield Target(  # x may have 2 (task rows) or 3 (world position) columns
        "identify.kinematics",
        "x",
        lambda x: idf.kinematics(ARM, QS, x),
        XS,
        "matrix",
        refused=lambda: iter(
            [*matrix_refused(XS, False), ("4-columns", np.hstack([XS, XS]), "shape")]
        ),
    )
    yield Target(
        "identify.link_lengths",
        "rcond",
        lambda x: idf.link_lengths(QS, XS, rcond=x),
        0.125,
        "scalar",
        {"value": ParameterError},
    )

    def online(q: Any = Q, x: Any = X) -> Any:
        rls = idf.OnlineLinkLengths()
        return rls.update(q, x)

    def online_x_refused() -> Iterator[tuple[str, Any, str]]:
        for ident, value, kind in vector_refused(X):
            if kind == "shape" and ident != "0-d":
                yield ident, value, kind

    yield Target("OnlineLinkLengths.update", "q", lambda x: online(q=x), Q, "vector")
    yield Target(
        "OnlineLinkLengths.update",
        "x",
        lambda x: online(x=x),
        X,
        "vector",
        refused=online_x_refused,
    )
    yield Target(
        "OnlineLinkLengths",
        "forgetting",
        lambda x: idf.OnlineLinkLengths(forgetting=x).update(Q, X),
        0.5,
        "scalar",
        {"value": ParameterError},
    )


PLANT = ts.Plant(ARM)


def _sim(q0: Any = Q, target: Any = X, duration: Any = 0.25, dt: Any = 0.0625) -> ts.Result:
    ctrl = ts.TaskSpaceController(ARM, ts.PID(100.0, 0.0, 20.0))
    return ts.simulate(PLANT, ctrl, target, duration, dt, q0)


def _simulate_targets() -> Iterator[Target]:
    yield Target(  # q0 is checked as q; None is the neutral configuration
        "simulate",
        "q",
        lambda x: _sim(q0=x),
        Q,
        "vector",
        refused=lambda: _without(vector_refused(Q), "None"),
    )
    yield Target("simulate", "target", lambda x: _sim(target=x), X, "vector")
    for arg, ref in (("duration", 0.25), ("dt", 0.0625)):
        yield Target(
            "simulate",
            arg,
            lambda x, arg=arg: _sim(**{arg: x}),
            ref,
            "scalar",
            {"value": ParameterError},
        )


def _trajectory_targets() -> Iterator[Target]:
    T = ts.trajectories
    ts_ = np.array([0.0, 0.25, 0.5])
    any_length = ("short", "long", "empty")  # the centre sets the dimension
    yield Target(
        "Circle",
        "center",
        lambda x: T.Circle(x, 0.5, 2.0).sample(0.25),
        X,
        "vector",
        refused=lambda: _without(vector_refused(X), *any_length),
    )
    for arg in ("radius", "period"):
        kw = {"radius": 0.5, "period": 2.0}

        def circle(x: Any, arg: str = arg, kw: dict[str, float] = kw) -> Any:
            return T.Circle(X, **{**kw, arg: x}).sample(0.25)

        yield Target("Circle", arg, circle, kw[arg], "scalar", {"value": TrajectoryError})
    yield Target(
        "Line",
        "start",
        lambda x: T.Line(x, X, 2.0).sample(0.5),
        A,
        "vector",
        refused=lambda: _without(vector_refused(A), *any_length),
    )
    yield Target("Line", "end", lambda x: T.Line(X, x, 2.0).sample(0.5), A, "vector")
    yield Target(
        "Line",
        "duration",
        lambda x: T.Line(X, A, x).sample(0.5),
        2.0,
        "scalar",
        {"value": TrajectoryError},
    )
    points = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 1.0]])
    times = np.array([0.0, 1.0, 3.0])
    yield Target(
        "Waypoints",
        "points",
        lambda x: T.Waypoints(x, times).sample(0.5),
        points,
        "matrix",
        refused=lambda: matrix_refused(points, False),
    )
    yield Target(
        "Waypoints", "times", lambda x: T.Waypoints(points, x).sample(0.5), times, "vector"
    )
    for arg, ref in (("l1", 1.0), ("l2", 0.5), ("duration", 4.0)):
        yield Target(
            "paper_two_link",
            arg,
            lambda x, arg=arg: T.paper_two_link(**{arg: x}).sample(1.0),
            ref,
            "scalar",
            {"value": TrajectoryError},
        )
    circle = T.Circle(X, 0.5, 2.0)
    yield Target(
        "Circle.sample",
        "t",
        circle.sample,
        0.25,
        "scalar",
        {"value": TrajectoryError},
        lambda: (
            (i, v, k)
            for i, v, k in scalar_refused(0.25, negative=False)
            if i not in ("bool", "complex")
        ),
    )
    yield Target(
        "Circle.sample_many",
        "ts",
        circle.sample_many,
        ts_,
        "vector",
        {"shape": TrajectoryError, "finite": TrajectoryError},
        lambda: (
            (i, v, k) for i, v, k in vector_refused(ts_) if i in ("string", "nan", "inf", "-inf")
        ),
    )


MOTOR = {
    "resistance": 2.0,
    "inductance": 0.25,
    "torque_constant": 0.5,
    "back_emf_constant": 0.5,
    "rotor_inertia": 0.125,
    "viscous_friction": 0.0625,
    "gear_ratio": 64.0,
    "max_voltage": 32.0,
}


def _motor_sensor_targets() -> Iterator[Target]:
    for arg, ref in MOTOR.items():

        def motor(x: Any, arg: str = arg) -> Any:
            m = ts.DCMotor(**{**MOTOR, arg: x})
            return [getattr(m, a) for a in MOTOR]

        yield Target("DCMotor", f"DCMotor.{arg}", motor, ref, "scalar", {"value": ParameterError})
    sensors = {
        "encoder_resolution": 0.0625,
        "camera_noise": 0.125,
        "camera_latency": 0.25,
        "camera_rate": 32.0,
        "camera_dropout": 0.5,
    }
    for arg, ref in sensors.items():

        def sensor(x: Any, arg: str = arg) -> Any:
            s = ts.Sensors(**{arg: x}, seed=1)
            return getattr(s, arg)

        yield Target("Sensors", arg, sensor, ref, "scalar", {"value": ParameterError})

    def seed_refused() -> Iterator[tuple[str, Any, str]]:
        yield "string", "abc", "value"
        yield "negative", -1, "value"
        yield "float", 1.5, "value"

    yield Target(
        "Sensors",
        "seed",
        lambda x: ts.Sensors(camera_noise=0.1, seed=x).measure_task(0.0, X),
        3,
        "scalar",
        {"value": ParameterError},
        seed_refused,
        lambda: iter([("int", 3), ("np.int64", np.int64(3)), ("np.uint8", np.uint8(3))]),
    )


TARGETS = [
    *_arm_targets(),
    *_control_targets(),
    *_identify_targets(),
    *_simulate_targets(),
    *_trajectory_targets(),
    *_motor_sensor_targets(),
]
ACCEPTED = [
    pytest.param(t, value, id=f"{t.name}-{t.arg}-{ident}")
    for t in TARGETS
    for ident, value in t.accepted_variants()
]
REFUSED = [
    pytest.param(t, value, kind, id=f"{t.name}-{t.arg}-{ident}")
    for t in TARGETS
    for ident, value, kind in t.refused_variants()
]


# ------------------------------------------------------------------------------ tests
@pytest.mark.parametrize(("target", "value"), ACCEPTED)
def test_accepted(target: Target, value: Any) -> None:
    """Converted, and the same result as the float64 contiguous reference input."""
    expected = _values(target.call(target.reference))
    got = _values(target.call(value))
    assert np.isfinite(got).all()
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize(("target", "value", "kind"), REFUSED)
def test_refused(target: Target, value: Any, kind: str) -> None:
    """A specific taskspace error whose message names the argument (and the expected shape)."""
    error = target.errors[kind]
    with pytest.raises(TaskspaceError) as info:
        target.call(value)
    err = info.value
    assert isinstance(err, error), f"{type(err).__name__} instead of {error}: {err}"
    message = str(err)
    assert target.arg in message, f"message does not name {target.arg!r}: {message}"
    if kind == "shape" and target.kind == "vector" and type(err) is DimensionError:
        n = len(target.reference)
        assert f"({n},)" in message or "1-D" in message, message


def test_counts() -> None:
    """Bookkeeping for the issue: every target has both kinds of case."""
    assert len(TARGETS) >= 60
    names = {t.name for t in TARGETS}
    for t in TARGETS:
        assert any(True for _ in t.accepted_variants()), t.name
        assert any(True for _ in t.refused_variants()), t.name
    assert {
        "Arm.rnea",
        "PID",
        "TaskSpaceController.step",
        "identify.kinematics",
        "simulate",
    } <= names
    assert len(ACCEPTED) + len(REFUSED) >= 600


def test_fixed_target_does_not_freeze_the_callers_array() -> None:
    x = np.array([1.0, 0.5])
    ts.trajectories.Fixed(x)
    assert x.flags.writeable


def test_non_finite_jacobian_refused_by_every_mapping() -> None:
    """No mapping returns NaN or lets numpy's LinAlgError out for a NaN J (checked form)."""
    bad = J.copy()
    bad[0, 0] = np.nan
    for mapping in (ts.Transpose(), ts.Inverse(), ts.PseudoInverse(), ts.DampedLeastSquares()):
        with pytest.raises(NonFiniteError, match="J"):
            mapping(bad, F)
        with pytest.raises(NonFiniteError, match="J"):
            mapping.matrix(bad)


def test_dropout_x_falls_back_to_model_kinematics() -> None:
    """A measured x with any NaN is a camera dropout: same torque as x = FK(q) of the model."""
    fk = ARM.task_position(Q)
    expected = _controller_step(x=fk)
    for x in (np.full(2, np.nan), np.array([fk[0], np.nan]), np.array([np.inf, fk[1]]), None):
        np.testing.assert_allclose(_controller_step(x=x), expected, rtol=0, atol=1e-12)
