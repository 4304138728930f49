"""The stepper's periods with friction and stops: substep by substep, or resting on a stop.

Functions of a :class:`~taskspace.stepper.Stepper` (they read and write its buffers):

* :func:`advance_hooked`: the fast scheme one substep at a time with the friction and stop
  impulses (:mod:`taskspace.impulses`);
* :func:`advance_locked`: a joint resting on its stop held there by a heavy armature;
* the stop tests :func:`clear_of_stops` (an exact cheap pre-test), :func:`resting` and
  :func:`crossed_a_stop`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .stepper import Stepper

ON_STOP = 1e-9
"""[rad or m] a joint this close to its limit, at rest, sits on its stop."""


class StopPretest:
    """``|q - mid| < half_in`` per stop: farther than ``2 ON_STOP`` from both limits.

    The margin ``2 ON_STOP + 1e-12 (1 + |mid| + half)`` covers the rounding of
    ``|q - mid|`` many times over, so "clear" implies, exactly, that no joint has crossed a
    stop (:func:`crossed_a_stop`) or sits on one (:func:`resting`).
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        mid, half = 0.5 * (upper + lower), 0.5 * (upper - lower)
        self.mid = mid
        self.half_in = half - (2.0 * ON_STOP + 1e-12 * (1.0 + np.abs(mid) + half))
        self._pairs = tuple(zip(mid.tolist(), self.half_in.tolist(), strict=True))

    def clear(self, qs: np.ndarray) -> bool:
        """Is every stop joint (positions ``qs``) clear of both its limits?

        On Python floats (the same IEEE operations as numpy's, one call per joint instead
        of four array calls); NaN is never clear.
        """
        for q, (mid, half_in) in zip(qs.tolist(), self._pairs, strict=True):
            if not abs(q - mid) < half_in:
                return False
        return True


def clear_of_stops(st: Stepper) -> bool:
    """:class:`StopPretest` on the stepper's current state."""
    q = st.views[st.cur][0]
    return st._pretest.clear(q if st.impulses._all_stops else q[st.physics.stop_q])


def resting(st: Stepper) -> np.ndarray | None:
    """Stops (a mask over ``physics.stop_*``) whose joint sits on its limit at rest."""
    p, (q, v) = st.physics, st.views[st.cur][:2]
    qs, vs = q[p.stop_q], v[p.stop_v]
    mask = (vs == 0.0) & ((qs >= p.upper - ON_STOP) | (qs <= p.lower + ON_STOP))
    return mask if mask.any() else None


def crossed_a_stop(st: Stepper) -> bool:
    """Is a joint beyond one of its limits?"""
    p, q = st.physics, st.views[st.cur][0]
    qs = q[p.stop_q]
    return bool((qs > p.upper).any() or (qs < p.lower).any())


