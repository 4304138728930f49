"""The `taskspace` command line: every command on a small case, exit codes, --out confinement."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli import main
from taskspace.cli.identify import read_samples_csv
from taskspace.verdict import STATUSES


def run(*argv: str) -> int:
    return main(list(argv))


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """Run in an empty working folder, to check nothing is written outside --out."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    yield cwd
    assert list(cwd.iterdir()) == [], "a command wrote outside --out"


def _two_link_csv(path, n=12, scale=(1.03, 0.98)):
    true_arm = ts.Arm.two_link().with_link_errors(length_scale=list(scale))
    rng = np.random.default_rng(4)
    q = np.array([true_arm.random_configuration(rng) for _ in range(n)])
    x = np.array([true_arm.task_position(qi) for qi in q])
    np.savetxt(path, np.hstack([q, x]), delimiter=",", header="q0,q1,x0,x1", comments="")
    return path


def test_paper(tmp_path, elsewhere, capsys):
    out = tmp_path / "paper"
    assert (
        run(
            "paper",
            "--out",
            str(out),
            "--l2",
            "0.5",
            "--readings",
            "g_model",
            "--duration",
            "0.5",
            "--hold",
            "0.1",
            "--offset",
            "0",
            "--stability-step",
            "0.25",
            "--workers",
            "1",
            "--quiet",
            "--save-results",
        )
        == 0
    )
    # Figs. 5, 6, 7, the readings grid; then stability and identification
    assert len(list(out.glob("fig*_l2_0.5m.png"))) == 4
    assert (out / "stability_l2_0.5m.png").is_file()
    assert (out / "identification_l2_0.5m.png").is_file()
    assert len(list(out.glob("run_*.npz"))) == 3 + 6  # 3 cases, 2 cases x 3 models
    header = next(csv.reader((out / "paper_table.csv").open()))
    assert header[:3] == ["l2_m", "case", "mapping"]
    printed = capsys.readouterr().out
    assert "set 1, J⁻¹" in printed and "Verdicts" in printed and "Identification" in printed
    assert printed.startswith((out / "paper_table.md").read_text())  # the report, then a line


def test_paper_bad_offset(tmp_path, elsewhere, capsys):
    assert run("paper", "--out", str(tmp_path / "p"), "--offset", "-0.1", "--quiet") == 2
    assert "--offset" in capsys.readouterr().err


@pytest.mark.parametrize("trajectory", ["circle", "line", "fixed"])
def test_simulate_two_link(tmp_path, elsewhere, trajectory, capsys):
    out = tmp_path / "sim"
    assert (
        run(
            "simulate",
            "--two-link",
            "--trajectory",
            trajectory,
            "--size",
            "0.05",
            "--duration",
            "0.5",
            "--out",
            str(out),
            "--name",
            "run",
            "--quiet",
        )
        == 0
    )
    res = ts.Result.load(out / "run.npz")
    assert len(res) == 501 and np.isfinite(res.error).all()
    assert res.x.shape[1] == 2  # task xy
    assert (out / "run.png").stat().st_size > 1000
    header = (out / "run.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],q.joint1 [rad],q.joint2 [rad],")
    assert "peak error" in capsys.readouterr().out


def test_simulate_example_with_motors_and_link_errors(tmp_path, elsewhere):
    out = tmp_path / "ur5"
    assert (
        run(
            "simulate",
            "--example",
            "ur5",
            "--mapping",
            "dls",
            "--motors",
            "--placement-std",
            "0.003",
            "--duration",
            "0.3",
            "--out",
            str(out),
            "--quiet",
        )
        == 0
    )
    res = ts.Result.load(out / "simulate.npz")
    assert np.isfinite(res.voltage).all() and res.max_error() < 0.05


def test_simulate_urdf(tmp_path, elsewhere):
    urdf = ts.Arm.two_link().to_urdf(tmp_path / "arm.urdf")
    out = tmp_path / "u"
    assert (
        run(
            "simulate",
            "--urdf",
            str(urdf),
            "--ee",
            "tip",
            "--task",
            "xy",
            "--mapping",
            "inverse",
            "--duration",
            "0.3",
            "--out",
            str(out),
            "--quiet",
        )
        == 0
    )
    assert (out / "simulate.npz").is_file()


def test_compare(tmp_path, elsewhere, capsys):
    out = tmp_path / "cmp"
    assert (
        run(
            "compare",
            "--example",
            "panda",
            "--duration",
            "0.3",
            "--mapping",
            "inverse",
            "transpose",
            "--out",
            str(out),
            "--quiet",
        )
        == 0
    )
    rows = list(csv.reader((out / "compare.csv").open()))
    assert rows[0][0] == "mapping" and [r[0] for r in rows[1:]] == ["inverse", "transpose"]
    assert rows[0][-2:] == ["status", "message"]
    assert rows[1][-2].startswith("refused") and rows[2][-2] in STATUSES, rows[2]
    assert rows[2][-1]  # the numbers behind the status
    assert "| transpose |" in (out / "compare.md").read_text()


