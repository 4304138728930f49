"""Task-space PID controller mapped into joint space (section 4, Fig. 2-4).

The control law, eq. after (22), with an optional joint damping term:

.. math::

    \\tau = T(J)\\,\\mathrm{PID}(e) + g_{model}(q) - D \\dot q,
    \\qquad e = x_d \\ominus x, \\quad \\dot e = \\dot x_d - J \\dot q

where ``J`` and ``g`` come from the *model* arm (which may differ from the true arm)
and ``T(J)`` is the mapping (:mod:`taskspace.mappings`).

How the mapping's output becomes a joint torque
-----------------------------------------------
The paper calls ``u`` "the control law in joint space": a position vector after J⁻¹
(eq. (17)-(18)), a torque vector after Jᵀ (eq. (20)-(22)); the motor inputs "are then
calculated based on (18) [(22)] and motors dynamics", without saying how. We apply ``u``
as the joint torque command [N·m] for every mapping and turn it into voltages with the
nominal motor model (below); :mod:`taskspace.studies.paper` also runs the literal
reading "voltage = u". The *gains* carry the units:

* ``"transpose"`` (Jᵀ, eq. (21)-(22)): ``v = PID(e)`` is a task force [N] (N·m for
  angular rows); ``kp`` [N/m], ``ki`` [N/(m·s)], ``kd`` [N·s/m]. ``τ = Jᵀ v`` is
  its work-conjugate torque.
* ``"inverse"``, ``"pinv"``, ``"dls"`` (eq. (16)-(18)): ``u = J⁻¹ v`` is the joint-space
  image of ``v``. Because ``J⁻¹ e ≈ δq`` (eq. (15)), with scalar gains the law is a
  joint-space PID on the joint error δq: ``kp`` [N·m/rad], ``ki`` [N·m/(rad·s)], ``kd``
  [N·m·s/rad].

So the paper's K sets (KP 2000, KI 10000, KD 100) mean 2000 N/m with Jᵀ but 2000 N·m/rad
with J⁻¹; :func:`taskspace.gains.suggest` derives matching gains for either.

Measurements
------------
The measured task position ``x`` is the plant's ``meas.x`` (the camera of section 3), so
with link errors in the true arm the loop still drives the *true* end effector to the
target; if it is missing (NaN, a dropout) the model's forward kinematics of ``q`` is used
for that step. The error rate is ``ė = ẋ_d − J(q) q̇`` with the model Jacobian and the
encoder velocity (no differentiation of the camera signal). For orientation rows the
error is ``log₃(R_d Rᵀ)`` (:meth:`~taskspace.Arm.task_difference`) and ``ẋ_d`` is read as
the desired angular velocity ω_d [rad/s] in the world frame (zero for a fixed target).

Motors and anti-windup
----------------------
With a voltage-driven plant the torque becomes motor voltages through the nominal motor
models; a clipped voltage or current marks the step ``saturated`` for the PID's
anti-windup, and back-calculation also gets the undelivered task command ``Δv = v_sat − v``
(``J Δτ`` after J⁻¹, J⁺ or DLS; ``(Jᵀ)⁺ Δτ`` after Jᵀ). The equations are in
:mod:`taskspace._controller_drive`.

Joint limits
------------
With ``limits=True`` (default) the torque respects the *model* arm's URDF limits
(:mod:`taskspace.limits`): a repulsive term near the position limits through the task's
null space on a redundant arm; a brake for every arm that clamps each joint's
acceleration (model forward dynamics, then inverse dynamics) so its speed stays within
the URDF velocity and shrinks to zero at a position limit (the joints that would be too
fast are braked; the task command is not rescaled); and saturation at ``effort``.
A torque clipped at ``effort`` is handed to the PID's anti-windup exactly as a clipped
voltage is (``Δτ = τ_sat − τ``, mapped back into task space for back-calculation). The
per-step activity is kept for ``Result.limit_activity`` (:meth:`limit_activity`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._controller_drive import Drive, choose_drive
from ._controller_sense import Sensing
from ._controller_setup import check_task, jacobian_measures, make_shaper
from ._controller_setup import joint_damping as _joint_damping
from .arm import Arm
from .controller_base import Controller, Measurement
from .errors import DimensionError, ParameterError
from .limits import JointLimits, LimitShaper
from .mappings import Mapping, OperationalSpace, make_mapping
from .motor import DCMotor, MotorArrays, stack_motors
from .nullspace import Posture
from .osc import TaskDynamics, osc_torque, task_dynamics
from .pid import PID

if TYPE_CHECKING:
    from .plants import PlantProtocol
    from .trajectories import Reference


class TaskSpaceController(Sensing, Drive, Controller):
    """PID in task space → J⁻¹ / J⁺ / DLS / Jᵀ → + g(q) → joint torques or motor voltages.

    Parameters
    ----------
    arm :
        The *model* arm the controller believes in (Jacobian, FK, gravity).
    pid :
        The task-space PID (:class:`~taskspace.PID`); its gains' units depend on the
        mapping (module docstring). The controller keeps a copy (:meth:`PID.copy`), so
        one PID can configure several controllers; the copy is :attr:`pid`.
    mapping :
        ``"transpose"`` (default), ``"inverse"``, ``"pinv"``, ``"dls"`` or a
        :class:`~taskspace.mappings.Mapping`.
    gravity :
        Add the model's gravity torque g(q) (Fig. 4). ``False`` for the plain loops of
        Fig. 2 / 3.
    joint_damping :
        ``D`` [N·m·s/rad], scalar or per joint: ``−D q̇`` damps a redundant arm's
        self-motion (which the task PID cannot see). With ``mapping="osc"`` it is
        projected into the dynamically consistent null space (``(I − Jᵀ J̄ᵀ) D q̇``),
        so it does not disturb the linearised task.
    motors :
        Nominal motor models for the torque → voltage conversion; ``None`` uses the
        plant's motors (exact) when the plant is voltage-driven.
    nullspace :
        A :class:`~taskspace.Posture`: joint-space PD toward a preferred configuration,
        projected into the task's null space (:mod:`taskspace.nullspace`), for redundant
        arms. With ``mapping="osc"`` (:mod:`taskspace.osc`) the PID output is a task
        acceleration and ``τ = Jᵀ Λ (ẍ_d + PID(e) − J̇ q̇) + C q̇ + g``.
    limits :
        ``True`` (default): respect the model arm's URDF effort, velocity and position
        limits (module docstring, :mod:`taskspace.limits`); a
        :class:`~taskspace.limits.JointLimits` for other limits; ``False`` for none.

    Attributes
    ----------
    output :
        ``"torque"`` [N·m] or ``"voltage"`` [V], decided in :meth:`reset`.
    last_info :
        After each step: ``det_j`` (det J for a square J, NaN otherwise),
        ``manipulability`` (sqrt(det(J Jᵀ))), ``saturated`` (any voltage clipped),
        ``saturation_ratio`` (delivered / commanded, ≤ 1), ``torque`` (commanded τ),
        ``task_deficit`` (``v_sat − v`` for back-calculation anti-windup, else ``None``),
        ``limit_codes`` (per joint, bits of :mod:`taskspace.limits`; zeros without limits).
    """

    def __init__(
        self,
        arm: Arm,
        pid: PID,
        mapping: str | Mapping = "transpose",
        gravity: bool = True,
        joint_damping: float | Sequence[float] | NDArray[np.float64] = 0.0,
        motors: Sequence[DCMotor] | None = None,
        nullspace: Posture | None = None,
        limits: bool | JointLimits = True,
    ) -> None:
        if not isinstance(pid, PID):
            raise ParameterError(f"pid must be a taskspace.PID, got {type(pid).__name__}")
        self.arm = arm
        self.pid = pid.copy()  # the controller's own state; the caller's PID is left alone
        self.mapping = make_mapping(mapping)
        check_task(arm, self.mapping)
        self.gravity = bool(gravity)
        self.limits = limits if isinstance(limits, JointLimits) else bool(limits)
        self._shaper = make_shaper(arm, self.limits)
        self.joint_damping = _joint_damping(joint_damping, arm.nv)
        self._damped = bool(np.any(np.asarray(self.joint_damping) > 0))
        self.motors = None if motors is None else list(motors)
        self._osc = isinstance(self.mapping, OperationalSpace)
        if nullspace is not None and not isinstance(nullspace, Posture):
            raise ParameterError(f"nullspace must be a taskspace.Posture, got {nullspace!r:.80}")
        self.nullspace = nullspace
        self._null_kind = "" if nullspace is None else nullspace.bind(arm, self.mapping.inverts)
        self._dyn: TaskDynamics | None = None
        self._nominal: MotorArrays | None = None if motors is None else stack_motors(motors, arm.nv)
        self._motor_arrays: MotorArrays | None = None
        self.output = "torque"
        self._extra_info: dict[str, Any] = {}
        self._tau = np.zeros(arm.nv)
        self._current_limited = False
        self._clear()
        self._pose = arm.rows.has_angular
        self._Jv = np.zeros(arm.task_dim)
        self._x_shape = (arm.task_dim,)
        self._q_shape, self._v_shape = (arm.nq,), (arm.nv,)
        self._rows = arm.jacobian_index
        self.pid.reset(arm.task_dim)

    def _clear(self) -> None:
        """The per-run state: anti-windup signals, last J, limit events."""
        self._saturated = False
        self._ratio = 1.0
        self._deficit: NDArray[np.float64] | None = None
        self._back_calculation = self.pid.anti_windup == "back_calculation"
        self._J: NDArray[np.float64] | None = None
        self._events: list[tuple[int, NDArray[np.int8]]] = []
        self._k = 0
        self._effort_ratio = 1.0
        self._d_tau: NDArray[np.float64] | None = None
        self._shared = None  # the loop's measurement pass, while simulate shares it
        self._motor_rows = None  # the nominal motors' voltage law on floats (Drive._voltage)

    def __repr__(self) -> str:
        return (
            f"TaskSpaceController({self.arm.name!r}, {self.pid!r}, mapping={self.mapping!r}, "
            f"gravity={self.gravity}, limits={self.limits is not False})"
        )

    def set_arm(self, arm: Arm) -> None:
        """Swap the model arm, e.g. mid-run for an improving identified model.

        From the next step on, J(q), the model forward kinematics and g(q) come from
        ``arm``; the PID state (integral, anti-windup) and the motor models are kept.
        This is the hook for on-line identification (paper section 3): feed
        :class:`~taskspace.identify.OnlineLinkLengths` inside the loop and hand its
        ``arm()`` to the controller every few periods.

        Raises
        ------
        DimensionError
            If ``arm`` differs in its joints (nq, nv) or task rows: only its
            parameters (link placements, inertias) may change.
        """
        old = self.arm
        if (arm.nq, arm.nv) != (old.nq, old.nv) or arm.rows != old.rows:
            raise DimensionError(
                f"set_arm needs an arm with the same joints and task as {old.name!r} "
                f"(nq = {old.nq}, nv = {old.nv}, task rows {old.task_rows.tolist()}), got "
                f"{arm.name!r} (nq = {arm.nq}, nv = {arm.nv}, task rows {arm.task_rows.tolist()}); "
                f"build a new TaskSpaceController for a different arm or task"
            )
        self.arm = arm
        self._shaper = make_shaper(arm, self.limits)

    def reset(
        self,
        plant: PlantProtocol | None = None,
        *,
        output: str | None = None,
        motors: Sequence[DCMotor] | None = None,
    ) -> None:
        """Prepare a run: output kind, motor models, PID state (integral cleared).

        The stable entry point of a loop of your own (a real robot) needs no plant::

            ctrl.reset(output="torque")                  # u = step(...) in N·m
            ctrl.reset(output="voltage", motors=motors)  # u in V through these motor models

        Parameters
        ----------
        plant :
            What :func:`~taskspace.simulate` passes: anything with a ``motors`` attribute
            (``None`` for an ideal torque drive). Optional.
        output :
            ``"torque"`` or ``"voltage"``; default: ``"voltage"`` if the plant has motors,
            else ``"torque"``.
        motors :
            Motor models for ``output="voltage"`` (one :class:`~taskspace.DCMotor` per
            joint); default: the constructor's ``motors``, else the plant's.

        Raises
        ------
        ParameterError
            For an unknown ``output``, ``output="voltage"`` with no motor models,
            ``motors`` with ``output="torque"``, or an ``output`` the plant cannot take.
        """
        self.output, self._motor_arrays = choose_drive(
            plant, output, motors, self._nominal, self.arm.nv
        )
        self._current_limited = bool(
            self._motor_arrays is not None and np.isfinite(self._motor_arrays.max_current).any()
        )
        self.pid.reset(self.arm.task_dim)
        self._clear()

    def joint_torque(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        x: NDArray[np.float64] | None,
        ref: Reference,
        dt: float,
    ) -> NDArray[np.float64]:
        """The commanded joint torque τ [N·m] (law in the module docstring).

        ``x`` is the measured task position, or ``None`` to use the model FK. A camera
        dropout is signalled by NaN in ``x`` (any non-finite component counts as a
        dropout); the model FK of ``q`` is then used. ``q`` and ``v`` must be finite
        (:meth:`~taskspace.Arm.check_q`: a cheap test for float64 arrays of the right
        shape, a full check and conversion otherwise).
        """
        q, v, x, J = self._kinematics(q, v, x)
        f = self._task_command(ref, x, J, v, dt)
        g = None
        if self._osc:  # f is a task acceleration: τ = Jᵀ Λ (ẍ_d + f − J̇q̇) + C q̇
            assert isinstance(self.mapping, OperationalSpace)
            tau, self._dyn, g = osc_torque(self.mapping, self.arm, q, v, J, f + ref.xdd)
        else:
            tau = self.mapping.task_to_joint(J, f)
        if self.nullspace is not None:
            if self._null_kind == "dynamic" and not self._osc:
                self._dyn = task_dynamics(self.arm, q, J)
            tau += self.nullspace.torque(self.arm, q, v, J, self._dyn, self._null_kind)
        bias = self._add_bias(tau, q, v, J, g)
        self._J = J
        if self._shaper is not None:
            tau = self._limited(self._shaper, q, v, tau, bias, J, dt)
        self._tau = tau
        return tau

    def _add_bias(
        self,
        tau: NDArray[np.float64],
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        J: NDArray[np.float64],
        g: NDArray[np.float64] | None,
    ) -> NDArray[np.float64] | float:
        """``τ += g(q) − D q̇`` in place; returns that bias (what the effort clip keeps).

        ``g`` is g(q) when the OSC's Coriolis term already computed it. With the OSC the
        damping acts on the self-motion only (``(I − Jᵀ J̄ᵀ) D q̇``: no task acceleration).
        """
        bias: NDArray[np.float64] | float = 0.0
        limited = self._shaper is not None
        if self.gravity:
            if g is None:
                g = pin.computeGeneralizedGravity(self.arm.model, self.arm.data, q)
            tau += g
            if limited:
                bias = g  # Pinocchio returns a new array: nothing else writes into it
        if self._damped:
            damping = self.joint_damping * v
            if self._osc and self._dyn is not None:
                damping -= np.dot(self._dyn.Lam @ (damping @ self._dyn.MinvJt), J)
            tau -= damping
            if limited:
                bias = bias - damping
        return bias

    def _limited(
        self,
        shaper: LimitShaper,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        bias: NDArray[np.float64] | float,
        J: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """Limits (:class:`~taskspace.limits.LimitShaper`); records the effort clip."""
        tau = shaper.shape(q, v, tau, J, dt)
        wanted = tau.copy()
        tau, self._effort_ratio = shaper.clip(tau, bias)
        self._d_tau = tau - wanted if self._effort_ratio < 1.0 else None
        return tau

    @property
    def last_info(self) -> dict[str, Any]:
        """Diagnostics of the last step, computed on access (nothing in the hot path)."""
        J = self._J
        if J is None:
            return dict(self._extra_info)
        det, w = jacobian_measures(J)
        return {
            "det_j": det,
            "manipulability": w,
            "saturated": self._saturated,
            "saturation_ratio": self._ratio,
            "task_deficit": None if self._deficit is None else self._deficit.copy(),
            "torque": self._tau.copy(),
            "limit_codes": (
                np.zeros(self.arm.nv, np.int8)
                if self._shaper is None
                else self._shaper.codes.copy()
            ),
            **self._extra_info,
        }

    @last_info.setter
    def last_info(self, value: dict[str, Any]) -> None:
        """Extra entries (e.g. set by a subclass) merged into the computed diagnostics."""
        self._extra_info = dict(value)

    def step(self, meas: Measurement, ref: Reference, dt: float) -> NDArray[np.float64]:
        """One control period: joint torques [N·m] or motor voltages [V], shape (nv,)."""
        tau = self.joint_torque(meas.q, meas.v, meas.x, ref, dt)
        shaper = self._shaper
        if shaper is not None and shaper.acted:
            self._events.append((self._k, shaper.codes.copy()))
        self._k += 1
        motors = self._motor_arrays
        if motors is None:
            if shaper is not None:
                self._effort_saturation()
            return tau
        return self._voltage(tau, meas.v, motors)

    def limit_activity(self, n: int) -> np.ndarray:
        """Per-step limit codes (n, nv) of the last run (bits of :mod:`taskspace.limits`).

        Row k is control step k since :meth:`reset` (0 where no limit acted); steps
        beyond the run are 0.
        """
        out = np.zeros((n, self.arm.nv))
        for k, codes in self._events:
            if k < n:
                out[k] = codes
        return out


__all__ = ["TaskSpaceController"]
