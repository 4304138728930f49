"""The friction and stop impulse solve as it was before its rewrite on Python floats.

A frozen copy kept as the reference of ``tests/test_impulses.py``: the rewrite must give
the same velocities bit for bit (the same arithmetic, fewer numpy calls).
"""

from __future__ import annotations

import numpy as np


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
        Wc = W[np.ix_(idx, idx)]
        if len(idx) == 1:  # one joint: the exact scalar solution
            i = int(idx[0])
            w, v0, t = float(Wc[0, 0]), float(v_free[i]), float(hf[i] * Wc[0, 0])
            vi = min(max(max(v0 - t, 0.0) + min(v0 + t, 0.0), float(v_low[i])), float(v_high[i]))
            pc = np.array([(vi - v0) / w])
            fixed, target = np.array([vi == 0.0 or vi in (v_low[i], v_high[i])]), np.array([vi])
        else:
            pc, fixed, target = _active_set(
                Wc, v_free[idx], hf[idx], v_low[idx], v_high[idx], max_iter
            )
        v = v_free + W[:, idx] @ pc
        v[idx[fixed]] = target[fixed]  # exactly 0 when stuck, exactly on a stop: no drift
        out = ~active & ((v > v_high) | (v < v_low))
        if not out.any():
            return v
        active |= out
    return v


def _active_set(
    W: np.ndarray,
    v_free: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
    max_iter: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Impulses of :func:`project_velocities` on its candidates, fixed-velocity mask, targets."""
    n = len(v_free)
    thr = hf * np.diag(W)
    # mode: 0 stuck (v=0), 1 slide +, -1 slide -, 2 on the upper bound, -2 on the lower bound
    mode = np.where(v_free > thr, 1, np.where(v_free < -thr, -1, 0))
    mode[(hf == 0) & (mode == 0)] = 1  # frictionless joint: slides freely (p = 0)
    one_d = v_free - np.sign(mode) * thr * (np.abs(mode) == 1)
    mode[one_d > v_high] = 2
    mode[one_d < v_low] = -2
    target = np.zeros(n)
    p = np.zeros(n)
    for _ in range(max_iter):
        fixed = (mode == 0) | (np.abs(mode) == 2)
        slide = ~fixed
        p[slide] = -np.sign(mode[slide]) * hf[slide]
        target[:] = 0.0
        target[mode == 2] = v_high[mode == 2]
        target[mode == -2] = v_low[mode == -2]
        if fixed.any():
            rhs = target[fixed] - v_free[fixed] - W[np.ix_(fixed, slide)] @ p[slide]
            p[fixed] = np.linalg.solve(W[np.ix_(fixed, fixed)], rhs)
        v = v_free + W @ p
        new = _switch(mode, p, v, hf, v_low, v_high)
        if np.array_equal(new, mode):
            return p, fixed, target
        mode = new
    p = _gauss_seidel(W, v_free, hf, v_low, v_high)  # a cycle (rare): the slow sure way
    return p, np.zeros(n, dtype=bool), target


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


def _switch(
    mode: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    hf: np.ndarray,
    v_low: np.ndarray,
    v_high: np.ndarray,
) -> np.ndarray:
    """The modes consistent with the impulses and velocities of the current solve."""
    tol = 1e-12 * (1.0 + np.abs(hf))
    new = mode.copy()
    stuck = mode == 0
    # stuck: the impulse friction (and a stop at zero gap) can give
    hi = np.where(v_low == 0.0, np.inf, hf)
    lo = np.where(v_high == 0.0, -np.inf, -hf)
    new[stuck & (p > hi + tol)] = -1
    new[stuck & (p < lo - tol)] = 1
    # sliding: the velocity must keep its sign and stay within the bounds
    frictional = hf > 0
    new[(mode == 1) & frictional & (v < 0)] = 0
    new[(mode == -1) & frictional & (v > 0)] = 0
    free = (np.abs(mode) == 1) & ~frictional  # no friction: only the bounds matter
    new[((mode == 1) | free) & (v > v_high)] = 2
    new[((mode == -1) | free) & (v < v_low)] = -2
    # on a bound: the stop may only push inwards (beyond what friction gives)
    new[(mode == 2) & (p > -hf + tol)] = 1
    new[(mode == -2) & (p < hf - tol)] = -1
    return new
