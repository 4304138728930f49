"""Joint-placement parametrisation of a serial arm and its identification Jacobian.

Every placement on the end effector's support chain (joint j in its parent
joint's frame, and the end-effector frame in the last joint's frame) gets six
parameters δ_j = (Δp, ω): a translation offset Δp [m] in the parent frame and a
rotation vector ω [rad] composed on the right,

.. math:: M_j(δ_j) = (R_j^0 \\exp_3(ω),\\; p_j^0 + Δp).

A placement change moves the end effector as the twist it applies at the
frame F_j = ᵒM_parent · M_j (world rotation R_F, origin o_F):

.. math::

    \\frac{∂p}{∂Δp} = R_{parent}, \\qquad
    \\frac{∂p}{∂ω} = -[p - o_F]_× R_F J_r(ω), \\qquad
    \\frac{∂θ}{∂ω} = R_F J_r(ω),

with J_r the right Jacobian of exp₃ (``pinocchio.Jexp3``) and θ the
world-frame orientation perturbation. Forward kinematics is Pinocchio's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from ..arm import Arm

SUFFIXES = ("x", "y", "z", "rx", "ry", "rz")


class Chain:
    """A private copy of an arm's model whose chain placements can be perturbed."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.model = arm.model.copy()
        self.data = self.model.createData()
        self.ee_id = arm.ee_id
        frame = self.model.frames[self.ee_id]
        self.ee_joint = int(frame.parentJoint)
        self.joints = [int(j) for j in self.model.supports[self.ee_joint] if j != 0]
        self.nominal = [self.model.jointPlacements[j].copy() for j in self.joints]
        self.nominal.append(frame.placement.copy())
        self.names = tuple(
            f"{label}.{s}"
            for label in [*(self.model.names[j] for j in self.joints), arm.ee]
            for s in SUFFIXES
        )
        self.n_params = len(self.names)
        self.theta: np.ndarray = np.zeros(self.n_params)

    def placements(self, theta: np.ndarray) -> list[pin.SE3]:
        """The placements M_j(δ_j) of the chain (joints, then the end effector)."""
        out = []
        for k, M in enumerate(self.nominal):
            d = theta[6 * k : 6 * k + 6]
            out.append(pin.SE3(M.rotation @ pin.exp3(d[3:]), M.translation + d[:3]))
        return out

    def set(self, theta: np.ndarray) -> None:
        """Apply the deviations ``theta`` (p,) to the private model."""
        self.theta = np.array(theta, dtype=float)
        placements = self.placements(self.theta)
        for j, M in zip(self.joints, placements[:-1], strict=True):
            self.model.jointPlacements[j] = M
        self.model.frames[self.ee_id].placement = placements[-1]

    def identified_arm(self) -> Arm:
        """The arm with the current placements (other joints untouched)."""
        joint_placements = [
            self.model.jointPlacements[j].copy() for j in range(1, self.model.njoints)
        ]
        return self.arm.with_placements(joint_placements, self.model.frames[self.ee_id].placement)

    def evaluate(
        self, Q: np.ndarray, jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """End-effector positions (N, 3), rotations (N, 3, 3) and Jacobians (N, 3, p) × 2.

        Returns p, R, ∂p/∂θ, ∂(orientation, world)/∂θ at the current parameters.
        """
        model, data = self.model, self.data
        N = Q.shape[0]
        nj = self.model.njoints
        H = np.empty((N, nj, 4, 4))
        E = np.empty((N, 4, 4))
        oMi, ee_id = data.oMi, self.ee_id
        for k in range(N):
            pin.forwardKinematics(model, data, Q[k])
            E[k] = pin.updateFramePlacement(model, data, ee_id).homogeneous
            if jacobian:
                H[k] = [M.homogeneous for M in oMi]
        P, R = E[:, :3, 3], E[:, :3, :3]
        Rw, pw = H[:, :, :3, :3], H[:, :, :3, 3]
        if not jacobian:
            return P, R, None, None
        Jp = np.zeros((N, 3, self.n_params))
        Jo = np.zeros((N, 3, self.n_params))
        parents = [int(model.parents[j]) for j in self.joints] + [self.ee_joint]
        for k, parent in enumerate(parents):
            Mk = model.jointPlacements[self.joints[k]] if k < len(self.joints) else None
            cur = Mk if Mk is not None else model.frames[self.ee_id].placement
            Jr = pin.Jexp3(self.theta[6 * k + 3 : 6 * k + 6])
            Rp = Rw[:, parent]
            RF = Rp @ cur.rotation
            oF = pw[:, parent] + Rp @ cur.translation
            C = RF @ Jr
            Jp[:, :, 6 * k : 6 * k + 3] = Rp
            Jp[:, :, 6 * k + 3 : 6 * k + 6] = -_skew(P - oF) @ C
            Jo[:, :, 6 * k + 3 : 6 * k + 6] = C
        return P, R, Jp, Jo


def _skew(d: np.ndarray) -> np.ndarray:
    """Cross-product matrices [d]× (N, 3, 3) of the rows of d (N, 3): [d]× v = d × v."""
    S = np.zeros((d.shape[0], 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -d[:, 2], d[:, 1], -d[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = d[:, 2], -d[:, 1], d[:, 0]
    return S
