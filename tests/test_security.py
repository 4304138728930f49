"""Security: URDF parsing fetches nothing, meshcat stays on loopback, the CLI writes only in --out.

Already covered elsewhere and not repeated here:

* ``tests/test_urdf_hostile.py``: external entities naming a local file are never opened
  (``test_external_entity_is_never_read``, audit hooks), http entities attempt no socket
  call (``test_http_entity_causes_no_network_access``, sockets monkeypatched), billion
  laughs and XInclude are not expanded.
* ``tests/test_viewer.py``: the viewer's own server listens on 127.0.0.1 only
  (``test_private_server_listens_on_loopback_only``), and on another address only when
  asked (``test_host_option_exposes_server_when_asked``).
* ``tests/test_cli.py``: ``--name ../x`` and absolute names are refused; nothing is
  written in the working folder.

Added here: a *real* listening socket on 127.0.0.1 that must receive no connection from
any way of loading a URDF (entities, external DTDs, XInclude, mesh URLs; from text, from
a file, through the CLI); the meshcat server started by ``taskspace simulate --meshcat``
listening on loopback only; and every file created or changed by ``taskspace paper`` /
``simulate`` / ``identify`` / ``compare`` lying under ``--out``, including when ``--out``
holds a symbolic link pointing outside.
"""

from __future__ import annotations

import inspect
import os
import select
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli import main
from taskspace.errors import UrdfError
from taskspace.viewer import server as _meshcat_server

ROBOT = (
    '<robot name="r"><link name="base"/><link name="tip"/>'
    '<joint name="j" type="revolute"><parent link="base"/><child link="tip"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
)


@pytest.fixture
def listener() -> Iterator[socket.socket]:
    """A TCP server on 127.0.0.1 (ephemeral port); the test asserts it saw no connection."""
    with socket.create_server(("127.0.0.1", 0), backlog=16) as server:
        server.setblocking(False)
        yield server
        readable, _, _ = select.select([server], [], [], 0.3)
        assert readable == [], "a URDF load connected to the loopback server"


def _hostile(port: int) -> list[str]:
    url = f"http://127.0.0.1:{port}"
    body = ROBOT.split(">", 1)[1]  # after <robot name="r">
    return [
        f'<!DOCTYPE robot [<!ENTITY e SYSTEM "{url}/e.xml">]><robot name="&e;">{body}',
        f'<!DOCTYPE robot [<!ENTITY % p SYSTEM "{url}/p.dtd"> %p;]>{ROBOT}',
        f'<!DOCTYPE robot SYSTEM "{url}/robot.dtd">{ROBOT}',
        f'<!DOCTYPE robot PUBLIC "-//X//DTD X//EN" "{url}/pub.dtd">{ROBOT}',
        f'<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY e SYSTEM "{url}/e.xml">]>'
        + ROBOT.replace('<link name="base"/>', '<link name="base">&e;</link>', 1),
        f'<robot name="r" xmlns:xi="http://www.w3.org/2001/XInclude">'
        f'<xi:include href="{url}/inc.xml"/>{body}',
    ]


def _mesh_url(port: int) -> str:
    visual = (
        f'<visual><geometry><mesh filename="http://127.0.0.1:{port}/m.stl"/></geometry></visual>'
    )
    return ROBOT.replace('<link name="tip"/>', f'<link name="tip">{visual}</link>')


@pytest.mark.parametrize("as_file", [False, True], ids=["text", "file"])
def test_no_urdf_load_connects_to_a_listening_loopback_server(
    listener: socket.socket, tmp_path: Path, as_file: bool
) -> None:
    port = listener.getsockname()[1]
    for k, text in enumerate(_hostile(port)):
        source: str | Path = text
        if as_file:
            source = tmp_path / f"hostile{k}.urdf"
            source.write_text(text)
        try:
            ts.Arm.from_urdf(source, ee="tip")
        except UrdfError:
            pass  # refused (entities, DTDs) or loaded: either way nothing may be fetched
    path = tmp_path / "mesh_url.urdf"
    path.write_text(_mesh_url(port))
    with pytest.warns(ts.UrdfWarning):
        ts.Arm.from_urdf(path, ee="tip")  # a mesh URL is not fetched (warning names it)


