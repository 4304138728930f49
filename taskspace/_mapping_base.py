"""The base class of the task-to-joint mappings (:mod:`taskspace.mappings`)."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_matrix, as_vector


class Mapping(ABC):
    """A task-to-joint mapping ``u = T(J) f`` (section 4).

    Attributes
    ----------
    name :
        Short name accepted by :func:`make_mapping`.
    inverts :
        True if ``T(J)`` is a (generalised) inverse of J (J⁻¹, J⁺, DLS): the output is
        the joint-space image of a task displacement. False for Jᵀ: the output is the
        torque work-conjugate to a task force.
    """

    name: str = "mapping"
    inverts: bool = True

    @abstractmethod
    def task_to_joint(self, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Map the task vector ``f`` (m,) to joint space through ``J`` (m, n): returns (n,).

        The controller's fast path: ``J`` and ``f`` must be finite float64 arrays (not
        checked). Call the mapping itself, ``mapping(J, f)``, for checked input.
        """

    def __call__(self, J: ArrayLike, f: ArrayLike) -> np.ndarray:
        """Validated form of :meth:`task_to_joint`: lists, integer or strided arrays accepted.

        Raises
        ------
        DimensionError
            If ``J`` is not 2-D or ``f`` does not have one entry per row of ``J``.
        NonFiniteError
            If either holds NaN or Inf.
        """
        J = as_matrix("J", J)
        return self.task_to_joint(J, as_vector("f", f, J.shape[0]))

    def matrix(self, J: ArrayLike) -> np.ndarray:
        """The (n, m) matrix T(J) with ``task_to_joint(J, f) == T(J) @ f`` (for analysis)."""
        J = as_matrix("J", J)
        return np.column_stack([self.task_to_joint(J, col) for col in np.eye(J.shape[0])])

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


__all__ = ["Mapping"]
