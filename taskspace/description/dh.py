"""Denavit–Hartenberg tables: by hand, from a serial URDF arm, and back to an Arm / URDF.

Two conventions, named by ``convention``:

* ``"standard"`` (Denavit & Hartenberg; Spong, Siciliano): frame i sits on the
  axis of joint i + 1 and

  .. math:: {}^{i-1}T_i = R_z(θ_i + q_i)\\,T_z(d_i)\\,T_x(a_i)\\,R_x(α_i);

* ``"modified"`` (Craig): frame i sits on the axis of joint i, row i holds
  (a_{i−1}, α_{i−1}, d_i, θ_i) and

  .. math:: {}^{i-1}T_i = R_x(α_{i-1})\\,T_x(a_{i-1})\\,R_z(θ_i + q_i)\\,T_z(d_i).

For a prismatic joint q_i adds to d_i instead of θ_i. The forward kinematics
is T(q) = base · ⁰T₁(q₁) ⋯ ⁿ⁻¹Tₙ(qₙ) · tool, the paper's eq. (1); ``base``
and ``tool`` are the fixed transforms needed to match an arbitrary URDF.

Plain D-H parameters are ill-conditioned for nearly parallel consecutive axes (a
0.1° tilt moves the common normal by metres). Hayati's modification adds a
rotation β about the intermediate y axis, right after R_x(α), and holds the
offset d that the tilt would blow up at zero:

.. math:: {}^{i-1}T_i = R_z(θ_i + q_i)\\,T_z(d_i)\\,T_x(a_i)\\,R_x(α_i)\\,R_y(β_i) \\quad
          \text{(standard)}, \\qquad
          R_x(α_{i-1})\\,T_x(a_{i-1})\\,R_y(β_{i-1})\\,R_z(θ_i + q_i)\\,T_z(d_i)
          \\quad\text{(modified)}.

β = 0 (the default) is plain D-H. :meth:`DH.from_arm` uses β for axes within
``parallel_tol`` of parallel (see :mod:`.dh_frames`), and
:func:`taskspace.identify.dh` fits it there.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, ParameterError
from . import dh_arm
from .dh_frames import rot as _rot
from .dh_frames import trans as _trans

if TYPE_CHECKING:
    from ..arm import Arm

CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "continuous", "prismatic")
PARALLEL_TOL = 0.1
"""[rad] consecutive axes closer than this to parallel get Hayati's β instead of d."""


