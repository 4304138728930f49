"""Many closed-loop runs at once: :func:`simulate_batch` (lock-step batches).

``simulate_batch(plants, controllers, trajectories, duration, dt)`` returns, for every
run ``i``, the :class:`~taskspace.Result` that ``simulate(plants[i], controllers[i],
trajectories[i], duration, dt)`` returns — the same samples, bit for bit, the same
``meta``, warnings and errors — but steps the runs together, one control period at a
time, so numpy's per-call overhead is paid once per period for the whole batch instead
of once per run (:mod:`taskspace._lockstep`; the control law in
:mod:`taskspace._lockstep_control`). A Monte Carlo over link errors, where every run has
its own true arm, is the case it is built for: see ``benchmarks/batch.py`` for the
speed-up per core, and :func:`taskspace.studies.sweep`, whose runner uses it.

Which runs go lock-step. Runs of a :class:`~taskspace.Plant` driven by the built-in
:class:`~taskspace.TaskSpaceController` with a position task (J⁻¹, J⁺, DLS or Jᵀ; with or
without g(q), joint damping, the joint limits, motors and sensors). Runs are grouped
by what the batched step shares (joint and task layout, the drive, the plant's linear
scheme and stops, the kind of gains and mapping, the limits); each group is one
lock-step batch. Any other run — a custom controller or plant, the operational-space
mapping, a null-space posture, a pose task, mimic joints, back-calculation anti-windup, a
motor current limit in the controller — is simulated on its own by :func:`~taskspace.simulate`, and
:attr:`BatchResults.reasons` says why. Either way the result is the same: that of the
Python loop (``simulate(..., loop="python")``; with the compiled extension installed,
``loop="auto"`` may take the compiled loop, equal to it to 1e-12). ``meta["loop"]`` of
a lock-step run says ``{"kind": "lockstep", ...}``; every other field of the result is the
serial one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from ._lockstep import LockStep
from .controller import TaskSpaceController
from .controller_base import Controller
from .errors import DimensionError, ParameterError, TaskspaceError
from .plant import Plant
from .plants.base import PlantProtocol
from .result import Result
from .sensors import Sensors
from .simulate import RunEnd, RunSetup, finish_run, prepare_run, simulate
from .stepper import Stepper
from .trajectories import Trajectory

TrajectoryLike = Trajectory | ArrayLike
"""A :class:`~taskspace.trajectories.Trajectory` or a fixed task target."""


class BatchResults(list[Result | TaskspaceError]):
    """The runs' results in input order (a list), with how each run was simulated.

    Attributes
    ----------
    reasons :
        Per run: ``None`` if it ran lock-step, else why it was simulated on its own
        (e.g. ``"the controller is a MyController, not a taskspace.TaskSpaceController"``).
        The result is the same either way; only the speed differs.
    """

    def __init__(
        self, items: Sequence[Result | TaskspaceError], reasons: Sequence[str | None]
    ) -> None:
        super().__init__(items)
        self.reasons = list(reasons)

    @property
    def lockstep(self) -> list[bool]:
        """Per run: did it run in a lock-step batch?"""
        return [r is None for r in self.reasons]


def simulate_batch(
    plants: Sequence[PlantProtocol],
    controllers: Sequence[Controller],
    trajectories: Sequence[TrajectoryLike] | TrajectoryLike,
    duration: float,
    dt: float = 1e-3,
    q0: Sequence[ArrayLike | None] | None = None,
    *,
    substeps: int | None = None,
    sensors: Sequence[Sensors | None] | None = None,
    integrator: str = "semi-implicit",
    max_samples: int | None = None,
    return_errors: bool = False,
    describe: bool = True,
) -> BatchResults:
    """Simulate N runs together; run ``i`` equals ``simulate(plants[i], controllers[i], …)``.

    Parameters
    ----------
    plants, controllers :
        One plant and one controller per run (distinct objects: a controller keeps its
        run's state). ``plants[i]`` and ``controllers[i]`` are what
        :func:`~taskspace.simulate` takes.
    trajectories :
        One trajectory (or fixed target) per run as a list or tuple, or a single
        :class:`~taskspace.trajectories.Trajectory` shared by every run.
    duration, dt :
        Simulated time [s] and control period [s], the same for every run;
        ``duration`` a whole number of ``dt``.
    q0 :
        Per-run initial configurations (each an (nq,) array or ``None`` for neutral), or
        ``None`` for neutral everywhere.
    substeps, integrator, max_samples :
        As :func:`~taskspace.simulate`, for every run.
    sensors :
        Per-run :class:`~taskspace.Sensors` (or ``None`` entries), or ``None``.
    return_errors :
        ``False`` (default): after every run has finished, raise the error of the first
        run (in input order) that :func:`~taskspace.simulate` would have raised, with a
        note naming the run. ``True``: put each such error (a
        :class:`~taskspace.errors.TaskspaceError` with ``.time`` and ``.result`` as
        ``simulate`` sets them) in that run's place instead.

    Returns
    -------
    BatchResults
        A list of :class:`~taskspace.Result` (or errors with ``return_errors=True``), in
        input order; ``.reasons`` tells which runs went lock-step.

    Raises
    ------
    ParameterError
        An empty batch.
    DimensionError
        Per-run sequences of different lengths, or a controller whose arm does not
        match its plant's (joints or task rows).
    TaskspaceError
        Whatever :func:`~taskspace.simulate` raises for a run (bad input, divergence, a
        controller error), unless ``return_errors=True``.
    """
    n = _check_sizes(plants, controllers, trajectories, q0, sensors)
    trajs: list[TrajectoryLike] = (
        list(trajectories)
        if isinstance(trajectories, (list, tuple))
        else [cast(TrajectoryLike, trajectories)] * n
    )
    starts = [None] * n if q0 is None else list(q0)
    sens = [None] * n if sensors is None else list(sensors)
    for i in range(n):
        _check_arms(i, plants[i], controllers[i])
    out: list[Result | TaskspaceError | None] = [None] * n
    reasons: list[str | None] = [None] * n
    groups: dict[tuple[object, ...], list[tuple[int, RunSetup]]] = {}
    for i in range(n):
        try:
            setup = prepare_run(
                plants[i],
                controllers[i],
                trajs[i],
                duration,
                dt,
                starts[i],
                substeps,
                sens[i],
                integrator,
                max_samples,
            )
        except TaskspaceError as err:
            out[i] = _noted(err, i, n)
            reasons[i] = f"its input was refused ({type(err).__name__})"
            continue
        reasons[i] = lockstep_reason(plants[i], controllers[i], setup)
        if reasons[i] is None:
            key = group_key(plants[i], cast(TaskSpaceController, controllers[i]), setup)
            groups.setdefault(key, []).append((i, setup))
        else:
            out[i] = _alone(
                plants[i],
                controllers[i],
                trajs[i],
                starts[i],
                sens[i],
                i,
                n,
                (duration, dt, substeps, integrator, max_samples),
            )
    for members in groups.values():
        _run_group(plants, controllers, members, out, n, (integrator, describe))
    results = [r for r in out if r is not None]
    assert len(results) == n
    if not return_errors:
        for r in results:
            if isinstance(r, TaskspaceError):
                raise r
    return BatchResults(results, reasons)


def _check_sizes(
    plants: Sequence[PlantProtocol],
    controllers: Sequence[Controller],
    trajectories: object,
    q0: object,
    sensors: object,
) -> int:
    n = len(plants)
    if n == 0:
        raise ParameterError(
            "simulate_batch needs at least one run: pass one plant, controller and "
            "trajectory per run (lists of equal length)"
        )
    sizes = {"controllers": len(controllers)}
    if isinstance(trajectories, (list, tuple)):
        sizes["trajectories"] = len(trajectories)
    for name, value in (("q0", q0), ("sensors", sensors)):
        if value is not None:
            sizes[name] = len(value)  # type: ignore[arg-type]
    wrong = {k: v for k, v in sizes.items() if v != n}
    if wrong:
        what = ", ".join(f"{v} {k}" for k, v in wrong.items())
        raise DimensionError(
            f"simulate_batch got {n} plants but {what}; pass one entry per run (a single "
            "Trajectory object may be shared by every run)"
        )
    if len({id(c) for c in controllers}) != n:
        raise ParameterError(
            "simulate_batch needs a distinct controller object per run (a controller keeps "
            "its run's state, e.g. the PID integral); build one per run"
        )
    return n


def _check_arms(i: int, plant: PlantProtocol, controller: Controller) -> None:
    arm = getattr(controller, "arm", None)
    if arm is None:
        return
    p = plant.arm
    if (arm.nq, arm.nv) != (p.nq, p.nv) or list(arm.task_rows) != list(p.task_rows):
        raise DimensionError(
            f"run {i}: the controller's arm {arm.name!r} (nq = {arm.nq}, nv = {arm.nv}, task "
            f"rows {list(arm.task_rows)}) does not match the plant's arm {p.name!r} (nq = "
            f"{p.nq}, nv = {p.nv}, task rows {list(p.task_rows)}); give each run a "
            "controller built for its plant's arm and task"
        )


def _noted(err: TaskspaceError, i: int, n: int) -> TaskspaceError:
    if hasattr(err, "add_note"):  # Python >= 3.11
        err.add_note(f"in run {i} of a batch of {n} (simulate_batch)")  # type: ignore[attr-defined]
    return err


def lockstep_reason(plant: PlantProtocol, controller: Controller, setup: RunSetup) -> str | None:
    """``None`` if the run can go lock-step, else why it is simulated on its own."""
    if type(plant) is not Plant:
        return f"the plant is a {type(plant).__name__}, not a taskspace.Plant"
    if type(controller) is not TaskSpaceController:
        return (
            f"the controller is a {type(controller).__name__}, not a taskspace."
            "TaskSpaceController (a controller of its own runs its own step)"
        )
    c = controller
    rows = c.arm.rows
    mimic = any(
        j.shortname() == "JointModelMimic" for m in (plant.arm.model, c.arm.model) for j in m.joints
    )
    checks = (
        # Pinocchio's batched ABA takes no mimic joints (and does not say so: it crashes)
        (mimic, "mimic joints"),
        (c._osc, "the operational-space mapping"),
        (c.nullspace is not None, "a null-space posture task"),
        (rows.has_angular, "a pose task (orientation rows)"),
        (not isinstance(rows.index, slice), "task rows that are not one run of position rows"),
        (c._back_calculation, "anti_windup='back_calculation'"),
        (c._current_limited, "a motor current limit in the controller's motor models"),
        (not isinstance(setup.stepper, Stepper), "a stepper other than taskspace's Stepper"),
    )
    for flag, what in checks:
        if flag:
            return f"the lock-step batch does not cover {what}"
    return None


def _bytes(*arrays: object) -> tuple[bytes, ...]:
    return tuple(np.ascontiguousarray(a).tobytes() for a in arrays)


def group_key(
    plant: PlantProtocol, controller: TaskSpaceController, setup: RunSetup
) -> tuple[object, ...]:
    """What the runs of one lock-step batch must share (layouts and batched constants)."""
    st = setup.stepper
    assert isinstance(st, Stepper)
    p, c = st.physics, controller
    plant_key = (
        st.nq,
        st.nv,
        st.ni,
        st.nt,
        st.nw,
        st.substeps,
        st._fast,
        p.has_stops,
        *_bytes(p.stop_q, p.stop_v, p.upper, p.lower),
        *(_bytes(st.GT, st.TT) if st._fast else ()),
        plant.motor_arrays is None,
    )
    sh = c._shaper
    shaper_key: tuple[object, ...] = ()
    if sh is not None:
        shaper_key = (
            sh._on,
            sh._eff_on,
            sh.redundant,
            *_bytes(
                sh._q_all,
                sh._pos_v,
                sh._lo_in,
                sh._hi_in,
                sh._vel,
                sh._neg_vel,
                sh._hi_all,
                sh._lo_all,
                sh._eff,
            ),
        )
    ctrl_key = (
        tuple(c.arm.task_rows),
        c.pid._scalar,
        c.gravity,
        c._damped,
        sh is None,
        c._motor_arrays is None,
        *shaper_key,
    )
    return (setup.n_steps, setup.dt, plant_key, ctrl_key)


def _alone(
    plant: PlantProtocol,
    controller: Controller,
    traj: TrajectoryLike,
    q0: ArrayLike | None,
    sens: Sensors | None,
    i: int,
    n: int,
    args: tuple[float, float, int | None, str, int | None],
) -> Result | TaskspaceError:
    duration, dt, substeps, integrator, max_samples = args
    try:
        return simulate(
            plant,
            controller,
            traj,
            duration,
            dt,
            q0,
            substeps=substeps,
            sensors=sens,
            integrator=integrator,
            max_samples=max_samples,
            loop="python",  # bit for bit the Python loop, as the lock-step rows
        )
    except TaskspaceError as err:
        return _noted(err, i, n)


def _run_group(
    plants: Sequence[PlantProtocol],
    controllers: Sequence[Controller],
    members: list[tuple[int, RunSetup]],
    out: list[Result | TaskspaceError | None],
    n: int,
    how: tuple[str, bool],
) -> None:
    idx = [i for i, _ in members]
    setups = [s for _, s in members]
    group_plants = [cast(Plant, plants[i]) for i in idx]  # lockstep_reason checked the types
    group_ctrls = [cast(TaskSpaceController, controllers[i]) for i in idx]
    ends = LockStep(group_plants, group_ctrls, setups).run()
    record = {
        "kind": "lockstep",
        "reason": f"simulate_batch stepped {len(idx)} runs together, bit for bit the Python loop",
    }
    for i, setup, end in zip(idx, setups, ends, strict=True):
        out[i] = _finish(plants[i], controllers[i], setup, end, (*how, record), i, n)


def _finish(
    plant: PlantProtocol,
    controller: Controller,
    setup: RunSetup,
    end: RunEnd,
    how: tuple[str, bool, dict[str, str]],
    i: int,
    n: int,
) -> Result | TaskspaceError:
    integrator, describe, record = how
    try:
        return finish_run(
            plant,
            controller,
            setup.traj,
            setup.sens,
            setup.state0,
            setup.log,
            end,
            dt=setup.dt,
            duration=setup.duration,
            substeps=setup.substeps,
            integrator=integrator,
            loop=record,
            describe=describe,
        )
    except TaskspaceError as err:
        return _noted(err, i, n)


__all__ = ["BatchResults", "lockstep_reason", "simulate_batch"]