def test_identify_two_link(tmp_path, elsewhere):
    data = _two_link_csv(tmp_path / "samples.csv")
    out = tmp_path / "id"
    assert run("identify", "--two-link", "--csv", str(data), "--out", str(out)) == 0
    arm = ts.Arm.from_urdf(out / "identified.urdf", ee="tip", task="xy")
    q = np.array([0.3, 0.7])
    expected = ts.Arm.two_link().with_link_errors(length_scale=[1.03, 0.98]).task_position(q)
    np.testing.assert_allclose(arm.task_position(q), expected, atol=1e-9)
    assert "L1" in (out / "identified_report.txt").read_text()


def test_identify_example(tmp_path, elsewhere):
    nominal = ts.Arm.from_example("ur5")
    true_arm = nominal.with_link_errors(std=(0.002, 0.002), seed=2)
    rng = np.random.default_rng(5)
    q = np.array([true_arm.random_configuration(rng) for _ in range(40)])
    x = np.array([true_arm.task_position(qi) for qi in q])
    names = [f"q{i}" for i in range(6)] + ["x0", "x1", "x2"]
    np.savetxt(
        tmp_path / "s.csv", np.hstack([q, x]), delimiter=",", header=",".join(names), comments=""
    )
    out = tmp_path / "id"
    assert (
        run(
            "identify",
            "--example",
            "ur5",
            "--csv",
            str(tmp_path / "s.csv"),
            "--out",
            str(out),
            "--name",
            "ur5_fit",
        )
        == 0
    )
    fitted = ts.Arm.from_urdf(out / "ur5_fit.urdf", ee="tool0")
    q_test = true_arm.random_configuration(rng)
    err = np.linalg.norm(fitted.task_position(q_test) - true_arm.task_position(q_test))
    assert err < 1e-6


def test_read_samples_csv_columns_by_name(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("x1,q1,x0,q0\n4,2,3,1\n")
    q, x = read_samples_csv(path)
    np.testing.assert_array_equal(q, [[1.0, 2.0]])
    np.testing.assert_array_equal(x, [[3.0, 4.0]])


# ----------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--two-link", "--mapping", "bogus", "--out", "o"],
        ["simulate", "--two-link"],  # --out missing
        ["nonsense"],
    ],
)
def test_argparse_usage_errors_exit_2(argv, elsewhere, capsys):
    with pytest.raises(SystemExit) as exc:
        run(*argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("taskspace: error: ") and err.count("\n") == 1, err
    assert "--help" in err


def test_no_command_prints_help(capsys):
    assert run() == 2
    assert "paper" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["simulate", "compare", "identify"])
def test_out_escape_refused(tmp_path, command, capsys):
    out = tmp_path / "out"
    argv = [command, "--two-link", "--out", str(out), "--name", "../escaped", "--quiet"]
    if command == "identify":
        argv += ["--csv", str(_two_link_csv(tmp_path / "s.csv"))]
    assert run(*argv) == 2
    err = capsys.readouterr().err
    assert "outside --out" in err and "Traceback" not in err
    assert not list(tmp_path.glob("escaped*"))


def test_absolute_name_refused(tmp_path, capsys):
    assert (
        run("simulate", "--two-link", "--out", str(tmp_path / "o"), "--name", str(tmp_path / "abs"))
        == 2
    )
    assert "outside --out" in capsys.readouterr().err


def test_missing_files_and_arm_exit_2(tmp_path, capsys):
    out = str(tmp_path / "o")
    assert run("simulate", "--urdf", str(tmp_path / "none.urdf"), "--out", out) == 2
    assert "does not exist" in capsys.readouterr().err
    assert run("simulate", "--out", out) == 2
    assert "choose the arm" in capsys.readouterr().err
    assert run("identify", "--two-link", "--csv", str(tmp_path / "none.csv"), "--out", out) == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert run("identify", "--two-link", "--csv", str(bad), "--out", out) == 2
    assert "q0, q1" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert run("paper", "--out", str(tmp_path / "file")) == 2


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("taskspace: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", "--example", "nosuch"], "taskspace examples"),  # bad example name
        (["simulate", "--example", "ur5", "--ee", "nosuch"], "--ee"),  # unknown frame
        (["compare", "--example", "ur5", "--ee", "nosuch"], "--ee"),
        (["sweep", "--example", "nosuch", "--seeds", "1"], "available"),
        (["sweep", "--urdf", "nope.urdf", "--seeds", "1"], "does not exist"),
        (["simulate", "--example", "panda", "--mapping", "inverse"], "square"),  # 3x7 J
        (["simulate", "--two-link", "--duration", "0.0005"], "whole number"),
    ],
)
def test_bad_names_and_values_exit_2_with_one_line(argv, expected, tmp_path, elsewhere, capsys):
    assert run(*argv, "--out", str(tmp_path / "o"), "--quiet") == 2
    assert expected in _one_line_error(capsys)
    assert not (tmp_path / "o" / "sweep.jsonl").exists()  # sweep: refused before any run


