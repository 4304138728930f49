"""The stepper's substep for any joints (``pin.integrate``) and for RK4.

Arms with continuous, spherical or free-flyer joints, mimic joints (no ABA), and
``integrator="rk4"`` cannot use the stepper's matrix form (:mod:`taskspace.stepper_linear`);
:func:`substep_general` takes the steps of :mod:`taskspace.plant` one by one, with the
friction and stop impulses (:mod:`taskspace.impulses`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .stepper import Stepper


def derivative(
    st: Stepper, q: np.ndarray, v: np.ndarray, i: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4's right-hand side (damping explicit, sliding friction held over the substep)."""
    tau = st._tau_c - st.physics.damping * v
    if st.m is None:
        a = st.fd(st.model, st.data, q, v, st.u + tau)
        return v, a, i
    m = st.m
    tau += m.torque(i, v)
    a = st.fd(st.model, st.data, q, v, tau)
    di = m.di_dt(st.u, i, v)
    return v, a, di


def substep_general(st: Stepper) -> None:
    """One substep on any joints (``pin.integrate``), with friction and stops.

    The smooth step (the default scheme or RK4, with the sliding friction
    ``-F sign(q̇_n)`` as a torque) gives ``v_free``. If a frictional joint is stuck or
    would reverse, or a joint would cross a stop, the friction and stop impulses are
    found instead (:func:`~taskspace.impulses.project_velocities`) and the
    position follows the trapezoidal rule with the corrected velocity.
    """
    q, v, i = st.views[st.cur][:3]
    h, model = st.h, st.model
    tau_c = st._tau_c
    if len(st._friction_joints):
        np.multiply(-st.physics.friction, np.sign(v), out=tau_c)
    q_old, v_old = q.copy(), v.copy()
    if st.integrator == "rk4":
        substep_rk4(st, q, v, i)
        q_at, a = q_old, None
    else:
        q_at = qm = pin.integrate(model, q, 0.5 * h * v)
        vm = v + 0.5 * h * st._a_prev
        tau = tau_c - st.physics.damping * v
        if st.m is None:
            tau += st.u
        else:
            assert st._coef is not None
            E, _, tau_i, tau_v, tau_u = st._coef
            tau += tau_i * i + tau_v * vm + tau_u * st.u
            m = st.m
            i[:] = E * i + (1.0 - E) * (st.u - m.back_emf_gain * vm) / m.resistance
        a = st.fd(model, st.data, qm, vm, tau)
        v[:] = v + h * a
        q[:] = pin.integrate(model, q_old, 0.5 * h * (v_old + v))
        st._a_prev[:] = a
    if st.impulses.needed(q_old, v_old, v):
        v[:] = st.impulses.velocity(model, st.data, q_at, q_old, v_old, v.copy())
        q[:] = pin.integrate(model, q_old, 0.5 * h * (v_old + v))
    if st._limited:
        assert st.m is not None
        np.clip(i, -st.m.max_current, st.m.max_current, out=i)


def substep_rk4(st: Stepper, q: np.ndarray, v: np.ndarray, i: np.ndarray) -> None:
    """One classical Runge–Kutta 4 substep of ``(q, v, i)`` in place (:func:`derivative`)."""
    h, model = st.h, st.model
    k1 = derivative(st, q, v, i)
    k2 = derivative(
        st, pin.integrate(model, q, 0.5 * h * k1[0]), v + 0.5 * h * k1[1], i + 0.5 * h * k1[2]
    )
    k3 = derivative(
        st, pin.integrate(model, q, 0.5 * h * k2[0]), v + 0.5 * h * k2[1], i + 0.5 * h * k2[2]
    )
    k4 = derivative(st, pin.integrate(model, q, h * k3[0]), v + h * k3[1], i + h * k3[2])
    dq, dv, di = (
        (a + 2.0 * b + 2.0 * c + d) / 6.0 for a, b, c, d in zip(k1, k2, k3, k4, strict=True)
    )
    q[:] = pin.integrate(model, q, h * dq)
    v += h * dv
    i += h * di


__all__ = ["derivative", "substep_general", "substep_rk4"]