def test_cli_with_hostile_urdf_connects_nowhere_and_reads_no_file(
    listener: socket.socket, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port = listener.getsockname()[1]
    token = "TOKEN-never-printed-7c2e"
    secret = tmp_path / "secret.txt"
    secret.write_text(token)
    texts = [
        *_hostile(port),
        f'<!DOCTYPE robot [<!ENTITY s SYSTEM "file://{secret}">]><robot name="&s;"/>',
    ]
    for k, text in enumerate(texts):
        urdf = tmp_path / f"h{k}.urdf"
        urdf.write_text(text)
        out = tmp_path / f"out{k}"
        code = main(
            [
                "simulate",
                "--urdf",
                str(urdf),
                "--ee",
                "tip",
                "--out",
                str(out),
                "--duration",
                "0.01",
                "--quiet",
            ]
        )
        captured = capsys.readouterr()
        assert token not in captured.out + captured.err
        if code != 0:
            assert "Traceback" not in captured.err
        for f in out.rglob("*") if out.exists() else []:
            if f.is_file():
                assert token.encode() not in f.read_bytes()


# ----------------------------------------------------------------------------- meshcat
def test_meshcat_defaults_are_loopback() -> None:
    assert inspect.signature(ts.MeshcatViewer).parameters["host"].default == "127.0.0.1"
    assert inspect.signature(_meshcat_server.start_server).parameters["host"].default == "127.0.0.1"


def test_cli_meshcat_server_listens_on_loopback_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    psutil = pytest.importorskip("psutil")
    seen: list[set[str]] = []
    original = _meshcat_server.start_server

    def recording(*args: object, **kwargs: object) -> object:
        proc, zmq_url, web_url = original(*args, **kwargs)  # type: ignore[arg-type]
        conns = psutil.Process(proc.pid).net_connections(kind="inet")
        seen.append({c.laddr.ip for c in conns if c.status == psutil.CONN_LISTEN})
        assert web_url.startswith("http://127.0.0.1:") and zmq_url.startswith("tcp://127.0.0.1:")
        return proc, zmq_url, web_url

    monkeypatch.setattr(_meshcat_server, "start_server", recording)
    out = tmp_path / "o"
    argv = [
        "simulate",
        "--two-link",
        "--meshcat",
        "--duration",
        "0.05",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    assert seen == [{"127.0.0.1"}]


# ----------------------------------------------------------------------------- --out
def _snapshot(root: Path) -> dict[Path, tuple[int, int]]:
    return {
        p: (p.stat().st_size, p.stat().st_mtime_ns)
        for p in root.rglob("*")
        if p.is_file() and not p.is_symlink()
    }


def _samples_csv(path: Path) -> Path:
    arm = ts.Arm.two_link().with_link_errors(length_scale=[1.02, 0.97])
    rng = np.random.default_rng(1)
    q = np.array([arm.random_configuration(rng) for _ in range(10)])
    x = np.array([arm.task_position(qi) for qi in q])
    np.savetxt(path, np.hstack([q, x]), delimiter=",", header="q0,q1,x0,x1", comments="")
    return path


def _commands(out: Path, data: Path) -> dict[str, list[str]]:
    o = ["--out", str(out)]
    return {
        "paper": [
            "paper",
            *o,
            "--l2",
            "0.5",
            "--duration",
            "0.05",
            "--hold",
            "0.0",
            "--quiet",
            "--save-results",
            "--workers",  # in this process: a pool's sockets would live under the patched TMPDIR
            "1",
        ],
        "simulate": ["simulate", "--two-link", *o, "--duration", "0.05", "--motors", "--quiet"],
        "identify": ["identify", "--two-link", "--csv", str(data), *o],
        "compare": ["compare", "--two-link", *o, "--duration", "0.05", "--quiet"],
    }


@pytest.mark.parametrize("command", ["paper", "simulate", "identify", "compare"])
def test_every_file_a_command_writes_is_under_out(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    home, cwd, tmp = tmp_path / "home", tmp_path / "cwd", tmp_path / "tmp"
    for d in (home, cwd, tmp):
        d.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    monkeypatch.chdir(cwd)
    data = _samples_csv(tmp_path / "samples.csv")
    (tmp_path / "bystander.txt").write_text("keep")
    out = tmp_path / "results" / command
    before = _snapshot(tmp_path)
    assert main(_commands(out, data)[command]) == 0
    after = _snapshot(tmp_path)
    changed = {p for p in after if before.get(p) != after[p]}
    assert changed, "the command wrote nothing"
    # the one documented exception: matplotlib's font cache in the CLI's private temp folder
    mpl_cache = tmp / f"taskspace-matplotlib-{os.getuid()}"
    outside = sorted(
        str(p) for p in changed if not p.is_relative_to(out) and not p.is_relative_to(mpl_cache)
    )
    assert outside == []
    assert set(before) <= set(after)  # nothing deleted


@pytest.mark.parametrize("command", ["paper", "simulate", "identify", "compare"])
def test_a_symlink_in_out_pointing_outside_is_not_written_through(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A link named like an output file must not let the command overwrite its target."""
    data = _samples_csv(tmp_path / "samples.csv")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    names = {
        "paper": "paper_table.md",
        "simulate": "run.csv",
        "identify": "fit.txt",
        "compare": "compare.md",
    }
    default_name = {"simulate": "run", "identify": "fit", "compare": "compare"}
    argv = _commands(out, data)[command]
    if command in default_name:
        argv += ["--name", default_name[command]]
    (out / names[command]).symlink_to(victim)
    code = main(argv)
    assert victim.read_text() == "precious"
    if code != 0:
        err = capsys.readouterr().err
        assert "outside --out" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "name",
    ["../x", "../../x", "sub/../../x", "/abs/x", "..", ".", "", "a/../..//x"],
)
def test_traversal_names_are_refused(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "deep" / "out"
    code = main(
        [
            "simulate",
            "--two-link",
            "--out",
            str(out),
            "--name",
            name,
            "--duration",
            "0.01",
            "--quiet",
        ]
    )
    assert code == 2
    assert "outside --out" in capsys.readouterr().err
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


def test_out_itself_must_be_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "file.txt"
    target.write_text("keep")
    assert main(["simulate", "--two-link", "--out", str(target), "--duration", "0.01"]) == 2
    assert target.read_text() == "keep"
    assert "not a folder" in capsys.readouterr().err
