"""ts.sweep: run specs → rows, identical on every backend, resumable after an interrupt."""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli.sweep import add_sweep_parser, run_sweep_command
from taskspace.errors import ParameterError, SimulationWarning
from taskspace.studies.sweep import load_rows, sweep, sweep_grid
from taskspace.studies.sweep_run import RunSpec, length_scales, run_spec
from taskspace.verdict import STATUSES

PAPER_GAINS = (2000.0, 10000.0, 100.0)
TIMING = ("wall_time", "sim_rate")
SPECS = sweep_grid(
    mapping=["inverse", "transpose"],
    link_error=[0.0, 0.05],
    seed=range(2),
    duration=0.2,
    gains=PAPER_GAINS,
)


def physics(rows: Any) -> list[dict[str, Any]]:
    """Rows without the timing fields (those differ from run to run)."""
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.fixture(scope="module")
def serial_rows() -> list[dict[str, Any]]:
    return physics(sweep(SPECS, out=None, scheduler="serial", progress=False))


# ----------------------------------------------------------------------------- runners
def counting_runner(log: str, stop_seed: int | None, how: str, spec: RunSpec) -> dict[str, Any]:
    """run_spec that appends its run id to ``log`` and stops at ``stop_seed``."""
    if spec.seed == stop_seed and spec.mapping == "transpose":
        if how == "interrupt":
            raise KeyboardInterrupt
        os._exit(3)  # a killed worker process
    row = run_spec(spec)
    with open(log, "a", encoding="utf-8") as f:
        f.write(spec.run_id + "\n")
    return row


def executions(log: Path) -> list[str]:
    return log.read_text().split() if log.exists() else []


# ----------------------------------------------------------------------------- specs
def test_run_id_is_a_stable_hash_of_the_resolved_spec() -> None:
    a = RunSpec()
    b = RunSpec(arm="two_link", motors=True, trajectory="paper", task="xy", gains=None)
    assert a.run_id == b.run_id
    assert len(a.run_id) == 16 and int(a.run_id, 16) >= 0
    assert RunSpec(seed=1).run_id != a.run_id
    assert RunSpec(gains=[1, 2, 3]).run_id == RunSpec(gains=(1.0, 2.0, 3.0)).run_id
    assert RunSpec.from_dict(json.loads(json.dumps(a.to_dict()))).run_id == a.run_id


