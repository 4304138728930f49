"""taskspace's compiled closed loop (optional); taskspace.compiled drives it."""

import pinocchio  # noqa: F401  (loads libpinocchio_default before the module needs it)

from ._loop import ABI, roundtrip, run

__all__ = ["ABI", "roundtrip", "run"]
