"""MeshcatViewer: server on loopback, scene contents match forward kinematics, playback, faults."""

from __future__ import annotations

import base64
import re
import socket
import subprocess
import sys
import time
import warnings
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace import ViewerError, ViewerWarning
from taskspace.viewer.server import start_server

psutil = pytest.importorskip("psutil")
umsgpack = pytest.importorskip("umsgpack")

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def two_link() -> ts.Arm:
    return ts.Arm.two_link()


@pytest.fixture(scope="module")
def ur5() -> ts.Arm:
    return ts.Arm.from_example("ur5")


@pytest.fixture
def viewer(two_link: ts.Arm) -> Any:
    v = ts.MeshcatViewer(two_link)
    yield v
    v.close()


def listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every listening TCP socket of a process."""
    conns = psutil.Process(pid).net_connections(kind="inet")
    return [(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]


def scene(v: Any) -> dict[tuple[str, str], dict[str, Any]]:
    """The server's scene tree: last command of each (type, path) (decoded from static_html)."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for blob in re.findall(r'base64,([A-Za-z0-9+/=]+)"', v.meshcat.static_html()):
        cmd = umsgpack.unpackb(base64.b64decode(blob))
        out[(cmd["type"], cmd["path"])] = cmd
    return out


def transform(cmds: dict[tuple[str, str], dict[str, Any]], path: str) -> np.ndarray:
    return np.array(cmds[("set_transform", path)]["matrix"]).reshape(4, 4).T


def test_private_server_listens_on_loopback_only(viewer: Any) -> None:
    assert viewer.url.startswith("http://127.0.0.1:")
    assert viewer.zmq_url.startswith("tcp://127.0.0.1:")
    sockets = listening(viewer._proc.pid)
    assert len(sockets) == 2  # web + zmq
    assert {ip for ip, _ in sockets} == {"127.0.0.1"}, sockets
    assert int(viewer.url.split(":")[2].split("/")[0]) in {port for _, port in sockets}


def test_host_option_exposes_server_when_asked(two_link: ts.Arm) -> None:
    with ts.MeshcatViewer(two_link, host="0.0.0.0") as v:
        assert {ip for ip, _ in listening(v._proc.pid)} == {"0.0.0.0"}


def test_close_stops_server_and_frees_port(two_link: ts.Arm) -> None:
    v = ts.MeshcatViewer(two_link)
    proc, port = v._proc, int(v.url.split(":")[2].split("/")[0])
    v.close()
    v.close()  # idempotent
    assert proc.poll() is not None
    with socket.socket() as s, pytest.raises(OSError):
        s.connect(("127.0.0.1", port))
    assert not v.alive
    with pytest.raises(ViewerError, match="closed"):
        v.display(two_link.neutral())


def test_two_link_simple_shapes_follow_forward_kinematics(viewer: Any, two_link: ts.Arm) -> None:
    assert viewer._shapes is not None and viewer._pin_viz is None  # URDF primitives only
    q = np.array([0.7, -1.1])
    viewer.display(q)
    cmds = scene(viewer)
    root = "/meshcat/taskspace/two_link/shapes"
    l1, l2 = 1.0, 0.5
    elbow = np.array([l1 * np.cos(q[0]), l1 * np.sin(q[0]), 0.0])
    tip = elbow + l2 * np.array([np.cos(q.sum()), np.sin(q.sum()), 0.0])
    np.testing.assert_allclose(tip[:2], two_link.task_position(q), atol=1e-12)
    np.testing.assert_allclose(transform(cmds, f"{root}/joint2")[:3, 3], elbow, atol=1e-6)
    # cylinders (meshcat axis y) centred on the links, along them
    for k, (a, b) in enumerate([(np.zeros(3), elbow), (elbow, tip)]):
        T = transform(cmds, f"{root}/link{k}")
        np.testing.assert_allclose(T[:3, 3], (a + b) / 2, atol=1e-6)
        np.testing.assert_allclose(T[:3, 1], (b - a) / np.linalg.norm(b - a), atol=1e-6)


