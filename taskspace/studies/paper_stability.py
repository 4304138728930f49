"""Frozen-pose stability of the paper's loops: the sampled closed loop, linearised.

At a time ``t`` on the path the true arm is frozen at rest at the pose ``q*`` whose tip
is the desired point ``x_d(t)`` (``ẋ_d = 0``); the motor currents hold it against
gravity and the PID integral holds the value that keeps it there. Around that
equilibrium the loop is linearised exactly as it is simulated:

* the plant, state ``x = (q, q̇, i)`` (:mod:`taskspace.plant`)::

      (M(q) + N²J_m) q̈ + C q̇ + g(q) = N K_m i − N² B_m q̇,    L di/dt = V − R i − K_b N q̇

  linearised by central differences of the articulated-body algorithm, ``ẋ ≈ A δx + B δV``;
* the zero-order hold over the control period ``dt``: ``Φ = e^{A dt}``,
  ``Γ = ∫₀^dt e^{As} ds B`` (one matrix exponential of the augmented matrix);
* the digital controller (PID with ``I_k = I_{k−1} + e_k dt``, the mapping, g(q), the
  motor model or ``V = u``), linearised by central differences of its own ``step``,
  ``δV_k = U_x δx_k + U_I δI_{k−1}``, ``δI_k = δI_{k−1} + G_x δx_k``.

The closed loop ``[δx_{k+1}; δI_k] = M [δx_k; δI_{k−1}]`` is stable at that pose when
every eigenvalue has ``|z| < 1``. :class:`StabilityTrace` holds, along the path, the
largest ``|z|`` and its rate ``σ_d = ln(max |z|) / dt`` [s⁻¹] (the largest real part of
the equivalent continuous eigenvalues: a perturbation grows like ``e^{σ_d t}``), and the
largest real part ``σ_c`` of the loop with the controller taken as continuous (no
sampling). A frozen-pose analysis is a local test: a loop with ``σ_d > 0`` at some pose
lets a small offset grow while the path stays near that pose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from ..controller_base import Controller, Measurement
from ..joint_physics import dynamics_functions
from ..trajectories import Reference, two_link_ik

if TYPE_CHECKING:
    from collections.abc import Callable

    from ..controller import TaskSpaceController
    from ..plant import Plant
    from ..trajectories import PaperTwoLink

_STEP = 1e-6  # central-difference step on q [rad], q̇ [rad/s], i [A], V [V], ∫e [m·s]


class StabilityTrace(NamedTuple):
    """Frozen-pose stability along the path (arrays over the frozen times)."""

    t: np.ndarray  #: times of the frozen poses [s]
    max_abs_z: np.ndarray  #: largest |z| of the sampled closed loop [-]
    sigma_d: np.ndarray  #: ln(max |z|) / dt [s⁻¹]
    sigma_c: np.ndarray  #: largest real part, controller as continuous [s⁻¹]

    def summary(self) -> dict[str, float]:
        """``sigma_max`` [s⁻¹], ``t_sigma_max`` [s], ``unstable_s`` (time with σ_d > 0) [s]
        and ``sigma_c_max`` [s⁻¹]."""
        if self.t.size == 0:
            nan = float("nan")
            return {"sigma_max": nan, "t_sigma_max": nan, "unstable_s": nan, "sigma_c_max": nan}
        k = int(np.argmax(self.sigma_d))
        spacing = float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0
        return {
            "sigma_max": float(self.sigma_d[k]),
            "t_sigma_max": float(self.t[k]),
            "unstable_s": spacing * int(np.count_nonzero(self.sigma_d > 0.0)),
            "sigma_c_max": float(np.max(self.sigma_c)),
        }


def plant_jacobians(
    plant: Plant, q: np.ndarray, current: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``A = ∂f/∂x`` (6×6 for two joints) and ``B = ∂f/∂V`` at rest at ``(q, 0, i)``."""
    model, data = plant.arm.model, plant.arm.model.createData()
    m = plant.motor_arrays
    assert m is not None, "the paper's plant is voltage-driven"
    nv = plant.nv
    fd = dynamics_functions(model)[0]  # the plant's: ABA, or M⁻¹(τ − C q̇ − g) for mimics

    def f(x: np.ndarray, volts: np.ndarray) -> np.ndarray:
        qq, vv, ii = x[:nv], x[nv : 2 * nv], x[2 * nv :]
        tau = m.torque_gain * ii - m.reflected_friction * vv
        acc = fd(model, data, qq, vv, tau)
        di = (volts - m.resistance * ii - m.back_emf_gain * vv) / m.inductance
        return np.concatenate([vv, acc, di])

    x0 = np.concatenate([q, np.zeros(nv), current])
    v0 = m.resistance * current
    A = _jacobian(lambda x: f(x, v0), x0)
    B = _jacobian(lambda u: f(x0, u), v0)
    return A, B


def _jacobian(fun: Callable[[np.ndarray], np.ndarray], x0: np.ndarray) -> np.ndarray:
    cols = []
    for k in range(x0.size):
        dx = np.zeros_like(x0)
        dx[k] = _STEP
        cols.append((fun(x0 + dx) - fun(x0 - dx)) / (2.0 * _STEP))
    return np.column_stack(cols)


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Φ = e^{A dt}`` and ``Γ = ∫₀^dt e^{As} ds B`` (exact ZOH discretisation)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    E = _expm(big * dt)
    return E[:n, :n], E[:n, n:]