def test_bad_csv_exit_2(tmp_path, capsys):
    out = str(tmp_path / "o")
    bad = tmp_path / "nan.csv"
    bad.write_text("q0,q1,x0,x1\n0.1,0.5,nan,0.3\n0.2,0.7,1.3,0.4\n")
    assert run("identify", "--two-link", "--csv", str(bad), "--out", out) == 2
    assert "NaN" in _one_line_error(capsys)
    short = tmp_path / "short.csv"
    short.write_text("q0,q1,x0,x1\n0.1,0.5,1.4\n")
    assert run("identify", "--two-link", "--csv", str(short), "--out", out) == 2
    assert "numbers in all columns" in _one_line_error(capsys)
    wrong = tmp_path / "wrong.csv"  # two position columns for a 3-D position task
    wrong.write_text("q0,q1,q2,q3,q4,q5,x0,x1\n" + "0.1,0.2,0.3,0.4,0.5,0.6,0.1,0.2\n" * 3)
    assert run("identify", "--example", "ur5", "--csv", str(wrong), "--out", out) == 2
    assert "2 position columns" in _one_line_error(capsys)


def test_runtime_failures_exit_1(tmp_path, capsys):
    out = str(tmp_path / "o")
    # a simulation that diverges (absurd gain) is a failure of the run, not of the command line
    argv = ["simulate", "--two-link", "--kp", "1e9", "--duration", "0.3", "--no-limits"]
    assert run(*argv, "--out", out) == 1
    assert "diverged" in _one_line_error(capsys)
    # q2 = 0 in every sample: only l1 + l2 is seen (eq. 11-12)
    q = np.column_stack([np.linspace(0.0, 1.0, 8), np.zeros(8)])
    x = 1.5 * np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0])])
    path = tmp_path / "degenerate.csv"
    np.savetxt(path, np.hstack([q, x]), delimiter=",", header="q0,q1,x0,x1", comments="")
    assert run("identify", "--two-link", "--csv", str(path), "--out", out) == 1
    _one_line_error(capsys)


def test_python_m_and_entry_point(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "taskspace", "--help"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0 and "simulate" in done.stdout
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "taskspace",
            "simulate",
            "--example",
            "panda",
            "--mapping",
            "inverse",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.startswith("taskspace: error: ") and "square" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("command", ["paper", "simulate", "compare", "identify", "sweep"])
def test_help_says_what_it_does_with_an_example_and_what_it_writes(command, capsys):
    with pytest.raises(SystemExit) as exc:
        run(command, "--help")
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "usage:" in text and "examples:" in text and "writes into --out:" in text
    assert f"  taskspace {command} " in text  # a worked command line
    assert "--out" in text and max(len(line) for line in text.splitlines()) <= 100


def test_help_of_examples_command(capsys):
    with pytest.raises(SystemExit) as exc:
        run("examples", "--help")
    assert exc.value.code == 0 and "example-robot-data" in capsys.readouterr().out


def test_examples_command(capsys):
    assert run("examples") == 0
    assert "ur5" in capsys.readouterr().out


def test_sweep(tmp_path, elsewhere, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "--length-error", "0", "0.02", "--seeds", "2", "--duration", "0.2"]
    assert run(*argv, "--scheduler", "serial", "--out", str(out)) == 0
    rows = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert len(rows) == 2 * 2 * 2  # mappings (inverse, transpose) x link errors x seeds
    assert {r["mapping"] for r in rows} == {"inverse", "transpose"}
    assert all(np.isfinite(r["rms_error"]) for r in rows)
    # the exact arm (link error 0) tracks better than one with 2 % link errors, per mapping
    for mapping in ("inverse", "transpose"):
        err = {
            e: [r["rms_error"] for r in rows if r["mapping"] == mapping and r["link_error"] == e]
            for e in (0.0, 0.02)
        }
        assert max(err[0.0]) < min(err[0.02])
    assert (out / "sweep.png").stat().st_size > 1000
    captured = capsys.readouterr()
    assert "median rms_error" in captured.out
    assert "run/s" not in captured.err  # stderr is not a terminal here: no progress bar


def test_sweep_warns_once_about_a_task_taller_than_the_arm(tmp_path, elsewhere, capsys):
    """A 6-row task on 2 joints: one ControlWarning up front, not one per run."""
    argv = ["sweep", "--two-link", "--task", "pose", "--trajectory", "circle"]
    argv += ["--mapping", "transpose", "--length-error", "0", "--seeds", "2", "--duration", "0.1"]
    assert run(*argv, "--scheduler", "serial", "--out", str(tmp_path / "sw")) == 0
    err = capsys.readouterr().err
    assert err.count("at most 2 task directions can be controlled") == 1


def test_simulate_two_link_honours_task(tmp_path, elsewhere):
    out = tmp_path / "p"
    argv = ["simulate", "--two-link", "--task", "position", "--duration", "0.2", "--quiet"]
    assert run(*argv, "--out", str(out)) == 0
    assert ts.Result.load(out / "simulate.npz").x.shape[1] == 3


def test_progress_bar_only_on_a_terminal(tmp_path, monkeypatch, capsys):
    argv = ["simulate", "--two-link", "--duration", "0.2", "--out", str(tmp_path / "o")]
    assert run(*argv) == 0  # captured stderr is not a terminal: no bar
    assert "step/s" not in capsys.readouterr().err
    monkeypatch.setattr("taskspace.cli._common.stderr_is_terminal", lambda: True)
    assert run(*argv) == 0
    assert "step/s" in capsys.readouterr().err
    assert run(*argv, "--quiet") == 0
    assert "step/s" not in capsys.readouterr().err


# ---------------------------------------------------------------- tryout findings (round 2)
EXAMPLE_ROBOTS = sorted(
    __import__("taskspace.description.examples", fromlist=["EXAMPLES"]).EXAMPLES
)


@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
@pytest.mark.parametrize("robot", EXAMPLE_ROBOTS)
def test_simulate_defaults_work_on_every_example_robot(robot, tmp_path, elsewhere):
    """Defaults (auto joint damping) stay finite and track the 5 cm circle."""
    out = tmp_path / robot
    assert (
        run("simulate", "--example", robot, "--duration", "0.5", "--quiet", "--out", str(out)) == 0
    )
    res = ts.Result.load(out / "simulate.npz")
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.torque))
    assert res.max_error() < 0.1  # [m]: the circle's diameter; D = 1 diverged to 1e8 here