def test_ur5_meshes_resolved_and_placed(ur5: ts.Arm) -> None:
    with ts.MeshcatViewer(ur5) as v:
        viz = v._pin_viz
        assert viz is not None, "UR5 visual meshes (package://example-robot-data/...) not loaded"
        q = ur5.random_configuration(np.random.default_rng(1))
        v.display(q)
        cmds = scene(v)
        data = ur5.model.createData()
        pin.forwardKinematics(ur5.model, data, q)
        gdata = viz.visual_model.createData()
        pin.updateGeometryPlacements(ur5.model, data, viz.visual_model, gdata)
        assert viz.visual_model.ngeoms >= 6
        for k, obj in enumerate(viz.visual_model.geometryObjects):
            path = f"/meshcat/taskspace/{ur5.name}/model/visuals/{obj.name}"
            mesh = cmds[("set_object", path)]["object"]["object"]
            assert mesh["type"] == "_meshfile_object" and "COLLADA" in mesh["data"]
            T = transform(cmds, path)
            np.testing.assert_allclose(T[:3, 3], gdata.oMg[k].translation, atol=1e-6)
            np.testing.assert_allclose(T[:3, :3], gdata.oMg[k].rotation, atol=1e-6)


def test_unresolvable_meshes_fall_back_to_shapes(ur5: ts.Arm) -> None:
    arm = ts.Arm(ur5.model, ur5.ee, source_urdf=ur5.source_urdf, package_dirs=[], name="lost")
    with pytest.warns(ViewerWarning, match="package_dirs"):
        v = ts.MeshcatViewer(arm)
    with v:
        assert v._shapes is not None


def test_attach_to_existing_server(two_link: ts.Arm, ur5: ts.Arm) -> None:
    proc, zmq_url, web_url = start_server()
    try:
        with (
            ts.MeshcatViewer(two_link, zmq_url=zmq_url) as a,
            ts.MeshcatViewer(ur5, zmq_url=zmq_url, shapes="simple") as b,
        ):
            assert a.url == b.url == web_url
            keys = scene(a)
            assert ("set_object", "/meshcat/taskspace/two_link/shapes/link0") in keys
            assert ("set_object", f"/meshcat/taskspace/{ur5.name}/shapes/link0") in keys
        assert proc.poll() is None  # closing a client leaves a foreign server running
    finally:
        proc.kill()
        proc.wait()


def test_attach_to_missing_server_fails_clearly(two_link: ts.Arm) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ViewerError, match="no meshcat server answers"):
        ts.MeshcatViewer(two_link, zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.3)


def test_target_path_and_trail(viewer: Any, two_link: ts.Arm) -> None:
    root = "/meshcat/taskspace/two_link"
    viewer.set_target([0.3, 0.9])
    cmds = scene(viewer)
    np.testing.assert_allclose(transform(cmds, f"{root}/target")[:3, 3], [0.3, 0.9, 0.0])
    assert cmds[("set_property", f"{root}/target")]["value"] is True
    theta = np.linspace(0, 2 * np.pi, 50)
    viewer.set_path(np.c_[0.8 + 0.2 * np.cos(theta), 0.4 + 0.2 * np.sin(theta)])
    line = scene(viewer)[("set_object", f"{root}/path")]["object"]
    assert line["object"]["type"] == "Line"
    with pytest.raises(ts.ParameterError, match="columns"):
        viewer.set_path(np.zeros((5, 4)))


def test_update_is_rate_limited(two_link: ts.Arm) -> None:
    with ts.MeshcatViewer(two_link, fps=1e-3) as v:  # one frame per 1000 s of wall clock
        drawn = [v.update(0.01 * k, [0.01 * k, 0.0], None, [1.0, 0.5]) for k in range(200)]
    assert drawn[0] and not any(drawn[1:])


