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


_ON_STOP = 1e-9  # [rad or m] a joint this close to its limit, at rest, sits on its stop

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
        self._damped = phys.has_damping
        self.nt = nv if (ni or self._damped) else 0  # a torque slot in the buffers
        self._friction = phys.has_friction
        self._friction_joints = np.flatnonzero(phys.friction > 0)
        self._tau_c = np.zeros(nv)
        self.impulses = Impulses(phys, h, self.minv, self._tau_c)
        self._stops = phys.has_stops
        self._near_stop = False  # the last period ended close to a stop: go substep-wise
        self._clear = False  # the current state is provably clear of every stop
        if self._stops:  # |q - mid| < half_in: farther than 2·_ON_STOP from both limits
            mid, half = 0.5 * (phys.upper + phys.lower), 0.5 * (phys.upper - phys.lower)
            self._stop_mid = mid
            self._stop_half_in = half - (2.0 * _ON_STOP + 1e-12 * (1.0 + np.abs(mid) + half))
            self._stop_gap = np.empty(len(phys.stop_q))
            self._stop_inside = np.empty(len(phys.stop_q), dtype=bool)
        if self.m is not None and integrator == "rk4":
            tau_e = float(np.min(self.m.inductance / self.m.resistance))
            if h > 2.5 * tau_e:
                raise ParameterError(
                    f"integrator='rk4' is explicit in the motor current and unstable for a "
                    f"substep h = {h:g} s > 2.5 L/R = {2.5 * tau_e:g} s; use more substeps or "
                    f"integrator='semi-implicit' (exact in the current)"
                )
        # buffer layout: q, v, i, qm, vm, tau, u, a (tau and u only with motors)
        nt = self.nt
        sizes = {"q": nq, "v": nv, "i": ni, "qm": nq, "vm": nv, "tau": nt, "u": nt, "a": nv}
        self.sl: dict[str, slice] = {}
        start = 0
        for key, size in sizes.items():
            self.sl[key] = slice(start, start + size)
            start += size
        self.nw = start
        self.nout = self.sl["a"].start  # entries produced by G
        self.ns = nq + nv + ni  # the physical state q, v, i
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
        self._coef = None if self.m is None else self._motor_coefficients()  # fixed for h
        self._fast = is_additive(model) and integrator == "semi-implicit" and self.fd is pin.aba
        self._locked: dict[bytes, tuple[pin.Model, pin.Data]] = {}
        self._limited = self.m is not None and bool(np.isfinite(self.m.max_current).any())
        self._lockable = self._fast and self._stops and not self._friction and not self._limited
        self.u = np.zeros(nv)
        self._a_prev = np.zeros(nv)
        self._saved = np.zeros(self.nw)
        self._primed = False
        self.a_slot = self.sl["a"]
        if self._fast:
            self._build_matrices()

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

    # ------------------------------------------------------------------ linear part
    def _motor_coefficients(self) -> tuple[np.ndarray, ...]:
        """``E = e^{-hR/L}``, ``F`` = mean of ``e^{-Rt/L}`` over the substep, gains."""
        assert self.m is not None
        m, h = self.m, self.h
        lam_h = h * m.resistance / m.inductance
        E = np.exp(-lam_h)
        F = -np.expm1(-lam_h) / lam_h
        # τ = Kt F i - (Kt (1-F) Kv / R + D) v_m + Kt (1-F) / R u
        tau_i = m.torque_gain * F
        tau_v = -(m.torque_gain * (1.0 - F) * m.back_emf_gain / m.resistance + m.reflected_friction)
        tau_u = m.torque_gain * (1.0 - F) / m.resistance
        return E, F, tau_i, tau_v, tau_u

    def _build_matrices(self) -> None:
        """``G`` (stored transposed, for ``w @ GT``) and ``TT`` (``τ = w @ TT``), for h."""
        s, h, nv = self.sl, self.h, self.nv
        eye = np.eye(nv)
        G = np.zeros((self.nout, self.nw))
        G[s["q"], s["q"]] = eye
        G[s["q"], s["v"]] = h * eye
        G[s["q"], s["a"]] = 0.5 * h * h * eye
        G[s["v"], s["v"]] = eye
        G[s["v"], s["a"]] = h * eye
        G[s["qm"]] = G[s["q"]] + 0.5 * h * G[s["v"]]
        G[s["vm"]] = G[s["v"]]
        G[s["vm"], s["a"]] += 0.5 * h * eye
        TT = np.zeros((self.nw, nv))  # τ of a buffer = w @ TT (motors or damping)
        if self.m is None and self._damped:  # τ = u - D q̇ (trapezoidal, see joint_physics)
            D = np.diag(self.physics.damping)
            G[s["u"], s["u"]] = eye
            G[s["tau"]] = -D @ G[s["v"]]
            G[s["tau"], s["u"]] += eye
            TT[s["v"]] = -D
            TT[s["u"]] = eye
        if self.m is not None:
            m = self.m
            assert self._coef is not None
            E, _, tau_i, tau_v, tau_u = self._coef
            G[s["i"], s["i"]] = np.diag(E)
            G[s["i"], s["vm"]] = np.diag(-(1.0 - E) * m.back_emf_gain / m.resistance)
            G[s["i"], s["u"]] = np.diag((1.0 - E) / m.resistance)
            G[s["u"], s["u"]] = eye  # the held input is carried to the next substep
            G[s["tau"]] = tau_i[:, None] * G[s["i"]] + tau_v[:, None] * G[s["vm"]]
            G[s["tau"], s["u"]] += np.diag(tau_u)
            TT[s["i"]] = np.diag(tau_i)
            TT[s["vm"]] = np.diag(tau_v)
            TT[s["u"]] = np.diag(tau_u)
            if self._damped:
                D = np.diag(self.physics.damping)
                G[s["tau"]] -= D @ G[s["v"]]
                TT[s["v"]] = -D
        self.GT = np.ascontiguousarray(G.T)
        self.TT = TT
        self._loop_constants = (
            self.model,
            self.data,
            pin.aba,
            np.dot,
            self.GT,
            self.a_slot,
            self.substeps,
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

    def _clear_of_stops(self) -> bool:
        """Is every joint farther than ``2 _ON_STOP`` from both its limits?

        A cheap exact pre-test: then no joint has crossed a stop (:meth:`_crossed_a_stop`)
        or sits on one (:meth:`_resting`), whatever the rounding of ``|q - mid|``, which the
        margin's ``1e-12 (1 + |mid| + half)`` covers many times over.
        """
        q, gap = self.views[self.cur][0], self._stop_gap
        np.subtract(
            q if self.impulses._all_stops else q[self.physics.stop_q], self._stop_mid, out=gap
        )
        np.abs(gap, out=gap)
        return bool(np.less(gap, self._stop_half_in, out=self._stop_inside).all())

    def _resting(self) -> np.ndarray | None:
        """Stops (a mask over ``physics.stop_*``) whose joint sits on its limit at rest."""
        p, (q, v) = self.physics, self.views[self.cur][:2]
        qs, vs = q[p.stop_q], v[p.stop_v]
        mask = (vs == 0.0) & ((qs >= p.upper - _ON_STOP) | (qs <= p.lower + _ON_STOP))
        return mask if mask.any() else None

    def _advance_locked(self, u: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """A period with the joints resting on their stops held there (a resting contact).

        The fast scheme runs on a copy of the model whose resting joints carry a huge
        armature ``A`` (1e9 × the largest ``M_ii``): they stay put to ~1e-9 and the others
        move as with those joints locked. The sign of a held joint's tiny drift is the sign
        of the force on it: outwards, the stop holds (the joint is put back at rest where it
        was); inwards, the joint leaves its stop, and, as when another joint crosses a stop,
        the period is redone substep by substep with the impulses (:meth:`_advance_hooked`),
        so the joint leaves at the right substep.
        """
        p, cur0 = self.physics, self.cur
        self._saved[:] = self.bufs[cur0]
        model, data = self._locked_model(mask)
        self._advance_fast(u, model, data)
        w, (q, v, _, qm, vm, tau, _, _) = self.bufs[self.cur], self.views[self.cur]
        qs = q[p.stop_q]
        vs = v[p.stop_v]
        on_up = mask & (qs >= p.upper - _ON_STOP) & (vs >= 0.0)
        on_low = mask & (qs <= p.lower + _ON_STOP) & (vs <= 0.0)
        held = on_up | on_low
        crossed = ((qs > p.upper) | (qs < p.lower)) & ~mask
        if crossed.any() or (mask & ~held).any():  # a stop hit, or a held joint released
            self.cur = cur0
            self.bufs[cur0][:] = self._saved
            return self._advance_hooked(u)
        if held.any():  # pushed outwards: back where it rested (never moved inwards)
            iq, iv = p.stop_q[held], p.stop_v[held]
            q[iq] = qm[iq] = self._saved[self.sl["q"]][iq]
            v[iv] = vm[iv] = 0.0
        if self.nt:
            np.dot(w, self.TT, tau)
        self._near_stop = True
        return self._phys[self.cur]

    def _locked_model(self, mask: np.ndarray) -> tuple[pin.Model, pin.Data]:
        key = mask.tobytes()
        if key not in self._locked:
            model = self.model.copy()
            scale = float(np.max(np.diag(pin.crba(model, self.data, self.q))))
            armature = np.asarray(model.armature, dtype=float).copy()
            armature[self.physics.stop_v[mask]] += 1e9 * max(scale, 1e-12)
            model.armature = armature
            self._locked[key] = (model, model.createData())
        return self._locked[key]

    def _crossed_a_stop(self) -> bool:
        p, q = self.physics, self.views[self.cur][0]
        qs = q[p.stop_q]
        return bool((qs > p.upper).any() or (qs < p.lower).any())

    def _advance_hooked(self, u: np.ndarray) -> np.ndarray:
        """The fast scheme one substep at a time, with the friction and stop impulses.

        Used for a period that a plain fast pass would end beyond a stop, while a joint
        stays near a stop, and for arms with Coulomb friction. The sliding friction
        ``-F sign(q̇_n)`` is added to the substep's torque; where a frictional joint is
        stuck or would reverse, or a joint would cross a stop, the velocity after the
        substep is replaced by :func:`~taskspace.impulses.project_velocities`' and
        the acceleration slot by ``(q̇_{n+1} - q̇_n)/h``, so ``G`` carries on consistently
        (``q_{n+1} = q_n + (h/2)(q̇_n + q̇_{n+1})``).
        """
        cur, h, n = self.cur, self.h, self.substeps
        model, data, GT, TT, a_slot = self.model, self.data, self.GT, self.TT, self.a_slot
        friction, tau_c = self.physics.friction, self._tau_c
        needed, velocity = self.impulses.needed, self.impulses.velocity
        if self.nt:
            self.views[cur][6][:] = u
            np.dot(self.bufs[cur], TT, self.views[cur][5])
        for _ in range(n):
            w, (q, v, _, qm, vm, tau, _, _) = self.bufs[cur], self.views[cur]
            tau_in = tau if self.nt else u
            if self._friction:
                np.multiply(-friction, np.sign(v), out=tau_c)
                tau_in = tau_in + tau_c
            a = pin.aba(model, data, qm, vm, tau_in)
            v_next = v + h * a
            impulse = needed(q, v, v_next)
            if impulse:
                a_smooth = a
                v_new = velocity(model, data, qm, q, v, v_next)
                a = (v_new - v) * (1.0 / h)
            w[a_slot] = a
            cur ^= 1
            nxt, head = self.bufs[cur], self.views[cur][7]
            np.dot(w, GT, head)
            if impulse:
                # the next midpoint velocity extrapolates the smooth acceleration (not the
                # impulse's), zero for a joint the impulses stopped
                self.views[cur][4][:] = v_new + (0.5 * h) * np.where(v_new == 0.0, 0.0, a_smooth)
                if self.m is not None:
                    np.dot(nxt, TT, self.views[cur][5])
                if self.m is None and not v.any() and not v_new.any():
                    break  # held still under a held torque: the other substeps are this one
            if self._limited:
                assert self.m is not None
                i = self.views[cur][2]
                np.clip(i, -self.m.max_current, self.m.max_current, out=i)
                np.dot(nxt, TT, self.views[cur][5])
        self.cur = cur
        if self._stops:
            p, (q, v) = self.physics, self.views[cur][:2]
            margin = np.abs(v[p.stop_v]) * (2.0 * h * n) + 1e-6
            qs = q[p.stop_q]
            self._near_stop = bool((qs > p.upper - margin).any() or (qs < p.lower + margin).any())
        return self._phys[cur]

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

    def _derivative(self, q: np.ndarray, v: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, ...]:
        """RK4's right-hand side (damping explicit, sliding friction held over the substep)."""
        tau = self._tau_c - self.physics.damping * v
        if self.m is None:
            a = self.fd(self.model, self.data, q, v, self.u + tau)
            return v, a, i
        m = self.m
        tau += m.torque(i, v)
        a = self.fd(self.model, self.data, q, v, tau)
        di = m.di_dt(self.u, i, v)
        return v, a, di

    def _substep_general(self) -> None:
        """One substep on any joints (``pin.integrate``), with friction and stops.

        The smooth step (the default scheme or RK4, with the sliding friction
        ``-F sign(q̇_n)`` as a torque) gives ``v_free``. If a frictional joint is stuck or
        would reverse, or a joint would cross a stop, the friction and stop impulses are
        found instead (:func:`~taskspace.impulses.project_velocities`) and the
        position follows the trapezoidal rule with the corrected velocity.
        """
        q, v, i = self.views[self.cur][:3]
        h, model = self.h, self.model
        tau_c = self._tau_c
        if len(self._friction_joints):
            np.multiply(-self.physics.friction, np.sign(v), out=tau_c)
        q_old, v_old = q.copy(), v.copy()
        if self.integrator == "rk4":
            self._substep_rk4(q, v, i)
            q_at, a = q_old, None
        else:
            q_at = qm = pin.integrate(model, q, 0.5 * h * v)
            vm = v + 0.5 * h * self._a_prev
            tau = tau_c - self.physics.damping * v
            if self.m is None:
                tau += self.u
            else:
                assert self._coef is not None
                E, _, tau_i, tau_v, tau_u = self._coef
                tau += tau_i * i + tau_v * vm + tau_u * self.u
                m = self.m
                i[:] = E * i + (1.0 - E) * (self.u - m.back_emf_gain * vm) / m.resistance
            a = self.fd(model, self.data, qm, vm, tau)
            v[:] = v + h * a
            q[:] = pin.integrate(model, q_old, 0.5 * h * (v_old + v))
            self._a_prev[:] = a
        if self.impulses.needed(q_old, v_old, v):
            v[:] = self.impulses.velocity(model, self.data, q_at, q_old, v_old, v.copy())
            q[:] = pin.integrate(model, q_old, 0.5 * h * (v_old + v))
        if self._limited:
            assert self.m is not None
            np.clip(i, -self.m.max_current, self.m.max_current, out=i)

    def _substep_rk4(self, q: np.ndarray, v: np.ndarray, i: np.ndarray) -> None:
        h, model = self.h, self.model
        k1 = self._derivative(q, v, i)
        k2 = self._derivative(
            pin.integrate(model, q, 0.5 * h * k1[0]), v + 0.5 * h * k1[1], i + 0.5 * h * k1[2]
        )
        k3 = self._derivative(
            pin.integrate(model, q, 0.5 * h * k2[0]), v + 0.5 * h * k2[1], i + 0.5 * h * k2[2]
        )
        k4 = self._derivative(pin.integrate(model, q, h * k3[0]), v + h * k3[1], i + h * k3[2])
        dq, dv, di = (
            (a + 2.0 * b + 2.0 * c + d) / 6.0 for a, b, c, d in zip(k1, k2, k3, k4, strict=True)
        )
        q[:] = pin.integrate(model, q, h * dq)
        v += h * dv
        i += h * di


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
