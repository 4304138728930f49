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

:class:`StackedFrames` does the same for a frame's position and its frame Jacobian
(``LOCAL_WORLD_ALIGNED``) on arms of revolute and prismatic joints along their local
axes. ``pin.computeFrameJacobian`` computes them as ``oMi`` by
``pin.forwardKinematics``'s joint step, ``oMf = oMi[parent] · placement`` as
``pin.updateFramePlacements`` does, then per joint column, with ``d = p_i − p_f`` and
``z = R_i e_axis``: ``[d × z; z]`` (revolute) or ``[z; 0]`` (prismatic), Eigen's
three-term cross product ``(d₁z₂ − d₂z₁, d₂z₀ − d₀z₂, d₀z₁ − d₁z₀)``. The stacked model
runs the first two with Pinocchio (one call each per chunk) and the last in numpy on
all runs at once, the same IEEE operations in the same order (the Pinocchio library
here has no fused multiply-add: the test checks the rows bit for bit). The placements are
read through one strided view of the stacked ``Data``'s placement storage, checked
element by element against Pinocchio's own accessors when it is built.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.lib.stride_tricks import as_strided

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


_AXES = {"RX": ("R", 0), "RY": ("R", 1), "RZ": ("R", 2), "PX": ("P", 0), "PY": ("P", 1)}
_AXES["PZ"] = ("P", 2)
_SE3_BYTES = 96  # an SE3 in Pinocchio's std::vector: R (3x3, column-major), then p (3)


def _axes(model: pin.Model) -> list[tuple[str, int]] | None:
    """Per joint 1… of ``model``: (``"R"``/``"P"``, axis); ``None`` if one is another kind."""
    out = []
    for j in range(1, model.njoints):
        kind = _AXES.get(model.joints[j].shortname().removeprefix("JointModel"))
        if kind is None:
            return None
        out.append(kind)
    return out


def _ptr(a: np.ndarray) -> int:
    return int(a.__array_interface__["data"][0])


def _placements(vec: object, n: int) -> np.ndarray | None:
    """A read-only (n, 12) view ``[R col-major | p]`` of the SE3 storage of ``vec``.

    ``vec`` is a Data's ``oMi`` or ``oMf`` (a ``StdVec_SE3``, contiguous, fixed after
    ``createData``). ``None`` when its elements are not laid out as expected (each
    element's rotation and translation accessors, views into the storage, must sit at
    the strided view's offsets).
    """
    items = [vec[i] for i in range(n)]  # type: ignore[index]
    first = items[0].rotation
    if first.dtype != np.float64 or first.strides != (8, 24):
        return None
    base = _ptr(first)
    for i, m in enumerate(items):
        at = base + i * _SE3_BYTES
        if _ptr(m.rotation) != at or _ptr(m.translation) != at + 72:
            return None
    return as_strided(first, shape=(n, 12), strides=(_SE3_BYTES, 8), writeable=False)