def _expm(X: np.ndarray) -> np.ndarray:
    """``e^X`` by scaling and squaring: Taylor to order 14 on ``X / 2^s`` with ``‖X/2^s‖₁ ≤ ½``
    (truncation below 1e-16 relative), then ``s`` squarings. For the small matrices here
    this is ~50× cheaper than :func:`scipy.linalg.expm` and as accurate."""
    norm = float(np.max(np.sum(np.abs(X), axis=0)))
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    Y = X / 2.0**s
    term = np.eye(X.shape[0])
    E = term.copy()
    for k in range(1, 15):
        term = term @ Y / k
        E += term
    for _ in range(s):
        E = E @ E
    return E


def controller_map(
    runner: Controller, ctrl: TaskSpaceController, plant: Plant, x_ref: np.ndarray, dt: float
) -> Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``(q, q̇, I_{k−1}) → (V_k, I_k)``: one step of the digital controller, from a clean state."""
    zeros = np.zeros_like(x_ref)
    ref = Reference(x_ref, zeros, zeros)
    true_arm = plant.arm

    def step(q: np.ndarray, v: np.ndarray, integral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        runner.reset(plant)
        ctrl.pid.integral[:] = integral
        meas = Measurement(0.0, q, v, true_arm.task_position(q))
        volts = np.array(runner.step(meas, ref, dt), dtype=float)
        return volts, ctrl.pid.integral.copy()

    return step


def loop_matrices(
    plant: Plant,
    runner: Controller,
    ctrl: TaskSpaceController,
    q_star: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The sampled closed loop ``M`` (8×8) and the continuous one (8×8) at rest at ``q_star``."""
    nv = plant.nv
    m = plant.motor_arrays
    assert m is not None
    model, data = plant.arm.model, plant.arm.model.createData()
    gravity = pin.computeGeneralizedGravity(model, data, q_star)
    current = gravity / m.torque_gain
    v_hold = m.resistance * current
    x_ref = plant.arm.task_position(q_star)
    step = controller_map(runner, ctrl, plant, x_ref, dt)
    zero = np.zeros(nv)
    # the integral that holds the pose: V is affine in I_{k-1} (e = 0 at q*); small probes
    # keep the voltages off the rails
    v0 = step(q_star, zero, zero)[0]
    probe = 1e-6 * np.eye(nv)
    Bi = np.column_stack([(step(q_star, zero, e)[0] - v0) / 1e-6 for e in probe])
    i_star = np.linalg.lstsq(Bi, v_hold - v0, rcond=None)[0]
    z0 = np.concatenate([q_star, zero, i_star])

    def ctrl_out(z: np.ndarray) -> np.ndarray:
        volts, integral = step(z[:nv], z[nv : 2 * nv], z[2 * nv :])
        return np.concatenate([volts, integral])

    D = _jacobian(ctrl_out, z0)  # rows (V, I_k), columns (q, q̇, I_{k-1})
    U = np.zeros((nv, 4 * nv))  # columns (q, q̇, i, I_{k-1}); V does not read i
    G = np.zeros((nv, 4 * nv))
    U[:, : 2 * nv], U[:, 3 * nv :] = D[:nv, : 2 * nv], D[:nv, 2 * nv :]
    G[:, : 2 * nv], G[:, 3 * nv :] = D[nv:, : 2 * nv], D[nv:, 2 * nv :]
    A, B = plant_jacobians(plant, q_star, current)
    Phi, Gam = zero_order_hold(A, B, dt)
    ns = 3 * nv
    M = np.zeros((4 * nv, 4 * nv))
    M[:ns, :ns] = Phi + Gam @ U[:, :ns]
    M[:ns, ns:] = Gam @ U[:, ns:]
    M[ns:] = G
    Ux_c = U[:, :ns] - U[:, ns:] @ G[:, :ns]  # remove the e dt inside I_k
    C = np.zeros_like(M)
    C[:ns, :ns] = A + B @ Ux_c
    C[:ns, ns:] = B @ U[:, ns:]
    C[ns:, :ns] = G[:, :ns] / dt
    return M, C


def frozen_pose_trace(
    plant: Plant,
    traj: PaperTwoLink,
    times: np.ndarray,
    true_lengths: tuple[float, float],
    controller_at: Callable[[float], tuple[Controller, TaskSpaceController]],
    dt: float,
) -> StabilityTrace:
    """:class:`StabilityTrace` of the loop at the poses of ``traj`` at ``times`` [s].

    ``controller_at(t)`` builds the controller in force at time ``t`` (for the online
    estimator: on the last model it handed over before ``t``); the pose is the true arm's
    (link lengths ``true_lengths`` [m]) at rest with its tip on the path point ``x_d(t)``.
    """
    zmax, sig_c = np.empty(times.size), np.empty(times.size)
    for k, t in enumerate(times):
        runner, ctrl = controller_at(float(t))
        q_star = two_link_ik(traj.sample(float(t)).x, *true_lengths)
        M, C = loop_matrices(plant, runner, ctrl, q_star, dt)
        zmax[k] = float(np.max(np.abs(np.linalg.eigvals(M))))
        sig_c[k] = float(np.max(np.linalg.eigvals(C).real))
    return StabilityTrace(times, zmax, np.log(zmax) / dt, sig_c)


__all__ = [
    "StabilityTrace",
    "controller_map",
    "frozen_pose_trace",
    "loop_matrices",
    "plant_jacobians",
    "zero_order_hold",
]