@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
def test_auto_joint_damping_is_stable_at_dt():
    """D = 0 without self-motion; else D dt / λ_min(M) ≤ 0.5 (the explicit damping loop)."""
    assert ts.gains.joint_damping(ts.Arm.two_link(), 1e-3) == 0.0
    for robot in ("so101", "xarm7", "ur5", "panda"):
        arm = ts.Arm.from_example(robot)
        d = ts.gains.joint_damping(arm, 1e-3)
        lam = np.linalg.eigvalsh(arm.mass_matrix(arm.neutral()))[0]
        assert 0.0 < d <= 1.0 and d * 1e-3 / lam <= 0.5 + 1e-12
    assert ts.gains.joint_damping(ts.Arm.from_example("ur5"), 1e-3) == 1.0  # the old default


def test_divergence_hint_names_cli_options(tmp_path, capsys):
    argv = ["simulate", "--example", "so101", "--joint-damping", "1", "--duration", "0.1"]
    argv.append("--no-limits")  # the limits' brake keeps this run from blowing up
    assert run(*argv, "--quiet", "--out", str(tmp_path)) == 1  # bounded by the stops, still failed
    warning, err = capsys.readouterr().err.splitlines()  # the limits it broke, then the error
    assert warning.startswith("taskspace: warning: joint limits:") and "Traceback" not in err
    assert err.startswith("taskspace: error: the run diverged")
    assert "--dt" in err and "--joint-damping" in err
    assert (tmp_path / "simulate.npz").is_file()  # nothing is lost


@pytest.mark.parametrize("option", ["--duration", "--dt"])
def test_compare_refuses_non_positive_times(option, tmp_path, capsys):
    assert run("compare", option, "-1", "--out", str(tmp_path), "--quiet") == 2
    assert option in _one_line_error(capsys)


