"""Section 5: the terms of conditions (28)-(31) along a run, and zero steady-state error."""

from __future__ import annotations

import numpy as np
import pytest

import taskspace as ts


@pytest.fixture(scope="module")
def regulation() -> tuple[ts.Result, ts.TaskSpaceController]:
    arm = ts.Arm.two_link()
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose"), "transpose")
    return ts.simulate(ts.Plant(arm), ctrl, target, 3.0, 1e-3, q0), ctrl


def test_stabilization_reaches_zero_steady_state_error(
    regulation: tuple[ts.Result, ts.TaskSpaceController],
) -> None:
    """Section 5 conclusion: in regulation (q constant at equilibrium) e → 0."""
    res, ctrl = regulation
    rep = ts.stability.evaluate(res, ctrl)
    assert np.linalg.norm(res.error[-1]) < 1e-4
    assert rep.V[-1] < 1e-6 * rep.V[0]
    # at the equilibrium j⁻ᵀ = 0 (q constant), so the vector of (30) vanishes
    assert rep.norm_j_dot_u[-1] < 1e-4 * rep.norm_j_dot_u.max()


def test_conditions_restate_v_dot_le_zero(
    regulation: tuple[ts.Result, ts.TaskSpaceController],
) -> None:
    """(27): V̇ = −ėᵀK̂_P ė + ėᵀ v̇ — the evaluated terms reproduce the finite-difference V̇."""
    res, ctrl = regulation
    rep = ts.stability.evaluate(res, ctrl)
    resid = rep.V_dot - (rep.drive - rep.dissipation)
    assert np.abs(resid[5:-5]).max() < 0.01 * np.abs(rep.V_dot).max()
    # (28) holds exactly where the reconstructed V̇ = drive − dissipation is ≤ 0
    np.testing.assert_array_equal(
        rep.holds_28, rep.drive - rep.dissipation <= 1e-9 * (1 + np.abs(rep.dissipation))
    )
    frac = rep.fraction()
    assert set(frac) == {"28", "29", "30", "31"}
    assert all(0.0 <= f <= 1.0 for f in frac.values())
    assert "condition (28) holds on" in rep.summary()


def test_report_shapes_and_error_path(
    regulation: tuple[ts.Result, ts.TaskSpaceController],
) -> None:
    res, ctrl = regulation
    rep = ts.stability.evaluate(res, ctrl)
    n = res.t.size
    for field in ("V", "V_dot", "dissipation", "drive", "holds_28", "holds_31"):
        assert getattr(rep, field).shape == (n,)
    assert (rep.V >= 0).all()
    other = ts.TaskSpaceController(ts.Arm.from_example("ur5"), ts.PID(1.0))
    with pytest.raises(ts.DimensionError, match="does not match"):
        ts.stability.evaluate(res, other)


def test_tracking_violates_31_while_the_path_moves() -> None:
    """Section 5: in tracking q is not constant, there is "no guaranty to satisfy (31)", and
    the tracking error is not zero. Along a moving path (31) fails at most samples, j⁻ᵀu is
    large; once the path stops the error and j⁻ᵀu fall towards zero."""
    arm = ts.Arm.two_link(1.0, 0.5)
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose"), "transpose")
    traj = ts.trajectories.paper_two_link(1.0, 0.5, 2.0)
    q0 = ts.trajectories.paper_two_link_start_q(1.0, 0.5)
    res = ts.simulate(ts.Plant(arm), ctrl, traj, 3.0, 1e-3, q0)
    rep = ts.stability.evaluate(res, ctrl)
    moving, resting = (res.t > 0.1) & (res.t < 1.9), res.t > 2.9
    err = np.linalg.norm(res.error, axis=1)
    assert rep.holds_31[moving].mean() < 0.2
    assert err[moving].max() > 1e-3  # tracking error is not zero
    assert err[-1] < 0.2 * err[moving].max()  # ... but regulation drives it down
    assert rep.norm_j_dot_u[resting].max() < 1e-3 * rep.norm_j_dot_u[moving].max()
    assert rep.fraction()["31"] == pytest.approx(np.mean(rep.holds_31))


@pytest.mark.parametrize("mapping", ["transpose", "inverse", "dls"])
def test_reconstructed_pid_output_satisfies_27_for_every_mapping(mapping: str) -> None:
    """v = T(J)⁺ u recovers the PID output, so V̇ = ėᵀv̇ − ėᵀK̂_P ė (27) holds numerically;
    with a wrong reconstruction (J⁻ᵀ u under J⁻¹) it does not."""
    arm = ts.Arm.two_link()
    q0 = np.array([0.3, 1.2])
    target = arm.task_position(np.array([0.5, 0.9]))
    ctrl = ts.TaskSpaceController(arm, ts.gains.suggest(arm, mapping), mapping)
    res = ts.simulate(ts.Plant(arm), ctrl, target, 1.0, 1e-3, q0)
    rep = ts.stability.evaluate(res, ctrl)
    resid = rep.V_dot - (rep.drive - rep.dissipation)
    assert np.abs(resid[20:-5]).max() < 0.01 * np.abs(rep.V_dot).max()  # past the step
    if mapping == "inverse":  # the paper's J⁻ᵀ reading applied to a J⁻¹ loop is wrong
        wrong = ts.TaskSpaceController(arm, ctrl.pid, "transpose")
        bad = ts.stability.evaluate(res, wrong)
        resid = bad.V_dot - (bad.drive - bad.dissipation)
        assert np.abs(resid[20:-5]).max() > 0.05 * np.abs(bad.V_dot).max()
