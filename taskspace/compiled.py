"""The compiled closed loop: :func:`~taskspace.simulate`'s loop in C++ for the built-in family.

The optional extension ``taskspace_loop`` (``ext/`` in the source tree, built with
``pip install --no-build-isolation ./ext``) runs the same closed loop as the Python loop
of :mod:`taskspace.simulate`, period by period, on the same Pinocchio model (handed over
exactly with ``pin.Model.saveToString``): the true arm's frame Jacobian and task position
``x = [p; log₃(R)][rows]`` (any task rows: position, orientation, 6-D pose), the task error
``e = x_d ⊖ x`` (:meth:`~taskspace.tasks.TaskRows.difference`: ``log₃(R_d Rᵀ)`` for the
three angular rows of a pose, the wrapped angle for fewer), the controller's law

.. math:: \\tau = T(J)\\,\\mathrm{PID}(e) + g(q) - D\\dot q

(:mod:`taskspace.controller`; ``T`` one of J⁻¹, J⁺, DLS with a fixed or an adaptive
damping, Jᵀ; the PID with its anti-windup; the URDF limits of :mod:`taskspace.limits`:
the null-space spring, the speed/position brake and the effort clip; the nominal-motor
voltages ``u = R i* + K_b N q̇`` clipped at ``±max_voltage``, the current ``i*`` at
``±max_current``), or the operational-space law (:mod:`taskspace.osc`)

.. math:: \\tau = J^T \\Lambda(q)\\,(\\ddot x_d + \\mathrm{PID}(e) - \\dot J \\dot q)
          + C(q, \\dot q)\\dot q + g(q) - (I - J^T \\bar J^T) D\\dot q

(``Λ`` damped near singularities, the Coriolis term optional), either law with a
null-space posture task added (:class:`~taskspace.Posture`: ``τ_N = (I − J⁺J) τ_0`` or
``(I − Jᵀ J̄ᵀ) τ_0``, :mod:`taskspace.nullspace`), then the plant's
substeps (:mod:`taskspace.plant`): the default semi-implicit scheme, exact in the motor
current, or ``integrator="rk4"``, with the plant's joint damping, its motors' current
limit (``|i| <= max_current`` after each substep) and the stop impulses
(:mod:`taskspace.impulses`: a joint reaching its stop, the period redone substep by
substep, a joint resting on its stop held by the locked model); with RK4 also the
stick–slip Coulomb friction.
The references are sampled beforehand at the same times ``t_k = k dt`` as the Python
loop samples them, with the same values (:mod:`taskspace._reference_sampling`: the
built-in trajectories in a few large calls, any other block by block as the loop does).
The sensor models (:mod:`taskspace.sensors`: encoder quantisation, camera noise, rate,
latency, dropout) are computed in C++, with the camera's random draws made beforehand by
the run's own Generator, in the Python loop's order (:mod:`taskspace._compiled_sense`).
With ``progress=True`` the C++ loop updates the bar every 1 % of the periods, as the
Python loop does.

:func:`run_loop` chooses the loop. ``loop="auto"`` takes the compiled one when the
extension is importable and the run is one it covers (:func:`why_not_compiled`), the
Python loop otherwise; ``loop="python"`` always takes the Python loop (the reference);
``loop="compiled"`` raises :class:`~taskspace.ParameterError` with the reason when the
run is not covered (e.g. an arm with continuous joints, or Coulomb friction with the
default scheme). If a covered run reaches, mid-way, a case the compiled loop does not
compute (a near-singular J for J⁻¹, a non-finite acceleration in the limits' brake, a
diverging state, ...), it hands over: the whole run is redone by the Python loop, which
also produces the error a diverging run raises.
``Result.meta["loop"]`` records which loop produced the result and why.

Parsing a model's text is most of a compiled run's setup (~0.7 ms per model for the
Panda), so the extension keeps the models parsed from the last 8 distinct texts
(``ext/src/model_cache.hpp``: the whole text compared, the least recently used evicted);
each run copies its model from there (~13 µs for the Panda) and builds its own
``pin.Data``. A run from a cached model is bit for bit the run from a parsed one.
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _compiled_sense as sensing
from ._compiled_config import MAPPINGS, controller_config, plant_config
from ._controller_setup import same_kinematics
from ._loop_fingerprint import reference_fingerprint
from ._reference_sampling import sample_run
from .controller import TaskSpaceController
from .errors import ParameterError, TaskspaceError
from .mappings import DampedLeastSquares
from .nullspace import Posture
from .osc import TaskDynamics
from .pid import PID
from .plant import Plant
from .sensors import Sensors
from .simulate_loop import _References
from .stepper import Stepper, is_additive

if TYPE_CHECKING:
    from .simulate import _Run

LOOPS = ("auto", "python", "compiled")
"""Values accepted by ``simulate(..., loop=...)``."""
ABI = 5
"""The version of the extension's interface this module speaks."""
BUILD_HINT = "pip install --no-build-isolation ./ext (needs a C++17 compiler)"