class StackedFrames:
    """One frame's position and LOCAL_WORLD_ALIGNED Jacobian per run, all runs at once.

    ``models[i]``, ``frames[i]``: run ``i``'s model and frame id (all models with the
    same joints, in the same order, each revolute or prismatic about a local axis).
    :meth:`__call__` writes every run's ``p_f`` (N, 3) and ``J`` (N, 6, nv), equal to
    ``data.oMf[frame].translation`` and ``pin.computeFrameJacobian(model, data, q, frame,
    LOCAL_WORLD_ALIGNED)`` bit for bit (module docstring). Build it with
    :func:`stacked_frames`, which says ``None`` where this does not apply.
    """

    def __init__(
        self,
        models: Sequence[pin.Model],
        frames: Sequence[int],
        axes: list[tuple[str, int]],
        per: int,
    ) -> None:
        m0 = models[0]
        self.nq, self.nv, nj = m0.nq, m0.nv, m0.njoints - 1
        self.chunks: list[tuple[pin.Model, pin.Data, int, int, np.ndarray, np.ndarray]] = []
        for start in range(0, len(models), per):
            stop = min(start + per, len(models))
            big = stack_models(models[start:stop])
            for k, i in enumerate(range(start, stop)):
                f = models[i].frames[frames[i]]
                joint = 0 if f.parentJoint == 0 else k * nj + f.parentJoint
                big.addFrame(pin.Frame(f"f{k}", joint, f.placement, pin.OP_FRAME), False)
            data = big.createData()
            oMi = _placements(data.oMi, big.njoints)
            oMf = _placements(data.oMf, big.nframes)
            if oMi is None or oMf is None:
                raise _LayoutError
            self.chunks.append((big, data, start, stop, oMi[1:], oMf[1:]))
        # the frame's support (the same joints in every run: checked by stacked_frames)
        support = [j for j in m0.supports[m0.frames[frames[0]].parentJoint] if j > 0]
        rev = [j for j in support if axes[j - 1][0] == "R"]
        pri = [j for j in support if axes[j - 1][0] == "P"]
        self.rev_joint = np.array([j - 1 for j in rev], dtype=np.intp)
        self.rev_col = np.array([m0.joints[j].idx_v for j in rev], dtype=np.intp)
        self.rev_axis = np.array([3 * axes[j - 1][1] for j in rev], dtype=np.intp)
        self.pri_joint = np.array([j - 1 for j in pri], dtype=np.intp)
        self.pri_col = np.array([m0.joints[j].idx_v for j in pri], dtype=np.intp)
        self.pri_axis = np.array([3 * axes[j - 1][1] for j in pri], dtype=np.intp)
        self.nj = nj

    def __call__(self, q: np.ndarray, p: np.ndarray, jac: np.ndarray) -> None:
        """Every run's frame position ``p`` (N, 3) and Jacobian ``jac`` (N, 6, nv) at ``q``."""
        fk, frames = pin.forwardKinematics, pin.updateFramePlacements
        oMi, oMf = [], []
        for big, data, s, e, joints, placed in self.chunks:
            fk(big, data, q[s:e].ravel())
            frames(big, data)
            oMi.append(joints)
            oMf.append(placed)
        n = len(q)
        ji = np.concatenate(oMi).reshape(n, self.nj, 12)  # the copies, after the calls
        pf = np.concatenate(oMf)[:, 9:]
        p[:] = pf
        jac[:] = 0.0
        if self.rev_col.size:  # [d × z; z], d = p_i − p_f, z = R_i e_axis
            z = ji[:, self.rev_joint[:, None], self.rev_axis[:, None] + np.arange(3)]
            d = ji[:, self.rev_joint, 9:] - pf[:, None, :]
            d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
            z0, z1, z2 = z[..., 0], z[..., 1], z[..., 2]
            c = self.rev_col
            jac[:, 0, c] = d1 * z2 - d2 * z1
            jac[:, 1, c] = d2 * z0 - d0 * z2
            jac[:, 2, c] = d0 * z1 - d1 * z0
            jac[:, 3:, c] = z.transpose(0, 2, 1)
        if self.pri_col.size:  # [z; 0]
            z = ji[:, self.pri_joint[:, None], self.pri_axis[:, None] + np.arange(3)]
            jac[:, :3, self.pri_col] = z.transpose(0, 2, 1)


class _LayoutError(Exception):
    """The placements of a Data are not stored as :func:`_placements` expects."""


def stacked_frames(models: Sequence[pin.Model], frames: Sequence[int]) -> StackedFrames | None:
    """A :class:`StackedFrames` for these runs, or ``None`` where it does not apply.

    It applies when every model has the first one's joint kinds (revolute or prismatic
    about a local axis, in the same tree) and frame parent, and Pinocchio stores the
    placements as expected; otherwise the caller computes each run's frame Jacobian
    with its own call.
    """
    axes = _axes(models[0])
    if axes is None:
        return None
    parent = models[0].frames[frames[0]].parentJoint
    for m, f in zip(models, frames, strict=True):
        same = list(m.parents) == list(models[0].parents) and m.frames[f].parentJoint == parent
        if not same or _axes(m) != axes or m.nq != models[0].nq:
            return None
    try:
        return StackedFrames(models, frames, axes, max(1, STACK_NV // max(models[0].nv, 1)))
    except _LayoutError:
        return None


__all__ = ["STACK_NV", "StackedAba", "StackedFrames", "stack_models", "stacked_frames"]
