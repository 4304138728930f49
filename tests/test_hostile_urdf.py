"""Hostile URDF inputs, round 2: one hardened parse, then the tree is validated.

Every case is generated from the paper's two-link URDF by a one-line edit, so each test
names exactly one fault; every case ends in a specific :class:`UrdfError` or one
:class:`UrdfWarning` whose message names the element and the fix, and nothing urdfdom
prints reaches the terminal.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description import checks as urdf_checks
from taskspace.description.checks import tree as tree_checks
from taskspace.description.examples import robots_dir
from taskspace.description.two_link import two_link_urdf
from taskspace.errors import FrameNotFoundError, UrdfError, UrdfWarning

BASE = two_link_urdf()
MASS1 = '<mass value="2.0"/>'
AXIS1 = '<axis xyz="0 0 1"/>'
HINT = '<gravity xyz="0 -9.81 0"/>'
INERTIA2 = (
    'ixx="0.0002" ixy="0" ixz="0" iyy="0.02093333333333333" iyz="0" izz="0.02093333333333333"'
)


def _edit(old: str, new: str, count: int = 1) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, count)


def _load(text: str | Path, **kwargs: object) -> ts.Arm:
    """Load with UrdfWarning promoted to an error (so an error case cannot also warn)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        return ts.Arm.from_urdf(text, **kwargs)  # type: ignore[arg-type]


# ---------------------------------------------------- strict float grammar (generated)
_DIGIT_SYSTEMS = {  # 2 in each: float() and \d accept them all, urdfdom reads none
    "ARABIC-INDIC DIGIT TWO": "\u0662",
    "DEVANAGARI DIGIT TWO": "\u0968",
    "FULLWIDTH DIGIT TWO": "\uff12",
    "BENGALI DIGIT TWO": "\u09e8",
    "MATHEMATICAL BOLD DIGIT TWO": "\U0001d7d0",
}


@pytest.mark.parametrize("unicode_name", sorted(_DIGIT_SYSTEMS))
def test_mass_in_non_ascii_digits_is_refused(unicode_name: str) -> None:
    digit = _DIGIT_SYSTEMS[unicode_name]
    assert float(digit + ".0") == 2.0  # Python itself would read it
    with pytest.raises(UrdfError, match=re.escape(unicode_name)) as info:
        _load(_edit(MASS1, f'<mass value="{digit}.0"/>'))
    assert "urdfdom would silently drop the <inertial>" in str(info.value)
    assert "ASCII digits 0-9" in str(info.value)


@pytest.mark.parametrize(
    ("old", "new", "where"),
    [
        ('xyz="1.0 0 0"', 'xyz="\u0661.0 0 0"', "<origin xyz="),
        ('effort="1000"', 'effort="\u0661000"', "<limit effort="),
        (AXIS1, '<axis xyz="0 0 \uff11"/>', "<axis xyz="),
    ],
)
def test_non_ascii_digits_anywhere_are_refused(old: str, new: str, where: str) -> None:
    with pytest.raises(UrdfError, match=re.escape(where)):
        _load(_edit(old, new))


# ------------------------------------------------------ duplicate elements (generated)
@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (AXIS1, AXIS1 + '<origin xyz="0 0 1"/>', "joint 'joint1' has 2 <origin> elements"),
        (AXIS1, AXIS1 + '<axis xyz="0 1 0"/>', "joint 'joint1' has 2 <axis> elements"),
        (AXIS1, AXIS1 + '<limit effort="1" velocity="1"/>', "joint 'joint1' has 2 <limit>"),
        (AXIS1, AXIS1 + '<child link="link2"/>', "joint 'joint1' has 2 <child>"),
        (MASS1, MASS1 + '<mass value="3.0"/>', "link 'link1' <inertial> has 2 <mass>"),
        (
            "</inertial>",
            '</inertial><inertial><mass value="5"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>',
            "link 'link1' has 2 <inertial> elements",
        ),
    ],
)
def test_duplicate_elements_are_refused(old: str, new: str, message: str) -> None:
    with pytest.raises(UrdfError, match=re.escape(message)) as info:
        _load(_edit(old, new))
    assert "silently use the first" in str(info.value)


# --------------------------------------------------------------------------- mimic
@pytest.mark.parametrize(
    ("new", "message"),
    [
        ('<mimic joint="joint1"/>', "joint 'joint1' mimics itself"),
        ("<mimic/>", "<mimic> has no joint= attribute"),
        ('<mimic joint="tip_joint"/>', "only revolute, continuous and prismatic"),
    ],
)
def test_mimic_nonsense_is_refused(new: str, message: str) -> None:
    with pytest.raises(UrdfError, match=re.escape(message)):
        _load(_edit(AXIS1, AXIS1 + new))


