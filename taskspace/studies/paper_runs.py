"""One run of the paper study: readings of the set-up, identification in the loop, offsets.

A run is described by a picklable :class:`RunSpec` and executed by :func:`run_spec`
(in a worker process or in-line). The pieces the paper leaves open are explicit here:

* **Reading of the set-up** (:data:`READINGS`). Section 6 names the loops of Figs. 2 and
  3 (no gravity compensation); only the conclusions mention g(q) (Fig. 4). And "the
  control inputs of motors are then calculated based on (18) [(22)] and motors dynamics"
  can mean the library's inversion of the nominal motor model
  (``i* = (u + N²B_m q̇)/(N K_m)``, ``V = R i* + K_b N q̇``, :mod:`taskspace.controller`,
  which feeds back-EMF and friction forward) or the joint-space law ``u`` applied as
  the terminal voltage itself, ``V = u`` [V] (:class:`VoltageIsU`). All four
  combinations are run.
* **Link-length errors and identification** (model ``"nominal"``, ``"eq10"``,
  ``"online"``): the true arm's links differ from the nominal ones by
  :data:`LINK_SCALE`; the controller's J (and g) come from the nominal lengths, from
  eq. (10) solved by least squares on camera + encoder samples with camera noise
  (:func:`taskspace.identify.link_lengths`), or from the recursive estimator
  :class:`taskspace.identify.OnlineLinkLengths` inside the loop. Model ``"exact"`` is
  the perfect-model, ideal-camera run of the readings.
* **Start**: at rest on the path (``offset = 0``), or ``q₀ + offset`` [rad] on both joints.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..arm import Arm
from ..controller import TaskSpaceController
from ..controller_base import Controller, Measurement
from ..errors import SimulationError, SimulationWarning, SingularJacobianError
from ..identify import OnlineLinkLengths, link_lengths
from ..motor import DCMotor
from ..pid import PID
from ..plant import Plant
from ..result import Result
from ..sensors import Sensors
from ..simulate import simulate
from ..trajectories import PaperTwoLink, Reference, paper_two_link, two_link_ik

if TYPE_CHECKING:
    from ..identify.fit import Fit
    from .paper_stability import StabilityTrace


class PaperCase(NamedTuple):
    """One controller of section 6: gains as printed in the paper and a mapping."""

    key: str  #: short identifier, e.g. ``"set2_transpose"``
    label: str  #: human label, e.g. ``"set 2, Jᵀ (Fig. 10)"``
    kp: float  #: K_P as printed (unitless in the paper)
    ki: float  #: K_I as printed
    kd: float  #: K_D as printed
    mapping: str  #: ``"inverse"`` (Fig. 2) or ``"transpose"`` (Fig. 3)
    paper_peak: float  #: peak tracking error the paper reports [m]
    figure: int  #: the paper's figure of this run (8, 9 or 10)

    @property
    def gains(self) -> str:
        """``"KP 2000, KI 10000, KD 100"``."""
        return f"KP {self.kp:g}, KI {self.ki:g}, KD {self.kd:g}"


PAPER_CASES: tuple[PaperCase, ...] = (
    PaperCase("set1_inverse", "set 1, J⁻¹", 1000.0, 4000.0, 100.0, "inverse", 0.7, 8),
    PaperCase("set2_inverse", "set 2, J⁻¹", 2000.0, 10000.0, 100.0, "inverse", 0.01, 9),
    PaperCase("set2_transpose", "set 2, Jᵀ", 2000.0, 10000.0, 100.0, "transpose", 0.002, 10),
)
"""The three runs of section 6, with the peak errors the text quotes (≈ 0.7, 0.01, 0.002 m)."""


class Reading(NamedTuple):
    """One reading of the paper's ambiguous set-up (gravity compensation × motor input)."""

    key: str  #: e.g. ``"nog_u"``
    label: str  #: e.g. ``"no g(q), V = u"``
    gravity: bool  #: add the model's g(q) to u (Fig. 4)
    voltage: str  #: ``"motor_model"`` (invert the nominal motor) or ``"u"`` (V = u)
    figures: str  #: the paper's figures this reading corresponds to


