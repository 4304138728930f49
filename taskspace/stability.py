"""The stability conditions of section 5, evaluated along a simulated run.

The paper's argument (Fig. 3 loop, Jᵀ mapping ``u = Jᵀ v``): with ``v = J⁻ᵀ u`` and
the PID (21), differentiating gives (24)::

    K̂_D ë + K̂_P ė + K̂_I e = v̇ = J⁻ᵀ u̇ + j⁻ᵀ u,        j⁻ᵀ := d/dt (J⁻ᵀ)

and with ``V = ½ ėᵀ K̂_D ė + ½ eᵀ K̂_I e`` (25)::

    V̇ = −ėᵀ K̂_P ė + ėᵀ (J⁻ᵀ u̇ + j⁻ᵀ u)                                     (27)

so V̇ ≤ 0 (stable) if ``ėᵀ(J⁻ᵀ u̇ + j⁻ᵀ u) ≤ ėᵀ K̂_P ė`` (28), strictly for asymptotic
stability (29); at an equilibrium ``j⁻ᵀ u ≤ 0`` (30) for regulation and
``J⁻ᵀ u̇ + j⁻ᵀ u ≤ 0`` (31) for tracking.

What :func:`evaluate` computes
------------------------------
Along a :class:`~taskspace.Result` it reconstructs ``u(t) = τ(t) − g(q) + D q̇`` (the
mapped PID part of the applied joint torque; ``g`` of the controller's model arm if its
gravity compensation is on), the task-space PID output ``v(t) = T(J)⁺ u`` with ``T(J)``
the controller's mapping — ``J⁻ᵀ u`` for Jᵀ as in the paper (``J⁺ᵀ u`` for a rectangular
J), ``J u`` for J⁻¹, the same formulas with ``T(J)⁺`` for J⁺ and DLS — its rate
``v̇ = T⁺ u̇ + (d/dt T⁺) u`` by finite differences in time, and reports each term and
whether (28)-(31) hold at each sample. "``J⁻ᵀ``" in the field names stands for ``T⁺``.

Honest notes on the derivation
------------------------------
* (27)-(31) drop the factor ``ėᵀ`` on the right-hand term: as printed, a vector is
  compared with the scalar ``ėᵀ K̂_P ė``. We evaluate the consistent scalar reading
  ``ėᵀ v̇ ≤ ėᵀ K̂_P ė``; for (30)/(31) both the projected scalar ``ėᵀ(…)`` and the norm
  of the vector are reported.
* (24) is an identity of the PID itself, not the closed-loop dynamics: the arm's
  equations of motion never enter. Since ``v̇ = K̂_D ë + K̂_P ė + K̂_I e`` by definition,
  (28) is equivalent to ``ėᵀ(K̂_D ë + K̂_I e) ≤ 0``, i.e. to ``V̇ ≤ 0`` itself; the
  conditions restate the conclusion rather than imply it. They can only be *checked*
  along a trajectory, which is what this module does — they are no proof.
* ``J⁻ᵀ`` exists only for a square, non-singular J, so the analysis does not cover the
  cases (rectangular J, singular configurations) for which Jᵀ is recommended.
* The zero steady-state error in regulation (conclusion of section 5) follows from
  integral action *if* the loop converges at all; it is verified here by simulation
  (tests/test_stability.py), not by the inequalities.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from .controller import TaskSpaceController
from .errors import DimensionError

if TYPE_CHECKING:
    from .result import Result


class StabilityReport(NamedTuple):
    """Terms of conditions (25)-(31) at each sample of a run (scalars are ``(N,)`` arrays)."""

    t: np.ndarray  #: time [s]
    V: np.ndarray  #: Lyapunov candidate (25)
    V_dot: np.ndarray  #: dV/dt by finite differences
    dissipation: np.ndarray  #: ėᵀ K̂_P ė, right-hand side of (28)
    drive: np.ndarray  #: ėᵀ (J⁻ᵀ u̇ + j⁻ᵀ u), left-hand side of (28) (scalar reading)
    drive_u_dot: np.ndarray  #: ėᵀ J⁻ᵀ u̇
    drive_j_dot: np.ndarray  #: ėᵀ j⁻ᵀ u
    norm_j_dot_u: np.ndarray  #: ‖j⁻ᵀ u‖, vector of (30)
    norm_v_dot: np.ndarray  #: ‖J⁻ᵀ u̇ + j⁻ᵀ u‖, vector of (31)
    holds_28: np.ndarray  #: drive ≤ dissipation (+ tol)
    holds_29: np.ndarray  #: drive < dissipation, or both ≈ 0 at rest
    holds_30: np.ndarray  #: ėᵀ j⁻ᵀ u ≤ tol
    holds_31: np.ndarray  #: drive ≤ tol

    def fraction(self) -> dict[str, float]:
        """Fraction of samples where each condition holds."""
        return {k: float(np.mean(getattr(self, f"holds_{k}"))) for k in ("28", "29", "30", "31")}

    def summary(self) -> str:
        """One line per condition: where it holds and when it first fails."""
        lines = []
        for k, frac in self.fraction().items():
            bad = np.flatnonzero(~getattr(self, f"holds_{k}"))
            first = f", first fails at t = {self.t[bad[0]]:.3f} s" if bad.size else ""
            lines.append(f"condition ({k}) holds on {100 * frac:.1f}% of samples{first}")
        return "\n".join(lines)


def _gain_vector(g: np.ndarray, m: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(g, dtype=np.float64), (m,))


def evaluate(
    result: Result, controller: TaskSpaceController, *, tol: float = 1e-9
) -> StabilityReport:
    """Evaluate the terms of (25)-(31) along ``result`` for the ``controller`` that ran it.

    Parameters
    ----------
    result :
        A :class:`~taskspace.Result` with ``t``, ``q``, ``v``, ``error`` (e = x_d ⊖ x) and
        ``torque`` (the joint torque applied [N·m]).
    controller :
        The :class:`~taskspace.TaskSpaceController` of the run (model arm, PID gains,
        gravity and joint damping).
    tol :
        Absolute tolerance for the inequalities (scaled by ``1 + |dissipation|``).

    Returns
    -------
    StabilityReport
    """
    arm, pid, mapping = controller.arm, controller.pid, controller.mapping
    t = np.asarray(result.t, dtype=np.float64)
    q, v = np.asarray(result.q), np.asarray(result.v)
    e = np.asarray(result.error, dtype=np.float64)
    tau = np.asarray(result.torque, dtype=np.float64)
    n, m = t.size, arm.task_dim
    if e.shape != (n, m) or tau.shape != (n, arm.nv) or n < 3:
        raise DimensionError(
            f"result does not match the controller's arm: error {e.shape}, torque {tau.shape}, "
            f"expected ({n}, {m}) and ({n}, {arm.nv}) with at least 3 samples"
        )
    kp, ki, kd = (_gain_vector(g, m) for g in (pid.kp, pid.ki, pid.kd))
    u = tau + np.asarray(controller.joint_damping) * v
    Jit = np.empty((n, m, arm.nv))  # J⁻ᵀ is (m, nv): maps joint torque to task force
    for k in range(n):
        J = arm.jacobian(q[k])
        if controller.gravity:
            u[k] -= pin.computeGeneralizedGravity(arm.model, arm.data, q[k])
        Jit[k] = np.linalg.pinv(mapping.matrix(J))  # Jᵀ: J⁻ᵀ (J⁺ᵀ if rectangular); J⁻¹: J
    e_dot = np.gradient(e, t, axis=0)
    u_dot = np.gradient(u, t, axis=0)
    Jit_dot = np.gradient(Jit, t, axis=0)
    term_u = np.einsum("nij,nj->ni", Jit, u_dot)
    term_j = np.einsum("nij,nj->ni", Jit_dot, u)
    drive_u = np.einsum("ni,ni->n", e_dot, term_u)
    drive_j = np.einsum("ni,ni->n", e_dot, term_j)
    drive = drive_u + drive_j
    dissipation = np.einsum("ni,i,ni->n", e_dot, kp, e_dot)
    V = 0.5 * np.einsum("ni,i,ni->n", e_dot, kd, e_dot) + 0.5 * np.einsum("ni,i,ni->n", e, ki, e)
    tol_k = tol * (1.0 + np.abs(dissipation))
    at_rest = (np.abs(dissipation) <= tol_k) & (np.abs(drive) <= tol_k)
    return StabilityReport(
        t=t,
        V=V,
        V_dot=np.gradient(V, t),
        dissipation=dissipation,
        drive=drive,
        drive_u_dot=drive_u,
        drive_j_dot=drive_j,
        norm_j_dot_u=np.linalg.norm(term_j, axis=1),
        norm_v_dot=np.linalg.norm(term_u + term_j, axis=1),
        holds_28=drive <= dissipation + tol_k,
        holds_29=(drive < dissipation) | at_rest,
        holds_30=drive_j <= tol_k,
        holds_31=drive <= tol_k,
    )


__all__ = ["StabilityReport", "evaluate"]
