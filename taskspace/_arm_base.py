"""The arm's state: Pinocchio model and data, end-effector frame, task, configuration helpers.

:class:`ArmBase` holds what every other part of :class:`~taskspace.arm.Arm` reads (the
model, the Pinocchio data buffer, the end-effector frame id and the :class:`TaskRows`),
checks joint vectors, and moves on the configuration manifold (``pin.integrate`` /
``pin.difference``). Kinematics, dynamics and the modified copies are built on it in
:mod:`taskspace._arm_kinematics`, :mod:`taskspace._arm_dynamics` and
:mod:`taskspace._arm_variants`; the loaders are on :class:`~taskspace.arm.Arm` itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import joints as _joints
from ._validation import as_vector
from .description.reduce import resolve_frame
from .tasks import TaskRows, task_rows

_F64 = np.dtype(np.float64)


class ArmBase:
    """Model, data, end-effector frame and task of an arm; joint-vector checks.

    Parameters
    ----------
    model :
        The Pinocchio model (fixed base). Joints that do not move the end
        effector should already be locked (the loaders do it).
    ee :
        Name of the end-effector frame (a link name, or any frame name).
    task :
        ``"xy"``, ``"position"``, ``"pose"`` or a sequence of row indices into the
        6-row frame Jacobian (see :mod:`taskspace.tasks`).
    name :
        A label for messages, plots and files.
    source_urdf :
        The URDF text the model came from (for the viewer and ``to_urdf``).
    package_dirs :
        Folders against which ``package://`` mesh paths resolve.
    source_model :
        The model as loaded from ``source_urdf`` (before any change).
    """

    def __init__(
        self,
        model: pin.Model,
        ee: str | None = None,
        task: str | Sequence[int] = "position",
        *,
        name: str | None = None,
        source_urdf: str | None = None,
        package_dirs: Sequence[str] = (),
        source_model: pin.Model | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.ee_id = resolve_frame(model, ee)
        self.ee = model.frames[self.ee_id].name
        self.task = task
        self.rows = TaskRows(task_rows(task))
        self.task_rows = self.rows.rows
        self.task_dim = self.rows.size
        self.name = name or model.name or "arm"
        self.source_urdf = source_urdf
        self.source_model = source_model
        self.package_dirs = list(package_dirs)
        self._nq, self._nv = model.nq, model.nv
        # Pinocchio returns a one-column (nv = 1) frame Jacobian as a (6,) vector; indexing
        # it with (rows, None) gives the (task_dim, 1) task Jacobian, as rows does for nv > 1
        self.jacobian_index: slice | np.ndarray | tuple[slice | np.ndarray, None] = (
            self.rows.index if model.nv != 1 else (self.rows.index, None)
        )

    # --------------------------------------------------------------- properties
    @property
    def nq(self) -> int:
        """Dimension of the configuration vector q."""
        return self._nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (dimension of q̇ and τ)."""
        return self._nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints, in the order of q̇ (mimic joints, which have no q̇ of their
        own, are not listed)."""
        return [
            n for n, j in zip(self.model.names[1:], self.model.joints[1:], strict=True) if j.nv > 0
        ]

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity [m/s²] in the world frame."""
        return np.array(self.model.gravity.linear)

    def __repr__(self) -> str:
        task = self.task if isinstance(self.task, str) else list(self.task_rows)
        return f"Arm({self.name!r}, nq={self.nq}, nv={self.nv}, ee={self.ee!r}, task={task!r})"

    # --------------------------------------------------------------- validation
    def check_q(self, q: ArrayLike) -> np.ndarray:
        """Return q as a finite float vector of length nq (DimensionError / NonFiniteError).

        The fast path (a float64 vector of the right shape whose sum is finite)
        costs ~0.2 µs; anything else goes through the full check.
        """
        if (
            type(q) is np.ndarray
            and q.dtype is _F64
            and q.shape == (self._nq,)
            and math.isfinite(sum(q.tolist()))
        ):
            return q
        return as_vector("q", q, self._nq)

    def check_v(self, v: ArrayLike, name: str = "v") -> np.ndarray:
        """Return a velocity-sized vector (length nv) as finite floats."""
        if (
            type(v) is np.ndarray
            and v.dtype is _F64
            and v.shape == (self._nv,)
            and math.isfinite(sum(v.tolist()))
        ):
            return v
        return as_vector(name, v, self._nv)

    # ------------------------------------------------------ configuration space
    def neutral(self) -> np.ndarray:
        """The neutral configuration (all joint angles zero)."""
        return pin.neutral(self.model)

    def random_configuration(self, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits (±π where limits are empty)."""
        rng = np.random.default_rng(rng)
        lo = np.clip(self.model.lowerPositionLimit, -np.pi, np.pi)
        hi = np.clip(self.model.upperPositionLimit, -np.pi, np.pi)
        empty = lo >= hi  # no usable range in the URDF (e.g. lower = upper = 0)
        lo[empty], hi[empty] = -np.pi, np.pi
        q = self.neutral()
        for j in self.model.joints[1:]:
            if j.nq == j.nv:
                sl = slice(j.idx_q, j.idx_q + j.nq)
                q[sl] = rng.uniform(lo[sl], hi[sl])
            else:  # continuous joint: (cos θ, sin θ)
                theta = rng.uniform(-np.pi, np.pi)
                q[j.idx_q : j.idx_q + 2] = (math.cos(theta), math.sin(theta))
        return q

    def angles(self, q: ArrayLike) -> np.ndarray:
        """Joint angles θ (nv,) [rad; m for prismatic] of q: ``q ⊖ neutral``.

        A continuous joint's ``(cos θ, sin θ)`` becomes ``θ ∈ (−π, π]``; the order is that
        of :attr:`joint_names` (:mod:`taskspace.joints`).
        """
        return _joints.angles(self.model, q)

    def q_from_angles(self, theta: ArrayLike) -> np.ndarray:
        """Configuration q (nq,) from joint angles θ (nv,): ``neutral ⊕ θ``.

        The inverse of :meth:`angles` (continuous joints: ``(cos θ, sin θ)``).
        """
        return _joints.q_from_angles(self.model, theta)

    def integrate(self, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
        """q ⊕ dq on the configuration manifold (``pin.integrate``)."""
        return pin.integrate(self.model, self.check_q(q), self.check_v(dq, "dq"))

    def difference(self, q0: ArrayLike, q1: ArrayLike) -> np.ndarray:
        """dq such that q0 ⊕ dq = q1 (``pin.difference``)."""
        return pin.difference(self.model, self.check_q(q0), self.check_q(q1))


__all__ = ["ArmBase"]
