"""One control period of the plant's dynamics, on preallocated buffers (:class:`Stepper`).

The integration scheme (semi-implicit, exact in the motor current; or RK4) is described in
:mod:`taskspace.plant`. The stepper takes arrays (the Pinocchio model and the motors'
:class:`~taskspace.motor.MotorArrays`), not a :class:`~taskspace.Plant`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._drive import plant_output
from .errors import ParameterError
from .impulses import Impulses
from .joint_physics import JointPhysics, dynamics_functions, no_physics
from .motor import MotorArrays
from .stepper_contact import (
    StopPretest,
    advance_hooked,
    advance_locked,
    clear_of_stops,
    crossed_a_stop,
    resting,
)
from .stepper_general import substep_general
from .stepper_linear import buffer_slices, motor_coefficients, scheme_matrices

MOTOR_SUBSTEP = 5e-4
"""Longest default physics substep [s] for voltage-driven plants (2 per 1 ms period).

The current is integrated exactly over a substep, so ``L/R`` does not limit ``h``; the
geared arm's mechanics does, second order in ``h``. ``benchmarks/substeps.py`` (reference
200 substeps): with 2 substeps of 0.5 ms the paper case (l₂ = 5 m, set 2, Jᵀ + g) has its
peak tracking error 0.33 % (1 µm) below the converged one, the Panda with paper motors
0.014 %; 10 substeps (the former default) 0.013 % and 0.0005 %."""
TORQUE_SUBSTEP = 1e-4
"""Longest default physics substep [s] for torque-driven plants.

