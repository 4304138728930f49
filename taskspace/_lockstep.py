"""The lock-step loop of :func:`taskspace.simulate_batch`: N runs, one control period at a time.

Each run keeps its own serial objects (the :class:`~taskspace.stepper.Stepper`, the log
and its task kinematics, the sensors, the controller) and :class:`LockStep` drives them
together, doing the common work for the whole batch in numpy (the control law in
:class:`~taskspace._lockstep_control.BatchController`, the plant's fast scheme below, the
logging and the checks) so the Python overhead is paid once per period, not once per
run. The schedule per period is :func:`taskspace.simulate`'s (its module docstring).

The plant. The batch holds every run's stepper buffers ``w`` as rows of two (N, nw)
arrays. A period of the fast scheme (:meth:`Stepper._advance_fast`) is, per substep,
``pin.aba`` of every run's own true arm (the link errors of a Monte Carlo run differ),
a few arms per call in one stacked model (:class:`~taskspace._stacked.StackedArms`, each
row bit for bit that run's ``pin.aba``), and one stacked ``np.matmul`` ``w_next = w Gᵀ``
(one BLAS matrix-vector product per run, as the serial stepper's ``np.dot``;
``pin.abaInParallel`` is not used here: it takes one model for the whole batch, and its
world-frame recursion differs from ``pin.aba``'s in the last bits). A run whose period is
not the plain fast pass — the first period (which primes the scheme), a joint resting on
or near a stop, a stop crossed during the pass, friction, a current limit, RK4 or
non-additive joints — is handed its row and advanced by its own stepper, then its row
is read back. So every run's samples are those of the same run simulated alone, bit for
bit (tests/test_batch.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import starmap
from typing import cast

import numpy as np
import pinocchio as pin

from ._bounds import sample_references
from ._drive import plant_output
from ._lockstep_control import BatchController
from ._stacked import StackedArms
from .controller import TaskSpaceController
from .plant import Plant
from .sensors import Sensors
from .simulate import RunEnd, RunSetup
from .stepper import Stepper

_ABSURD = 1e16  # as simulate: |state|² beyond this counts as diverged
_ON_STOP = 1e-9  # as Stepper: a joint this close to its limit, at rest, sits on its stop
_BLOCK = 256  # reference samples drawn per trajectory call
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


_JacArgs = tuple[pin.Model, pin.Data, np.ndarray, int, pin.ReferenceFrame]
"""A run's ``pin.computeFrameJacobian`` arguments ``(model, data, q row, frame, LWA)``."""


