"""The sensor models (:mod:`taskspace.sensors`) handed to the compiled loop.

The encoders are deterministic (``q_m = res · round(q / res)``, the speed the backward
difference), so the C++ loop computes them itself. The camera's frame schedule (rate,
latency) and its random draws (dropout, then noise, per frame, from the run's
``numpy.random.Generator``) depend only on the sample times, never on the state: the
camera is therefore run here beforehand, by :meth:`Sensors.measure_task` itself, on a
zero task position, one call per sample in the loop's order. Sample ``k``'s reading is then

.. math:: x_m[k] = x[s_k] + n_k

with ``s_k`` the sample whose frame the camera holds at ``k`` (``-1``: none has arrived;
the reading is NaN) and ``n_k`` that frame's noise (NaN for a lost frame), the same IEEE
addition ``x + noise`` the Python loop makes. The Generator and the frame queue end in the
state the Python loop leaves them in (:func:`finish`); :func:`restore` undoes the draws
when the compiled loop hands the run over to the Python loop.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from .sensors import Sensors


def snapshot(sens: Sensors | None) -> dict[str, Any] | None:
    """The sensors' run state (Generator included), to :func:`restore` on a hand-over."""
    return None if sens is None else copy.deepcopy(sens.__dict__)


def restore(sens: Sensors | None, saved: dict[str, Any] | None) -> None:
    """Put back the state :func:`snapshot` took (the Python loop then draws the same)."""
    if sens is not None and saved is not None:
        sens.__dict__.clear()
        sens.__dict__.update(saved)


def config(sens: Sensors | None, n: int, dt: float, m: int) -> dict[str, Any] | None:
    """The C++ loop's ``sensors`` entry for ``n`` samples of period ``dt`` and ``m`` task rows.

    Runs the camera for all ``n`` samples (module docstring): call :func:`snapshot` first.
    """
    if sens is None:
        return None
    cfg: dict[str, Any] = {
        "encoders": sens.encoder_resolution is not None,
        "resolution": float(sens.encoder_resolution or 0.0),
        "camera": not sens.camera_ideal,
    }
    if sens.camera_ideal:
        return cfg
    src = np.full(n, -1, dtype=np.int32)
    offset = np.empty((n, m))
    zero = np.zeros(m)
    held, delay, last = None, sens._delay_steps, -1
    for k in range(n):
        offset[k] = sens.measure_task(k * dt, zero)
        if sens._held is not held:  # a frame arrived: the one taken `delay` samples ago
            held, last = sens._held, k - delay
        src[k] = last
    cfg.update(noisy=bool(sens.camera_noise), src=src, offset=offset)
    return cfg


def finish(sens: Sensors | None, out: dict[str, Any], x: np.ndarray) -> None:
    """Leave ``sens`` as the Python loop would after the run (true positions ``x``, (n, m))."""
    if sens is None:
        return
    if out["encoder_q"] is not None:
        sens._q_prev = np.array(out["encoder_q"])
    if sens.camera_ideal:
        return
    delay, noisy = sens._delay_steps, bool(sens.camera_noise)
    for due, frame in sens._queue:  # frames taken, still on their way
        _taken(frame, x[due - delay], noisy)
    if sens._held is not None:
        sens._held[:] = out["x_measured"][-1]


def _taken(frame: np.ndarray, x: np.ndarray, noisy: bool) -> None:
    """A queued zero-input frame (noise or NaN) made the frame of the true position ``x``."""
    if not np.isnan(frame).any():
        frame[:] = x + frame if noisy else x
