"""gains.suggest: gains with the units of each mapping, sized from the arm's inertia."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts
from taskspace.errors import MappingError, ParameterError


def test_slowest_mode_is_placed_at_the_bandwidth_with_the_damping_ratio() -> None:
    arm = ts.Arm.two_link()
    q = np.array([0.3, 1.2])
    pid = ts.gains.suggest(arm, "transpose", q, bandwidth=8.0, damping_ratio=0.9, dt=None)
    J, M = arm.jacobian(q), arm.mass_matrix(q)
    lam = np.linalg.eigvalsh(J @ np.linalg.solve(M, J.T))  # eig(Λ⁻¹), Λ = (J M⁻¹ Jᵀ)⁻¹
    assert lam[0] * float(pid.kp) == pytest.approx(8.0**2)
    assert lam[0] * float(pid.kd) == pytest.approx(2 * 0.9 * 8.0)
    # J⁻¹: A = J M⁻¹ J⁻¹ is similar to M⁻¹ — scalar gains act on the joint inertia
    pid_inv = ts.gains.suggest(arm, "inverse", q, bandwidth=8.0, dt=None)
    assert np.linalg.eigvalsh(np.linalg.inv(M))[0] * float(pid_inv.kp) == pytest.approx(64.0)


@pytest.mark.parametrize("mapping", ["transpose", "inverse", "pinv", "dls"])
def test_every_linearised_mode_is_hurwitz(mapping: str) -> None:
    arm = ts.Arm.two_link()
    q = np.array([0.3, 1.2])
    pid = ts.gains.suggest(arm, mapping, q)
    J, M = arm.jacobian(q), arm.mass_matrix(q)
    A = J @ np.linalg.solve(M, ts.make_mapping(mapping).matrix(J))
    for lam in np.linalg.eigvals(A).real:
        roots = np.roots([1.0, lam * float(pid.kd), lam * float(pid.kp), lam * float(pid.ki)])
        assert (roots.real < 0).all()


def test_gains_carry_the_units_of_the_mapping() -> None:
    """Scaling the links by s keeps Jᵀ gains [N/m] and scales J⁻¹ gains [N·m/rad] by s²."""
    big, small = ts.Arm.two_link(1.0, 0.5), ts.Arm.two_link(0.15, 0.075)
    q = np.array([0.3, 1.2])
    kt = [float(ts.gains.suggest(a, "transpose", q, dt=None).kp) for a in (big, small)]
    ki = [float(ts.gains.suggest(a, "inverse", q, dt=None).kp) for a in (big, small)]
    assert kt[1] == pytest.approx(kt[0], rel=0.35)
    assert ki[1] / ki[0] == pytest.approx(0.15**2, rel=0.35)


def test_small_arm_converges_with_suggested_inverse_gains_not_with_transpose_sized_ones() -> None:
    """The issue's measurement: J⁻¹ with Jᵀ-sized gains diverges on 0.15 m links."""
    arm = ts.Arm.two_link(0.15, 0.15)
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    plant = ts.Plant(arm)
    good = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "inverse"), "inverse")
    res = ts.simulate(plant, good, target, 3.0, 1e-3, q0)
    assert np.linalg.norm(res.error[-1]) < 1e-4
    wrong = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose"), "inverse")
    try:
        res = ts.simulate(plant, wrong, target, 1.0, 1e-3, q0)
        diverged = not np.linalg.norm(res.error[-1]) < 1e-2
    except (ts.SimulationError, ts.SingularJacobianError):
        diverged = True
    assert diverged


def test_pose_task_transpose_gains_are_per_block(ur5_pose) -> None:
    arm = ur5_pose
    pid = ts.gains.suggest(arm, "transpose")
    assert pid.kp.shape == (6,)
    assert np.ptp(pid.kp[:3]) == 0 and np.ptp(pid.kp[3:]) == 0
    assert pid.kp[0] != pid.kp[3]  # N/m for position rows, N·m/rad for orientation rows
    assert np.ndim(ts.gains.suggest(arm, "inverse").kp) == 0  # one joint-space gain


