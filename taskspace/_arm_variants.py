"""Modified copies of an arm: another task, armature, a tool frame, link errors.

Each method returns a new arm (own model and data) and leaves the original untouched.
:meth:`ArmVariants.with_link_errors` is the paper's manufacturing tolerance: the
kinematic placements of the chain change, masses and inertias do not
(:mod:`taskspace.description.link_errors` draws and applies the offsets).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._arm_base import ArmBase
from ._validation import as_matrix, as_vector
from .description.link_errors import perturb_placements
from .errors import DimensionError, ParameterError

if TYPE_CHECKING:
    from typing_extensions import Self


class ArmVariants(ArmBase):
    """Copies of an arm with another task, armature, end-effector tool or link placements."""

    def copy(self, task: str | Sequence[int] | None = None) -> Self:
        """An independent copy (own model and data), optionally with another task."""
        return type(self)(
            self.model.copy(),
            self.ee,
            self.task if task is None else task,
            name=self.name,
            source_urdf=self.source_urdf,
            package_dirs=self.package_dirs,
            source_model=self.source_model,
        )

    def with_armature(self, armature: ArrayLike) -> Self:
        """A copy whose joints carry rotor inertia (armature) [kg·m²] added to M(q)'s diagonal."""
        a = as_vector("armature", armature, self.nv)
        if (a < 0).any():
            raise ParameterError(f"armature must be >= 0, got {a.tolist()}")
        new = self.copy()
        new.model.armature = a.copy()
        new.data = new.model.createData()
        return new

    def with_tool(
        self,
        translation: ArrayLike,
        rotation: ArrayLike | None = None,
        name: str = "tool",
    ) -> Self:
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

    # -------------------------------------------------------------- link errors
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
    ) -> Self:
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

    def with_link_errors(
        self,
        length_scale: Sequence[float] | Mapping[str, float] | None = None,
        translation: ArrayLike | None = None,
        rotation: ArrayLike | None = None,
        std: tuple[float, float] | float | None = None,
        seed: int | np.random.Generator | None = None,
    ) -> Self:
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


__all__ = ["ArmVariants"]