def test_mimic_cycle_is_refused() -> None:
    text = BASE.replace(AXIS1, AXIS1 + '<mimic joint="joint2"/>', 1)
    text = text.replace(f"{AXIS1}\n    <limit", f'{AXIS1}<mimic joint="joint1"/>\n    <limit')
    assert text.count("<mimic") == 2
    with pytest.raises(UrdfError, match=r"mimic joints form a cycle \('joint1' -> 'joint2'"):
        _load(text)


def test_fixed_joint_with_mimic_loads_with_a_warning() -> None:
    """A fixed joint cannot follow anything: its tag is ignored, said, and the arm loads."""
    text = BASE.replace(
        '<joint name="tip_joint" type="fixed">',
        '<joint name="tip_joint" type="fixed"><mimic joint="joint1"/>',
        1,
    )
    assert text.count("<mimic") == 1
    with pytest.warns(UrdfWarning, match="joint 'tip_joint' is fixed: its <mimic> of 'joint1'"):
        arm = ts.Arm.from_urdf(text)
    assert arm.nq == 2


def test_talos_arm_with_mimic_tags_on_fixed_joints_loads() -> None:
    """example-robot-data's Talos arm: six fixed gripper joints carry <mimic> tags."""
    path = robots_dir() / "talos_data" / "robots" / "talos_left_arm.urdf"
    with pytest.warns(UrdfWarning, match="is fixed: its <mimic>"):
        arm = ts.Arm.from_urdf(path, ee="arm_left_7_link")
    assert arm.nq == 6  # the file starts at arm_left_1_link: joints 2 to 7 move the hand


def test_mimic_across_units_warns() -> None:
    text = _edit('<joint name="joint2" type="revolute">', '<joint name="joint2" type="prismatic">')
    text = text.replace(AXIS1, AXIS1 + '<mimic joint="joint2"/>', 1)
    with (
        pytest.warns(UrdfWarning, match="converts between m and rad"),
        pytest.raises(ts.UrdfError, match="cannot build it as a mimic joint"),
    ):
        ts.Arm.from_urdf(text)  # joint1 follows its own child: Pinocchio cannot build that


# ------------------------------------------------------------------ the gravity hint
def test_gravity_hint_is_obeyed() -> None:
    np.testing.assert_allclose(_load(BASE).gravity_vector, [0.0, -9.81, 0.0])


def test_commented_out_gravity_hint_is_not_obeyed() -> None:
    text = _edit(HINT, '<!-- <gravity xyz="0 9.81 0"/> -->')
    np.testing.assert_allclose(_load(text).gravity_vector, [0.0, 0.0, -9.81])  # the default


def test_single_quoted_gravity_hint_is_obeyed() -> None:
    arm = _load(_edit(HINT, "<gravity  xyz='0 0 -1.62' />"))  # the Moon
    np.testing.assert_allclose(arm.gravity_vector, [0.0, 0.0, -1.62])
    q = arm.neutral() + 0.3
    assert np.isfinite(arm.gravity(q)).all()  # g(q) is linear in the gravity vector:
    moon = arm.gravity(q)
    earth = _load(_edit(HINT, "<gravity xyz='0 0 -9.81'/>")).gravity(q)
    np.testing.assert_allclose(moon * 9.81 / 1.62, earth, rtol=1e-12, atol=1e-12)


def test_nested_gazebo_gravity_is_not_a_hint() -> None:
    text = _edit(HINT, '<gazebo reference="base"><gravity>true</gravity></gazebo>')
    np.testing.assert_allclose(_load(text).gravity_vector, [0.0, 0.0, -9.81])


@pytest.mark.parametrize(
    ("hint", "message"),
    [
        ('<gravity xyz="0 0 -9.81e6"/>', "beyond the 1000 m/s² limit"),
        ('<gravity xyz="0 0 1e999"/>', "beyond the 1000 m/s² limit"),
        ('<gravity xyz="0 -9.81"/>', "must be 3 plain numbers"),
        ('<gravity xyz="0 nan 0"/>', "must be 3 plain numbers"),
        ("<gravity/>", "<gravity> has no xyz= attribute"),
    ],
)
def test_bad_gravity_hint_is_refused(hint: str, message: str) -> None:
    with pytest.raises(UrdfError, match=re.escape(message)):
        _load(_edit(HINT, hint))


def test_two_gravity_hints_warn_and_the_first_is_used() -> None:
    text = _edit(HINT, HINT + '<gravity xyz="0 0 -9.81"/>')
    with pytest.warns(UrdfWarning, match="2 <gravity> hints") as record:
        arm = ts.Arm.from_urdf(text)
    assert len(record) == 1 and record[0].filename == __file__
    np.testing.assert_allclose(arm.gravity_vector, [0.0, -9.81, 0.0])


