"""The simulation's per-sample log and the true arm's kinematics at every sample.

:class:`_Log` holds the preallocated arrays the loop of :mod:`taskspace.simulate_loop`
writes (state, task position, reference, command) and turns them into a
:class:`~taskspace.Result`; :class:`_TaskKinematics` measures the true arm once per sample
(``x(q)`` and the frame Jacobian from one Pinocchio pass) and reduces the Jacobians to
``det J``, manipulability and condition number per block of samples.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ._drive import plant_output
from ._typing import JsonDict
from .arm import Arm
from .plants.base import PlantProtocol
from .result import Result

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class _Log:
    """Preallocated per-sample arrays."""

    def __init__(self, plant: PlantProtocol, n: int) -> None:
        arm = plant.arm
        m, nv = arm.task_dim, plant.nv
        self.plant = plant
        self.sensors = False
        nq, ni = plant.nq, nv if plant_output(plant) == "voltage" else 0
        self.state = np.zeros((n, nq + nv + ni))  # rows [q, v, i]: one copy per sample
        self.q = self.state[:, :nq]
        self.v = self.state[:, nq : nq + nv]
        self.i = self.state[:, nq + nv :] if ni else np.full((n, nv), np.nan)
        self.kinematics = _TaskKinematics(arm, n)
        self.x = self.kinematics.x
        self.x_des = np.zeros((n, m))
        self.x_measured = np.zeros((n, m))
        self.u = np.full((n, nv), np.nan)
        self.error: np.ndarray | None = None  # x_des ⊖ x if the compiled loop computed it

    def result(self, n: int, meta: JsonDict) -> Result:
        plant, arm = self.plant, self.plant.arm
        q, v, x, x_des = self.q[:n], self.v[:n], self.x[:n], self.x_des[:n]
        error = _task_errors(arm, x_des, x) if self.error is None else self.error[:n].copy()
        kin = self.kinematics
        kin.finish(n)
        det_j, manip = kin.det_j[:n].copy(), kin.manipulability[:n].copy()
        ma = plant.motor_arrays
        torque: np.ndarray
        voltage: np.ndarray
        current: np.ndarray
        if ma is None:
            torque, voltage = self.u[:n].copy(), np.full((n, plant.nv), np.nan)
            current = voltage.copy()
        else:
            current, voltage = self.i[:n].copy(), self.u[:n].copy()
            torque = ma.torque(current, v)
        return Result(
            t=np.arange(n) * float(meta["dt"]),
            q=q.copy(),
            v=v.copy(),
            x=x.copy(),
            x_des=x_des.copy(),
            error=error,
            torque=torque,
            voltage=voltage,
            current=current,
            det_j=det_j,
            manipulability=manip,
            x_measured=self.x_measured[:n].copy() if self.sensors else x.copy(),
            meta=meta,
        )


def _task_errors(arm: Arm, x_des: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x_des ⊖ x`` row by row (vectorized but for the ``log₃`` of a pose's rotation).

    The rows are the loop's own (finite, of the task's length), so the pose kernel
    (:meth:`~taskspace.tasks.TaskRows.differences`) runs without
    :meth:`~taskspace.Arm.task_difference`'s checks (the same numbers).
    """
    if not arm.rows.has_angular:
        return x_des - x
    return arm.rows.differences(x_des, x)