def advance_locked(st: Stepper, u: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A period with the joints resting on their stops held there (a resting contact).

    The fast scheme runs on a copy of the model whose resting joints carry a huge
    armature ``A`` (1e9 × the largest ``M_ii``): they stay put to ~1e-9 and the others
    move as with those joints locked. The sign of a held joint's tiny drift is the sign
    of the force on it: outwards, the stop holds (the joint is put back at rest where it
    was); inwards, the joint leaves its stop, and, as when another joint crosses a stop,
    the period is redone substep by substep with the impulses (:func:`advance_hooked`),
    so the joint leaves at the right substep.
    """
    p, cur0 = st.physics, st.cur
    st._saved[:] = st.bufs[cur0]
    model, data = locked_model(st, mask)
    st._advance_fast(u, model, data)
    w, (q, v, _, qm, vm, tau, _, _) = st.bufs[st.cur], st.views[st.cur]
    qs = q[p.stop_q]
    vs = v[p.stop_v]
    on_up = mask & (qs >= p.upper - ON_STOP) & (vs >= 0.0)
    on_low = mask & (qs <= p.lower + ON_STOP) & (vs <= 0.0)
    held = on_up | on_low
    crossed = ((qs > p.upper) | (qs < p.lower)) & ~mask
    if crossed.any() or (mask & ~held).any():  # a stop hit, or a held joint released
        st.cur = cur0
        st.bufs[cur0][:] = st._saved
        return advance_hooked(st, u)
    if held.any():  # pushed outwards: back where it rested (never moved inwards)
        iq, iv = p.stop_q[held], p.stop_v[held]
        q[iq] = qm[iq] = st._saved[st.sl["q"]][iq]
        v[iv] = vm[iv] = 0.0
    if st.nt:
        np.dot(w, st.TT, tau)
    st._near_stop = True
    return st._phys[st.cur]


def locked_model(st: Stepper, mask: np.ndarray) -> tuple[pin.Model, pin.Data]:
    """The stepper's model with a huge armature on the joints of ``mask`` (cached)."""
    key = mask.tobytes()
    if key not in st._locked:
        model = st.model.copy()
        scale = float(np.max(np.diag(pin.crba(model, st.data, st.q))))
        armature = np.asarray(model.armature, dtype=float).copy()
        armature[st.physics.stop_v[mask]] += 1e9 * max(scale, 1e-12)
        model.armature = armature
        st._locked[key] = (model, model.createData())
    return st._locked[key]


def advance_hooked(st: Stepper, u: np.ndarray) -> np.ndarray:
    """The fast scheme one substep at a time, with the friction and stop impulses.

    Used for a period that a plain fast pass would end beyond a stop, while a joint
    stays near a stop, and for arms with Coulomb friction. The sliding friction
    ``-F sign(q̇_n)`` is added to the substep's torque; where a frictional joint is
    stuck or would reverse, or a joint would cross a stop, the velocity after the
    substep is replaced by :func:`~taskspace.impulses.project_velocities`' and
    the acceleration slot by ``(q̇_{n+1} - q̇_n)/h``, so ``G`` carries on consistently
    (``q_{n+1} = q_n + (h/2)(q̇_n + q̇_{n+1})``). The next midpoint velocity extrapolates
    the smooth acceleration (not the impulse's), zero for a joint the impulses stopped.
    """
    cur, h, n, views, bufs = st.cur, st.h, st.substeps, st.views, st.bufs
    model, data, GT, TT, a_slot = st.model, st.data, st.GT, st.TT, st.a_slot
    neg_friction, tau_c, friction, nt = -st.physics.friction, st._tau_c, st._friction, st.nt
    needed, velocity = st.impulses.needed, st.impulses.velocity
    motors, limited = st.m, st._limited
    if nt:
        views[cur][6][:] = u
        np.dot(bufs[cur], TT, views[cur][5])
    for _ in range(n):
        w, (q, v, _, qm, vm, tau, _, _) = bufs[cur], views[cur]
        tau_in = tau if nt else u
        if friction:
            np.multiply(neg_friction, np.sign(v), out=tau_c)
            tau_in = tau_in + tau_c
        a = pin.aba(model, data, qm, vm, tau_in)
        v_next = v + h * a
        impulse = needed(q, v, v_next)
        if impulse:
            a_smooth = a
            v_new = velocity(model, data, qm, q, v, v_next)
            a = (v_new - v) * (1.0 / h)
        w[a_slot] = a
        cur ^= 1
        nxt, head = bufs[cur], views[cur][7]
        np.dot(w, GT, head)
        if impulse:
            views[cur][4][:] = v_new + (0.5 * h) * np.where(v_new == 0.0, 0.0, a_smooth)
            if motors is not None:
                np.dot(nxt, TT, views[cur][5])
            elif not v.any() and not v_new.any():
                break  # held still under a held torque: the other substeps are this one
        if limited:
            assert motors is not None
            i = views[cur][2]
            np.clip(i, -motors.max_current, motors.max_current, out=i)
            np.dot(nxt, TT, views[cur][5])
    st.cur = cur
    if st._stops:
        _update_near_stop(st, h * n)
    return st._phys[cur]


def _update_near_stop(st: Stepper, period: float) -> None:
    """Near a stop: within twice the distance the joint covers in a period at its speed."""
    p, (q, v) = st.physics, st.views[st.cur][:2]
    margin = np.abs(v[p.stop_v]) * (2.0 * period) + 1e-6
    qs = q[p.stop_q]
    st._near_stop = bool((qs > p.upper - margin).any() or (qs < p.lower + margin).any())


__all__ = [
    "ON_STOP",
    "StopPretest",
    "advance_hooked",
    "advance_locked",
    "clear_of_stops",
    "crossed_a_stop",
    "locked_model",
    "resting",
]