def test_grid_is_the_cartesian_product() -> None:
    specs = sweep_grid(
        mapping=["inverse", "transpose"],
        link_error=[0, 0.01, 0.1],
        seed=range(4),
        gains=PAPER_GAINS,
        duration=0.5,
    )
    assert len(specs) == 24
    assert {s.gains for s in specs} == {PAPER_GAINS}
    assert [s.seed for s in specs[:4]] == [0, 1, 2, 3]  # last keyword varies fastest
    grid = sweep_grid(gains=[(1, 2, 3), (4, 5, 6)], noise=0.001)
    assert [s.gains for s in grid] == [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"link_error": -0.1}, "link_error"),
        ({"gains": (1, 2)}, r"\(kp, ki, kd\)"),
        ({"trajectory": "spiral"}, "trajectory must be one of"),
    ],
)
def test_bad_spec_is_refused(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        RunSpec(**kwargs)


# ----------------------------------------------------------------------------- one run
def test_link_errors_scale_the_true_arm_and_start_it_off_the_path() -> None:
    """At t = 0 the true arm (lengths L (1 + ε z)) misses x_d(0) by eq. (6) with both lengths."""
    spec = RunSpec(link_error=0.05, seed=3, duration=0.2, gains=PAPER_GAINS)
    row = run_spec(spec)
    scales = length_scales(spec, 2)
    np.testing.assert_allclose(row["length_scales"], scales)
    path = ts.trajectories.paper_two_link(1.0, 0.5)
    q1, q2 = path.start_q()
    dl = np.array([1.0, 0.5]) * (scales - 1.0)
    offset = np.hypot(
        dl[0] * math.cos(q1) + dl[1] * math.cos(q1 + q2),
        dl[0] * math.sin(q1) + dl[1] * math.sin(q1 + q2),
    )
    assert not row["diverged"] and row["samples"] == 201
    assert row["status"] in STATUSES and row["message"]  # 0.2 s of the path: a verdict with numbers
    assert row["max_error"] >= offset - 1e-12
    exact = run_spec(RunSpec(duration=0.2, gains=PAPER_GAINS))
    assert exact["max_error"] < offset  # ε = 0: no start offset, only tracking error


def test_error_grows_with_the_model_error() -> None:
    """The paper's question: both mappings degrade as ε grows (median over seeds)."""
    res = sweep(
        sweep_grid(
            mapping=["inverse", "transpose"],
            link_error=[0.0, 0.1],
            seed=range(3),
            duration=0.3,
            gains=PAPER_GAINS,
        ),
        out=None,
        scheduler="serial",
        progress=False,
    )
    agg = {(a["mapping"], a["link_error"]): a["median"] for a in res.aggregate(value="rms_error")}
    for mapping in ("inverse", "transpose"):
        assert agg[mapping, 0.1] > 3 * agg[mapping, 0.0]


def test_failed_and_diverged_runs_are_rows() -> None:
    failed = run_spec(RunSpec(mapping="inverse", task="position", trajectory="fixed", duration=0.1))
    assert failed["status"] == "failed" and failed["diverged"] is None
    assert "MappingError" in failed["message"] and failed["max_error"] is None
    wild = run_spec(RunSpec(motors=False, gains=(1e9, 0.0, 0.0), duration=0.2))
    assert wild["status"] == "diverged" and wild["diverged"] is True


def test_a_singular_start_fails_and_names_the_error() -> None:
    """J⁻¹ of the stretched (singular) arm: nothing runs, the row says why.

    The default start is well conditioned (taskspace.start); q0 forces the stretched arm."""
    assert run_spec(RunSpec(mapping="inverse", trajectory="fixed", duration=0.1))["samples"] > 0
    row = run_spec(RunSpec(mapping="inverse", trajectory="fixed", duration=0.1, q0=(0.0, 0.0)))
    assert row["status"] == "failed" and row["samples"] == 0
    assert row["message"].startswith("SingularJacobianError")


@pytest.mark.parametrize("scheduler", ["serial", None])
def test_saturated_runs_give_one_warning_for_the_sweep(scheduler: str | None) -> None:
    """Not one SimulationWarning per run: one summary, the rows keep the share."""
    saturating = RunSpec(gains=PAPER_GAINS, link_error=0.1, seed=3, duration=0.3)
    specs = [saturating, RunSpec(gains=PAPER_GAINS, duration=0.3)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sweep(specs, out=None, scheduler=scheduler, workers=2, progress=False)
    sim = [w for w in caught if issubclass(w.category, SimulationWarning)]
    assert len(sim) == 1 and "1 of 2 runs" in str(sim[0].message)
    assert res.rows[0]["saturation"] * 0.3 >= 0.1 and res.rows[1]["saturation"] == 0.0


def test_camera_noise_is_seeded() -> None:
    a = run_spec(RunSpec(noise=1e-3, seed=5, duration=0.2, gains=PAPER_GAINS))
    b = run_spec(RunSpec(noise=1e-3, seed=5, duration=0.2, gains=PAPER_GAINS))
    c = run_spec(RunSpec(noise=1e-3, seed=6, duration=0.2, gains=PAPER_GAINS))
    assert physics([a]) == physics([b])
    assert a["rms_error"] != c["rms_error"]


# ----------------------------------------------------------------------------- backends
def test_processes_equal_serial(serial_rows: list[dict[str, Any]], tmp_path: Path) -> None:
    res = sweep(SPECS, out=tmp_path / "p.jsonl", workers=2, progress=False)
    assert physics(res) == serial_rows
    assert physics(load_rows(tmp_path / "p.jsonl")[r["run_id"]] for r in serial_rows) == serial_rows


@pytest.mark.timeout(120)
def test_dask_local_cluster_equals_serial(
    serial_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    """A distributed.LocalCluster on loopback TCP (worker threads: CI-sized, nothing leaks).

    The cluster is reached three ways: a Client, its ``tcp://127.0.0.1:PORT`` address, and
    ``taskspace sweep --scheduler tcp://…``; every one gives the serial rows.
    """
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        with distributed.Client(cluster) as client:
            by_client = sweep(SPECS, out=None, scheduler=client, progress=False)
        by_address = sweep(SPECS, out=tmp_path / "d.jsonl", scheduler=address, progress=False)
        cli = _sweep_cli(tmp_path / "cli", "--scheduler", address)
        assert run_sweep_command(cli) == 0
    assert physics(by_client) == serial_rows
    assert physics(by_address) == serial_rows
    for written in (tmp_path / "d.jsonl", tmp_path / "cli" / "sweep.jsonl"):
        by_id = load_rows(written)  # in the order the runs finished
        assert physics(by_id[r["run_id"]] for r in serial_rows) == serial_rows


def _sweep_cli(out: Path, *extra: str) -> argparse.Namespace:
    """``taskspace sweep`` arguments of the SPECS grid (plus ``extra``), writing to ``out``."""
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(
        [
            "sweep",
            "--mapping",
            "inverse",
            "transpose",
            "--length-error",
            "0",
            "0.05",
            "--seeds",
            "2",
            "--duration",
            "0.2",
            "--kp",
            "2000",
            "--ki",
            "10000",
            "--kd",
            "100",
            "--out",
            str(out),
            "--quiet",
            "--no-plot",
            *extra,
        ]
    )


# ----------------------------------------------------------------------------- resuming
@pytest.mark.parametrize(
    ("scheduler", "how"), [("serial", "interrupt"), (None, "interrupt"), (None, "kill")]
)
def test_interrupted_sweep_resumes_without_redoing(
    scheduler: str | None, how: str, tmp_path: Path, serial_rows: list[dict[str, Any]]
) -> None:
    out, log = tmp_path / "sweep.jsonl", tmp_path / "executions.txt"
    stop = functools.partial(counting_runner, str(log), 1, how)
    expected_error = KeyboardInterrupt if how == "interrupt" else Exception
    with pytest.raises(expected_error):
        sweep(SPECS, out=out, scheduler=scheduler, workers=2, progress=False, runner=stop)
    kept = load_rows(out)
    assert set(kept) <= set(executions(log))  # every kept row was really run
    if scheduler == "serial":  # in order: the specs before the stop, and only those
        assert list(kept) == [s.run_id for s in SPECS[: len(kept)]] and len(kept) == 5
    first = len(executions(log))
    resumed = sweep(
        SPECS,
        out=out,
        scheduler=scheduler,
        workers=2,
        progress=False,
        runner=functools.partial(counting_runner, str(log), None, how),
    )
    redone = executions(log)[first:]
    assert len(redone) == len(SPECS) - len(kept)
    assert not set(redone) & set(kept)
    assert physics(resumed) == serial_rows
    assert len(load_rows(out)) == len(SPECS)


HANGING_RUNNER = """
import time
from taskspace.studies.sweep import load_rows
from taskspace.studies.sweep_run import run_spec


def runner(out, flag, k, spec):  # once k rows are on disk, the next run hangs until killed
    if len(load_rows(out)) >= k:
        flag.touch()
        time.sleep(600)
    return run_spec(spec)
"""
"""A module of its own: pool workers (fork server or spawn) import the runner by name."""

KILLED_CHILD = """
import functools, sys
from pathlib import Path
import taskspace as ts

out, flag, k, scheduler = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
sys.path.insert(0, str(out.parent))
from hanging_runner import runner

specs = ts.sweep_grid(mapping=["inverse", "transpose"], link_error=[0.0, 0.05],
                      seed=range(2), duration=0.2, gains=(2000.0, 10000.0, 100.0))
ts.sweep(specs, out=out, scheduler=None if scheduler == "processes" else scheduler,
         workers=2, progress=False, runner=functools.partial(runner, out, flag, k))
"""


@pytest.mark.timeout(240)
@pytest.mark.skipif(not hasattr(os, "killpg"), reason="needs POSIX process groups")
@pytest.mark.parametrize("scheduler", ["serial", "processes"])
def test_a_killed_sweep_process_resumes_without_redoing(
    scheduler: str, tmp_path: Path, serial_rows: list[dict[str, Any]]
) -> None:
    """SIGKILL the whole sweep (process group) in the middle of a run, then resume.

    The rows on disk before the kill come back byte for byte (same wall times: not
    rerun), and only the missing runs execute.
    """
    out, flag, log = tmp_path / "sweep.jsonl", tmp_path / "stuck", tmp_path / "executions.txt"
    (tmp_path / "hanging_runner.py").write_text(HANGING_RUNNER)
    k = 3
    assert [s.run_id for s in SPECS] == [r["run_id"] for r in serial_rows]
    child = subprocess.Popen(
        [sys.executable, "-c", KILLED_CHILD, str(out), str(flag), str(k), scheduler],
        start_new_session=True,  # its own process group: the pool workers die with it
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 180
        while not flag.exists():
            assert child.poll() is None, child.communicate()[1][-2000:]
            assert time.monotonic() < deadline, "the child sweep never reached its k-th run"
            time.sleep(0.05)
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate(timeout=60)
    before = out.read_text()
    kept = load_rows(out)
    assert len(kept) >= k and set(kept) < {s.run_id for s in SPECS}
    if scheduler == "serial":
        assert list(kept) == [s.run_id for s in SPECS[:k]]
    resumed = sweep(
        SPECS,
        out=out,
        scheduler="serial",
        progress=False,
        runner=functools.partial(counting_runner, str(log), None, "interrupt"),
    )
    assert sorted(executions(log)) == sorted(s.run_id for s in SPECS if s.run_id not in kept)
    assert out.read_text().startswith(before)  # the finished rows are untouched
    assert physics(resumed) == serial_rows
    assert len(out.read_text().splitlines()) == len(SPECS)


def test_a_cut_last_line_is_ignored_and_dropped(
    tmp_path: Path, serial_rows: list[dict[str, Any]]
) -> None:
    out = tmp_path / "sweep.jsonl"
    good = [json.dumps(r) for r in serial_rows[:4]]
    out.write_text("\n".join(good[:3]) + "\n" + good[3][:40])  # killed in the middle of a write
    assert list(load_rows(out)) == [r["run_id"] for r in serial_rows[:3]]
    log = tmp_path / "executions.txt"
    res = sweep(
        SPECS,
        out=out,
        scheduler="serial",
        progress=False,
        runner=functools.partial(counting_runner, str(log), None, "interrupt"),
    )
    assert len(executions(log)) == len(SPECS) - 3
    assert physics(res) == serial_rows
    lines = out.read_text().splitlines()
    assert len(lines) == len(SPECS) and all(json.loads(line)["run_id"] for line in lines)


def test_no_resume_overwrites(tmp_path: Path) -> None:
    out = tmp_path / "sweep.jsonl"
    sweep(SPECS[:2], out=out, scheduler="serial", progress=False)
    sweep(SPECS[2:3], out=out, scheduler="serial", progress=False, resume=False)
    assert list(load_rows(out)) == [SPECS[2].run_id]


# ----------------------------------------------------------------------------- outputs
def test_table_plot_and_cli(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "sweep",
            "--length-error",
            "0",
            "0.05",
            "--seeds",
            "2",
            "--duration",
            "0.2",
            "--kp",
            "2000",
            "--ki",
            "10000",
            "--kd",
            "100",
            "--scheduler",
            "serial",
            "--out",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert run_sweep_command(args) == 0
    res = ts.SweepResult.load(tmp_path / "sweep.jsonl")
    assert len(res) == 8 and all(r["status"] in STATUSES and not r["diverged"] for r in res)
    assert (tmp_path / "sweep.png").stat().st_size > 0
    table = res.table(value="rms_error")
    assert "inverse" in table and "transpose" in table and "median rms_error" in table
    fig = res.plot(value="rms_error")
    assert len(fig.axes) == 2


def test_bad_scheduler() -> None:
    with pytest.raises(ParameterError, match="Dask scheduler address"):
        sweep(SPECS[:1], out=None, scheduler="cluster", progress=False)


UNGUARDED = """
import taskspace as ts
specs = ts.sweep_grid(mapping=["transpose"], link_error=[0.0], seed=range(2), duration=0.1)
ts.sweep(specs, out=None, progress=False, workers=2)
"""


@pytest.mark.timeout(120)
def test_a_script_without_main_guard_gets_a_clear_error(tmp_path: Path) -> None:
    """Workers import __main__: an unguarded script re-runs itself there and they die."""
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED)
    res = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=100, cwd=tmp_path
    )
    assert res.returncode != 0
    error = [
        line for line in res.stderr.splitlines() if line.startswith("taskspace.studies.sweep.")
    ]
    assert error and "WorkerDiedError" in error[-1] and "__main__" in error[-1], res.stderr