CHECKED = "654b6d3fd7b1d4ea"
"""Fingerprint (:func:`reference_fingerprint`) of the Python loop the C++ loop was checked
against. When the Python code of the loop changes, the fingerprint changes and ``"auto"``
takes the Python loop until ``tests/test_compiled.py`` has confirmed the equality again
and this value is updated (the test prints the new one)."""


def check_loop(loop: str) -> str:
    """``loop`` if it is one of :data:`LOOPS`, else :class:`~taskspace.ParameterError`."""
    if loop not in LOOPS:
        raise ParameterError(f"loop must be one of {LOOPS}, got {loop!r}")
    return loop


def extension() -> tuple[ModuleType | None, str]:
    """The compiled module ``taskspace_loop._loop``, or ``None`` and why it is unavailable."""
    try:
        from taskspace_loop import _loop
    except ImportError as err:
        return None, f"the extension taskspace_loop is not installed ({err}); {BUILD_HINT}"
    if getattr(_loop, "ABI", None) != ABI:
        return None, (
            f"the installed taskspace_loop speaks interface {getattr(_loop, 'ABI', None)}, "
            f"this taskspace needs {ABI}; rebuild it: {BUILD_HINT}"
        )
    return _loop, ""


def why_not_compiled(run: _Run, integrator: str) -> str:
    """Why the compiled loop cannot run ``run`` (``""``: it can)."""
    plant, ctrl, stepper = run.plant, run.controller, run.stepper
    if reference_fingerprint() != CHECKED:
        return (
            f"the Python loop changed (fingerprint {reference_fingerprint()}, checked "
            f"{CHECKED or 'none'}) and its equality with the compiled loop is not confirmed"
        )
    checks = (
        (type(plant) is not Plant, f"the plant is a {type(plant).__name__}, not a taskspace.Plant"),
        (
            type(ctrl) is not TaskSpaceController,
            f"the controller is a {type(ctrl).__name__}, not a taskspace.TaskSpaceController",
        ),
        (
            run.sensors is not None and type(run.sensors) is not Sensors,
            f"the sensors are a {type(run.sensors).__name__}, not a taskspace.Sensors "
            "(its own measure methods run only in Python)",
        ),
        (run.viewer is not None, "a viewer is attached"),
    )
    for failed, reason in checks:
        if failed:
            return reason
    assert isinstance(plant, Plant) and isinstance(ctrl, TaskSpaceController)
    return _plant_reason(plant, stepper) or _controller_reason(ctrl, plant)


def _plant_reason(plant: Plant, stepper: Any) -> str:
    if type(stepper) is not Stepper or not hasattr(stepper, "_coef"):
        return "the plant's stepper is not the one the compiled loop reproduces"
    mimics = _mimic_joints(stepper.model)
    if mimics:  # checked first: a mimic joint is not revolute/prismatic either
        return f"the arm has mimic joints ({mimics}), which the compiled loop does not take"
    if not is_additive(stepper.model):
        return "the arm has joints other than revolute/prismatic (continuous, spherical, ...)"
    if plant.physics.has_friction and stepper.integrator != "rk4":
        # the default scheme extrapolates the midpoint velocity with the sliding friction
        # of sign(q̇_n), and a joint the impulses stopped keeps a q̇_n of rounding size:
        # the Python loop's own result then hangs on the sign of that rounding
        return "the plant has Coulomb joint friction with integrator='semi-implicit'"
    return ""


