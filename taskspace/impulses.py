"""The non-smooth part of a substep: Coulomb friction and stop impulses (:class:`Impulses`).

The physics is described in :mod:`taskspace.joint_physics`. Given the velocity the smooth
dynamics would reach, ``v_free``, the velocity after the impulses ``p`` [N·m·s] is

.. math::

    \\dot q_{n+1} = v_{free} + W p,\\quad W = (M + \\tfrac h2 D)^{-1}

with ``|p_i| <= h F_i`` (stick–slip friction) and ``b_lo <= q̇_{n+1} <= b_up`` near a stop
(:func:`stop_bounds`), the maximal-dissipation solution (:func:`project_velocities`).
:class:`Impulses` is what the :class:`~taskspace.stepper.Stepper` calls each substep: the
test whether a substep needs impulses at all, and the corrected velocity, on
preallocated buffers.

The active-set iteration works joint by joint on Python floats for its mode bookkeeping
(the comparisons and signs are exact, so this is the same arithmetic as array
operations) and calls numpy only for the matrix products and the linear solve: for the
few joints of an arm, a dozen small numpy calls cost more than the loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pinocchio as pin

    from .joint_physics import InverseMass, JointPhysics

_INF = float("inf")


def project_velocities(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    max_iter: int = 50,
) -> np.ndarray:
    """Velocities after the friction and stop impulses of one substep.

    Finds ``v = v_free + W p`` with, for every joint ``i``,

    - ``v_low_i <= v_i <= v_high_i`` (``v_low <= 0 <= v_high``; ±inf: no stop),
    - ``p_i = -hf_i sign(v_i)`` where ``v_i`` is strictly inside the bounds and not zero,
      ``|p_i| <= hf_i`` where ``v_i = 0`` (stuck), and an extra impulse towards the inside
      only where ``v_i`` sits on a bound.

    This is the unique minimiser of ``½ (v - v_free)ᵀ W⁻¹ (v - v_free) + Σ hf_i |v_i|``
    over the box (``W`` symmetric positive definite). Only the joints that can take an
    impulse are solved for: the frictional ones and those whose free velocity leaves
    its bounds (more are added if the impulses push another joint out of its bounds).
    Each such joint is sliding, stuck, or on a bound; the fixed-velocity joints'
    impulses come from one linear solve; joints whose impulse or velocity breaks its
    mode switch; repeat (one to three iterations in practice).
    """
    active = (hf > 0) | (v_free > v_high) | (v_free < v_low)
    v = v_free
    for _ in range(len(v_free) + 1):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            return v_free.copy()
        if len(idx) == 1:  # one joint: the exact scalar solution
            i = int(idx[0])
            w, v0 = float(W[i, i]), float(v_free[i])
            t = float(hf[i]) * w
            lo, hi = float(v_low[i]), float(v_high[i])
            vi = min(max(max(v0 - t, 0.0) + min(v0 + t, 0.0), lo), hi)
            v = v_free + W[:, idx] @ np.array([(vi - v0) / w])
            if vi == 0.0 or vi == lo or vi == hi:
                v[i] = vi
        else:
            pc, fixed, target = _active_set(
                W[idx[:, None], idx], v_free[idx], hf[idx], v_low[idx], v_high[idx], max_iter
            )
            v = v_free + W[:, idx] @ pc
            if fixed:
                v[idx[fixed]] = target  # exactly 0 when stuck, exactly on a stop: no drift
        out = ~active & ((v > v_high) | (v < v_low))
        if not out.any():
            return v
        active |= out
    return v


def _initial_modes(
    v_free: list[float], hf: list[float], thr: list[float], v_low: list[float], v_high: list[float]
) -> list[int]:
    """Modes from the one-joint solutions: 0 stuck, ±1 sliding, ±2 on the upper/lower bound."""
    modes = []
    for vf, f, t, lo, hi in zip(v_free, hf, thr, v_low, v_high, strict=True):
        mode = 1 if vf > t else (-1 if vf < -t else 0)
        if f == 0 and mode == 0:
            mode = 1  # frictionless joint: slides freely (p = 0)
        one_d = vf - mode * t if mode else vf
        if one_d > hi:
            mode = 2
        if one_d < lo:
            mode = -2
        modes.append(mode)
    return modes


def _active_set(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    max_iter: int,
) -> tuple[np.ndarray, list[int], list[float]]:
    """Impulses of :func:`project_velocities` on its candidates, the fixed-velocity joints
    (indices into the candidates) and their velocities."""
    n = len(v_free)
    vf, f, lo, hi = v_free.tolist(), hf.tolist(), v_low.tolist(), v_high.tolist()
    thr = (hf * np.diag(W)).tolist()
    mode = _initial_modes(vf, f, thr, lo, hi)
    p = np.zeros(n)
    for _ in range(max_iter):
        fixed = [i for i in range(n) if mode[i] == 0 or mode[i] == 2 or mode[i] == -2]
        slide = [i for i in range(n) if mode[i] == 1 or mode[i] == -1]
        target = [hi[i] if mode[i] == 2 else (lo[i] if mode[i] == -2 else 0.0) for i in fixed]
        for i in slide:
            p[i] = -float(mode[i]) * f[i]
        if fixed:
            fa, sa = np.array(fixed, dtype=np.intp), np.array(slide, dtype=np.intp)
            fc = fa[:, None]  # W[fc, sa]: the C-ordered block np.ix_ gives, built faster
            rhs = np.array(target) - v_free[fa] - W[fc, sa] @ p[sa]
            p[fa] = np.linalg.solve(W[fc, fa], rhs)
        v = (v_free + W @ p).tolist()
        new = _switch(mode, p.tolist(), v, f, lo, hi)
        if new == mode:
            return p, fixed, target
        mode = new
    p = _gauss_seidel(W, v_free, hf, v_low, v_high)  # a cycle (rare): the slow sure way
    return p, [], []


def _switch(
    mode: list[int],
    p: list[float],
    v: list[float],
    hf: list[float],
    lo: list[float],
    hi: list[float],
) -> list[int]:
    """The modes consistent with the impulses and velocities of the current solve."""
    new = list(mode)
    for i, m in enumerate(mode):
        f, pi, vi = hf[i], p[i], v[i]
        tol = 1e-12 * (1.0 + abs(f))
        frictional = f > 0
        if m == 0:  # stuck: the impulse friction (and a stop at zero gap) can give
            if pi > (_INF if lo[i] == 0.0 else f) + tol:
                new[i] = -1
            if pi < (-_INF if hi[i] == 0.0 else -f) - tol:
                new[i] = 1
        elif m == 1 or m == -1:  # sliding: keep the velocity's sign, within the bounds
            if frictional and m * vi < 0:
                new[i] = 0
            if (m == 1 or not frictional) and vi > hi[i]:
                new[i] = 2
            if (m == -1 or not frictional) and vi < lo[i]:
                new[i] = -2
        elif m == 2 and pi > -f + tol:  # on a bound: the stop may only push inwards
            new[i] = 1
        elif m == -2 and pi < f - tol:
            new[i] = -1
    return new


def _gauss_seidel(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    sweeps: int = 2000,
) -> np.ndarray:
    """Projected Gauss–Seidel: joint by joint, the exact scalar solution, until still."""
    p = np.zeros(len(v_free))
    v = v_free.copy()
    for _ in range(sweeps):
        change = 0.0
        for i in range(len(v)):
            w = W[i, i]
            v0 = v[i] - w * p[i]
            t = hf[i] * w
            vi = min(max(max(v0 - t, 0.0) + min(v0 + t, 0.0), v_low[i]), v_high[i])
            dp = (vi - v0) / w - p[i]
            if dp:
                p[i] += dp
                v += W[:, i] * dp
                change = max(change, abs(dp))
        if change < 1e-14 * (1.0 + np.abs(p).max()):
            break
    return p


def stop_bounds(
    physics: JointPhysics, q: np.ndarray, v: np.ndarray, h: float, nv: int
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity bounds that put the trapezoidal update ``q + (h/2)(v + v')`` on a stop.

    ``v'_i <= max(0, 2 (upper_i - q_i)/h - v_i)`` (and the mirror bound below): a joint
    that would cross its limit lands on it, one already on it stays, and the bound is
    never below zero, so a stop never throws a joint back (no energy from the stop).
    """
    v_low = np.full(nv, -np.inf)
    v_high = np.full(nv, np.inf)
    if physics.has_stops:
        _fill_stop_bounds(physics, q, v, 2.0 / h, v_low, v_high)
    return v_low, v_high