# ----------------------------------------------------------- masses and inertias
@pytest.mark.parametrize("mass", ["1e-300", "1e300", "2e6", "5e-13"])
def test_absurd_mass_is_refused(mass: str) -> None:
    with pytest.raises(UrdfError, match=r"outside \[1e-12, 1e\+06\] kg"):
        _load(_edit(MASS1, f'<mass value="{mass}"/>'))


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ('xyz="1.0 0 0"', 'xyz="1.0 0 1e300"', "|1e+300| m is beyond the 10000 m limit"),
        ('xyz="0.5 0 0" rpy="0 0 0"', 'xyz="0.5 0 0" rpy="0 1e300 0"', "beyond the 1000 rad"),
        ('xyz="0.5 0 0" rpy="0 0 0"', 'xyz="-2e4 0 0" rpy="0 0 0"', "|2e+04| m is beyond"),
    ],
)
def test_absurd_origin_is_refused(old: str, new: str, fragment: str) -> None:
    # an offset along the joint axis changes no torque: only the check catches it
    with pytest.raises(UrdfError, match=re.escape(fragment)):
        _load(_edit(old, new))


def test_absurd_inertia_is_refused() -> None:
    with pytest.raises(UrdfError, match="exceeds 1e\\+06 kg·m²"):
        _load(_edit('ixx="0.0004"', 'ixx="1e300"'))


def test_tiny_but_plausible_mass_loads() -> None:
    arm = _load(_edit(MASS1, '<mass value="1e-9"/>'))  # 1 µg: a dummy link
    assert np.isfinite(arm.forward_dynamics(arm.neutral(), np.zeros(2), np.ones(2))).all()


def _massless_link2() -> str:
    return _edit('<mass value="1.0"/>', '<mass value="0"/>').replace(
        INERTIA2, 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'
    )


def test_massless_moving_subtree_warns_and_dynamics_refuse() -> None:
    with pytest.warns(UrdfWarning, match="joint 'joint2' moves links with zero total mass"):
        arm = ts.Arm.from_urdf(_massless_link2())
    M = arm.mass_matrix(arm.neutral())
    assert M[1, 1] == 0.0  # the singularity the warning is about
    assert np.isfinite(arm.jacobian(arm.neutral())).all()  # kinematics still work
    with pytest.raises(ts.NumericalError, match="singular"):
        arm.forward_dynamics(arm.neutral(), np.zeros(2), np.ones(2))


def test_locked_massless_branch_does_not_warn() -> None:
    # a massless finger that does not move the end effector is locked: no singularity
    finger = (
        '<link name="finger"/><joint name="finger_joint" type="revolute"><parent link="link2"/>'
        '<child link="finger"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    arm = _load(_edit("</robot>", finger), ee="tip")
    assert arm.nv == 2


# -------------------------------------------------------- size bounds (generated)
def _chain(n: int) -> str:
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(n)
    )
    return f'<robot name="chain">{links}{joints}</robot>'


def test_2000_link_chain_is_refused_before_pinocchio(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    monkeypatch.setattr(pin, "buildModelFromXML", lambda *a: calls.append(1))
    with pytest.raises(UrdfError, match=r"2000 degrees of freedom exceed the limit of 100"):
        ts.Arm.from_urdf(_chain(2000))
    assert calls == []


def test_dof_limit_is_overridable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tree_checks, "MAX_DOF", 4)
    with pytest.raises(UrdfError, match="5 degrees of freedom exceed the limit of 4"):
        urdf_checks.check_urdf_text(_chain(5), "<chain>")
    monkeypatch.setattr(tree_checks, "MAX_DOF", 5)
    urdf_checks.check_urdf_text(_chain(5), "<chain>")


# ------------------------------------------------- declarations: no false refusals
@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("<robot", "<!-- an example: <!DOCTYPE robot [<!ENTITY x 'y'>]> -->\n<robot"),
        ('<link name="base"/>', '<link name="base"><![CDATA[<!DOCTYPE robot>]]></link>'),
    ],
)
def test_doctype_text_in_a_comment_or_cdata_is_not_refused(old: str, new: str) -> None:
    assert _load(_edit(old, new)).nv == 2


def test_real_doctype_after_a_comment_is_refused_with_its_line() -> None:
    text = _edit("<robot", "<!-- <!DOCTYPE in a comment> -->\n<!DOCTYPE robot>\n<robot")
    line = text[: text.index("<!DOCTYPE robot>")].count("\n") + 1
    with pytest.raises(UrdfError, match=f"<!DOCTYPE at line {line} refused"):
        _load(text)


# ---------------------------------------------------------- urdfdom console output
def _noisy_builder(fail: bool):  # type: ignore[no-untyped-def]
    real = pin.buildModelFromXML

    def build(text: str) -> pin.Model:
        os.write(2, b"\x1b[31mError:   urdfdom says something odd\n\x1b[0m")
        os.write(1, b"console_bridge info line\n")
        if fail:
            raise ValueError("could not build")
        return real(text)

    return build


