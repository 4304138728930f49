"""Type aliases shared by the library's annotations (no runtime behaviour).

* :data:`FloatArray` — a float64 numpy array, what the validators in
  :mod:`taskspace._validation` return and most computations produce.
* :data:`JsonDict` — a JSON object as read from or written to a file (``meta``,
  run descriptions, summaries): string keys, values of any JSON type, so ``Any`` is
  the honest value type (each reader checks the keys it uses).
"""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

FloatArray: TypeAlias = NDArray[np.float64]
"""A float64 array of any shape."""

JsonDict: TypeAlias = dict[str, Any]
"""A JSON object: string keys, values of any JSON type (numbers, strings, lists, objects)."""

__all__ = ["FloatArray", "JsonDict"]
