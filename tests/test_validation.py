"""The one set of validators (taskspace._validation), as every layer uses them."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace._validation import positive
from taskspace.errors import ParameterError, TrajectoryError


@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf, "1", True, 1 + 0j])
def test_positive_refuses_what_is_not_a_finite_positive_number(value) -> None:
    with pytest.raises(ParameterError, match="x"):
        positive("x", value)


def test_positive_returns_a_float_and_allows_zero_when_asked() -> None:
    assert positive("x", np.float32(2.5)) == 2.5 and type(positive("x", 3)) is float
    assert positive("x", 0, allow_zero=True) == 0.0
    with pytest.raises(ParameterError, match=">= 0"):
        positive("x", -1e-9, allow_zero=True)


def test_each_layer_raises_its_own_error_class_through_the_same_check() -> None:
    with pytest.raises(TrajectoryError, match=r"Circle: radius \[m\] must be finite and > 0"):
        ts.trajectories.Circle([0.0, 0.0], -1.0, 1.0)
    with pytest.raises(ParameterError, match="bandwidth must be finite and > 0"):
        ts.gains.suggest(ts.Arm.two_link(), "transpose", bandwidth=0.0)
    with pytest.raises(ParameterError, match="damping must be finite and > 0"):
        ts.mappings.DampedLeastSquares(damping=np.nan)
    with pytest.raises(ParameterError, match="tracking_time"):
        ts.PID(1.0, 1.0, 1.0, tracking_time=-1.0)


def test_messages_show_plain_numbers_not_numpy_reprs() -> None:
    for value in (np.float64(-1.5), np.int64(0), np.array(-2.0)):
        with pytest.raises(ParameterError) as info:
            positive("x", value)
        assert "np." not in str(info.value) and "array(" not in str(info.value)
    with pytest.raises(ParameterError, match=r"got \[0, 0\]") as info:
        ts.Arm.two_link(task=[0, 0])
    arm, other = ts.Arm.two_link(), ts.Arm.two_link(task=[0])
    ctrl = ts.TaskSpaceController(arm, ts.PID(1.0))
    with pytest.raises(ts.TaskspaceError) as info:
        ctrl.set_arm(other)
    assert "np.int64" not in str(info.value) and "[0, 1]" in str(info.value)
