"""Lean hand-written closed loops: what a careful user writes with Pinocchio and numpy.

:func:`lean_run` does the work of the taskspace run of a :class:`cases.Case`, and no
more and no less (``run.py`` asserts that both trajectories agree):

* constants hoisted (gains, motor coefficients, the plant model with its damping folded
  into the armature), the references sampled once before the loop (``sample_many``);
* one frame-Jacobian pass per control step (it also places the end effector), used for
  the logged ``x``, the kept ``J`` and the control law;
* the law ``τ = Jᵀ(kp e + ki ∫e + kd ė) + g(q) - D q̇`` with ``∫e += e dt`` (the PID's
  update), ``e = x_d - x`` (``log₃(R_d Rᵀ)`` for the orientation rows), ``ė = ẋ_d - J q̇``;
  on motors ``u = R (τ + N² Bm q̇)/(N Km) + Kb N q̇`` clipped at ±max_voltage, and the
  integral then frozen on the axes where it would grow (conditional anti-windup);
* the plant's scheme (:mod:`taskspace.stepper`): per substep ``q_m = q + h/2 q̇``,
  ``q̇_m = q̇ + h/2 q̈_prev``, the armature current exact (``i⁺ = E i + (1-E)(u - Kb q̇_m)/R``,
  the substep's mean torque), ``q̈ = ABA(q_m, q̇_m, τ - D_p q̇)`` with ``h/2 D_p`` in the
  armature (trapezoidal URDF damping), ``q̇⁺ = q̇ + h q̈``, ``q⁺ = q + h/2 (q̇ + q̇⁺)``; the first
  ``q̈_prev`` from the start state under the first command; the state checked against the
  joint stops and for divergence every period;
* the same log: q, q̇, i, x, x_d, u and the error per sample; ``det J`` (square J),
  ``sqrt(det J Jᵀ)`` and the condition number from the kept Jacobians after the loop;
  the motor torque from the currents.

"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from cases import Case  # type: ignore[import-not-found]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Lean(dict[str, np.ndarray]):
    """The logged series of a lean run (``q``, ``v``, ``i``, ``x``, ``x_des``, ``u``, …)."""


def _plant_model(case: Case) -> tuple[pin.Model, np.ndarray]:
    """The plant's model with ``h/2 D_p`` added to the armature, and ``D_p``."""
    h = case.dt / case.substeps
    model = case.plant.arm.model.copy()
    damping = np.asarray(case.plant.physics.damping, dtype=float).copy()
    model.armature = np.asarray(model.armature) + 0.5 * h * damping
    return model, damping


def _motor_constants(case: Case) -> tuple[np.ndarray, ...] | None:
    """Per-substep current and torque coefficients and the voltage law of the motors."""
    m = case.plant.motor_arrays
    if m is None:
        return None
    h = case.dt / case.substeps
    lam_h = h * m.resistance / m.inductance
    E, F = np.exp(-lam_h), -np.expm1(-lam_h) / lam_h
    tau_i = m.torque_gain * F
    tau_v = -(m.torque_gain * (1 - F) * m.back_emf_gain / m.resistance + m.reflected_friction)
    tau_u = m.torque_gain * (1 - F) / m.resistance
    i_u = (1 - E) / m.resistance
    a = m.resistance / m.torque_gain  # u = a τ + b q̇ (nominal steady state)
    b = a * m.reflected_friction + m.back_emf_gain
    return E, i_u, i_u * m.back_emf_gain, tau_i, tau_v, tau_u, a, b, m.max_voltage


