"""The arm: a serial chain loaded from URDF, with Pinocchio kinematics and dynamics.

An :class:`Arm` couples a Pinocchio model with an end-effector frame and a task
(the rows of the frame Jacobian being controlled). Every quantity is computed by
Pinocchio: forward kinematics, the frame Jacobian (eq. 2-5 of the paper) expressed
``LOCAL_WORLD_ALIGNED`` (origin at the end effector, axes of the world frame),
RNEA, CRBA, ABA and the gravity term g(q).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from . import joints as _joints
from ._numerics import finite_result
from ._validation import as_matrix, as_vector
from .description.checks import check_moving_mass
from .description.examples import EXAMPLES, example_urdf
from .description.link_errors import perturb_placements
from .description.load import default_package_dirs, load_urdf, reduce_model, resolve_frame
from .description.mjcf import load_mjcf, looks_like_xacro, xacro_source
from .description.two_link import GRAVITY as TWO_LINK_GRAVITY
from .description.two_link import two_link_urdf
from .errors import DimensionError, ParameterError, UrdfError
from .joint_physics import dynamics_functions
from .tasks import TASKS, TaskRows, task_rows

_LWA = pin.LOCAL_WORLD_ALIGNED
_F64 = np.dtype(np.float64)


class Arm:
    """A serial robot arm with an end-effector frame and a task.

    Parameters
    ----------
    model :
        The Pinocchio model (fixed base). Joints that do not move the end
        effector should already be locked (the loaders do it).
    ee :
        Name of the end-effector frame (a link name, or any frame name).
    task :
        ``"xy"`` (rows x, y), ``"position"`` (x, y, z), ``"pose"`` (position and
        orientation) or a sequence of row indices into the 6-row frame Jacobian
        [linear; angular] expressed ``LOCAL_WORLD_ALIGNED``.
    name :
        A label for messages, plots and files.
    source_urdf :
        The URDF text the model came from (for the viewer and :meth:`to_urdf`).
    source_model :
        The model as loaded from ``source_urdf`` (before any change): :meth:`to_urdf`
        writes the placement changes since then into the source text.
    package_dirs :
        Folders against which ``package://`` mesh paths resolve.

    Notes
    -----
    Task coordinates (:meth:`task_position`) are the end-effector position p
    [m] and, for angular rows, the rotation vector θ = log₃(R) [rad] of the
    end-effector orientation in the world frame. Task errors must be taken
    with :meth:`task_difference`, whose angular part log₃(R_a R_bᵀ) is the
    world-frame rotation whose rate is the ω of the Jacobian's angular rows.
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

    # ------------------------------------------------------------------ loaders
    @classmethod
    def from_urdf(
        cls,
        path_or_text: str | Path,
        ee: str | None = None,
        task: str | Sequence[int] = "position",
        *,
        gravity: Sequence[float] | None = None,
        lock_joints: Iterable[str] | Mapping[str, float] | None = None,
        package_dirs: Sequence[str] | None = None,
        name: str | None = None,
    ) -> Arm:
        """Load an arm from a URDF file path or URDF text.

        Parameters
        ----------
        path_or_text :
            Path to a ``.urdf`` file, or the URDF XML itself.
        ee :
            End-effector frame. When a link and a joint share the name, the
            link is meant. ``None`` takes the last link of the model.
        task :
            See :class:`Arm`.
        gravity :
            Gravity vector [m/s²] in the world frame. Default: the file's
            ``<gravity xyz=...>`` hint if any, else (0, 0, -9.81).
        lock_joints :
            Joint names to lock at neutral, or a mapping name → locked value.
            Joints that do not move the end effector (fingers, other branches)
            are always locked at neutral.
        package_dirs :
            Folders for ``package://`` paths (default: the file's folder and
            its parents).
        """
        if looks_like_xacro(path_or_text):  # expanded by xacrodoc, or a clear refusal
            if package_dirs is None and not str(path_or_text).lstrip().startswith("<"):
                package_dirs = default_package_dirs(str(path_or_text))
            path_or_text = xacro_source(path_or_text)
        loaded = load_urdf(path_or_text, package_dirs)
        full = loaded.model
        ee_id = resolve_frame(full, ee)
        model = reduce_model(full, ee_id, lock_joints, loaded.unbuilt_mimics, loaded.mimic_error)
        check_moving_mass(model, loaded.source)
        g = gravity if gravity is not None else loaded.gravity
        if g is not None:
            model.gravity.linear = as_vector("gravity", g, 3)
        arm = cls(
            model,
            full.frames[ee_id].name,
            task,
            name=name or full.name,
            source_urdf=loaded.text,
            package_dirs=loaded.package_dirs,
            source_model=model.copy(),
        )
        return arm

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        ee: str | None = None,
        task: str | Sequence[int] = "position",
        *,
        gravity: Sequence[float] | None = None,
        lock_joints: Iterable[str] | Mapping[str, float] | None = None,
        name: str | None = None,
    ) -> Arm:
        """Load an arm from a MuJoCo MJCF file (``pin.buildModelFromMJCF``).

        Bodies, hinge/slide joints with their axes and ranges, inertias, ``armature``,
        ``damping`` and ``frictionloss`` come through Pinocchio's MJCF parser; gravity from
        ``<option gravity>`` (default ``0 0 -9.81``). Every body is a frame named after it
        (``ee=None``: the last one). Geometry, actuators, tendons, equality constraints and
        contacts are not read (:mod:`taskspace.description.mjcf`).

        Raises
        ------
        UrdfError
            If the file is missing, not MJCF, cannot be parsed, has a free or ball joint
            or no movable joint.
        """
        full, file_gravity = load_mjcf(path)
        ee_id = resolve_frame(full, ee)
        model = reduce_model(full, ee_id, lock_joints)
        check_moving_mass(model, str(path))
        g = gravity if gravity is not None else file_gravity
        if g is not None:
            model.gravity.linear = as_vector("gravity", g, 3)
        return cls(
            model,
            full.frames[ee_id].name,
            task,
            name=name or full.name or Path(path).stem,
            source_model=model.copy(),
        )

    @classmethod
    def from_example(
        cls, name: str, ee: str | None = None, task: str | Sequence[int] = "position", **kwargs: Any
    ) -> Arm:
        """Load a robot shipped by example-robot-data by name (see :func:`available_examples`).

        ``ee=None`` takes the robot's default end effector; for the double pendulums, whose
        URDFs end at joint 2's axis, that is a frame ``tip`` added at the end of link 2.
        """
        path, default_ee, package_dirs = example_urdf(name)
        arm = cls.from_urdf(
            path, ee or default_ee, task, package_dirs=package_dirs, name=name.lower(), **kwargs
        )
        tip = EXAMPLES[name.lower()].tip
        if ee is None and tip is not None:  # the URDF has no frame at the tip: add one
            arm = arm.with_tool(tip, name="tip")
        return arm

    @classmethod
    def two_link(
        cls,
        l1: float = 1.0,
        l2: float = 0.5,
        m1: float = 2.0,
        m2: float = 1.0,
        task: str | Sequence[int] = "xy",
    ) -> Arm:
        """The two-link arm of the paper's Fig. 1 (eq. 6): uniform rods in the vertical x-y plane.

        The masses default to the paper's (m₁ = 2 kg, m₂ = 1 kg, l₁ = 1 m), but ``l2``
        defaults to 0.5 m, *not* the paper's: section 6 prints l₂ = 5 m; pass ``l2=5.0``
        for the arm as printed (:mod:`taskspace.studies.paper` runs 5 m as its primary
        case and 0.5 m as a sensitivity run). Gravity acts along -y, in the plane of
        motion; the task "xy" is X1, X2 of eq. (6). See
        :mod:`taskspace.description.two_link` for the mass model.
        """
        text = two_link_urdf(l1, l2, m1, m2)
        return cls.from_urdf(text, "tip", task, gravity=TWO_LINK_GRAVITY, name="two_link")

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
    def check_q(self, q: Any) -> np.ndarray:
        """Return q as a finite float vector of length nq (DimensionError / NonFiniteError).

        The fast path (a float64 vector of the right shape whose sum is finite)
        costs ~0.2 µs; anything else goes through the full check.
        """
        if (
            q.__class__ is np.ndarray
            and q.dtype is _F64
            and q.shape == (self._nq,)
            and math.isfinite(sum(q.tolist()))
        ):
            return q
        return as_vector("q", q, self._nq)

    def check_v(self, v: Any, name: str = "v") -> np.ndarray:
        """Return a velocity-sized vector (length nv) as finite floats."""
        if (
            v.__class__ is np.ndarray
            and v.dtype is _F64
            and v.shape == (self._nv,)
            and math.isfinite(sum(v.tolist()))
        ):
            return v
        return as_vector(name, v, self._nv)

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

    def angles(self, q: Any) -> np.ndarray:
        """Joint angles θ (nv,) [rad; m for prismatic] of q: ``q ⊖ neutral``.

        A continuous joint's ``(cos θ, sin θ)`` becomes ``θ ∈ (−π, π]``; the order is that
        of :attr:`joint_names` (:mod:`taskspace.joints`).
        """
        return _joints.angles(self.model, q)

    def q_from_angles(self, theta: Any) -> np.ndarray:
        """Configuration q (nq,) from joint angles θ (nv,): ``neutral ⊕ θ``.

        The inverse of :meth:`angles` (continuous joints: ``(cos θ, sin θ)``).
        """
        return _joints.q_from_angles(self.model, theta)

    def integrate(self, q: Any, dq: Any) -> np.ndarray:
        """q ⊕ dq on the configuration manifold (``pin.integrate``)."""
        return pin.integrate(self.model, self.check_q(q), self.check_v(dq, "dq"))

    def difference(self, q0: Any, q1: Any) -> np.ndarray:
        """dq such that q0 ⊕ dq = q1 (``pin.difference``)."""
        return pin.difference(self.model, self.check_q(q0), self.check_q(q1))

    # --------------------------------------------------------------- kinematics
    def frame_placement(self, q: Any) -> pin.SE3:
        """World placement of the end-effector frame (eq. 1: T = Fkin(q))."""
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.ee_id).copy()

    def _task_coordinates(self, M: pin.SE3) -> np.ndarray:
        if not self.rows.has_angular:
            return M.translation[self.rows.linear_axes]
        full = np.empty(6)
        full[:3] = M.translation
        full[3:] = pin.log3(M.rotation)
        return full[self.task_rows]

    def task_position(self, q: Any) -> np.ndarray:
        """End-effector task coordinates x(q), shape (task_dim,).

        Position rows are the world position [m] (eq. 6 for the two-link arm);
        angular rows are components of the rotation vector log₃(R) [rad].
        """
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return self._task_coordinates(pin.updateFramePlacement(self.model, self.data, self.ee_id))

    def task_difference(self, xa: Any, xb: Any) -> np.ndarray:
        """Task error xa ⊖ xb, shape (task_dim,).

        Position rows subtract. When all three angular rows are in the task,
        the angular part is log₃(R_a R_bᵀ) with R = exp₃(θ): the world-frame
        rotation from b to a, whose rate is the Jacobian's ω. With only some
        angular rows the components subtract, wrapped to (-π, π] (exact for a
        rotation about one fixed axis, e.g. a planar arm's yaw).
        """
        xa = as_vector("xa", xa, self.task_dim)
        xb = as_vector("xb", xb, self.task_dim)
        e = xa - xb
        if self.rows.angular.size == 3:
            ang = slice(self.task_dim - 3, self.task_dim)
            Ra, Rb = pin.exp3(xa[ang]), pin.exp3(xb[ang])
            e[ang] = pin.log3(Ra @ Rb.T)
        elif self.rows.has_angular:
            ang_idx = self.rows.angular
            e[ang_idx] = (e[ang_idx] + np.pi) % (2 * np.pi) - np.pi
        return e

    def frame_jacobian(self, q: Any) -> np.ndarray:
        """The 6×nv frame Jacobian [J_v; J_ω] (eq. 2-3) in LOCAL_WORLD_ALIGNED."""
        q = self.check_q(q)
        return pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)

    def jacobian(self, q: Any) -> np.ndarray:
        """The task Jacobian: task rows of :meth:`frame_jacobian`, shape (task_dim, nv).

        ẋ = J q̇ (eq. 8); for the two-link arm it is eq. (7).
        """
        q = self.check_q(q)
        return pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)[self.rows.index]

    def task_position_and_jacobian(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """x(q) and J(q) from one kinematic pass (the controllers' fast path)."""
        q = self.check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, _LWA)[self.rows.index]
        return self._task_coordinates(self.data.oMf[self.ee_id]), J

    def manipulability(self, q: Any) -> float:
        """Yoshikawa's manipulability sqrt(det(J Jᵀ)); |det J| for a square J (eq. 13)."""
        J = self.jacobian(q)
        return math.sqrt(max(float(np.linalg.det(J @ J.T)), 0.0))

    # ----------------------------------------------------------------- dynamics
    def gravity(self, q: Any) -> np.ndarray:
        """Generalized gravity g(q) [N·m], shape (nv,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q))

    def rnea(self, q: Any, v: Any, a: Any) -> np.ndarray:
        """Inverse dynamics τ = M(q) a + C(q, v) v + g(q) [N·m] (RNEA).

        A non-finite τ from finite inputs (e.g. v = 1e200 rad/s, whose square overflows) is
        a :class:`~taskspace.errors.NumericalOverflowError`, never NaN.
        """
        q, v, a = self.check_q(q), self.check_v(v), self.check_v(a, "a")
        tau = pin.rnea(self.model, self.data, q, v, a)
        if math.isfinite(tau.dot(tau)):  # the fast path: one dot product
            return tau
        return finite_result("rnea", tau, {"q": q, "v": v, "a": a}, self.model)

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia M(q) [kg·m²], symmetric, (nv, nv), armature included (CRBA)."""
        M = pin.crba(self.model, self.data, self.check_q(q))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q: Any, v: Any) -> np.ndarray:
        """Coriolis matrix C(q, v) with Ṁ - 2C skew-symmetric, (nv, nv)."""
        q, v = self.check_q(q), self.check_v(v)
        C = pin.computeCoriolisMatrix(self.model, self.data, q, v)
        return finite_result("coriolis", C, {"q": q, "v": v}, self.model)

    def forward_dynamics(self, q: Any, v: Any, tau: Any) -> np.ndarray:
        """Joint accelerations q̈ = M⁻¹(τ - C v - g) [rad/s²] (ABA, armature included).

        Never returns NaN: overflowing inputs (e.g. τ = 1e308 N·m) raise
        :class:`~taskspace.errors.NumericalOverflowError`, a singular M(q) (links with no
        mass or inertia) :class:`~taskspace.errors.NumericalError`.
        """
        q, v, tau = self.check_q(q), self.check_v(v), self.check_v(tau, "tau")
        a = dynamics_functions(self.model)[0](self.model, self.data, q, v, tau)  # ABA
        if math.isfinite(a.dot(a)):
            return a
        return finite_result("forward_dynamics", a, {"q": q, "v": v, "tau": tau}, self.model)

    # ------------------------------------------------------------ modification
    def copy(self, task: str | Sequence[int] | None = None) -> Arm:
        """An independent copy (own model and data), optionally with another task."""
        new = Arm(
            self.model.copy(),
            self.ee,
            self.task if task is None else task,
            name=self.name,
            source_urdf=self.source_urdf,
            package_dirs=self.package_dirs,
            source_model=self.source_model,
        )
        return new

    def with_armature(self, armature: Any) -> Arm:
        """A copy whose joints carry rotor inertia (armature) [kg·m²] added to M(q)'s diagonal."""
        a = as_vector("armature", armature, self.nv)
        if (a < 0).any():
            raise ParameterError(f"armature must be >= 0, got {a}")
        new = self.copy()
        new.model.armature = a.copy()
        new.data = new.model.createData()
        return new

    def link_placements(self) -> list[pin.SE3]:
        """The n + 1 kinematic placements of the chain.

        Element 0 places joint 1 in the base; element i (1 ≤ i < n) places
        joint i + 1 in the frame of joint i (link i); element n places the end
        effector in the frame of joint n (the last link).
        """
        placements = [self.model.jointPlacements[j].copy() for j in range(1, self.model.njoints)]
        return [*placements, self.model.frames[self.ee_id].placement.copy()]

    def with_placements(
        self,
        joint_placements: Sequence[pin.SE3] | None = None,
        ee_placement: pin.SE3 | None = None,
    ) -> Arm:
        """A copy with new joint placements (n of them) and/or end-effector placement."""
        new = self.copy()
        if joint_placements is not None:
            if len(joint_placements) != self.model.njoints - 1:
                raise DimensionError(
                    f"expected {self.model.njoints - 1} joint placements, "
                    f"got {len(joint_placements)}"
                )
            for j, M in enumerate(joint_placements, start=1):
                new.model.jointPlacements[j] = pin.SE3(M)
        if ee_placement is not None:
            new.model.frames[self.ee_id].placement = pin.SE3(ee_placement)
        new.data = new.model.createData()
        return new

    def with_tool(
        self,
        translation: Any,
        rotation: Any = None,
        name: str = "tool",
    ) -> Arm:
        """A copy whose end effector is a new frame fixed to the current one.

        ``ᵉᵉT_tool = (rotation, translation)``, expressed in the current end-effector
        frame: a tool tip, or the tip of a link whose URDF has no frame there.

        Parameters
        ----------
        translation :
            Offset of the new frame's origin in the current end-effector frame [m], (3,).
        rotation :
            Its orientation relative to the current frame, a (3, 3) rotation matrix
            (default identity).
        name :
            Name of the new frame; must not exist yet.
        """
        p = as_vector("translation", translation, 3)
        R = np.eye(3) if rotation is None else as_matrix("rotation", rotation, cols=3, rows=3)
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ParameterError(f"rotation must be a proper rotation matrix, got {R.tolist()}")
        if self.model.existFrame(name):
            raise ParameterError(
                f"frame {name!r} already exists in {self.name!r}; pick another name"
            )
        ee = self.model.frames[self.ee_id]
        new = self.copy()
        placement = ee.placement * pin.SE3(R, p)
        new.model.addFrame(pin.Frame(name, ee.parentJoint, self.ee_id, placement, pin.OP_FRAME))
        new.data = new.model.createData()
        new.ee_id = new.model.getFrameId(name)
        new.ee = name
        return new

    def with_link_errors(
        self,
        length_scale: Sequence[float] | Mapping[str, float] | None = None,
        translation: Any = None,
        rotation: Any = None,
        std: tuple[float, float] | float | None = None,
        seed: int | np.random.Generator | None = None,
    ) -> Arm:
        """A copy whose kinematic parameters differ: the manufacturing tolerance of the paper.

        Only the kinematics change (joint and end-effector placements); masses
        and inertias are left as they are.

        Parameters
        ----------
        length_scale :
            Factor per link (n values, or a mapping joint name → factor for the
            link that follows that joint); scales the translation of the
            placement at the link's far end (the next joint or the end effector).
            ``[1.03, 0.98]`` makes the two-link arm's l1 3 % longer and l2 2 % shorter.
        translation :
            (n + 1, 3) offsets [m] added to the translations of :meth:`link_placements`.
        rotation :
            (n + 1, 3) small rotations [rad] (rotation vectors) applied to them.
        std :
            (σ_position [m], σ_angle [rad]) of random Gaussian offsets on every
            placement, or σ_position alone; drawn with ``seed``.
        """
        placements = perturb_placements(
            self.link_placements(), self.joint_names, length_scale, translation, rotation, std, seed
        )
        return self.with_placements(placements[:-1], placements[-1])

    def to_urdf(self, path: str | Path, *, keep_source: bool | None = None) -> Path:
        """Write this arm as a URDF file; return the path.

        With a source URDF (``keep_source`` True, or None and the arm was loaded
        from a URDF), the source text is written with the changed joint origins
        (and the end-effector frame's fixed joint) edited in place: meshes,
        materials, names, limits, dynamics and unknown tags are kept. Otherwise
        (``keep_source=False``, or no source) the file is generated from the
        Pinocchio model: links merged by fixed joints come back as one link
        carrying their combined inertia, frames as fixed joints, no meshes.
        See :mod:`taskspace.description.export`.
        """
        from .description.export import write_into_source, write_urdf

        has_source = self.source_urdf is not None and self.source_model is not None
        if keep_source and not has_source:
            raise UrdfError(
                f"to_urdf: {self.name!r} has no source URDF to keep (it was not loaded with "
                "Arm.from_urdf); pass keep_source=False to generate the file from the model"
            )
        if has_source and keep_source is not False:
            return write_into_source(self, Path(path))
        return write_urdf(self, Path(path))


__all__ = ["TASKS", "Arm", "TaskRows", "task_rows"]
