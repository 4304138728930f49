"""Collecting the problems one check finds, and pointing warnings at the user's code."""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence

from ...errors import UrdfError, UrdfWarning

_MAX_LISTED = 10
# taskspace/ itself: description/checks/ is two levels below it
_PACKAGE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Problems:
    """Problems found by one check: raised together as one error, or warned once."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.errors: list[str] = []
        self.warnings: list[str] = []

    def finish(self) -> None:
        """Raise one :class:`UrdfError` listing the errors, else warn once about the rest."""
        if self.errors:
            raise UrdfError(self._format(self.errors))
        if self.warnings:
            warnings.warn(self._format(self.warnings), UrdfWarning, stacklevel=user_stacklevel())

    def _format(self, items: list[str]) -> str:
        if len(items) == 1:
            return f"{self.source}: {items[0]}"
        shown = "\n  - ".join(items[:_MAX_LISTED])
        more = f"\n  ... and {len(items) - _MAX_LISTED} more" if len(items) > _MAX_LISTED else ""
        return f"{self.source}: {len(items)} problems:\n  - {shown}{more}"


def user_stacklevel() -> int:
    """Stack level (for ``warnings.warn`` called by our caller) of the first frame outside
    the taskspace package, so a warning points at the user's line, not at taskspace."""
    frame, level = sys._getframe(1), 1
    while frame.f_back is not None and _inside_package(frame.f_code.co_filename):
        frame, level = frame.f_back, level + 1
    return level


def _inside_package(filename: str) -> bool:
    return filename == _PACKAGE or filename.startswith(_PACKAGE + os.sep)


def names(items: Sequence[str], limit: int = 12) -> str:
    """``'a', 'b', ... (N in all)``: a list of names, shortened for messages."""
    shown = ", ".join(repr(n) for n in items[:limit])
    return shown + (f", ... ({len(items)} in all)" if len(items) > limit else "")
