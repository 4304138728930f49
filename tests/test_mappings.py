"""Task-to-joint mappings (eq. 18, 20, 22): invariants, bounds, error paths."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import MappingError, SingularJacobianError

SHAPES = [(2, 2), (3, 7), (6, 6), (3, 6), (6, 4), (1, 3)]  # square, wide, tall
ALL = [
    ts.PseudoInverse(),
    ts.DampedLeastSquares(damping=0.05),
    ts.Transpose(),
    ts.DampedLeastSquares(0.1, adaptive="manipulability", threshold=0.2),
    ts.DampedLeastSquares(0.1, adaptive="sigma", threshold=0.2),
]


def _jacobian(m: int, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(m, n))


def _singular(m: int, n: int) -> np.ndarray:
    J = _jacobian(m, n, 1)
    J[-1] = 2.0 * J[0]  # rank m - 1
    return J


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("mapping", ALL, ids=repr)
def test_matrix_matches_task_to_joint(mapping: ts.Mapping, shape: tuple[int, int]) -> None:
    J = _jacobian(*shape)
    f = np.random.default_rng(2).normal(size=shape[0])
    u = mapping.task_to_joint(J, f)
    assert u.shape == (shape[1],)
    np.testing.assert_allclose(mapping.matrix(J) @ f, u, atol=1e-12)


@pytest.mark.parametrize("shape", SHAPES)
def test_pseudo_inverse_penrose_condition(shape: tuple[int, int]) -> None:
    for J in (_jacobian(*shape), _singular(*shape)):
        P = ts.PseudoInverse().matrix(J)
        np.testing.assert_allclose(J @ P @ J, J, atol=1e-10)
        np.testing.assert_allclose(P @ J @ P, P, atol=1e-10)
        np.testing.assert_allclose(P, np.linalg.pinv(J, rcond=1e-6), atol=1e-10)


@pytest.mark.parametrize("shape", [(2, 2), (6, 6)])
def test_inverse_is_exact_on_square_jacobian(shape: tuple[int, int]) -> None:
    J = _jacobian(*shape)
    f = np.arange(1.0, shape[0] + 1)
    u = ts.Inverse().task_to_joint(J, f)
    np.testing.assert_allclose(J @ u, f, atol=1e-12)


def test_inverse_refuses_rectangular_jacobian() -> None:
    with pytest.raises(MappingError, match="square J, got a 3x7"):
        ts.Inverse().task_to_joint(_jacobian(3, 7), np.ones(3))


def test_inverse_raises_with_condition_number_near_singularity() -> None:
    J = np.array([[1.0, 0.0], [0.0, 1e-8]])
    with pytest.raises(SingularJacobianError, match="condition number") as info:
        ts.Inverse(max_condition=1e6).task_to_joint(J, np.ones(2))
    assert info.value.condition_number == pytest.approx(1e8)
    with pytest.raises(SingularJacobianError) as info:
        ts.Inverse().task_to_joint(np.zeros((2, 2)), np.ones(2))
    assert info.value.condition_number == np.inf
    # below the threshold the (large but finite) inverse is returned
    u = ts.Inverse(max_condition=1e9).task_to_joint(J, np.ones(2))
    np.testing.assert_allclose(u, [1.0, 1e8])


def test_inverse_opt_in_fallback_to_dls() -> None:
    J = _singular(2, 2)
    dls = ts.DampedLeastSquares(damping=0.1)
    inv = ts.Inverse(fallback=dls)
    f = np.array([1.0, -1.0])
    np.testing.assert_allclose(inv.task_to_joint(J, f), dls.task_to_joint(J, f))
    assert inv.used_fallback
    inv.task_to_joint(np.eye(2), f)
    assert not inv.used_fallback


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("damping", [1e-3, 0.05, 1.0])
def test_dls_output_bounded_by_f_over_two_lambda(shape: tuple[int, int], damping: float) -> None:
    rng = np.random.default_rng(3)
    dls = ts.DampedLeastSquares(damping=damping)
    for J in (_jacobian(*shape), _singular(*shape), 1e-4 * _jacobian(*shape)):
        for _ in range(20):
            f = rng.normal(size=shape[0])
            u = dls.task_to_joint(J, f)
            assert np.linalg.norm(u) <= np.linalg.norm(f) / (2 * damping) * (1 + 1e-9)
        ref = np.linalg.solve(J.T @ J + damping**2 * np.eye(shape[1]), J.T @ f)
        np.testing.assert_allclose(u, ref, atol=1e-9)


def test_adaptive_damping_vanishes_far_from_singularity_and_grows_near_it() -> None:
    J_good = np.eye(2)
    J_bad = np.diag([1.0, 1e-3])
    for rule in ("manipulability", "sigma"):
        dls = ts.DampedLeastSquares(0.1, adaptive=rule, threshold=0.5)  # type: ignore[arg-type]
        dls.task_to_joint(J_good, np.ones(2))
        assert dls.last_damping == 0.0
        dls.task_to_joint(J_bad, np.ones(2))
        assert 0.09 < dls.last_damping <= 0.1
    # Nakamura: λ = λmax (1 − w/w0) with w = sqrt(det J Jᵀ) = 0.25
    dls = ts.DampedLeastSquares(0.1, adaptive="manipulability", threshold=0.5)
    dls.task_to_joint(np.diag([0.5, 0.5]), np.ones(2))
    assert dls.last_damping == pytest.approx(0.1 * 0.5)
    # Chiaverini: λ² = λmax² (1 − (σmin/ε)²) with σmin = 0.25
    dls = ts.DampedLeastSquares(0.1, adaptive="sigma", threshold=0.5)
    dls.task_to_joint(np.diag([1.0, 0.25]), np.ones(2))
    assert dls.last_damping == pytest.approx(0.1 * np.sqrt(1 - 0.25))


@pytest.mark.parametrize("shape", SHAPES)
def test_transpose_gives_work_conjugate_torque(shape: tuple[int, int]) -> None:
    """τᵀ q̇ = fᵀ (J q̇): the joint torque does the work of the task force, eq. (19)."""
    rng = np.random.default_rng(4)
    J = _jacobian(*shape)
    f, qd = rng.normal(size=shape[0]), rng.normal(size=shape[1])
    tau = ts.Transpose().task_to_joint(J, f)
    np.testing.assert_allclose(tau, J.T @ f)
    assert tau @ qd == pytest.approx(f @ (J @ qd))
    assert np.isfinite(ts.Transpose().task_to_joint(_singular(*shape), f)).all()


def test_make_mapping_names_and_errors() -> None:
    assert isinstance(ts.make_mapping("inverse"), ts.Inverse)
    assert isinstance(ts.make_mapping("pinv"), ts.PseudoInverse)
    assert isinstance(ts.make_mapping("dls"), ts.DampedLeastSquares)
    assert isinstance(ts.make_mapping("Transpose"), ts.Transpose)
    dls = ts.DampedLeastSquares(damping=0.3)
    assert ts.make_mapping(dls) is dls
    with pytest.raises(
        MappingError, match=r"valid names are \['dls', 'inverse', 'osc', 'pinv', 'transpose'\]"
    ):
        ts.make_mapping("jacobian")


def test_dls_parameter_errors() -> None:
    with pytest.raises(ts.ParameterError, match="damping"):
        ts.DampedLeastSquares(damping=0.0)
    with pytest.raises(ts.ParameterError, match="threshold"):
        ts.DampedLeastSquares(0.1, adaptive="sigma")
    with pytest.raises(ts.ParameterError, match="adaptive"):
        ts.DampedLeastSquares(0.1, adaptive="trace")  # type: ignore[arg-type]


def test_adaptive_damping_of_a_tall_jacobian_uses_its_singular_values() -> None:
    """6×4 J of full column rank: det(J Jᵀ) = 0 always, the rule must use σ(J) instead."""
    U, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(6, 6)))
    V, _ = np.linalg.qr(np.random.default_rng(6).normal(size=(4, 4)))
    s = np.array([2.0, 1.5, 1.0, 0.8])
    J = U[:, :4] @ np.diag(s) @ V.T
    for rule in ("manipulability", "sigma"):
        dls = ts.DampedLeastSquares(0.1, adaptive=rule, threshold=0.5)  # type: ignore[arg-type]
        dls.task_to_joint(J, np.ones(6))
        assert dls.last_damping == 0.0  # σ_min = 0.8, w = 2.4: far from singular
    dls = ts.DampedLeastSquares(0.1, adaptive="sigma", threshold=1.0)
    dls.task_to_joint(J, np.ones(6))
    assert dls.last_damping == pytest.approx(0.1 * np.sqrt(1 - 0.8**2))


def test_mapping_names_are_one_list_used_by_the_cli_and_compare() -> None:
    from taskspace.cli._main import build_parser
    from taskspace.mappings import MAPPING_NAMES
    from taskspace.studies.compare import MAPPINGS

    assert {"inverse", "pinv", "dls", "transpose"} <= set(MAPPING_NAMES)
    assert all(ts.make_mapping(n).name == n for n in MAPPING_NAMES)  # each name builds
    assert MAPPINGS == tuple(n for n in MAPPING_NAMES if n != "osc")  # the paper's
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for command, dest in (("simulate", "mapping"), ("compare", "mapping"), ("sweep", "mapping")):
        action = next(a for a in sub.choices[command]._actions if a.dest == dest)
        assert tuple(action.choices) == MAPPING_NAMES, command
