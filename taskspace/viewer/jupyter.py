"""The viewer in a Jupyter notebook: the scene inline, playback that does not block.

:meth:`MeshcatViewer.jupyter_cell <taskspace.MeshcatViewer.jupyter_cell>` returns an
object that Jupyter renders as the meshcat page in an ``<iframe>`` (a bare ``viewer`` as
the last line of a cell does the same, through ``_repr_html_``). The page is served by
the viewer's own meshcat server on the loopback interface, so the notebook must run on
the same machine as the browser (or forward the port).

:meth:`MeshcatViewer.play <taskspace.MeshcatViewer.play>` blocks in a script; inside a
notebook kernel it plays in a background thread and returns a :class:`Playback` at once
(``block=`` chooses explicitly), so the notebook stays responsive. Starting a new
playback stops the previous one; meshcat requests from the thread and from the notebook
are serialised by the viewer's lock.
"""

from __future__ import annotations

import html
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .._typing import FloatArray


def in_notebook() -> bool:
    """True inside a Jupyter (IPython) kernel; IPython is not imported to find out."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
    except Exception:  # a half-imported or stubbed IPython
        return False
    return shell is not None and getattr(shell, "kernel", None) is not None


class InlineView:
    """The meshcat page of a viewer, shown inline by Jupyter (``_repr_html_``)."""

    def __init__(self, url: str, height: int = 400) -> None:
        self.url, self.height = url, int(height)

    def _repr_html_(self) -> str:
        src = html.escape(self.url, quote=True)
        return (
            f'<div style="height: {self.height}px; width: 100%; overflow: hidden; '
            f'resize: both"><iframe src="{src}" style="width: 100%; height: 100%; '
            f'border: none"></iframe></div>'
        )

    def __repr__(self) -> str:
        return f"InlineView({self.url!r}, height={self.height})"


class Playback:
    """One replay of a result; in the background unless it ran to the end already.

    Attributes
    ----------
    done :
        True once the last frame was drawn, the playback was stopped, or it failed.
    error :
        The exception that ended it (e.g. :class:`~taskspace.ViewerError`), or ``None``;
        :meth:`wait` re-raises it.
    """

    def __init__(self, frames: Callable[[threading.Event], None]) -> None:
        self._frames = frames
        self._stop = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def _run(self) -> None:
        try:
            self._frames(self._stop)
        except BaseException as err:  # kept for wait(); a thread cannot raise into the caller
            self.error = err
        finally:
            self._done.set()

    def run_here(self) -> Playback:
        """Play in the calling thread (blocking); errors are raised."""
        self._run()
        return self.wait()

    def start(self) -> Playback:
        """Play in a daemon thread; return at once."""
        self._thread = threading.Thread(target=self._run, name="taskspace-play", daemon=True)
        self._thread.start()
        return self

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def stop(self) -> None:
        """Stop after the current frame and wait for the thread."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()

    def wait(self, timeout: float | None = None) -> Playback:
        """Wait until the playback ends (``timeout`` [s]); re-raise its error, if any."""
        self._done.wait(timeout)
        if self.error is not None:
            raise self.error
        return self

    def __repr__(self) -> str:
        state = "failed" if self.error else "done" if self.done else "playing"
        return f"Playback({state})"


class Recording(Protocol):
    """What :meth:`MeshcatViewer.play <taskspace.MeshcatViewer.play>` replays: a
    :class:`~taskspace.Result` or any object with sample times ``t`` (N,) [s] and joint
    configurations ``q`` (N, nq) (``x_des`` (N, task_dim) is used when present)."""

    @property
    def t(self) -> ArrayLike: ...

    @property
    def q(self) -> ArrayLike: ...


class FrameDrawer(Protocol):
    """The part of the viewer :func:`play_frames` uses: draw one frame, at most ``fps``/s."""

    fps: float
    _last_draw: float

    def _draw(self, q: FloatArray, x_des: FloatArray | None) -> None: ...


def play_frames(
    viewer: FrameDrawer, t: FloatArray, q: FloatArray, x_des: FloatArray | None, speed: float
) -> Callable[[threading.Event], None]:
    """The frame loop of :meth:`MeshcatViewer.play` (wall clock × ``speed``)."""
    import time

    import numpy as np

    def frames(stop: threading.Event) -> None:
        start = time.perf_counter()
        shown = -1
        while not stop.is_set():
            sim_time = t[0] + (time.perf_counter() - start) * speed
            index = min(len(t) - 1, int(np.searchsorted(t, sim_time, side="right")) - 1)
            if index != shown:
                viewer._draw(q[index], None if x_des is None else x_des[index])
                shown = index
            if shown >= len(t) - 1:
                return
            stop.wait(max(0.0, 1.0 / viewer.fps - (time.perf_counter() - viewer._last_draw)))

    return frames


__all__ = ["FrameDrawer", "InlineView", "Playback", "Recording", "in_notebook", "play_frames"]
