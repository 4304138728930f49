"""Calibration on realistic data: convergence at the noise floor, outliers, advice, limits."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import taskspace as ts
from taskspace.description.examples import robots_dir

SIGMA = 5e-5  # camera noise [m] (0.05 mm)
ERRORS = (1e-3, np.deg2rad(0.1))  # 1 mm / 0.1° on every placement


FILES = {
    "talos": ("talos_data/robots/talos_left_arm.urdf", None),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
}


def load(name: str) -> ts.Arm:
    """An example-robot-data arm from its own file (Talos: <mimic> on fixed joints ignored)."""
    file, ee = FILES[name]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "(?s).*is fixed: its <mimic>", ts.UrdfWarning)
        return ts.Arm.from_urdf(robots_dir() / file, ee)


def measure(true: ts.Arm, n: int, seed: int, sigma: float = 0.0):
    rng = np.random.default_rng(seed)
    q = np.array([true.random_configuration(rng) for _ in range(n)])
    x = np.array([true.frame_placement(qk).translation for qk in q])
    return q, x + rng.normal(0.0, sigma, x.shape)


def held_out_rms(fit_arm: ts.Arm, true: ts.Arm, seed: int = 99, n: int = 200) -> float:
    q, x = measure(true, n, seed)
    p = np.array([fit_arm.frame_placement(qk).translation for qk in q])
    return float(np.sqrt(np.mean(np.sum((p - x) ** 2, axis=1))))


@pytest.fixture(scope="module")
def talos() -> ts.Arm:
    return load("talos")


@pytest.mark.parametrize("name", ["talos", "kinova"])
def test_noisy_data_converge_at_the_noise_floor(name: str) -> None:
    """Acceptance: 1 mm / 0.1° errors, 0.05 mm noise, 300 poses → a few iterations, < 0.1 mm."""
    arm = load(name)
    true = arm.with_link_errors(std=ERRORS, seed=1)
    q, x = measure(true, 300, seed=2, sigma=SIGMA)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.IdentificationWarning)
        fit = ts.identify.kinematics(arm, q, x)
    assert fit.converged and fit.extra["iterations"] <= 8
    assert held_out_rms(arm, true) > 1e-3  # the errors matter before calibration
    assert held_out_rms(fit.arm, true) < 1e-4
    # residual RMS ≈ σ √3 · √(1 − r/m): the noise floor, not round-off
    expected = SIGMA * np.sqrt(3 * (1 - fit.rank / (3 * len(q))))
    assert fit.residual_rms == pytest.approx(expected, rel=0.1)
    assert fit.outliers == ()


def test_max_iterations_returns_best_fit_with_warning(talos: ts.Arm) -> None:
    true = talos.with_link_errors(std=ERRORS, seed=3)
    q, x = measure(true, 100, seed=4, sigma=SIGMA)
    with pytest.warns(ts.IdentificationWarning, match="no convergence in 1 iterations"):
        fit = ts.identify.kinematics(talos, q, x, max_iterations=1)
    assert not fit.converged
    assert "NOT converged" in fit.summary()
    nominal = np.array([talos.frame_placement(qk).translation for qk in q])
    nominal_rms = np.sqrt(np.mean(np.sum((nominal - x) ** 2, axis=1)))
    assert fit.residual_rms < 0.2 * nominal_rms  # the work is kept: one step already helps
    full = ts.identify.kinematics(talos, q, x)
    assert full.converged and full.residual_rms < fit.residual_rms


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
def test_robust_loss_rejects_gross_outliers(talos: ts.Arm, loss: str) -> None:
    """Acceptance: 5 % of the samples 10 mm off: held-out within 2× of the clean fit."""
    true = talos.with_link_errors(std=ERRORS, seed=5)
    q, x = measure(true, 300, seed=6, sigma=SIGMA)
    rng = np.random.default_rng(7)
    bad = np.sort(rng.choice(len(q), 15, replace=False))
    direction = rng.normal(size=(15, 3))
    dirty = x.copy()
    dirty[bad] += 1e-2 * direction / np.linalg.norm(direction, axis=1, keepdims=True)
    clean = held_out_rms(ts.identify.kinematics(talos, q, x).arm, true)
    plain = held_out_rms(ts.identify.kinematics(talos, q, dirty).arm, true)
    fit = ts.identify.kinematics(talos, q, dirty, loss=loss)
    robust = held_out_rms(fit.arm, true)
    assert plain > 2.0 * clean  # least squares is dragged by the outliers
    assert robust < 2.0 * clean
    assert fit.outliers == tuple(int(i) for i in bad)
    assert fit.extra["noise_sigma"] == pytest.approx(SIGMA, rel=0.25)
    assert "15 outlier sample(s)" in fit.summary()
    # the outliers carry little weight, the inliers full weight
    weights = np.asarray(fit.extra["weights"])
    assert weights[bad].max() < 0.2 and np.median(np.delete(weights, bad)) > 0.8


def test_robust_loss_with_a_given_scale(talos: ts.Arm) -> None:
    true = talos.with_link_errors(std=ERRORS, seed=8)
    q, x = measure(true, 200, seed=9, sigma=SIGMA)
    x[[3, 50]] += [0.01, 0.0, 0.0]
    fit = ts.identify.kinematics(talos, q, x, loss="huber", loss_scale=2e-4)
    assert fit.outliers == (3, 50)
    assert held_out_rms(fit.arm, true) < 1e-4


def test_millimetres_are_named(talos: ts.Arm) -> None:
    q, x = measure(talos, 60, seed=10)
    with pytest.raises(ts.IdentificationError, match="millimetres"):
        ts.identify.kinematics(talos, q, 1000.0 * x)


def test_wrong_end_effector_frame_is_named(talos: ts.Arm) -> None:
    """Data of the elbow fitted with the gripper as ee: the warning names the elbow frame."""
    q, _ = measure(talos, 80, seed=11)
    elbow = talos.model.getFrameId("arm_left_4_link")
    data = talos.model.createData()
    x = []
    for qk in q:
        pin.framesForwardKinematics(talos.model, data, qk)
        x.append(data.oMf[elbow].translation.copy())
    with pytest.warns(ts.IdentificationWarning, match="arm_left_4"):
        ts.identify.kinematics(talos, q, np.array(x))


def test_bad_options(talos: ts.Arm) -> None:
    q, x = measure(talos, 30, seed=12)
    with pytest.raises(ts.ParameterError, match="loss must be one of"):
        ts.identify.kinematics(talos, q, x, loss="cauchy")
    with pytest.raises(ts.ParameterError, match="loss_scale"):
        ts.identify.kinematics(talos, q, x, loss="huber", loss_scale=-1.0)
    with pytest.raises(ts.ParameterError, match="max_iterations"):
        ts.identify.kinematics(talos, q, x, max_iterations=0)


def test_poorly_spread_poses_are_named(talos: ts.Arm) -> None:
    """Poses within ±0.01 rad of one configuration: the warning says to spread them."""
    true = talos.with_link_errors(std=ERRORS, seed=13)
    rng = np.random.default_rng(14)
    centre = talos.random_configuration(rng)
    q = centre + rng.uniform(-0.01, 0.01, (60, talos.nq))
    x = np.array([true.frame_placement(qk).translation for qk in q])
    with pytest.warns(ts.IdentificationWarning, match="select_poses"):
        fit = ts.identify.kinematics(talos, q, x)
    assert fit.condition_number > 1e5
    spread, _ = measure(true, 60, seed=15)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.IdentificationWarning)
        ts.identify.kinematics(
            talos, spread, np.array([true.frame_placement(k).translation for k in spread])
        )
