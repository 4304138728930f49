"""``repr(PID)`` from remembered gain texts is the plain ``np.array2string`` text."""

from __future__ import annotations

import numpy as np

import taskspace as ts
from taskspace.pid import gain_text


def _plain(pid: ts.PID) -> str:
    def fmt(a: np.ndarray) -> str:
        return f"{float(a):g}" if a.ndim == 0 else np.array2string(a, precision=4)

    return (
        f"PID(kp={fmt(pid.kp)}, ki={fmt(pid.ki)}, kd={fmt(pid.kd)}, "
        f"anti_windup={pid.anti_windup!r})"
    )


def test_a_gain_changed_in_place_shows_its_new_value() -> None:
    pid = ts.PID(np.array([400.0, 400.0]), np.array([1.0, 2.0]), 40.0)
    first = repr(pid)
    assert first == _plain(pid) and repr(pid) == first
    pid.kp[1] = 123.456789
    assert repr(pid) == _plain(pid) != first
    assert "123.4568" in repr(pid)


def test_the_print_options_are_part_of_the_text() -> None:
    a = np.array([1e-9, 2.5, 1234.56789, 7.0])
    plain = gain_text(a)
    for options in (
        {"suppress": True},
        {"linewidth": 20},
        {"sign": "+"},
        {"floatmode": "unique"},
        {"formatter": {"float": lambda v: f"<{v:.1f}>"}},
    ):
        with np.printoptions(**options):
            assert gain_text(a) == np.array2string(a, precision=4)
            assert gain_text(a) != plain, options
    assert gain_text(a) == plain


def test_equal_values_of_other_dtypes_or_shapes_are_not_confused() -> None:
    for a in (np.array([1, 2]), np.array([1.0, 2.0]), np.array([1.0, 2.0], dtype=np.float32)):
        assert gain_text(a) == np.array2string(a, precision=4)
    assert gain_text(np.zeros((2, 2))) == np.array2string(np.zeros((2, 2)), precision=4)
