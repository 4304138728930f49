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
With a voltage-driven plant the torque is turned into motor voltages through the
*nominal* motor models (steady state, inductance and rotor inertia left out)::

    i* = (τ + N² B_m q̇) / (N K_m),     u = R i* + K_b N q̇,     |u| ≤ max_voltage

(``i*`` is also clipped to ``max_current`` when one is set). When a voltage or current
is clipped, the step is marked ``saturated`` with ``ratio`` = smallest delivered/commanded
fraction, and that is handed to the PID's anti-windup at the next step. For the PID's
``"back_calculation"`` the controller also hands over the undelivered task command
``Δv = v_sat − v``: the torque the clipped voltages deliver through the nominal motor
model, minus the commanded torque, mapped back into task space (``J Δτ`` after J⁻¹, J⁺
or DLS; ``(Jᵀ)⁺ Δτ`` after Jᵀ).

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

import warnings
from collections.abc import Sequence
from math import isfinite as _isfinite
from typing import Any

import numpy as np
import pinocchio as pin

from ._validation import as_measurement, float_array
from .arm import Arm
from .controller_base import Controller, Measurement
from .errors import (
    ControlWarning,
    DimensionError,
    MappingError,
    NonFiniteError,
    ParameterError,
)
from .limits import JointLimits, LimitShaper
from .mappings import Inverse, Mapping, OperationalSpace, make_mapping
from .motor import DCMotor, MotorArrays, stack_motors
from .nullspace import Posture
from .osc import TaskDynamics, osc_torque, task_dynamics
from .pid import PID

_LWA = pin.LOCAL_WORLD_ALIGNED
_F64 = np.dtype(np.float64)


def _underactuated_message(arm: Arm) -> str:
    """Why a task with more rows m than joints n cannot be tracked: rank J ≤ n < m."""
    m, n = arm.task_dim, arm.nv
    example = {1: "", 2: ", e.g. task='xy'"}.get(n, ", e.g. task='position'")
    return (
        f"{arm.name}: task {arm.task!r} has {m} rows but the arm has {n} joints: J is {m}×{n}, "
        f"at most {n} task directions can be controlled; the rest of the error stays (use a "
        f"task with ≤ {n} rows{example})"
    )


def _joint_damping(value: float | Sequence[float] | np.ndarray, nv: int) -> np.ndarray | float:
    try:
        arr = float_array("joint_damping", value, f"a number or shape ({nv},) [N·m·s/rad]")
    except (DimensionError, NonFiniteError) as err:  # strings, bools, masked, complex, 10**400
        raise ParameterError(str(err)) from err
    if arr.ndim == 0:
        d = float(arr)
        if not np.isfinite(d) or d < 0:
            raise ParameterError(f"joint_damping must be finite and >= 0 N·m·s/rad, got {value!r}")
        return d
    if arr.shape != (nv,):
        raise DimensionError(f"joint_damping must be a scalar or shape ({nv},), got {arr.shape}")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"joint_damping must be finite and >= 0 N·m·s/rad, got {value!r}")
    return arr


def _shaper(arm: Arm, limits: bool | JointLimits) -> LimitShaper | None:
    if limits is False:
        return None
    return LimitShaper(arm, None if limits is True else limits)


