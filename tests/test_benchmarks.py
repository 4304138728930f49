"""benchmarks/calls.py --quick prints one well-formed table (structure only: no timing asserts)."""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "benchmarks" / "calls.py"
HEAD = ["measure", "unit", "taskspace", "goal", "raw pin", "ts/raw", "rtb", "rtb/ts", "rtb goal"]
ARMS = ("two_link", "ur5", "panda")
SQUARE = ("two_link",)  # J⁻¹ needs a square J: UR5 and Panda have 3 × 6 and 3 × 7
MEASURES = (
    [f"{call} {arm}" for arm in ARMS for call in ("jacobian", "gravity", "rnea")]
    + [
        f"step {m} {arm}"
        for arm in ARMS
        for m in ("transpose", "inverse", "pinv", "dls")
        if m != "inverse" or arm in SQUARE
    ]
    + ["identify planar 1e5 samples", "identify panda 300 poses"]
)
RTB_MEASURES = {m for m in MEASURES if m.split()[0] in ("jacobian", "gravity", "rnea")} | {
    f"step transpose {arm}" for arm in ARMS
}
GOALS = {  # measure -> goal text printed next to its figure
    "step transpose panda": "≤ 6 µs",
}


def run_quick(tmp_path: Path, hide_rtb: bool) -> str:
    """stdout of ``calls.py --quick``; ``hide_rtb`` shadows roboticstoolbox by a failing import."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    if hide_rtb:
        fake = tmp_path / "roboticstoolbox"
        fake.mkdir()
        (fake / "__init__.py").write_text("raise ImportError('hidden by the test')\n")
        env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    done = subprocess.run(
        [sys.executable, str(RUN), "--quick"],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
        cwd=tmp_path,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def parse(stdout: str) -> dict[str, dict[str, str]]:
    """The Markdown table's rows by measure (exactly one table in the output)."""
    lines = [line for line in stdout.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == HEAD
    assert set(lines[1]) <= set("|:-")
    body = lines[2:]
    assert all(line.endswith("|") for line in body)
    assert len({len(line) for line in lines}) == 1  # aligned
    rows = {}
    for line in body:
        row = dict(zip(HEAD, (c.strip() for c in line.strip("|").split("|")), strict=True))
        assert row["measure"] not in rows
        rows[row["measure"]] = row
    return rows


def number(cell: str) -> float:
    return math.nan if cell == "—" else float(cell)


def check_table(rows: dict[str, dict[str, str]], rtb: bool) -> None:
    assert list(rows) == MEASURES
    for name, row in rows.items():
        assert row["unit"] in ("µs", "ms", "×RT")
        ts, raw, ratio = number(row["taskspace"]), number(row["raw pin"]), number(row["ts/raw"])
        assert ts > 0 and raw > 0
        expected = raw / ts if row["unit"] == "×RT" else ts / raw  # a ratio of times
        assert ratio == pytest.approx(expected, rel=0.02)
        if name in GOALS:
            assert row["goal"].startswith(GOALS[name])
        if row["goal"]:
            assert row["goal"].endswith((" met", " MISSED"))
        if name not in RTB_MEASURES:
            assert (row["rtb"], row["rtb/ts"]) == ("—", "—")
        elif not rtb:
            assert (row["rtb"], row["rtb/ts"]) == ("not installed", "—")
        else:
            slower = number(row["rtb/ts"])
            rtb_figure = number(row["rtb"])
            expected = ts / rtb_figure if row["unit"] == "×RT" else rtb_figure / ts
            assert slower == pytest.approx(expected, rel=0.02)
        assert row["rtb goal"] == ""


def test_quick_table_without_roboticstoolbox(tmp_path: Path) -> None:
    """The CI case (no bench extra): the rtb column says 'not installed'."""
    out = run_quick(tmp_path, hide_rtb=True)
    assert "roboticstoolbox not installed" in out
    check_table(parse(out), rtb=False)


@pytest.mark.skipif(
    importlib.util.find_spec("roboticstoolbox") is None,
    reason="roboticstoolbox-python not installed (pip install 'taskspace[bench]')",
)
def test_quick_table_with_roboticstoolbox(tmp_path: Path) -> None:
    out = run_quick(tmp_path, hide_rtb=False)
    check_table(parse(out), rtb=True)