READINGS: tuple[Reading, ...] = (
    Reading("nog_model", "no g(q), inverse motor model", False, "motor_model", "Figs. 2, 3"),
    Reading("nog_u", "no g(q), V = u", False, "u", "Figs. 2, 3"),
    Reading("g_model", "g(q), inverse motor model", True, "motor_model", "Fig. 4"),
    Reading("g_u", "g(q), V = u", True, "u", "Fig. 4"),
)
"""Gravity compensation off/on × the two voltage readings. §6 names Figs. 2–3 (no g);
the conclusions say g(q) was compensated (Fig. 4)."""

READING_BY_KEY = {r.key: r for r in READINGS}
CASE_BY_KEY = {c.key: c for c in PAPER_CASES}

LINK_SCALE: tuple[float, float] = (1.03, 0.98)
"""True / nominal link lengths of the identification runs: l₁ +3 %, l₂ −2 %. The same
relative errors as ``examples/identify_then_control.py`` (so the two can be compared):
on the 5 m arm the true tip is then up to 13 cm from the nominal model's, a hundred
times the camera noise, so the paper's motivation (a nominal J that is wrong) is
clearly present. Real tolerances are smaller: this is an upper-end test."""

CAMERA_NOISE = 1e-3
"""σ of the camera [m] in the identification runs (samples and loop): about 1/10⁴ of the
12 m field a camera must see to follow the 6 m reach of the l₂ = 5 m arm."""

N_SAMPLES = 50
"""Camera + encoder samples for eq. (10), taken along the desired path."""

ONLINE_PERIOD = 50
"""Control periods between two model updates of the online estimator (20 Hz at 1 ms)."""

IDENTIFICATION_CASES = ("set2_inverse", "set2_transpose")
"""The controllers run with the three models of the identification rows (J⁻¹ and Jᵀ)."""

MODELS = ("exact", "nominal", "eq10", "online")
"""Controller models: perfect (no link errors), nominal J, eq. (10) J, online J."""


class RunSpec(NamedTuple):
    """Everything one run needs (picklable: only numbers, strings and tuples)."""

    l2: float  #: nominal second link length [m]
    case: str  #: :attr:`PaperCase.key`
    reading: str  #: :attr:`Reading.key`
    model: str  #: one of :data:`MODELS`
    offset: float  #: start offset added to both joints of q₀ [rad]
    duration: float  #: duration of the desired motion [s]
    hold: float  #: extra time at the end point [s]
    dt: float  #: control period [s]
    l1: float = 1.0  #: nominal first link length [m]
    m1: float = 2.0  #: link masses [kg]
    m2: float = 1.0
    link_scale: tuple[float, float] = LINK_SCALE  #: true / nominal lengths (not "exact")
    camera_noise: float = CAMERA_NOISE  #: σ [m] (not "exact")
    fitted: tuple[float, float] | None = None  #: eq. (10) lengths [m] for model "eq10"
    seed: int = 1  #: camera noise seed of the loop
    stability_step: float = 0.0  #: spacing [s] of the frozen poses; 0 for none

    @property
    def key(self) -> str:
        """Unique name, e.g. ``"l2_5m/g_model/set2_inverse/exact/path"``."""
        start = "path" if self.offset == 0.0 else f"offset{self.offset:g}"
        return f"l2_{self.l2:g}m/{self.reading}/{self.case}/{self.model}/{start}"

    @property
    def true_lengths(self) -> tuple[float, float]:
        """The true arm's link lengths [m]."""
        if self.model == "exact":
            return (self.l1, self.l2)
        return (self.l1 * self.link_scale[0], self.l2 * self.link_scale[1])


class RunOutput(NamedTuple):
    """What :func:`run_spec` returns."""

    spec: RunSpec
    result: Result
    status: str  #: ``"ok"``, ``"diverged at t = … s"``, ``"singular J at t = … s"``
    stability: StabilityTrace | None  #: frozen-pose stability (path runs with the analysis)
    online: tuple[np.ndarray, np.ndarray] | None  #: (t [s], lengths [m]) of the estimator
    cpu_s: float = 0.0  #: CPU time of the run and its stability analysis [s] (process time)


