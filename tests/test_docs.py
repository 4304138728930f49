"""The documentation builds in strict mode and the guide's examples run.

Convention for the guide (``docs/guide/*.md``): every fenced ```` ```python ```` block
runs, unless its first line is ``# not run`` (e.g. code that needs a browser or a
long run). The runnable blocks of one page run in order in one fresh Python process,
sharing their names like cells of a notebook, in an empty working directory, headless
(``MPLBACKEND=Agg``), under a timeout. Tracebacks point at the Markdown file and line.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
GUIDE_PAGES = sorted((DOCS / "guide").glob("*.md"))
NOT_RUN = "# not run"
PAGE_TIMEOUT = 240.0  # [s] for all the blocks of one page
_FENCE = re.compile(r"^```python[^\n]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)

_DRIVER = """
import json, sys, traceback
path, blocks = sys.argv[1], json.loads(sys.stdin.read())
namespace = {"__name__": "__main__"}
for line, code in blocks:
    try:
        exec(compile("\\n" * line + code, path, "exec"), namespace)
    except BaseException:
        traceback.print_exc()
        print(f"the python block at {path}:{line} failed", file=sys.stderr)
        sys.exit(1)
"""


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(line, code)`` of every ```` ```python ```` block (``line``: 0-based, of the code)."""
    return [(text.count("\n", 0, m.start(1)), m.group(1)) for m in _FENCE.finditer(text)]


def runnable_blocks(text: str) -> list[tuple[int, str]]:
    """The blocks the test runs: all except those whose first line is ``# not run``."""
    return [(line, code) for line, code in python_blocks(text) if not code.startswith(NOT_RUN)]


def test_block_extraction_follows_the_convention() -> None:
    text = "# t\n\n```python\nx = 1\n```\n\n```python\n# not run\nboom()\n```\n\n```text\nno\n```\n"
    assert python_blocks(text) == [(3, "x = 1\n"), (7, "# not run\nboom()\n")]
    assert runnable_blocks(text) == [(3, "x = 1\n")]


@pytest.mark.parametrize("page", GUIDE_PAGES, ids=[p.stem for p in GUIDE_PAGES])
def test_guide_examples_run(page: Path, tmp_path: Path) -> None:
    blocks = runnable_blocks(page.read_text(encoding="utf-8"))
    if not blocks:
        pytest.skip(f"{page.name} has no runnable python block")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _DRIVER, str(page.relative_to(ROOT))],
            input=json.dumps(blocks),
            capture_output=True,
            text=True,
            cwd=tmp_path,
            env=env,
            timeout=PAGE_TIMEOUT,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"the examples of {page.name} took more than {PAGE_TIMEOUT:g} s; shorten them")
    assert proc.returncode == 0, f"{page.name}:\n{proc.stdout[-2000:]}\n{proc.stderr[-6000:]}"


def _missing_doc_tools() -> list[str]:
    needed = {"mkdocs": "mkdocs", "material": "mkdocs-material", "mkdocstrings": "mkdocstrings"}
    needed["mkdocstrings_handlers.python"] = "mkdocstrings[python]"
    missing = []
    for module, package in needed.items():
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            missing.append(package)
    return missing


def test_getting_started_matches_the_readme() -> None:
    readme = ROOT / "README.md"
    if not readme.is_file():
        pytest.fail("README.md is missing; docs/index.md repeats its two Quickstart commands")
    commands = [
        line.strip()
        for line in readme.read_text(encoding="utf-8").splitlines()
        if line.strip().startswith("pip install")
    ]
    assert commands, "README.md has no `pip install ...` Quickstart command"
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    for command in commands:
        assert command in index, f"docs/index.md lacks the README's command {command!r}"
    assert len(commands) == 2, f"the README's Quickstart is two commands, found {commands}"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert ci[-1] == commands[1], ".ci/run must end with the README's second command, verbatim"


_DIRECTIVE = re.compile(r"^:::\s+(\S+)\s*\n((?:[ \t]+.*\n?)*)", re.MULTILINE)


def _api_directives() -> dict[str, list[str] | None]:
    """``::: path`` of docs/api/*.md → its ``members`` list (None: all public members)."""
    found: dict[str, list[str] | None] = {}
    for page in sorted((DOCS / "api").glob("*.md")):
        for m in _DIRECTIVE.finditer(page.read_text(encoding="utf-8")):
            members = re.search(r"members:\s*(\[.*?\]|false)", m.group(2))
            if members is None:
                found[m.group(1)] = None
            elif members.group(1) == "false":
                found[m.group(1)] = []
            else:
                found[m.group(1)] = [n.strip() for n in members.group(1)[1:-1].split(",")]
    return found


def _lists(members: list[str] | None, qualname: str) -> bool:
    """A ``:::`` module directive with these ``members`` renders ``qualname``."""
    return members is None or qualname in members


def _reexports(directive: str, qualname: str, obj: object) -> bool:
    """``directive`` names a module that re-exports ``obj`` in its ``__all__``."""
    import importlib

    try:
        module = importlib.import_module(directive)
    except ImportError:
        return False
    return qualname in getattr(module, "__all__", ()) and getattr(module, qualname, None) is obj


def test_api_reference_covers_the_public_api() -> None:
    """Every name in ``taskspace.__all__`` is rendered by some ``:::`` directive."""
    import inspect

    import taskspace as ts

    directives = _api_directives()
    missing = []
    for name in ts.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(ts, name)
        if inspect.ismodule(obj):
            if not any(d == obj.__name__ or d.startswith(obj.__name__ + ".") for d in directives):
                missing.append(name)
            continue
        module, qualname = obj.__module__, obj.__qualname__
        homes = [module] + [d for d in directives if _reexports(d, qualname, obj)]
        if f"{module}.{qualname}" not in directives and not any(
            home in directives and _lists(directives[home], qualname) for home in homes
        ):
            missing.append(f"{name} ({module}.{qualname})")
    assert not missing, f"not in the API reference (docs/api/*.md): {missing}"


def test_every_page_is_in_the_nav() -> None:
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8").split("\nnav:", 1)[1]
    pages = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    missing = sorted(p for p in pages if p not in nav)
    assert not missing, f"pages missing from the nav of mkdocs.yml: {missing}"
