"""MuJoCo as the true arm: :class:`MuJoCoPlant` (optional extra ``taskspace[mujoco]``).

The MuJoCo model is written (as MJCF) from the same Pinocchio model the
:class:`~taskspace.Arm` holds — so it is the same URDF or MJCF, with any link errors or
tool frames already applied — and compiled by MuJoCo. What is mapped, explicitly:

====================  ===================================================================
kinematic tree        one ``<body>`` per joint at ``model.jointPlacements`` (position and
                      quaternion), in Pinocchio's joint order (parents first)
joints                revolute (``RX/RY/RZ``, unaligned) → ``hinge`` with its axis;
                      prismatic → ``slide``; continuous (``RUBX…``, q = (cos θ, sin θ)) →
                      ``hinge`` in θ
inertia               ``model.inertias``: mass, centre of mass and the full 3×3 rotational
                      inertia about it (``<inertial fullinertia>``); fixed links are
                      already merged into their joint's body by Pinocchio
gravity               ``model.gravity`` (the arm's, e.g. in the two-link arm's plane)
armature              ``model.armature`` → joint ``armature`` (rotor inertia N²Jm included)
damping               ``model.damping`` → joint ``damping`` [N·m·s/rad] if ``damping=True``
friction              ``model.friction`` → joint ``frictionloss`` [N·m] if ``friction=True``
position limits       finite ``lower/upperPositionLimit`` → ``range`` with ``limited`` if
                      ``limits=True`` (MuJoCo's soft limit constraint, default solref)
input                 the held joint torque → ``qfrc_applied`` (torque-driven plant)
integrator            ``"rk4"`` → MuJoCo's ``RK4``; ``"semi-implicit"`` → MuJoCo's
                      ``Euler`` (semi-implicit Euler: first order, not taskspace's scheme)
====================  ===================================================================

Not mapped: geometry and collisions (no geoms: contacts are off), visual meshes, effort
and velocity limits (the controller's business: ``TaskSpaceController(limits=...)``),
motors and their electrical dynamics (voltage-driven plants are refused: use
:class:`~taskspace.Plant` with ``motors=``), mimic joints, spherical and free-flyer
joints (refused), URDF ``<transmission>`` and ``<safety_controller>``.
"""

from __future__ import annotations

from types import ModuleType
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._drive import DeprecatedDriveNames
from ..arm import Arm
from ..errors import ParameterError
from ..stepper import INTEGRATORS, PlantState

_HINGE_AXES = {"RX": (1, 0, 0), "RY": (0, 1, 0), "RZ": (0, 0, 1)}
_SLIDE_AXES = {"PX": (1, 0, 0), "PY": (0, 1, 0), "PZ": (0, 0, 1)}
_CONTINUOUS = {"RUBX": (1, 0, 0), "RUBY": (0, 1, 0), "RUBZ": (0, 0, 1)}


def _import_mujoco() -> ModuleType:
    try:
        import mujoco
    except ImportError as err:
        raise ImportError(
            "ts.plants.MuJoCoPlant needs MuJoCo: pip install 'taskspace[mujoco]'"
        ) from err
    return mujoco


def _f(values: ArrayLike) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _joint_kind(model: pin.Model, jid: int) -> tuple[str, tuple[float, ...], bool]:
    """``(mjcf type, axis, continuous)`` of Pinocchio joint ``jid``."""
    joint = model.joints[jid]
    short = joint.shortname().removeprefix("JointModel")
    if short in _HINGE_AXES:
        return "hinge", _HINGE_AXES[short], False
    if short in _SLIDE_AXES:
        return "slide", _SLIDE_AXES[short], False
    if short in _CONTINUOUS:
        return "hinge", _CONTINUOUS[short], True
    if short in ("RevoluteUnaligned", "PrismaticUnaligned"):
        axis = tuple(float(a) for a in joint.extract().axis)
        return ("hinge" if short.startswith("Revolute") else "slide"), axis, False
    raise ParameterError(
        f"MuJoCoPlant maps revolute, prismatic and continuous joints; joint "
        f"{model.names[jid]!r} is {short}"
    )