def test_compare_default_skips_inverse_on_rectangular_j(tmp_path, capsys):
    assert run("compare", "--duration", "0.3", "--quiet", "--out", str(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "inverse: not applicable, J is 3x6" in out
    assert "refused" not in (tmp_path / "compare.md").read_text()


def test_compare_two_link_starts_near_not_at_the_singularity(tmp_path):
    argv = ["compare", "--two-link", "--mapping", "inverse", "--duration", "0.5", "--quiet"]
    assert run(*argv, "--out", str(tmp_path)) == 0
    row = next(csv.DictReader((tmp_path / "compare.csv").open()))
    assert row["status"] not in ("singular", "diverged"), row  # J⁻¹ used to stop at t = 0
    assert 0 < float(row["min_manipulability"]) < 0.5


def _ur5_csv(path, n=40, noise=1e-5):
    nominal = ts.Arm.from_example("ur5")
    true_arm = nominal.with_link_errors(std=(0.002, 0.002), seed=2)
    rng = np.random.default_rng(5)
    q = np.array([true_arm.random_configuration(rng) for _ in range(n)])
    x = np.array([true_arm.task_position(qi) for qi in q]) + rng.normal(0, noise, (n, 3))
    names = [f"q{i}" for i in range(6)] + ["x0", "x1", "x2"]
    np.savetxt(path, np.hstack([q, x]), delimiter=",", header=",".join(names), comments="")
    return path


def test_identify_report_shows_errors_of_determined_parameters(tmp_path, capsys):
    """Rank 27 of 42 on the UR5 → 27+ parameters with ±, few 'fixed'."""
    data = _ur5_csv(tmp_path / "s.csv")
    assert run("identify", "--example", "ur5", "--csv", str(data), "--out", str(tmp_path)) == 0
    report = (tmp_path / "identified_report.txt").read_text()
    rank = int(report.split("rank ")[1].split(" ")[0])
    lines = [ln for ln in report.splitlines() if " = " in ln]
    assert len(lines) == 42 and rank == 27
    with_std = [ln for ln in lines if "±" in ln]
    fixed = [ln for ln in lines if "fixed" in ln]
    assert len(with_std) >= rank and len(with_std) + len(fixed) == 42
    assert all(float(ln.split("± ")[1].split()[0]) > 0 for ln in with_std)


def _write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


@pytest.mark.parametrize(
    ("argv", "header", "expected"),
    [
        (["--two-link"], ["q0", "q1", "q2", "x0", "x1"], "3 joint columns"),
        (["--two-link"], ["q1", "q2", "x1", "x2"], "numbered from 0"),
        (["--two-link", "--task", "pose"], ["q0", "q1", "x0", "x1"], "--task must be xy"),
        (["--example", "ur5", "--task", "pose"], [f"q{i}" for i in range(6)] + ["x0"], "pose"),
        (["--example", "ur5"], [f"q{i}" for i in range(6)] + ["x0", "x1"], "--task xy"),
        (["--example", "double_pendulum_continuous"], ["q0", "x0", "x1", "x2"], "cos θ, sin θ"),
    ],
)
@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
def test_identify_input_mistakes_are_named(argv, header, expected, tmp_path, capsys):
    rows = [[0.1 * (k + 1) * (i + 1) for i in range(len(header))] for k in range(12)]
    data = _write_csv(tmp_path / "s.csv", header, rows)
    code = run("identify", *argv, "--csv", str(data), "--out", str(tmp_path / "o"))
    assert code == 2
    assert expected in _one_line_error(capsys)


@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
def test_identify_continuous_joints_take_angle_columns(tmp_path):
    arm = ts.Arm.from_example("double_pendulum_continuous")
    true_arm = arm.with_link_errors(length_scale=[1.02, 0.97])
    rng = np.random.default_rng(1)
    angles = rng.uniform(-np.pi, np.pi, (30, arm.nv))
    import pinocchio as pin

    x = [
        true_arm.task_position(pin.integrate(arm.model, pin.neutral(arm.model), a)) for a in angles
    ]
    data = tmp_path / "s.csv"
    np.savetxt(data, np.hstack([angles, x]), delimiter=",", header="q0,q1,x0,x1,x2", comments="")
    argv = ["identify", "--example", "double_pendulum_continuous", "--csv", str(data)]
    assert run(*argv, "--out", str(tmp_path / "o")) == 0


def test_identify_help_states_order_frame_and_angles(capsys):
    with pytest.raises(SystemExit):
        main(["identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in ("joint order", "world frame", "relative to the first", "numbered from 0"):
        assert phrase in text


def test_lowered_bandwidth_is_reported(tmp_path, capsys):
    argv = ["simulate", "--example", "ur5", "--task", "pose", "--mapping", "dls"]
    assert (
        run(*argv, "--bandwidth", "30", "--duration", "0.1", "--quiet", "--out", str(tmp_path)) == 0
    )
    err = capsys.readouterr().err
    assert "--bandwidth 30 rad/s lowered to" in err and err.count("\n") == 1


def test_unreachable_path_warns(tmp_path, capsys):
    argv = ["simulate", "--example", "ur5", "--trajectory", "line", "--size", "2"]
    assert run(*argv, "--duration", "0.1", "--quiet", "--out", str(tmp_path)) == 0
    assert "taskspace: warning: the desired path leaves the workspace" in capsys.readouterr().err
    assert (
        run("simulate", "--example", "ur5", "--duration", "0.1", "--quiet", "--out", str(tmp_path))
        == 0
    )
    assert "workspace" not in capsys.readouterr().err


def test_warnings_are_one_line(tmp_path, capsys):
    argv = ["simulate", "--example", "double_pendulum", "--duration", "0.1", "--quiet"]
    assert run(*argv, "--out", str(tmp_path)) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln]
    assert lines and all(ln.startswith("taskspace: warning: ") for ln in lines)
    assert "sys.exit" not in err
    assert "problems: joint 'joint1'" in err and ":;" not in err and "; - " not in err


def test_multi_line_warning_reads_as_one_sentence(capsys):
    message = "arm.urdf: 2 problems:\n  - joint 'a' is odd\n  - joint 'b' is odd\n  ... and 1 more"
    from taskspace.cli._main import _show_warning

    _show_warning(message, UserWarning)
    assert capsys.readouterr().err == (
        "taskspace: warning: arm.urdf: 2 problems: joint 'a' is odd; joint 'b' is odd; "
        "... and 1 more\n"
    )


def test_mapping_errors_in_cli_syntax(tmp_path, capsys):
    assert run("simulate", "--example", "ur5", "--mapping", "inverse", "--out", str(tmp_path)) == 2
    err = _one_line_error(capsys)
    assert "--mapping pinv" in err and "mapping='" not in err


def test_unknown_mapping_lists_aliases():
    with pytest.raises(ts.MappingError, match="jt=transpose"):
        ts.make_mapping("nope")


def test_simulate_help_trajectory_text_matches_choices(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "line and fixed head towards the base" in text and "step head" not in text
    assert "--meshcat-wait" in text


def test_unwrapped_rotation_vectors_are_continuous():
    from taskspace.plotting import unwrap_rotation_vectors

    theta = np.linspace(2.8, 3.5, 50)  # through π: log₃ flips to the other side
    r = np.array([(t if t <= np.pi else t - 2 * np.pi) * np.array([0.0, 0.0, 1.0]) for t in theta])
    out = unwrap_rotation_vectors(r)
    np.testing.assert_allclose(out[:, 2], theta, atol=1e-12)
    assert np.max(np.abs(np.diff(out[:, 2]))) < 0.1


def test_sweep_help_shows_defaults_and_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in ("(default: inverse transpose)", "first-seed", "relative std", "(2.0)"):
        assert phrase in text
    from taskspace.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    sweep = sub.choices["sweep"]
    assert all(a.help for a in sweep._actions)


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--duration", "0"], "--duration must be a positive"),
        (["--length-error", "-1"], "--length-error must be"),
        (["--example", "ur5", "--mapping", "inverse"], "--mapping inverse needs a square"),
        (["--example", "ur5", "--trajectory", "paper"], "--trajectory"),
    ],
)
def test_sweep_errors_in_cli_terms_before_any_run(extra, expected, tmp_path, capsys):
    assert run("sweep", "--seeds", "1", *extra, "--out", str(tmp_path)) == 2
    err = _one_line_error(capsys)
    assert expected in err and "RunSpec" not in err
    assert not (tmp_path / "sweep.jsonl").exists()


def test_sweep_requires_out(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--seeds", "1"])
    assert exc.value.code == 2 and "--out" in capsys.readouterr().err


def test_all_failed_sweep_exits_1_with_first_message(tmp_path, monkeypatch, capsys):
    from taskspace.cli import sweep as sweep_cli
    from taskspace.studies.sweep import SweepResult

    def all_failed(specs, **_):
        return SweepResult([{**s.to_dict(), "status": "failed", "message": "boom"} for s in specs])

    monkeypatch.setattr(sweep_cli, "sweep", all_failed)
    argv = ["sweep", "--seeds", "1", "--length-error", "0", "--out", str(tmp_path)]
    assert run(*argv) == 1
    captured = capsys.readouterr()
    assert "all 2 runs failed; the first: boom" in captured.err
    assert "SweepResult(" not in captured.out and str(tmp_path.resolve()) in captured.out


def test_sweep_plot_with_only_failed_runs_does_not_crash(tmp_path):
    from taskspace.studies.sweep import SweepResult
    from taskspace.studies.sweep_run import RunSpec

    rows = [{**RunSpec(link_error=e).to_dict(), "status": "failed"} for e in (0.0, 0.02)]
    SweepResult(rows).plot(tmp_path / "p.png", "rms_error")
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    import socket

    pytest.importorskip("distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    argv = ["sweep", "--seeds", "1", "--length-error", "0", "--duration", "0.1"]
    assert run(*argv, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path)) == 2
    assert "cannot reach a Dask scheduler" in _one_line_error(capsys)


@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
@pytest.mark.parametrize("robot", ["so101", "xarm7"])
def test_compare_defaults_do_not_diverge_on_light_arms(robot, tmp_path):
    """Compare used to diverge in every row with D = 1 on these arms."""
    assert (
        run("compare", "--example", robot, "--duration", "0.5", "--quiet", "--out", str(tmp_path))
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    assert [r["mapping"] for r in rows] == ["pinv", "dls", "transpose"]
    assert all(r["status"] not in ("diverged", "singular") for r in rows), rows


def test_joint_damping_stays_below_a_tenth_of_the_task_damping():
    """D ≤ 0.1 β_min, β_min the smallest row-space eigenvalue of sym(Jᵀ K_D J)."""
    panda = ts.Arm.from_example("panda", task="pose")
    q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785])
    pid = ts.gains.suggest(panda, "transpose")
    d = ts.gains.joint_damping(panda, 1e-3, q, pid=pid, mapping="transpose")
    J = panda.jacobian(q)
    B = J.T @ np.diag(np.broadcast_to(pid.kd, (6,))) @ J
    beta = np.sort(np.linalg.eigvalsh(B))[::-1][5]
    assert d == pytest.approx(0.1 * beta, rel=1e-9) and d < 1.0
    # a position task (stiff rows) keeps the 1 N·m·s/rad ceiling
    pos = ts.Arm.from_example("panda")
    pid = ts.gains.suggest(pos, "dls")
    assert ts.gains.joint_damping(pos, 1e-3, q, pid=pid, mapping="dls") == 1.0


@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
def test_circle_stays_in_the_directions_the_arm_can_move():
    """A planar 2-DOF arm with a 3-D position task gets its circle in its plane."""
    from taskspace.cli._paths import _directions

    arm = ts.Arm.two_link(task="position")
    q0 = np.array([0.3, 0.9])
    u, v = _directions(arm, arm.task_position(q0), "circle", q0)
    J = arm.jacobian(q0)
    for d in (u, v):  # in range(J): no z component for the x-y plane arm
        assert abs(d[2]) < 1e-12 and np.linalg.norm(d) == pytest.approx(1.0)
    assert abs(u @ v) < 1e-12 and np.linalg.matrix_rank(np.column_stack([J, u, v])) == 2


def test_meshcat_viewer_kept_open_until_ctrl_c(capsys):
    from taskspace.cli.simulate import _keep_viewer_open

    class Viewer:
        url, plays = "http://127.0.0.1:7000/static/", 0

        def play(self, res):
            self.plays += 1
            if self.plays == 3:
                raise KeyboardInterrupt

    viewer = Viewer()
    _keep_viewer_open(viewer, None, "yes")
    assert viewer.plays == 3 and "Ctrl-C" in capsys.readouterr().out
    _keep_viewer_open(viewer, None, "no")
    assert viewer.plays == 3 and "viewer closed" in capsys.readouterr().out


def test_progress_lines_stay_out_of_redirected_stdout(tmp_path, monkeypatch, capsys):
    """With a terminal on stderr, the per-run lines go there, not into stdout."""
    monkeypatch.setattr("taskspace.cli._common.stderr_is_terminal", lambda: True)
    argv = ["compare", "--two-link", "--mapping", "transpose", "--duration", "0.2"]
    assert run(*argv, "--out", str(tmp_path)) == 0
    captured = capsys.readouterr()
    assert "transpose: peak error" in captured.err
    assert "transpose: peak error" not in captured.out


# --------------------------------------------------------------------------- tryout fixes
@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["paper", "--hold", "-1"], "--hold"),
        (["paper", "--hold", "-5.5"], "--hold"),
        (["paper", "--hold", "nan"], "--hold"),
        (["paper", "--l2", "0.5", "-1"], "--l2"),
        (["simulate", "--two-link", "--size", "-0.1"], "--size"),
        (["simulate", "--two-link", "--kp", "-1"], "--kp"),
        (["simulate", "--two-link", "--seed", "-1"], "--seed"),
        (["simulate", "--two-link", "--bandwidth", "0"], "--bandwidth"),
        (["simulate", "--two-link", "--joint-damping", "nan"], "--joint-damping"),
        (["simulate", "--two-link", "--placement-std", "-0.01"], "--placement-std"),
        (["simulate", "--two-link", "--l1", "inf"], "--l1"),
        (["compare", "--placement-std", "nan"], "--placement-std"),
        (["sweep", "--noise", "-1"], "--noise"),
        (["sweep", "--first-seed", "-1"], "--first-seed"),
        (["sweep", "--workers", "0"], "--workers"),
        (["sweep", "--amplitude", "nan"], "--amplitude"),
    ],
)
def test_meaningless_numbers_are_refused_before_anything_runs(argv, option, tmp_path, capsys):
    assert run(*argv, "--out", str(tmp_path / "o"), "--quiet") == 2
    err = _one_line_error(capsys)
    assert f"{option} must be" in err and f"taskspace {argv[0]} --help" in err
    assert not (tmp_path / "o").exists()  # refused before the --out folder is made