class BatchPlant:
    """The steppers of N runs, their fast scheme stepped together (module docstring)."""

    def __init__(self, steppers: Sequence[Stepper], arms: StackedArms) -> None:
        self.st = list(steppers)
        s0 = self.st[0]
        n, self.nw, self.ns, sl = len(self.st), s0.nw, s0.ns, s0.sl
        self.sl, self.nt, self.nout, self.substeps = sl, s0.nt, s0.nout, s0.substeps
        self.W = np.zeros((2, n, self.nw))
        self.cur = 0
        self.U = np.zeros((n, s0.nv))
        self.fast = np.array([s._fast and not s._limited and not s._friction for s in self.st])
        self.lockable = np.array([s._lockable for s in self.st])
        self.near = np.zeros(n, dtype=bool)
        p = s0.physics
        self.stops = p.has_stops
        self.stop_q, self.stop_v, self.upper, self.lower = p.stop_q, p.stop_v, p.upper, p.lower
        self.has_fast = bool(self.fast.any())
        if self.has_fast:
            s = self.st[int(np.argmax(self.fast))]
            self.GT, self.TT = s.GT, s.TT
        self._next = np.zeros((n, 1, self.nout))
        self._tau = np.zeros((n, 1, self.nt))
        # every row's ABA, each run its own model (``arms``: the steppers'), a few per call
        self.aba = arms.aba if self.has_fast else None

    def start(self, live: Sequence[int]) -> None:
        """Rows from the steppers after their first (delegated) period."""
        for i in live:
            s = self.st[i]
            self.W[self.cur, i] = s.bufs[s.cur]
            self.near[i] = s._near_stop

    def physical(self) -> np.ndarray:
        """``[q, v, i]`` of every run (N, ns), a view of the current buffers."""
        return self.W[self.cur, :, : self.ns]

    def first(self, i: int, u: np.ndarray) -> None:
        """Run ``i``'s first period, by its own stepper (it primes the scheme)."""
        s = self.st[i]
        s.advance(u)

    def advance(self, live: Sequence[int], U: np.ndarray) -> None:
        """One control period of every live run under the held commands ``U`` (N, nv)."""
        W, c0 = self.W, self.cur
        w0 = W[c0]
        hand = ~self.fast | self.near
        if self.stops:
            q, v = w0[:, self.sl["q"]], w0[:, self.sl["v"]]
            qs, vs = q[:, self.stop_q], v[:, self.stop_v]
            rest = (vs == 0.0) & ((qs >= self.upper - _ON_STOP) | (qs <= self.lower + _ON_STOP))
            hand |= self.lockable & rest.any(axis=1)
        saved = w0.copy()
        self.U[:] = U
        self._fast_pass()
        c1 = self.cur
        if self.stops:
            qs = W[c1][:, self.sl["q"]][:, self.stop_q]
            hand |= ((qs > self.upper) | (qs < self.lower)).any(axis=1)
        for i in np.flatnonzero(hand):
            if i in live:
                self._by_own(int(i), saved[i], U[i], c1)

    def _fast_pass(self) -> None:
        """:meth:`Stepper._advance_fast` for the whole batch (the ABA per run)."""
        W, sl, c, aba = self.W, self.sl, self.cur, self.aba
        if aba is None:  # every run by its own stepper: only the buffer parity moves
            self.cur ^= self.substeps & 1
            return
        matmul = np.matmul
        if self.nt:
            W[c][:, sl["u"]] = self.U
            matmul(W[c][:, None, :], self.TT, out=self._tau)
            W[c][:, sl["tau"]] = self._tau[:, 0]
        nxt, GT, nout = self._next, self.GT, self.nout
        qm, vm, a = sl["qm"], sl["vm"], sl["a"]
        for _ in range(self.substeps):
            # q̈ = ABA(q_m, v_m, τ) of every row, each run its own arm: rows of runs that
            # stopped or are handed to their own stepper are computed too and ignored
            w = W[c]
            aba(w[:, qm], w[:, vm], w[:, sl["tau"]] if self.nt else self.U, w[:, a])
            matmul(w[:, None, :], GT, out=nxt)
            c ^= 1
            W[c][:, :nout] = nxt[:, 0]
        self.cur = c

    def _by_own(self, i: int, row: np.ndarray, u: np.ndarray, c1: int) -> None:
        """Run ``i``'s period by its own stepper, from the row it started the period with."""
        s = self.st[i]
        s.bufs[s.cur][:] = row
        s._near_stop = bool(self.near[i])
        s.advance(u)
        self.W[c1, i] = s.bufs[s.cur]
        self.near[i] = s._near_stop