def _mimic_joints(model: Any) -> str:
    """The names of ``model``'s mimic joints, comma-separated (``""``: none)."""
    return ", ".join(
        str(model.names[k])
        for k, j in enumerate(model.joints)
        if j.shortname() == "JointModelMimic"
    )


def _controller_reason(ctrl: TaskSpaceController, plant: Plant) -> str:
    mimics = _mimic_joints(ctrl.arm.model)
    if mimics:  # a model arm other than the plant's (the plant's is checked before)
        return (
            f"the controller's model arm has mimic joints ({mimics}), which the compiled "
            "loop does not take"
        )
    mapping = ctrl.mapping
    if type(mapping) not in MAPPINGS:
        return f"mapping {mapping!r} (the compiled loop has J⁻¹, J⁺, DLS, Jᵀ and OSC)"
    for part, cls in ((ctrl.pid, PID), (ctrl.nullspace, Posture)):
        if part is not None and type(part) is not cls:
            return (
                f"the controller's {cls.__name__} is a {type(part).__name__}, not a "
                f"taskspace.{cls.__name__} (its own methods run only in Python)"
            )
    if ctrl.arm.task_dim != plant.arm.task_dim:
        return "the controller's and the plant's tasks differ"
    shaper = ctrl._shaper
    if (
        shaper is not None
        and shaper.limits is not None
        and len(shaper._pos_q) != len(shaper._pos_v)
    ):
        return "the controller's limits do not fit the arm"
    return ""


def run_loop(run: _Run, n_steps: int, loop: str, integrator: str) -> tuple[int, dict[str, Any]]:
    """Run ``run`` by the loop ``loop`` asks for; the last good sample and the loop record.

    The record is ``{"kind": "compiled" | "python", "reason": str}`` (``Result.meta["loop"]``).

    Raises
    ------
    ParameterError
        For ``loop="compiled"`` when the compiled loop cannot run this simulation (the
        message says why).
    """
    if check_loop(loop) == "python":
        return run.loop(n_steps), {"kind": "python", "reason": "loop='python' was asked for"}
    module, reason = extension()
    if module is not None:
        reason = why_not_compiled(run, integrator)
    if reason:
        if loop == "compiled":
            raise ParameterError(
                f"loop='compiled' cannot run this simulation: {reason}; use loop='auto' "
                f"(the Python loop then runs it, with the same results) or loop='python'"
            )
        return run.loop(n_steps), {"kind": "python", "reason": reason}
    assert module is not None
    ctrl = run.controller
    assert isinstance(ctrl, TaskSpaceController)  # why_not_compiled checked its exact type
    try:
        refs = _sample(run, n_steps)
    except TaskspaceError:  # the Python loop raises the same error at the same block
        return run.loop(n_steps), {"kind": "python", "reason": "the trajectory failed to sample"}
    sens, saved = run.sensors, sensing.snapshot(run.sensors)
    refs["sensors"] = sensing.config(sens, n_steps + 1, run.dt, run.plant.arm.task_dim)
    out = _run_compiled(module, run, ctrl, refs, n_steps)
    if out["handover"]:
        sensing.restore(sens, saved)
        why = f"handed over at t = {out['time']:.6g} s: {out['reason']}; rerun by the Python loop"
        return run.loop(n_steps), {"kind": "python", "reason": why}
    _fill_log(run, out, refs, n_steps)
    sensing.finish(sens, out, run.log.x[: n_steps + 1])
    _sync_controller(ctrl, out, n_steps + 1)
    return n_steps, {"kind": "compiled", "reason": "the built-in controller and plant"}