def test_zero_hold_and_zero_link_errors_are_accepted():
    from taskspace.cli._main import _number_problem, build_parser

    for argv in (["paper", "--hold", "0"], ["compare", "--placement-std", "0", "--kp", "0"]):
        args = build_parser().parse_known_args([*argv, "--out", "o"])[0]
        assert _number_problem(args) is None


def test_link_errors_larger_than_the_links_warn(tmp_path, capsys):
    argv = ["compare", "--example", "ur5", "--mapping", "dls", "--placement-std", "0.5"]
    assert run(*argv, "--duration", "0.2", "--quiet", "--out", str(tmp_path)) == 0
    err = capsys.readouterr().err
    assert "--placement-std 0.5 is an absolute σ [m]" in err and "typical link length" in err


@pytest.mark.parametrize(
    ("arm", "shape"), [(["--two-link"], "6×2"), (["--example", "so101"], "6×5")]
)
@pytest.mark.filterwarnings("ignore::taskspace.UrdfWarning")
def test_simulate_task_with_more_rows_than_joints_warns(arm, shape, tmp_path, capsys):
    argv = ["simulate", *arm, "--task", "pose", "--duration", "0.1", "--quiet"]
    assert run(*argv, "--out", str(tmp_path)) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if f"J is {shape}" in ln]
    assert len(err) == 1 and err[0].startswith("taskspace: warning: ")
    assert "rows but the arm has" in err[0] and "--task " in err[0] and "task='" not in err[0]