def lean_run(case: Case, duration: float) -> Lean:
    """Run ``case`` for ``duration`` s; the logged series (as ``Result``'s fields).

    One function on purpose (> 60 lines): a hand loop keeps its locals in one frame.
    """
    dt, substeps = case.dt, case.substeps
    n = round(duration / dt)
    h = dt / substeps
    hh = 0.5 * h
    plant_model, d_plant = _plant_model(case)
    plant_data = plant_model.createData()
    damped = bool(d_plant.any())
    model = case.arm.model
    data = model.createData()
    ee, nv, m_task = case.arm.ee_id, case.arm.nv, case.arm.task_dim
    pose = case.pose
    motors = _motor_constants(case)
    kp, ki, kd, D = case.kp, case.ki, case.kd, case.damping
    controller_damped = bool(D.any())
    phys = case.plant.physics
    stop_q, lower, upper = phys.stop_q, phys.lower, phys.upper
    stops = stop_q.size > 0
    aba, jacobian, gravity = pin.aba, pin.computeFrameJacobian, pin.computeGeneralizedGravity
    log3, dot = pin.log3, np.dot
    # references, sampled once; the desired rotations of a pose task
    ref = case.traj.sample_many(np.arange(n + 1) * dt)
    XD, XDD = np.asarray(ref[0], dtype=float), np.asarray(ref[1], dtype=float)
    RD = [pin.exp3(r) for r in XD[:, 3:]] if pose else []
    Q, V, X, U, ERR = (np.zeros((n + 1, w)) for w in (nv, nv, m_task, nv, m_task))
    I = np.zeros((n + 1, nv))
    JS = np.zeros((n + 1, 6, nv))
    rows = case.arm.task_rows if not pose else slice(0, 6)
    q, v, i = case.q0.astype(float).copy(), np.zeros(nv), np.zeros(nv)
    integral = np.zeros(m_task)
    saturated = False
    a_prev = None
    x = np.zeros(m_task)
    for k in range(n + 1):
        Q[k], V[k], I[k] = q, v, i
        J6 = jacobian(model, data, q, ee, LWA)
        JS[k] = J6
        J = J6[rows]
        place = data.oMf[ee]
        if pose:
            R = place.rotation
            x[:3] = place.translation
            x[3:] = log3(R)
            e = XD[k] - x
            e[3:] = log3(RD[k] @ R.T)
        else:
            x[:] = place.translation[rows]
            e = XD[k] - x
        X[k], ERR[k] = x, e
        step = e * dt
        if saturated:  # integrate only where |∫e| shrinks
            step[step * integral > 0.0] = 0.0
        integral += step
        f = kp * e + ki * integral + kd * (XDD[k] - dot(J, v))
        tau = dot(f, J) + gravity(model, data, q)
        if controller_damped:
            tau -= D * v
        if motors is not None:
            E, i_u, i_v, tau_i, tau_v, tau_u, a_v, b_v, vmax = motors
            raw = a_v * tau + b_v * v
            u = np.clip(raw, -vmax, vmax)
            saturated = bool((u != raw).any())
        else:
            u = tau
        U[k] = u
        if k == n:
            break
        if a_prev is None:  # first substep: q̈ at the start state under u (or the motors)
            ma = case.plant.motor_arrays
            tau0 = (u if ma is None else ma.torque(i, v)) - d_plant * v
            a_prev = aba(plant_model, plant_data, q, v, tau0)
        for _ in range(substeps):
            qm = q + hh * v
            vm = v + hh * a_prev
            if motors is not None:
                tau_m = tau_i * i + tau_v * vm + tau_u * u
                i = E * i + i_u * u - i_v * vm
            else:
                tau_m = u
            if damped:
                tau_m = tau_m - d_plant * v
            a_prev = aba(plant_model, plant_data, qm, vm, tau_m)
            v_new = v + h * a_prev
            q = q + hh * (v + v_new)
            v = v_new
        if not q.dot(q) + v.dot(v) < 1e16:
            raise RuntimeError(f"lean loop diverged at t = {k * dt:.6g} s")
        if stops:
            qs = q[stop_q]
            if (qs > upper).any() or (qs < lower).any():
                raise RuntimeError(f"lean loop reached a joint stop at t = {k * dt:.6g} s")
    return _finish(case, Q, V, I, X, XD, U, ERR, JS)


