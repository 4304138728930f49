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
when the compiled loop hands the run over to the Python loop. With a frame at every period
and dropout or noise alone, the same draws are one array draw (:func:`every_period`).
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
    fast = sens.camera_rate is None and not (sens.camera_dropout and sens.camera_noise)
    src, offset = every_period(sens, n, m) if fast else _by_measure_task(sens, n, dt, m)
    cfg.update(noisy=bool(sens.camera_noise), src=src, offset=offset)
    return cfg


def every_period(sens: Sensors, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The camera of :meth:`Sensors.measure_task` for a frame at every period, in one draw.

    With no frame rate a frame is taken at every sample; with dropout or noise alone (not
    both, whose draws interleave) the ``n`` draws of the loop are one array draw of the
    same Generator: ``random(n)`` (a frame is lost where it is ``< camera_dropout``) or
    ``normal(0, camera_noise, (n, m))`` (the same numbers, the Generator left in the same
    state). The frame taken at ``j`` arrives at ``j + d`` (``d`` the latency in periods);
    the queue and the held frame end as the calls would leave them.
    """
    rng, d, p = sens._rng, sens._delay_steps, sens.camera_dropout
    if p:
        frames = np.where((rng.random(n) < p)[:, None], np.nan, 0.0) * np.ones(m)
    elif sens.camera_noise:
        frames = rng.normal(0.0, sens.camera_noise, size=(n, m))
    else:
        frames = np.zeros((n, m))
    src = np.arange(n, dtype=np.int32) - d
    src[src < 0] = -1
    offset = np.full((n, m), np.nan)
    offset[d:] = frames[: max(n - d, 0)]
    sens._step += n
    sens._queue.extend((j + d, frames[j].copy()) for j in range(max(n - d, 0), n))
    sens._held = frames[n - 1 - d].copy() if n - 1 - d >= 0 else None
    return src, offset


def _by_measure_task(sens: Sensors, n: int, dt: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The camera by :meth:`Sensors.measure_task` on a zero position, one call per sample."""
    src = np.full(n, -1, dtype=np.int32)
    offset = np.empty((n, m))
    zero = np.zeros(m)
    held, delay, last = None, sens._delay_steps, -1
    for k in range(n):
        offset[k] = sens.measure_task(k * dt, zero)
        if sens._held is not held:  # a frame arrived: the one taken `delay` samples ago
            held, last = sens._held, k - delay
        src[k] = last
    return src, offset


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
