"""A meshcat server that listens only on the host it is given (run as a script).

meshcat 0.3.2's own server (``meshcat.servers.zmqserver``, started by
``meshcat.Visualizer()``) binds its ZeroMQ socket to 127.0.0.1 but its web server
to *every* interface (``tornado.web.Application.listen(port)`` with no address),
although it reports ``http://127.0.0.1:7000/static/``: anyone on the network can
then watch the scene. This script reuses meshcat's bridge and binds both sockets
to ``--host`` (127.0.0.1 unless the user asks otherwise).

It is started by :func:`start_server` (used by :class:`taskspace.MeshcatViewer`) as
``python -u <this file>``, so the subprocess imports neither taskspace nor Pinocchio,
and prints ``zmq_url=...`` and ``web_url=...`` on two lines, as meshcat's server
does. It exits when its parent process goes away. :class:`Window` is the client
end: meshcat's ``ViewerWindow`` with send/receive timeouts, so a dead server makes
calls fail instead of hanging.
"""

from __future__ import annotations

import argparse
import os
import queue
import re
import subprocess
import sys
import tempfile
import threading
import time
from typing import TYPE_CHECKING, Any

import tornado.ioloop
import tornado.web
import zmq
from meshcat.servers import zmqserver
from meshcat.visualizer import ViewerWindow

if TYPE_CHECKING:
    from tornado.httpserver import HTTPServer
    from tornado.routing import _RuleList


class _BoundApplication(tornado.web.Application):
    """A tornado application whose ``listen`` binds to one address only."""

    def __init__(self, handlers: _RuleList, address: str) -> None:
        super().__init__(handlers)
        self._address = address

    def listen(  # type: ignore[override]
        self, port: int, address: str | None = None, **kwargs: Any
    ) -> HTTPServer:
        """Listen on ``port`` of the bound address (``address`` is ignored; ``kwargs`` go to
        tornado's ``listen`` as they are)."""
        return super().listen(port, address=self._address, **kwargs)


class BoundBridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's ZMQ ↔ websocket bridge with the web server bound to ``host``."""

    def make_app(self) -> tornado.web.Application:
        return _BoundApplication(
            [
                (
                    r"/static/(.*)",
                    zmqserver.StaticFileHandlerNoCache,
                    {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                ),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ],
            self.host,
        )


def _watch_parent(parent_pid: int) -> None:
    """Stop the server when the process that started it has exited."""

    def check() -> None:
        if os.getppid() != parent_pid:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(check, 500).start()


def main(argv: list[str] | None = None) -> None:
    """Parse the command line, start the bridge and serve until stopped."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    parser.add_argument("--port", type=int, default=None, help="web port (default: 7000 or next)")
    parser.add_argument("--zmq-url", default=None, help="ZeroMQ url (default tcp://HOST:6000+)")
    parser.add_argument("--parent-pid", type=int, default=None, help="exit when this pid is gone")
    args = parser.parse_args(argv)
    bridge = BoundBridge(zmq_url=args.zmq_url, host=args.host, port=args.port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nobody reads our stdout from here on: a full pipe would block the server.
    sys.stdout = open(os.devnull, "w")
    if args.parent_pid is not None:
        _watch_parent(args.parent_pid)
    bridge.run()


class ServerStartError(RuntimeError):
    """The server subprocess did not report its urls in time (message: its stderr)."""


def start_server(
    host: str = "127.0.0.1", port: int | None = None, timeout: float = 20.0
) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start this script as a subprocess; return (process, zmq url, web url)."""
    args = [sys.executable, "-u", os.path.abspath(__file__), "--host", host]
    args += ["--parent-pid", str(os.getpid())]
    if port is not None:
        args += ["--port", str(port)]
    errors = tempfile.TemporaryFile()  # a file, not a pipe: nobody drains it while it runs
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=errors)
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            lines.put(raw.decode("utf-8", "replace").strip())

    threading.Thread(target=read, daemon=True).start()
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.0, min(0.1, deadline - time.monotonic())))
        except queue.Empty:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                proc.wait()
                errors.seek(0)
                tail = errors.read().decode("utf-8", "replace").strip()[-2000:]
                raise ServerStartError(summarize_failure(tail, port, timeout)) from None
            continue
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    errors.close()
    return proc, urls["zmq_url"], urls["web_url"]


def summarize_failure(stderr: str, port: int | None, timeout: float) -> str:
    """One line for why the server did not start: the exception line of its traceback
    (never the traceback itself), with the fix for a port that is in use."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    if not lines:
        return f"it reported no urls within {timeout} s"
    last = next(
        (line for line in reversed(lines) if re.match(r"[A-Za-z_.]*(Error|Exception)\b", line)),
        lines[-1],
    )
    if "Address already in use" in last or "Errno 98" in last:
        where = f"port {port}" if port is not None else "the default ports"
        return f"{where} already in use ({last}); pass another port=, or port=None for a free one"
    return last[:300]


class Window(ViewerWindow):
    """meshcat's client window with timeouts [s] on every request (no server start)."""

    def __init__(self, zmq_url: str, timeout: float = 5.0) -> None:
        self.server_proc = None
        self.zmq_url = zmq_url
        self.timeout_ms = int(timeout * 1000)
        self.connect_zmq()
        self.web_url = self.request_web_url()
        # meshcat reconnects after asking for the url (its server misbehaves otherwise)
        self.zmq_socket.close(linger=0)
        self.connect_zmq()

    def connect_zmq(self) -> None:
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def close(self) -> None:
        self.zmq_socket.close(linger=0)


if __name__ == "__main__":
    main()
