"""``repr(PID)`` and ``PID.copy`` on their fast paths: the plain ``array2string`` text and
the ``deepcopy`` copy."""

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


def _same_copy(a: ts.PID, b: ts.PID) -> None:
    assert type(a) is type(b) and vars(a).keys() == vars(b).keys()
    for name, value in vars(a).items():
        other = vars(b)[name]
        if isinstance(value, np.ndarray):
            assert value.dtype == other.dtype and value.shape == other.shape, name
            assert value.tobytes() == other.tobytes() and value.flags.writeable, name
        else:
            assert type(value) is type(other) and value == other, name


def _deep(pid: ts.PID) -> ts.PID:
    import copy

    new = copy.deepcopy(pid)
    new._allocate(pid.integral.shape[0])
    return new


def test_pid_copy_is_the_deep_copy_and_shares_nothing() -> None:
    gains = np.array([400.0, 300.0, 200.0])
    for pid in (
        ts.PID(gains, gains, 40.0, integral_limit=np.array([1.0, 2.0, 3.0])),
        ts.PID(2000.0, 10000.0, 100.0, anti_windup="back_calculation", tracking_time=0.3),
    ):
        assert (pid.kp is pid.ki) == (pid.kp.ndim == 1)  # one array given twice
        pid.reset(3)
        pid.update(np.array([0.1, -0.2, 0.3]), np.zeros(3), 1e-3)
        new = pid.copy()
        _same_copy(new, _deep(pid))
        for name, value in vars(new).items():
            if isinstance(value, np.ndarray):
                assert not any(
                    np.shares_memory(value, v)
                    for v in vars(pid).values()
                    if isinstance(v, np.ndarray)
                ), name
        assert (new.kp is new.ki) == (pid.kp is pid.ki)  # one array stays one, as deepcopy keeps it
        before = pid.kp.copy()
        new.kp[...] = 1.0
        assert np.array_equal(pid.kp, before)


def test_a_pid_subclass_or_an_odd_attribute_is_deep_copied() -> None:
    class Tagged(ts.PID):
        pass

    tagged = Tagged(1.0, 2.0, 3.0)
    tagged.notes = ["a"]
    assert type(tagged.copy()) is Tagged and tagged.copy().notes == ["a"]
    assert tagged.copy().notes is not tagged.notes
    plain = ts.PID(1.0, 2.0, 3.0)
    plain.history = [1, 2]  # a mutable attribute: deepcopy copies it
    assert plain.copy().history == [1, 2] and plain.copy().history is not plain.history
