"""A lean hand-written operational-space loop: :func:`lean.lean_run` with ``mapping="osc"``.

The same hoisting, pre-sampled references, plant scheme and log as ``lean.py``; the law
per control step (position task rows of the 6-row frame Jacobian, ideal torque drive):

.. math::
    f = k_p e + k_i ∫e + k_d (\\dot x_d - J \\dot q),\\qquad
    a = \\ddot x_d + f,\\qquad Λ = (J M^{-1} J^T)^{-1} \\text{ (damped, below)},

    τ = J^T Λ (a - \\dot J \\dot q) + C(q, \\dot q)\\dot q + D_{urdf} \\dot q + g(q)
        - (I - J^T Λ J M^{-1}) D \\dot q

with ``M`` from CRBA (upper triangle mirrored), ``M⁻¹Jᵀ`` by one solve, ``J̇ q̇`` the
frame's classical acceleration at zero joint acceleration (``forwardKinematics(q, q̇, 0)``),
``C q̇ = RNEA(q, q̇, 0) - g(q)``. ``Λ`` is the inverse damped on its Jacobi scaling (the
scaled eigenvalues below ``ε = 1e-5`` divided by ``ε²`` instead of inverted): what a
careful hand loop needs near a singularity, and the same work as taskspace's
:func:`taskspace.osc.damped_inverse`, written out here so the baseline uses no taskspace
code. ``run.py`` checks that the trajectory agrees with taskspace's to 1e-8 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from cases import Case  # type: ignore[import-not-found]
from lean import LWA, Lean, _finish, _plant_model  # type: ignore[import-not-found]

EPS = 1e-5
"""``ε`` of the damped inverse (taskspace's default ``osc`` threshold)."""


def damped_inverse(A: np.ndarray, eps: float = EPS) -> np.ndarray:
    """``A⁻¹`` of the SPD ``A = J M⁻¹ Jᵀ``, damped on ``D^{-1/2} A D^{-1/2}`` (``D = diag A``)."""
    d = np.sqrt(np.maximum(A.diagonal(), 1e-300))
    dd = np.multiply.outer(d, d)
    s, V = np.linalg.eigh(A / dd)
    inv = np.where(s >= eps, 1.0 / np.maximum(s, eps), np.maximum(s, 0.0) / (eps * eps))
    return (V * inv) @ V.T / dd


def lean_run_osc(case: Case, duration: float) -> Lean:
    """Run the OSC ``case`` (ideal torque drive) for ``duration`` s; the logged series.

    One function on purpose (> 60 lines): a hand loop keeps its locals in one frame.
    """
    if case.mapping != "osc" or case.pose or case.plant.motor_arrays is not None:
        raise ValueError("lean_run_osc is written for an OSC position task on torque drives")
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
    kp, ki, kd, D = case.kp, case.ki, case.kd, case.damping
    controller_damped = bool(D.any())
    d_urdf = np.asarray(model.damping, dtype=float).copy()
    zeros = np.zeros(nv)
    phys = case.plant.physics
    stop_q, lower, upper = phys.stop_q, phys.lower, phys.upper
    stops = stop_q.size > 0
    aba, jacobian, gravity = pin.aba, pin.computeFrameJacobian, pin.computeGeneralizedGravity
    crba, rnea, fk = pin.crba, pin.rnea, pin.forwardKinematics
    accel, solve, dot = pin.getFrameClassicalAcceleration, np.linalg.solve, np.dot
    ref = case.traj.sample_many(np.arange(n + 1) * dt)
    XD, XDD, XDDD = (np.asarray(r, dtype=float) for r in ref)
    Q, V, X, U, ERR = (np.zeros((n + 1, w)) for w in (nv, nv, m_task, nv, m_task))
    I = np.full((n + 1, nv), math.nan)
    JS = np.zeros((n + 1, 6, nv))
    rows = case.arm.task_rows
    q, v = case.q0.astype(float).copy(), np.zeros(nv)
    integral = np.zeros(m_task)
    a_prev = None
    for k in range(n + 1):
        Q[k], V[k] = q, v
        J6 = jacobian(model, data, q, ee, LWA)
        JS[k] = J6
        J = J6[rows]
        x = data.oMf[ee].translation[rows]
        e = XD[k] - x
        X[k], ERR[k] = x, e
        integral += e * dt  # torque drives: never saturated, no anti-windup freeze
        f = kp * e + ki * integral + kd * (XDD[k] - dot(J, v))
        M = crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        MinvJt = solve(M, J.T)
        Lam = damped_inverse(J @ MinvJt)
        fk(model, data, q, v, zeros)
        jdot_v = accel(model, data, ee, LWA).vector[rows]
        tau = dot(Lam @ (f + XDDD[k] - jdot_v), J)
        g = gravity(model, data, q)
        tau += rnea(model, data, q, v, zeros) - g + d_urdf * v + g
        if controller_damped:
            damping = D * v
            damping -= dot(Lam @ (damping @ MinvJt), J)
            tau -= damping
        u = tau
        U[k] = u
        if k == n:
            break
        if a_prev is None:  # first substep: q̈ at the start state under u
            a_prev = aba(plant_model, plant_data, q, v, u - d_plant * v)
        for _ in range(substeps):
            qm = q + hh * v
            vm = v + hh * a_prev
            tau_m = u - d_plant * v if damped else u
            a_prev = aba(plant_model, plant_data, qm, vm, tau_m)
            v_new = v + h * a_prev
            q = q + hh * (v + v_new)
            v = v_new
        if not q.dot(q) + v.dot(v) < 1e16:
            raise RuntimeError(f"lean OSC loop diverged at t = {k * dt:.6g} s")
        if stops:
            qs = q[stop_q]
            if (qs > upper).any() or (qs < lower).any():
                raise RuntimeError(f"lean OSC loop reached a joint stop at t = {k * dt:.6g} s")
    return _finish(case, Q, V, I, X, XD, U, ERR, JS)
