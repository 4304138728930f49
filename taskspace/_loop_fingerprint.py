"""The fingerprint of the Python loop that the compiled loop reproduces.

:data:`taskspace.compiled.CHECKED` holds the value measured when ``tests/test_compiled.py``
last confirmed that the C++ loop equals the Python loop; :func:`reference_fingerprint` is
the value of the code as it is now. ``loop="auto"`` takes the compiled loop only while the
two agree, so a change to the Python loop can never leave the two loops silently different.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import inspect
import textwrap
from functools import cache

_REFERENCE = {
    "simulate": (
        "_Run._loop",
        "_Run._sensed",
        "_TaskKinematics.__init__",
        "_TaskKinematics._reduce",
        "_References.fill",
    ),
    "sensors": ("Sensors.reset", "Sensors.measure_joints", "Sensors.measure_task"),
    "controller": (
        "TaskSpaceController.reset",
        "TaskSpaceController._clear",
        "TaskSpaceController.joint_torque",
        "TaskSpaceController._kinematics",
        "TaskSpaceController._task_command",
        "TaskSpaceController._add_bias",
        "TaskSpaceController._limited",
        "TaskSpaceController.step",
        "TaskSpaceController._effort_saturation",
        "TaskSpaceController._voltage",
        "TaskSpaceController._task_deficit",
        "TaskSpaceController._map_back",
    ),
    "_controller_drive": ("motor_voltage", "map_back"),
    "tasks": ("TaskRows.__init__", "TaskRows.difference", "TaskRows.differences"),
    "simulate_log": ("_task_errors",),
    "_arm_kinematics": ("ArmKinematics._task_coordinates",),
    "pid": ("PID.update",),
    "mappings": (
        "Transpose.task_to_joint",
        "Inverse.task_to_joint",
        "PseudoInverse.task_to_joint",
        "DampedLeastSquares.task_to_joint",
        "DampedLeastSquares.damping_squared",
    ),
    "limits": (
        "LimitShaper.__init__",
        "LimitShaper.shape",
        "LimitShaper._brake",
        "LimitShaper._clamp",
        "LimitShaper._null_space_spring",
        "LimitShaper.clip",
        "_worst",
    ),
    "nullspace": (
        "Posture.bind",
        "Posture.reference_torque",
        "Posture.torque",
        "kinematic_projector",
    ),
    "osc": (
        "OperationalSpace.__init__",
        "damped_inverse",
        "task_dynamics",
        "bias_acceleration",
        "osc_torque",
    ),
    "_numerics": ("symmetric_from_upper",),
    "motor": (
        "MotorArrays.torque",
        "MotorArrays.current_for_torque",
        "MotorArrays.voltage_for_current",
        "MotorArrays.torque_for_voltage",
        "MotorArrays.di_dt",
    ),
    "stepper": (
        "Stepper.__init__",
        "Stepper._allocate",
        "Stepper._build_matrices",
        "Stepper.set_state",
        "Stepper._prime",
        "Stepper.advance",
        "Stepper._clear_of_stops",
        "Stepper._resting",
        "Stepper._crossed_a_stop",
        "Stepper._advance_fast",
        "Stepper._advance_limited",
        "Stepper._advance_locked",
        "Stepper._advance_hooked",
    ),
    "stepper_general": ("derivative", "substep_general", "substep_rk4"),
    "stepper_linear": ("motor_coefficients", "buffer_slices", "scheme_matrices", "_motor_rows"),
    "stepper_contact": (
        "StopPretest.__init__",
        "StopPretest.clear",
        "clear_of_stops",
        "resting",
        "crossed_a_stop",
        "advance_locked",
        "locked_model",
        "advance_hooked",
        "_update_near_stop",
    ),
    "impulses": (
        "project_velocities",
        "_initial_modes",
        "_active_set",
        "_switch",
        "_gauss_seidel",
        "_fill_stop_bounds",
        "Impulses.__init__",
        "Impulses.needed",
        "Impulses.velocity",
    ),
    "joint_physics": ("_minverse", "_symmetric"),
}
"""The Python code whose every step the C++ loop reproduces: module -> qualified names."""


def _code_of(module: str, qualname: str) -> str:
    """The code of one function, without docstrings and comments (its AST)."""
    try:
        obj: object = importlib.import_module(f"{__package__}.{module}")
        for part in qualname.split("."):
            obj = getattr(obj, part)
        source = inspect.getsource(obj)  # type: ignore[arg-type]
        tree = ast.parse(textwrap.dedent(source))
    except (ImportError, AttributeError, OSError, TypeError, SyntaxError):
        return f"missing {module}.{qualname}"
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]  # type: ignore[attr-defined]
    return ast.dump(tree)


@cache
def reference_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the code (not the docstrings) of the Python loop."""
    text = "\n".join(
        _code_of(module, name) for module, names in _REFERENCE.items() for name in names
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]