class TaskSpaceController(Controller):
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
        joint_damping: float | Sequence[float] | np.ndarray = 0.0,
        motors: Sequence[DCMotor] | None = None,
        nullspace: Posture | None = None,
        limits: bool | JointLimits = True,
    ) -> None:
        if not isinstance(pid, PID):
            raise ParameterError(f"pid must be a taskspace.PID, got {type(pid).__name__}")
        self.arm = arm
        self.pid = pid.copy()  # the controller's own state; the caller's PID is left alone
        self.mapping = make_mapping(mapping)
        if isinstance(self.mapping, Inverse) and arm.task_dim != arm.nv:
            raise MappingError(
                f"mapping 'inverse' needs a square Jacobian, but {arm.name!r} with task "
                f"{arm.task!r} has a {arm.task_dim}x{arm.nv} J; use mapping='pinv', 'dls' or "
                f"'transpose', or a task with {arm.nv} rows"
            )
        if arm.task_dim > arm.nv:
            warnings.warn(_underactuated_message(arm), ControlWarning, stacklevel=2)
        self.gravity = bool(gravity)
        self.limits = limits if isinstance(limits, JointLimits) else bool(limits)
        self._shaper = _shaper(arm, self.limits)
        self._events: list[tuple[int, np.ndarray]] = []
        self._k = 0
        self._effort_ratio = 1.0
        self._d_tau: np.ndarray | None = None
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
        self._J: np.ndarray | None = None
        self._extra_info: dict[str, Any] = {}
        self._tau = np.zeros(arm.nv)
        self._saturated = False
        self._current_limited = False
        self._ratio = 1.0
        self._deficit: np.ndarray | None = None
        self._back_calculation = pid.anti_windup == "back_calculation"
        self._pose = arm.rows.has_angular
        self._Jv = np.zeros(arm.task_dim)
        self._x_shape = (arm.task_dim,)
        self._q_shape, self._v_shape = (arm.nq,), (arm.nv,)
        self._rows = arm.rows.index
        self.pid.reset(arm.task_dim)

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
        self._shaper = _shaper(arm, self.limits)

    def reset(
        self,
        plant: Any = None,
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
        plant_motors = getattr(plant, "motors", None)
        if output is None:
            output = "voltage" if (plant_motors is not None or motors is not None) else "torque"
        if output not in ("torque", "voltage"):
            raise ParameterError(f"output must be 'torque' or 'voltage', got {output!r}")
        if plant is not None and output != ("voltage" if plant_motors is not None else "torque"):
            raise ParameterError(
                f"output={output!r} does not fit the plant {plant!r}, which takes "
                f"{'voltages' if plant_motors is not None else 'torques'}"
            )
        self._motor_arrays = None
        if output == "voltage":
            nominal = stack_motors(motors, self.arm.nv) if motors is not None else self._nominal
            if nominal is None and plant_motors is not None:
                nominal = stack_motors(plant_motors, self.arm.nv)
            if nominal is None:
                raise ParameterError(
                    "output='voltage' needs motor models to turn torques into voltages: pass "
                    "reset(output='voltage', motors=[ts.DCMotor(...)] * nv) or "
                    "TaskSpaceController(..., motors=...)"
                )
            self._motor_arrays = nominal
        elif motors is not None:
            raise ParameterError(
                "motors= only serves output='voltage' (torques need no motor model); "
                "drop motors= or pass output='voltage'"
            )
        self.output = output
        self._current_limited = bool(
            self._motor_arrays is not None and np.isfinite(self._motor_arrays.max_current).any()
        )
        self.pid.reset(self.arm.task_dim)
        self._saturated = False
        self._ratio = 1.0
        self._deficit = None
        self._back_calculation = self.pid.anti_windup == "back_calculation"
        self._J = None
        self._events = []
        self._k = 0
        self._effort_ratio = 1.0
        self._d_tau = None

    def joint_torque(
        self, q: np.ndarray, v: np.ndarray, x: np.ndarray | None, ref: Any, dt: float
    ) -> np.ndarray:
        """The commanded joint torque τ [N·m] (law in the module docstring).

        ``x`` is the measured task position, or ``None`` to use the model FK. A camera
        dropout is signalled by NaN in ``x`` (any non-finite component counts as a
        dropout); the model FK of ``q`` is then used. ``q`` and ``v`` must be finite
        (:meth:`~taskspace.Arm.check_q`: a cheap test for float64 arrays of the right
        shape, a full check and conversion otherwise).
        """
        arm = self.arm
        if not (  # fast path: finite float64 vectors of the right sizes (one test for both)
            q.__class__ is np.ndarray
            and v.__class__ is np.ndarray
            and q.dtype is _F64
            and v.dtype is _F64
            and q.shape == self._q_shape
            and v.shape == self._v_shape
            and _isfinite(sum(q.tolist()) + sum(v.tolist()))
        ):
            q, v = arm.check_q(q), arm.check_v(v)  # converts, or says what is wrong
        if x is not None and (
            x.__class__ is not np.ndarray or x.dtype is not _F64 or x.shape != self._x_shape
        ):
            x = self._check_x(x)
        model, data = arm.model, arm.data
        if x is None or not _isfinite(sum(x.tolist())):  # dropout (NaN): model FK, one pass
            x, J = arm.task_position_and_jacobian(q)
        else:  # the camera gives x; only J is needed (FK + frame Jacobian, one pass)
            J = pin.computeFrameJacobian(model, data, q, arm.ee_id, _LWA)[self._rows]
        pid, Jv = self.pid, self._Jv
        e, e_dot = pid.error, pid.error_rate
        if self._pose:
            xd = ref.x
            if (  # fast path: the checks of task_difference on a finite float64 vector
                xd.__class__ is np.ndarray
                and xd.dtype is _F64
                and xd.shape == self._x_shape
                and _isfinite(sum(xd.tolist()))
            ):
                arm.rows.difference(xd, x, out=e)
            else:
                e[:] = arm.task_difference(xd, x)  # converts, or says what is wrong
        else:
            np.subtract(ref.x, x, out=e)
        np.dot(J, v, out=Jv)
        np.subtract(ref.xd, Jv, out=e_dot)  # ė = ẋ_d − J q̇ (model J, measured q̇)
        f = pid.update(e, e_dot, dt, self._saturated, self._ratio, self._deficit)
        g = None
        if self._osc:  # f is a task acceleration: τ = Jᵀ Λ (ẍ_d + f − J̇q̇) + C q̇
            assert isinstance(self.mapping, OperationalSpace)
            tau, self._dyn, g = osc_torque(self.mapping, arm, q, v, J, f + ref.xdd)
        else:
            tau = self.mapping.task_to_joint(J, f)
        if self.nullspace is not None:
            if self._null_kind == "dynamic" and not self._osc:
                self._dyn = task_dynamics(arm, q, J)
            tau += self.nullspace.torque(arm, q, v, J, self._dyn, self._null_kind)
        shaper = self._shaper
        bias: Any = 0.0  # g(q) − D q̇: what the effort clip keeps (limits.LimitShaper.clip)
        if self.gravity:
            if g is None:  # (the OSC's Coriolis term already needed it)
                g = pin.computeGeneralizedGravity(model, data, q)
            tau += g
            if shaper is not None:
                bias = g  # Pinocchio returns a new array: nothing else writes into it
        if self._damped:
            damping = self.joint_damping * v
            if self._osc and self._dyn is not None:  # self-motion only: no task acceleration
                damping -= np.dot(self._dyn.Lam @ (damping @ self._dyn.MinvJt), J)
            tau -= damping
            if shaper is not None:
                bias = bias - damping
        self._J = J
        if shaper is not None:
            tau = self._limited(shaper, q, v, tau, bias, J, dt)
        self._tau = tau
        return tau

    def _limited(
        self,
        shaper: LimitShaper,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        bias: Any,
        J: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """Limits (:class:`~taskspace.limits.LimitShaper`); records the effort clip."""
        tau = shaper.shape(q, v, tau, J, dt)
        wanted = tau.copy()
        tau, self._effort_ratio = shaper.clip(tau, bias)
        self._d_tau = tau - wanted if self._effort_ratio < 1.0 else None
        return tau

    def _check_x(self, x: Any) -> np.ndarray:
        """The measured task position as a (task_dim,) float array (NaN allowed: dropout)."""
        arr = as_measurement("measured x", x, f"shape {self._x_shape}")
        if arr.shape != self._x_shape:
            raise DimensionError(
                f"measured x must have shape {self._x_shape} (task rows of {self.arm.name!r}), "
                f"got shape {arr.shape}"
            )
        return arr

    @property
    def last_info(self) -> dict[str, Any]:
        """Diagnostics of the last step, computed on access (nothing in the hot path)."""
        J = self._J
        if J is None:
            return dict(self._extra_info)
        m, n = J.shape
        if m == n:
            det = float(np.linalg.det(J))
            w = abs(det)
        else:
            det = float("nan")
            w = float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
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

    def step(self, meas: Measurement, ref: Any, dt: float) -> np.ndarray:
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

    def _effort_saturation(self) -> None:
        """Anti-windup state after an effort clip of a torque-driven plant."""
        ratio = self._effort_ratio
        self._ratio = ratio
        self._saturated = ratio < 1.0
        self._deficit = None
        if self._saturated and self._back_calculation and self._d_tau is not None:
            self._deficit = self._map_back(self._d_tau)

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

    def _voltage(self, tau: np.ndarray, v: np.ndarray, m: MotorArrays) -> np.ndarray:
        """``i* = (τ + N² Bm q̇)/(N Km)``, ``u = R i* + Kb N q̇``, clipped to ±max_voltage."""
        current = m.current_for_torque(tau, v)
        ratio = 1.0
        if self._current_limited:
            over_i = np.abs(current) > m.max_current
            if over_i.any():
                ratio = float(np.min(m.max_current[over_i] / np.abs(current[over_i])))
                np.clip(current, -m.max_current, m.max_current, out=current)
        u = m.voltage_for_current(current, v)
        mag = np.abs(u)
        over = mag > m.max_voltage
        if over.any():
            ratio = min(ratio, float(np.min(m.max_voltage[over] / mag[over])))
            np.clip(u, -m.max_voltage, m.max_voltage, out=u)
        effort = self._effort_ratio if self._shaper is not None else 1.0
        self._ratio = min(ratio, effort)
        self._saturated = self._ratio < 1.0
        self._deficit = None
        if self._saturated and self._back_calculation:
            deficit = self._task_deficit(tau, u, v, m) if ratio < 1.0 else None
            if effort < 1.0 and self._d_tau is not None:
                extra = self._map_back(self._d_tau)
                deficit = extra if deficit is None else deficit + extra
            self._deficit = deficit
        return u

    def _task_deficit(
        self, tau: np.ndarray, u: np.ndarray, v: np.ndarray, m: MotorArrays
    ) -> np.ndarray:
        """``Δv = v_sat − v``: the undelivered torque mapped back into task space.

        The nominal motor delivers ``τ_sat = N Km (u_sat − Kb N q̇)/R − N² Bm q̇`` for the
        clipped voltage ``u_sat``, so ``Δτ = τ_sat − τ``. A mapping that inverts J
        (``τ = J⁻¹ v``, J⁺, DLS) gives ``Δv = J Δτ``; Jᵀ (``τ = Jᵀ v``) gives the least
        squares ``Δv = (Jᵀ)⁺ Δτ``. The PID's back-calculation uses it at the next step.
        """
        return self._map_back(m.torque_for_voltage(u, v) - tau)

    def _map_back(self, d_tau: np.ndarray) -> np.ndarray:
        """Δτ → task space: ``J Δτ`` after J⁻¹/J⁺/DLS, ``(Jᵀ)⁺ Δτ`` after Jᵀ."""
        J = self._J
        assert J is not None
        if self.mapping.inverts:
            return J @ d_tau
        if self._osc and self._dyn is not None:  # τ = Jᵀ Λ a: Δa = J M⁻¹ Δτ
            return d_tau @ self._dyn.MinvJt
        return np.linalg.lstsq(J.T, d_tau, rcond=1e-6)[0]


__all__ = ["TaskSpaceController"]
