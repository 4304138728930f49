"""The connection under a meshcat viewer: the server, the requests, and when it is dead.

:class:`MeshcatSession` starts a private meshcat server on one interface (or attaches to
a running one through its ZeroMQ url), runs every request through :meth:`_call` — one
lock, meshcat's prints swallowed, any failure turned into
:class:`~taskspace.ViewerError` and the session marked dead — and stops the private
server on :meth:`close` or when the object is collected.
:class:`~taskspace.viewer.MeshcatViewer` draws the arm on top of it.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import threading
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

from .._validation import positive
from ..errors import ViewerError

if TYPE_CHECKING:
    import meshcat

_T = TypeVar("_T")


def _kill(proc: subprocess.Popen[bytes] | None) -> None:
    """Stop a server subprocess (finaliser; safe to call twice)."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


class MeshcatSession:
    """A meshcat server connection whose requests fail as :class:`~taskspace.ViewerError`.

    Parameters
    ----------
    zmq_url :
        ZeroMQ url of a running meshcat server to attach to; ``None`` starts a private
        server that :meth:`close` stops.
    host :
        Interface the private server listens on.
    port :
        Web port of the private server (default: 7000 or the next free one).
    timeout :
        Longest wait for the server on any request [s].

    Raises
    ------
    ViewerError
        The server cannot be started or reached.
    """

    def __init__(self, zmq_url: str | None, host: str, port: int | None, timeout: float) -> None:
        self.timeout = positive("timeout", timeout)
        self._dead: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._lock = threading.RLock()  # meshcat requests from a background playback too
        self._connect(zmq_url, host, port)
        self._finalizer = weakref.finalize(self, _kill, self._proc)

    def _connect(self, zmq_url: str | None, host: str, port: int | None) -> None:
        import meshcat  # heavy (IPython, PIL): imported only when a viewer is made

        from . import server

        if zmq_url is None:
            try:
                self._proc, zmq_url, _ = server.start_server(host, port)
            except (server.ServerStartError, OSError) as err:
                raise ViewerError(f"cannot start the meshcat server on {host!r}: {err}") from err
        try:
            window = server.Window(zmq_url, timeout=self.timeout)
        except Exception as err:
            _kill(self._proc)
            raise ViewerError(
                f"no meshcat server answers at {zmq_url!r} within {self.timeout} s; start one "
                "with `meshcat-server` or pass zmq_url=None to start a private one"
            ) from err
        self.zmq_url: str = zmq_url
        self._window = window
        self._vis = meshcat.Visualizer(window=window)

    @property
    def url(self) -> str:
        """The web page showing the scene, e.g. ``http://127.0.0.1:7000/static/``."""
        return str(self._window.web_url)

    @property
    def meshcat(self) -> meshcat.Visualizer:
        """The underlying ``meshcat.Visualizer`` (advanced use: add your own objects)."""
        return self._vis

    @property
    def alive(self) -> bool:
        """False once the viewer was closed or its server stopped answering."""
        return self._dead is None

    def _check_alive(self) -> None:
        """ViewerError if the session was closed or failed before."""
        if self._dead is not None:
            raise ViewerError(f"the meshcat viewer is not usable: {self._dead}")

    def _call(self, what: str, fn: Callable[..., _T], *args: object) -> _T:
        """Run one meshcat request; turn any failure into ViewerError and mark the viewer dead."""
        self._check_alive()
        if self._proc is not None and self._proc.poll() is not None:
            self._dead = f"its server process exited (code {self._proc.returncode})"
            raise ViewerError(f"the meshcat viewer is not usable: {self._dead}")
        # meshcat prints; a background playback must not swap sys.stdout
        quiet: contextlib.AbstractContextManager[object] = (
            contextlib.redirect_stdout(io.StringIO())
            if threading.current_thread() is threading.main_thread()
            else contextlib.nullcontext()
        )
        try:
            with self._lock, quiet:
                return fn(*args)
        except Exception as err:
            self._dead = f"{what} failed ({type(err).__name__}: {err})"
            raise ViewerError(f"the meshcat viewer is not usable: {self._dead}") from err

    def close(self) -> None:
        """Close the connection and stop the private server (idempotent)."""
        if self._dead is None:
            self._dead = "it was closed"
        with contextlib.suppress(Exception):
            self._window.close()
        self._finalizer()


__all__ = ["MeshcatSession"]