def fake_result(arm: ts.Arm, duration: float = 0.4, n: int = 401) -> SimpleNamespace:
    t = np.linspace(0.0, duration, n)
    q = np.c_[0.5 * np.sin(2 * np.pi * t / duration), 0.3 * t]
    x = np.array([arm.task_position(qk) for qk in q])
    return SimpleNamespace(t=t, q=q, x=x, x_des=x + 0.01)


def test_play_reaches_final_state(viewer: Any, two_link: ts.Arm) -> None:
    res = fake_result(two_link)
    viewer.play(res, speed=4.0)
    cmds = scene(viewer)
    root = "/meshcat/taskspace/two_link"
    # the last frame shows the last configuration and target
    elbow = np.array([np.cos(res.q[-1, 0]), np.sin(res.q[-1, 0]), 0.0])
    np.testing.assert_allclose(transform(cmds, f"{root}/shapes/joint2")[:3, 3], elbow, atol=1e-6)
    np.testing.assert_allclose(transform(cmds, f"{root}/target")[:3, 2], [0, 0, 1])
    np.testing.assert_allclose(transform(cmds, f"{root}/target")[:2, 3], res.x_des[-1], atol=1e-6)
    assert len(viewer._trail) >= 2
    assert ("set_object", f"{root}/path") in cmds
    with pytest.raises(ts.ParameterError):
        viewer.play(res, speed=0.0)
    with pytest.raises(ts.DimensionError):
        viewer.play(SimpleNamespace(t=res.t, q=res.q[:, :1]))


def test_dead_server_raises_viewer_error_not_hang(two_link: ts.Arm) -> None:
    v = ts.MeshcatViewer(two_link, timeout=0.5)
    v._proc.kill()
    v._proc.wait()
    with pytest.raises(ViewerError, match="exited"):
        v.update(0.0, two_link.neutral())
    with pytest.raises(ViewerError, match="not usable"):
        v.update(0.1, two_link.neutral())
    v.close()


def test_dead_foreign_server_times_out(two_link: ts.Arm) -> None:
    proc, zmq_url, _ = start_server()
    v = ts.MeshcatViewer(two_link, zmq_url=zmq_url, timeout=0.3)
    proc.kill()
    proc.wait()
    start = time.perf_counter()
    with pytest.raises(ViewerError, match="not usable"):
        v.display([0.1, 0.2])
    assert time.perf_counter() - start < 10.0  # a generous bound: it must not hang
    v.close()


def test_viewer_dying_mid_simulation_warns_once(two_link: ts.Arm) -> None:
    plant = ts.Plant(two_link)
    ctrl = ts.TaskSpaceController(two_link, ts.PID(kp=400.0, ki=0.0, kd=40.0), mapping="transpose")
    v = ts.MeshcatViewer(two_link, fps=1e6)  # draw every call
    calls = {"n": 0}
    update = v.update

    def dying_update(*args: Any) -> bool:
        calls["n"] += 1
        if calls["n"] == 3:
            v._proc.kill()
            v._proc.wait()
        return update(*args)

    v.update = dying_update  # type: ignore[method-assign]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ts.simulate(
            plant,
            ctrl,
            np.array([1.0, 0.6]),
            duration=0.5,
            dt=1e-3,
            q0=np.array([0.5, 0.5]),
            viewer=v,
        )
    viewer_warnings = [w for w in caught if issubclass(w.category, ViewerWarning)]
    assert len(viewer_warnings) == 1, [str(w.message) for w in viewer_warnings]
    assert "exited" in str(viewer_warnings[0].message)
    assert calls["n"] == 3  # simulate stopped calling the dead viewer
    assert np.isfinite(res.q).all() and res.t[-1] == pytest.approx(0.5)
    v.close()


def test_import_taskspace_starts_nothing() -> None:
    code = "import sys, taskspace; print('meshcat' in sys.modules, 'zmq' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_meshcat_live_example_runs_headless() -> None:
    import runpy
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "meshcat_live.py"
    main = runpy.run_path(str(path))["main"]
    res = main(["--duration", "0.3", "--speed", "10"])
    assert np.isfinite(res.q).all()
