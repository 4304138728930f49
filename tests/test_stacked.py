"""Arms side by side in one Pinocchio model: its ABA equals each arm's own, bit for bit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace._stacked import STACK_NV, StackedArms, stack_models


def _two_link_models(n: int) -> list[pin.Model]:
    rng = np.random.default_rng(3)
    nominal = ts.Arm.two_link()
    out = []
    for _ in range(n):
        true = nominal.with_link_errors(length_scale=list(1.0 + 0.05 * rng.standard_normal(2)))
        plant = ts.Plant(true, [ts.DCMotor.paper_default()] * 2)  # armature N² Jm
        out.append(plant.stepper(1e-3, 2).model)
    return out


def _random_states(rng: np.random.Generator, n: int, nq: int, nv: int) -> tuple[np.ndarray, ...]:
    return (
        rng.uniform(-4.0, 4.0, (n, nq)),
        rng.normal(0.0, 3.0, (n, nv)),
        rng.normal(0.0, 50.0, (n, nv)),
    )


def _own(models: list[pin.Model], q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return np.array([pin.aba(m, m.createData(), q[i], v[i], tau[i]) for i, m in enumerate(models)])


@pytest.mark.parametrize("arm", ["two_link", "panda"])
def test_stacked_aba_equals_each_arms_own_aba_bit_for_bit(arm: str) -> None:
    if arm == "two_link":
        models = _two_link_models(60)  # 60 two-joint arms: chunks of 24, 24 (one Data), 12
    else:
        nominal = ts.Arm.from_example("panda")
        models = [nominal.with_link_errors(length_scale=[s] * 7).model for s in (0.97, 1.0, 1.04)]
    nq, nv = models[0].nq, models[0].nv
    arms = StackedArms(models)
    sizes = [24, 24, 12] if arm == "two_link" else [len(models)]
    assert [c.stop - c.start for c in arms.chunks] == sizes
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, v, tau = _random_states(rng, len(models), nq, nv)
        out = np.full((len(models), nv), np.nan)
        arms.aba(q, v, tau, out)
        assert np.array_equal(out, _own(models, q, v, tau))  # not close: the same bits


def test_stack_models_keeps_each_arms_joints_inertias_and_armature() -> None:
    models = _two_link_models(3)
    big = stack_models(models)
    assert (big.nq, big.nv, big.njoints) == (6, 6, 7)
    assert list(big.parents) == [0, 0, 1, 0, 3, 0, 5]
    for k, m in enumerate(models):
        for j in (1, 2):
            jb = 2 * k + j
            assert big.joints[jb].shortname() == m.joints[j].shortname()
            assert np.array_equal(
                big.jointPlacements[jb].homogeneous, m.jointPlacements[j].homogeneous
            )
            assert np.array_equal(big.inertias[jb].matrix(), m.inertias[j].matrix())
        assert np.array_equal(big.armature[2 * k : 2 * k + 2], m.armature)


def test_chunks_hold_at_most_stack_nv_joints_and_one_gravity() -> None:
    models = _two_link_models(5)
    models[3] = models[3].copy()
    models[3].gravity.linear = np.array([0.0, 0.0, -1.62])  # a run on the Moon
    arms = StackedArms(models)
    assert [(c.start, c.stop) for c in arms.chunks] == [(0, 3), (3, 4), (4, 5)]
    assert STACK_NV // models[0].nv == 24
    rng = np.random.default_rng(1)
    q, v, tau = _random_states(rng, 5, 2, 2)
    out = np.zeros((5, 2))
    arms.aba(q, v, tau, out)
    assert np.array_equal(out, _own(models, q, v, tau))


def _prismatic_arm(second: pin.JointModel | None = None) -> tuple[pin.Model, int]:
    """A slider (PX) carrying two revolute joints (RZ or ``second``, RY) and a tip frame."""
    m = pin.Model()
    place = pin.SE3(pin.utils.rotate("z", 0.3), np.array([0.1, 0.2, 0.3]))
    j1 = m.addJoint(0, pin.JointModelPX(), place, "slide")
    j2 = m.addJoint(
        j1, second or pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.0])), "a"
    )
    j3 = m.addJoint(j2, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.3, 0.1])), "b")
    for j in (j1, j2, j3):
        m.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    tip = m.addFrame(
        pin.Frame("tip", j3, pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.05])), pin.OP_FRAME)
    )
    return m, tip


def _frames_case(arm: str) -> tuple[list[pin.Model], list[int]]:
    if arm == "prismatic":
        m, tip = _prismatic_arm()
        return [m] * 40, [tip] * 40
    nominal = ts.Arm.two_link() if arm == "two_link" else ts.Arm.from_example("panda")
    rng = np.random.default_rng(5)
    arms = [
        nominal.with_link_errors(length_scale=list(1.0 + 0.05 * rng.standard_normal(nominal.nv)))
        for _ in range(60)
    ]
    return [a.model for a in arms], [a.ee_id for a in arms]


@pytest.mark.parametrize("arm", ["two_link", "panda", "prismatic"])
def test_stacked_frames_equal_each_runs_frame_jacobian_bit_for_bit(arm: str) -> None:
    models, frames = _frames_case(arm)
    stacked = StackedArms(models, frames)
    assert stacked.has_frames
    assert len(stacked.chunks) > 2  # several stacked models, some sharing one Data
    assert len({id(c.data) for c in stacked.chunks}) < len(stacked.chunks)
    datas = [m.createData() for m in models]
    n, nq, nv = len(models), models[0].nq, models[0].nv
    rng = np.random.default_rng(2)
    lwa = pin.LOCAL_WORLD_ALIGNED
    for _ in range(40):
        q = rng.uniform(-4.0, 4.0, (n, nq))
        p, jac = np.full((n, 3), np.nan), np.full((n, 6, nv), np.nan)
        stacked.frames(q, p, jac)
        own = [
            pin.computeFrameJacobian(m, d, q[i], frames[i], lwa)
            for i, (m, d) in enumerate(zip(models, datas, strict=True))
        ]
        assert np.array_equal(jac, np.array(own))  # not close: the same bits
        assert np.array_equal(p, [d.oMf[f].translation for d, f in zip(datas, frames, strict=True)])


def test_stacked_frames_refuse_other_joints_and_mixed_trees() -> None:
    two = ts.Arm.two_link()
    assert StackedArms([two.model], [two.ee_id]).has_frames
    unaligned = pin.Model()
    j = unaligned.addJoint(
        0, pin.JointModelRevoluteUnaligned(0.0, 0.6, 0.8), pin.SE3.Identity(), "u"
    )
    tip = unaligned.addFrame(pin.Frame("tip", j, pin.SE3.Identity(), pin.OP_FRAME))
    assert not StackedArms([unaligned], [tip]).has_frames  # z = R a: a product, not a column
    slider, stip = _prismatic_arm()
    assert not StackedArms([slider, slider.copy()], [stip, 0]).has_frames  # frame parents
    slider2, _ = _prismatic_arm(pin.JointModelRX())  # another axis: other joint kinds
    assert not StackedArms([slider, slider2], [stip, stip]).has_frames
    other = StackedArms([slider, slider2])  # the ABA still applies (each arm its joints)
    q, v, tau = _random_states(np.random.default_rng(4), 2, 3, 3)
    out = np.zeros((2, 3))
    other.aba(q, v, tau, out)
    assert np.array_equal(out, _own([slider, slider2], q, v, tau))


def test_lockstep_without_stacked_frames_takes_the_calls_per_run(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where the stacked kinematics do not apply, the per-run calls give the same rows."""
    from taskspace import _lockstep, _stacked
    from taskspace.studies.sweep_batch import run_specs

    specs = ts.sweep_grid(link_error=0.05, seed=range(3), duration=0.05)
    stacked = run_specs(specs)
    monkeypatch.setattr(_stacked, "_frame_axes", lambda *a: None)  # as for other joints
    assert not _lockstep.StackedArms([ts.Arm.two_link().model], [1]).has_frames
    per_run = run_specs(specs)
    drop = ("wall_time", "sim_rate")
    assert [{k: v for k, v in r.items() if k not in drop} for r in per_run] == [
        {k: v for k, v in r.items() if k not in drop} for r in stacked
    ]


