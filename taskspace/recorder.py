"""Turn a control loop of your own (a real robot) into a :class:`~taskspace.Result`.

:class:`Recorder` keeps what the loop saw and commanded at each control instant,
``record(meas, ref, u)``, and :meth:`Recorder.result` computes the rest exactly as
:func:`~taskspace.simulate` does: the task position ``x(q)`` and the Jacobian measures
``det J``, ``sqrt(det(J Jᵀ))`` of ``arm`` at the recorded ``q`` (one frame-Jacobian pass
per sample, after the loop, so nothing is added to the loop's period), and the task
error ``e = x_d ⊖ x``. With motors, the recorded voltages are clipped to
``±max_voltage`` (what the drive applies) and the joint torque is
``τ = N Km i − N² Bm q̇`` from the measured currents (NaN without them).

:class:`ReferenceStream` samples a trajectory ahead in blocks the way
:func:`~taskspace.simulate` does, so a loop that takes its references from it gets
exactly the simulator's references (``Trajectory.sample(t)`` one instant at a time
agrees to rounding, not bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._typing import JsonDict, TrajectoryLike
from ._validation import positive
from .controller_base import Measurement
from .errors import DimensionError, ParameterError
from .motor import DCMotor, stack_motors
from .result import Result
from .result_files import arm_labels
from .simulate import _References, _task_errors, _TaskKinematics
from .trajectories import Reference, as_trajectory

if TYPE_CHECKING:
    from .arm import Arm


class Recorder:
    """Samples of a loop of your own, turned into a :class:`~taskspace.Result`.

    Parameters
    ----------
    arm :
        The arm whose forward kinematics gives ``x(q)`` in the Result (the true arm in a
        simulation; the best model of the robot otherwise).
    dt :
        Control period [s] (stored in ``meta``).
    motors :
        The drive's motors when the loop commands voltages (clipping and torque from
        current); ``None`` for torque commands.

    Examples
    --------
    >>> rec = ts.Recorder(arm, dt=1e-3)             # doctest: +SKIP
    >>> rec.record(meas, ref, u)                    # once per control period
    >>> res = rec.result()                          # a ts.Result, like ts.simulate's
    """

    def __init__(
        self, arm: Arm, dt: float, motors: Sequence[DCMotor] | DCMotor | None = None
    ) -> None:
        if not hasattr(arm, "task_rows") or not hasattr(arm, "model"):
            raise ParameterError(f"arm must be a taskspace.Arm, got {type(arm).__name__}")
        self.arm, self.dt = arm, positive("dt", dt)
        if isinstance(motors, DCMotor):
            motors = [motors] * arm.nv
        self.motor_arrays = None if motors is None else stack_motors(motors, arm.nv)
        nq, nv, m = arm.nq, arm.nv, arm.task_dim
        self._widths = {"q": nq, "v": nv, "x_measured": m, "x_des": m, "u": nv, "i": nv}
        self._cap = 0
        self._n = 0
        self._t = np.zeros(0)
        self._buf: dict[str, np.ndarray] = {k: np.zeros((0, w)) for k, w in self._widths.items()}
        self._grow(1024)

    def __len__(self) -> int:
        return self._n

    def __repr__(self) -> str:
        return f"Recorder({self.arm.name!r}, dt={self.dt:g}, {self._n} samples)"

    def _grow(self, cap: int) -> None:
        t = np.zeros(cap)
        t[: self._n] = self._t[: self._n]
        self._t = t
        for key, width in self._widths.items():
            new = np.full((cap, width), np.nan)
            new[: self._n] = self._buf[key][: self._n]
            self._buf[key] = new
        self._cap = cap

    def record(
        self, meas: Measurement, ref: Reference, u: ArrayLike, current: ArrayLike | None = None
    ) -> None:
        """Keep one control instant: the measurement, the reference and the command ``u``.

        ``meas.x`` may be ``None`` (no camera: the Result's ``x_measured`` is then ``x``);
        ``current`` [A] is the measured armature current of a voltage drive, if known.
        Values are copied; shapes are checked.
        """
        k = self._n
        if k == self._cap:
            self._grow(2 * self._cap)
        b = self._buf
        self._t[k] = meas.t
        self._put(b["q"], k, meas.q, "meas.q")
        self._put(b["v"], k, meas.v, "meas.v")
        self._put(b["x_des"], k, ref.x, "ref.x")
        self._put(b["u"], k, u, "u")
        if meas.x is not None:
            self._put(b["x_measured"], k, meas.x, "meas.x")
        if current is not None:
            self._put(b["i"], k, current, "current")
        self._n = k + 1

    def _put(self, buf: np.ndarray, k: int, value: ArrayLike, name: str) -> None:
        try:
            buf[k] = value
        except (ValueError, TypeError) as err:
            raise DimensionError(
                f"Recorder.record: {name} must be {buf.shape[1]} numbers, got {value!r:.80}"
            ) from err

    def result(self, meta: JsonDict | None = None) -> Result:
        """The recorded samples as a :class:`~taskspace.Result` (``meta`` merged in)."""
        n, arm = self._n, self.arm
        b = {key: arr[:n] for key, arr in self._buf.items()}
        kin = _TaskKinematics(arm, n)
        for k in range(n):
            kin.measure(b["q"][k], k)
        kin.finish(n)
        x = kin.x[:n].copy()
        x_measured = b["x_measured"].copy()
        no_camera = np.isnan(x_measured).all(axis=1)
        x_measured[no_camera] = x[no_camera]
        ma = self.motor_arrays
        if ma is None:
            torque, voltage = b["u"].copy(), np.full((n, arm.nv), np.nan)
            current = voltage.copy()
        else:
            voltage = np.minimum(np.maximum(b["u"], -ma.max_voltage), ma.max_voltage)
            current = b["i"].copy()
            torque = ma.torque_gain * current - ma.reflected_friction * b["v"]
        info = {
            "dt": self.dt,
            "duration": float(self._t[n - 1] - self._t[0]) if n else 0.0,
            "arm": arm.name,
            "task_rows": [int(r) for r in arm.task_rows],
            "output": "torque" if ma is None else "voltage",
            "voltage_driven": ma is not None,  # deprecated key: use "output"
            "source": "Recorder",
            **arm_labels(arm),
            **(meta or {}),
        }
        return Result(
            t=self._t[:n].copy(),
            q=b["q"].copy(),
            v=b["v"].copy(),
            x=x,
            x_des=b["x_des"].copy(),
            error=_task_errors(arm, b["x_des"], x),
            torque=torque,
            voltage=voltage,
            current=current,
            det_j=kin.det_j[:n].copy(),
            manipulability=kin.manipulability[:n].copy(),
            x_measured=x_measured,
            meta=info,
        )


class ReferenceStream:
    """A trajectory's references at ``t_k = k dt``, sampled ahead exactly like ``simulate``.

    ``stream[k]`` is the :class:`~taskspace.Reference` of sample ``k`` (``0 <= k < n``);
    the trajectory is sampled one block of 256 instants at a time (in order, each block
    once; going back re-samples a block).
    """

    def __init__(
        self, trajectory: TrajectoryLike, dt: float, n: int, dim: int | None = None
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ParameterError(f"n must be a positive number of samples, got {n!r}")
        self.traj = as_trajectory(trajectory, dim)
        self.dt, self.n = positive("dt", dt), int(n)
        dim = int(np.size(self.traj.sample(0.0).x))
        self._x_des = np.zeros((self.n, dim))
        self._refs = _References(self.traj, self.dt, self.n, self._x_des)
        self._block: list[Reference] = []
        self._first = self._end = 0

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, k: int) -> Reference:
        if not 0 <= k < self.n:
            raise IndexError(f"sample {k} is outside 0 … {self.n - 1}")
        if not self._first <= k < self._end:  # simulate's blocks start at multiples of BLOCK
            self._block, self._first, self._end = self._refs.fill(k - k % _References.BLOCK)
        return self._block[k - self._first]


__all__ = ["Recorder", "ReferenceStream"]