def mjcf(arm: Arm, *, damping: bool = True, friction: bool = True, limits: bool = True) -> str:
    """The MJCF text of :class:`MuJoCoPlant`'s model (mapping in the module docstring)."""
    model = arm.model
    children: dict[int, list[int]] = {}
    for jid in range(1, model.njoints):
        children.setdefault(int(model.parents[jid]), []).append(jid)

    def body(jid: int, indent: str) -> list[str]:
        M, inertia = model.jointPlacements[jid], model.inertias[jid]
        kind, axis, _ = _joint_kind(model, jid)
        iv = model.idx_vs[jid]
        name = quoteattr(model.names[jid])
        quat = pin.Quaternion(M.rotation)  # MuJoCo: w x y z
        lines = [
            f"{indent}<body name={name} pos='{_f(M.translation)}' "
            f"quat='{_f([quat.w, quat.x, quat.y, quat.z])}'>"
        ]
        I = inertia.inertia
        full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        lines.append(
            f"{indent}  <inertial pos='{_f(inertia.lever)}' mass='{_f(inertia.mass)}' "
            f"fullinertia='{_f(full)}'/>"
        )
        attrs = [
            f"name={name}",
            f"type='{kind}'",
            f"axis='{_f(axis)}'",
            f"armature='{float(model.armature[iv])!r}'",
        ]
        if damping:
            attrs.append(f"damping='{float(model.damping[iv])!r}'")
        if friction:
            attrs.append(f"frictionloss='{float(model.friction[iv])!r}'")
        iq = model.idx_qs[jid]
        lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        continuous = _joint_kind(model, jid)[2]
        if limits and not continuous and np.isfinite([lo, hi]).all() and lo < hi:
            attrs.append(f"limited='true' range='{_f([lo, hi])}'")
        else:
            attrs.append("limited='false'")
        lines.append(f"{indent}  <joint {' '.join(attrs)}/>")
        for child in children.get(jid, []):
            lines += body(child, indent + "  ")
        lines.append(f"{indent}</body>")
        return lines

    tree = [line for jid in children.get(0, []) for line in body(jid, "    ")]
    gravity = _f(model.gravity.linear)
    return "\n".join([
        f"<mujoco model={quoteattr(arm.name)}>",
        "  <compiler angle='radian' autolimits='false' inertiafromgeom='false'/>",
        f"  <option gravity='{gravity}'><flag contact='disable'/></option>",
        "  <worldbody>", *tree, "  </worldbody>",
        "</mujoco>",
    ])  # fmt: skip


