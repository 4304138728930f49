"""Sensor models: joint encoders and a camera on the end effector (paper section 3).

The paper measures joint angles with optical encoders and the end-effector position
with a camera fixed perpendicular to the image plane. Both are ideal by default;
:class:`Sensors` adds, each only when asked for,

* encoder quantization: ``q_meas = res · round(q / res)``; the velocity is then the
  backward difference of the quantized angles over the control period (as a drive
  without a tachometer computes it; zero at the first instant);
* camera noise: zero-mean Gaussian of standard deviation ``camera_noise`` on every task
  row ([m] for positions, [rad] for angles);
* camera rate: frames are taken every ``1/camera_rate`` s (at the first control instant
  at or after each frame time) and held until the next one arrives;
* camera latency: a frame reaches the controller ``camera_latency`` s after it is taken
  (rounded up to whole control periods); before the first frame arrives ``x`` is NaN;
* camera dropout: each frame is lost with probability ``camera_dropout``; a lost frame
  reads NaN until the next frame arrives.

All randomness comes from one ``numpy.random.Generator`` seeded with ``seed``, so two
runs with the same seed give identical measurements.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ._validation import positive
from .errors import ParameterError


class Sensors:
    """Joint encoders and an end-effector camera (all ideal unless configured).

    Parameters
    ----------
    encoder_resolution :
        Quantization step of the joint encoders [rad] (e.g. ``2π/4096``), or ``None``.
    camera_noise :
        Standard deviation of the camera noise [m] (or [rad] on angular rows), >= 0.
    camera_latency :
        Delay from exposure to measurement [s], >= 0.
    camera_rate :
        Frame rate [Hz], or ``None`` for a frame at every control period.
    camera_dropout :
        Probability in [0, 1) that a frame is lost.
    seed :
        Seed of the noise and dropout generator.
    """

    def __init__(
        self,
        encoder_resolution: float | None = None,
        camera_noise: float = 0.0,
        camera_latency: float = 0.0,
        camera_rate: float | None = None,
        camera_dropout: float = 0.0,
        seed: int | None = None,
    ) -> None:
        self.encoder_resolution = (
            None
            if encoder_resolution is None
            else positive("encoder_resolution", encoder_resolution)
        )
        self.camera_noise = positive("camera_noise", camera_noise, allow_zero=True)
        self.camera_latency = positive("camera_latency", camera_latency, allow_zero=True)
        self.camera_rate = None if camera_rate is None else positive("camera_rate", camera_rate)
        p = positive("camera_dropout", camera_dropout, allow_zero=True)
        if p >= 1.0:
            raise ParameterError(f"camera_dropout must be in [0, 1), got {camera_dropout!r}")
        self.camera_dropout = p
        try:
            np.random.default_rng(seed)
        except (TypeError, ValueError) as err:
            raise ParameterError(
                f"seed must be None or a non-negative integer, got {seed!r:.80}"
            ) from err
        self.seed = seed
        self.reset(1e-3)

    @property
    def camera_ideal(self) -> bool:
        """True when the camera reports the exact position at every period."""
        return (
            self.camera_noise == 0.0
            and self.camera_latency == 0.0
            and self.camera_rate is None
            and self.camera_dropout == 0.0
        )

    @property
    def ideal(self) -> bool:
        """True when every sensor is exact (the simulator then skips the sensor models)."""
        return self.encoder_resolution is None and self.camera_ideal

    def __repr__(self) -> str:
        return (
            f"Sensors(encoder_resolution={self.encoder_resolution}, "
            f"camera_noise={self.camera_noise}, "
            f"camera_latency={self.camera_latency}, camera_rate={self.camera_rate}, "
            f"camera_dropout={self.camera_dropout}, seed={self.seed})"
        )

    def reset(self, dt: float) -> None:
        """Start a run with control period ``dt`` [s]: reseed, clear the frame queue."""
        self._rng = np.random.default_rng(self.seed)
        self._dt = float(dt)
        self._delay_steps = math.ceil(self.camera_latency / self._dt - 1e-9)
        self._next_frame = 0.0
        self._queue: deque[tuple[int, np.ndarray]] = deque()
        self._held: np.ndarray | None = None
        self._q_prev: np.ndarray | None = None
        self._step = 0

    def measure_joints(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Encoder readings ``(q_meas, v_meas)`` for the true ``q``, ``v``."""
        res = self.encoder_resolution
        if res is None:
            return q, v
        qm = np.round(q / res) * res
        vm = np.zeros_like(v) if self._q_prev is None else (qm - self._q_prev) / self._dt
        if vm.shape != v.shape:  # nq != nv (continuous joints): fall back to the true speed
            vm = v
        self._q_prev = qm
        return qm, vm

    def measure_task(self, t: float, x: np.ndarray) -> np.ndarray:
        """Camera reading at control instant ``t`` [s] for the true task position ``x``."""
        if self.camera_ideal:
            return x
        k = self._step
        self._step += 1
        if self.camera_rate is None or t >= self._next_frame - 1e-9 * max(1.0, t):
            if self.camera_rate is not None:
                self._next_frame += 1.0 / self.camera_rate
                while self._next_frame <= t:
                    self._next_frame += 1.0 / self.camera_rate
            if self.camera_dropout and self._rng.random() < self.camera_dropout:
                frame = np.full_like(x, np.nan)
            else:
                frame = np.array(x, dtype=float)
                if self.camera_noise:
                    frame += self._rng.normal(0.0, self.camera_noise, size=frame.shape)
            self._queue.append((k + self._delay_steps, frame))
        while self._queue and self._queue[0][0] <= k:
            self._held = self._queue.popleft()[1]
        if self._held is None:
            return np.full_like(x, np.nan)
        return self._held


def as_sensors(obj: object) -> Sensors | None:
    """``None`` / ideal :class:`Sensors` → ``None`` (exact measurements), else the sensors."""
    if obj is None:
        return None
    if not isinstance(obj, Sensors):
        raise ParameterError(
            f"sensors must be a taskspace.Sensors or None, got {type(obj).__name__}"
        )
    return None if obj.ideal else obj


__all__ = ["Sensors"]
