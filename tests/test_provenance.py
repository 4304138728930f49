"""meta["run"]: a structured description from which ts.rerun reproduces a run bit for bit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import taskspace as ts

Q0 = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])
SERIES = ("t", "q", "v", "x", "x_des", "error", "torque", "voltage", "current", "x_measured")


pytestmark = pytest.mark.filterwarnings("ignore:camera gave no finite:UserWarning")


@pytest.fixture(scope="module")
def ur5_run() -> ts.Result:
    """UR5 with link errors, motors, DLS with damping, joint damping and a noisy camera."""
    true = ts.Arm.from_example("ur5", ee="tool0").with_link_errors(std=(2e-3, 2e-3), seed=4)
    model = ts.Arm.from_example("ur5", ee="tool0")
    motors = [ts.DCMotor.paper_default()] * 6
    traj = ts.trajectories.Circle(
        center=model.task_position(Q0), radius=0.05, period=2.0, plane="xy"
    )
    pid = ts.gains.suggest(model, "dls", motors=motors, dt=1e-3)
    ctrl = ts.TaskSpaceController(
        model, pid, mapping=ts.DampedLeastSquares(damping=0.02), joint_damping=0.5
    )
    sensors = ts.Sensors(camera_noise=1e-4, camera_dropout=0.1, seed=7)
    return ts.simulate(ts.Plant(true, motors), ctrl, traj, 0.1, 1e-3, q0=Q0, sensors=sensors)


def test_rerun_from_the_saved_file_is_bit_for_bit(ur5_run: ts.Result, tmp_path: Path) -> None:
    path = ur5_run.save(tmp_path / "run.npz")
    again = ts.rerun(path)  # from the file alone
    for name in SERIES:
        np.testing.assert_array_equal(getattr(again, name), getattr(ur5_run, name), err_msg=name)
    ts.Result.load(path).rerun()  # check=True: raises on any difference


def test_meta_holds_the_run_as_numbers(ur5_run: ts.Result) -> None:
    run = ur5_run.meta["run"]
    assert run["reproducible"] and run["not_reproducible_because"] == []
    ctrl = run["controller"]
    assert ctrl["class"] == "taskspace.controller.TaskSpaceController"
    pid = ctrl["args"]["pid"]["args"]
    assert isinstance(pid["kp"]["array"], float) and pid["kp"]["array"] > 0
    assert ctrl["args"]["mapping"]["args"]["damping"] == 0.02
    assert ctrl["args"]["joint_damping"] == 0.5
    motors = run["plant"]["args"]["motors"]["list"]
    assert (
        len(motors) == 6
        and motors[0]["args"]["gear_ratio"] == ts.DCMotor.paper_default().gear_ratio
    )
    assert run["sensors"]["args"]["seed"] == 7 and run["sensors"]["args"]["camera_noise"] == 1e-4
    assert run["q0"] == Q0.tolist() and run["dt"] == 1e-3 and run["integrator"] == "semi-implicit"
    assert run["trajectory"]["args"]["radius"] == 0.05
    arm = run["plant"]["args"]["true_arm"]["arm"]
    assert arm["ee"] == "tool0" and len(arm["model_sha256"]) == 64 and arm["source_sha256"]
    assert set(run["versions"]) >= {"taskspace", "pinocchio", "numpy", "python"}
    errors = run["link_errors"]
    assert errors[0]["joint"] == "shoulder_pan_joint"
    offsets = np.array([e["translation"] for e in errors])
    assert 1e-4 < np.abs(offsets).max() < 1e-2  # σ = 2 mm placement errors
    json.dumps(ur5_run.meta)  # all of it is JSON


def test_plant_effect_switches_are_kept() -> None:
    arm = ts.Arm.from_example("panda", ee="panda_hand")  # URDF damping 0.003
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=10.0))
    plant = ts.Plant(arm, damping=False, stops=False)
    res = ts.simulate(plant, ctrl, arm.task_position(q0), 0.05, q0=q0)
    args = res.meta["run"]["plant"]["args"]
    assert (args["damping"], args["friction"], args["stops"]) == (False, True, False)
    np.testing.assert_array_equal(res.rerun().q, res.q)


def test_no_link_errors_means_zero_offsets() -> None:
    arm = ts.Arm.two_link()
    res = ts.simulate(ts.Plant(arm), ts.TaskSpaceController(arm, ts.PID(kp=50.0)), [1.0, 0.6], 0.01)
    assert all(e["translation"] == [0.0, 0.0, 0.0] for e in res.meta["run"]["link_errors"])
    again = res.rerun()
    np.testing.assert_array_equal(again.q, res.q)


class Mine(ts.Controller):
    def reset(self, plant: object) -> None:
        self.output = "torque"

    def step(self, meas: ts.Measurement, ref: object, dt: float) -> np.ndarray:
        return np.zeros(2)


def test_what_cannot_be_described_is_said(tmp_path: Path) -> None:
    arm = ts.Arm.two_link()
    res = ts.simulate(ts.Plant(arm), Mine(), [1.0, 0.6], 0.01)
    run = res.meta["run"]
    assert not run["reproducible"]
    assert "controller" in run["not_reproducible_because"][0]
    assert "not a taskspace class" in run["not_reproducible_because"][0]
    with pytest.raises(ts.ParameterError, match=r"cannot be reproduced.*not a taskspace class"):
        ts.rerun(res)
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=5.0))
    unseeded = ts.simulate(
        ts.Plant(arm), ctrl, [1.0, 0.6], 0.01, sensors=ts.Sensors(camera_noise=1e-3)
    )
    with pytest.raises(ts.ParameterError, match="seeded with None"):
        unseeded.rerun()
    with pytest.raises(ts.ParameterError, match="no run description"):
        ts.rerun({"dt": 1e-3})


def test_damaged_or_foreign_descriptions(ur5_run: ts.Result) -> None:
    meta = json.loads(json.dumps(ur5_run.meta))
    meta["run"]["plant"]["args"]["true_arm"]["arm"]["model"] += " "
    with pytest.raises(ts.FileFormatError, match="does not match its SHA-256"):
        ts.rerun(meta)
    meta = json.loads(json.dumps(ur5_run.meta))
    meta["run"]["trajectory"]["class"] = "os.system"
    with pytest.raises(ts.FileFormatError, match="not a taskspace class"):
        ts.rerun(meta)
    meta = json.loads(json.dumps(ur5_run.meta))
    meta["run"]["trajectory"]["args"]["wrong"] = 1
    with pytest.raises(ts.FileFormatError, match="cannot rebuild"):
        ts.rerun(meta)


def test_check_catches_a_different_rerun(ur5_run: ts.Result) -> None:
    tampered = ts.Result(
        **{n: getattr(ur5_run, n).copy() for n in ts.result._ARRAYS}, meta=ur5_run.meta
    )
    tampered.q[5, 2] += 1e-12
    with pytest.raises(
        ts.SimulationError, match="differs from the stored run in 'q' first at sample 5"
    ):
        tampered.rerun()


def test_mujoco_runs_rerun_too() -> None:
    pytest.importorskip("mujoco")
    from taskspace.plants import MuJoCoPlant

    arm = ts.Arm.two_link()
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=50.0, kd=5.0))
    res = ts.simulate(MuJoCoPlant(arm, limits=False), ctrl, [1.0, 0.6], 0.02, integrator="rk4")
    assert res.meta["run"]["plant"]["args"]["limits"] is False
    np.testing.assert_array_equal(res.rerun().q, res.q)


def test_a_description_naming_the_wrong_kind_of_object_is_refused(ur5_run: ts.Result) -> None:
    """Each rebuilt part must be what simulate takes: a plant, a Controller, a Trajectory."""
    run = json.loads(json.dumps(ur5_run.meta["run"]))
    for part, stand_in, expected in (
        ("plant", "sensors", "lacks arm, nq, nv"),
        ("controller", "trajectory", "where a controller"),
        ("trajectory", "sensors", "where a taskspace.Trajectory"),
        ("sensors", "trajectory", "where a taskspace.Sensors"),
    ):
        meta = {"run": {**run, part: run[stand_in]}}
        with pytest.raises(ts.FileFormatError, match=expected):
            ts.rerun(meta)
