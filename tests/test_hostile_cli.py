"""Hostile command lines, round 2: writes stay under ``--out``; text options
that cannot name a file are usage errors; the viewer's port-in-use error is one line."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import taskspace as ts
from taskspace.cli import _isolation, main
from taskspace.viewer import server

QUICK = ["simulate", "--two-link", "--duration", "0.02", "--quiet"]


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--out", ""], "--out '' is empty"),
        (["--out", "   "], "--out '   ' is empty"),
        (["--out", "r\x00x"], "--out 'r\\x00x' contains a NUL character"),
        (["--out", "OUT", "--name", "a\x00b"], "--name 'a\\x00b' contains a NUL character"),
        (["--out", "OUT", "--name", "a\udcffb"], "holds bytes that are not UTF-8"),
    ],
)
def test_text_options_that_cannot_name_a_file_are_usage_errors(
    extra: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [str(tmp_path / "out") if a == "OUT" else a for a in extra]
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        code = main([*QUICK, *args])
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert code == 2, err
    assert fragment in err and "bug" not in err
    assert err.count("\n") == 1  # one line, no traceback
    assert not list(tmp_path.iterdir())  # nothing written, not even into the current folder


def test_a_run_longer_than_max_samples_is_a_usage_error_with_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main([*QUICK, "--out", str(tmp_path / "r"), "--max-samples", "10"])
    err = capsys.readouterr().err
    assert code == 2 and "more than max_samples = 10" in err and "--max-samples" in err
    assert main([*QUICK, "--out", str(tmp_path / "r"), "--max-samples", "21"]) == 0
    assert main([*QUICK, "--out", str(tmp_path / "r"), "--max-samples", "0"]) == 2


@pytest.mark.slow  # a whole CLI run in a subprocess (about 5 s, more on a loaded machine)
def test_a_fresh_home_gets_no_matplotlib_folders(tmp_path: Path) -> None:
    home, out = tmp_path / "home", tmp_path / "out"
    home.mkdir()
    env = {
        key: value
        for key, value in os.environ.items()
        if key not in ("MPLCONFIGDIR", "XDG_CACHE_HOME", "XDG_CONFIG_HOME")
    }
    env.update(HOME=str(home), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "taskspace", *QUICK, "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["simulate.csv", "simulate.npz", "simulate.png"]
    assert list(home.rglob("*")) == []  # no ~/.cache/matplotlib, no ~/.config/matplotlib
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "out"]


def test_matplotlib_folder_is_private_and_the_users_choice_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_isolation.tempfile, "tempdir", str(tmp_path))
    folder = Path(_isolation._private_folder())
    assert folder.parent == tmp_path and folder.stat().st_mode & 0o777 == 0o700
    assert Path(_isolation._private_folder()) == folder  # reused: the font cache is kept
    folder.chmod(0o777)  # writable by others: not trusted, a fresh folder instead
    assert Path(_isolation._private_folder()) != folder
    monkeypatch.setenv("MPLCONFIGDIR", "/somewhere/of/the/users")
    _isolation.isolate_matplotlib()
    assert os.environ["MPLCONFIGDIR"] == "/somewhere/of/the/users"


def test_server_failure_summary_has_no_traceback() -> None:
    stderr = (
        "Traceback (most recent call last):\n"
        '  File "server.py", line 160, in <module>\n    main()\n'
        '  File "tornado/netutil.py", line 181, in bind_sockets\n    sock.bind(sockaddr)\n'
        "OSError: [Errno 98] Address already in use\n"
    )
    line = server.summarize_failure(stderr, 7000, 20.0)
    assert line.startswith("port 7000 already in use (OSError: [Errno 98]")
    assert "Traceback" not in line and "\n" not in line
    assert server.summarize_failure("", None, 20.0) == "it reported no urls within 20.0 s"
    assert (
        server.summarize_failure("x\nValueError: bad host\n", None, 1.0) == "ValueError: bad host"
    )


def test_port_in_use_viewer_error_is_one_line() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(ts.ViewerError, match=f"port {port} already in use") as info:
            ts.MeshcatViewer(ts.Arm.two_link(), port=port)
    message = str(info.value)
    assert "Traceback" not in message and "\n" not in message and "port=None" in message