class VoltageIsU(Controller):
    """The literal reading of (18)/(22): the joint-space law ``u`` is the motor voltage [V].

    ``controller.joint_torque`` (``u = T(J) PID(e)``, plus g(q) if its gravity is on) is
    applied as the terminal voltage, unchanged; the plant clips it at ``±max_voltage``.
    No motor model is inverted, so back-EMF, friction and the motor's current lag act
    on the loop (the paper blames its start-up error on the motor's time constant).
    """

    def __init__(self, controller: TaskSpaceController) -> None:
        self.controller = controller

    def reset(self, plant: Plant) -> None:
        self.controller.reset(plant)
        self.output = "voltage"

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        c = self.controller
        return c.joint_torque(meas.q, meas.v, meas.x, ref, dt).copy()


class OnlineIdentified(Controller):
    """Run ``inner`` while :class:`OnlineLinkLengths` identifies the lengths in the loop.

    Every control period the estimator takes the encoder angles and the camera position
    (eq. 9); every :data:`ONLINE_PERIOD` periods the controller's model arm (J, g) is
    replaced by the current estimate (:meth:`TaskSpaceController.set_arm`).
    """

    def __init__(
        self,
        inner: Controller,
        controller: TaskSpaceController,
        estimator: OnlineLinkLengths,
        masses: tuple[float, float],
    ) -> None:
        self.inner, self.controller, self.estimator = inner, controller, estimator
        self.nominal, self.masses = controller.arm, masses
        self.k = 0
        self.history: list[tuple[float, np.ndarray]] = []

    def reset(self, plant: Plant) -> None:
        self.estimator.reset()
        self.controller.set_arm(self.nominal)
        self.k, self.history = 0, [(0.0, self.estimator.lengths)]
        self.inner.reset(plant)
        self.output = self.inner.output

    def step(self, meas: Measurement, ref: Reference, dt: float) -> np.ndarray:
        self.estimator.update(meas.q, meas.x)
        self.k += 1
        if self.k % ONLINE_PERIOD == 0:
            lengths = self.estimator.lengths
            if np.all(lengths > 0):
                l1, l2 = (float(v) for v in lengths)
                self.controller.set_arm(Arm.two_link(l1, l2, *self.masses))
                self.history.append((meas.t, lengths))
        return self.inner.step(meas, ref, dt)


def make_controller(model: Arm, spec: RunSpec) -> tuple[Controller, TaskSpaceController]:
    """The controller of ``spec`` on ``model``: (what simulate runs, the task-space part)."""
    case, reading = CASE_BY_KEY[spec.case], READING_BY_KEY[spec.reading]
    pid = PID(case.kp, case.ki, case.kd)
    motors = [DCMotor.paper_default()] * 2  # the plant's own: the motor model is exact
    # the paper's controller knows no joint limits (the two-link URDF's effort/velocity are
    # placeholders; the motors' voltage rails are the paper's limit): limits=False
    ctrl = TaskSpaceController(
        model, pid, case.mapping, gravity=reading.gravity, motors=motors, limits=False
    )
    return (VoltageIsU(ctrl) if reading.voltage == "u" else ctrl), ctrl


def identify_eq10(
    l1: float,
    l2: float,
    duration: float,
    link_scale: tuple[float, float] = LINK_SCALE,
    noise: float = CAMERA_NOISE,
    n_samples: int = N_SAMPLES,
    seed: int = 0,
) -> Fit:
    """Eq. (10) by least squares on ``n_samples`` camera + encoder samples along the path.

    The true arm (lengths ``l·link_scale``) is placed on the desired path at evenly spaced
    times (encoders exact, camera with Gaussian noise σ = ``noise`` [m]); returns the
    :class:`~taskspace.identify.fit.Fit` of :func:`~taskspace.identify.link_lengths`.
    """
    traj = paper_two_link(l1, l2, duration)
    t1, t2 = l1 * link_scale[0], l2 * link_scale[1]
    times = np.linspace(0.0, duration, n_samples)
    x_path = traj.sample_many(times).x
    q = np.array([two_link_ik(x, t1, t2) for x in x_path])
    rng = np.random.default_rng(seed)
    x_true = np.column_stack(
        [t1 * np.cos(q[:, 0]) + t2 * np.cos(q.sum(1)), t1 * np.sin(q[:, 0]) + t2 * np.sin(q.sum(1))]
    )
    return link_lengths(q, x_true + rng.normal(0.0, noise, x_true.shape))


