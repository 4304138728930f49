"""Permanent-magnet DC motor with a gearbox, one per joint (paper sections 1 and 6).

Each joint is driven through a gear of ratio ``N`` (motor angle per joint angle,
``N >= 1``; a reduction ratio written ``r < 1`` is ``1/N``). With armature current ``i`` and
terminal voltage ``v``, the motor obeys

.. math::

    L \\frac{di}{dt} + R i + K_b N \\dot q = v

and delivers at the joint the torque

.. math::

    \\tau = N K_m i - N^2 J_m \\ddot q - N^2 B_m \\dot q .

The reflected rotor inertia ``N² Jm`` is folded into the arm's joint-space mass
matrix by :class:`~taskspace.Plant` (Pinocchio's ``model.armature``), so the
coupling with the arm dynamics is exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._validation import positive
from .errors import DimensionError, ParameterError


@dataclass(frozen=True)
class DCMotor:
    """A geared permanent-magnet DC motor.

    Parameters
    ----------
    resistance :
        Armature resistance ``R`` [Ω], > 0.
    inductance :
        Armature inductance ``L`` [H], > 0. The electrical time constant is ``L/R``.
    torque_constant :
        Torque constant ``Km`` [N·m/A], > 0 (motor side).
    back_emf_constant :
        Back-EMF constant ``Kb`` [V·s/rad], > 0 (motor side; equals ``Km`` in SI units
        for an ideal motor).
    rotor_inertia :
        Rotor (plus gear input) inertia ``Jm`` [kg·m²], >= 0, motor side.
    viscous_friction :
        Viscous friction ``Bm`` [N·m·s/rad], >= 0, motor side.
    gear_ratio :
        ``N`` [-], motor angle per joint angle, >= 1.
    max_voltage :
        Amplifier saturation [V], > 0: the terminal voltage is clipped to ``±max_voltage``.
    max_current :
        Optional current limit [A], > 0; ``None`` for none. The plant clips the armature
        current (as a current-limited amplifier would).
    """

    resistance: float
    inductance: float
    torque_constant: float
    back_emf_constant: float
    rotor_inertia: float
    viscous_friction: float
    gear_ratio: float
    max_voltage: float
    max_current: float | None = None

    def __post_init__(self) -> None:
        for name in ("resistance", "inductance", "torque_constant", "back_emf_constant"):
            object.__setattr__(self, name, positive(f"DCMotor.{name}", getattr(self, name)))
        for name in ("rotor_inertia", "viscous_friction"):
            value = positive(f"DCMotor.{name}", getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)
        n = positive("DCMotor.gear_ratio", self.gear_ratio)
        if n < 1.0:
            raise ParameterError(
                f"DCMotor.gear_ratio must be >= 1 (motor angle per joint angle), got {n!r}; "
                f"for a reduction ratio r < 1 pass gear_ratio=1/r = {1.0 / n:g}"
            )
        object.__setattr__(self, "gear_ratio", n)
        object.__setattr__(self, "max_voltage", positive("DCMotor.max_voltage", self.max_voltage))
        if self.max_current is not None:
            object.__setattr__(
                self, "max_current", positive("DCMotor.max_current", self.max_current)
            )

    @classmethod
    def paper_default(cls) -> DCMotor:
        """Motor used for both joints of the paper's two-link arm.

        The paper gives no motor data, so this is a PUMA-560-class joint motor (the
        arm and motors of Corke & Armstrong-Hélouvry, "A search for consensus among
        model parameters reported for the PUMA 560 robot", ICRA 1994, as used in
        Corke's Robotics Toolbox ``mdl_puma560``):

        ============================  ===============  ===========================================
        parameter                     value            source / reasoning
        ============================  ===============  ===========================================
        resistance ``R``              2.1 Ω            PUMA joints 1-3 armature resistance class
        inductance ``L``              4.0 mH           gives ``L/R`` ≈ 1.9 ms, the "few ms" of
                                                       such motors (not in the consensus paper)
        torque constant ``Km``        0.26 N·m/A       consensus value, joints 1-3
        back-EMF ``Kb``               0.26 V·s/rad     = ``Km`` (SI units, ideal PMDC motor)
        rotor inertia ``Jm``          2.0e-4 kg·m²     ``Jm`` = 200e-6 of ``mdl_puma560``
        viscous friction ``Bm``       1.48e-3 N·m·s    joint 1 motor-side viscous friction
        gear ratio ``N``              62.61            joint 1 gear ratio 62.6111
        max voltage                   40 V             amplifier rail of the PUMA motors' class
        ============================  ===============  ===========================================

        With the paper's arm as printed (m₁ = 2 kg, m₂ = 1 kg, l₁ = 1 m, l₂ = 5 m) the worst
        gravity torque at joint 1 is about 44 N·m, i.e. 2.7 A and 5.7 V at rest (22 N·m,
        1.4 A and 2.9 V with l₂ = 0.5 m), and the 40 V rail allows joint speeds up to
        about 2.4 rad/s.
        """
        return cls(
            resistance=2.1,
            inductance=4.0e-3,
            torque_constant=0.26,
            back_emf_constant=0.26,
            rotor_inertia=2.0e-4,
            viscous_friction=1.48e-3,
            gear_ratio=62.61,
            max_voltage=40.0,
        )

    @property
    def electrical_time_constant(self) -> float:
        """``L / R`` [s]."""
        return self.inductance / self.resistance

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia seen at the joint, ``N² Jm`` [kg·m²]."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def reflected_friction(self) -> float:
        """Viscous friction seen at the joint, ``N² Bm`` [N·m·s/rad]."""
        return self.gear_ratio**2 * self.viscous_friction

    def current_for_torque(self, torque: float, joint_velocity: float = 0.0) -> float:
        """Steady armature current [A] that produces joint torque ``torque`` [N·m].

        ``i* = (τ + N² Bm q̇) / (N Km)`` (the rotor-inertia term is left to the arm's
        armature).
        """
        return float(self._arrays().current_for_torque(_one(torque), _one(joint_velocity))[0])

    def voltage_for_torque(self, torque: float, joint_velocity: float = 0.0) -> float:
        """Steady terminal voltage [V] for joint torque ``torque`` at joint speed ``q̇``.

        ``v = R i* + Kb N q̇`` with ``i*`` from :meth:`current_for_torque`; not clipped.
        """
        return float(self._arrays().voltage_for_torque(_one(torque), _one(joint_velocity))[0])

    def _arrays(self) -> MotorArrays:
        """This motor as one-joint :class:`MotorArrays` (where the equations live)."""
        return stack_motors([self], 1)

    def no_load_speed(self, voltage: float) -> float:
        """Steady joint speed [rad/s] at constant ``voltage`` [V] with no load.

        ``q̇ = v / (Kb N + R N Bm / Km)``; ``v / (Kb N)`` without friction.
        """
        n = self.gear_ratio
        return voltage / (
            self.back_emf_constant * n
            + self.resistance * n * self.viscous_friction / self.torque_constant
        )

    def __str__(self) -> str:
        return (
            f"DCMotor(R={self.resistance:g} Ω, L={self.inductance:g} H, "
            f"Km={self.torque_constant:g}, Kb={self.back_emf_constant:g}, "
            f"Jm={self.rotor_inertia:g}, Bm={self.viscous_friction:g}, "
            f"N={self.gear_ratio:g}, ±{self.max_voltage:g} V)"
        )


def _one(value: float) -> np.ndarray:
    return np.array([value], dtype=float)


class MotorArrays(NamedTuple):
    """Per-joint motor parameters stacked into ``(nv,)`` arrays (joint side).

    Built by :func:`stack_motors`; used by the plant's integrator and by controllers that
    convert joint torques into voltages.
    """

    resistance: np.ndarray  #: R [Ω]
    inductance: np.ndarray  #: L [H]
    torque_gain: np.ndarray  #: N Km [N·m/A]
    back_emf_gain: np.ndarray  #: Kb N [V·s/rad]
    reflected_inertia: np.ndarray  #: N² Jm [kg·m²]
    reflected_friction: np.ndarray  #: N² Bm [N·m·s/rad]
    max_voltage: np.ndarray  #: [V]
    max_current: np.ndarray  #: [A], +inf where unlimited

    # The motor equations at the joints, each written once (controller, plant, simulate).
    def torque(self, current: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
        """Joint torque of the motors ``τ = N Km i - N² Bm q̇`` [N·m]."""
        return self.torque_gain * current - self.reflected_friction * joint_velocity

    def current_for_torque(self, torque: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
        """Steady armature currents ``i* = (τ + N² Bm q̇) / (N Km)`` [A] for torques ``τ``."""
        return (torque + self.reflected_friction * joint_velocity) / self.torque_gain

    def voltage_for_current(self, current: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
        """Steady terminal voltages ``v = R i + Kb N q̇`` [V] (``di/dt = 0``), not clipped."""
        return self.resistance * current + self.back_emf_gain * joint_velocity

    def voltage_for_torque(self, torque: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
        """Steady voltages ``v = R (τ + N² Bm q̇)/(N Km) + Kb N q̇`` [V], not clipped."""
        current = self.current_for_torque(torque, joint_velocity)
        return self.voltage_for_current(current, joint_velocity)

    def torque_for_voltage(self, voltage: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
        """Steady joint torques ``τ = N Km (v - Kb N q̇)/R - N² Bm q̇`` [N·m] at voltages ``v``."""
        current = (voltage - self.back_emf_gain * joint_velocity) / self.resistance
        return self.torque(current, joint_velocity)

    def di_dt(
        self, voltage: np.ndarray, current: np.ndarray, joint_velocity: np.ndarray
    ) -> np.ndarray:
        """Armature circuit ``di/dt = (v - R i - Kb N q̇) / L`` [A/s]."""
        return (
            voltage - self.resistance * current - self.back_emf_gain * joint_velocity
        ) / self.inductance


def stack_motors(motors: Sequence[DCMotor], nv: int) -> MotorArrays:
    """Stack one :class:`DCMotor` per joint into :class:`MotorArrays`.

    Raises
    ------
    DimensionError
        If there are not exactly ``nv`` motors.
    ParameterError
        If an entry is not a :class:`DCMotor`.
    """
    motors = list(motors)
    if len(motors) != nv:
        raise DimensionError(
            f"the arm has {nv} actuated joints (nv) but {len(motors)} motors were given; "
            f"pass one DCMotor per joint, e.g. motors=[ts.DCMotor.paper_default()] * {nv}"
        )
    for k, m in enumerate(motors):
        if not isinstance(m, DCMotor):
            raise ParameterError(f"motors[{k}] must be a DCMotor, got {type(m).__name__}")

    def col(f: str) -> np.ndarray:
        return np.array([float(getattr(m, f)) for m in motors])

    n = col("gear_ratio")
    imax = np.array([math.inf if m.max_current is None else m.max_current for m in motors])
    return MotorArrays(
        resistance=col("resistance"),
        inductance=col("inductance"),
        torque_gain=n * col("torque_constant"),
        back_emf_gain=n * col("back_emf_constant"),
        reflected_inertia=n * n * col("rotor_inertia"),
        reflected_friction=n * n * col("viscous_friction"),
        max_voltage=col("max_voltage"),
        max_current=imax,
    )


__all__ = ["DCMotor", "MotorArrays", "stack_motors"]