def test_compare_marks_rows_whose_error_cannot_converge(tmp_path, capsys):
    argv = ["compare", "--two-link", "--task", "pose", "--duration", "0.5", "--quiet"]
    assert run(*argv, "--out", str(tmp_path)) == 0
    assert capsys.readouterr().err.count("6 rows but the arm has 2 joints") == 1  # once
    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    assert len(rows) == 3  # pinv, dls, transpose (J⁻¹ needs a square J)
    for row in rows:
        assert float(row["final_error"]) > 0.1 * float(row["peak_error"])
        assert row["status"] == "not converged" and "6×2" in row["message"]


def test_compare_with_every_mapping_refused_exits_1(tmp_path, capsys):
    argv = ["compare", "--example", "ur5", "--mapping", "inverse", "--duration", "0.2"]
    assert run(*argv, "--quiet", "--out", str(tmp_path)) == 1
    err = _one_line_error(capsys)
    assert "no mapping ran" in err and "square" in err and "--mapping pinv" in err


@pytest.mark.parametrize(
    ("argv", "header", "expected"),
    [  # joint columns are checked first, and each hint fits the arm option
        (["--two-link"], ["q0", "q1", "x0", "x1", "x2"], "not from a two-link arm"),
        (["--example", "ur5"], ["q0", "q1", "x0", "x1"], "2 joint columns"),
        (["--example", "ur5"], ["q0", "q1", "x0", "x1", "x2"], "ur5 has 6 joints"),
    ],
)
def test_identify_hints_check_joints_first_and_fit_the_arm(
    argv, header, expected, tmp_path, capsys
):
    rows = [[0.1 * (k + 1) * (i + 1) for i in range(len(header))] for k in range(12)]
    data = _write_csv(tmp_path / "s.csv", header, rows)
    assert run("identify", *argv, "--csv", str(data), "--out", str(tmp_path / "o")) == 2
    err = _one_line_error(capsys)
    assert expected in err and "--task position" not in err