def _fill_stop_bounds(
    physics: JointPhysics,
    q: np.ndarray,
    v: np.ndarray,
    two_over_h: float,
    v_low: np.ndarray,
    v_high: np.ndarray,
) -> None:
    iv = physics.stop_v
    qs, vs = q[physics.stop_q], v[iv]
    v_high[iv] = np.maximum((physics.upper - qs) * two_over_h - vs, 0.0)
    v_low[iv] = np.minimum((physics.lower - qs) * two_over_h - vs, 0.0)


class Impulses:
    """The friction and stop impulses of a stepper's substeps, on preallocated buffers.

    ``physics`` gives the friction ``F`` and the stops, ``h`` the substep [s], ``minv``
    ``(model, data, q) → M⁻¹`` of the stepper's model (``M + (h/2) D``), ``tau_c`` the
    stepper's sliding-friction torque buffer ``-F sign(q̇_n)`` (read, not written).
    """

    def __init__(
        self,
        physics: JointPhysics,
        h: float,
        minv: InverseMass,
        tau_c: np.ndarray,
    ) -> None:
        nv = len(physics.friction)
        self.physics, self.h, self.minv, self.tau_c = physics, h, minv, tau_c
        self.friction = physics.has_friction
        self.stops = physics.has_stops
        self.friction_joints = np.flatnonzero(physics.friction > 0)
        self.hf = h * physics.friction
        self._frictional = self.hf > 0
        self._zeros = np.zeros(nv)
        self._v_low = np.full(nv, -np.inf)  # entries without a stop stay ∓inf
        self._v_high = np.full(nv, np.inf)
        self._two_over_h = 2.0 / h
        # every joint frictional / every joint with a stop (q and v indexed alike): plain
        # views instead of index arrays (the same numbers, fewer numpy calls)
        self._all_frictional = len(self.friction_joints) == nv
        every = np.arange(nv)
        self._all_stops = (
            len(physics.stop_q) == nv
            and np.array_equal(physics.stop_q, every)
            and np.array_equal(physics.stop_v, every)
        )

    def needed(self, q: np.ndarray, v: np.ndarray, v_next: np.ndarray) -> bool:
        """A frictional joint stuck or reversing, or a joint about to cross a stop."""
        fj = self.friction_joints
        if self._all_frictional:
            if (v * v_next <= 0.0).any():
                return True
        elif len(fj) and (v[fj] * v_next[fj] <= 0.0).any():
            return True
        if not self.stops:
            return False
        p = self.physics
        if self._all_stops:
            qs = q + 0.5 * self.h * (v + v_next)
        else:
            qs = q[p.stop_q] + 0.5 * self.h * (v[p.stop_v] + v_next[p.stop_v])
        return bool((qs > p.upper).any() or (qs < p.lower).any())

    def velocity(
        self,
        model: pin.Model,
        data: pin.Data,
        q_at: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        v_next: np.ndarray,
    ) -> np.ndarray:
        """``q̇_{n+1}`` after the friction and stop impulses (``v_next``: the smooth step's).

        Only the frictional joints that are stuck or would reverse get a free friction
        impulse (their sliding torque is taken out of ``v_next``); the joints that slide on
        keep ``-F sign(q̇_n)``. ``W = M⁻¹`` at ``q_at`` (the substep's midpoint).
        """
        W = self.minv(model, data, q_at)
        hf = self.hf
        if self.friction:
            free = self._frictional & (v * v_next <= 0.0)
            hf = np.where(free, hf, 0.0)
            moving = free & (self.tau_c != 0.0)
            if moving.any():
                v_next = v_next - self.h * (W[:, moving] @ self.tau_c[moving])
        v_low, v_high = self._v_low, self._v_high
        if self._all_stops:
            p, k = self.physics, self._two_over_h
            np.maximum((p.upper - q) * k - v, 0.0, out=v_high)
            np.minimum((p.lower - q) * k - v, 0.0, out=v_low)
        elif self.stops:
            _fill_stop_bounds(self.physics, q, v, self._two_over_h, v_low, v_high)
        return project_velocities(W, v_next, hf, v_low, v_high)


__all__ = ["Impulses", "project_velocities", "stop_bounds"]
