"""Property tests (hypothesis): mappings, identification and trajectories on random inputs.

Every test uses :data:`PROPERTY` settings: ``derandomize=True`` (the examples are a
fixed function of the test, so CI is reproducible), no example database, no deadline,
and a modest ``max_examples`` so the file runs in seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import taskspace as ts
from taskspace.trajectories import Trajectory

PROPERTY = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
SLOW_PROPERTY = settings(PROPERTY, max_examples=20)

ARMS = {
    "two_link": ts.Arm.two_link(),
    "planar4": ts.identify.planar_arm([0.6, 0.5, 0.4, 0.3]),
    "ur5": ts.Arm.from_example("ur5"),
    "panda": ts.Arm.from_example("panda"),
}
seeds = st.integers(min_value=0, max_value=2**32 - 1)
finite = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False, allow_infinity=False)


def _jacobian(
    draw: Any, m: int, n: int, rank: int, low: float = 0.1, high: float = 10.0
) -> np.ndarray:
    """J = U diag(σ) Vᵀ with ``rank`` singular values in [low, high] and the rest exactly 0."""
    rng = np.random.default_rng(draw(seeds))
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    k = min(m, n)
    s = np.zeros(k)
    s[:rank] = rng.uniform(low, high, size=rank)
    return U[:, :k] @ np.diag(s) @ V[:, :k].T


@st.composite
def jacobians(draw: Any, full_rank: bool = False) -> np.ndarray:
    m = draw(st.integers(1, 6))
    n = draw(st.integers(1, 7))
    k = min(m, n)
    rank = k if full_rank else draw(st.integers(0, k))
    return _jacobian(draw, m, n, rank)


def _vector(draw: Any, n: int) -> np.ndarray:
    return draw(hnp.arrays(np.float64, n, elements=finite))


# ----------------------------------------------------------------------------- mappings
@PROPERTY
@given(name=st.sampled_from(sorted(ARMS)), seed=seeds, scale=st.floats(0.01, 1.0))
def test_transpose_step_never_increases_task_error_energy(
    name: str, seed: int, scale: float
) -> None:
    """½‖e‖² decreases for q ← q + α Jᵀ e (small α): Jᵀ e is its negative gradient.

    d/dα ½‖x_d − x(q + α Jᵀe)‖² at α = 0 is −‖Jᵀ e‖², so for a step α well below
    1/‖∇²E‖ the decrease is at least ½ α ‖Jᵀ e‖² (Armijo's condition with c = ½).
    """
    arm = ARMS[name]
    rng = np.random.default_rng(seed)
    q = arm.random_configuration(rng)
    x_des = arm.task_position(arm.random_configuration(rng))
    x_des = arm.task_position(q) + scale * (x_des - arm.task_position(q))
    e = x_des - arm.task_position(q)
    g = ts.Transpose().task_to_joint(arm.jacobian(q), e)  # Jᵀ e
    alpha = 1e-3
    energy_before = 0.5 * e @ e
    e_after = x_des - arm.task_position(arm.integrate(q, alpha * g))
    energy_after = 0.5 * e_after @ e_after
    assert energy_after <= energy_before + 1e-15
    assert energy_before - energy_after >= 0.5 * alpha * (g @ g) - 1e-15


@PROPERTY
@given(J=jacobians(), lam=st.floats(1e-3, 1.0), data=st.data())
def test_dls_output_norm_is_bounded_by_f_over_two_lambda(
    J: np.ndarray, lam: float, data: Any
) -> None:
    """σ/(σ² + λ²) ≤ 1/(2λ): ‖Jᵀ(JJᵀ + λ²I)⁻¹ f‖ ≤ ‖f‖/(2λ) for any J, singular or not."""
    f = _vector(data.draw, J.shape[0])
    u = ts.DampedLeastSquares(damping=lam).task_to_joint(J, f)
    assert np.linalg.norm(u) <= np.linalg.norm(f) / (2.0 * lam) * (1.0 + 1e-9) + 1e-300


@PROPERTY
@given(J=jacobians())
def test_pinv_satisfies_the_four_penrose_conditions(J: np.ndarray) -> None:
    P = ts.PseudoInverse(rcond=1e-6).matrix(J)
    tol = 1e-9 * max(1.0, np.abs(J).max()) * max(1.0, np.abs(P).max())
    np.testing.assert_allclose(J @ P @ J, J, atol=tol)
    np.testing.assert_allclose(P @ J @ P, P, atol=tol)
    np.testing.assert_allclose((J @ P).T, J @ P, atol=tol)
    np.testing.assert_allclose((P @ J).T, P @ J, atol=tol)


@PROPERTY
@given(n=st.integers(1, 7), data=st.data())
def test_inverse_equals_pinv_on_a_well_conditioned_square_jacobian(n: int, data: Any) -> None:
    J = _jacobian(data.draw, n, n, n, low=0.5, high=2.0)  # κ ≤ 4
    f = _vector(data.draw, n)
    u_inv = ts.Inverse().task_to_joint(J, f)
    np.testing.assert_allclose(
        u_inv, ts.PseudoInverse().task_to_joint(J, f), rtol=1e-10, atol=1e-12
    )
    np.testing.assert_allclose(J @ u_inv, f, rtol=1e-10, atol=1e-11)


# ----------------------------------------------------------------------------- identification
@PROPERTY
@given(
    lengths=st.lists(st.floats(0.2, 2.0), min_size=2, max_size=5),
    seed=seeds,
)
def test_planar_link_lengths_are_recovered_from_noise_free_data(
    lengths: list[float], seed: int
) -> None:
    """Eq. (10) for N samples: the least-squares fit is exact on exact data."""
    L = np.array(lengths)
    n = L.size
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, size=(4 * n + 4, n))
    phi = np.cumsum(q, axis=1)
    x = np.column_stack([np.cos(phi) @ L, np.sin(phi) @ L])  # eq. (6) generalised to n links
    fit = ts.identify.link_lengths(q, x)
    np.testing.assert_allclose(fit.parameters, L, rtol=0, atol=1e-9)
    assert fit.rank == n and fit.residual_rms < 1e-9


@SLOW_PROPERTY
@given(
    name=st.sampled_from(["two_link", "ur5"]),
    seed=seeds,
    size=st.floats(1e-4, 2e-2),
)
def test_kinematics_recovers_small_random_placement_errors(
    name: str, seed: int, size: float
) -> None:
    """Nonlinear least squares on exact data from a perturbed arm: the fit reproduces it.

    Some placement parameters are not identifiable from positions (the fit reports them),
    so the check is on what is: every measured position, and fresh configurations.
    """
    nominal = ARMS[name]
    rng = np.random.default_rng(seed)
    # the planar arm's task is "xy": out-of-plane errors are invisible to first order there
    std: Any = size if nominal.task_dim == 2 else (size, size)
    true = nominal.with_link_errors(std=std, seed=rng)
    q = np.array([nominal.random_configuration(rng) for _ in range(40)])
    x = np.array([true.task_position(qi) for qi in q])
    fit = ts.identify.kinematics(nominal, q, x)
    assert fit.residual_rms < 1e-9
    q_new = np.array([nominal.random_configuration(rng) for _ in range(10)])
    predicted = np.array([fit.arm.task_position(qi) for qi in q_new])
    actual = np.array([true.task_position(qi) for qi in q_new])
    np.testing.assert_allclose(predicted, actual, rtol=0, atol=1e-8)


# ----------------------------------------------------------------------------- trajectories
@st.composite
def trajectories(draw: Any) -> Trajectory:
    T = ts.trajectories
    kind = draw(st.sampled_from(["circle", "line", "waypoints", "paper"]))
    if kind == "circle":
        dim = draw(st.integers(2, 3))
        return T.Circle(
            _vector(draw, dim),
            radius=draw(st.floats(0.01, 2.0)),
            period=draw(st.floats(0.5, 10.0)),
            phase=draw(st.floats(-math.pi, math.pi)),
            ramp_time=draw(st.sampled_from([0.0, 0.5, 2.0])),
        )
    if kind == "line":
        dim = draw(st.integers(1, 6))
        return T.Line(_vector(draw, dim), _vector(draw, dim), draw(st.floats(0.2, 10.0)))
    if kind == "waypoints":
        n = draw(st.integers(2, 6))
        steps = draw(hnp.arrays(np.float64, n - 1, elements=st.floats(0.3, 3.0)))
        times = np.concatenate([[draw(st.floats(0.0, 1.0))], steps]).cumsum()
        return T.Waypoints(draw(hnp.arrays(np.float64, (n, 2), elements=finite)), times)
    l1 = draw(st.floats(0.2, 2.0))
    return T.paper_two_link(l1, draw(st.floats(0.2, 2.0)) * l1, draw(st.floats(0.5, 10.0)))


def _scale(traj: Trajectory) -> float:
    ts_ = np.linspace(-1.0, 12.0, 401)
    ref = traj.sample_many(ts_)
    return max(
        1.0, float(np.abs(ref.x).max()), float(np.abs(ref.xd).max()), float(np.abs(ref.xdd).max())
    )


@PROPERTY
@given(traj=trajectories(), t=st.floats(-1.0, 12.0))
def test_velocity_and_acceleration_are_finite_differences(traj: Trajectory, t: float) -> None:
    """ẋ = (x(t+h) − x(t−h))/2h and ẍ likewise from ẋ, to O(h²) (h = 1e-5 s)."""
    h, scale = 1e-5, _scale(traj)
    ref = traj.sample(t)
    before, after = traj.sample(t - h), traj.sample(t + h)
    tol = 1e-5 * scale * max(1.0, scale)
    np.testing.assert_allclose((after.x - before.x) / (2 * h), ref.xd, rtol=0, atol=tol)
    np.testing.assert_allclose((after.xd - before.xd) / (2 * h), ref.xdd, rtol=0, atol=tol)


@PROPERTY
@given(traj=trajectories(), data=st.data())
def test_position_is_continuous_at_knots_ends_and_random_times(traj: Trajectory, data: Any) -> None:
    """|x(t + ε) − x(t − ε)| ≤ 2ε max|ẋ| at the start, the end, every waypoint and random t."""
    times = [0.0, data.draw(st.floats(-1.0, 12.0))]
    if traj.duration is not None:
        times.append(float(traj.duration))
    times += list(getattr(traj, "times", []))
    eps, scale = 1e-7, _scale(traj)
    for t in times:
        a, b = traj.sample(t - eps), traj.sample(t + eps)
        assert np.abs(b.x - a.x).max() <= 2.0 * eps * scale * 1.01 + 1e-12
        assert np.abs(b.xd - a.xd).max() <= 2.0 * eps * scale * 1.01 * max(1.0, scale) + 1e-9
    many = traj.sample_many(times)
    for k, t in enumerate(times):
        np.testing.assert_allclose(many.x[k], traj.sample(t).x, rtol=0, atol=1e-12 * scale)