class MuJoCoPlant(DeprecatedDriveNames):
    """The true arm simulated by MuJoCo, torque-driven (plant protocol).

    Parameters
    ----------
    true_arm :
        The arm that moves (its Pinocchio model is written out as MJCF, see the module
        docstring for what is mapped). Not modified.
    damping, friction, limits :
        Map the model's joint damping, Coulomb friction and position limits (each can be
        switched off, e.g. to compare with a plant that has them off).

    Attributes
    ----------
    arm :
        A copy of ``true_arm`` (forward kinematics of the logged samples).
    mj_model :
        The compiled ``mujoco.MjModel``; :attr:`xml` its MJCF text.
    """

    motors = None
    motor_arrays = None

    @property
    def output(self) -> str:
        """``"torque"``: MuJoCo's actuators take joint torques (``voltage_driven`` and
        ``input_name`` are deprecated spellings)."""
        return "torque"

    def __init__(
        self,
        true_arm: Arm,
        *,
        damping: bool = True,
        friction: bool = True,
        limits: bool = True,
        motors: object = None,
    ) -> None:
        if not isinstance(true_arm, Arm):
            raise ParameterError(f"true_arm must be a taskspace.Arm, got {type(true_arm).__name__}")
        if motors is not None:
            raise ParameterError(
                "MuJoCoPlant is torque-driven: the DC motors' electrical dynamics are not "
                "mapped to MuJoCo; use ts.Plant(arm, motors=...) for a voltage-driven plant"
            )
        mujoco = _import_mujoco()
        self.arm = true_arm.copy()
        self.nq, self.nv = self.arm.nq, self.arm.nv
        self.effects = {
            "damping": bool(damping),
            "friction": bool(friction),
            "limits": bool(limits),
        }
        self.xml = mjcf(self.arm, **self.effects)
        try:
            self.mj_model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as err:
            raise ParameterError(f"MuJoCo cannot compile {self.arm.name!r}: {err}") from err
        model = self.arm.model
        self._continuous = [
            (int(model.idx_qs[j]), int(model.idx_vs[j]))
            for j in range(1, model.njoints)
            if _joint_kind(model, j)[2]
        ]

    def spec_args(self) -> dict[str, object]:
        """Constructor arguments that rebuild this plant (:mod:`taskspace.provenance`)."""
        return {"true_arm": self.arm, **self.effects}

    def __repr__(self) -> str:
        on = [k for k, v in self.effects.items() if v]
        return f"MuJoCoPlant({self.arm.name!r}, nv={self.nv}, effects={on})"

    def state0(self, q0: ArrayLike | None = None) -> PlantState:
        """Initial state: ``q0`` (default neutral), at rest."""
        q = self.arm.neutral() if q0 is None else self.arm.check_q(q0).copy()
        return PlantState(q, np.zeros(self.nv), np.zeros(0))

    def stepper(self, h: float, substeps: int, integrator: str = "rk4") -> _MuJoCoStepper:
        """A stepper: ``substeps`` MuJoCo steps of ``h`` [s] per control period."""
        if integrator not in INTEGRATORS:
            raise ParameterError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        return _MuJoCoStepper(self, float(h), int(substeps), integrator)

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's ``qpos`` (nv,) of Pinocchio's ``q`` (nq,): θ = atan2(sin, cos) if continuous."""
        qpos = np.empty(self.nv)
        cont = dict(self._continuous)
        model = self.arm.model
        for j in range(1, model.njoints):
            iq, iv = int(model.idx_qs[j]), int(model.idx_vs[j])
            qpos[iv] = np.arctan2(q[iq + 1], q[iq]) if iq in cont else q[iq]
        return qpos

    def q_of(self, qpos: np.ndarray, out: np.ndarray) -> None:
        """Pinocchio's ``q`` from MuJoCo's ``qpos``, written into ``out`` (nq,)."""
        model = self.arm.model
        cont = dict(self._continuous)
        for j in range(1, model.njoints):
            iq, iv = int(model.idx_qs[j]), int(model.idx_vs[j])
            if iq in cont:
                out[iq], out[iq + 1] = np.cos(qpos[iv]), np.sin(qpos[iv])
            else:
                out[iq] = qpos[iv]


class _MuJoCoStepper:
    """``substeps`` calls of ``mj_step`` per period with the torque in ``qfrc_applied``."""

    def __init__(self, plant: MuJoCoPlant, h: float, substeps: int, integrator: str) -> None:
        mujoco = _import_mujoco()
        self.plant, self.substeps = plant, substeps
        self.model = plant.mj_model  # shared; the options below are per plant
        self.model.opt.timestep = h
        self.model.opt.integrator = (
            mujoco.mjtIntegrator.mjINT_RK4
            if integrator == "rk4"
            else mujoco.mjtIntegrator.mjINT_EULER
        )
        self.data = mujoco.MjData(self.model)
        self._step = mujoco.mj_step
        nq, nv = plant.nq, plant.nv
        self._s = np.zeros(nq + nv)
        self._q, self._v = self._s[:nq], self._s[nq:]
        self._additive = not plant._continuous

    def set_state(self, state: PlantState) -> None:
        self.data.qpos[:] = self.plant.qpos(np.asarray(state.q, dtype=float))
        self.data.qvel[:] = state.v
        self.data.qacc_warmstart[:] = 0.0
        self._read()

    def _read(self) -> None:
        if self._additive:
            self._q[:] = self.data.qpos
        else:
            self.plant.q_of(self.data.qpos, self._q)
        self._v[:] = self.data.qvel

    def advance(self, u: np.ndarray) -> np.ndarray:
        data, model, step = self.data, self.model, self._step
        data.qfrc_applied[:] = u
        for _ in range(self.substeps):
            step(model, data)
        self._read()
        return self._s

    def physical_state(self) -> np.ndarray:
        return self._s

    def state(self) -> PlantState:
        return PlantState(self._q.copy(), self._v.copy(), np.zeros(0))


__all__ = ["MuJoCoPlant", "mjcf"]