def _arms(spec: RunSpec) -> tuple[Arm, Arm]:
    """(true arm, model arm the controller starts with)."""
    true_arm = Arm.two_link(*spec.true_lengths, spec.m1, spec.m2)
    if spec.model == "exact":
        return true_arm, true_arm
    if spec.model == "eq10":
        assert spec.fitted is not None, "model 'eq10' needs the fitted lengths"
        return true_arm, Arm.two_link(*spec.fitted, spec.m1, spec.m2)
    return true_arm, Arm.two_link(spec.l1, spec.l2, spec.m1, spec.m2)


def start_q(spec: RunSpec, traj: PaperTwoLink) -> np.ndarray:
    """The true arm at rest on the start of the path (eq. 6 IK), plus ``spec.offset``."""
    return two_link_ik(traj.sample(0.0).x, *spec.true_lengths) + spec.offset


def run_spec(spec: RunSpec) -> RunOutput:
    """Simulate one run; a divergence or a singular J stops it but the run is kept."""
    from .paper_stability import frozen_pose_trace

    cpu0 = time.process_time()
    true_arm, model = _arms(spec)
    traj = paper_two_link(spec.l1, spec.l2, spec.duration)
    motor = DCMotor.paper_default()
    plant = Plant(true_arm, motors=[motor] * 2)
    runner, ctrl = make_controller(model, spec)
    online = None
    if spec.model == "online":
        prior = 0.2 / spec.camera_noise  # prior std 0.2 m, in units of σ
        rls = OnlineLinkLengths(0.999, 2, initial=[spec.l1, spec.l2], initial_std=prior)
        runner = online = OnlineIdentified(runner, ctrl, rls, (spec.m1, spec.m2))
    sensors = (
        None if spec.model == "exact" else Sensors(camera_noise=spec.camera_noise, seed=spec.seed)
    )
    n = max(1, round((spec.duration + spec.hold) / spec.dt))
    result, status = _simulate(plant, runner, traj, n * spec.dt, spec, sensors)
    history = None
    if online is not None:
        history = (
            np.array([h[0] for h in online.history]),
            np.array([h[1] for h in online.history]),
        )
    trace = None
    if spec.stability_step > 0 and spec.offset == 0.0:
        times = np.arange(0.0, spec.duration + 1e-9, spec.stability_step)
        trace = frozen_pose_trace(
            plant, traj, times, spec.true_lengths, _controller_at(spec, model, history), spec.dt
        )
    return RunOutput(spec, result, status, trace, history, time.process_time() - cpu0)


def _controller_at(
    spec: RunSpec, model: Arm, history: tuple[np.ndarray, np.ndarray] | None
) -> Callable[[float], tuple[Controller, TaskSpaceController]]:
    """``t → controller``: on ``model``, or on the online estimate in force at ``t``."""

    def at(t: float) -> tuple[Controller, TaskSpaceController]:
        arm = model
        if history is not None:
            j = max(int(np.searchsorted(history[0], t, side="right")) - 1, 0)
            l1, l2 = (float(v) for v in history[1][j])
            arm = Arm.two_link(l1, l2, spec.m1, spec.m2)
        return make_controller(arm, spec)

    return at


def _simulate(
    plant: Plant,
    ctrl: Controller,
    traj: PaperTwoLink,
    sim_time: float,
    spec: RunSpec,
    sensors: Sensors | None,
) -> tuple[Result, str]:
    try:
        with warnings.catch_warnings():  # saturation is reported in the table's columns
            warnings.simplefilter("ignore", SimulationWarning)
            res = simulate(
                plant, ctrl, traj, sim_time, spec.dt, start_q(spec, traj), sensors=sensors
            )
            return res, "ok"
    except SimulationError as err:
        if err.result is None or len(err.result) == 0:
            raise
        return err.result, f"diverged at t = {err.time:.3g} s"
    except SingularJacobianError as err:  # J⁻¹ met a singularity: keep the run so far
        result = getattr(err, "result", None)
        if result is None or len(result) == 0:
            raise
        return result, f"singular J at t = {getattr(err, 'time', math.nan):.3g} s"


__all__ = [
    "CAMERA_NOISE",
    "IDENTIFICATION_CASES",
    "LINK_SCALE",
    "MODELS",
    "PAPER_CASES",
    "READINGS",
    "OnlineIdentified",
    "PaperCase",
    "Reading",
    "RunOutput",
    "RunSpec",
    "VoltageIsU",
    "identify_eq10",
    "make_controller",
    "run_spec",
    "start_q",
]
