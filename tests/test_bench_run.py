"""benchmarks/run.py: verdicts computed from the numbers, the lean loop's equality, the table.

No timing asserts: the verdict function is tested on given numbers, and the quick table
only for its structure and for verdicts that agree with its own figures.
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"


def _load(name: str) -> ModuleType:
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


verdicts = _load("verdicts")


@pytest.mark.parametrize(
    ("wall", "cpu", "goal", "at_least", "expected"),
    [
        (151.0, 160.0, 150.0, True, "met"),
        (150.0, 150.0, 150.0, True, "met"),  # the goal itself meets a ≥ goal
        (149.9, 160.0, 150.0, True, "MISSED (met on CPU time only)"),
        (160.0, 149.9, 150.0, True, "MISSED (met on wall time only)"),
        (10.0, 20.0, 150.0, True, "MISSED"),
        (1.9, 1.5, 2.0, False, "met"),
        (2.1, 1.5, 2.0, False, "MISSED (met on CPU time only)"),
        (2.1, 3.0, 2.0, False, "MISSED"),
        (math.nan, 200.0, 150.0, True, "not measured"),
        (200.0, 200.0, math.nan, True, ""),  # no goal: no verdict
    ],
)
def test_verdict_from_numbers(
    wall: float, cpu: float, goal: float, at_least: bool, expected: str
) -> None:
    assert verdicts.verdict(wall, cpu, goal, at_least) == expected


def test_a_missed_goal_is_never_met() -> None:
    """Over a grid of figures, "met" exactly when both clocks meet the goal."""
    grid = [0.0, 1.0, 1.49, 1.5, 1.51, 2.0, 2.01, 150.0, math.inf, math.nan]
    for wall in grid:
        for cpu in grid:
            for at_least, goal in ((True, 1.5), (False, 2.0)):
                text = verdicts.verdict(wall, cpu, goal, at_least)
                ok = [x >= goal if at_least else x <= goal for x in (wall, cpu)]
                both = all(ok) and not (math.isnan(wall) or math.isnan(cpu))
                assert (text == "met") == both, (wall, cpu, goal, text)
                assert text.startswith("MISSED") or text in ("met", "not measured")


def test_median_ratio_is_per_round() -> None:
    assert verdicts.median_ratio([1.0, 4.0, 9.0], [1.0, 2.0, 3.0]) == 2.0
    assert math.isnan(verdicts.median_ratio([], [1.0]))
    with pytest.raises(ValueError, match="same rounds"):
        verdicts.median_ratio([1.0, 2.0], [1.0])


@pytest.fixture(scope="module")
def bench_cases() -> ModuleType:
    return _load("cases")


@pytest.mark.parametrize(
    ("name", "module", "variant"),
    [("two_link", "lean", "lean_run"), ("two_link", "lean", "lean_run_floats"),
     ("panda", "lean", "lean_run"), ("ur5_pose", "lean", "lean_run"),
     ("pmdc", "lean", "lean_run"), ("pmdc", "lean", "lean_run_floats"),
     ("panda_osc", "lean_osc", "lean_run_osc")],
)  # fmt: skip
def test_lean_loop_does_the_same_work(
    bench_cases: ModuleType, name: str, module: str, variant: str
) -> None:
    """The lean hand loops reproduce taskspace's run: state, command, log and measures."""
    lean = _load(module)
    case = bench_cases.case_named(name)
    res = bench_cases.taskspace_run(case, 0.05)
    out = getattr(lean, variant)(case, 0.05)
    motors = case.plant.motor_arrays is not None
    u = res.voltage if motors else res.torque
    np.testing.assert_allclose(out["q"], res.q, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["v"], res.v, atol=1e-9, rtol=0)
    np.testing.assert_allclose(out["u"], u, atol=1e-9 * np.abs(u).max(), rtol=0)
    np.testing.assert_allclose(out["x"], res.x, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["error"], res.error, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["manip"], res.manipulability, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["torque"], res.torque, atol=1e-9 * np.abs(u).max(), rtol=0)
    assert out["condition"].max() == pytest.approx(res.meta["max_condition"], rel=1e-9)
    if motors:
        np.testing.assert_allclose(out["i"], res.current, atol=1e-12, rtol=0)
    assert np.abs(res.q[-1] - res.q[0]).max() > 1e-6  # the arm moved: not a trivial match


