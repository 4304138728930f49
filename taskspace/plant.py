"""The simulated robot: the true arm, driven by PMDC motors or by ideal torques.

With motors, the state is ``(q, q̇, i)`` and the dynamics are

.. math::

    (M(q) + N^2 J_m)\\,\\ddot q + C(q, \\dot q)\\,\\dot q + g(q) = N K_m i - N^2 B_m \\dot q

    L\\,\\frac{di}{dt} = v - R i - K_b N \\dot q

(diagonal motor matrices). ``N² Jm`` is put into the plant's own copy of the arm as
Pinocchio's ``model.armature``, so the articulated-body algorithm (ABA) couples the
rotor inertia with the arm exactly. Without motors the input is the joint torque ``τ``.

Integration (``integrator="semi-implicit"``, one substep of length ``h``, second order,
one ABA call per substep):

1. midpoint state ``q_m = q_n ⊕ (h/2) q̇_n``, ``q̇_m = q̇_n + (h/2) q̈_{n-1}`` (the previous
   substep's acceleration extrapolates the velocity);
2. the armature current is advanced *exactly* for the speed ``q̇_m`` held over the
   substep, ``i_{n+1} = i_∞ + (i_n - i_∞) e^{-h R/L}`` with ``i_∞ = (v - Kb N q̇_m)/R``,
   and the motor torque ``τ = N Km ī - N² Bm q̇_m`` uses the exact mean current ``ī`` over
   the substep — stable and accurate for any ``L/R``, however short;
3. ``q̈_n = ABA(q_m, q̇_m, τ)``; ``q̇_{n+1} = q̇_n + h q̈_n``;
   ``q_{n+1} = q_n ⊕ (h/2)(q̇_n + q̇_{n+1})``.

For arms whose ``pin.integrate`` is plain addition (revolute and prismatic joints) all
the steps except ABA are linear in the state, so the simulator folds them into one small
matrix product per substep (:class:`~taskspace.stepper.Stepper`). ``integrator="rk4"``
selects classical Runge-Kutta 4 instead (explicit in the current: it refuses substeps longer than
``2.5 L/R``), for accuracy studies.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._drive import DeprecatedDriveNames
from ._validation import as_vector, positive
from .arm import Arm
from .errors import ParameterError
from .joint_physics import joint_physics
from .motor import DCMotor, MotorArrays, stack_motors
from .stepper import INTEGRATORS, PlantState, Stepper, is_additive


class Plant(DeprecatedDriveNames):
    """The true arm and (optionally) its motors.

    Parameters
    ----------
    true_arm :
        The arm that moves (not modified: the plant works on a copy).
    motors :
        One :class:`~taskspace.DCMotor` per joint (voltage-driven plant; a single motor is
        used for every joint), or ``None`` for an ideal torque drive.

    damping :
        Apply the URDF's joint viscous damping ``-D q̇`` (``<dynamics damping>``,
        ``model.damping`` [N·m·s/rad]). Default on; ``False`` switches it off.
    friction :
        Apply the URDF's joint Coulomb friction (``<dynamics friction>``,
        ``model.friction`` [N·m]) as stick–slip friction: a joint stays exactly at rest
        while the torque on it is below ``F`` and slides against ``-F sign(q̇)`` above
        (see :mod:`taskspace.joint_physics`). Default on.
    stops :
        Treat the URDF's position limits of revolute and prismatic joints as inelastic
        physical stops (continuous joints have none). Default on.

    Attributes
    ----------
    arm :
        The plant's copy of the arm, whose ``model.armature`` includes ``N² Jm``.
    motors :
        The motors (list) or ``None``.
    motor_arrays :
        :class:`~taskspace.motor.MotorArrays` (joint side), or ``None``.
    physics :
        :class:`~taskspace.joint_physics.JointPhysics`: the damping, friction and stops
        applied (zeros / empty when switched off). The motors' own viscous friction
        ``N² Bm`` is separate and always applied.
    """

    def __init__(
        self,
        true_arm: Arm,
        motors: Sequence[DCMotor] | DCMotor | None = None,
        *,
        damping: bool = True,
        friction: bool = True,
        stops: bool = True,
    ) -> None:
        if not isinstance(true_arm, Arm):
            raise ParameterError(f"true_arm must be a taskspace.Arm, got {type(true_arm).__name__}")
        if isinstance(motors, DCMotor):
            motors = [motors] * true_arm.nv
        self._base_armature = np.array(true_arm.model.armature)  # for spec_args
        self.motors: list[DCMotor] | None = None if motors is None else list(motors)
        self.motor_arrays: MotorArrays | None = None
        if self.motors is None:
            self.arm = true_arm.copy()
        else:
            self.motor_arrays = stack_motors(self.motors, true_arm.nv)
            armature = np.asarray(true_arm.model.armature) + self.motor_arrays.reflected_inertia
            self.arm = true_arm.with_armature(armature)
        self.nq, self.nv = self.arm.nq, self.arm.nv
        self.additive = is_additive(self.arm.model)
        for name, flag in (("damping", damping), ("friction", friction), ("stops", stops)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ParameterError(f"{name} must be True or False, got {flag!r}")
        self.physics = joint_physics(self.arm.model, bool(damping), bool(friction), bool(stops))
        self._switches = {
            "damping": bool(damping),
            "friction": bool(friction),
            "stops": bool(stops),
        }

    def spec_args(self) -> dict[str, object]:
        """Constructor arguments that rebuild this plant (:mod:`taskspace.provenance`).

        ``true_arm`` is the plant's arm with the armature it was given (the motors'
        ``N² Jm`` is added again by the constructor); the effect switches as given.
        """
        arm = self.arm.with_armature(self._base_armature)
        return {"true_arm": arm, "motors": self.motors, **self._switches}

    @property
    def output(self) -> str:
        """``"voltage"`` (with motors) or ``"torque"``: the controller output this plant takes.

        ``voltage_driven`` (``output == "voltage"``) and ``input_name`` are deprecated
        spellings of it.
        """
        return "voltage" if self.motors is not None else "torque"

    def __repr__(self) -> str:
        drive = f"{len(self.motors)} DC motors" if self.motors else "ideal torque drive"
        p = self.physics
        on = [n for n, f in (("damping", p.has_damping), ("friction", p.has_friction)) if f]
        on += [f"{len(p.stop_q)} stops"] if p.has_stops else []
        physics = ", ".join(on) or "no joint physics"
        return f"Plant({self.arm.name!r}, nv={self.nv}, {drive}, {physics})"

    def state0(
        self,
        q0: ArrayLike | None = None,
        v0: ArrayLike | None = None,
        current0: ArrayLike | None = None,
    ) -> PlantState:
        """Initial state: ``q0`` (default neutral), at rest, motor currents zero."""
        q = self.arm.neutral() if q0 is None else self.arm.check_q(q0).copy()
        self._check_inside_stops(q)
        v = np.zeros(self.nv) if v0 is None else as_vector("v0", v0, self.nv).copy()
        ni = self.nv if self.motors is not None else 0
        i = np.zeros(ni) if current0 is None else as_vector("current0", current0, ni).copy()
        return PlantState(q, v, i)

    def _check_inside_stops(self, q: np.ndarray) -> None:
        p = self.physics
        if not p.has_stops:
            return
        qs, tol = q[p.stop_q], 1e-9 * (1.0 + np.abs(p.upper - p.lower))
        bad = np.flatnonzero((qs < p.lower - tol) | (qs > p.upper + tol))
        if len(bad):
            names = self.arm.model.names
            joints = {j.idx_q: names[k] for k, j in enumerate(self.arm.model.joints) if k}
            what = "; ".join(
                f"{joints[int(p.stop_q[b])]} = {qs[b]:.6g} not in [{p.lower[b]:.6g}, "
                f"{p.upper[b]:.6g}]"
                for b in bad
            )
            raise ParameterError(
                f"the start configuration is outside the joint position limits ({what}); "
                "start inside them, or build the plant with Plant(..., stops=False)"
            )

    def clip_input(self, u: np.ndarray) -> np.ndarray:
        """The input the plant applies: voltages clipped to ``±max_voltage``, torques as is."""
        if self.motor_arrays is None:
            return np.asarray(u, dtype=float)
        vmax = self.motor_arrays.max_voltage
        return np.minimum(np.maximum(u, -vmax), vmax)

    def joint_torque(self, state: PlantState) -> np.ndarray:
        """Motor torque at the joints ``N Km i - N² Bm q̇`` [N·m] (voltage-driven plants)."""
        if self.motor_arrays is None:
            raise ParameterError(
                "joint_torque() needs a voltage-driven plant; a torque plant's torque is its input"
            )
        m = self.motor_arrays
        return m.torque(state.current, state.v)

    def energy(self, state: PlantState) -> float:
        """Stored energy [J]: ``½ q̇ᵀ (M(q) + N²Jm) q̇`` + potential + magnetic ``½ L i²``."""
        model, data = self.arm.model, self.arm.data
        q, v = self.arm.check_q(state.q), self.arm.check_v(state.v)
        kinetic = 0.5 * float(v @ self.arm.mass_matrix(q) @ v)  # armature included (CRBA)
        if any(j.nv == 0 for j in model.joints[1:]):  # mimic joints: -m g·c (centre of mass)
            com = pin.centerOfMass(model, data, q)
            potential = -float(pin.computeTotalMass(model) * model.gravity.linear @ com)
        else:
            potential = float(pin.computePotentialEnergy(model, data, q))
        magnetic = 0.0
        if self.motor_arrays is not None:
            i = state.current
            magnetic = 0.5 * float(np.dot(self.motor_arrays.inductance * i, i))
        return kinetic + potential + magnetic

    def stepper(self, h: float, substeps: int, integrator: str = "semi-implicit") -> Stepper:
        """A :class:`~taskspace.stepper.Stepper`: ``substeps`` substeps of ``h`` [s]."""
        return Stepper(self.arm.model, self.motor_arrays, h, substeps, integrator, self.physics)

    def step(
        self, state: PlantState, u: ArrayLike, h: float, integrator: str = "semi-implicit"
    ) -> PlantState:
        """Advance ``state`` by one substep ``h`` [s] under the constant input ``u``.

        ``u`` is torques [N·m] or voltages [V] (clipped to ``±max_voltage``). Each call
        seeds the midpoint extrapolation with the acceleration at ``state`` (one extra
        ABA). For whole control periods use :func:`~taskspace.simulate`, which runs the
        same scheme on preallocated buffers.
        """
        h = positive("h", h)
        u = self.clip_input(as_vector("u", u, self.nv))
        stepper = self.stepper(h, 1, integrator)
        stepper.set_state(state)
        stepper.advance(u)
        return stepper.state()


__all__ = ["INTEGRATORS", "Plant", "PlantState"]
