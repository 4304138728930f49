"""The layering is a test: the import-linter contracts of pyproject.toml hold.

cli/ on top, then studies/ and viewer/, then the core data flow, description/ (URDF in
and out) below the control and simulation layers, and no import cycles between the
modules and subpackages of taskspace. ``lint-imports`` prints which import breaks a
contract.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import taskspace as ts

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept() -> None:
    pytest.importorskip("importlinter", reason="import-linter is in the test extra")
    script = "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())"
    proc = subprocess.run(
        [sys.executable, "-c", script, "--no-cache"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-6000:]
    assert "0 broken" in out and " KEPT" in out


def test_the_version_is_written_once() -> None:
    """pyproject.toml reads the version from taskspace/_version.py (dynamic)."""
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert 'dynamic = ["version"]' in text and "\nversion = " not in text.split("[tool.")[0]
    assert ts.__version__ == ts._version.__version__


def test_no_internal_ticket_numbers_in_code_tests_or_docs() -> None:
    """Docstrings and comments say what the code does, not which ticket asked for it."""
    import re

    pattern = re.compile(r"\b[Ii]ssue (?:#?\d+)|\b[Ff]inding \d+\b")
    found = []
    for folder in ("taskspace", "tests", "benchmarks", "examples", "docs"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix not in (".py", ".md") or path == Path(__file__):
                continue
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not found, "\n".join(found)
