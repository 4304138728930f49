"""Result files: atomic saves (kill -9, full disk), defensive loads, CSV and pandas."""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts
from taskspace import _files

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run() -> ts.Result:
    arm = ts.Arm.two_link()
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=50.0, kd=10.0), mapping="transpose")
    return ts.simulate(ts.Plant(arm), ctrl, np.array([1.0, 0.6]), 0.05, q0=[0.3, 0.9])


def _same(a: ts.Result, b: ts.Result) -> None:
    for name in ("t", "q", "v", "x", "x_des", "error", "torque", "voltage", "current"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.meta == b.meta


def test_kill_9_during_a_save_leaves_the_old_file_intact(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    before = path.read_bytes()
    child = textwrap.dedent(
        f"""
        import os, sys, time
        import numpy as np
        import taskspace as ts
        def stuck(fd):  # the new bytes are written, the rename not yet done
            print("writing", flush=True)
            time.sleep(60)
        os.fsync = stuck
        res = ts.Result.load({str(path)!r})
        res.q[:] = 1.0  # a different run, so a completed save would change the file
        res.save({str(path)!r})
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, env=env)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"writing"
        temps = list(tmp_path.glob(".run.npz.*.tmp"))
        assert len(temps) == 1 and temps[0].stat().st_size > 0  # the write was under way
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert path.read_bytes() == before
    _same(ts.Result.load(path), run)


def _enospc(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_on_fsync_keeps_the_previous_result(
    tmp_path: Path, run: ts.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = run.save(tmp_path / "run.npz")
    before = path.read_bytes()
    monkeypatch.setattr(_files.os, "fsync", _enospc)
    other = run.truncated(3)
    with pytest.raises(ts.OutputError, match=r"no space left.*previous file.*unchanged"):
        other.save(path)
    with pytest.raises(ts.OutputError, match="no space left"):
        other.to_csv(tmp_path / "run.csv")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no temp file left


def test_full_disk_in_the_middle_of_the_data(
    tmp_path: Path, run: ts.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = run.save(tmp_path / "run.npz")
    before = path.read_bytes()
    real = np.savez_compressed

    def half_then_full(file: io.BufferedWriter, **arrays: np.ndarray) -> None:
        buf = io.BytesIO()
        real(buf, **arrays)
        file.write(buf.getvalue()[: len(buf.getvalue()) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", half_then_full)
    with pytest.raises(ts.OutputError, match="no space left"):
        run.save(path)
    assert path.read_bytes() == before
    assert len(list(tmp_path.iterdir())) == 1


def test_a_failing_writer_never_leaves_a_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"
    _files.write_text(target, "old")
    with pytest.raises(RuntimeError), _files.atomic_write(target, "w") as f:
        f.write("new, half")
        raise RuntimeError("boom")
    assert target.read_text() == "old" and len(list(tmp_path.iterdir())) == 1
    _files.write_text(target, "new")
    assert target.read_text() == "new"


def test_saved_file_gets_normal_permissions(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run")  # .npz appended
    assert path.name == "run.npz"
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


# ----------------------------------------------------------------------- loading
def test_round_trip_and_meta_names(tmp_path: Path, run: ts.Result) -> None:
    back = ts.Result.load(run.save(tmp_path / "run.npz"))
    _same(back, run)
    assert back.meta["labels"]["v"] == ["joint1", "joint2"]


def test_csv_is_rejected_with_a_clear_message(tmp_path: Path, run: ts.Result) -> None:
    csv = run.to_csv(tmp_path / "run.csv")
    with pytest.raises(ts.FileFormatError, match=r"run\.csv.*text \(a CSV\?"):
        ts.Result.load(csv)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: np.save(p, np.zeros(3)), "single .npy array"),
        (lambda p: p.write_bytes(b""), "is empty"),
        (lambda p: p.write_bytes(bytes(range(256))), "not a zip archive"),
        (lambda p: p.write_bytes(b"PK\x03\x04" + b"\0" * 40), "damaged.*BadZipFile"),
    ],
)
def test_unreadable_files(tmp_path: Path, make, message: str) -> None:
    path = tmp_path / "bad.npz"
    make(path)
    if path.with_name("bad.npz.npy").exists():
        path.with_name("bad.npz.npy").rename(path)
    with pytest.raises(ts.FileFormatError, match=message):
        ts.Result.load(path)


def test_truncated_file(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ts.FileFormatError, match="damaged"):
        ts.Result.load(path)


def test_missing_folder_and_fifo(tmp_path: Path) -> None:
    with pytest.raises(ts.FileFormatError, match="does not exist"):
        ts.Result.load(tmp_path / "nope.npz")
    with pytest.raises(ts.FileFormatError, match="is a folder"):
        ts.Result.load(tmp_path)
    fifo = tmp_path / "pipe.npz"
    os.mkfifo(fifo)
    with pytest.raises(ts.FileFormatError, match="not a regular file"):
        ts.Result.load(fifo)  # must not block on open()


def _rewrite(path: Path, name: str, payload: bytes) -> None:
    """Replace member ``name`` of the archive ``path`` by ``payload``."""
    with zipfile.ZipFile(path) as zf:
        members = {m: zf.read(m) for m in zf.namelist()}
    members[name] = payload
    with zipfile.ZipFile(path, "w") as zf:
        for m, data in members.items():
            zf.writestr(m, data)


def _npy(arr: np.ndarray, **kw: object) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, **kw)
    return buf.getvalue()


def test_invalid_json_meta(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    _rewrite(path, "meta.npy", _npy(np.array("{not json")))
    with pytest.raises(ts.FileFormatError, match="'meta' entry is not valid JSON"):
        ts.Result.load(path)
    _rewrite(path, "meta.npy", _npy(np.array("[1, 2]")))
    with pytest.raises(ts.FileFormatError, match="must be a JSON object, got list"):
        ts.Result.load(path)


def test_pickled_objects_are_refused(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    _rewrite(path, "q.npy", _npy(np.array([{"a": 1}] * len(run), dtype=object)))
    with pytest.raises(ts.FileFormatError, match=r"Python objects.*never unpickles"):
        ts.Result.load(path)


def test_forged_header_claiming_gigabytes_is_refused_before_allocation(
    tmp_path: Path, run: ts.Result
) -> None:
    path = run.save(tmp_path / "run.npz")
    real = _npy(np.zeros(4))
    header = real[: real.index(b"\n") + 1].replace(b"(4,)", b"(300000000,)")  # 2.4 GB
    forged = header[:8] + (len(header) - 10).to_bytes(2, "little") + header[10:]
    _rewrite(path, "t.npy", forged + b"\0" * 32)
    tracemalloc.start()
    try:
        with pytest.raises(ts.FileFormatError, match=r"claims shape \(300000000,\)"):
            ts.Result.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6  # nothing near 2.4 GB was allocated


def test_max_bytes_bound(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    with pytest.raises(ts.FileFormatError, match="more than max_bytes"):
        ts.Result.load(path, max_bytes=1000)


def test_inconsistent_rows(tmp_path: Path, run: ts.Result) -> None:
    path = run.save(tmp_path / "run.npz")
    _rewrite(path, "q.npy", _npy(np.zeros((2, 2))))
    with pytest.raises(ts.FileFormatError, match=r"inconsistent.*Result.q must have"):
        ts.Result.load(path)


# ----------------------------------------------------------------------- CSV / pandas
def test_csv_named_columns_with_units_read_back_exactly(tmp_path: Path, run: ts.Result) -> None:
    path = run.to_csv(tmp_path / "run.csv")
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[:5] == [
        "t [s]",
        "q.joint1 [rad]",
        "q.joint2 [rad]",
        "v.joint1 [rad/s]",
        "v.joint2 [rad/s]",
    ]
    assert "x.x [m]" in header and "x_des.y [m]" in header and "torque.joint2 [N m]" in header
    assert "voltage.joint1 [V]" in header and "current.joint1 [A]" in header
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, header.index("q.joint2 [rad]")], run.q[:, 1])
    np.testing.assert_array_equal(data[:, header.index("error.x [m]")], run.error[:, 0])


def test_prismatic_and_pose_units() -> None:
    arm = ts.Arm.from_example("ur5", ee="tool0", task="pose")
    labels = ts.result_files.arm_labels(arm)["labels"]
    assert labels["task"] == ["x", "y", "z", "rx", "ry", "rz"]
    assert labels["task_units"] == ["m", "m", "m", "rad", "rad", "rad"]
    assert labels["v"][0] == "shoulder_pan_joint" and labels["q_units"][0] == "rad"


def test_to_pandas(run: ts.Result) -> None:
    pd = pytest.importorskip("pandas")
    frame = run.to_pandas()
    assert isinstance(frame, pd.DataFrame) and frame.index.name == "t [s]"
    np.testing.assert_array_equal(frame.index.to_numpy(), run.t)
    np.testing.assert_array_equal(frame["torque.joint1 [N m]"].to_numpy(), run.torque[:, 0])
    assert frame.shape == (len(run), len(run.columns()) - 1)
    assert frame.attrs["meta"]["dt"] == run.meta["dt"]
    assert json.dumps(frame.attrs["meta"])  # still JSON


# ----------------------------------------------------------------------- --out lock
def test_second_writer_of_the_same_out_is_refused(tmp_path: Path) -> None:
    child = textwrap.dedent(
        f"""
        import time
        from taskspace._files import out_lock
        with out_lock({str(tmp_path)!r}):
            print("locked", flush=True)
            time.sleep(60)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, env=env)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"locked"
        with pytest.raises(ts.OutputError, match="another taskspace run is writing into"):
            with _files.out_lock(tmp_path):
                pass
    finally:
        proc.kill()
        proc.wait(timeout=30)
    with _files.out_lock(tmp_path):  # released when its holder died
        pass


def test_two_cli_runs_into_the_same_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A second `taskspace simulate --out X` while the first runs is refused, exit code 1."""
    from taskspace.cli import main

    out = tmp_path / "results"
    argv = ["simulate", "--two-link", "--duration", "0.01", "--out", str(out), "--quiet"]
    child = textwrap.dedent(
        f"""
        import time
        import taskspace.cli.simulate as sim
        def slow(args):  # the first run, still busy writing its results
            print("running", flush=True)
            time.sleep(60)
        sim.run = slow
        from taskspace.cli import main
        main({argv!r})
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, env=env)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"running"
        assert main(argv) == 1
        assert "another taskspace run is writing into --out" in capsys.readouterr().err
        assert not (out / "simulate.npz").exists()
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert main(argv) == 0  # the lock died with its holder
    assert ts.Result.load(out / "simulate.npz").meta["arm"] == "two_link"


def test_cli_rerun_into_a_full_disk_keeps_the_previous_result(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Rerunning into an existing --out on a full disk destroyed the old .npz."""
    from taskspace.cli import main

    out = tmp_path / "results"
    argv = ["simulate", "--two-link", "--duration", "0.01", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(_files.os, "fsync", _enospc)
    assert main([*argv[:3], "0.02", *argv[4:]]) == 1  # a different run, on a full disk
    assert "no space left on the device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # every file intact
    assert len(ts.Result.load(out / "simulate.npz")) == 11