def _run_compiled(
    module: ModuleType, run: _Run, ctrl: TaskSpaceController, refs: dict[str, Any], n_steps: int
) -> dict[str, Any]:
    """The C++ loop; with ``progress=True`` it updates the bar every 1 % of the periods."""
    bar = run._bar(n_steps)
    refs["progress"] = None if bar is None else bar.update
    refs["chunk"] = max(1, n_steps // 100)  # as the Python loop updates it
    try:
        out: dict[str, Any] = module.run(plant_config(run), controller_config(ctrl), refs)
        if bar is not None and not out["handover"]:
            bar.update(n_steps - bar.n)
        return out
    finally:
        if bar is not None:
            bar.close()


def _sample(run: _Run, n_steps: int) -> dict[str, Any]:
    """The references at ``t_k = k dt`` (as ``simulate._References.fill`` samples them), the
    task rows, and whether the controller takes the loop's Jacobian pass over the true arm."""
    m, n, dt = run.plant.arm.task_dim, n_steps + 1, run.dt
    x, xd, xdd = sample_run(run.traj, n, dt, m, _References.BLOCK)
    rows = np.asarray(run.plant.arm.task_rows, dtype=np.int32)
    ctrl = run.controller
    assert isinstance(ctrl, TaskSpaceController)  # why_not_compiled checked its exact type
    return {
        "n_steps": n_steps,
        "dt": dt,
        "x_des": x,
        "xd_des": xd,
        "xdd_des": xdd,
        "rows": rows,
        # the model arm has the true arm's kinematics: one Jacobian pass per period
        "shared_kinematics": same_kinematics(ctrl.arm, run.plant.arm),
    }


def _fill_log(run: _Run, out: dict[str, Any], refs: dict[str, Any], n_steps: int) -> None:
    """Write the compiled run into the Python loop's log (the same arrays it would fill).

    The Jacobian measures (``det J``, manipulability, condition number) come per sample
    from the C++ loop (``ext/src/measures.hpp``), not the frame Jacobians: nothing after
    the run reads them (the controller's last ``J`` comes with its state).
    """
    log, n = run.log, n_steps + 1
    log.state[:n] = out["state"]
    log.x[:n] = out["x"]
    log.x_des[:n] = refs["x_des"]
    log.u[:n] = out["u"]
    log.error = out.get("task_error")  # x_des ⊖ x of a task with orientation rows (C++)
    if "x_measured" in out:
        log.x_measured[:n] = out["x_measured"]
    kin = log.kinematics  # the C++ loop measured J per sample as _TaskKinematics._reduce does
    kin.det_j[:n], kin.manipulability[:n], kin.condition[:n] = (
        out["det_j"],
        out["manipulability"],
        out["condition"],
    )
    kin.start = n  # nothing left for kin.finish to reduce


def _sync_controller(ctrl: TaskSpaceController, out: dict[str, Any], steps: int) -> None:
    """Leave ``ctrl`` in the state the Python loop leaves it in (PID, anti-windup, limits)."""
    pid = ctrl.pid
    pid.error[:], pid.error_rate[:], pid.integral[:] = (
        out["error"],
        out["error_rate"],
        out["integral"],
    )
    ctrl._saturated, ctrl._ratio = bool(out["saturated"]), float(out["ratio"])
    ctrl._deficit = None if out["deficit"] is None else np.array(out["deficit"])
    ctrl._effort_ratio = float(out["effort_ratio"])
    ctrl._d_tau = None if out["d_tau"] is None else np.array(out["d_tau"])
    ctrl._tau, ctrl._J = np.array(out["tau"]), np.array(out["J"])
    if isinstance(ctrl.mapping, DampedLeastSquares):
        ctrl.mapping.last_damping = float(out["last_damping"])
    if "osc_M" in out:
        ctrl._dyn = TaskDynamics(*(np.array(out[k]) for k in ("osc_M", "osc_MinvJt", "osc_Lam")))
    ctrl._k += steps
    codes = np.asarray(out["codes"])
    ctrl._events.extend((int(k), codes[k].copy()) for k in np.flatnonzero(codes.any(axis=1)))
    if ctrl._shaper is not None:
        ctrl._shaper.codes[:] = codes[-1]


__all__ = ["LOOPS", "check_loop", "extension", "run_loop", "why_not_compiled"]
