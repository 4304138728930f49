"""Arms side by side in one Pinocchio model: its ABA equals each arm's own, bit for bit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace._stacked import STACK_NV, StackedAba, stack_models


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
        models = _two_link_models(40)  # 40 two-joint arms: two chunks of 32 and 8
    else:
        nominal = ts.Arm.from_example("panda")
        models = [nominal.with_link_errors(length_scale=[s] * 7).model for s in (0.97, 1.0, 1.04)]
    nq, nv = models[0].nq, models[0].nv
    aba = StackedAba(models)
    assert [e - s for _, _, s, e in aba.chunks] == ([32, 8] if arm == "two_link" else [len(models)])
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, v, tau = _random_states(rng, len(models), nq, nv)
        out = np.full((len(models), nv), np.nan)
        aba(q, v, tau, out)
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
    aba = StackedAba(models)
    assert [(s, e) for _, _, s, e in aba.chunks] == [(0, 3), (3, 4), (4, 5)]
    assert STACK_NV // models[0].nv == 32
    rng = np.random.default_rng(1)
    q, v, tau = _random_states(rng, 5, 2, 2)
    out = np.zeros((5, 2))
    aba(q, v, tau, out)
    assert np.array_equal(out, _own(models, q, v, tau))