class LockStep:
    """N prepared runs (:func:`taskspace.simulate.prepare_run`) stepped together."""

    def __init__(
        self,
        plants: Sequence[Plant],
        controllers: Sequence[TaskSpaceController],
        setups: Sequence[RunSetup],
    ) -> None:
        self.plants, self.setups = list(plants), list(setups)
        s0, n = setups[0], len(setups)
        self.n_steps, self.dt = s0.n_steps, s0.dt
        steppers = [cast(Stepper, s.stepper) for s in setups]
        # the true arms side by side (the steppers' models: the plants' arms, their
        # armature N² Jm): the plant's ABA and, where it applies, x(q) and J(q) for the log
        fast = any(s._fast for s in steppers)
        self.true_arms = StackedArms(
            [s.model for s in steppers], [p.arm.ee_id for p in plants], aba=fast
        )
        self.plant = BatchPlant(steppers, self.true_arms)
        self.ctrl = BatchController(controllers, self.dt)
        p0, arm = plants[0], plants[0].arm
        self.nq, self.nv, self.m = p0.nq, p0.nv, arm.task_dim
        ns, steps = self.plant.ns, self.n_steps + 1
        self.S = np.zeros((steps, n, ns))
        self.XD = np.zeros((steps, n, self.m))
        self.XM = np.zeros((steps, n, self.m))
        self.Ulog = np.full((steps, n, self.nv), np.nan)
        self.X = np.zeros((n, self.m))
        self.XL = np.zeros((steps, n, self.m))  # the true task positions x(q_k)
        self.Xc = np.zeros((n, self.m))
        self._rebind_logs()
        ma = [p.motor_arrays for p in plants]
        self.vmax = None if ma[0] is None else np.array([a.max_voltage for a in ma if a])
        self.ends: list[RunEnd | None] = [None] * n
        self.live = list(range(n))
        self.same_traj = all(s.traj is s0.traj for s in setups)
        self.index = arm.rows.index
        self.Q = np.zeros((n, self.nq))
        self.P = np.zeros((n, 3))
        self.J6 = np.zeros((n, 6, self.nv))
        kins = self.kins = [s.log.kinematics for s in setups]
        self.JB = np.zeros((n, kins[0].BLOCK, 6, self.nv))  # the true arms' frame Jacobians
        for i, kin in enumerate(kins):
            kin.frame_jacobians = self.JB[i]  # the log reduces its own (contiguous) block
        self._true: list[_JacArgs] = []
        self._place: list[np.ndarray] = []
        self._model: list[_JacArgs] = []
        own_data = not self.true_arms.has_frames  # the calls per run need a Data per run
        for i, (p, c) in enumerate(zip(plants, controllers, strict=True)):
            pa, ca, q_row = p.arm, c.arm, self.Q[i]
            if own_data:
                data = pa.model.createData()  # kept alive by self._true: _place views it
                self._true.append((pa.model, data, q_row, pa.ee_id, _LWA))
                # the frame Jacobian (LOCAL_WORLD_ALIGNED) places the frame as it goes:
                # data.oMf[ee] = oMi[joint] * placement, updateFramePlacement's product.
                # A view of its translation reads x(q) with no call per run.
                self._place.append(data.oMf[pa.ee_id].translation)
            self._model.append((ca.model, ca.data, q_row, ca.ee_id, _LWA))
        self._live_args()
        # x(q) and J(q) of every run in a few calls (arms side by side, StackedFrames),
        # where the joints allow it; else the calls per run above
        models, frames = [c.arm.model for c in controllers], [c.arm.ee_id for c in controllers]
        arms = StackedArms(models, frames, aba=False)
        self.model_arms = arms if arms.has_frames else None
        self._P_all, self._J_all = np.zeros((n, 3)), np.zeros((n, 6, self.nv))

    def _live_args(self) -> None:
        """The Pinocchio argument lists of the live runs (rebuilt when a run stops)."""
        live = self.live
        self.rows = np.array(live, dtype=np.intp)
        self.true_args = [self._true[i] for i in live] if self._true else []
        self.place_views = [self._place[i] for i in live] if self._place else []
        self.model_args = [self._model[i] for i in live]

    def _rebind_logs(self) -> None:
        """Each run's serial log reads the batch arrays (its Result is built from them)."""
        nq, nv = self.nq, self.nv
        for i, s in enumerate(self.setups):
            log = s.log
            log.state = self.S[:, i]
            log.q, log.v = log.state[:, :nq], log.state[:, nq : nq + nv]
            if self.plant.ns > nq + nv:
                log.i = log.state[:, nq + nv :]
            log.x_des, log.x_measured, log.u = self.XD[:, i], self.XM[:, i], self.Ulog[:, i]
            log.x = log.kinematics.x = self.XL[:, i]

    # ------------------------------------------------------------------ the loop
    def run(self) -> list[RunEnd]:
        """Run every period; return each run's :class:`~taskspace.simulate.RunEnd`."""
        with np.errstate(over="ignore", invalid="ignore"):
            self._loop()
        steps = [e.last + 1 if e is not None else self.n_steps + 1 for e in self.ends]
        self.ctrl.write_back(steps)
        return [e if e is not None else RunEnd(self.n_steps, None, None) for e in self.ends]

    def _loop(self) -> None:
        dt, n_steps, plant = self.dt, self.n_steps, self.plant
        sensors = [s.sens for s in self.setups]
        any_sensors = any(s is not None for s in sensors)
        end = 0
        for i, s in enumerate(self.setups):
            self.S[0, i] = s.stepper.physical_state()
        for k in range(n_steps + 1):
            t = k * dt
            if k:
                self.S[k] = plant.physical()
            Sk = self.S[k]
            Q, V = Sk[:, : self.nq], Sk[:, self.nq : self.nq + self.nv]
            self._measure(k, Q, not any_sensors)
            if any_sensors:
                Q, V = self._sense(k, t, Q, V, sensors)
            else:
                self.Xc[:] = self.X
            if k == end:
                xd_block, first, end = self._references(k)
            U, raised = self.ctrl.step(
                self.live, Q, V, self.Xc, self.XD[k], xd_block[k - first], any_sensors
            )
            for i, err in raised.items():
                self._stop(i, RunEnd(k - 1, (err, t), None))
            uk = self.Ulog[k]
            if self.vmax is not None:
                np.minimum(np.maximum(U, -self.vmax, out=uk), self.vmax, out=uk)
            else:
                uk[:] = U
            bad = self._bad(uk)
            if k == n_steps:
                for i in map(int, np.flatnonzero(bad)):
                    if i in self.live:
                        self._bad_command(i, U[i], t, k)
                break
            if k == 0:
                for i in self.live:
                    plant.first(i, uk[i])
                plant.start(self.live)
            else:
                plant.advance(self.live, uk)
            self._check(k, t, U, bad)

    def _measure(self, k: int, Q: np.ndarray, controller_too: bool) -> None:
        """The true arm's x(q_k) and frame Jacobian per run (what the log's
        ``_TaskKinematics.measure`` does), and the model J(q_k) for the controller when it
        measures the same q (no sensors)."""
        kins = self.kins
        j = k - kins[0].start
        if j == kins[0].BLOCK:  # the det J / manipulability of the finished block
            for kin in kins:
                kin._reduce(k)
                kin.start = k
            j = 0
        self.Q[:] = Q  # each run's q: a fixed row view (no view made per run and step)
        rows = self.rows
        if len(rows):
            self._true_kinematics(j)
            if controller_too:
                self._model_jacobians()
        self.X[:] = self.P[:, self.index]
        if controller_too:
            self.ctrl.J[:] = self.J6[:, self.ctrl.rows]
        self.XL[k] = self.X

    def _true_kinematics(self, j: int) -> None:
        """x(q) and the frame Jacobian of every live run's true arm (sample ``j`` of the block)."""
        rows = self.rows
        if self.true_arms.has_frames:  # every row at once; the stopped runs' left out
            self.true_arms.frames(self.Q, self._P_all, self._J_all)
            self.JB[rows, j] = self._J_all[rows]
            self.P[rows] = self._P_all[rows]
            return
        shape = (len(rows), 6, self.nv)  # one call per run, no Python loop: starmap
        jac, concat = pin.computeFrameJacobian, np.concatenate
        self.JB[rows, j] = concat(list(starmap(jac, self.true_args))).reshape(shape)
        self.P[rows] = concat(self.place_views).reshape(-1, 3)  # the views, after jac

    def _model_jacobians(self) -> None:
        """The controller's J(q) (its model arm) of every live run, into :attr:`J6`."""
        rows = self.rows
        if self.model_arms is not None:
            self.model_arms.frames(self.Q, self._P_all, self._J_all)
            self.J6[rows] = self._J_all[rows]
            return
        shape = (len(rows), 6, self.nv)
        jac = pin.computeFrameJacobian
        self.J6[rows] = np.concatenate(list(starmap(jac, self.model_args))).reshape(shape)

    def _sense(
        self,
        k: int,
        t: float,
        Q: np.ndarray,
        V: np.ndarray,
        sensors: Sequence[Sensors | None],
    ) -> tuple[np.ndarray, np.ndarray]:
        """Encoder and camera readings per run (each run's own sensors)."""
        Qm, Vm = Q.copy(), V.copy()
        for i in list(self.live):
            sens = sensors[i]
            if sens is None:
                self.XM[k, i] = self.Xc[i] = self.X[i]
                continue
            qm, vm = sens.measure_joints(Q[i], V[i])
            if not math.isfinite(qm.dot(qm) + vm.dot(vm)):
                message = (
                    f"the encoders gave a non-finite reading at t = {t:.6g} s: q = {qm}, v = {vm}"
                )
                self._stop(i, RunEnd(k - 1, None, (message, t)))
                continue
            Qm[i], Vm[i] = qm, vm
            xm = self.XM[k, i]
            xm[:] = sens.measure_task(t, self.X[i])
            self.Xc[i] = xm
        return Qm, Vm

    def _references(self, k: int) -> tuple[np.ndarray, int, int]:
        """Sample ``t_k … t_k+BLOCK-1`` of every run: writes x_d, returns ẋ_d (B, N, m)."""
        end = min(k + _BLOCK, self.n_steps + 1)
        times = np.arange(k, end) * self.dt
        xd = np.zeros((end - k, len(self.setups), self.m))
        shared = None
        for i in self.live:
            if shared is None or not self.same_traj:
                shared = sample_references(self.setups[i].traj, times, self.m)
            self.XD[k:end, i] = shared.x
            xd[:, i] = shared.xd
        return xd, k, end

    def _bad(self, uk: np.ndarray) -> np.ndarray:
        """Runs whose ``u·u`` is not finite (NaN/Inf or float64-overflowing), as serial."""
        bad = np.zeros(len(uk), dtype=bool)
        approx = np.einsum("ij,ij->i", uk, uk)
        for i in np.flatnonzero(~(approx < 1e300)):
            bad[i] = not math.isfinite(uk[i].dot(uk[i]))
        return bad

    def _check(self, k: int, t: float, U: np.ndarray, bad: np.ndarray) -> None:
        """The state after the period: a non-finite command, or divergence, stops a run."""
        s = self.plant.physical()
        approx = np.einsum("ij,ij->i", s, s)
        for i in np.flatnonzero(~(approx < 0.5 * _ABSURD)):
            if i not in self.live:
                continue
            si = s[i]
            if si.dot(si) < _ABSURD:
                continue
            if bad[i]:
                self._bad_command(int(i), U[i], t, k)
                continue
            state = "NaN/Inf" if not np.isfinite(si).all() else "beyond 1e8"
            message = (
                f"the simulation diverged between t = {t:.6g} s and t = {t + self.dt:.6g} s "
                f"(state {state}); try a smaller dt or more substeps, or check the controller "
                f"gains"
            )
            self._stop(int(i), RunEnd(k, None, (message, t + self.dt)))

    def _bad_command(self, i: int, u: np.ndarray, t: float, k: int) -> None:
        what = "a non-finite" if not np.isfinite(u).all() else "a float64-overflowing"
        ctrl, plant = self.ctrl.ctrls[i], self.plants[i]
        message = (
            f"{type(ctrl).__name__} returned {what} {plant_output(plant)} command at "
            f"t = {t:.6g} s: {u}"
        )
        self._stop(i, RunEnd(k, None, (message, t)))

    def _stop(self, i: int, end: RunEnd) -> None:
        if i in self.live:
            self.live.remove(i)
            self._live_args()
            self.ends[i] = end


__all__ = ["BatchPlant", "LockStep"]