def test_floats_loop_refuses_other_arms(bench_cases: ModuleType) -> None:
    with pytest.raises(ValueError, match="two joints"):
        _load("lean").lean_run_floats(bench_cases.case_named("panda"), 0.01)


def test_lean_osc_loop_refuses_other_laws(bench_cases: ModuleType) -> None:
    with pytest.raises(ValueError, match="OSC position task"):
        _load("lean_osc").lean_run_osc(bench_cases.case_named("panda"), 0.01)


def test_osc_case_runs_the_osc_law(bench_cases: ModuleType) -> None:
    """The OSC case differs from the Jᵀ case on the same path (it is not the Jᵀ loop)."""
    osc, jt = bench_cases.case_named("panda_osc"), bench_cases.case_named("panda")
    assert osc.mapping == "osc" and jt.mapping == "transpose"
    a, b = (bench_cases.taskspace_run(c, 0.05, loop="python") for c in (osc, jt))
    assert np.abs(a.torque - b.torque).max() > 1e-3


def test_lean_damped_inverse_is_taskspace_s() -> None:
    """The lean OSC loop's Λ: taskspace's damped inverse, near and far from singular."""
    from taskspace.osc import damped_inverse

    lean_osc = _load("lean_osc")
    rng = np.random.default_rng(3)
    for scale in (1.0, 1e-4, 1e-7):
        B = rng.standard_normal((3, 3))
        A = B @ B.T + np.diag([1.0, 1.0, scale])
        np.testing.assert_allclose(
            lean_osc.damped_inverse(A), damped_inverse(A), rtol=1e-10, atol=0
        )


def test_lean_loop_differs_when_the_work_differs(bench_cases: ModuleType) -> None:
    """A loop doing other work (halved gains) shows up as a gap far above the tolerance."""
    lean = _load("lean")
    case = bench_cases.cases()[1]  # Panda: gravity matters
    res = bench_cases.taskspace_run(case, 0.05)
    out = lean.lean_run(case._replace(kp=case.kp * 0.5), 0.05)
    assert np.abs(out["q"] - res.q).max() > 1e-6


def _clear(goal: float, *printed: float) -> bool:
    """Are the printed (3-digit) figures far enough from the goal to judge them again?"""
    return all(abs(x - goal) > 0.01 * goal for x in printed)


