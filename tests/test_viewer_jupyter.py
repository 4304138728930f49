"""The viewer in Jupyter: inline iframe, playback in the background, the example notebook."""

from __future__ import annotations

import sys
import time
import types
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.viewer.jupyter import InlineView, Playback, in_notebook

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(180)


@pytest.fixture
def viewer() -> Any:
    v = ts.MeshcatViewer(ts.Arm.two_link())
    yield v
    v.close()


def slow_result(arm: ts.Arm, duration: float = 1.0, n: int = 201) -> SimpleNamespace:
    t = np.linspace(0.0, duration, n)
    q = np.c_[0.5 * np.sin(2 * np.pi * t / duration), 0.3 * t]
    x = np.array([arm.task_position(qk) for qk in q])
    return SimpleNamespace(t=t, q=q, x=x, x_des=x + 0.01)


def test_inline_cell_is_an_iframe_of_the_viewer(viewer: Any) -> None:
    cell = viewer.jupyter_cell(height=300)
    assert isinstance(cell, InlineView)
    page = cell._repr_html_()
    assert f'src="{viewer.url}"' in page and "height: 300px" in page
    assert viewer._repr_html_().count("<iframe") == 1
    assert viewer.url.startswith("http://127.0.0.1:")


def test_play_in_the_background_returns_at_once_and_finishes(viewer: Any) -> None:
    res = slow_result(viewer.arm)  # 1 s of motion at speed 1
    start = time.perf_counter()
    pb = viewer.play(res, block=False)
    assert time.perf_counter() - start < 0.9 and not pb.done  # did not wait for the motion
    viewer.display(res.q[0])  # the notebook can still talk to the viewer meanwhile
    pb.wait(timeout=60)
    assert pb.done and pb.error is None
    last = np.array(viewer._trail)[-1]  # the trail ends at the last configuration's ee
    q = res.q[-1]
    tip = [np.cos(q[0]) + 0.5 * np.cos(q[0] + q[1]), np.sin(q[0]) + 0.5 * np.sin(q[0] + q[1])]
    np.testing.assert_allclose(last[:2], tip, atol=1e-9)


def test_a_new_play_or_close_stops_the_running_one(viewer: Any) -> None:
    res = slow_result(viewer.arm, duration=20.0, n=2001)
    first = viewer.play(res, block=False)
    second = viewer.play(res, block=False, speed=100.0)
    assert first.done  # stopped before the second began
    second.wait(timeout=60)
    third = viewer.play(res, block=False)
    viewer.close()
    assert third.done


def test_blocking_is_the_default_outside_a_notebook(viewer: Any) -> None:
    assert not in_notebook()
    pb = viewer.play(slow_result(viewer.arm, duration=0.2, n=41), speed=2.0)
    assert isinstance(pb, Playback) and pb.done


def test_inside_a_kernel_play_does_not_block(viewer: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    shell = SimpleNamespace(kernel=object())
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: shell))
    assert in_notebook()
    pb = viewer.play(slow_result(viewer.arm))
    assert not pb.done
    pb.stop()
    assert pb.done


def test_a_failing_playback_reports_its_error(viewer: Any) -> None:
    res = slow_result(viewer.arm)
    pb = viewer.play(res, block=False)
    viewer._dead = "it was closed under the playback"
    with pytest.raises(ts.ViewerError, match="closed under the playback"):
        pb.wait(timeout=60)


@pytest.mark.slow  # a Jupyter kernel starts (~10 s on a loaded machine)
def test_example_notebook_runs_in_a_kernel(tmp_path: Path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(ROOT / "examples" / "notebook.ipynb", as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    html = [o["data"]["text/html"] for o in outputs if "data" in o and "text/html" in o["data"]]
    assert any("<iframe" in h and "127.0.0.1" in h for h in html)  # the inline viewer
    text = "".join(o.get("text", "") for o in outputs)
    assert "returned while playing: True" in text
    assert "pinocchio vs mujoco" in text or "mujoco not installed" in text
