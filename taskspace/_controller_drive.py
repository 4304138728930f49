"""The drive side of :class:`~taskspace.TaskSpaceController`: torque → motor voltages.

With a voltage-driven plant the torque is turned into motor voltages through the
*nominal* motor models (steady state, inductance and rotor inertia left out)::

    i* = (τ + N² B_m q̇) / (N K_m),     u = R i* + K_b N q̇,     |u| ≤ max_voltage

(``i*`` is also clipped to ``max_current`` when one is set). When a voltage or current
is clipped, the step is marked ``saturated`` with ``ratio`` = smallest delivered/commanded
fraction, and that is handed to the PID's anti-windup at the next step. For the PID's
``"back_calculation"`` the controller also hands over the undelivered task command
``Δv = v_sat − v``: the torque the clipped voltages deliver through the nominal motor
model, minus the commanded torque, mapped back into task space (:func:`map_back`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError
from .limits import LimitShaper
from .mappings import Mapping
from .motor import DCMotor, MotorArrays, stack_motors
from .osc import TaskDynamics

if TYPE_CHECKING:
    from .plants import PlantProtocol


def choose_drive(
    plant: PlantProtocol | None,
    output: str | None,
    motors: Sequence[DCMotor] | None,
    nominal: MotorArrays | None,
    nv: int,
) -> tuple[str, MotorArrays | None]:
    """The output kind (``"torque"`` / ``"voltage"``) and the motor models that serve it.

    ``output=None`` means voltages when the plant or ``motors`` has motors; the models are
    ``motors``, else ``nominal`` (the controller's own), else the plant's. The errors are
    those of :meth:`~taskspace.TaskSpaceController.reset`.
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
    if output == "torque":
        if motors is not None:
            raise ParameterError(
                "motors= only serves output='voltage' (torques need no motor model); "
                "drop motors= or pass output='voltage'"
            )
        return output, None
    chosen = stack_motors(motors, nv) if motors is not None else nominal
    if chosen is None and plant_motors is not None:
        chosen = stack_motors(plant_motors, nv)
    if chosen is None:
        raise ParameterError(
            "output='voltage' needs motor models to turn torques into voltages: pass "
            "reset(output='voltage', motors=[ts.DCMotor(...)] * nv) or "
            "TaskSpaceController(..., motors=...)"
        )
    return output, chosen


MotorRows = tuple[tuple[float, float, float, float, float], ...]
"""Per joint ``(N² Bm, N Km, R, Kb N, max_voltage)`` as Python floats (:func:`motor_rows`)."""


def motor_rows(m: MotorArrays) -> MotorRows:
    """The nominal motors' voltage-law coefficients per joint, for :func:`motor_voltage`."""
    columns = (m.reflected_friction, m.torque_gain, m.resistance, m.back_emf_gain, m.max_voltage)
    return tuple(
        zip(*(np.broadcast_to(c, m.resistance.shape).tolist() for c in columns), strict=True)
    )


def motor_voltage(
    tau: np.ndarray,
    v: np.ndarray,
    m: MotorArrays,
    current_limited: bool,
    rows: MotorRows | None = None,
) -> tuple[np.ndarray, float]:
    """``u`` [V] for the torque ``τ`` (module equations) and the delivered share (≤ 1).

    ``i* = (τ + N² Bm q̇)/(N Km)`` clipped to ±max_current when ``current_limited``;
    ``u = R i* + Kb N q̇`` clipped to ±max_voltage. The share is the smallest
    ``limit / |value|`` over the clipped entries (1.0 when nothing was clipped). With
    ``rows`` (:func:`motor_rows` of ``m``) and no current limit the same operations run on
    Python floats, joint by joint (the same IEEE results, fewer small arrays).
    """
    if rows is not None and not current_limited:
        return _voltage_floats(tau.tolist(), v.tolist(), rows)
    current = m.current_for_torque(tau, v)
    ratio = 1.0
    if current_limited:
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
    return u, ratio


def _voltage_floats(tau: list[float], v: list[float], rows: MotorRows) -> tuple[np.ndarray, float]:
    """:func:`motor_voltage` without a current limit, on Python floats."""
    out = []
    ratio = 1.0
    for t, w, (bm, kt, r, kb, vmax) in zip(tau, v, rows, strict=True):
        u = r * ((t + bm * w) / kt) + kb * w
        mag = abs(u)
        if mag > vmax:  # clipped at ±max_voltage (NaN passes through, as in np.clip)
            share = vmax / mag
            if share < ratio:
                ratio = share
            u = vmax if u > 0.0 else -vmax
        out.append(u)
    return np.array(out), ratio


def map_back(
    d_tau: np.ndarray, J: np.ndarray, mapping: Mapping, dyn: TaskDynamics | None
) -> np.ndarray:
    """An undelivered torque ``Δτ`` [N·m] in task space: ``Δv`` for back-calculation.

    A mapping that inverts J (``τ = J⁻¹ v``, J⁺, DLS) gives ``Δv = J Δτ``; the OSC
    (``τ = Jᵀ Λ a``, ``dyn`` given) ``Δa = J M⁻¹ Δτ``; Jᵀ (``τ = Jᵀ v``) the least
    squares ``Δv = (Jᵀ)⁺ Δτ``.
    """
    if mapping.inverts:
        return J @ d_tau
    if dyn is not None:
        return d_tau @ dyn.MinvJt
    return np.linalg.lstsq(J.T, d_tau, rcond=1e-6)[0]


class Drive:
    """The drive side of :class:`~taskspace.TaskSpaceController` (a base class of it).

    After the torque: the anti-windup signals of an effort clip or of the motor voltages
    (module docstring). The attributes are the controller's per-run state, set in its
    ``reset``.
    """

    mapping: Mapping
    _J: NDArray[np.float64] | None
    _dyn: TaskDynamics | None
    _osc: bool
    _shaper: LimitShaper | None
    _saturated: bool
    _ratio: float
    _deficit: NDArray[np.float64] | None
    _back_calculation: bool
    _effort_ratio: float
    _d_tau: NDArray[np.float64] | None
    _current_limited: bool
    _motor_rows: tuple[MotorArrays, MotorRows] | None

    def _effort_saturation(self) -> None:
        """Anti-windup state after an effort clip of a torque-driven plant."""
        ratio = self._effort_ratio
        self._ratio = ratio
        self._saturated = ratio < 1.0
        self._deficit = None
        if self._saturated and self._back_calculation and self._d_tau is not None:
            self._deficit = self._map_back(self._d_tau)

    def _voltage(
        self, tau: NDArray[np.float64], v: NDArray[np.float64], m: MotorArrays
    ) -> NDArray[np.float64]:
        """Motor voltages for ``tau`` (:func:`motor_voltage`).

        Records the anti-windup signals: the smallest delivered share of the voltage,
        current and effort clips, and for back-calculation the undelivered task command
        (nominal motor torque of the clipped voltages minus ``tau``, plus the effort
        clip's, mapped back into task space).
        """
        rows = self._motor_rows
        if rows is None or rows[0] is not m:  # the floats form of these motors, made once
            rows = self._motor_rows = (m, motor_rows(m))
        u, ratio = motor_voltage(tau, v, m, self._current_limited, rows[1])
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
        self,
        tau: NDArray[np.float64],
        u: NDArray[np.float64],
        v: NDArray[np.float64],
        m: MotorArrays,
    ) -> NDArray[np.float64]:
        """``Δv = v_sat − v``: the undelivered torque mapped back into task space.

        The nominal motor delivers ``τ_sat = N Km (u_sat − Kb N q̇)/R − N² Bm q̇`` for the
        clipped voltage ``u_sat``, so ``Δτ = τ_sat − τ`` (:func:`map_back`); the PID's
        back-calculation uses it at the next step.
        """
        return self._map_back(m.torque_for_voltage(u, v) - tau)

    def _map_back(self, d_tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Δτ → task space (:func:`map_back`)."""
        assert self._J is not None
        return map_back(d_tau, self._J, self.mapping, self._dyn if self._osc else None)


__all__ = ["Drive", "MotorRows", "choose_drive", "map_back", "motor_rows", "motor_voltage"]
