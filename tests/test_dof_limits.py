"""The per-DOF position limits on the whole vector are the joint-by-joint limits."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.joint_limits import dof_limits


def _by_joint(model: pin.Model, nv: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
    for j in model.joints[1:]:
        if j.nq != j.nv:
            continue
        q_sl, v_sl = slice(j.idx_q, j.idx_q + j.nq), slice(j.idx_v, j.idx_v + j.nv)
        a, b = model.lowerPositionLimit[q_sl], model.upperPositionLimit[q_sl]
        ok = np.isfinite(a) & np.isfinite(b) & (a < b)
        lo[v_sl], hi[v_sl] = np.where(ok, a, -np.inf), np.where(ok, b, np.inf)
    return lo, hi


def _chain(joints: list[pin.JointModel]) -> pin.Model:
    model, parent = pin.Model(), 0
    for k, joint in enumerate(joints):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), f"j{k}")
    rng = np.random.default_rng(7)
    lower = rng.uniform(-2, 1, model.nq)
    upper = lower + rng.uniform(-0.5, 2, model.nq)  # some empty ranges (lower >= upper)
    lower[::4], upper[1::5] = -np.inf, np.nan
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    return model


CHAINS = {
    "revolute": [pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ()] * 3,
    "prismatic and translation": [
        pin.JointModelPX(),
        pin.JointModelTranslation(),
        pin.JointModelRZ(),
    ],
    "continuous": [pin.JointModelRX(), pin.JointModelRUBZ(), pin.JointModelRY()],
    "spherical": [pin.JointModelSpherical(), pin.JointModelRX(), pin.JointModelPZ()],
}


@pytest.mark.parametrize("kind", sorted(CHAINS))
def test_any_joint_layout(kind: str) -> None:
    model = _chain(CHAINS[kind])
    lo, hi = dof_limits(SimpleNamespace(model=model, nv=model.nv))  # type: ignore[arg-type]
    want = _by_joint(model, model.nv)
    assert lo.tobytes() == want[0].tobytes() and hi.tobytes() == want[1].tobytes()
    assert np.isinf(lo).any() and np.isfinite(lo).any()


@pytest.mark.parametrize("name", ["two_link", "panda", "ur5"])
def test_the_example_arms(name: str) -> None:
    arm = ts.Arm.two_link() if name == "two_link" else ts.Arm.from_example(name)
    lo, hi = dof_limits(arm)
    want = _by_joint(arm.model, arm.nv)
    assert lo.tobytes() == want[0].tobytes() and hi.tobytes() == want[1].tobytes()
