"""Perturbations of an arm's kinematic placements: the manufacturing tolerance of the paper.

"Manufacturing tolerances may cause the actual parameters to deviate from the
nominal values" (paper, section 1). These helpers turn a list of SE3 placements
(:meth:`taskspace.Arm.link_placements`) into a perturbed list.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import as_matrix, as_vector
from ..errors import FrameNotFoundError, ParameterError
from .reduce import suggest_names


def _scales(
    length_scale: Sequence[float] | Mapping[str, float] | None, joint_names: list[str]
) -> np.ndarray:
    n = len(joint_names)
    if length_scale is None:
        return np.ones(n)
    if isinstance(length_scale, Mapping):
        scales = np.ones(n)
        for name, factor in length_scale.items():
            if name not in joint_names:
                raise FrameNotFoundError(
                    f"length_scale names joint {str(name)[:60]!r}"
                    + suggest_names(str(name), joint_names, "joints")
                )
            scales[joint_names.index(name)] = float(factor)
    else:
        scales = as_vector("length_scale", length_scale, n)
    if (scales <= 0).any():
        raise ParameterError(f"length_scale factors must be > 0, got {scales}")
    return scales


def perturb_placements(
    placements: list[pin.SE3],
    joint_names: list[str],
    length_scale: Sequence[float] | Mapping[str, float] | None = None,
    translation: ArrayLike | None = None,
    rotation: ArrayLike | None = None,
    std: tuple[float, float] | float | None = None,
    seed: int | np.random.Generator | None = None,
) -> list[pin.SE3]:
    """Return perturbed copies of ``placements`` (n + 1 of them for n joints).

    Placement i + 1 (the far end of link i) has its translation scaled by
    ``length_scale[i]``; then ``translation`` offsets are added and ``rotation``
    vectors composed on the right (R ← R exp₃(δθ)); then random offsets of
    standard deviations ``std`` = (σ_p [m], σ_θ [rad]) are applied.
    """
    count = len(placements)
    scales = _scales(length_scale, joint_names)
    dp = (
        np.zeros((count, 3))
        if translation is None
        else as_matrix("translation", translation, 3, count)
    )
    dr = np.zeros((count, 3)) if rotation is None else as_matrix("rotation", rotation, 3, count)
    if std is not None:
        sigmas = np.atleast_1d(np.asarray(std, dtype=float))
        sp, sr = float(sigmas[0]), float(sigmas[1]) if sigmas.size > 1 else 0.0
        if sp < 0 or sr < 0 or not np.isfinite([sp, sr]).all():
            raise ParameterError(f"std must be finite and >= 0, got {std}")
        rng = np.random.default_rng(seed)
        dp = dp + rng.normal(0.0, sp, (count, 3))
        dr = dr + rng.normal(0.0, sr, (count, 3))
    out = []
    for i, M in enumerate(placements):
        factor = scales[i - 1] if i >= 1 else 1.0
        t = M.translation * factor + dp[i]
        R = M.rotation @ pin.exp3(dr[i])
        out.append(pin.SE3(R, t))
    return out