def _finish(
    case: Case,
    Q: np.ndarray,
    V: np.ndarray,
    I: np.ndarray,
    X: np.ndarray,
    XD: np.ndarray,
    U: np.ndarray,
    ERR: np.ndarray,
    JS: np.ndarray,
) -> Lean:
    """The after-the-loop measures, vectorized: det J, manipulability, condition, torque."""
    index = case.arm.rows.index if not case.pose else slice(0, 6)
    Js = JS[:, index]
    m, nv = Js.shape[1], Js.shape[2]
    det = np.linalg.det(Js) if m == nv else np.full(len(Js), math.nan)
    JJt = Js @ Js.transpose(0, 2, 1)
    manip = np.sqrt(np.maximum(np.linalg.det(JJt), 0.0))
    lam = np.linalg.eigvalsh(Js.transpose(0, 2, 1) @ Js if m > nv else JJt)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.sqrt(lam[:, -1] / np.maximum(lam[:, 0], 0.0))
    ma = case.plant.motor_arrays
    torque = U.copy() if ma is None else ma.torque(I, V)
    if ma is None:
        I = np.full_like(I, math.nan)
    out = Lean(q=Q, v=V, i=I, x=X, x_des=XD, u=U, error=ERR, torque=torque)
    out.update(det=det, manip=manip, condition=np.where(np.isfinite(cond), cond, np.inf))
    return out


