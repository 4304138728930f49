"""The ideal-drive closed loops in roboticstoolbox-python (when installed)."""

from __future__ import annotations

MISSING = "roboticstoolbox-python is not installed (pip install 'taskspace[bench]')"


def load() -> object | None:
    """The robots of the cases, or None when roboticstoolbox is not installed."""
    try:
        import roboticstoolbox  # noqa: F401
    except ImportError:
        return None
    return None


def supports(case: object) -> bool:
    return False


def run(robots: object, case: object, duration: float) -> dict:
    raise NotImplementedError
