"""The built-in controller's step for N runs at once (:func:`taskspace.simulate_batch`).

:class:`BatchController` computes, for every run of a lock-step batch, what
:meth:`taskspace.TaskSpaceController.step` computes for that run alone (the law in
:mod:`taskspace.controller`), with the same floating-point operations in the same order:

* element-wise numpy operations (``e = x_d − x``, ``ė = ẋ_d − J q̇``, ``∫e += e dt``, the
  motor model, the clips) give the same bits on an (N, ·) array as on each row;
* the small products (``J q̇``, the PID's ``[kp kd ki]·[e; ė; ∫e]``, ``Jᵀ f``) are stacked
  ``np.matmul`` calls, one BLAS matrix-vector product per run, as in the serial step
  (a single matrix-matrix product over the batch would sum in another order);
* ``g(q)`` of a model shared by the batch is one ``pin.rneaInParallel(q, 0, 0)`` call
  (the same recursion as ``computeGeneralizedGravity``, bit for bit);
* what is rare or cannot be stacked is done per run by the run's own objects: J(q)
  (a frame Jacobian per run), the mappings other than Jᵀ (``mapping.task_to_joint``), a
  camera dropout, and the joint limits whenever they may act (the run's own
  :class:`~taskspace.limits.LimitShaper`).

The limits' brake needs ``q̈ = ABA(q, q̇, τ)`` of the model. It is computed for the batch
with ``pin.abaInParallel``, whose world-frame recursion differs from ``pin.aba``'s local
one in the last bits (~1e-13), so it only *screens*: a run whose speed would come within a
margin (1e-8 relative) of its window, or any joint within its position zone on a redundant
arm, is handed to its own shaper, which decides exactly as in a serial run.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .controller import TaskSpaceController
from .limits import POSITION_TIME_PERIODS, VELOCITY_PERIODS, LimitShaper
from .mappings import Transpose

_LWA = pin.LOCAL_WORLD_ALIGNED
_SCREEN = 1e-8  # relative margin of the batched limit screen (module docstring)


def _stack(rows: Sequence[np.ndarray | float], nv: int) -> np.ndarray:
    """The rows (each an (nv,) array or a scalar for every joint) as an (N, nv) array."""
    if all(isinstance(r, np.ndarray) and r.shape == (nv,) for r in rows):
        return np.array(rows, dtype=float)  # the common case, without a broadcast per row
    return np.array([np.broadcast_to(np.asarray(r, dtype=float), (nv,)) for r in rows])


class BatchController:
    """N :class:`~taskspace.TaskSpaceController` steps in one pass (module docstring).

    ``controllers`` have been ``reset`` for their plants and share the layout checked by
    :func:`taskspace.batch.controller_key` (task rows, gains kind, mapping kind, gravity,
    damping, limits and drive). The controllers' PID state and step counters are written
    back by :meth:`write_back`.
    """

    def __init__(self, controllers: Sequence[TaskSpaceController], dt: float) -> None:
        self.ctrls = list(controllers)
        c0 = self.ctrls[0]
        n, arm = len(self.ctrls), c0.arm
        m, nv = arm.task_dim, arm.nv
        self.dt, self.nv = dt, nv
        self.rows = arm.rows.index
        self.jacobian_rows = arm.jacobian_index  # of Pinocchio's J, (6,) for one joint
        self.kin = [(c.arm.model, c.arm.data, c.arm.ee_id) for c in self.ctrls]
        self.state = np.zeros((n, 3, m))  # per run: the PID's rows [e; ė; ∫e]
        self.E, self.Ed, self.I = self.state[:, 0], self.state[:, 1], self.state[:, 2]
        self.scalar = c0.pid._scalar
        gains = np.array([c.pid._gains for c in self.ctrls])
        self.gains = gains[:, None, :] if self.scalar else gains  # (N, 1, 3) or (N, 3, m)
        self.conditional = np.array([c.pid._conditional for c in self.ctrls])
        limits = [c.pid.integral_limit for c in self.ctrls]
        self.ilimit = (
            None
            if all(x is None for x in limits)
            else _stack([np.inf if x is None else x for x in limits], m)
        )
        self.transpose = all(type(c.mapping) is Transpose for c in self.ctrls)
        self.gravity = c0.gravity
        self.pool = None
        if self.gravity and all(c.arm.model == arm.model for c in self.ctrls):
            self.pool = pin.ModelPool(arm.model, 1)
        self.damped = c0._damped
        self.D = _stack([c.joint_damping for c in self.ctrls], nv) if self.damped else None
        self.shapers: list[LimitShaper] | None = None
        self.aba_pool: pin.ModelPool | None = None
        if c0._shaper is not None:
            self.shapers = [c._shaper for c in self.ctrls if c._shaper is not None]
            if all(s.arm.model == c0._shaper.arm.model for s in self.shapers):
                self.aba_pool = pin.ModelPool(c0._shaper.arm.model, 1)
        motors = [c._motor_arrays for c in self.ctrls]
        self.motors = None
        if motors[0] is not None:
            self.motors = tuple(
                _stack([getattr(mo, f) for mo in motors], nv)
                for f in ("reflected_friction", "torque_gain", "resistance", "back_emf_gain")
            )
            self.vmax = _stack([mo.max_voltage for mo in motors if mo is not None], nv)
        self.saturated = np.zeros(n, dtype=bool)
        self.ratio = np.ones(n)
        self.effort = np.ones(n)
        self.J = np.zeros((n, m, nv))
        self.Jv = np.zeros((n, m, 1))
        self.f = np.zeros((n, 1, m))
        self.tau = np.zeros((n, nv))
        self.codes = np.zeros((n, nv), dtype=np.int8)
        self.k = 0

    # ------------------------------------------------------------------ the step
    def step(
        self,
        live: Sequence[int],
        Q: np.ndarray,
        V: np.ndarray,
        X: np.ndarray,
        ref_x: np.ndarray,
        ref_xd: np.ndarray,
        jacobians: bool = True,
    ) -> tuple[np.ndarray, dict[int, Exception]]:
        """The commands (N, nv) of the runs ``live`` at measured ``(q, q̇, x)``.

        ``jacobians=False``: the caller has already put J(q) of every live run in
        :attr:`J` (the lock-step loop does, in its measurement pass). Returns the command
        array (rows of other runs are meaningless) and the runs whose controller raised
        (e.g. :class:`~taskspace.SingularJacobianError` from J⁻¹).
        """
        raised: dict[int, Exception] = {}
        if jacobians:
            self._jacobians(live, Q, X)
        E, Ed, dt = self.E, self.Ed, self.dt
        np.subtract(ref_x, X, out=E)
        np.matmul(self.J, V[:, :, None], out=self.Jv)
        np.subtract(ref_xd, self.Jv[:, :, 0], out=Ed)
        f = self._pid(dt)
        tau = self._map(live, f, raised)
        bias: np.ndarray | float = 0.0
        if self.gravity:
            g = self._gravity(live, Q)
            tau += g
            bias = g
        if self.D is not None:
            damping = self.D * V
            tau -= damping
            bias = bias - damping
        self.codes[:] = 0
        if self.shapers is not None:
            self._limits(live, Q, V, tau, bias, raised)
            for i in map(int, np.flatnonzero(self.codes.any(axis=1))):
                if i in live and i not in raised:
                    self.ctrls[i]._events.append((self.k, self.codes[i].copy()))
        self.k += 1
        self.tau = tau
        if self.motors is None:
            if self.shapers is not None:
                self.ratio[:] = self.effort
                self.saturated[:] = self.effort < 1.0
            return tau, raised
        return self._voltage(tau, V), raised

    def _jacobians(self, live: Sequence[int], Q: np.ndarray, X: np.ndarray) -> None:
        """Model J(q) per run; a camera dropout (NaN in x) uses the model FK for x and J."""
        J, rows, kin, jac = self.J, self.jacobian_rows, self.kin, pin.computeFrameJacobian
        for i in live:
            model, data, ee = kin[i]
            J[i] = jac(model, data, Q[i], ee, _LWA)[rows]
        for i in map(int, np.flatnonzero(~np.isfinite(X).all(axis=1))):
            if i in live:
                X[i], J[i] = self.ctrls[i].arm.task_position_and_jacobian(Q[i])

    def _pid(self, dt: float) -> np.ndarray:
        """``∫e += e dt`` (conditional anti-windup), then ``f = kp e + kd ė + ki ∫e``."""
        E, I = self.E, self.I
        step = E * dt
        hold = self.saturated & self.conditional
        if hold.any():  # integrate only where the step unwinds |∫e| (as PID.update)
            step[hold[:, None] & (step * I > 0.0)] = 0.0
        I += step
        if self.ilimit is not None:
            np.clip(I, -self.ilimit, self.ilimit, out=I)
        if self.scalar:
            np.matmul(self.gains, self.state, out=self.f)
            return self.f[:, 0]
        return np.add.reduce(self.gains * self.state, axis=1)

    def _map(self, live: Sequence[int], f: np.ndarray, raised: dict[int, Exception]) -> np.ndarray:
        if self.transpose:  # τ = Jᵀ f = f J, one matrix-vector product per run
            out = np.matmul(f[:, None, :], self.J)
            return out[:, 0]
        tau = np.zeros((len(self.ctrls), self.nv))
        J = self.J
        for i in live:
            try:
                tau[i] = self.ctrls[i].mapping.task_to_joint(J[i], f[i].copy())
            except Exception as err:  # e.g. SingularJacobianError: this run stops here
                raised[i] = err
        return tau

    def _gravity(self, live: Sequence[int], Q: np.ndarray) -> np.ndarray:
        n = len(self.ctrls)
        if self.pool is not None:
            g = np.zeros((self.nv, n), order="F")
            zero = np.zeros((self.nv, n), order="F")
            pin.rneaInParallel(1, self.pool, np.asfortranarray(Q.T), zero, zero, g)
            return np.ascontiguousarray(g.T)
        g = np.zeros((n, self.nv))
        for i in live:
            model, data, _ = self.kin[i]
            g[i] = pin.computeGeneralizedGravity(model, data, Q[i])
        return g

    def _limits(
        self,
        live: Sequence[int],
        Q: np.ndarray,
        V: np.ndarray,
        tau: np.ndarray,
        bias: np.ndarray | float,
        raised: dict[int, Exception],
    ) -> None:
        """The joint limits: a batched screen, then each flagged run's own shaper."""
        assert self.shapers is not None
        s0, dt = self.shapers[0], self.dt
        self.effort[:] = 1.0
        shape = np.zeros(len(self.ctrls), dtype=bool)
        if s0._on:
            theta = Q[:, s0._q_all]
            if s0.redundant and s0._pos_v.size:
                near = (theta[:, s0._pos_v] < s0._lo_in) | (theta[:, s0._pos_v] > s0._hi_in)
                shape |= near.any(axis=1)
            inv_tp = 1.0 / (POSITION_TIME_PERIODS * dt)
            v_max = np.minimum(s0._vel, (s0._hi_all - theta) * inv_tp)
            v_min = np.maximum(s0._neg_vel, (s0._lo_all - theta) * inv_tp)
            a = self._accelerations(live, Q, V, tau)
            reach = V + (VELOCITY_PERIODS * dt) * a
            margin = _SCREEN * (1.0 + np.abs(reach) + np.abs(V))
            shape |= ((reach > v_max - margin) | (reach < v_min + margin)).any(axis=1)
        clip = (np.abs(tau) > s0._eff).any(axis=1) if s0._eff_on else np.zeros_like(shape)
        for i in map(int, np.flatnonzero(shape | clip)):
            if i not in live or i in raised:
                continue
            sh = self.shapers[i]
            sh.codes[:] = 0
            t_i = tau[i].copy()
            if shape[i]:
                t_i = sh.shape(Q[i].copy(), V[i].copy(), t_i, self.J[i].copy(), dt)
            b_i = bias if isinstance(bias, float) else bias[i].copy()
            t_i, self.effort[i] = sh.clip(t_i, b_i)
            tau[i] = t_i
            self.codes[i] = sh.codes

    def _accelerations(
        self, live: Sequence[int], Q: np.ndarray, V: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """Model ``q̈ = ABA(q, q̇, τ)`` of the batch (screening only: see the module)."""
        assert self.shapers is not None
        if self.aba_pool is not None:
            a = np.zeros((self.nv, len(self.ctrls)), order="F")
            f = np.asfortranarray
            pin.abaInParallel(1, self.aba_pool, f(Q.T), f(V.T), f(tau.T), a)
            return a.T
        a = np.zeros_like(tau)
        for i in live:
            sh = self.shapers[i]
            a[i] = pin.aba(sh.arm.model, sh._data, Q[i], V[i], tau[i])
        return a

    def _voltage(self, tau: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``i* = (τ + N² Bm q̇)/(N Km)``, ``u = R i* + Kb N q̇``, clipped to ±max_voltage."""
        assert self.motors is not None
        bf, kt, r, kb = self.motors
        current = (tau + bf * V) / kt
        u = r * current + kb * V
        mag = np.abs(u)
        over = mag > self.vmax
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(over, self.vmax / mag, np.inf).min(axis=1)
        ratio = np.minimum(1.0, share)
        np.clip(u, -self.vmax, self.vmax, out=u)
        if self.shapers is not None:
            ratio = np.minimum(ratio, self.effort)
        self.ratio[:] = ratio
        self.saturated[:] = ratio < 1.0
        return u

    # ------------------------------------------------------------------ after the run
    def write_back(self, steps: Sequence[int]) -> None:
        """Leave each controller as its own run would: PID state, counters, last J and τ."""
        for i, c in enumerate(self.ctrls):
            c.pid._state[:] = self.state[i]
            c._k = steps[i]
            c._saturated = bool(self.saturated[i])
            c._ratio = float(self.ratio[i])
            c._effort_ratio = float(self.effort[i])
            c._J = self.J[i].copy()
            c._tau = self.tau[i].copy()


__all__ = ["BatchController"]
