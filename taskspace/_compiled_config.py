"""The configuration the compiled loop is handed: the plant's and the controller's arrays.

:func:`plant_config` reads the plant's stepper (its Pinocchio model with the armature
``N² J_m``, the trapezoidal damping, the stops, the motor's exact-current coefficients
``E = exp(-R h / L)`` and the torque rows) and the state it starts from;
:func:`controller_config` reads the model arm, the PID, the mapping (J⁻¹, J⁺, DLS, Jᵀ,
OSC), the limits' shaper, the null-space posture and the nominal motors of a
:class:`~taskspace.TaskSpaceController`. Both are plain dicts of floats, ints and
contiguous float64 / int32 arrays, the form ``taskspace_loop._loop.run`` takes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ._model_text import model_text
from .controller import TaskSpaceController
from .mappings import DampedLeastSquares, Inverse, OperationalSpace, PseudoInverse, Transpose
from .osc import THRESHOLD as OSC_THRESHOLD
from .plant import Plant
from .stepper import Stepper

if TYPE_CHECKING:
    from .simulate import _Run

MAPPINGS: dict[type, int] = {
    Transpose: 0,
    Inverse: 1,
    PseudoInverse: 2,
    DampedLeastSquares: 3,
    OperationalSpace: 4,
}
"""The mapping classes the compiled loop has, and their code in the extension."""
_DLS_RULES = {None: 0, "manipulability": 1, "sigma": 2}
_ANTI_WINDUP = {"conditional": 0, "back_calculation": 1, "none": 2}


def _vec(value: Any, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (n,)))


def plant_config(run: _Run) -> dict[str, Any]:
    """The stepper's model (armature with ``N² Jm`` and the trapezoidal damping) and arrays."""
    plant, stepper = run.plant, cast(Stepper, run.stepper)
    assert isinstance(plant, Plant)
    nv, phys, m = plant.nv, plant.physics, stepper.m
    q, v, i = (np.array(a, dtype=float) for a in stepper.physical_views())
    cfg: dict[str, Any] = {
        "model": model_text(stepper.model),
        "ee": int(plant.arm.ee_id),
        "h": float(stepper.h),
        "substeps": int(stepper.substeps),
        "damping": _vec(phys.damping, nv),
        "damped": bool(phys.has_damping),
        "motors": m is not None,
        "stops": bool(phys.has_stops),
        "rk4": stepper.integrator == "rk4",
        "limited": bool(stepper._limited),
        "friction": bool(phys.has_friction),
        "lockable": bool(stepper._lockable),
        "neg_friction": -_vec(phys.friction, nv),
        "hf": _vec(stepper.impulses.hf, nv),
        "friction_joints": np.asarray(stepper._friction_joints, dtype=np.int32),
        "stop_q": np.asarray(phys.stop_q, dtype=np.int32),
        "stop_v": np.asarray(phys.stop_v, dtype=np.int32),
        "lower": _vec(phys.lower, len(phys.stop_q)),
        "upper": _vec(phys.upper, len(phys.stop_q)),
        "q0": q,
        "v0": v,
        "i0": i,
    }
    if m is not None:
        assert stepper._coef is not None
        E, _, tau_i, tau_v, tau_u = stepper._coef
        cfg.update(
            E=E,
            gi_v=-(1.0 - E) * m.back_emf_gain / m.resistance,
            gi_u=(1.0 - E) / m.resistance,
            tau_i=tau_i,
            tau_v=tau_v,
            tau_u=tau_u,
            inductance=m.inductance,
            **_motor_numbers(m),
        )
    return cfg


def _motor_numbers(motors: Any) -> dict[str, Any]:
    """The per-joint motor constants both sides pass (the plant's true, the controller's
    nominal motors): R [Ω], k_t [N·m/A], k_b [V·s/rad], reflected friction [N·m·s/rad],
    voltage and current limits [V], [A]."""
    return {
        "resistance": motors.resistance,
        "torque_gain": motors.torque_gain,
        "back_emf_gain": motors.back_emf_gain,
        "reflected_friction": motors.reflected_friction,
        "max_voltage": motors.max_voltage,
        "max_current": motors.max_current,
    }