def test_motors_add_reflected_inertia_and_limit_the_bandwidth() -> None:
    arm = ts.Arm.two_link()
    q = np.array([0.3, 1.2])
    motors = [ts.DCMotor.paper_default()] * 2
    free = ts.gains.suggest(arm, "transpose", q, bandwidth=5.0, dt=None)
    geared = ts.gains.suggest(arm, "transpose", q, bandwidth=5.0, motors=motors, dt=None)
    assert float(geared.kp) > 2 * float(free.kp)  # N² Jm ≈ 0.78 kg·m² per joint
    fast = ts.gains.suggest(arm, "transpose", q, bandwidth=1e4, dt=1e-3)
    lam = ts.gains.task_modes(arm, "transpose", q)
    # the fastest damping pole of the zero-order-hold loop: λ_peak k_d dt ≤ 1 (bound active)
    assert lam.peak[0] * float(fast.kd) * 1e-3 == pytest.approx(1.0)


def test_errors(panda) -> None:
    with pytest.raises(MappingError, match="square J"):
        ts.gains.suggest(panda, "inverse")
    arm = ts.Arm.two_link()
    with pytest.raises(ParameterError, match="bandwidth"):
        ts.gains.suggest(arm, bandwidth=-1.0)
    with pytest.raises(ParameterError, match="integral_ratio"):
        ts.gains.suggest(arm, integral_ratio=2.0)
    with pytest.raises(MappingError, match="fails at every"):
        ts.gains.suggest(arm, "inverse", q=np.array([0.3, 0.0]))  # singular q


def test_default_design_every_mode_decays_at_a_quarter_of_the_bandwidth() -> None:
    """Default ζ = 0.7, ρ = 1/(16ζ²): modes λ ∈ [λ_lo, 10⁶ λ_lo] decay ≥ 0.25 ω, ζ ≥ 0.68."""
    arm = ts.Arm.two_link()
    q = np.array([0.3, 1.2])
    omega = 4.0
    pid = ts.gains.suggest(arm, "inverse", q, bandwidth=omega, dt=None, spread=1e9)
    lam_lo = ts.gains.task_modes(arm, "inverse", q, spread=1e9).low[0]
    kp, ki, kd = (float(g) for g in (pid.kp, pid.ki, pid.kd))
    # PID zeros: a double real zero at s = −ω/(4ζ)
    np.testing.assert_allclose(np.roots([kd, kp, ki]), [-omega / 2.8] * 2, rtol=1e-6)
    for r in np.concatenate([np.linspace(1.0, 10.0, 50), np.logspace(1, 6, 50)]):
        lam = r * lam_lo
        p = np.roots([1.0, lam * kd, lam * kp, lam * ki])
        assert -p.real.max() >= 0.25 * omega * (1 - 1e-3)
        assert (-p.real / np.abs(p)).min() >= 0.68
    # the former design ζ = 1, ρ = 0.1 with the same k_d (same sampling bound) has ω' = K/2
    # and a worst mode decaying at only ω'/4 = 0.7 × (0.25 ω)
    w_old = lam_lo * kd / 2.0
    kp_o, kd_o = w_old**2 / lam_lo, 2.0 * w_old / lam_lo
    ki_o = 0.1 * lam_lo * kd_o * kp_o
    worst = min(
        -np.roots([1.0, r * lam_lo * kd_o, r * lam_lo * kp_o, r * lam_lo * ki_o]).real.max()
        for r in np.logspace(0, 6, 200)
    )
    assert worst == pytest.approx(w_old / 4, rel=0.01)
    assert worst < 0.72 * 0.25 * omega


def test_diagonal_task_gains_can_destabilise_the_inverse_mapping(ur5_pose) -> None:
    """Why J⁻¹ gets one scalar gain: eig(J M⁻¹ J⁻¹ D) leaves the right half plane for
    D = diag(d_pos I₃, d_ang I₃) at some UR5 configurations, never for D = I (≈ eig M⁻¹)."""
    arm = ur5_pose
    rng = np.random.default_rng(0)
    D = np.diag([1.0, 1.0, 1.0, 0.05, 0.05, 0.05])
    unstable = 0
    for _ in range(15):
        q = arm.random_configuration(rng)
        J, M = arm.jacobian(q), arm.mass_matrix(q)
        if np.linalg.cond(J) > 1e6:
            continue
        A = J @ np.linalg.solve(M, np.linalg.inv(J))
        np.testing.assert_allclose(
            np.sort(np.linalg.eigvals(A).real),
            np.sort(np.linalg.eigvalsh(np.linalg.inv(M))),
            rtol=1e-6,
        )
        unstable += bool((np.linalg.eigvals(A @ D).real < 0).any())
    assert unstable > 0
