"""Every script in examples/ runs headless (quick mode: `--quick` or TASKSPACE_QUICK=1)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def _check_identify_then_control(out: str) -> None:
    """Identified models beat the nominal one when the encoders close the loop; the Panda
    calibration predicts held-out positions to < 0.1 mm RMS from 50 poses."""
    rows = {
        line.split("|")[1].strip(): [float(v) for v in line.split("|")[2:-1]]
        for line in out.splitlines()
        if line.startswith("| ") and line.split("|")[2].strip()[:1].isdigit()
    }
    assert set(rows) == {"nominal", "offline fit", "online RLS"}, out
    final = {label: vals[2] for label, vals in rows.items()}  # encoders: final error [mm]
    assert final["nominal"] > 10.0 and final["offline fit"] < 1.0 and final["online RLS"] < 1.0
    held_out = [
        float(line.split("held-out RMS ")[1].split()[0])
        for line in out.splitlines()
        if " 50 select_poses" in line
    ]
    assert held_out and held_out[0] < 0.1, out


CHECKS = {"identify_then_control.py": _check_identify_then_control}


def _argv(script: Path, tmp_path: Path) -> list[str]:
    """Every script takes --quick (argparse exits 2 on an unknown option: no silent skip)."""
    argv = [sys.executable, str(script), "--quick"]
    if '"--out"' in script.read_text(encoding="utf-8"):
        argv += ["--out", str(tmp_path / "out")]
    return argv


def test_there_are_examples():
    names = {s.name for s in SCRIPTS}
    assert {
        "two_link_paper.py",
        "ur5_transpose.py",
        "panda_redundant.py",
        "compare_mappings.py",
        "identify_then_control.py",
        "meshcat_live.py",
    } <= names


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_example_runs(script, tmp_path):
    text = script.read_text(encoding="utf-8")
    assert text.startswith('"""') and text.split("\n", 1)[0].endswith('"""'), "one-line docstring"
    assert 'if __name__ == "__main__":' in text
    assert 'os.environ.get("TASKSPACE_QUICK") == "1"' in text, "TASKSPACE_QUICK=1 = --quick"
    env = {k: v for k, v in os.environ.items() if k != "TASKSPACE_QUICK"}
    env["MPLBACKEND"] = "Agg"
    done = subprocess.run(
        _argv(script, tmp_path), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "an example should print what it shows"
    if script.name in CHECKS:
        CHECKS[script.name](done.stdout)
