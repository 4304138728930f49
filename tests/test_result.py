"""Result: error norms, npz round trip, CSV export, lazy plotting."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts


def synthetic(n: int = 5) -> ts.Result:
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    x = rng.normal(size=(n, 2))
    x_des = x + np.array([[3.0, 4.0]] * n) * np.arange(n)[:, None]  # ‖e_k‖ = 5k
    return ts.Result(
        t=t,
        q=rng.normal(size=(n, 2)),
        v=rng.normal(size=(n, 2)),
        x=x,
        x_des=x_des,
        error=x_des - x,
        torque=rng.normal(size=(n, 2)),
        voltage=np.full((n, 2), np.nan),
        current=np.full((n, 2), np.nan),
        det_j=rng.normal(size=n),
        manipulability=rng.random(n),
        x_measured=x.copy(),
        meta={"dt": 1e-3, "arm": "test"},
    )


def test_error_norms() -> None:
    res = synthetic(5)
    np.testing.assert_allclose(res.error_norm, [0, 5, 10, 15, 20])
    assert res.max_error() == pytest.approx(20.0)
    assert res.rms_error() == pytest.approx(np.sqrt(np.mean(np.array([0, 5, 10, 15, 20.0]) ** 2)))
    assert "max_error=20" in repr(res)
    assert len(res.truncated(3)) == 3 and res.truncated(3).max_error() == pytest.approx(10.0)


def test_rows_must_match_time() -> None:
    res = synthetic(4)
    with pytest.raises(ts.DimensionError, match=r"Result\.q must have 4 rows"):
        ts.Result(**{**res.__dict__, "q": np.zeros((3, 2))})


def test_npz_round_trip(tmp_path: Path) -> None:
    res = synthetic(6)
    path = res.save(tmp_path / "run.npz")
    back = ts.Result.load(path)
    for name in ("t", "q", "v", "x", "x_des", "error", "torque", "det_j", "manipulability"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    assert np.isnan(back.voltage).all()
    assert back.meta == res.meta


def test_load_refuses_other_npz(tmp_path: Path) -> None:
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ts.ParameterError, match="not a taskspace Result file"):
        ts.Result.load(tmp_path / "other.npz")


def test_csv_export(tmp_path: Path) -> None:
    res = synthetic(4)
    path = res.to_csv(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:5] == ["t", "q0", "q1", "v0", "v1"]
    assert "det_j" in header and "manipulability" in header and "x_des1" in header
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (4, len(header))
    np.testing.assert_allclose(data[:, header.index("error1")], res.error[:, 1], rtol=1e-9)


def test_simulated_result_round_trip(tmp_path: Path) -> None:
    arm = ts.Arm.two_link()
    plant = ts.Plant(arm, [ts.DCMotor.paper_default()] * 2)

    class Hold(ts.Controller):
        def reset(self, plant: ts.Plant) -> None:
            self.output = "voltage"

        def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
            return np.array([3.0, 1.0])

    res = ts.simulate(plant, Hold(), np.zeros(2), 0.05, q0=[0.3, 0.5])
    back = ts.Result.load(res.save(tmp_path / "sim"))  # suffix added by numpy
    np.testing.assert_array_equal(back.current, res.current)
    # motor plants: h <= MOTOR_SUBSTEP (0.5 ms) per 1 ms period, so two substeps
    assert back.meta["substeps"] == res.meta["substeps"] == ts.stepper.default_substeps(plant, 1e-3)
    assert back.meta["substeps"] == 2
    assert back.meta["output"] == "voltage"


def test_plot_writes_a_figure(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    res = synthetic(20)
    fig = res.plot(tmp_path / "run.png")
    assert (tmp_path / "run.png").stat().st_size > 1000
    assert len(fig.axes) == 6


def test_matplotlib_is_not_imported_by_the_library() -> None:
    code = "import sys, taskspace; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