class _TaskKinematics:
    """The true arm's task position and Jacobian measures at every sample, in one pass.

    :attr:`measure` ``(q, k)`` calls Pinocchio's frame Jacobian (its forward pass also
    places the end effector, so ``x(q)``, position and orientation rows alike, comes from
    the same pass: one kinematic pass per sample), logs ``x(q)`` in row ``k`` of :attr:`x`
    and returns that row; samples come in order and q is trusted (it comes from the
    integrator). The frame Jacobians are kept for a block of samples; ``det J`` (square J only),
    ``sqrt(det(J Jᵀ))`` (0 for a wide J, m > nv: its rank is at most nv) and the condition
    number are computed per block, vectorized, into :attr:`det_j`, :attr:`manipulability`
    and :attr:`condition`; :meth:`finish` does the last block.
    """

    BLOCK = 256

    def __init__(self, arm: Arm, n: int) -> None:
        model, data, frame = arm.model, arm.model.createData(), arm.ee_id
        jacobian, place, lwa = pin.computeFrameJacobian, pin.updateFramePlacement, _LWA
        rows = arm.task_rows
        m, nv, size = len(rows), arm.nv, self.BLOCK
        index = arm.rows.index
        self.index, self.square = index, m == nv
        self.det_j, self.manipulability = np.full(n, np.nan), np.full(n, np.nan)
        self.condition = np.full(n, np.nan)  # σ_max/σ_min of J (of its nonzero part if m > nv)
        self.wide = m > nv
        self.frame_jacobians = J6 = np.empty((size, 6, nv))
        rows_of = J6[:, :, 0] if nv == 1 else J6  # Pinocchio gives a 1-joint J as (6,)
        self.start = 0
        self.frame_jacobian = np.zeros((6, nv))  # the last sample's (Pinocchio's array)
        self.meas: tuple[float, object, object, object] = (np.nan, None, None, None)
        if isinstance(index, slice) and rows[-1] < 3:  # x = rows of the frame translation
            P = np.zeros((n, 3))
            self.x = X = P[:, index]

            def measure(q: np.ndarray, k: int) -> np.ndarray:
                j = k - self.start
                if j == size:
                    self._reduce(k)
                    self.start, j = k, 0
                self.frame_jacobian = rows_of[j] = jacobian(model, data, q, frame, lwa)
                P[k] = place(model, data, frame).translation
                return X[k]

        elif rows.tolist() == [0, 1, 2, 3, 4, 5]:  # the full pose: written in place
            self.x = X = np.zeros((n, m))
            log3 = pin.log3

            def measure(q: np.ndarray, k: int) -> np.ndarray:
                j = k - self.start
                if j == size:
                    self._reduce(k)
                    self.start, j = k, 0
                self.frame_jacobian = rows_of[j] = jacobian(model, data, q, frame, lwa)
                M, xk = place(model, data, frame), X[k]
                xk[:3] = M.translation  # = Arm._task_coordinates, without its temporaries
                xk[3:] = log3(M.rotation)
                return xk

        else:  # some orientation rows or non-contiguous rows: x from the same placement
            self.x = X = np.zeros((n, m))
            coordinates = arm._task_coordinates  # translation and log₃(R) rows of a pose

            def measure(q: np.ndarray, k: int) -> np.ndarray:
                j = k - self.start
                if j == size:
                    self._reduce(k)
                    self.start, j = k, 0
                self.frame_jacobian = rows_of[j] = jacobian(model, data, q, frame, lwa)
                xk = X[k]
                xk[:] = coordinates(place(model, data, frame))
                return xk

        self.measure = measure

    def _reduce(self, end: int) -> None:
        start = self.start
        Js = self.frame_jacobians[: end - start][:, self.index]
        if self.square:
            self.det_j[start:end] = np.linalg.det(Js)
        if self.wide:  # rank J <= nv < m: det(J Jᵀ) = 0 exactly (its LU would give rounding)
            self.manipulability[start:end] = 0.0
            small = Js.transpose(0, 2, 1) @ Js
        else:
            small = Js @ Js.transpose(0, 2, 1)
            gram = np.linalg.det(small)
            self.manipulability[start:end] = np.sqrt(np.maximum(gram, 0.0))
        lam = np.linalg.eigvalsh(small)
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.sqrt(lam[:, -1] / np.maximum(lam[:, 0], 0.0))
        self.condition[start:end] = np.where(np.isfinite(kappa), kappa, np.inf)

    def finish(self, n: int) -> None:
        """Compute the measures of the samples ``start … n-1`` (the last block)."""
        if n > self.start:
            self._reduce(n)


__all__: list[str] = []  # private to the simulation (and the Recorder)
