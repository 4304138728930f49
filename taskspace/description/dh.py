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

D-H parameters are ill-conditioned for (nearly) parallel consecutive axes (a
0.1° tilt moves the common normal by metres): identify joint placements with
:func:`taskspace.identify.kinematics` and convert, rather than identify D-H.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._validation import as_matrix, as_vector
from ..errors import DimensionError, ParameterError

if TYPE_CHECKING:
    from ..arm import Arm

CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "continuous", "prismatic")
_TOL = 1e-12


def _rot(axis: int, angle: float) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def _trans(axis: int, dist: float) -> np.ndarray:
    T = np.eye(4)
    T[axis, 3] = dist
    return T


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
        a: Any,
        alpha: Any,
        d: Any,
        theta: Any = None,
        *,
        joint_types: str | Sequence[str] = "revolute",
        convention: str = "standard",
        base: Any = None,
        tool: Any = None,
        joint_names: Sequence[str] | None = None,
        ee: str = "tool",
        inertias: Sequence[pin.Inertia] | None = None,
        lower: Any = None,
        upper: Any = None,
        effort: Any = None,
        velocity: Any = None,
        gravity: Any = (0.0, 0.0, -9.81),
        name: str = "dh_arm",
    ) -> None:
        self.a = as_vector("a", a)
        n = self.a.size
        if n == 0:
            raise DimensionError("a D-H table needs at least one joint, got an empty a")
        self.alpha = as_vector("alpha", alpha, n)
        self.d = as_vector("d", d, n)
        self.theta = np.zeros(n) if theta is None else as_vector("theta", theta, n)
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
    def planar(cls, lengths: Any, base: Any = None, **kwargs: Any) -> DH:
        """A planar revolute chain in the x-y plane (axes along z): a_i = L_i, α = d = θ = 0.

        ``DH.planar([l1, l2])`` is the paper's two-link arm, eq. (6).
        """
        L = as_vector("lengths", lengths)
        z = np.zeros(L.size)
        return cls(L, z, z, z, base=base, **kwargs)

    def table(self) -> np.ndarray:
        """The table as an (n, 4) array of rows [a, α, d, θ]."""
        return np.column_stack([self.a, self.alpha, self.d, self.theta])

    def __repr__(self) -> str:
        rows = "\n".join(
            f"  {nm:>20s} {t[0]:>4s}  a={a: .6g}  alpha={al: .6g}  d={d: .6g}  theta={th: .6g}"
            for nm, t, (a, al, d, th) in zip(
                self.joint_names, self.joint_types, self.table(), strict=True
            )
        )
        return f"DH({self.convention}, n={self.n})\n{rows}"

    # ----------------------------------------------------------- kinematics
    def _split(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """A_i, B_i with ⁱ⁻¹T_i(q) = A_i · X_i(q) · B_i, X = R_z(q) or T_z(q)."""
        prismatic = self.joint_types[i] == "prismatic"
        a, al, d, th = self.a[i], self.alpha[i], self.d[i], self.theta[i]
        if self.convention == "standard":
            pre, post = np.eye(4), _trans(0, a) @ _rot(0, al)
        else:
            pre, post = _rot(0, al) @ _trans(0, a), np.eye(4)
        A = pre @ _rot(2, th)
        if prismatic:
            return A @ _trans(2, d), post
        return A, _trans(2, d) @ post

    def link_transform(self, i: int, qi: float) -> np.ndarray:
        """ⁱ⁻¹T_i(q_i) (4 × 4) of joint i (0-based index)."""
        A, B = self._split(i)
        X = _trans(2, qi) if self.joint_types[i] == "prismatic" else _rot(2, qi)
        return A @ X @ B

    def forward_kinematics(self, q: Any) -> np.ndarray:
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
        """The Pinocchio model of the table and the id of its end-effector frame."""
        model = pin.Model()
        model.name = self.name
        model.gravity.linear = self.gravity
        parent_frame = 0
        prev_B = self.base
        jid = 0
        for i in range(self.n):
            A, B = self._split(i)
            jtype = self.joint_types[i]
            joint = {
                "revolute": pin.JointModelRZ,
                "continuous": pin.JointModelRUBZ,
                "prismatic": pin.JointModelPZ,
            }[jtype]()
            nq = 2 if jtype == "continuous" else 1
            lo = np.full(nq, -1.01) if nq == 2 else self.lower[i : i + 1]
            hi = np.full(nq, 1.01) if nq == 2 else self.upper[i : i + 1]
            jid = model.addJoint(
                jid,
                joint,
                pin.SE3(prev_B @ A),
                self.joint_names[i],
                self.effort[i : i + 1],
                self.velocity[i : i + 1],
                lo,
                hi,
            )
            inertia = self.inertias[i] if self.inertias is not None else self._default_inertia(B)
            model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
            parent_frame = model.addBodyFrame(f"link{i + 1}", jid, pin.SE3.Identity(), parent_frame)
            prev_B = B
        ee_id = model.addFrame(
            pin.Frame(self.ee, jid, parent_frame, pin.SE3(prev_B @ self.tool), pin.OP_FRAME)
        )
        return model, ee_id

    @staticmethod
    def _default_inertia(B: np.ndarray) -> pin.Inertia:
        return pin.Inertia(1.0, B[:3, 3] / 2.0, np.eye(3) * 1e-3)

    def to_arm(
        self, task: str | Sequence[int] = "position", gravity: Any = None, name: str | None = None
    ) -> Arm:
        """An :class:`~taskspace.Arm` with the same forward kinematics, end effector ``self.ee``.

        Joint i's frame is the D-H frame i − 1 turned by θ_i + q_i (standard) or
        the D-H frame i (modified); its axis is z. Joint variables are the q of
        :meth:`forward_kinematics`.
        """
        from ..arm import Arm

        model, _ = self.to_model()
        if gravity is not None:
            model.gravity.linear = as_vector("gravity", gravity, 3)
        return Arm(model, self.ee, task, name=name or self.name)

    def to_urdf(self, path: str | Path) -> Path:
        """Write the arm of :meth:`to_arm` as a URDF file; returns the path."""
        return self.to_arm().to_urdf(path)

    @classmethod
    def from_arm(cls, arm: Arm, convention: str = "standard") -> DH:
        """Extract the D-H table of a serial arm with identical forward kinematics.

        The joint axes at q = neutral are read from Pinocchio's joint Jacobian;
        consecutive axes define the common normals (x axes); parallel axes take
        the normal through the previous origin (d = 0); ``base`` and ``tool``
        absorb what the table cannot express. Joint variables are unchanged
        (q_DH = q_arm), limits and inertias (re-expressed in the new joint
        frames) are carried over, so dynamics match as well.

        Raises
        ------
        ParameterError
            If the arm is not a serial chain of 1-DOF revolute / prismatic joints
            ending at the end effector.
        """
        if convention not in CONVENTIONS:
            raise ParameterError(f"convention must be 'standard' or 'modified', got {convention!r}")
        model = arm.model
        n = model.njoints - 1
        types = [_joint_type(model, j) for j in range(1, n + 1)]
        if any(model.parents[j] != j - 1 for j in range(1, n + 1)) or (
            model.frames[arm.ee_id].parentJoint != n
        ):
            raise ParameterError(
                f"DH.from_arm: {arm.name!r} is not a serial chain ending at {arm.ee!r} "
                f"(joint parents {list(model.parents)[1:]}); D-H tables describe serial chains"
            )
        data = model.createData()
        q0 = pin.neutral(model)
        pin.computeJointJacobians(model, data, q0)
        pin.updateFramePlacements(model, data)
        J = pin.getJointJacobian(model, data, n, pin.WORLD)
        points, axes = [], []
        for j in range(1, n + 1):
            col = J[:, model.joints[j].idx_v]
            axis = col[:3] if types[j - 1] == "prismatic" else col[3:]
            axes.append(axis / np.linalg.norm(axis))
            points.append(data.oMi[j].translation.copy())
        ee = data.oMf[arm.ee_id].homogeneous.copy()
        frames = _frames(points, axes, ee[:3, 3], convention)
        params = np.array(
            [_decompose(np.linalg.solve(frames[i], frames[i + 1]), convention) for i in range(n)]
        )
        dh = cls(
            params[:, 0],
            params[:, 1],
            params[:, 2],
            params[:, 3],
            joint_types=types,
            convention=convention,
            base=frames[0],
            tool=np.linalg.solve(frames[n], ee),
            joint_names=[model.names[j] for j in range(1, n + 1)],
            ee=arm.ee,
            lower=[model.lowerPositionLimit[model.joints[j].idx_q] for j in range(1, n + 1)],
            upper=[model.upperPositionLimit[model.joints[j].idx_q] for j in range(1, n + 1)],
            effort=model.effortLimit.copy(),
            velocity=model.velocityLimit.copy(),
            gravity=model.gravity.linear.copy(),
            name=arm.name,
        )
        new_model, _ = dh.to_model()
        new_data = new_model.createData()
        pin.forwardKinematics(new_model, new_data, q0)
        dh.inertias = [
            (new_data.oMi[j].inverse() * data.oMi[j]).act(model.inertias[j])
            for j in range(1, n + 1)
        ]
        return dh


def _joint_type(model: pin.Model, j: int) -> str:
    short = model.joints[j].shortname()
    if model.joints[j].nv == 1:
        if short.startswith("JointModelRUB") or short == "JointModelRevoluteUnboundedUnaligned":
            return "continuous"
        if short.startswith("JointModelR"):
            return "revolute"
        if short.startswith("JointModelP"):
            return "prismatic"
    raise ParameterError(
        f"DH.from_arm: joint {model.names[j]!r} is a {short}; D-H tables need 1-DOF revolute, "
        "continuous or prismatic joints"
    )


def _frame(origin: np.ndarray, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 0], T[:3, 2] = x, z
    T[:3, 1] = np.cross(z, x)
    T[:3, 3] = origin
    return T


def _perpendicular(z: np.ndarray, hint: np.ndarray) -> np.ndarray:
    for h in (hint, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        x = h - (h @ z) * z
        if np.linalg.norm(x) > 1e-6:
            return x / np.linalg.norm(x)
    raise AssertionError("unreachable")


def _common_normal(
    p: np.ndarray, u: np.ndarray, r: np.ndarray, v: np.ndarray, ref: np.ndarray, x_prev: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feet A (on line p + s u), B (on r + t v) and direction x of the common normal."""
    c = np.cross(u, v)
    if np.linalg.norm(c) > _TOL:
        w = p - r
        b, dd, e = u @ v, u @ w, v @ w
        den = 1.0 - b * b
        A = p + (b * e - dd) / den * u
        B = r + (e - b * dd) / den * v
        gap = B - A
        x = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > _TOL else c / np.linalg.norm(c)
        return A, B, x
    A = p + ((ref - p) @ u) * u  # parallel: the normal through the previous origin (d = 0)
    gap = (r - A) - ((r - A) @ v) * v
    if np.linalg.norm(gap) > _TOL:
        return A, A + gap, gap / np.linalg.norm(gap)
    return A, A, x_prev  # coincident axes


def _frames(
    points: list[np.ndarray], axes: list[np.ndarray], p_ee: np.ndarray, convention: str
) -> list[np.ndarray]:
    """World poses (at q = neutral) of the D-H frames 0 … n."""
    n = len(axes)
    z1 = axes[0]
    B_prev = points[0] + ((np.zeros(3) - points[0]) @ z1) * z1  # foot of the world origin on axis 1
    x_prev = _perpendicular(z1, np.array([1.0, 0.0, 0.0]))
    frames = [_frame(B_prev, z1, x_prev)]
    for k in range(n - 1):
        A, B, x = _common_normal(points[k], axes[k], points[k + 1], axes[k + 1], B_prev, x_prev)
        if convention == "standard":
            frames.append(_frame(B, axes[k + 1], x))
        else:
            frames.append(_frame(A, axes[k], x))
        B_prev, x_prev = B, x
    z = axes[-1]
    if convention == "standard":
        origin = B_prev + ((p_ee - B_prev) @ z) * z
    else:
        origin = points[-1] + ((p_ee - points[-1]) @ z) * z
    radial = p_ee - origin
    x = radial / np.linalg.norm(radial) if np.linalg.norm(radial) > 1e-9 else x_prev
    if convention == "standard":
        frames.append(_frame(p_ee if np.linalg.norm(radial) > 1e-9 else origin, z, x))
    else:
        frames.append(_frame(origin, z, x_prev))
    return frames


def _wrap(angle: float) -> float:
    """Angle in (−π, π], with −π (and rounding around it) mapped to π; −0 to 0."""
    a = float(np.arctan2(np.sin(angle), np.cos(angle)))
    return np.pi if a <= -np.pi + 1e-12 else a + 0.0


def _decompose(T: np.ndarray, convention: str) -> tuple[float, float, float, float]:
    """(a, α, d, θ) of a relative frame transform that has D-H form (checked)."""
    R, p = T[:3, :3], T[:3, 3]
    if convention == "standard":
        th = np.arctan2(R[1, 0], R[0, 0])
        al = np.arctan2(R[2, 1], R[2, 2])
        d = p[2]
        a = p[0] * np.cos(th) + p[1] * np.sin(th)
        th, al = _wrap(th), _wrap(al)
        rebuilt = _rot(2, th) @ _trans(2, d) @ _trans(0, a) @ _rot(0, al)
    else:
        al = np.arctan2(-R[1, 2], R[2, 2])
        th = np.arctan2(-R[0, 1], R[0, 0])
        a = p[0]
        d = -p[1] * np.sin(al) + p[2] * np.cos(al)
        th, al = _wrap(th), _wrap(al)
        rebuilt = _rot(0, al) @ _trans(0, a) @ _rot(2, th) @ _trans(2, d)
    err = np.abs(rebuilt - T).max()
    if err > 1e-9 * max(1.0, np.abs(p).max()):
        raise ParameterError(
            f"DH.from_arm: internal frame construction is not in D-H form (error {err:.3g}); "
            "please report this arm"
        )
    return float(a), float(al), float(d), float(th)
