"""Hostile URDF inputs and parser security.

Every file under ``tests/data/urdf_hostile/`` goes through ``ts.Arm.from_urdf`` and is met
either by a specific error with a message that names the file and the fault, or by a load
plus one :class:`UrdfWarning` naming the oddity, or (for the sound controls) by a clean
load. Huge and deeply nested inputs are generated in ``tmp_path`` at test time. Nothing
urdfdom would print reaches stderr: every fault is caught before Pinocchio's parser.
"""

from __future__ import annotations

import re
import socket
import sys
import tracemalloc
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description import checks as urdf_checks
from taskspace.errors import UrdfError, UrdfWarning

DATA = Path(__file__).parent / "data" / "urdf_hostile"

# file -> (expected outcome, message fragment). The outcome is an error class (raised),
# UrdfWarning (loads, warns once) or None (loads with no warning: the sound controls).
CASES: dict[str, tuple[type[Exception] | type[Warning] | None, str]] = {
    # not a URDF at all
    "empty.urdf": (UrdfError, "empty"),
    "whitespace_only.urdf": (UrdfError, "empty"),
    "truncated.urdf": (UrdfError, "looks truncated"),
    "not_xml.urdf": (UrdfError, "not well-formed XML"),
    "json_not_xml.urdf": (UrdfError, "not well-formed XML"),
    "binary.urdf": (UrdfError, "binary data"),
    "control_characters.urdf": (UrdfError, "binary data (control character U+0001"),
    "latin1_not_utf8.urdf": (UrdfError, "not UTF-8"),
    "wrong_root_element.urdf": (UrdfError, "root element is <sdf>, expected <robot>"),
    "two_root_elements.urdf": (UrdfError, "exactly one root element"),
    "deep_nesting.urdf": (UrdfError, "nested deeper than 64 levels"),
    # entities and declarations: refused before any parser runs
    "billion_laughs.urdf": (UrdfError, "<!DOCTYPE at line 2 refused"),
    "external_entity_file.urdf": (UrdfError, "no external file or URL is read"),
    "external_entity_http.urdf": (UrdfError, "<!DOCTYPE at line 2 refused"),
    "parameter_entity_http.urdf": (UrdfError, "<!DOCTYPE at line 2 refused"),
    "external_dtd.urdf": (UrdfError, "<!DOCTYPE at line 2 refused"),
    "undefined_entity.urdf": (UrdfError, "undefined entity"),
    # tree structure
    "no_links.urdf": (UrdfError, "no <link> element"),
    "unnamed_link.urdf": (UrdfError, "<link> number 5 has no name="),
    "duplicate_link.urdf": (UrdfError, "link name 'link1' is used 2 times"),
    "duplicate_joint.urdf": (UrdfError, "joint name 'joint1' is used 2 times"),
    "missing_parent.urdf": (UrdfError, "parent link 'no_such_base' is not defined"),
    "missing_child.urdf": (UrdfError, "child link 'link_missing' is not defined"),
    "two_roots.urdf": (UrdfError, "2 root links ('base', 'floating_part')"),
    "two_parents.urdf": (UrdfError, "'link2' is the child of two joints"),
    "cycle.urdf": (UrdfError, "joints form a cycle"),
    "cycle_detached.urdf": (UrdfError, "links 'link3', 'link4' are not connected to the root"),
    "self_loop.urdf": (UrdfError, "joint 'loop' connects link 'link1' to itself"),
    "unknown_joint_type.urdf": (UrdfError, "unknown type 'spherical'"),
    "missing_joint_type.urdf": (UrdfError, "joint 'joint2' has no type="),
    "only_fixed_joints.urdf": (UrdfError, "no movable joint (1 joint, all fixed)"),
    # numbers urdfdom cannot read (or would silently drop)
    "nan_origin.urdf": (UrdfError, "<origin xyz='0 nan 0.5'>: 'nan' is not a finite number"),
    "inf_origin.urdf": (UrdfError, "<origin rpy='0 0 inf'>: 'inf' is not a finite number"),
    "nan_limit.urdf": (UrdfError, "<limit lower='nan'>"),
    "inf_limit.urdf": (UrdfError, "<limit upper='inf'>"),
    "nan_mass.urdf": (UrdfError, "urdfdom would silently drop the <inertial>"),
    "padded_mass.urdf": (UrdfError, "' 1.0 ' is not a finite number"),
    "missing_mass.urdf": (UrdfError, "<inertial> has no <mass>"),
    "nan_inertia.urdf": (UrdfError, "<inertial/inertia ixx='nan'>"),
    "axis_two_numbers.urdf": (UrdfError, "<axis xyz='0 1'> needs 3 numbers, found 2"),
    "negative_effort.urdf": (UrdfError, "<limit effort='-50'> is negative"),
    "revolute_without_limit.urdf": (UrdfError, "(revolute) has no <limit"),
    # physics Pinocchio loads silently
    "zero_axis.urdf": (UrdfError, "axis [0.0, 0.0, 0.0] is zero"),
    "negative_mass.urdf": (UrdfError, "link 'link2': mass -1 kg is negative"),
    "not_positive_definite_inertia.urdf": (UrdfError, "not positive semi-definite"),
    "indefinite_products_inertia.urdf": (UrdfError, "not positive semi-definite"),
    "lower_above_upper.urdf": (UrdfError, "lower limit 2 > upper limit 1"),
    # loadable oddities: a load plus a warning
    "non_normalized_axis.urdf": (UrdfWarning, "has norm 2, not 1; Pinocchio normalises it"),
    "triangle_inertia.urdf": (UrdfWarning, "violate the triangle inequality"),
    "frozen_joint.urdf": (UrdfWarning, "lower = upper = 0 (lower and upper= missing"),
    "floating_joint.urdf": (UrdfWarning, "joint 'joint2' is floating"),
    "mimic_missing_joint.urdf": (UrdfWarning, "mimics 'ghost'"),
    "mesh_package_escape.urdf": (UrdfWarning, "escapes its package 'urdf_hostile'"),
    "mesh_package_other_package.urdf": (UrdfWarning, "escapes its package 'urdf_hostile'"),
    "mesh_relative_escape.urdf": (UrdfWarning, "escapes its package"),
    "mesh_package_missing.urdf": (UrdfWarning, "does not exist: no urdf_hostile/meshes/missing"),
    "mesh_relative_missing.urdf": (UrdfWarning, "'meshes/missing.stl' does not exist"),
    "mesh_remote_url.urdf": (UrdfWarning, "it is never fetched"),
    # sound controls (no false alarms)
    "link_joint_same_name.urdf": (None, ""),
    "mesh_ok.urdf": (None, ""),
    "mesh_relative_ok.urdf": (None, ""),
}
ERRORS = [name for name, (kind, _) in CASES.items() if kind is UrdfError]
WARNED = [name for name, (kind, _) in CASES.items() if kind is UrdfWarning]
CLEAN = [name for name, (kind, _) in CASES.items() if kind is None]