def test_urdfdom_output_on_failure_goes_into_the_error(
    monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(pin, "buildModelFromXML", _noisy_builder(fail=True))
    with pytest.raises(UrdfError, match="urdfdom said: Error:   urdfdom says something odd"):
        ts.Arm.from_urdf(BASE)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_urdfdom_output_on_success_becomes_one_warning(
    monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(pin, "buildModelFromXML", _noisy_builder(fail=False))
    with pytest.warns(UrdfWarning, match="urdfdom reported while parsing: Error") as record:
        ts.Arm.from_urdf(BASE)
    assert len(record) == 1 and "\x1b" not in str(record[0].message)
    assert record[0].filename == __file__
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    os.write(2, b"after\n")  # the descriptors are restored
    assert capfd.readouterr().err == "after\n"


# ---------------------------------------------------------- reading text and files
def test_bom_text_is_read_as_urdf_not_as_a_path() -> None:
    assert _load("\ufeff" + BASE).nv == 2
    assert _load("\ufeff  \n" + BASE).nv == 2  # a triple-quoted string: "\n<?xml ..."
    assert _load("\n" + BASE.split("\n", 1)[1]).nv == 2


def test_long_text_that_is_neither_xml_nor_a_path_is_a_short_error() -> None:
    text = "robot " * 50_000
    with pytest.raises(UrdfError, match="300000-character string") as info:
        ts.Arm.from_urdf(text)
    assert len(str(info.value)) < 300  # never echoes the text


@pytest.mark.parametrize("length", [300, 5000])
def test_overlong_path_is_a_urdf_error(length: int) -> None:
    with pytest.raises(UrdfError, match=r"cannot be read: file name too long|string starting"):
        ts.Arm.from_urdf("x" * length + ".urdf")


def test_symlink_loop_is_a_urdf_error(tmp_path: Path) -> None:
    (tmp_path / "a.urdf").symlink_to(tmp_path / "b.urdf")
    (tmp_path / "b.urdf").symlink_to(tmp_path / "a.urdf")
    with pytest.raises(UrdfError, match="cannot be read: too many levels of symbolic links"):
        ts.Arm.from_urdf(tmp_path / "a.urdf")


def test_fifo_is_not_reported_as_missing(tmp_path: Path) -> None:
    fifo = tmp_path / "arm.urdf"
    os.mkfifo(fifo)
    with pytest.raises(UrdfError, match=r"is a FIFO \(named pipe\)") as info:
        ts.Arm.from_urdf(fifo)  # returns at once: the FIFO is never opened
    assert "does not exist" not in str(info.value)


@pytest.mark.parametrize("codec", ["utf-16", "utf-16-be", "utf-8-sig"])
def test_utf16_and_bom_files_are_decoded(codec: str, tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    raw = BASE.encode(codec)
    if codec == "utf-16-be":
        raw = b"\xfe\xff" + raw
    path.write_bytes(raw)
    arm = _load(path)
    np.testing.assert_allclose(arm.gravity_vector, [0.0, -9.81, 0.0])


def test_utf16_without_bom_is_named_as_utf16(tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_bytes(BASE.encode("utf-16-le"))
    with pytest.raises(UrdfError, match="UTF-16 text without a byte-order mark") as info:
        ts.Arm.from_urdf(path)
    assert "binary" not in str(info.value)


def test_lone_surrogate_in_text_is_a_urdf_error() -> None:
    with pytest.raises(UrdfError, match=re.escape("lone surrogate U+D800 at line 10")):
        ts.Arm.from_urdf(_edit('name="two_link"', 'name="two\ud800link"'))


def test_lone_surrogate_in_a_path_is_a_urdf_error() -> None:
    with pytest.raises(UrdfError, match=r"does not exist|cannot be read"):
        ts.Arm.from_urdf("arm\udcff.urdf")


# ------------------------------------------------------------- short frame messages
def test_missing_frame_message_is_short_and_suggests_close_names() -> None:
    text = _chain(60).replace('<link name="l60"/>', '<link name="gripper_tool_frame"/>')
    text = text.replace('<child link="l60"/>', '<child link="gripper_tool_frame"/>')
    with pytest.raises(FrameNotFoundError, match="did you mean 'gripper_tool_frame'") as info:
        ts.Arm.from_urdf(text, ee="gripper_tool_frme")
    message = str(info.value)
    assert len(message) < 300 and "61 links" in message


def test_missing_frame_message_never_echoes_a_huge_name() -> None:
    with pytest.raises(FrameNotFoundError) as info:
        ts.Arm.from_urdf(BASE, ee="x" * 100_000)
    assert len(str(info.value)) < 300