def test_out_that_cannot_be_a_folder_names_out(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    for command in (["simulate", "--two-link"], ["sweep"]):
        assert run(*command, "--out", str(tmp_path / "file" / "x"), "--quiet") == 2
        err = _one_line_error(capsys)
        assert "--out" in err and "cannot create this folder" in err


def test_csv_mistakes_name_file_line_and_column(tmp_path, capsys):
    out = str(tmp_path / "o")
    bad = _write_csv(tmp_path / "nan.csv", ["q0", "q1", "x0", "x1"], [[0.1, 0.5, 1.2, 0.3]] * 2)
    bad.write_text(bad.read_text() + "\n0.2,0.7,1.3,nan\n")
    assert run("identify", "--two-link", "--csv", str(bad), "--out", out) == 2
    err = _one_line_error(capsys)
    assert "nan.csv" in err and "line 4, column x1" in err and "NaN" in err
    dup = _write_csv(tmp_path / "dup.csv", ["q0", "q0", "x0", "x1"], [[0.1, 0.5, 1.2, 0.3]])
    assert run("identify", "--two-link", "--csv", str(dup), "--out", out) == 2
    assert "column 'q0' is duplicated" in _one_line_error(capsys)


def test_negative_identified_lengths_ask_about_radians_and_order(tmp_path, capsys):
    arm = ts.Arm.two_link()
    rng = np.random.default_rng(0)
    q = np.array([arm.random_configuration(rng) for _ in range(12)])
    x = -np.array([arm.task_position(qk) for qk in q])  # fits L1 = -1, L2 = -0.5 exactly
    path = tmp_path / "flipped.csv"
    np.savetxt(path, np.hstack([q, x]), delimiter=",", header="q0,q1,x0,x1", comments="")
    assert run("identify", "--two-link", "--csv", str(path), "--out", str(tmp_path / "o")) == 1
    err = _one_line_error(capsys)
    assert "> 0" in err and "radians" in err and "joint order" in err


def test_urdf_without_ee_names_the_chosen_frame_or_suggests_tips(tmp_path, capsys):
    urdf = ts.Arm.two_link().to_urdf(tmp_path / "arm.urdf")
    argv = ["simulate", "--task", "xy", "--duration", "0.1", "--quiet", "--out", str(tmp_path)]
    assert run(*argv, "--urdf", str(urdf)) == 0
    out = capsys.readouterr().out
    assert "end effector: tip" in out and "ee tip," in out  # the summary names it too
    camera = '<link name="zcam"/><joint name="m" type="fixed"><parent link="base"/>'
    cam = tmp_path / "cam.urdf"  # the last link is fixed to the base: no joint moves it
    cam.write_text(
        urdf.read_text().replace("</robot>", camera + '<child link="zcam"/></joint></robot>')
    )
    assert run(*argv, "--urdf", str(cam)) == 2
    err = _one_line_error(capsys)
    assert "every joint would be locked" in err and "pass --ee" in err and err.endswith("tip\n")
