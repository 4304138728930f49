"""One start configuration for every entry point (CLI, ``compare_mappings``, ``sweep``).

:func:`start_configuration` returns a *well-conditioned* configuration *inside the
joint limits*, deterministically, for any arm:

1. ``q0`` given: it is checked (:meth:`~taskspace.Arm.check_q`) and used as it is;
2. the paper's two-link arm (``arm.name == "two_link"``): the paper's start on its
   path (:func:`~taskspace.trajectories.paper_two_link_start_q`);
3. an arm with a preset (:data:`PRESETS`, by ``arm.name``): the preset;
4. otherwise the best of a fixed candidate set: the neutral configuration and
   :data:`CANDIDATES` configurations drawn (seed 0) uniformly from the *inner*
   ``1 − 2 MARGIN`` of each joint's range (±π where the URDF gives none, e.g. a continuous
   joint), ranked by the conditioning score

   .. math:: s(q) = \\sigma_{min}(J(q)) \\quad [\\text{m/rad}],

   the smallest singular value of the task Jacobian (the distance to the nearest
   singularity: J⁺ amplifies a task error by up to 1/σ_min). The neutral configuration
   is kept when it lies inside the inner range and ``s(neutral) ≥ NEUTRAL_SHARE`` of
   the best score (a familiar pose when it is good enough); the neutral pose of iiwa or
   Kinova Gen3 (straight up, σ_min ≈ 0) never is.

The same arm therefore starts at the same configuration in ``taskspace simulate``,
``taskspace compare``, :func:`~taskspace.studies.compare_mappings` and a sweep run.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .arm import Arm
from .limits import dof_limits

PRESETS: dict[str, tuple[float, ...]] = {
    "ur3": (0.0, -1.2, 1.6, -1.9, -1.5708, 0.0),
    "ur5": (0.0, -1.2, 1.6, -1.9, -1.5708, 0.0),
    "ur10": (0.0, -1.2, 1.6, -1.9, -1.5708, 0.0),
    "panda": (0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.785),
}
"""Hand-picked well-conditioned starts [rad] of some example arms, by ``arm.name``."""

CANDIDATES = 64
"""Number of seeded random candidates searched when an arm has no preset."""
MARGIN = 0.15
"""Share of each joint's range kept free at both ends (the start is away from the stops)."""
NEUTRAL_SHARE = 0.5
"""The neutral configuration is kept if its score is at least this share of the best."""
_SEED = 0
_RANK_TOL = 1e-8


def conditioning(arm: Arm, q: ArrayLike) -> float:
    """``σ_min(J(q))`` [m/rad]: the smallest singular value of the task Jacobian."""
    s = np.linalg.svd(arm.jacobian(q), compute_uv=False)
    return float(s[-1]) if s.size else 0.0


def _score(arm: Arm, q: np.ndarray) -> tuple[int, float]:
    """(numerical rank of J, smallest singular value above the rank tolerance)."""
    s = np.linalg.svd(arm.jacobian(q), compute_uv=False)
    if not s.size or not s[0] > 0:
        return 0, 0.0
    kept = s[s > _RANK_TOL * s[0]]
    return int(kept.size), float(kept[-1])


def inner_limits(arm: Arm, margin: float = MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF ``(lo, hi)`` [rad or m] of the inner part of each joint's range (nv,).

    A joint without a usable range (:func:`dof_limits`) gets ±π; ranges wider than ±π
    are cut to ±π. ``margin`` of the range is removed at each end.
    """
    lo, hi = dof_limits(arm)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    width = hi - lo
    return lo + margin * width, hi - margin * width


def _candidates(arm: Arm, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    rng = np.random.default_rng(_SEED)
    return [arm.q_from_angles(rng.uniform(lo, hi)) for _ in range(CANDIDATES)]


def _preset(arm: Arm) -> np.ndarray | None:
    if arm.name == "two_link":
        from .trajectories import paper_two_link_start_q

        lengths = [float(np.linalg.norm(p.translation)) for p in arm.link_placements()[1:]]
        return np.asarray(paper_two_link_start_q(lengths[0], lengths[1]), dtype=float)
    preset = PRESETS.get(arm.name.lower())
    return np.array(preset) if preset is not None and len(preset) == arm.nq else None


def start_configuration(arm: Arm, q0: ArrayLike | None = None) -> np.ndarray:
    """The start configuration q (nq,) of a run on ``arm`` (rules in the module docstring).

    Parameters
    ----------
    arm :
        The (model) arm.
    q0 :
        An explicit start (nq,), returned checked; ``None`` to choose one.

    Returns
    -------
    numpy.ndarray
        A new array; deterministic for a given arm (no global random state is used).
    """
    if q0 is not None:
        return np.array(arm.check_q(q0), dtype=float)
    preset = _preset(arm)
    if preset is not None:
        return preset
    lo, hi = inner_limits(arm)
    neutral = arm.neutral()
    theta = arm.angles(neutral)
    inside = bool(np.all((theta >= lo) & (theta <= hi)))
    home = neutral if inside else arm.q_from_angles(np.clip(theta, lo, hi))
    best = max(_candidates(arm, lo, hi), key=lambda q: _score(arm, q))
    (rank, best_s), (home_rank, home_s) = _score(arm, best), _score(arm, home)
    if home_rank >= rank and home_s >= NEUTRAL_SHARE * best_s:
        return home
    if rank == 0 or not math.isfinite(best_s):
        return home
    return best


__all__ = [
    "CANDIDATES",
    "MARGIN",
    "NEUTRAL_SHARE",
    "PRESETS",
    "conditioning",
    "dof_limits",
    "inner_limits",
    "start_configuration",
]