class DH:
    """A Denavit–Hartenberg table (a, α, d, θ offset per joint).

    Parameters
    ----------
    a :
        Link lengths [m], shape (n,) (a_i standard; a_{i−1} modified).
    alpha :
        Link twists [rad], shape (n,).
    d :
        Link offsets [m], shape (n,).
    theta :
        Joint angle offsets [rad], shape (n,) (default 0): θ_i + q_i is the D-H angle.
    beta :
        Hayati's twists about y [rad], shape (n,) (default 0: plain D-H), for rows
        whose consecutive axes are nearly parallel (module docstring).
    joint_types :
        ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint, or one
        string for all (default revolute).
    convention :
        ``"standard"`` or ``"modified"`` (see module docstring).
    base, tool :
        4 × 4 homogeneous transforms world → frame 0 and frame n → end effector.
    joint_names, ee :
        Names used by :meth:`to_arm` (defaults ``joint1 …``, ``"tool"``).
    inertias :
        Optional spatial inertias (:class:`pinocchio.Inertia`), one per link,
        expressed in the frame of joint i as :meth:`to_arm` builds it. Default:
        1 kg, isotropic 1e-3 kg·m², at the middle of the link.
    lower, upper :
        Joint position limits [rad or m] (default ±2π, ±1 m for prismatic).
    """

    def __init__(
        self,
        a: ArrayLike,
        alpha: ArrayLike,
        d: ArrayLike,
        theta: ArrayLike | None = None,
        beta: ArrayLike | None = None,
        *,
        joint_types: str | Sequence[str] = "revolute",
        convention: str = "standard",
        base: ArrayLike | None = None,
        tool: ArrayLike | None = None,
        joint_names: Sequence[str] | None = None,
        ee: str = "tool",
        inertias: Sequence[pin.Inertia] | None = None,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        effort: ArrayLike | None = None,
        velocity: ArrayLike | None = None,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        name: str = "dh_arm",
    ) -> None:
        self.a = as_vector("a", a)
        n = self.a.size
        if n == 0:
            raise DimensionError("a D-H table needs at least one joint, got an empty a")
        self.alpha = as_vector("alpha", alpha, n)
        self.d = as_vector("d", d, n)
        self.theta = np.zeros(n) if theta is None else as_vector("theta", theta, n)
        self.beta = np.zeros(n) if beta is None else as_vector("beta", beta, n)
        self.source: Arm | None = None  # the arm of from_arm (to_urdf writes into its URDF)
        self.source_offsets: list[np.ndarray] = []  # ᴰᴴF_j⁻¹ F_j: source joint frames in D-H
        types = [joint_types] * n if isinstance(joint_types, str) else list(joint_types)
        if len(types) != n or any(t not in JOINT_TYPES for t in types):
            raise ParameterError(
                f"joint_types must be one of {JOINT_TYPES} (or a list of {n} of them), got "
                f"{joint_types!r}"
            )
        self.joint_types = tuple(types)
        if convention not in CONVENTIONS:
            raise ParameterError(f"convention must be 'standard' or 'modified', got {convention!r}")
        self.convention = convention
        self.base = np.eye(4) if base is None else as_matrix("base", base, 4, 4)
        self.tool = np.eye(4) if tool is None else as_matrix("tool", tool, 4, 4)
        self.joint_names = tuple(joint_names or [f"joint{i + 1}" for i in range(n)])
        if len(self.joint_names) != n:
            raise DimensionError(f"expected {n} joint_names, got {len(self.joint_names)}")
        self.ee = ee
        self.name = name
        if inertias is not None and len(inertias) != n:
            raise DimensionError(f"expected {n} inertias, got {len(inertias)}")
        self.inertias = None if inertias is None else [pin.Inertia(i) for i in inertias]
        span = np.where(np.array(self.joint_types) == "prismatic", 1.0, 2 * np.pi)
        self.lower = -span if lower is None else as_vector("lower", lower, n)
        self.upper = span if upper is None else as_vector("upper", upper, n)
        self.effort = np.full(n, 1000.0) if effort is None else as_vector("effort", effort, n)
        self.velocity = np.full(n, 20.0) if velocity is None else as_vector("velocity", velocity, n)
        self.gravity = as_vector("gravity", gravity, 3)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.a.size)

    @classmethod
    def planar(cls, lengths: ArrayLike, base: ArrayLike | None = None, **kwargs: Any) -> DH:
        """A planar revolute chain in the x-y plane (axes along z): a_i = L_i, α = d = θ = 0.

        ``DH.planar([l1, l2])`` is the paper's two-link arm, eq. (6).
        """
        L = as_vector("lengths", lengths)
        z = np.zeros(L.size)
        return cls(L, z, z, z, base=base, **kwargs)

    def table(self) -> np.ndarray:
        """The table as an (n, 4) array of rows [a, α, d, θ] (see ``beta`` for Hayati's β)."""
        return np.column_stack([self.a, self.alpha, self.d, self.theta])

    def __repr__(self) -> str:
        rows = "\n".join(
            f"  {nm:>20s} {t[0]:>4s}  a={a: .6g}  alpha={al: .6g}  d={d: .6g}  theta={th: .6g}"
            + (f"  beta={be: .6g}" if be != 0.0 else "")
            for nm, t, (a, al, d, th), be in zip(
                self.joint_names, self.joint_types, self.table(), self.beta, strict=True
            )
        )
        return f"DH({self.convention}, n={self.n})\n{rows}"

    def replace(self, **rows: ArrayLike) -> DH:
        """A copy with some of ``a, alpha, d, theta, beta, base, tool`` replaced.

        Everything else (names, types, limits, inertias, source) is carried over.
        """
        new = copy.copy(self)
        for key, value in rows.items():
            if key not in ("a", "alpha", "d", "theta", "beta", "base", "tool"):
                raise ParameterError(f"DH.replace: unknown row or transform {key!r}")
            shape = (4, 4) if key in ("base", "tool") else (self.n,)
            arr = np.array(value, dtype=float)
            if arr.shape != shape or not np.isfinite(arr).all():
                raise DimensionError(f"DH.replace: {key} must be finite of shape {shape}")
            setattr(new, key, arr)
        return new

    # ----------------------------------------------------------- kinematics
    def _split(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """A_i, B_i with ⁱ⁻¹T_i(q) = A_i · X_i(q) · B_i, X = R_z(q) or T_z(q)."""
        prismatic = self.joint_types[i] == "prismatic"
        a, al, d, th, be = self.a[i], self.alpha[i], self.d[i], self.theta[i], self.beta[i]
        if self.convention == "standard":
            pre, post = np.eye(4), _trans(0, a) @ _rot(0, al) @ _rot(1, be)
        else:
            pre, post = _rot(0, al) @ _trans(0, a) @ _rot(1, be), np.eye(4)
        A = pre @ _rot(2, th)
        if prismatic:
            return A @ _trans(2, d), post
        return A, _trans(2, d) @ post

    def link_transform(self, i: int, qi: float) -> np.ndarray:
        """ⁱ⁻¹T_i(q_i) (4 × 4) of joint i (0-based index)."""
        A, B = self._split(i)
        X = _trans(2, qi) if self.joint_types[i] == "prismatic" else _rot(2, qi)
        return A @ X @ B

    def forward_kinematics(self, q: ArrayLike) -> np.ndarray:
        """End-effector pose T(q) = base · Π ⁱ⁻¹T_i(q_i) · tool (4 × 4), eq. (1).

        ``q`` holds one joint variable per joint [rad or m] (for continuous
        joints the angle, not Pinocchio's (cos, sin) pair).
        """
        q = as_vector("q", q, self.n)
        T = self.base.copy()
        for i in range(self.n):
            T = T @ self.link_transform(i, q[i])
        return T @ self.tool

    # ------------------------------------------------------------ to / from Arm
    def to_model(self) -> tuple[pin.Model, int]:
        """The Pinocchio model of the table and the id of its end-effector frame.

        Joint i is placed at ``B_{i-1} · A_i`` of :meth:`_split` (``B_0`` = base), moves
        about (or along) its z axis and carries ``inertias[i]`` (default: 1 kg,
        isotropic 1e-3 kg·m², at the middle of the link); the end effector is
        ``B_n · tool``.
        """
        return dh_arm.to_model(self)

    def to_arm(
        self,
        task: str | Sequence[int] = "position",
        gravity: ArrayLike | None = None,
        name: str | None = None,
    ) -> Arm:
        """An :class:`~taskspace.Arm` with the same forward kinematics, end effector ``self.ee``.

        Joint i's frame is the D-H frame i − 1 turned by θ_i + q_i (standard) or
        the D-H frame i (modified); its axis is z. Joint variables are the q of
        :meth:`forward_kinematics`.
        """
        return dh_arm.to_arm(self, task, gravity, name)

    def to_urdf(self, path: str | Path) -> Path:
        """Write the table as a URDF file; returns the path.

        A table from :meth:`from_arm` (or fitted from one) is written into the
        source arm's URDF (meshes, materials, names, limits kept; see
        :meth:`taskspace.Arm.to_urdf`) with the joint origins of :meth:`source_arm`;
        other tables are generated from :meth:`to_arm`.
        """
        if self.source is not None and self.source.source_urdf is not None:
            return self.source_arm().to_urdf(path)
        return self.to_arm().to_urdf(path)

    def joint_frames(self, q: ArrayLike | None = None) -> list[np.ndarray]:
        """World poses (4 × 4) of the frames of :meth:`to_arm`'s joints at ``q`` (default 0).

        Element i is joint i's frame after its motion (at q = 0: the frame it turns
        or slides in); the last element is the end effector, n + 1 elements in all.
        """
        q = np.zeros(self.n) if q is None else as_vector("q", q, self.n)
        T, out = self.base.copy(), []
        for i in range(self.n):
            A, B = self._split(i)
            prismatic = self.joint_types[i] == "prismatic"
            T = T @ A @ (_trans(2, q[i]) if prismatic else _rot(2, q[i]))
            out.append(T.copy())
            T = T @ B
        out.append(T @ self.tool)
        return out

    def source_arm(self) -> Arm:
        """The source arm of :meth:`from_arm` with this table's kinematics, in its own frames.

        Joint j's frame in the source is the D-H joint frame times the constant
        offset K_j = ᴰᴴF_j⁻¹ F_j recorded by :meth:`from_arm` (K_j maps the joint
        axis onto z, so it commutes with the joint motion); its placement is
        F'_{j−1}⁻¹ F'_j at q = 0, and the end effector's F'_n⁻¹ T_ee.
        """
        return dh_arm.source_arm(self)

    @classmethod
    def from_arm(
        cls, arm: Arm, convention: str = "standard", parallel_tol: float = PARALLEL_TOL
    ) -> DH:
        """Extract the D-H table of a serial arm with identical forward kinematics.

        The joint axes at q = neutral are read from Pinocchio's joint Jacobian;
        consecutive axes define the common normals (x axes); axes within
        ``parallel_tol`` [rad] of parallel get Hayati's β with d = 0 (exactly
        parallel ones: β = 0, the normal through the previous origin), see
        :mod:`.dh_frames`; ``base`` and ``tool`` absorb what the table cannot
        express. Joint variables are unchanged (q_DH = q_arm), limits and
        inertias (re-expressed in the new joint frames) are carried over, so
        dynamics match as well; the arm is kept as ``source`` for :meth:`to_urdf`.

        Raises
        ------
        ParameterError
            If the arm is not a serial chain of 1-DOF revolute / prismatic joints
            ending at the end effector.
        """
        if convention not in CONVENTIONS:
            raise ParameterError(f"convention must be 'standard' or 'modified', got {convention!r}")
        return dh_arm.from_arm(cls, arm, convention, parallel_tol)
