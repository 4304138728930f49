"""Every script in examples/ runs headless (quick mode: `--quick` or TASKSPACE_QUICK=1)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
EXTRA_ARGS = {"meshcat_live.py": ["--duration", "0.5", "--speed", "10"]}


def _argv(script: Path, tmp_path: Path) -> list[str]:
    argv = [sys.executable, str(script)]
    if '"--quick"' in script.read_text(encoding="utf-8"):
        argv.append("--quick")
    if '"--out"' in script.read_text(encoding="utf-8"):
        argv += ["--out", str(tmp_path / "out")]
    return argv + EXTRA_ARGS.get(script.name, [])


def test_there_are_examples():
    names = {s.name for s in SCRIPTS}
    assert {
        "two_link_paper.py",
        "ur5_transpose.py",
        "panda_redundant.py",
        "compare_mappings.py",
    } <= names


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_example_runs(script, tmp_path):
    text = script.read_text(encoding="utf-8")
    assert text.startswith('"""') and text.split("\n", 1)[0].endswith('"""'), "one-line docstring"
    assert 'if __name__ == "__main__":' in text
    env = dict(os.environ, TASKSPACE_QUICK="1", MPLBACKEND="Agg")
    done = subprocess.run(
        _argv(script, tmp_path), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "an example should print what it shows"
