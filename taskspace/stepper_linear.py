"""The linear part of the stepper's substep: buffer layout, motor coefficients, ``G`` and ``T``.

For arms whose ``pin.integrate`` is addition, every step of the semi-implicit substep
(:mod:`taskspace.plant`) except ABA is linear in the buffer
``w = [q | v | i | q_m | v_m | τ | u | q̈]``: the next substep's ``[q, v, i, q_m, v_m, τ, u]
= G w`` and the substep's torque ``τ = w @ TT``. :class:`~taskspace.stepper.Stepper`
builds both once per substep length ``h`` with :func:`scheme_matrices`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .motor import MotorArrays

LAYOUT = ("q", "v", "i", "qm", "vm", "tau", "u", "a")
"""The slots of a stepper buffer, in order (``i`` only with motors, ``tau`` and ``u`` only
with motors or damping)."""


class MotorCoefficients(NamedTuple):
    """The motor current's exact solution over one substep ``h`` (all arrays, nv).

    ``i_{n+1} = E i_n + (1 - E)(u - K_b N q̇_m)/R`` and the mean torque over the substep
    ``τ = tau_i i_n + tau_v q̇_m + tau_u u``.
    """

    E: np.ndarray  #: ``e^{-hR/L}``
    F: np.ndarray  #: mean of ``e^{-tR/L}`` over the substep, ``(1 - E) / (hR/L)``
    tau_i: np.ndarray  #: ``N K_m F`` [N·m/A]
    tau_v: np.ndarray  #: ``-(N K_m (1-F) K_b N / R + N² B_m)`` [N·m·s/rad]
    tau_u: np.ndarray  #: ``N K_m (1-F) / R`` [N·m/V]


def motor_coefficients(m: MotorArrays, h: float) -> MotorCoefficients:
    """``E = e^{-hR/L}``, ``F`` = mean of ``e^{-Rt/L}`` over the substep ``h`` [s], gains."""
    lam_h = h * m.resistance / m.inductance
    E = np.exp(-lam_h)
    F = -np.expm1(-lam_h) / lam_h
    # τ = Kt F i - (Kt (1-F) Kv / R + D) v_m + Kt (1-F) / R u
    tau_i = m.torque_gain * F
    tau_v = -(m.torque_gain * (1.0 - F) * m.back_emf_gain / m.resistance + m.reflected_friction)
    tau_u = m.torque_gain * (1.0 - F) / m.resistance
    return MotorCoefficients(E, F, tau_i, tau_v, tau_u)


def buffer_slices(nq: int, nv: int, ni: int, nt: int) -> tuple[dict[str, slice], int]:
    """The slot slices of :data:`LAYOUT` and the buffer length."""
    sizes = {"q": nq, "v": nv, "i": ni, "qm": nq, "vm": nv, "tau": nt, "u": nt, "a": nv}
    slices: dict[str, slice] = {}
    start = 0
    for key in LAYOUT:
        slices[key] = slice(start, start + sizes[key])
        start += sizes[key]
    return slices, start


def scheme_matrices(
    s: dict[str, slice],
    h: float,
    nv: int,
    motors: MotorArrays | None,
    coef: MotorCoefficients | None,
    damping: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(GT, TT)``: ``G`` transposed (for ``w @ GT``) and ``TT`` (``τ = w @ TT``), for ``h``.

    ``damping`` is the joint damping ``D`` [N·m·s/rad] or ``None`` (trapezoidal:
    ``τ = u - D q̇_n``, the ``(h/2) D`` is in the model's armature).
    """
    nout, nw = s["a"].start, s["a"].stop
    eye = np.eye(nv)
    G = np.zeros((nout, nw))
    G[s["q"], s["q"]] = eye
    G[s["q"], s["v"]] = h * eye
    G[s["q"], s["a"]] = 0.5 * h * h * eye
    G[s["v"], s["v"]] = eye
    G[s["v"], s["a"]] = h * eye
    G[s["qm"]] = G[s["q"]] + 0.5 * h * G[s["v"]]
    G[s["vm"]] = G[s["v"]]
    G[s["vm"], s["a"]] += 0.5 * h * eye
    TT = np.zeros((nw, nv))  # τ of a buffer = w @ TT (motors or damping)
    if motors is None and damping is not None:  # τ = u - D q̇ (trapezoidal, joint_physics)
        D = np.diag(damping)
        G[s["u"], s["u"]] = eye
        G[s["tau"]] = -D @ G[s["v"]]
        G[s["tau"], s["u"]] += eye
        TT[s["v"]] = -D
        TT[s["u"]] = eye
    if motors is not None:
        assert coef is not None
        _motor_rows(G, TT, s, motors, coef, eye)
        if damping is not None:
            D = np.diag(damping)
            G[s["tau"]] -= D @ G[s["v"]]
            TT[s["v"]] = -D
    return np.ascontiguousarray(G.T), TT


def _motor_rows(
    G: np.ndarray,
    TT: np.ndarray,
    s: dict[str, slice],
    m: MotorArrays,
    coef: MotorCoefficients,
    eye: np.ndarray,
) -> None:
    """The current's exact update and the motor torque in ``G`` and ``TT`` (in place)."""
    E, _, tau_i, tau_v, tau_u = coef
    G[s["i"], s["i"]] = np.diag(E)
    G[s["i"], s["vm"]] = np.diag(-(1.0 - E) * m.back_emf_gain / m.resistance)
    G[s["i"], s["u"]] = np.diag((1.0 - E) / m.resistance)
    G[s["u"], s["u"]] = eye  # the held input is carried to the next substep
    G[s["tau"]] = tau_i[:, None] * G[s["i"]] + tau_v[:, None] * G[s["vm"]]
    G[s["tau"], s["u"]] += np.diag(tau_u)
    TT[s["i"]] = np.diag(tau_i)
    TT[s["vm"]] = np.diag(tau_v)
    TT[s["u"]] = np.diag(tau_u)


__all__ = ["LAYOUT", "MotorCoefficients", "buffer_slices", "motor_coefficients", "scheme_matrices"]
