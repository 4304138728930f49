"""The simulated robot: the true arm, driven by PMDC motors or by ideal torques.

With motors, the state is ``(q, q̇, i)`` and the dynamics are

.. math::

    (M(q) + N^2 J_m)\\,\\ddot q + C(q, \\dot q)\\,\\dot q + g(q) = N K_m i - N^2 B_m \\dot q

    L\\,\\frac{di}{dt} = v - R i - K_b N \\dot q

(diagonal motor matrices). ``N² Jm`` is put into the plant's own copy of the arm as
Pinocchio's ``model.armature``, so the articulated-body algorithm (ABA) couples the
rotor inertia with the arm exactly. Without motors the input is the joint torque ``τ``.

Integration (one substep of length ``h``, semi-implicit):

1. the armature current is advanced *exactly* for the speed ``q̇_n`` held over the
   substep, ``i_{n+1} = i_∞ + (i_n - i_∞) e^{-h R/L}`` with
   ``i_∞ = (v - Kb N q̇_n)/R``, and the motor torque uses the exact mean current over the
   substep — stable and accurate for any ``L/R``;
2. ``q̈ = ABA(q_n, q̇_n, τ)``; ``q̇_{n+1} = q̇_n + h q̈``;
   ``q_{n+1} = q_n ⊕ h q̇_{n+1}`` (symplectic Euler).

All the steps except ABA are linear in ``(q, q̇, i, v)``, so the simulator folds them
into one small matrix product per substep (:class:`_Stepper`). ``integrator="rk4"``
selects classical Runge-Kutta 4 instead (explicit in the current: it refuses substeps
longer than ``2.5 L/R``), for accuracy studies.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ._validation import as_vector, positive
from .arm import Arm
from .errors import ParameterError
from .motor import DCMotor, MotorArrays, stack_motors

INTEGRATORS = ("semi-implicit", "rk4")
"""Names accepted by ``integrator=``."""

_ADDITIVE_JOINTS = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelRevoluteUnaligned",
    "JointModelPrismaticUnaligned",
    "JointModelTranslation",
)


class PlantState(NamedTuple):
    """State of a :class:`Plant`.

    ``current`` has length nv for a voltage-driven plant and length 0 otherwise.
    """

    q: np.ndarray  #: joint configuration (nq,)
    v: np.ndarray  #: joint velocities (nv,) [rad/s]
    current: np.ndarray  #: armature currents (nv,) [A], or (0,)


class Plant:
    """The true arm and (optionally) its motors.

    Parameters
    ----------
    true_arm :
        The arm that moves (not modified: the plant works on a copy).
    motors :
        One :class:`~taskspace.DCMotor` per joint (voltage-driven plant), or ``None`` for
        an ideal torque drive.

    Attributes
    ----------
    arm :
        The plant's copy of the arm, whose ``model.armature`` includes ``N² Jm``.
    motors :
        The motors (list) or ``None``.
    motor_arrays :
        :class:`~taskspace.motor.MotorArrays` (joint side), or ``None``.
    """

    def __init__(self, true_arm: Arm, motors: Sequence[DCMotor] | None = None) -> None:
        if not isinstance(true_arm, Arm):
            raise ParameterError(f"true_arm must be a taskspace.Arm, got {type(true_arm).__name__}")
        if isinstance(motors, DCMotor):
            motors = [motors] * true_arm.nv
        self.motors: list[DCMotor] | None = None if motors is None else list(motors)
        self.motor_arrays: MotorArrays | None = None
        if self.motors is None:
            self.arm = true_arm.copy()
        else:
            self.motor_arrays = stack_motors(self.motors, true_arm.nv)
            armature = np.asarray(true_arm.model.armature) + self.motor_arrays.reflected_inertia
            self.arm = true_arm.with_armature(armature)
        self.nq, self.nv = self.arm.nq, self.arm.nv
        self.additive = all(j.shortname() in _ADDITIVE_JOINTS for j in self.arm.model.joints[1:])

    @property
    def voltage_driven(self) -> bool:
        """True when the input is motor voltages, False for joint torques."""
        return self.motors is not None

    @property
    def input_name(self) -> str:
        """``"voltage"`` or ``"torque"``: the controller output this plant expects."""
        return "voltage" if self.voltage_driven else "torque"

    def __repr__(self) -> str:
        drive = f"{len(self.motors)} DC motors" if self.motors else "ideal torque drive"
        return f"Plant({self.arm.name!r}, nv={self.nv}, {drive})"

    def state0(self, q0: Any = None, v0: Any = None, current0: Any = None) -> PlantState:
        """Initial state: ``q0`` (default neutral), at rest, motor currents zero."""
        q = self.arm.neutral() if q0 is None else self.arm.check_q(q0).copy()
        v = np.zeros(self.nv) if v0 is None else as_vector("v0", v0, self.nv).copy()
        ni = self.nv if self.voltage_driven else 0
        i = np.zeros(ni) if current0 is None else as_vector("current0", current0, ni).copy()
        return PlantState(q, v, i)

    def clip_input(self, u: np.ndarray) -> np.ndarray:
        """The input the plant applies: voltages clipped to ``±max_voltage``, torques as is."""
        if self.motor_arrays is None:
            return np.asarray(u, dtype=float)
        vmax = self.motor_arrays.max_voltage
        return np.minimum(np.maximum(u, -vmax), vmax)

    def joint_torque(self, state: PlantState) -> np.ndarray:
        """Motor torque at the joints ``N Km i - N² Bm q̇`` [N·m] (voltage-driven plants)."""
        if self.motor_arrays is None:
            raise ParameterError("joint_torque() needs a voltage-driven plant; a torque plant's "
                                 "torque is its input")
        m = self.motor_arrays
        return m.torque_gain * state.current - m.reflected_friction * state.v

    def energy(self, state: PlantState) -> float:
        """Total stored energy [J]: arm kinetic + potential, rotor ``½ N²Jm q̇²``, magnetic ``½ L i²``."""
        model, data = self.arm.model, self.arm.data
        q, v = self.arm.check_q(state.q), self.arm.check_v(state.v)
        kinetic = pin.computeKineticEnergy(model, data, q, v)
        potential = pin.computePotentialEnergy(model, data, q)
        rotor = 0.5 * float(np.dot(np.asarray(model.armature) * v, v))
        magnetic = 0.0
        if self.motor_arrays is not None:
            magnetic = 0.5 * float(np.dot(self.motor_arrays.inductance * state.current, state.current))
        return float(kinetic + potential + rotor + magnetic)

    def step(self, state: PlantState, u: Any, h: float, integrator: str = "semi-implicit") -> PlantState:
        """Advance ``state`` by one substep ``h`` [s] under the constant input ``u``.

        ``u`` is torques [N·m] or voltages [V] (clipped to ``±max_voltage``). For whole
        control periods use :func:`~taskspace.simulate`, which runs the same scheme on
        preallocated buffers.
        """
        h = positive("h", h)
        u = as_vector("u", u, self.nv)
        stepper = _Stepper(self, h, 1, integrator)
        stepper.set_state(state)
        stepper.advance(u)
        return stepper.state()


def _check_integrator(name: str) -> str:
    if name not in INTEGRATORS:
        raise ParameterError(f"integrator must be one of {INTEGRATORS}, got {name!r}")
    return name


class _Stepper:
    """Integrates a plant over one control period in ``substeps`` substeps of ``h``.

    The state lives in two ping-pong buffers ``w = [q | v | i | τ | q̈ | 1]``. One
    substep of the semi-implicit scheme is

        q̈ = ABA(q, v, τ);  w[q̈] = q̈;  w_next[:-nv-1] = G w

    with ``G`` the linear part (state update and next substep's torque) and its last
    column the effect of the input held over the period (:meth:`set_input`).
    """

    def __init__(self, plant: Plant, h: float, substeps: int, integrator: str = "semi-implicit"):
        self.plant, self.h, self.substeps = plant, h, int(substeps)
        self.integrator = _check_integrator(integrator)
        self.model, self.data = plant.arm.model, plant.arm.model.createData()
        nq, nv = plant.nq, plant.nv
        ni = nv if plant.voltage_driven else 0
        self.nq, self.nv, self.ni = nq, nv, ni
        self.m = plant.motor_arrays
        if self.m is not None and integrator == "rk4":
            tau_e = float(np.min(self.m.inductance / self.m.resistance))
            if h > 2.5 * tau_e:
                raise ParameterError(
                    f"integrator='rk4' is explicit in the motor current and unstable for a "
                    f"substep h = {h:g} s > 2.5 L/R = {2.5 * tau_e:g} s; use more substeps or "
                    f"integrator='semi-implicit' (exact in the current)"
                )
        # buffer layout
        self.iq, self.iv, self.ii = 0, nq, nq + nv
        self.it, self.ia = nq + nv + ni, nq + nv + ni + nv
        self.nout = self.ia  # rows produced by G: q, v, i, τ
        nw = self.ia + nv + 1
        self.bufs = [np.zeros(nw), np.zeros(nw)]
        for b in self.bufs:
            b[-1] = 1.0
        self.views = [self._views(b) for b in self.bufs]
        self.cur = 0
        self._fast = plant.additive and integrator == "semi-implicit"
        self.u = np.zeros(nv)
        if self._fast:
            self._build_matrices()

    def _views(self, b: np.ndarray) -> tuple[np.ndarray, ...]:
        return (
            b[self.iq : self.iv],
            b[self.iv : self.ii],
            b[self.ii : self.it],
            b[self.it : self.ia],
            b[self.ia : -1],
            b[: self.nout],
        )

    # ------------------------------------------------------------------ linear part
    def _build_matrices(self) -> None:
        """G (transposed, for ``w @ GT``), and the input maps, for substep h."""
        nq, nv, ni, h = self.nq, self.nv, self.ni, self.h
        ns = nq + nv + ni
        A = np.eye(ns)
        B = np.zeros((ns, nv))
        Cu = np.zeros((ns, nv))  # effect of the held input on the state
        T = np.zeros((nv, ns))  # τ = T s + Tu u
        Tu = np.zeros((nv, nv))
        iq, iv, ii = slice(0, nq), slice(nq, nq + nv), slice(nq + nv, ns)
        eye = np.eye(nv)
        A[iq, iv] = h * eye
        B[iq] = h * h * eye
        B[iv] = h * eye
        if self.m is None:
            Tu[:] = eye
        else:
            m = self.m
            lam_h = h * m.resistance / m.inductance
            E = np.exp(-lam_h)
            F = -np.expm1(-lam_h) / lam_h  # mean of e^{-λt} over the substep
            A[ii, ii] = np.diag(E)
            A[ii, iv] = np.diag(-(1.0 - E) * m.back_emf_gain / m.resistance)
            Cu[ii] = np.diag((1.0 - E) / m.resistance)
            T[:, ii] = np.diag(m.torque_gain * F)
            T[:, iv] = np.diag(
                -(m.torque_gain * (1.0 - F) * m.back_emf_gain / m.resistance + m.reflected_friction)
            )
            Tu[:] = np.diag(m.torque_gain * (1.0 - F) / m.resistance)
        nw = self.ia + nv + 1
        G = np.zeros((self.nout, nw))
        G[:ns, :ns] = A
        G[:ns, self.ia : self.ia + nv] = B
        G[ns:, :ns] = T @ A
        G[ns:, self.ia : self.ia + nv] = T @ B
        self.GT = np.ascontiguousarray(G.T)
        # the last row of GT (input column of G) = u @ CuT
        self.CuT = np.ascontiguousarray(np.vstack([Cu, T @ Cu + Tu]).T)
        TT = np.zeros((nw, nv))  # τ of the current buffer = w @ TT
        TT[:ns] = T.T
        self.TT, self.TuT = TT, np.ascontiguousarray(Tu.T)
        self._limited = self.m is not None and bool(np.isfinite(self.m.max_current).any())

    # ------------------------------------------------------------------ state i/o
    def set_state(self, state: PlantState) -> None:
        q, v, i, *_ = self.views[self.cur]
        q[:], v[:] = state.q, state.v
        if self.ni:
            i[:] = state.current

    def state(self) -> PlantState:
        q, v, i, *_ = self.views[self.cur]
        return PlantState(q.copy(), v.copy(), i.copy())

    @property
    def q(self) -> np.ndarray:
        return self.views[self.cur][0]

    @property
    def v(self) -> np.ndarray:
        return self.views[self.cur][1]

    @property
    def current(self) -> np.ndarray:
        return self.views[self.cur][2]

    # ------------------------------------------------------------------ stepping
    def advance(self, u: np.ndarray) -> None:
        """Advance ``substeps`` substeps under the (already clipped) input ``u``."""
        self.u[:] = u
        if not self._fast:
            for _ in range(self.substeps):
                self._substep_general()
            return
        GT, TT = self.GT, self.TT
        np.dot(u, self.CuT, out=GT[-1])
        np.dot(u, self.TuT, out=TT[-1])
        b = self.bufs
        views = self.views
        cur = self.cur
        q, v, _, tau, _, _ = views[cur]
        np.dot(b[cur], TT, out=tau)
        model, data, aba = self.model, self.data, pin.aba
        ia, ib = self.ia, self.ia + self.nv
        limited = self._limited
        for _ in range(self.substeps):
            w = b[cur]
            w[ia:ib] = aba(model, data, q, v, tau)
            cur ^= 1
            q, v, i, tau, _, head = views[cur]
            np.dot(w, GT, out=head)
            if limited:
                self._limit_current(cur)
        self.cur = cur

    def _limit_current(self, cur: int) -> None:
        assert self.m is not None
        q, v, i, tau, _, _ = self.views[cur]
        imax = self.m.max_current
        np.minimum(np.maximum(i, -imax, out=i), imax, out=i)
        w = self.bufs[cur]
        np.dot(w, self.TT, out=tau)

    def _derivative(self, q: np.ndarray, v: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, ...]:
        if self.m is None:
            a = pin.aba(self.model, self.data, q, v, self.u)
            return v, a, i
        m = self.m
        tau = m.torque_gain * i - m.reflected_friction * v
        a = pin.aba(self.model, self.data, q, v, tau)
        di = (self.u - m.resistance * i - m.back_emf_gain * v) / m.inductance
        return v, a, di

    def _substep_general(self) -> None:
        """One substep on arbitrary joints (``pin.integrate``), semi-implicit or RK4."""
        q, v, i, _, _, _ = self.views[self.cur]
        h, model = self.h, self.model
        if self.integrator == "rk4":
            k1 = self._derivative(q, v, i)
            s2 = [pin.integrate(model, q, 0.5 * h * k1[0]), v + 0.5 * h * k1[1], i + 0.5 * h * k1[2]]
            k2 = self._derivative(*s2)
            s3 = [pin.integrate(model, q, 0.5 * h * k2[0]), v + 0.5 * h * k2[1], i + 0.5 * h * k2[2]]
            k3 = self._derivative(*s3)
            s4 = [pin.integrate(model, q, h * k3[0]), v + h * k3[1], i + h * k3[2]]
            k4 = self._derivative(*s4)
            dq = (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]) / 6.0
            v_new = v + h * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]) / 6.0
            i_new = i + h * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]) / 6.0
            q[:] = pin.integrate(model, q, h * dq)
            v[:] = v_new
            i[:] = i_new
        else:
            if self.m is None:
                tau_m = self.u
            else:
                m = self.m
                lam_h = h * m.resistance / m.inductance
                E, F = np.exp(-lam_h), -np.expm1(-lam_h) / lam_h
                i_inf = (self.u - m.back_emf_gain * v) / m.resistance
                i_avg = i_inf + (i - i_inf) * F
                tau_m = m.torque_gain * i_avg - m.reflected_friction * v
                i[:] = i_inf + (i - i_inf) * E
            a = pin.aba(model, self.data, q, v, tau_m)
            v += h * a
            q[:] = pin.integrate(model, q, h * v)
        if self.m is not None and np.isfinite(self.m.max_current).any():
            np.clip(i, -self.m.max_current, self.m.max_current, out=i)


__all__ = ["INTEGRATORS", "Plant", "PlantState"]