# --------------------------------------------------------------------- audit recorder
_RECORDING: list[list[tuple[str, tuple[Any, ...]]]] = []
_WATCHED = ("open", "socket.", "urllib.Request", "http.client", "subprocess.Popen")


def _audit(event: str, args: tuple[Any, ...]) -> None:
    if _RECORDING and event.startswith(_WATCHED):
        _RECORDING[-1].append((event, args))


sys.addaudithook(_audit)  # audit hooks are permanent; this one only records while asked


class _Record:
    """Collect audited file opens and network calls made inside a ``with`` block."""

    def __enter__(self) -> list[tuple[str, tuple[Any, ...]]]:
        _RECORDING.append([])
        return _RECORDING[-1]

    def __exit__(self, *exc: object) -> None:
        _RECORDING.pop()


def _no_urdfdom_output(capfd: pytest.CaptureFixture[str]) -> None:
    out, err = capfd.readouterr()
    assert "Error:" not in err and "Error:" not in out, err


# ------------------------------------------------------------------------ the corpus
def test_corpus_has_a_case_for_every_file() -> None:
    files = {p.name for p in DATA.glob("*.urdf")}
    assert files == set(CASES)
    assert len(files) >= 30
    assert len(ERRORS) >= 30 and len(WARNED) >= 5


@pytest.mark.parametrize("name", ERRORS)
def test_error_file_is_refused_clearly(name: str, capfd: pytest.CaptureFixture[str]) -> None:
    _, fragment = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)  # an error case must not also warn
        with pytest.raises(UrdfError, match=re.escape(fragment)) as info:
            ts.Arm.from_urdf(DATA / name)
    assert isinstance(info.value, ts.TaskspaceError) and isinstance(info.value, ValueError)
    assert name in str(info.value)  # the message names the file
    _no_urdfdom_output(capfd)