@pytest.mark.slow
def test_quick_table(tmp_path: Path) -> None:
    """``run.py --quick`` prints one table whose verdicts follow from its own figures."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    done = subprocess.run(
        [sys.executable, str(BENCH / "run.py"), "--quick", "--no-rtb", "--no-cpp"],
        capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    assert head[:4] == ["case", "loop", "×RT wall", "×RT CPU"]
    rows = [dict(zip(head, (c.strip() for c in ln.strip("|").split("|")), strict=True))
            for ln in lines[2:]]  # fmt: skip
    labels = {r["case"] for r in rows}
    assert labels == {"two-link, 1 kHz", "Panda position, 1 kHz", "UR5 6-D pose, 1 kHz",
                      "PMDC paper case", "Panda OSC position, 1 kHz"}  # fmt: skip
    goals = {"two-link, 1 kHz": 150.0, "Panda position, 1 kHz": 80.0, "PMDC paper case": 60.0,
             "Panda OSC position, 1 kHz": 80.0}  # fmt: skip
    for label in labels:  # every case has a compiled row: timed, or not covered and why
        compiled = [r for r in rows if r["case"] == label and "compiled" in r["loop"]]
        assert len(compiled) == 1, label
        assert compiled[0]["loop"] == "taskspace compiled" or (
            compiled[0]["loop"].startswith("taskspace compiled, not covered: ")
            and compiled[0]["×RT wall"] == "—"
            and compiled[0]["goal vs lean"] == "≥ 1.5× not measured"
        )
    for r in rows:
        if not r["loop"].startswith("taskspace"):
            assert r["goal ×RT"] == r["goal vs lean"] == ""
            continue
        if r["×RT wall"] == "—":
            continue
        wall, cpu = float(r["×RT wall"]), float(r["×RT CPU"])
        if r["case"] in goals and _clear(goals[r["case"]], wall, cpu):
            expected = verdicts.verdict(wall, cpu, goals[r["case"]])
            assert r["goal ×RT"] == f"≥ {goals[r['case']]:g}× {expected}"
        lean_w, lean_c = (float(x) for x in r["speed vs lean wall / CPU"].split(" / "))
        if _clear(1.5, lean_w, lean_c):
            assert r["goal vs lean"] == f"≥ 1.5× {verdicts.verdict(lean_w, lean_c, 1.5)}"
    assert "The agreement with the taskspace Python run" in done.stdout
    assert "Which loop ran the taskspace rows" in done.stdout
    assert "- taskspace compiled: " in done.stdout and " goals met" in done.stdout
    mc = [line for line in done.stdout.splitlines() if line.startswith("- Monte Carlo, ")]
    assert len(mc) == 2 and all("goal ≥ 5×: " in line for line in mc)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["two_link", "panda", "ur5_pose", "pmdc", "panda_osc"])
def test_cpp_floor_does_the_same_work(bench_cases: ModuleType, name: str) -> None:
    """The C++ floor reproduces taskspace's run (skipped without g++).

    Building floor.cpp takes minutes on a small machine: the test builds it only when
    ``TASKSPACE_TEST_CPP_FLOOR=1`` is set, and otherwise runs on an already built library
    (``python benchmarks/floor.py`` builds it into the cache).
    """
    floor = _load("floor")
    if not floor.cached() and os.environ.get("TASKSPACE_TEST_CPP_FLOOR") != "1":
        pytest.skip(
            "floor.cpp not built (python benchmarks/floor.py, or TASKSPACE_TEST_CPP_FLOOR=1)"
        )
    built = floor.build()
    if isinstance(built, str):
        pytest.skip(built)
    case = bench_cases.case_named(name)
    res = bench_cases.taskspace_run(case, 0.05)
    out = built.run(case, 0.05)
    motors = case.plant.motor_arrays is not None
    u = res.voltage if motors else res.torque
    np.testing.assert_allclose(out["q"], res.q, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["u"], u, atol=1e-9 * np.abs(u).max(), rtol=0)
    np.testing.assert_allclose(out["x"], res.x, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["error"], res.error, atol=1e-12, rtol=0)
    np.testing.assert_allclose(out["manip"], res.manipulability, atol=1e-12, rtol=0)
    assert out["condition"].max() == pytest.approx(res.meta["max_condition"], rel=1e-9)
    if motors:
        np.testing.assert_allclose(out["i"], res.current, atol=1e-12, rtol=0)
    if case.arm.nv == case.arm.task_dim:
        np.testing.assert_allclose(out["det"], res.det_j, atol=1e-12, rtol=0)


def test_write_docs_replaces_only_the_marked_block(tmp_path: Path) -> None:
    run = _load("run")
    doc = tmp_path / "page.md"
    doc.write_text(f"# Page\nbefore\n{run.START}\nold table\n{run.END}\nafter\n")
    run.write_docs(doc, "new table")
    assert doc.read_text() == f"# Page\nbefore\n{run.START}\nnew table\n{run.END}\nafter\n"
    (tmp_path / "bare.md").write_text("# no markers\n")
    with pytest.raises(SystemExit, match="no"):
        run.write_docs(tmp_path / "bare.md", "x")
    assert (tmp_path / "bare.md").read_text() == "# no markers\n"