Chosen for accuracy: 1 s of unactuated fall of iiwa14 from
``q0 = (0.4, 0.6, -0.3, -1, 0.5, 0.8, -0.2)`` is 4.7e-2 rad off a converged RK4 reference
with one 1 ms substep and 4.7e-4 rad with 0.1 ms (the scheme is second order: the error
falls as h²). RK4 at 1 ms would be 2e-6 rad off but costs four ABA calls and cannot
carry the stick–slip friction and stops inside its stages; ten fast substeps cost about
ten ABA calls (``benchmarks/physics.py``)."""


def default_substeps(plant: object, dt: float) -> int:
    """Substeps per control period: ``h <= 0.5 ms`` with motors (at least 2), else ``h <= 0.1 ms``.

    ``plant`` is anything with ``output`` (a :class:`~taskspace.Plant`, a plant of
    :mod:`taskspace.plants`); ``dt`` is the control period [s].
    """
    if plant_output(plant) == "voltage":
        return max(2, math.ceil(dt / MOTOR_SUBSTEP - 1e-9))
    return max(1, math.ceil(dt / TORQUE_SUBSTEP - 1e-9))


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


def is_additive(model: pin.Model) -> bool:
    """Is ``pin.integrate`` plain addition on every joint (revolute and prismatic only)?"""
    return all(j.shortname() in _ADDITIVE_JOINTS for j in model.joints[1:])


def _check_rk4_substep(m: MotorArrays, h: float) -> None:
    """RK4 is explicit in the current: stable only for ``h <= 2.5 L/R``."""
    tau_e = float(np.min(m.inductance / m.resistance))
    if h > 2.5 * tau_e:
        raise ParameterError(
            f"integrator='rk4' is explicit in the motor current and unstable for a "
            f"substep h = {h:g} s > 2.5 L/R = {2.5 * tau_e:g} s; use more substeps or "
            f"integrator='semi-implicit' (exact in the current)"
        )


def check_integrator(name: str) -> str:
    if name not in INTEGRATORS:
        raise ParameterError(f"integrator must be one of {INTEGRATORS}, got {name!r}")
    return name


class Stepper:
    """Integrates a plant over one control period in ``substeps`` substeps of ``h``.

    Takes arrays, not a plant: ``model`` is the true arm's Pinocchio model (its
    ``armature`` already holding ``N² Jm``), ``motors`` the joint-side
    :class:`~taskspace.motor.MotorArrays` of a voltage-driven plant or ``None`` for a
    torque drive (:meth:`taskspace.Plant.stepper` builds one from a plant).

    The state lives in two ping-pong buffers ``w = [q | v | i | q_m | v_m | τ | u | q̈]``
    (``q_m, v_m`` the extrapolated midpoint state, ``τ`` the substep's joint torque, ``u``
    the voltages held over the period; ``i``, ``τ`` and ``u`` are empty for a torque-driven
    plant, whose held torque is passed to ABA as it is). One substep of the default scheme
    is

        w[q̈] = ABA(q_m, v_m, τ);  w_next[:-nv] = w @ GT

    with ``G`` the linear rest of the scheme (including the next substep's midpoint and
    torque, and ``u`` carried over). :meth:`advance` runs the substeps in pairs, one ABA
    call and one matrix-vector product each, on preallocated views. Continuous or
    spherical joints (``pin.integrate`` not additive) and ``integrator="rk4"`` go through
    :meth:`_substep_general` instead.
    """

    def __init__(
        self,
        model: pin.Model,
        motors: MotorArrays | None,
        h: float,
        substeps: int,
        integrator: str = "semi-implicit",
        physics: JointPhysics | None = None,
    ):
        self.h, self.substeps = h, int(substeps)
        self.integrator = check_integrator(integrator)
        phys = self.physics = no_physics(model.nv) if physics is None else physics
        if phys.has_damping and integrator == "semi-implicit":  # trapezoidal damping
            model = model.copy()
            model.armature = np.asarray(model.armature) + 0.5 * h * phys.damping
        self.model, self.data = model, model.createData()
        self.fd, self.minv = dynamics_functions(model)
        nq, nv = model.nq, model.nv
        ni = nv if motors is not None else 0
        self.nq, self.nv, self.ni = nq, nv, ni
        self.m = motors
        if motors is not None and integrator == "rk4":
            _check_rk4_substep(motors, h)
        self._damped = phys.has_damping
        self.nt = nv if (ni or self._damped) else 0  # a torque slot in the buffers
        self._friction = phys.has_friction
        self._friction_joints = np.flatnonzero(phys.friction > 0)
        self._tau_c = np.zeros(nv)  # the sliding friction -F sign(q̇_n) of a substep
        self.impulses = Impulses(phys, h, self.minv, self._tau_c)
        self._stops = phys.has_stops
        self._near_stop = False  # the last period ended close to a stop: go substep-wise
        self._clear = False  # the current state is provably clear of every stop
        self._pretest = StopPretest(phys.lower, phys.upper)
        self._allocate()
        self._coef = None if motors is None else motor_coefficients(motors, h)  # fixed for h
        self._fast = is_additive(model) and integrator == "semi-implicit" and self.fd is pin.aba
        self._locked: dict[bytes, tuple[pin.Model, pin.Data]] = {}
        self._limited = motors is not None and bool(np.isfinite(motors.max_current).any())
        self._lockable = self._fast and self._stops and not self._friction and not self._limited
        self.u = np.zeros(nv)
        self._a_prev = np.zeros(nv)
        self._primed = False
        if self._fast:
            self._build_matrices()

    def _allocate(self) -> None:
        """The two ping-pong buffers, their slot views and the fast loop's plans."""
        self.sl, self.nw = buffer_slices(self.nq, self.nv, self.ni, self.nt)
        self.nout = self.sl["a"].start  # entries produced by G
        self.ns = self.nq + self.nv + self.ni  # the physical state q, v, i
        self.a_slot = self.sl["a"]
        self.bufs = [np.zeros(self.nw), np.zeros(self.nw)]
        self.views = [self._views(b) for b in self.bufs]
        self._phys = [b[: self.ns] for b in self.bufs]
        # per current buffer c: (w, q_m, v_m, τ, u, head) of c, (w, q_m, v_m, τ, head) of 1 - c
        self._plans = [
            (
                self.bufs[c],
                *self.views[c][3:],
                self.bufs[1 - c],
                *self.views[1 - c][3:6],
                self.views[1 - c][7],
            )
            for c in (0, 1)
        ]
        self.cur = 0
        self._saved = np.zeros(self.nw)

    def _build_matrices(self) -> None:
        """``GT`` and ``TT`` for ``h`` (:func:`~taskspace.stepper_linear.scheme_matrices`)."""
        damping = self.physics.damping if self._damped else None
        self.GT, self.TT = scheme_matrices(self.sl, self.h, self.nv, self.m, self._coef, damping)
        self._loop_constants = (
            self.model,
            self.data,
            pin.aba,
            np.dot,
            self.GT,
            self.a_slot,
            self.substeps,
        )

    def _views(self, b: np.ndarray) -> tuple[np.ndarray, ...]:
        s = self.sl
        return (
            b[s["q"]],
            b[s["v"]],
            b[s["i"]],
            b[s["qm"]],
            b[s["vm"]],
            b[s["tau"]],
            b[s["u"]],
            b[: self.nout],
        )

    # ------------------------------------------------------------------ state i/o
    def set_state(self, state: PlantState) -> None:
        """Load ``state``; the first :meth:`advance` computes its acceleration."""
        q, v, i, qm, vm, *_ = self.views[self.cur]
        q[:], v[:] = state.q, state.v
        if self.ni:
            i[:] = state.current
        self._a_prev[:] = 0.0
        self._primed = False
        self._clear = False
        if self._fast:
            qm[:] = q + 0.5 * self.h * v
            vm[:] = v

    def _prime(self) -> None:
        """First substep of a run: q̈ at the initial state seeds the midpoint velocity."""
        q, v, i, _, vm, *_ = self.views[self.cur]
        tau_now = self.u if self.m is None else self.m.torque(i, v)
        tau_now = tau_now - self.physics.damping * v
        self._a_prev[:] = self.fd(self.model, self.data, q, v, tau_now)
        if self._fast:
            vm[:] = v + 0.5 * self.h * self._a_prev
        self._primed = True

    def state(self) -> PlantState:
        q, v, i, *_ = self.views[self.cur]
        return PlantState(q.copy(), v.copy(), i.copy())

    def physical_views(self) -> tuple[np.ndarray, ...]:
        """Views ``(q, v, i)`` into the current buffer (valid until the next :meth:`advance`)."""
        return self.views[self.cur][:3]

    @property
    def q(self) -> np.ndarray:
        return self.views[self.cur][0]

    @property
    def v(self) -> np.ndarray:
        return self.views[self.cur][1]

    @property
    def current(self) -> np.ndarray:
        return self.views[self.cur][2]

    def physical_state(self) -> np.ndarray:
        """``[q, v, i]`` of the current buffer (a view)."""
        return self._phys[self.cur]

    # ------------------------------------------------------------------ stepping
    def advance(self, u: np.ndarray) -> np.ndarray:
        """Advance ``substeps`` substeps under the (already clipped) input ``u``.

        ``u`` must stay unchanged during the call (a torque-driven plant passes it to ABA
        as is). Returns :meth:`physical_state`, the view ``[q, v, i]`` of the new state.
        """
        if not self._fast:
            self.u[:] = u
            if not self._primed:
                self._prime()
            for _ in range(self.substeps):
                self._substep_general()
            return self._phys[self.cur]
        if not self._primed:
            self.u[:] = u
            self._prime()
        if self._lockable and not self._clear:
            resting = self._resting()
            if resting is not None:
                return self._advance_locked(u, resting)
        if self._friction or self._near_stop:
            self._clear = False
            return self._advance_hooked(u)
        if not self._stops:
            self._advance_fast(u)
            return self._phys[self.cur]
        self._saved[:] = self.bufs[self.cur]
        cur0 = self.cur
        self._advance_fast(u)
        self._clear = self._clear_of_stops()
        if not self._clear and self._crossed_a_stop():  # redo the period with the stops
            self.cur = cur0
            self.bufs[cur0][:] = self._saved
            return self._advance_hooked(u)
        return self._phys[self.cur]

    # the contact periods and stop tests live in stepper_contact, the general substep in
    # stepper_general; these methods keep the stepper's own names for them
    def _clear_of_stops(self) -> bool:
        return clear_of_stops(self)

    def _resting(self) -> np.ndarray | None:
        return resting(self)

    def _crossed_a_stop(self) -> bool:
        return crossed_a_stop(self)

    def _advance_locked(self, u: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return advance_locked(self, u, mask)

    def _advance_hooked(self, u: np.ndarray) -> np.ndarray:
        return advance_hooked(self, u)

    def _substep_general(self) -> None:
        substep_general(self)

    def _advance_fast(
        self, u: np.ndarray, model: pin.Model | None = None, data: pin.Data | None = None
    ) -> None:
        cur = self.cur
        w0, qm0, vm0, tau0, u0, head0, w1, qm1, vm1, tau1, head1 = self._plans[cur]
        if self.nt == 0:  # the held torque goes to ABA as it is
            tau0 = tau1 = u
        else:
            u0[:] = u
            np.dot(w0, self.TT, tau0)  # this substep's torque under the new input
            if self._limited:
                self._advance_limited()
                return
        model0, data0, aba, dot, GT, a, n = self._loop_constants
        model, data = (model0, data0) if model is None else (model, data)
        for _ in range(n >> 1):  # two substeps per pass: no buffer swap in the loop
            w0[a] = aba(model, data, qm0, vm0, tau0)
            dot(w0, GT, head1)
            w1[a] = aba(model, data, qm1, vm1, tau1)
            dot(w1, GT, head0)
        if n & 1:
            w0[a] = aba(model, data, qm0, vm0, tau0)
            dot(w0, GT, head1)
            cur ^= 1
            self.cur = cur

    def _advance_limited(self) -> None:
        """The substeps with a current limit: ``|i| <= max_current`` after each one."""
        assert self.m is not None
        model, data, aba, dot, GT, a = self.model, self.data, pin.aba, np.dot, self.GT, self.a_slot
        imax, TT, cur = self.m.max_current, self.TT, self.cur
        for _ in range(self.substeps):
            w, (_, _, _, qm, vm, tau, _, _) = self.bufs[cur], self.views[cur]
            w[a] = aba(model, data, qm, vm, tau)
            cur ^= 1
            _, _, i, _, _, tau, _, head = self.views[cur]
            dot(w, GT, out=head)
            np.minimum(np.maximum(i, -imax, out=i), imax, out=i)
            dot(self.bufs[cur], TT, out=tau)
        self.cur = cur


__all__ = [
    "INTEGRATORS",
    "MOTOR_SUBSTEP",
    "TORQUE_SUBSTEP",
    "PlantState",
    "Stepper",
    "check_integrator",
    "default_substeps",
    "is_additive",
]
