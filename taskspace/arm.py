"""The arm: a serial chain loaded from URDF, with Pinocchio kinematics and dynamics.

An :class:`Arm` couples a Pinocchio model with an end-effector frame and a task
(the rows of the frame Jacobian being controlled). Every quantity is computed by
Pinocchio: forward kinematics, the frame Jacobian (eq. 2-5 of the paper) expressed
``LOCAL_WORLD_ALIGNED`` (origin at the end effector, axes of the world frame),
RNEA, CRBA, ABA and the gravity term g(q).

The class is assembled from one part per concept: the state and configuration helpers
(:mod:`taskspace._arm_base`), kinematics and task coordinates
(:mod:`taskspace._arm_kinematics`), dynamics (:mod:`taskspace._arm_dynamics`) and the
modified copies, link errors among them (:mod:`taskspace._arm_variants`). This module
holds the loaders (URDF, MJCF, example-robot-data, the paper's two-link arm) and the
URDF export.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from ._arm_dynamics import ArmDynamics
from ._arm_kinematics import ArmKinematics
from ._arm_variants import ArmVariants
from ._validation import as_vector
from .description.checks import check_moving_mass
from .description.examples import EXAMPLES, example_urdf
from .description.load import load_urdf
from .description.mjcf import load_mjcf, looks_like_xacro, xacro_source
from .description.read import default_package_dirs
from .description.reduce import reduce_model, resolve_frame
from .description.two_link import GRAVITY as TWO_LINK_GRAVITY
from .description.two_link import two_link_urdf
from .errors import UrdfError
from .tasks import TASKS, TaskRows, task_rows


class Arm(ArmKinematics, ArmDynamics, ArmVariants):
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
        cls,
        name: str,
        ee: str | None = None,
        task: str | Sequence[int] = "position",
        *,
        gravity: Sequence[float] | None = None,
        lock_joints: Iterable[str] | Mapping[str, float] | None = None,
    ) -> Arm:
        """Load a robot shipped by example-robot-data by name (see :func:`available_examples`).

        ``ee=None`` takes the robot's default end effector; for the double pendulums, whose
        URDFs end at joint 2's axis, that is a frame ``tip`` added at the end of link 2.
        ``gravity`` and ``lock_joints`` are those of :meth:`from_urdf`.
        """
        path, default_ee, package_dirs = example_urdf(name)
        arm = cls.from_urdf(
            path,
            ee or default_ee,
            task,
            gravity=gravity,
            lock_joints=lock_joints,
            package_dirs=package_dirs,
            name=name.lower(),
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
