"""Several arms in one Pinocchio model, side by side: one ``pin.aba`` call for all of them.

:func:`stack_models` builds a model whose universe carries K arms as separate subtrees,
each a copy of one run's model (joints, placements, inertias, armature; gravity shared).
Its configuration is the runs' ``q`` one after the other, ``Q = [q_1; …; q_K]``, and so
are ``v``, ``τ`` and ``q̈``.

Why the stacked call gives each run's ``pin.aba`` bit for bit: ABA's three passes (the
local convention, ``pin.aba``'s default) visit every joint once and combine only a joint's
own quantities with its parent's (``v_i = S q̇_i + ⁱX_λ v_λ``, ``Y_λ += ⁱX_λᵀ Y_i ⁱX_λ``,
``a_i = ⁱX_λ a_λ + …``); the universe, the common parent of the K roots, starts every
pass with the same values (``v₀ = 0``, ``a₀ = −g``) and takes nothing back (no sum runs
into joint 0). So each arm's joints see the same operands in the same order as in their
own model, and the same compiled joint code gives the same bits. ``tests/test_batch.py``
checks this on random states, and the lock-step rows against one-at-a-time runs.

:class:`StackedAba` cuts a batch's rows into chunks of such models (a stacked ``Data``
holds ``(K nv)²`` matrices, so K is kept to :data:`STACK_NV` degrees of freedom per
model). For the two-link arm, one call per chunk costs ~1.2 µs per run against ~2.7 µs
for one ``pin.aba`` call per run (binding overhead dominates a two-joint ABA).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

STACK_NV = 64
"""Most degrees of freedom per stacked model (K = max(1, STACK_NV // nv) arms)."""


def stack_models(models: Sequence[pin.Model]) -> pin.Model:
    """One model with the arms ``models`` side by side, each its own subtree of the universe.

    The models must share ``gravity`` (:class:`StackedAba` chunks them so) and have no
    mimic joints (the caller's fast path has only revolute and prismatic joints). Returns
    the stacked model; joint
    ``j`` of arm ``k`` keeps its type, placement and inertia, its coordinates follow those
    of arm ``k − 1``.
    """
    big = pin.Model()
    big.gravity = models[0].gravity
    for k, m in enumerate(models):
        base = big.njoints - 1  # joint j of this arm becomes base + j
        for j in range(1, m.njoints):
            p = m.parents[j]
            parent = 0 if p == 0 else base + p
            jid = big.addJoint(parent, m.joints[j], m.jointPlacements[j], f"arm{k}/{m.names[j]}")
            big.inertias[jid] = m.inertias[j]  # a copy: no `+=` (which recomputes the inertia)
    big.armature = np.concatenate([np.asarray(m.armature, dtype=float) for m in models])
    return big


class StackedAba:
    """``q̈ = ABA(q, q̇, τ)`` of N runs, each its own model, in one call per chunk of arms.

    ``models[i]`` is run ``i``'s model (all with the same ``nq``, ``nv``). :meth:`__call__`
    takes the (N, nq), (N, nv), (N, nv) rows and writes the (N, nv) accelerations; every
    row equals ``pin.aba(models[i], data, q_i, v_i, τ_i)`` (module docstring).
    """

    def __init__(self, models: Sequence[pin.Model]) -> None:
        per = max(1, STACK_NV // max(models[0].nv, 1))
        self.chunks: list[tuple[pin.Model, pin.Data, int, int]] = []
        start = 0
        while start < len(models):  # runs in order, up to `per` of one gravity per chunk
            g = models[start].gravity.vector
            stop = start + 1
            while (
                stop < len(models)
                and stop - start < per
                and np.array_equal(models[stop].gravity.vector, g)
            ):
                stop += 1
            big = stack_models(models[start:stop])
            self.chunks.append((big, big.createData(), start, stop))
            start = stop

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray) -> None:
        """``out[i] = ABA_i(q[i], v[i], tau[i])`` for every row (views of a batch buffer)."""
        aba = pin.aba
        for big, data, s, e in self.chunks:
            acc = aba(big, data, q[s:e].ravel(), v[s:e].ravel(), tau[s:e].ravel())
            out[s:e] = acc.reshape(e - s, -1)


__all__ = ["STACK_NV", "StackedAba", "stack_models"]
