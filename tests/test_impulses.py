"""The impulse solve and the stepper's stop pre-test: the same numbers as before, exactly."""

from __future__ import annotations

import _reference_impulses as reference
import numpy as np
import pytest

import taskspace as ts
from taskspace.impulses import Impulses, project_velocities, stop_bounds
from taskspace.joint_physics import JointPhysics


def _problem(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """A random SPD W, friction on ~70 % of the joints, stops on ~30 % (some at zero gap)."""
    A = rng.normal(size=(n, n))
    W = A @ A.T + 0.1 * np.eye(n)
    v_free = rng.normal(size=n) * rng.choice([1e-3, 1.0], n)
    hf = np.abs(rng.normal(size=n)) * (rng.random(n) < 0.7)
    v_low = np.where(rng.random(n) < 0.3, -np.abs(rng.normal(size=n)) * 0.3, -np.inf)
    v_high = np.where(rng.random(n) < 0.3, np.abs(rng.normal(size=n)) * 0.3, np.inf)
    v_low[rng.random(n) < 0.1] = 0.0  # on its lower stop
    v_high[rng.random(n) < 0.1] = 0.0
    return W, v_free, hf, v_low, v_high


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7])
def test_projection_is_bit_identical_to_the_reference(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(150):
        problem = _problem(rng, n)
        new = project_velocities(*problem)
        old = reference.project_velocities(*problem)
        assert np.array_equal(new, old), (problem, new - old)
        assert np.array_equal(np.signbit(new), np.signbit(old))  # even the zeros' signs


def test_stepper_bounds_equal_stop_bounds() -> None:
    """The in-place bounds of Impulses (views for all-stop arms) are stop_bounds'."""
    rng = np.random.default_rng(3)
    nv, h = 4, 1e-4
    lower, upper = -np.ones(nv), np.ones(nv)
    for stop in (np.arange(nv), np.array([0, 2])):  # every joint / some joints
        phys = JointPhysics(
            np.zeros(nv), np.ones(nv), stop, stop, lower[: len(stop)], upper[: len(stop)]
        )
        imp = Impulses(phys, h, lambda model, data, q: np.eye(nv), np.zeros(nv))
        assert imp._all_stops == (len(stop) == nv)
        for _ in range(20):
            q = rng.uniform(-1.0, 1.0, nv)
            v = rng.normal(size=nv)
            v_next = v * rng.choice([-1.0, 1.0], nv)
            imp.velocity(None, None, q, q, v, v_next)  # fills its bounds
            v_low, v_high = stop_bounds(phys, q, v, h, nv)
            assert np.array_equal(imp._v_low, v_low) and np.array_equal(imp._v_high, v_high)


def test_clear_of_stops_never_hides_a_contact() -> None:
    """Where the pre-test says "clear", no joint sits on or beyond a stop (exact tests)."""
    arm = ts.Arm.from_example("panda")
    stepper = ts.Plant(arm).stepper(1e-4, 10)
    p = stepper.physics
    rng = np.random.default_rng(0)
    offsets = np.array([0.0, 1e-12, 1e-10, 1e-9, 1.5e-9, 2e-9, 2.0000001e-9, 3e-9, 1e-6, 1e-3])
    cleared = 0
    for _ in range(400):
        q = rng.uniform(p.lower, p.upper)
        j = rng.integers(len(q))
        side = rng.choice([-1.0, 1.0])
        q[j] = (p.upper[j] if side > 0 else p.lower[j]) - side * rng.choice(offsets)
        stepper.set_state(ts.PlantState(q, np.zeros(arm.nv), np.zeros(0)))
        clear = stepper._clear_of_stops()
        exact = stepper._resting() is None and not stepper._crossed_a_stop()
        assert exact or not clear, (j, q[j], p.lower[j], p.upper[j])
        cleared += clear
    assert 50 < cleared < 400  # both outcomes occur


def test_impulse_paths_keep_the_physics() -> None:
    """Stuck, sliding and stopped joints through the rewritten path behave as specified."""
    arm = ts.Arm.from_example("panda")
    arm.model.friction = np.full(arm.nv, 0.05)
    plant = ts.Plant(arm)
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    state = plant.state0(q0)
    stepper = plant.stepper(1e-4, 10)
    stepper.set_state(state)
    u = arm.gravity(q0)  # gravity held exactly: friction keeps every joint still
    for _ in range(20):
        s = stepper.advance(u)
    assert np.array_equal(s[: arm.nq], q0) and not s[arm.nq :].any()
    u2 = u.copy()
    u2[0] += 0.049  # below the 0.05 N·m breakaway: still stuck
    for _ in range(20):
        s = stepper.advance(u2)
    assert np.array_equal(s[: arm.nq], q0)
    u2[0] += 0.2  # above it: joint 1 slides
    for _ in range(20):
        s = stepper.advance(u2)
    assert s[arm.nq] > 0.0
