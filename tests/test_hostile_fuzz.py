"""Generated hostile URDFs: any value in any number urdfdom reads is either
refused with a UrdfError or loads into an arm whose dynamics are finite or refused with a
NumericalError, never NaN and never a foreign exception."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import taskspace as ts
from taskspace.description.two_link import two_link_urdf
from taskspace.errors import NumericalError, UrdfError, UrdfWarning

BASE = two_link_urdf()
# (text to replace, with a {} for the hostile value): one number of each kind
SLOTS = (
    '<mass value="{}"/>',
    'ixx="{}" ixy="0" ixz="0" iyy="0.1668666666666667"',
    '<origin xyz="1.0 0 {}" rpy="0 0 0"/>',
    '<origin xyz="0.5 0 0" rpy="0 {} 0"/>',
    'effort="{}" velocity="20"/>',
    '<axis xyz="0 {} 1"/>',
    '<gravity xyz="0 {} 0"/>',
)
ORIGINALS = (
    '<mass value="2.0"/>',
    'ixx="0.0004" ixy="0" ixz="0" iyy="0.1668666666666667"',
    '<origin xyz="1.0 0 0" rpy="0 0 0"/>',
    '<origin xyz="0.5 0 0" rpy="0 0 0"/>',
    'effort="1000" velocity="20"/>',
    '<axis xyz="0 0 1"/>',
    '<gravity xyz="0 -9.81 0"/>',
)
_DIGITS = "0123456789\u0662\u0968\uff12\u09e8.eE+- _x"
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-1e308, max_value=1e308).map(lambda x: f"{x:.3e}"),
    st.text(alphabet=_DIGITS, min_size=0, max_size=8),
    st.sampled_from(["1e-300", "1e300", "-0", "1e999", "0x10", "1_0", " 1", "1,5", "١"]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(slot=st.integers(0, len(SLOTS) - 1), value=VALUES)
def test_any_value_is_refused_or_gives_finite_dynamics(slot: int, value: str) -> None:
    original = ORIGINALS[slot]
    assert original in BASE
    text = BASE.replace(original, SLOTS[slot].format(value.replace('"', "")), 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfWarning)
        try:
            arm = ts.Arm.from_urdf(text)
        except UrdfError as err:
            assert len(str(err)) < 1000
            return
    q = np.array([0.3, -0.4])
    assert np.isfinite(arm.jacobian(q)).all()
    try:
        qdd = arm.forward_dynamics(q, np.zeros(2), np.ones(2))
    except NumericalError:
        return
    assert np.isfinite(qdd).all()
    assert np.isfinite(arm.gravity(q)).all()