def test_a_restacked_copy_equals_a_stack_built_joint_by_joint() -> None:
    """Chunks after the first copy the first chunk's model and set every number."""
    from taskspace._stacked import _arm_structure, _restacked

    models = _two_link_models(6)
    frames = [ts.Arm.two_link().ee_id] * 6
    first, second = models[:3], models[3:]
    second = [m.copy() for m in second]
    for m in second:
        m.gravity.linear = np.array([0.0, 0.0, -1.62])  # not the template's gravity
    assert _arm_structure(first) == _arm_structure(second) is not None
    copied = _restacked(stack_models(first, frames[:3]), second, frames[3:])
    built = stack_models(second, frames[3:])
    assert np.array_equal(copied.gravity.vector, built.gravity.vector)
    assert np.array_equal(copied.armature, built.armature)
    assert list(copied.parents) == list(built.parents)
    for j in range(1, built.njoints):
        assert copied.joints[j].shortname() == built.joints[j].shortname()
        assert np.array_equal(
            copied.jointPlacements[j].homogeneous, built.jointPlacements[j].homogeneous
        )
        assert np.array_equal(copied.inertias[j].matrix(), built.inertias[j].matrix())
    assert copied.nframes == built.nframes
    for f in range(1, built.nframes):
        assert copied.frames[f].parentJoint == built.frames[f].parentJoint
        assert np.array_equal(
            copied.frames[f].placement.homogeneous, built.frames[f].placement.homogeneous
        )
    unaligned = pin.Model()
    unaligned.addJoint(0, pin.JointModelRevoluteUnaligned(0.0, 0.6, 0.8), pin.SE3.Identity(), "u")
    assert _arm_structure([unaligned]) is None  # a joint with parameters: built joint by joint
