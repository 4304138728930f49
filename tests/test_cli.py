"""The `taskspace` command line: every command on a small case, exit codes, --out confinement."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli import main, read_samples_csv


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
            "--duration",
            "1",
            "--hold",
            "0.2",
            "--quiet",
            "--save-results",
        )
        == 0
    )
    assert len(list(out.glob("fig*_l2_0.5m.png"))) == 6
    assert len(list(out.glob("run_*.npz"))) == 3
    header = next(csv.reader((out / "paper_table.csv").open()))
    assert header[:3] == ["l2_m", "case", "mapping"]
    assert "set1_inverse" in capsys.readouterr().out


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
    assert header.startswith("t,q0,q1,")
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
            "--link-errors",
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
            "--mappings",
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
    assert rows[1][-1].startswith("refused") and rows[2][-1] == "ok"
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
        (["sweep", "--arm", "nosuch", "--seeds", "1"], "available"),
        (["sweep", "--arm", "nope.urdf", "--seeds", "1"], "does not exist"),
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
    assert "shape" in _one_line_error(capsys)


def test_runtime_failures_exit_1(tmp_path, capsys):
    out = str(tmp_path / "o")
    # a simulation that diverges (absurd gain) is a failure of the run, not of the command line
    assert run("simulate", "--two-link", "--kp", "1e9", "--duration", "0.3", "--out", out) == 1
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
    argv = ["sweep", "--link-error", "0", "0.02", "--seeds", "2", "--duration", "0.2"]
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


def test_simulate_two_link_honours_task(tmp_path, elsewhere):
    out = tmp_path / "p"
    argv = ["simulate", "--two-link", "--task", "position", "--duration", "0.2", "--quiet"]
    assert run(*argv, "--out", str(out)) == 0
    assert ts.Result.load(out / "simulate.npz").x.shape[1] == 3


def test_progress_bar_only_on_a_terminal(tmp_path, monkeypatch, capsys):
    argv = ["simulate", "--two-link", "--duration", "0.2", "--out", str(tmp_path / "o")]
    assert run(*argv) == 0  # captured stderr is not a terminal: no bar
    assert "step/s" not in capsys.readouterr().err
    monkeypatch.setattr("taskspace.cli._stderr_is_terminal", lambda: True)
    assert run(*argv) == 0
    assert "step/s" in capsys.readouterr().err
    assert run(*argv, "--quiet") == 0
    assert "step/s" not in capsys.readouterr().err
