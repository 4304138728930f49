"""Progress reporting shared by the long-running studies (paper, compare)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress_reporter(
    progress: bool | Callable[[str], None], total: int, desc: str
) -> Iterator[Callable[[str], None]]:
    """Yield ``report(line)``, called once per finished run with a one-line summary.

    ``progress`` is ``True`` for a tqdm bar on stderr (each line printed above it, the bar
    advanced by one run), ``False`` for silence, or a callable that receives each line
    instead. Lines go to stderr, never into the study's stdout.
    """
    if callable(progress):
        yield progress
        return
    if not progress:
        yield lambda _line: None
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, unit="run", desc=desc)

    def report(line: str) -> None:
        bar.write(line, file=sys.stderr)
        bar.update(1)

    try:
        yield report
    finally:
        bar.close()