def lean_run_floats(case: Case, duration: float) -> Lean:
    """:func:`lean_run` for a two-joint arm with a two-row position task, in Python floats.

    The small arithmetic (error, PID, Jᵀ f, the motor voltage law, the midpoint substeps
    and the armature current) runs on Python floats, unrolled for the two joints; arrays
    are built only for the Pinocchio calls. The log is kept in lists and stacked after the
    loop. One function on purpose (> 60 lines): a hand loop keeps its locals in one frame.
    """
    if case.arm.nv != 2 or case.arm.task_dim != 2 or case.pose:
        raise ValueError("lean_run_floats is written for two joints and two position rows")
    dt, substeps = case.dt, case.substeps
    n = round(duration / dt)
    h = dt / substeps
    hh = 0.5 * h
    plant_model, d_plant = _plant_model(case)
    plant_data = plant_model.createData()
    dp0, dp1 = d_plant.tolist()
    model, ee = case.arm.model, case.arm.ee_id
    data = model.createData()
    r0, r1 = (int(r) for r in case.arm.task_rows)
    (kp0, kp1), (ki0, ki1), (kd0, kd1) = case.kp.tolist(), case.ki.tolist(), case.kd.tolist()
    D0, D1 = case.damping.tolist()
    motors = _motor_constants(case)
    if motors is not None:
        E, i_u, i_v, tau_i, tau_v, tau_u, a_v, b_v, vmax = (c.tolist() for c in motors)
        (E0, E1), (iu0, iu1), (iv0, iv1) = E, i_u, i_v
        (ti0, ti1), (tv0, tv1), (tu0, tu1) = tau_i, tau_v, tau_u
        (av0, av1), (bv0, bv1), (vm0_max, vm1_max) = a_v, b_v, vmax
    phys = case.plant.physics
    stops = [
        (int(j), lo, up) for j, lo, up in zip(phys.stop_q, phys.lower, phys.upper, strict=True)
    ]
    aba, jacobian, gravity, array = (
        pin.aba,
        pin.computeFrameJacobian,
        pin.computeGeneralizedGravity,
        np.array,
    )
    ref = case.traj.sample_many(np.arange(n + 1) * dt)
    XD, XDD = np.asarray(ref[0], dtype=float), np.asarray(ref[1], dtype=float)
    xd_list, xdd_list = XD.tolist(), XDD.tolist()
    JS = np.zeros((n + 1, 6, 2))
    log: list[tuple[float, ...]] = []
    q0, q1 = case.q0.astype(float).tolist()
    v0 = v1 = i0 = i1 = I0 = I1 = 0.0
    saturated = False
    a0 = a1 = None
    for k in range(n + 1):
        qa = array((q0, q1))
        J6 = jacobian(model, data, qa, ee, LWA)
        JS[k] = J6
        (j00, j01), (j10, j11) = J6[r0].tolist(), J6[r1].tolist()
        p = data.oMf[ee].translation.tolist()
        x0, x1 = p[r0], p[r1]
        xd0, xd1 = xd_list[k]
        e0, e1 = xd0 - x0, xd1 - x1
        s0, s1 = e0 * dt, e1 * dt
        if saturated:  # integrate only where |∫e| shrinks
            if s0 * I0 > 0.0:
                s0 = 0.0
            if s1 * I1 > 0.0:
                s1 = 0.0
        I0 += s0
        I1 += s1
        xdd0, xdd1 = xdd_list[k]
        f0 = kp0 * e0 + ki0 * I0 + kd0 * (xdd0 - (j00 * v0 + j01 * v1))
        f1 = kp1 * e1 + ki1 * I1 + kd1 * (xdd1 - (j10 * v0 + j11 * v1))
        g0, g1 = gravity(model, data, qa).tolist()
        t0 = (f0 * j00 + f1 * j10) + g0 - D0 * v0
        t1 = (f0 * j01 + f1 * j11) + g1 - D1 * v1
        if motors is not None:
            w0, w1 = av0 * t0 + bv0 * v0, av1 * t1 + bv1 * v1
            u0 = min(max(w0, -vm0_max), vm0_max)
            u1 = min(max(w1, -vm1_max), vm1_max)
            saturated = u0 != w0 or u1 != w1
        else:
            u0, u1 = t0, t1
        log.append((q0, q1, v0, v1, i0, i1, x0, x1, u0, u1, e0, e1))
        if k == n:
            break
        if a0 is None:  # first substep: q̈ at the start state under u (or the motors)
            ma = case.plant.motor_arrays
            tau0 = array((u0, u1)) if ma is None else ma.torque(array((i0, i1)), array((v0, v1)))
            a0, a1 = aba(plant_model, plant_data, qa, array((v0, v1)),
                         tau0 - d_plant * array((v0, v1))).tolist()  # fmt: skip
        for _ in range(substeps):
            qm0, qm1 = q0 + hh * v0, q1 + hh * v1
            vm0, vm1 = v0 + hh * a0, v1 + hh * a1
            if motors is not None:
                tm0 = ti0 * i0 + tv0 * vm0 + tu0 * u0
                tm1 = ti1 * i1 + tv1 * vm1 + tu1 * u1
                i0 = E0 * i0 + iu0 * u0 - iv0 * vm0
                i1 = E1 * i1 + iu1 * u1 - iv1 * vm1
            else:
                tm0, tm1 = u0, u1
            a0, a1 = aba(plant_model, plant_data, array((qm0, qm1)), array((vm0, vm1)),
                         array((tm0 - dp0 * v0, tm1 - dp1 * v1))).tolist()  # fmt: skip
            n0, n1 = v0 + h * a0, v1 + h * a1
            q0, q1 = q0 + hh * (v0 + n0), q1 + hh * (v1 + n1)
            v0, v1 = n0, n1
        if not q0 * q0 + q1 * q1 + v0 * v0 + v1 * v1 < 1e16:
            raise RuntimeError(f"lean loop diverged at t = {k * dt:.6g} s")
        for j, lo, up in stops:
            qs = q0 if j == 0 else q1
            if qs > up or qs < lo:
                raise RuntimeError(f"lean loop reached a joint stop at t = {k * dt:.6g} s")
    L = np.array(log)
    Q, V, I, X, U, ERR = (L[:, c : c + 2] for c in range(0, 12, 2))
    return _finish(case, Q, V, I, X, XD, U, ERR, JS)
