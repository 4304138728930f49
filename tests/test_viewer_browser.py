"""Real-browser check: headless Chromium renders the viewer's page and the arm is in it.

The page is driven through the Chrome DevTools protocol (tornado's websocket
client, already installed with meshcat) rather than ``chromium --screenshot``:
that flag captures as soon as the page has loaded, before the scene arrives over
meshcat's websocket, so the screenshot would show an empty scene.
"""

from __future__ import annotations

import asyncio
import base64
import io
import json
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import taskspace as ts

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.timeout(180),
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium not found (Debian: apt-get install -y chromium)",
    ),
]

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",  # software WebGL
    "--enable-unsafe-swiftshader",
    "--remote-debugging-port=0",  # DevTools on loopback, a free port
]
WIDTH, HEIGHT = 800, 600


class Browser:
    """One headless Chromium, one page, driven over the DevTools protocol."""

    def __init__(self, profile: str) -> None:
        args = [
            str(CHROMIUM),
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={WIDTH},{HEIGHT}",
            "about:blank",
        ]
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        assert self.proc.stderr is not None
        deadline = time.monotonic() + 60
        self.ws_url = ""
        while not self.ws_url:
            line = self.proc.stderr.readline().decode("utf-8", "replace")
            match = re.search(r"DevTools listening on (ws://\S+)", line)
            if match:
                self.ws_url = match.group(1)
            elif (not line and self.proc.poll() is not None) or time.monotonic() > deadline:
                raise RuntimeError(f"chromium did not start its DevTools endpoint: {line!r}")

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()

    def screenshot(self, url: str) -> np.ndarray:
        """Open ``url``, wait until meshcat has drawn the scene, return RGB (H, W, 3)."""
        png = asyncio.run(self._screenshot(url))
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    async def _screenshot(self, url: str) -> bytes:
        from tornado.websocket import websocket_connect

        conn = await websocket_connect(self.ws_url, max_message_size=1 << 28)
        ids = iter(range(1, 1 << 30))

        async def call(method: str, session: str | None = None, **params: Any) -> Any:
            msg_id = next(ids)
            msg: dict[str, Any] = {"id": msg_id, "method": method, "params": params}
            if session:
                msg["sessionId"] = session
            await conn.write_message(json.dumps(msg))
            while True:
                reply = json.loads(await conn.read_message())
                if reply.get("id") == msg_id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]

        target = (await call("Target.createTarget", url="about:blank"))["targetId"]
        session = (await call("Target.attachToTarget", targetId=target, flatten=True))["sessionId"]
        await call(
            "Emulation.setDeviceMetricsOverride",
            session,
            width=WIDTH,
            height=HEIGHT,
            deviceScaleFactor=1,
            mobile=False,
        )
        await call("Page.navigate", session, url=url)
        # ready: meshcat has received messages and their count has not changed for 1.5 s
        probe = "typeof viewer === 'undefined' ? -1 : viewer.num_messages_received"
        last, stable_since, deadline = -1, time.monotonic(), time.monotonic() + 60
        while time.monotonic() < deadline:
            value = await call("Runtime.evaluate", session, expression=probe, returnByValue=True)
            count = value["result"].get("value", -1)
            if count != last:
                last, stable_since = count, time.monotonic()
            elif count > 0 and time.monotonic() - stable_since > 1.5:
                break
            await asyncio.sleep(0.1)
        await call("Runtime.evaluate", session, expression="viewer.set_dirty()")
        await asyncio.sleep(0.5)
        shot = await call("Page.captureScreenshot", session, format="png")
        await call("Target.closeTarget", targetId=target)
        conn.close()
        return base64.b64decode(shot["data"])


@pytest.fixture(scope="module")
def browser() -> Any:
    # chromium's helper processes may still write the profile after kill(): no cleanup error
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        b = Browser(profile)
        yield b
        b.close()


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels whose colour differs by more than 30/255 in some channel."""
    return float(np.mean(np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 30))


def near_color(img: np.ndarray, rgb: int, tol: int = 60) -> float:
    """Fraction of pixels within ``tol`` of colour 0xRRGGBB (any shading of it)."""
    target = np.array([(rgb >> 16) & 255, (rgb >> 8) & 255, rgb & 255])
    return float(np.mean(np.abs(img.astype(int) - target).max(axis=2) < tol))


def save(img: np.ndarray, name: str) -> None:
    """Keep the screenshots for a human to look at (``TASKSPACE_SHOTS=dir``)."""
    import os

    folder = os.environ.get("TASKSPACE_SHOTS")
    if folder:
        from PIL import Image

        Path(folder).mkdir(parents=True, exist_ok=True)
        Image.fromarray(img).save(Path(folder) / name)


@pytest.mark.parametrize("example", ["two_link", "ur5"])
def test_arm_is_drawn_in_chromium(browser: Browser, example: str) -> None:
    from taskspace.viewer.shapes import LINK_COLOR

    arm = ts.Arm.two_link() if example == "two_link" else ts.Arm.from_example(example)
    with ts.MeshcatViewer(arm) as viewer:
        q = (
            np.array([0.6, 0.9])
            if example == "two_link"
            else np.array([0.3, -1.2, 1.5, -0.8, 1.2, 0])
        )
        viewer.display(q)
        drawn = browser.screenshot(viewer.url)
        save(drawn, f"{example}_arm.png")
        viewer.meshcat[f"taskspace/{arm.name}"].delete()  # same page, same camera, no arm
        empty = browser.screenshot(viewer.url)
        save(empty, f"{example}_empty.png")
    assert drawn.shape == (HEIGHT, WIDTH, 3)
    # the page rendered a scene at all (meshcat's blue gradient background), not a blank page
    assert empty.std() > 5
    diff = changed_fraction(drawn, empty)
    assert diff > 0.003, f"the arm changed only {diff:.2%} of the pixels"
    if example == "two_link":  # the simple shapes' amber links are on screen
        assert near_color(drawn, LINK_COLOR) > 0.002
        assert near_color(empty, LINK_COLOR) < 1e-4
