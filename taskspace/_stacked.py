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

:class:`StackedArms` cuts a batch's rows into chunks of such models, K arms of at most
:data:`STACK_NV` joints in all (a ``Data`` holds ``(K nv)³`` derivative tensors: its
allocation grows steeply with K). A ``Data`` is scratch space fully rewritten by each
call of the algorithms used here, so chunks of one structure share one. For the
two-link arm, one call per chunk costs ~1.2 µs per run against ~2.7 µs for one
``pin.aba`` call per run (binding overhead dominates a two-joint ABA).

:meth:`StackedArms.frames` does the same for a frame's position and its frame Jacobian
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
element by element against Pinocchio's own accessors (their addresses) when it is built.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.lib.stride_tricks import as_strided

STACK_NV = 48
"""Most degrees of freedom per stacked model (K = max(1, STACK_NV // nv) arms)."""

_AXES = {"RX": ("R", 0), "RY": ("R", 1), "RZ": ("R", 2), "PX": ("P", 0), "PY": ("P", 1)}
_AXES["PZ"] = ("P", 2)
_SE3_BYTES = 96  # an SE3 in Pinocchio's std::vector: R (3x3, column-major), then p (3)


def stack_models(models: Sequence[pin.Model], frames: Sequence[int] | None = None) -> pin.Model:
    """One model with the arms ``models`` side by side, each its own subtree of the universe.

    The models must share ``gravity`` (:class:`StackedArms` chunks them so) and have no
    mimic joints (the caller's fast path has only revolute and prismatic joints). Joint
    ``j`` of arm ``k`` keeps its type, placement and inertia, its coordinates follow those
    of arm ``k − 1``. ``frames``: per arm a frame id of its model, copied (parent joint
    and placement) as frame ``k + 1`` of the stacked model.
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
    if frames is not None:
        nj = models[0].njoints - 1
        for k, (m, fid) in enumerate(zip(models, frames, strict=True)):
            f = m.frames[fid]
            joint = 0 if f.parentJoint == 0 else k * nj + f.parentJoint
            big.addFrame(pin.Frame(f"arm{k}/{f.name}", joint, f.placement, pin.OP_FRAME), False)
    return big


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


def _structure(big: pin.Model) -> tuple[object, ...]:
    """What a ``Data`` depends on: joint kinds, tree, frame count (not the numbers)."""
    return (tuple(j.shortname() for j in big.joints), tuple(big.parents), big.nframes)


def _arm_structure(models: Sequence[pin.Model]) -> tuple[object, ...] | None:
    """The tree of these arms if they share it and have only parameter-free joints, else None.

    Two such stacks differ only in numbers (placements, inertias, armature, gravity,
    frame placements), which :func:`_restacked` sets on a copy.
    """
    m0 = models[0]
    names = tuple(m0.joints[j].shortname() for j in range(1, m0.njoints))
    if not all(n.removeprefix("JointModel") in _AXES for n in names):
        return None
    parents = tuple(m0.parents)
    for m in models[1:]:
        if tuple(m.parents) != parents:
            return None
        if tuple(m.joints[j].shortname() for j in range(1, m.njoints)) != names:
            return None
    return (len(models), names, parents)


def _restacked(
    template: pin.Model, models: Sequence[pin.Model], frames: Sequence[int] | None
) -> pin.Model:
    """:func:`stack_models` of ``models`` from a stack of the same tree (its copy, renumbered).

    Every number ABA and the kinematics read is set from ``models`` (joint placements,
    inertias, armature, gravity, the frames' parent joints and placements).
    """
    big = template.copy()
    big.gravity = models[0].gravity
    nj = models[0].njoints - 1
    for k, m in enumerate(models):
        for j in range(1, m.njoints):
            big.jointPlacements[k * nj + j] = m.jointPlacements[j]
            big.inertias[k * nj + j] = m.inertias[j]
        if frames is not None:
            f = m.frames[frames[k]]
            joint = 0 if f.parentJoint == 0 else k * nj + f.parentJoint
            big.frames[k + 1] = pin.Frame(f"arm{k}/{f.name}", joint, f.placement, pin.OP_FRAME)
    big.armature = np.concatenate([np.asarray(m.armature, dtype=float) for m in models])
    return big


class _Chunk(NamedTuple):
    model: pin.Model  # the stacked model of rows start … stop - 1
    data: pin.Data  # shared by the chunks of one structure
    start: int
    stop: int
    oMi: np.ndarray | None  # (K nj, 12) view of data.oMi[1:], or None
    oMf: np.ndarray | None  # (K, 12) view of data.oMf[1:], or None


class StackedArms:
    """N runs' arms, each its own model, a few per stacked model (module docstring).

    ``models[i]`` is run ``i``'s model (all with the same ``nq``, ``nv``); ``frames[i]``
    (optional) the frame whose position and Jacobian :meth:`frames` gives; ``aba=False``:
    no :meth:`aba` (nothing is built where :meth:`frames` does not apply either). Every row of
    :meth:`aba` equals ``pin.aba(models[i], data, q_i, v_i, τ_i)`` and every row of
    :meth:`frames` ``pin.computeFrameJacobian(models[i], data, q_i, frames[i],
    LOCAL_WORLD_ALIGNED)`` and the frame's translation, bit for bit. :attr:`has_frames`
    says whether :meth:`frames` applies (revolute or prismatic joints about a local axis,
    the same tree and frame parent in every run, and the expected ``Data`` layout).
    """

    def __init__(
        self, models: Sequence[pin.Model], frames: Sequence[int] | None = None, aba: bool = True
    ) -> None:
        m0 = models[0]
        self.nv, self.nj = m0.nv, m0.njoints - 1
        axes = None if frames is None else _frame_axes(models, frames)
        fids = None if axes is None else frames
        per = max(1, STACK_NV // max(m0.nv, 1))
        View = np.ndarray | None
        datas: dict[tuple[object, ...], tuple[pin.Data, View, View]] = {}
        self.chunks: list[_Chunk] = []
        wanted = aba or axes is not None  # aba=False: only for the frames (if they apply)
        built: dict[tuple[object, ...], pin.Model] = {}  # a stacked model per structure
        for start, stop in _chunks(models, per) if wanted else ():
            arms, own = models[start:stop], None if fids is None else fids[start:stop]
            shape = _arm_structure(arms)
            if shape is not None and shape in built:  # the same tree: copy it, set the numbers
                big = _restacked(built[shape], arms, own)
            else:
                big = stack_models(arms, own)
                if shape is not None:
                    built[shape] = big
            key = _structure(big)
            if key not in datas:
                data = big.createData()
                oMi = None if fids is None else _placements(data.oMi, big.njoints)
                oMf = None if fids is None else _placements(data.oMf, big.nframes)
                datas[key] = (data, oMi, oMf)
            data, oMi, oMf = datas[key]
            self.chunks.append(
                _Chunk(
                    big,
                    data,
                    start,
                    stop,
                    None if oMi is None else oMi[1:],
                    None if oMf is None else oMf[1:],
                )
            )
        self.has_frames = axes is not None and all(
            c.oMi is not None and c.oMf is not None for c in self.chunks
        )
        if self.has_frames:
            assert axes is not None and frames is not None
            self._columns(m0, frames[0], axes)
            self._oMi = np.zeros((len(models), self.nj, 12))
            self._oMf = np.zeros((len(models), 12))

    def _columns(self, m0: pin.Model, frame: int, axes: list[tuple[str, int]]) -> None:
        """The Jacobian columns of the frame's support, revolute and prismatic."""
        support = [j for j in m0.supports[m0.frames[frame].parentJoint] if j > 0]
        rev = [j for j in support if axes[j - 1][0] == "R"]
        pri = [j for j in support if axes[j - 1][0] == "P"]
        self.rev_joint = np.array([j - 1 for j in rev], dtype=np.intp)
        self.rev_col = np.array([m0.joints[j].idx_v for j in rev], dtype=np.intp)
        self.rev_axis = np.array([3 * axes[j - 1][1] for j in rev], dtype=np.intp)
        self.pri_joint = np.array([j - 1 for j in pri], dtype=np.intp)
        self.pri_col = np.array([m0.joints[j].idx_v for j in pri], dtype=np.intp)
        self.pri_axis = np.array([3 * axes[j - 1][1] for j in pri], dtype=np.intp)
        # the common arm: every joint revolute about one axis, all in the support, in order
        kinds = {axes[j - 1] for j in range(1, m0.njoints)}
        plain = len(kinds) == 1 and next(iter(kinds))[0] == "R" and len(rev) == m0.nv
        plain = plain and list(self.rev_col) == list(range(m0.nv))
        self._plain = 3 * axes[0][1] if plain else None

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray) -> None:
        """``out[i] = ABA_i(q[i], v[i], tau[i])`` for every row (views of a batch buffer)."""
        aba, flat = pin.aba, np.ascontiguousarray
        q, v, tau = flat(q), flat(v), flat(tau)  # one copy each: the chunks' rows are views
        for c in self.chunks:
            s, e = c.start, c.stop
            acc = aba(c.model, c.data, q[s:e].ravel(), v[s:e].ravel(), tau[s:e].ravel())
            out[s:e] = acc.reshape(e - s, -1)

    def frames(self, q: np.ndarray, p: np.ndarray, jac: np.ndarray) -> None:
        """Every run's frame position ``p`` (N, 3) and Jacobian ``jac`` (N, 6, nv) at ``q``."""
        assert self.has_frames
        fk, place, nj = pin.forwardKinematics, pin.updateFramePlacements, self.nj
        Oi, Of = self._oMi, self._oMf
        q = np.ascontiguousarray(q)
        for c in self.chunks:
            s, e = c.start, c.stop
            fk(c.model, c.data, q[s:e].ravel())
            place(c.model, c.data)
            Oi[s:e] = c.oMi.reshape(e - s, nj, 12)  # type: ignore[union-attr]
            Of[s:e] = c.oMf
        pf = Of[:, 9:]
        p[:] = pf
        if self._plain is not None:  # the same columns below, by slices (no index arrays)
            z = Oi[:, :, self._plain : self._plain + 3]
            d = Oi[:, :, 9:] - pf[:, None, :]
            d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
            z0, z1, z2 = z[..., 0], z[..., 1], z[..., 2]
            np.subtract(d1 * z2, d2 * z1, out=jac[:, 0])
            np.subtract(d2 * z0, d0 * z2, out=jac[:, 1])
            np.subtract(d0 * z1, d1 * z0, out=jac[:, 2])
            jac[:, 3:] = z.transpose(0, 2, 1)
            return
        jac[:] = 0.0
        if self.rev_col.size:  # [d × z; z], d = p_i − p_f, z = R_i e_axis
            z = Oi[:, self.rev_joint[:, None], self.rev_axis[:, None] + np.arange(3)]
            d = Oi[:, self.rev_joint, 9:] - pf[:, None, :]
            d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
            z0, z1, z2 = z[..., 0], z[..., 1], z[..., 2]
            col = self.rev_col
            jac[:, 0, col] = d1 * z2 - d2 * z1
            jac[:, 1, col] = d2 * z0 - d0 * z2
            jac[:, 2, col] = d0 * z1 - d1 * z0
            jac[:, 3:, col] = z.transpose(0, 2, 1)
        if self.pri_col.size:  # [z; 0]
            z = Oi[:, self.pri_joint[:, None], self.pri_axis[:, None] + np.arange(3)]
            jac[:, :3, self.pri_col] = z.transpose(0, 2, 1)


def _chunks(models: Sequence[pin.Model], per: int) -> list[tuple[int, int]]:
    """Row ranges of at most ``per`` consecutive models of one gravity."""
    out, start = [], 0
    while start < len(models):
        g = models[start].gravity.vector
        stop = start + 1
        while (
            stop < len(models)
            and stop - start < per
            and np.array_equal(models[stop].gravity.vector, g)
        ):
            stop += 1
        out.append((start, stop))
        start = stop
    return out


def _frame_axes(models: Sequence[pin.Model], frames: Sequence[int]) -> list[tuple[str, int]] | None:
    """The joint axes when :meth:`StackedArms.frames` applies to these runs, else ``None``."""
    axes = _axes(models[0])
    if axes is None:
        return None
    parents, parent = list(models[0].parents), models[0].frames[frames[0]].parentJoint
    for m, f in zip(models, frames, strict=True):
        if list(m.parents) != parents or m.frames[f].parentJoint != parent or _axes(m) != axes:
            return None
    return axes


__all__ = ["STACK_NV", "StackedArms", "stack_models"]
