"""Progress reporting shared by the long-running studies (paper, compare)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any


def progress_reporter(
    progress: bool | Callable[[str], None], total: int, desc: str
) -> tuple[Any, Callable[[str], None]]:
    """A tqdm bar (or ``None``) and a function that prints one line per finished run.

    ``progress`` is ``True`` for a bar on stderr, ``False`` for silence, or a callable
    that receives each line instead. Lines go to stderr, never into the study's stdout.
    """
    if callable(progress):
        return None, progress
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit="run", desc=desc)
        return bar, lambda line: bar.write(line, file=sys.stderr)
    return None, lambda _line: None
