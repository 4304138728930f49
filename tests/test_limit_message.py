"""The joint-limit warning text, from all joints' peaks at once, is the per-joint text."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import taskspace as ts
from taskspace._run_report import _joint_runs, limit_message
from taskspace.limits import EFFORT, POSITION, VELOCITY, JointLimits
from taskspace.verdict import POSITION_SLACK, SPEED_SLACK, angles_of


def _per_joint(result: ts.Result) -> str | None:
    """The message written joint by joint with numpy's reductions per column."""
    lim, t = JointLimits.from_meta(result.meta["limits"]), result.t
    dt = float(result.meta["dt"])
    theta, speed, torque = angles_of(result), np.abs(result.v), np.abs(result.torque)
    act = np.asarray(result.limit_activity, dtype=np.int64)
    parts = []
    for i, name in enumerate(lim.names):
        over = np.maximum(theta[:, i] - lim.upper[i], lim.lower[i] - theta[:, i])
        if over.max() > POSITION_SLACK:
            side = "upper" if theta[np.argmax(over), i] > lim.upper[i] else "lower"
            bound = lim.upper[i] if side == "upper" else lim.lower[i]
            parts.append(
                f"{name} beyond its {side} limit {bound:.4g} by up to {over.max():.3g} "
                f"({_joint_runs(over > POSITION_SLACK, t)})"
            )
        if speed[:, i].max() > (1 + SPEED_SLACK) * lim.velocity[i]:
            parts.append(
                f"{name} speed up to {speed[:, i].max():.3g} > limit {lim.velocity[i]:.3g} "
                f"({_joint_runs(speed[:, i] > lim.velocity[i], t)})"
            )
        if np.nanmax(torque[:, i]) > lim.effort[i] * (1 + 1e-9):
            parts.append(
                f"{name} torque up to {np.nanmax(torque[:, i]):.3g} > effort {lim.effort[i]:.3g}"
            )
        for bit, what in (
            (EFFORT, "clipped at effort"),
            (VELOCITY, "braked"),
            (POSITION, "pushed from a limit"),
        ):
            mask = (act[:, i] & bit) != 0
            if mask.sum() * dt >= 0.1:
                parts.append(f"{name} {what} by the controller ({_joint_runs(mask, t)})")
    return "joint limits: " + "; ".join(parts) if parts else None


@pytest.fixture(scope="module")
def base() -> ts.Result:
    arm = ts.Arm.from_example("panda")
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose"), "transpose")
    return ts.simulate(ts.Plant(arm), ctrl, arm.task_position(q0), 0.6, q0=q0, loop="python")


@pytest.mark.parametrize("seed", range(12))
def test_random_excursions_give_the_per_joint_message(base: ts.Result, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, nv = base.v.shape
    lim = JointLimits.from_meta(base.meta["limits"])
    q, v, tau = base.q.copy(), base.v.copy(), base.torque.copy()
    act = np.zeros((n, nv))
    for j in rng.choice(nv, size=3, replace=False):
        k = rng.integers(0, n - 50)
        span = slice(k, k + int(rng.integers(1, 200)))
        q[span, j] = lim.upper[j] + rng.uniform(-0.01, 0.1)
        v[span, j] = rng.choice([-1, 1]) * lim.velocity[j] * rng.uniform(0.9, 1.5)
        tau[span, j] = lim.effort[j] * rng.uniform(0.9, 1.2)
        act[span, j] = rng.integers(0, 8)
    if seed % 3 == 0:
        tau[rng.integers(0, n, size=20), rng.integers(0, nv)] = np.nan
    changed = dataclasses.replace(base, q=q, v=v, torque=tau, limit_activity=act)
    message = limit_message(changed)
    assert message == _per_joint(changed)
    if seed < 3:
        assert message is not None


def test_an_all_nan_torque_column_warns_as_before(base: ts.Result) -> None:
    tau = base.torque.copy()
    tau[:, 2] = np.nan
    changed = dataclasses.replace(base, torque=tau)
    with warnings.catch_warnings(record=True) as new:
        warnings.simplefilter("always")
        got = limit_message(changed)
    with warnings.catch_warnings(record=True) as old:
        warnings.simplefilter("always")
        want = _per_joint(changed)
    assert got == want
    assert [str(w.message) for w in new] == [str(w.message) for w in old] != []
