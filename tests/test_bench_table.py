"""benchmarks/table.py and the run's bookkeeping: rows, goal cells and summary from numbers.

No timing asserts: the rows are built from given per-round times and checked against the
verdicts those numbers imply; the compiled loop's "not covered" reason is checked to be
the run's own ``Result.meta["loop"]`` record.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str) -> ModuleType:
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


table = _load("table")


def _timings(**per_second: tuple[float, float]) -> dict[str, object]:
    """Timings of 1 s runs, three rounds, from (wall, CPU) seconds per simulated second."""
    names = {"py": table.PY, "compiled": table.COMPILED, "lean": table.LEAN, "cpp": table.CPP}
    return {
        names[k]: table.Timing([w, w * 1.01, w * 0.99], [c, c, c], 1.0)
        for k, (w, c) in per_second.items()
    }


def _row(rows: list[tuple[str, ...]], loop: str) -> dict[str, str]:
    found = [r for r in rows if r[1] == loop or r[1].startswith(f"{loop}, ")]
    assert len(found) == 1, (loop, rows)
    return dict(zip(table.HEAD, found[0], strict=True))


def test_rows_follow_from_the_numbers() -> None:
    """×RT, speed vs lean, time vs C++ and the three verdicts of each taskspace row."""
    t = _timings(py=(0.1, 0.1), compiled=(0.005, 0.005), lean=(0.02, 0.02), cpp=(0.003, 0.003))
    rows = table.case_rows("case A", 150.0, t, {})
    py, comp = _row(rows, table.PY), _row(rows, table.COMPILED)
    assert py["×RT wall"] == "10" and py["×RT CPU"] == "10"
    assert comp["×RT wall"] == "200" and comp["speed vs lean wall / CPU"] == "4 / 4"
    assert comp["time vs C++ wall / CPU"] == "1.67 / 1.67"
    assert comp["goal ×RT"] == "≥ 150× met"
    assert comp["goal vs lean"] == "≥ 1.5× met" and comp["goal vs C++"] == "≤ 2× met"
    assert py["goal ×RT"] == "≥ 150× MISSED" and py["goal vs lean"] == "≥ 1.5× MISSED"
    assert py["goal vs C++"] == "≤ 2× MISSED"
    lean = _row(rows, table.LEAN)  # references carry no goals
    assert lean["speed vs lean wall / CPU"] == "1 / 1" and lean["goal ×RT"] == ""


def test_a_goal_met_on_one_clock_only_is_not_met() -> None:
    t = _timings(compiled=(0.008, 0.006), lean=(0.02, 0.02))  # 125× wall, 167× CPU
    comp = _row(table.case_rows("c", 150.0, t, {}), table.COMPILED)
    assert comp["goal ×RT"] == "≥ 150× MISSED (met on CPU time only)"
    assert comp["goal vs C++"] == "≤ 2× not measured"  # no C++ floor in this case


def test_not_covered_row_has_the_reason_and_no_verdicts() -> None:
    t = _timings(py=(0.1, 0.1), lean=(0.02, 0.02))
    why = "the controller's task 'pose' is not a position task"
    rows = table.case_rows("UR5", math.nan, t, {table.COMPILED: why, table.CPP: "no floor"})
    assert [r[1].split(",")[0] for r in rows] == [table.PY, table.COMPILED, table.LEAN,
                                                  table.CPP]  # fmt: skip
    comp = _row(rows, table.COMPILED)
    assert comp["loop"] == f"{table.COMPILED}, not covered: {why}"
    assert comp["×RT wall"] == comp["×RT CPU"] == "—"
    assert comp["goal ×RT"] == ""  # the case states no real-time goal
    assert comp["goal vs lean"] == "≥ 1.5× not measured"
    cpp = _row(rows, table.CPP)
    assert cpp["loop"] == f"{table.CPP}, not run: no floor" and cpp["goal vs lean"] == ""


def test_summary_counts_the_verdict_cells() -> None:
    rows = table.case_rows(
        "A", 150.0, _timings(compiled=(0.005, 0.005), lean=(0.02, 0.02), cpp=(0.003, 0.003)), {}
    ) + table.case_rows(
        "B", 80.0, _timings(py=(0.1, 0.1), lean=(0.02, 0.02)), {table.COMPILED: "why"}
    )  # fmt: skip
    lines = table.summary(rows)
    assert lines[0] == (
        f"{table.PY}: 0 of 3 goals met — missed: B (×RT, vs lean) — not measured: B (vs C++)"
    )
    assert lines[1] == (
        f"{table.COMPILED}: 3 of 6 goals met — not measured: B (×RT, vs lean, vs C++)"
    )


def test_table_is_aligned_markdown() -> None:
    rows = table.case_rows("A", 150.0, _timings(py=(0.1, 0.1), lean=(0.02, 0.02)), {})
    lines = table.table(rows).splitlines()
    assert len({len(line) for line in lines}) == 1  # one width: aligned
    assert lines[1].startswith("|:") and len(lines) == 2 + len(rows)


@pytest.fixture(scope="module")
def run() -> ModuleType:
    return _load("run")


def test_compiled_status_is_the_runs_own_record(run: ModuleType) -> None:
    """The "not covered" reason is what ``loop="auto"`` records for the case, not a text."""
    cases = _load("cases")
    for name in ("ur5_pose", "two_link"):
        case = cases.case_named(name)
        ran = cases.taskspace_run(case, 10 * case.dt, loop="auto").meta["loop"]
        expected = "" if ran["kind"] == "compiled" else ran["reason"]
        assert run.compiled_status(case) == expected


def test_a_handed_over_compiled_run_is_not_covered(run: ModuleType) -> None:
    cases = _load("cases")
    case = cases.case_named("two_link")
    run.LOOPS_RAN.clear()
    run.LOOPS_RAN[(case.label, table.COMPILED)] = [
        {"kind": "compiled", "reason": "the built-in controller and plant"},
        {"kind": "python", "reason": "handed over at t = 0.5 s: a stop"},
    ]
    timings = _timings(compiled=(0.005, 0.005), lean=(0.02, 0.02))
    absent: dict[str, str] = {}
    run._handed_over(case, timings, absent)
    assert table.COMPILED not in timings
    assert absent[table.COMPILED] == (
        "loop='compiled' ran the Python loop: handed over at t = 0.5 s: a stop"
    )
    run.LOOPS_RAN.clear()


def test_references_that_cannot_run_a_case_say_why(run: ModuleType) -> None:
    cases = _load("cases")
    _, absent = run.runners(cases.case_named("panda_osc"), "no floor", {}, (0.1, 0.01), False)
    assert "roboticstoolbox" in absent[table.RTB]
    loops, absent = run.runners(cases.case_named("pmdc"), "no floor", {}, (0.1, 0.01), True)
    assert table.RTB in absent and table.LEAN in loops and table.LEAN_NP in loops


def test_monte_carlo_line_judges_both_clocks() -> None:
    mc = _load("mc_goal")
    full = mc.line("case", mc.FULL, 6.0, 5.5)
    assert full.endswith("goal ≥ 5×: met") and "1000 runs of 1 s," in full
    quick = mc.line("case", mc.QUICK, 6.0, 4.0)
    assert quick.endswith("goal ≥ 5×: MISSED (met on wall time only)")
    assert "quick form" in quick


def test_monte_carlo_stop_is_reported_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows that differ stop batch.py; the run keeps its table and says why in the line."""
    mc = _load("mc_goal")

    def differ(specs: object, sample: int) -> None:
        raise SystemExit("the batch rows differ from the one-at-a-time rows")

    monkeypatch.setattr(mc.bench_batch, "measure", differ)
    lines = mc.lines(mc.Size(2, 0.01, 1))
    assert len(lines) == len(mc.bench_batch.CASES)
    assert all(line.endswith("not measured: the batch rows differ from the one-at-a-time rows")
               for line in lines)  # fmt: skip


def test_monte_carlo_compiled_clause_is_figures_only() -> None:
    mc = _load("mc_goal")
    clause = mc.compiled_clause(mc.Timing(0.01, 0.02), mc.Timing(0.02, 0.03), mc.Timing(0.1, 0.2))
    assert "2.00× / 1.50× one compiled run" in clause and "10.00× / 10.00× one Python" in clause
    text = mc.line("case", mc.QUICK, 6.0, 6.0, clause)
    assert "goal ≥ 5×: met; with loop='auto'" in text and text.endswith("(wall / CPU)")