def _posture_config(ctrl: TaskSpaceController) -> dict[str, Any] | None:
    """The null-space posture (:class:`~taskspace.Posture`, bound to ``ctrl.arm``), or None."""
    posture, nv = ctrl.nullspace, ctrl.arm.nv
    if posture is None:
        return None
    return {
        "dynamic": ctrl._null_kind == "dynamic",
        "q_ref": np.array(posture.q_ref, dtype=float),
        "kp": _vec(posture.kp, nv),
        "kd": _vec(posture.kd, nv),
        "threshold": float(OSC_THRESHOLD),
    }


def controller_config(ctrl: TaskSpaceController) -> dict[str, Any]:
    """The model arm, PID, mapping, law, limits and nominal motors of ``ctrl``."""
    arm, pid, mapping = ctrl.arm, ctrl.pid, ctrl.mapping
    m, nv = arm.task_dim, arm.nv
    limit = pid.integral_limit
    cfg: dict[str, Any] = {
        "model": model_text(arm.model),
        "ee": int(arm.ee_id),
        "rows": np.asarray(arm.task_rows, dtype=np.int32),
        "kp": _vec(pid.kp, m),
        "ki": _vec(pid.ki, m),
        "kd": _vec(pid.kd, m),
        "has_integral_limit": limit is not None,
        "integral_limit": _vec(0.0 if limit is None else limit, m),
        "anti_windup": _ANTI_WINDUP[pid.anti_windup],
        "tracking_time": float(pid.tracking_time),
        "mapping": MAPPINGS[type(mapping)],
        "max_condition": float(getattr(mapping, "max_condition", 1e6)),
        "rcond": float(getattr(mapping, "rcond", 1e-6)),
        "damping": float(getattr(mapping, "damping", 0.01)),
        "dls_rule": _DLS_RULES[getattr(mapping, "adaptive", None)],
        "dls_threshold": float(getattr(mapping, "threshold", None) or 0.0),
        "osc": isinstance(mapping, OperationalSpace),
        "osc_threshold": float(getattr(mapping, "threshold", 0.0) or 0.0),
        "osc_coriolis": bool(getattr(mapping, "coriolis", False)),
        "gravity": bool(ctrl.gravity),
        "joint_damping": _vec(ctrl.joint_damping, nv),
        "damped": bool(ctrl._damped),
        "shaper": ctrl._shaper is not None,
        "voltage": ctrl._motor_arrays is not None,
        "posture": _posture_config(ctrl),
    }
    shaper = ctrl._shaper
    if shaper is not None:
        cfg.update(
            shaper_on=bool(shaper._on),
            eff_on=bool(shaper._eff_on),
            redundant=bool(shaper.redundant),
            effort=_vec(shaper._eff, nv),
            velocity=_vec(shaper._vel, nv),
            lo_all=_vec(shaper._lo_all, nv),
            hi_all=_vec(shaper._hi_all, nv),
            lo_in=_vec(shaper._lo_in, len(shaper._pos_q)),
            hi_in=_vec(shaper._hi_in, len(shaper._pos_q)),
            q_all=np.asarray(shaper._q_all, dtype=np.int32),
            pos_q=np.asarray(shaper._pos_q, dtype=np.int32),
            pos_v=np.asarray(shaper._pos_v, dtype=np.int32),
            zone=_vec(shaper._zone, len(shaper._pos_q)),
            lo=_vec(shaper._lo, len(shaper._pos_q)),
            hi=_vec(shaper._hi, len(shaper._pos_q)),
        )
    motors = ctrl._motor_arrays
    if motors is not None:
        cfg.update(current_limited=bool(ctrl._current_limited), **_motor_numbers(motors))
    return cfg


__all__ = ["MAPPINGS", "controller_config", "plant_config"]