@pytest.mark.parametrize("name", WARNED)
def test_oddity_loads_with_a_warning(name: str, capfd: pytest.CaptureFixture[str]) -> None:
    _, fragment = CASES[name]
    with pytest.warns(UrdfWarning, match=re.escape(fragment)) as record:
        arm = ts.Arm.from_urdf(DATA / name)
    assert len([w for w in record if issubclass(w.category, UrdfWarning)]) == 1
    assert name in str(record[0].message)
    assert record[0].filename == __file__  # points at the caller, not at taskspace
    q = arm.neutral()
    assert np.isfinite(arm.jacobian(q)).all() and np.isfinite(arm.gravity(q)).all()
    _no_urdfdom_output(capfd)


@pytest.mark.parametrize("name", CLEAN)
def test_sound_control_loads_without_warning(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        arm = ts.Arm.from_urdf(DATA / name)
    assert arm.nv == 2


def test_link_and_joint_sharing_a_name_means_the_link() -> None:
    arm = ts.Arm.from_urdf(DATA / "link_joint_same_name.urdf", ee="elbow")
    assert arm.model.frames[arm.ee_id].type == pin.BODY


@pytest.mark.parametrize(
    "name", [n for n in ERRORS if n not in ("binary.urdf", "latin1_not_utf8.urdf")]
)
def test_error_text_is_refused_like_the_file(name: str) -> None:
    text = (DATA / name).read_text(encoding="utf-8")
    if not text.lstrip().startswith("<"):  # from_urdf would take it for a path
        pytest.skip("not recognisable as URDF text")
    _, fragment = CASES[name]
    with pytest.raises(UrdfError, match=re.escape(fragment)):
        ts.Arm.from_urdf(text)


_AFTER_PARSE = {  # physics only the loaded model (or the checks after it) can judge
    CASES[n][1]
    for n in (
        "only_fixed_joints.urdf",
        "zero_axis.urdf",
        "negative_mass.urdf",
        "not_positive_definite_inertia.urdf",
        "lower_above_upper.urdf",
    )
}


def test_parser_is_not_reached_for_refused_text(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    monkeypatch.setattr(pin, "buildModelFromXML", lambda *a, **k: calls.append("called"))
    pre_parse = [n for n in ERRORS if CASES[n][1] not in _AFTER_PARSE]
    for name in pre_parse:
        with pytest.raises(UrdfError):
            ts.Arm.from_urdf(DATA / name)
    assert calls == []


# ------------------------------------------------------------- generated huge inputs
def test_huge_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "huge.urdf"
    with path.open("wb") as f:  # sparse: 40 MB on paper, no disk or memory used
        f.write(b'<?xml version="1.0"?>\n<robot name="huge">\n')
        f.truncate(40 * 2**20)
    tracemalloc.start()
    try:
        with pytest.raises(UrdfError, match="limit"):
            ts.Arm.from_urdf(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20  # the 40 MB were never read


def test_huge_text_is_refused(tmp_path: Path) -> None:
    text = '<robot name="huge"><link name="a"/>' + "<!-- padding -->" * (2 * 2**20) + "</robot>"
    assert len(text) > urdf_checks.MAX_URDF_BYTES
    with pytest.raises(UrdfError, match="MAX_URDF_BYTES"):
        ts.Arm.from_urdf(text)


def test_large_but_legal_file_loads(tmp_path: Path) -> None:
    sound = (DATA / "mesh_relative_ok.urdf").read_text()
    padding = "<!--" + "x" * (8 * 2**20) + "-->\n"  # 8 MiB of comment: under the limit
    path = tmp_path / "large.urdf"
    path.write_text(sound.replace("<robot", padding + "<robot", 1))
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "ok.stl").write_text((DATA / "meshes" / "ok.stl").read_text())
    assert ts.Arm.from_urdf(path).nv == 2


def test_many_elements_are_refused_with_bounded_memory() -> None:
    text = '<robot name="r"><link name="a">' + "<x/>" * 400_000 + "</link></robot>"
    tracemalloc.start()
    try:
        with pytest.raises(UrdfError, match="more than 100000 XML elements"):
            ts.Arm.from_urdf(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20


def test_million_level_nesting_is_refused_with_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "deep.urdf"
    path.write_text(
        '<robot name="deep"><link name="a">' + "<a>" * 10**6 + "</a>" * 10**6 + "</link></robot>"
    )
    tracemalloc.start()
    try:
        with pytest.raises(UrdfError, match="nested deeper"):
            ts.Arm.from_urdf(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 32 * 2**20


def _chain(n: int) -> str:
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
        f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(n)
    )
    return f'<robot name="chain">{links}{joints}</robot>'


def test_long_chain_needs_no_recursion(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(urdf_checks.tree, "MAX_DOF", 10**6)  # the tree check itself is O(n)
    text = _chain(3 * sys.getrecursionlimit())
    urdf_checks.check_urdf_text(text, "<chain>")
    bad = text.replace('<parent link="l0"/>', '<parent link="l7"/>')  # a loop l1..l7
    with pytest.raises(UrdfError, match="form a cycle"):
        urdf_checks.check_urdf_text(bad, "<chain>")


# ---------------------------------------------------------------------------- security
_ENTITY_TEMPLATES = (
    '<!DOCTYPE robot [<!ENTITY s SYSTEM "file://{secret}">]>'
    '<robot name="&s;"><link name="a"/></robot>',
    '<!DOCTYPE robot [<!ENTITY s SYSTEM "{secret}">]><robot name="r"><link name="&s;"/></robot>',
    '<!DOCTYPE robot [<!ENTITY % p SYSTEM "file://{secret}"> %p;]><robot name="r"/>',
    '<!DOCTYPE robot SYSTEM "file://{secret}"><robot name="r"><link name="a"/></robot>',
    '<?xml version="1.0"?>\n<!-- comment -->\n<!DOCTYPE robot [<!ENTITY s SYSTEM "file://{secret}">]>'
    '<robot name="r"><link name="a">&s;</link></robot>',
)


@pytest.mark.parametrize("template", _ENTITY_TEMPLATES)
@pytest.mark.parametrize("as_file", [True, False])
def test_external_entity_is_never_read(
    template: str, as_file: bool, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    token = "TOKEN-4f1c-never-to-be-seen"
    secret = tmp_path / "secret.txt"
    secret.write_text(token)
    text = template.format(secret=secret)
    source: Path | str = text
    if as_file:
        source = tmp_path / "xxe.urdf"
        source.write_text(text)
    with _Record() as events, pytest.raises(UrdfError, match="refused") as info:
        ts.Arm.from_urdf(source)
    assert token not in str(info.value)
    assert not [e for e in events if str(secret) in repr(e[1])]  # the secret was never opened
    out, err = capfd.readouterr()
    assert token not in out and token not in err


_HTTP_TEMPLATES = (
    '<!DOCTYPE robot [<!ENTITY r SYSTEM "http://127.0.0.1:9/x.xml">]>'
    '<robot name="&r;"><link name="a"/></robot>',
    '<!DOCTYPE robot [<!ENTITY % d SYSTEM "http://example.invalid/x.dtd"> %d;]><robot name="r"/>',
    '<!DOCTYPE robot PUBLIC "-//X//DTD X//EN" "https://example.invalid/robot.dtd">'
    '<robot name="r"/>',
)


@pytest.mark.parametrize("template", _HTTP_TEMPLATES)
def test_http_entity_causes_no_network_access(
    template: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    attempts: list[str] = []

    def refuse(*args: object, **kwargs: object) -> None:
        attempts.append(repr(args))
        raise AssertionError("network access attempted")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    with _Record() as events, pytest.raises(UrdfError, match="DOCTYPE"):
        ts.Arm.from_urdf(template)
    assert attempts == []
    assert not [e for e in events if e[0].startswith(("socket.", "urllib", "http"))]


def test_billion_laughs_expands_nothing() -> None:
    text = (DATA / "billion_laughs.urdf").read_text()
    tracemalloc.start()
    try:
        with pytest.raises(UrdfError, match="no entity is expanded"):
            ts.Arm.from_urdf(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20  # 10⁹ "lol"s would need gigabytes


def test_xinclude_is_not_processed(tmp_path: Path) -> None:
    token = "TOKEN-xinclude-secret"
    secret = tmp_path / "secret.txt"
    secret.write_text(token)
    text = (
        (DATA / "mesh_ok.urdf")
        .read_text()
        .replace(
            "</robot>",
            '<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" '
            f'href="file://{secret}" parse="text"/>'
            "</robot>",
        )
    )
    with _Record() as events:
        arm = ts.Arm.from_urdf(text, package_dirs=[str(DATA.parent)])
    assert not [e for e in events if str(secret) in repr(e[1])]
    assert all(token not in f.name for f in arm.model.frames) and token not in arm.name


@pytest.mark.parametrize("name", ["mesh_package_escape.urdf", "mesh_relative_escape.urdf"])
def test_mesh_check_opens_no_file(name: str) -> None:
    with _Record() as events, pytest.warns(UrdfWarning, match="escapes"):
        ts.Arm.from_urdf(DATA / name)
    assert not [e for e in events if "/etc/" in repr(e[1])]


# ------------------------------------------------------------------- direct checks
SOUND = (DATA / "mesh_ok.urdf").read_text()


def test_check_urdf_text_refuses_non_text() -> None:
    with pytest.raises(UrdfError, match="must be str, got bytes"):
        urdf_checks.check_urdf_text(SOUND.encode(), "<bytes>")  # type: ignore[arg-type]


def test_errors_are_collected_into_one_message() -> None:
    bad = SOUND.replace('<mass value="1.0"/>', '<mass value="nan"/>').replace(
        'xyz="0 0 0.5"', 'xyz="0 0 inf"'
    )
    with pytest.raises(UrdfError, match=r"problems:\n  - ") as info:
        urdf_checks.check_urdf_text(bad, "<text>")
    assert str(info.value).count("is not a finite number") >= 3


def test_model_backstop_catches_nan_and_bad_limits() -> None:
    model = pin.buildModelFromXML(SOUND)
    urdf_checks.check_model(model, SOUND, "<ok>")
    broken = model.copy()
    placement = broken.jointPlacements[1].copy()
    placement.translation = np.array([0.0, np.nan, 0.0])
    broken.jointPlacements[1] = placement
    with pytest.raises(UrdfError, match="NaN or Inf in its placement"):
        urdf_checks.check_model(broken, SOUND, "<broken>")
    swapped = model.copy()
    swapped.lowerPositionLimit = np.full(model.nq, 1.0)
    swapped.upperPositionLimit = np.full(model.nq, -1.0)
    with pytest.raises(UrdfError, match="position limits"):
        urdf_checks.check_model(swapped, SOUND, "<swapped>")


def test_mesh_paths_resolution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    source = str(DATA / "mesh_ok.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        urdf_checks.check_mesh_paths(SOUND, [str(DATA.parent)], source)  # <dir>/<pkg>/...
        urdf_checks.check_mesh_paths(SOUND, [str(DATA)], source)  # the package folder itself
        rel = (DATA / "mesh_relative_missing.urdf").read_text()
        urdf_checks.check_mesh_paths(rel, [], "<URDF string>")  # text: relative not checked
    with pytest.warns(UrdfWarning, match="pass package_dirs"):
        urdf_checks.check_mesh_paths(SOUND, [], "<URDF string>")
    with pytest.warns(UrdfWarning, match="does not exist"):
        urdf_checks.check_mesh_paths(SOUND, [str(tmp_path)], source)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(DATA.parent))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        urdf_checks.check_mesh_paths(SOUND, [], source)


def test_package_root_is_the_folder_with_package_xml(tmp_path: Path) -> None:
    pkg = tmp_path / "my_pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package/>")
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "a.stl").write_text("solid a\nendsolid a\n")
    urdf = pkg / "urdf" / "arm.urdf"
    text = SOUND.replace("package://urdf_hostile/meshes/ok.stl", "../meshes/a.stl")
    urdf.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        urdf_checks.check_mesh_paths(text, [], str(urdf))
    outside = text.replace("../meshes/a.stl", "../../elsewhere/a.stl")
    with pytest.warns(UrdfWarning, match="escapes its package"):
        urdf_checks.check_mesh_paths(outside, [], str(urdf))


@pytest.mark.parametrize("name", ["ur5", "panda", "so101", "z1"])
def test_example_arms_raise_no_false_alarm(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        assert ts.Arm.from_example(name).nv >= 5
