"""ts.simulate_batch: every run equals the same run simulated alone, bit for bit."""

from __future__ import annotations

import itertools
import sys
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import pytest
from scipy.linalg.blas import daxpy

import taskspace as ts
from taskspace.errors import (
    DimensionError,
    ParameterError,
    SimulationError,
    SingularJacobianError,
    TaskspaceError,
)
from taskspace.result import _ARRAYS, _OPTIONAL
from taskspace.studies.sweep_run import RunSpec, start_and_path

FIELDS = _ARRAYS + _OPTIONAL  # every series a Result logs

Run = tuple[ts.Plant, ts.Controller, ts.Trajectory, np.ndarray]


def _two_link(scale: Sequence[float], gains: tuple[float, float, float], mapping: str) -> Run:
    model = ts.Arm.two_link()
    true = model.with_link_errors(length_scale=list(scale))
    plant = ts.Plant(true, [ts.DCMotor.paper_default()] * 2)
    ctrl = ts.TaskSpaceController(model, ts.PID(*gains), mapping=mapping)
    q0, path = start_and_path(RunSpec().resolved(), model)
    return plant, ctrl, path, q0


def _panda(scale: float, gains: tuple[float, float, float], mapping: str, **kw: object) -> Run:
    model = ts.Arm.from_example("panda")
    true = model.with_link_errors(length_scale=[scale] * model.nv)
    plant = ts.Plant(true)
    ctrl = ts.TaskSpaceController(model, ts.PID(*gains), mapping=mapping, **kw)  # type: ignore[arg-type]
    q0, path = start_and_path(RunSpec(arm="panda").resolved(), model)
    return plant, ctrl, path, q0


def _both(
    make: Callable[[], list[Run]], duration: float, **kw: object
) -> tuple[list[object], ts.BatchResults, list[list[str]], list[str]]:
    """Serial results (or errors) and batch results, with the warnings each path gave."""
    serial: list[object] = []
    serial_warnings = []
    for plant, ctrl, path, q0 in make():
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            try:
                serial.append(
                    ts.simulate(plant, ctrl, path, duration, 1e-3, q0, loop="python", **kw)
                )  # type: ignore[arg-type]
            except TaskspaceError as err:
                serial.append(err)
        serial_warnings.append([str(w.message) for w in seen])
    runs = make()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        batch = ts.simulate_batch(
            [r[0] for r in runs],
            [r[1] for r in runs],
            [r[2] for r in runs],
            duration,
            1e-3,
            [r[3] for r in runs],
            return_errors=True,
            **kw,  # type: ignore[arg-type]
        )
    return serial, batch, serial_warnings, [str(w.message) for w in seen]


def _same(a: ts.Result, b: ts.Result) -> None:
    assert len(a) == len(b)
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert np.array_equal(x, y, equal_nan=True), (f, np.nanmax(np.abs(x - y)))
    # meta["loop"] records which loop ran: the serial reference the Python loop, a batch
    # run the lock-step batch (or the Python loop when it was simulated on its own)
    ma, mb = dict(a.meta), dict(b.meta)
    assert ma.pop("loop")["kind"] == "python"
    assert mb.pop("loop")["kind"] in ("lockstep", "python")
    assert ma == mb


def _check(serial: list[object], batch: ts.BatchResults) -> None:
    assert len(serial) == len(batch)
    for a, b in zip(serial, batch, strict=True):
        assert type(a) is type(b)
        if isinstance(a, TaskspaceError):
            assert isinstance(b, TaskspaceError)
            assert str(a) == str(b)
            assert getattr(a, "time", None) == getattr(b, "time", None)
            ra, rb = getattr(a, "result", None), getattr(b, "result", None)
            assert (ra is None) == (rb is None)
            if ra is not None:
                _same(ra, rb)
        else:
            _same(a, b)  # type: ignore[arg-type]


def test_pmdc_monte_carlo_rows_are_bit_identical() -> None:
    """The paper's PMDC case with link errors, one run saturating its motors."""

    def make() -> list[Run]:
        return [
            _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "transpose"),
            _two_link((1.04, 0.97), (2000.0, 10000.0, 100.0), "transpose"),
            _two_link((0.95, 1.06), (2000.0, 10000.0, 100.0), "transpose"),
            _two_link((1.02, 1.01), (2e5, 1e5, 2e3), "transpose"),  # saturates: anti-windup
        ]

    serial, batch, w_serial, w_batch = _both(make, 0.3, substeps=2)
    _check(serial, batch)
    assert batch.reasons == [None] * 4 and all(batch.lockstep)
    assert np.abs(batch[3].voltage).max() == pytest.approx(ts.DCMotor.paper_default().max_voltage)
    assert sorted(w_batch) == sorted(itertools.chain(*w_serial))  # the same warnings, once per run


def test_more_runs_than_one_stacked_model_holds_are_bit_identical() -> None:
    """40 PMDC runs, each its own true arm: two stacked ABA models (32 + 8 arms)."""
    from taskspace._stacked import STACK_NV

    scales = 1.0 + 0.05 * np.random.default_rng(11).standard_normal((40, 2))
    assert STACK_NV // 2 < len(scales)

    def make() -> list[Run]:
        return [_two_link(tuple(s), (2000.0, 10000.0, 100.0), "transpose") for s in scales]

    serial, batch, _, _ = _both(make, 0.05)
    _check(serial, batch)
    assert all(batch.lockstep)


def test_describe_false_leaves_only_the_run_description_out() -> None:
    """``describe=False``: the same samples and meta, without ``meta["run"]``."""
    runs = [_two_link((1.03, 0.98), (2000.0, 10000.0, 100.0), "transpose") for _ in range(2)]
    plant, ctrl, path, q0 = _two_link((1.03, 0.98), (2000.0, 10000.0, 100.0), "transpose")
    alone = ts.simulate(plant, ctrl, path, 0.05, 1e-3, q0, loop="python")
    batch = ts.simulate_batch(
        [r[0] for r in runs], [r[1] for r in runs], [r[2] for r in runs], 0.05, 1e-3,
        [r[3] for r in runs], describe=False,
    )  # fmt: skip
    assert all(batch.lockstep)
    assert alone.meta["run"]["reproducible"]
    alone.meta["run"] = None
    for res in batch:
        assert isinstance(res, ts.Result) and "run" not in res.meta
        res.meta["run"] = None
        _same(alone, res)


def test_panda_with_limits_damping_and_mappings_is_bit_identical() -> None:
    """Torque-driven Panda: joint limits (brake, effort clip), damping, Jᵀ and DLS."""

    def make() -> list[Run]:
        return [
            _panda(1.0, (400.0, 0.0, 40.0), "transpose", joint_damping=1.0),
            _panda(1.03, (400.0, 0.0, 40.0), "transpose", joint_damping=1.0),
            _panda(0.98, (5e4, 1e3, 3e3), "transpose", joint_damping=1.0),  # limits act
        ]

    serial, batch, _, _ = _both(make, 0.15)
    _check(serial, batch)
    assert all(batch.lockstep)
    assert np.any(batch[2].limit_activity), "the limits path must be exercised"

    def make_dls() -> list[Run]:
        return [_panda(s, (300.0, 10.0, 30.0), "dls") for s in (1.0, 1.05)]

    serial, batch, _, _ = _both(make_dls, 0.1)
    _check(serial, batch)


def test_panda_resting_on_a_stop_is_stepped_by_its_own_stepper(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A joint on its stop takes the stepper's held-contact path; rows stay identical."""
    from taskspace._lockstep import BatchPlant

    own: list[int] = []
    by_own = BatchPlant._by_own

    def counted(self: BatchPlant, i: int, *args: object) -> None:
        own.append(i)
        by_own(self, i, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(BatchPlant, "_by_own", counted)
    arm = ts.Arm.from_example("panda")
    q_stop = start_and_path(RunSpec(arm="panda").resolved(), arm)[0].copy()
    q_stop[3] = arm.model.upperPositionLimit[3]  # elbow on its upper stop, at rest

    def make() -> list[Run]:
        runs = [_panda(s, (50.0, 0.0, 5.0), "transpose", gravity=False) for s in (1.0, 1.02)]
        return [(p, c, tr, q_stop if k == 0 else q0) for k, (p, c, tr, q0) in enumerate(runs)]

    serial, batch, _, _ = _both(make, 0.1)
    _check(serial, batch)
    assert 0 in own, "run 0 (on its stop) must be stepped by its own stepper"
    assert own.count(0) > own.count(1)


def test_errors_are_those_of_the_serial_run() -> None:
    """J⁻¹ at a singularity and a diverging run stop with the serial error and result."""

    def make() -> list[Run]:
        runs = [_two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "inverse")]
        p, c, tr, q0 = _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "inverse")
        runs.append((p, c, tr, np.array([0.3, 0.0])))  # stretched straight: J singular
        p, c, _, q0 = _two_link((1.0, 1.0), (1e9, 0.0, 1e9), "transpose")
        torque = ts.Plant(p.arm.with_armature(np.zeros(2)))  # no motors: nothing clips
        c = ts.TaskSpaceController(ts.Arm.two_link(), ts.PID(1e12, 0.0, 1e12), limits=False)
        runs.append((torque, c, ts.trajectories.Fixed([0.0, 1.5]), q0))
        return runs

    serial, batch, _, _ = _both(make, 0.3, substeps=2)
    _check(serial, batch)
    kinds = [type(r) for r in batch]
    assert kinds[0] is ts.Result
    assert issubclass(kinds[1], SingularJacobianError)
    assert issubclass(kinds[2], SimulationError) and "diverged" in str(batch[2])
    runs = make()
    with pytest.raises(type(batch[1])) as info:  # return_errors=False raises the first one
        ts.simulate_batch(
            *[[r[k] for r in runs] for k in range(3)], 0.3, 1e-3, [r[3] for r in runs]
        )
    if sys.version_info >= (3, 11):  # add_note: the run is named under the traceback
        assert "in run 1 of a batch of 3" in "\n".join(info.value.__notes__)


@pytest.mark.filterwarnings("ignore::taskspace.errors.SimulationWarning")
def test_sensors_noise_and_dropouts_are_bit_identical() -> None:
    def make() -> list[Run]:
        runs = [
            _two_link((1.0 + 0.02 * k, 1.0), (2000.0, 10000.0, 100.0), "transpose")
            for k in range(3)
        ]
        return runs

    def sensors() -> list[ts.Sensors | None]:
        return [
            ts.Sensors(camera_noise=1e-3, seed=1),
            None,
            ts.Sensors(camera_noise=5e-4, camera_dropout=0.2, encoder_resolution=1e-4, seed=2),
        ]

    serial = []
    for (p, c, tr, q0), s in zip(make(), sensors(), strict=True):
        serial.append(ts.simulate(p, c, tr, 0.2, 1e-3, q0, sensors=s, substeps=2, loop="python"))
    runs = make()
    batch = ts.simulate_batch(
        [r[0] for r in runs],
        [r[1] for r in runs],
        [r[2] for r in runs],
        0.2,
        1e-3,
        [r[3] for r in runs],
        sensors=sensors(),
        substeps=2,
    )
    _check(serial, batch)  # type: ignore[arg-type]
    assert np.isnan(batch[2].x_measured).any()  # dropouts happened


class _Custom(ts.TaskSpaceController):
    """A controller of one's own (a subclass may change step)."""


def test_runs_the_batch_does_not_cover_fall_back_with_the_reason() -> None:
    def make() -> list[Run]:
        p, _, tr, q0 = _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "transpose")
        custom = _Custom(ts.Arm.two_link(), ts.PID(2000.0, 10000.0, 100.0))
        runs = [(p, custom, tr, q0)]
        runs.append(_two_link((1.03, 1.0), (2000.0, 10000.0, 100.0), "transpose"))
        p, _, tr, q0 = _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "transpose")
        back = ts.TaskSpaceController(
            ts.Arm.two_link(), ts.PID(2000.0, 10000.0, 100.0, anti_windup="back_calculation")
        )
        runs.append((p, back, tr, q0))
        return runs

    serial, batch, _, _ = _both(make, 0.1, substeps=2)
    _check(serial, batch)
    assert batch.lockstep == [False, True, False]
    assert "_Custom" in str(batch.reasons[0])
    assert "back_calculation" in str(batch.reasons[2])


def test_mimic_joints_are_simulated_on_their_own() -> None:
    """A mimic-joint arm: its own run (the batched ABA of the limit screen crashed on it)."""
    from test_mimic_and_names import gripper_urdf, needs_mimic

    if needs_mimic.args[0]:
        pytest.skip("this Pinocchio builds no mimic joints")
    arm = ts.Arm.from_urdf(gripper_urdf(), ee="right")
    target = np.array([0.4, 0.0, 0.05])

    def make(limits: bool) -> Callable[[], list[Run]]:
        def runs() -> list[Run]:
            pid = ts.PID(10.0, 0.0, 1.0)
            ctrl = [ts.TaskSpaceController(arm, pid.copy(), limits=limits) for _ in "ab"]
            return [(ts.Plant(arm), c, target, None) for c in ctrl]  # type: ignore[misc]

        return runs

    serial, batch, _, _ = _both(make(False), 0.02)
    _check(serial, batch)
    assert batch.lockstep == [False, False]
    assert all("mimic joints" in str(r) for r in batch.reasons)
    # with the joint limits (the shaper predicts with the plant's mimic dynamics): the
    # batch's run is the serial one, and neither raises
    outcomes = []
    for how in ("serial", "batch"):
        runs = make(True)()
        try:
            if how == "serial":
                plant, ctrl, path, q0 = runs[0]
                got: object = ts.simulate(plant, ctrl, path, 0.02, 1e-3, q0, loop="python")
            else:
                got = ts.simulate_batch(*[[r[k] for r in runs] for k in range(3)], 0.02)[0]
        except Exception as err:  # compared below, whatever it is
            got = f"{type(err).__name__}: {str(err).splitlines()[0]}"
        outcomes.append(got)
    assert not isinstance(outcomes[0], str) and not isinstance(outcomes[1], str), outcomes
    _same(outcomes[0], outcomes[1])  # type: ignore[arg-type]


def test_mixed_arms_run_as_separate_batches() -> None:
    def make() -> list[Run]:
        return [
            _panda(1.0, (300.0, 0.0, 30.0), "transpose"),
            _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "transpose"),
            _panda(1.02, (300.0, 0.0, 30.0), "transpose"),
        ]

    serial, batch, _, _ = _both(make, 0.05)
    _check(serial, batch)


def test_bad_input_is_a_clear_error() -> None:
    p, c, tr, q0 = _two_link((1.0, 1.0), (2000.0, 10000.0, 100.0), "transpose")
    with pytest.raises(ParameterError, match="at least one run"):
        ts.simulate_batch([], [], [], 0.1)
    with pytest.raises(DimensionError, match="1 plants but 2 controllers"):
        ts.simulate_batch([p], [c, c], [tr], 0.1)
    with pytest.raises(ParameterError, match="distinct controller"):
        ts.simulate_batch([p, p], [c, c], tr, 0.1)
    panda = ts.TaskSpaceController(ts.Arm.from_example("panda"), ts.PID(1.0))
    with pytest.raises(DimensionError, match="run 0: the controller's arm"):
        ts.simulate_batch([p], [panda], [tr], 0.1)
    with pytest.raises(ParameterError, match="whole number of control periods"):
        ts.simulate_batch([p], [c], [tr], 0.1005, 1e-3, [q0])
    out = ts.simulate_batch([p], [c], [tr], 0.1005, 1e-3, [q0], return_errors=True)
    assert isinstance(out[0], ParameterError) and out.lockstep == [False]


def test_the_batched_float_operations_match_the_serial_ones() -> None:
    """The identities the lock-step step relies on (numpy/BLAS on this machine)."""
    rng = np.random.default_rng(0)
    n = 97
    for m in range(1, 7):  # task dimensions
        E, I = rng.standard_normal((n, m)), rng.standard_normal((n, m))
        serial = I.copy()
        for row_e, row_i in zip(E, serial, strict=True):
            daxpy(row_e, row_i, a=1e-3)  # PID.update's ∫e += e dt
        assert np.array_equal(serial, I + E * 1e-3)
        G, S = rng.uniform(1, 1e4, (n, 3)), rng.standard_normal((n, 3, m))
        assert np.array_equal(
            np.matmul(G[:, None, :], S)[:, 0], [np.dot(g, s) for g, s in zip(G, S, strict=True)]
        )
        J, f = rng.standard_normal((n, m, 7)), rng.standard_normal((n, m))
        assert np.array_equal(
            np.matmul(f[:, None, :], J)[:, 0], [np.dot(a, b) for a, b in zip(f, J, strict=True)]
        )
    W, GT = rng.standard_normal((n, 30)), rng.standard_normal((30, 24))
    assert np.array_equal(np.matmul(W[:, None, :], GT)[:, 0], [np.dot(w, GT) for w in W])


def _physics(rows: Sequence[dict[str, object]]) -> list[dict[str, object]]:
    return [{k: v for k, v in r.items() if k not in ("wall_time", "sim_rate")} for r in rows]


@pytest.mark.filterwarnings("ignore::taskspace.errors.SimulationWarning")
def test_sweep_rows_from_lockstep_batches_equal_run_spec_rows(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import functools

    from taskspace.studies import sweep_run
    from taskspace.studies.sweep_batch import run_specs
    from taskspace.studies.sweep_run import run_spec

    # the reference: one run at a time on the Python loop (the compiled one, where it is
    # installed, is equal to it to 1e-12, not bit for bit)
    monkeypatch.setattr(sweep_run, "simulate", functools.partial(ts.simulate, loop="python"))

    specs = ts.sweep_grid(
        mapping=["transpose", "inverse"], link_error=[0.0, 0.05], seed=[0, 1], duration=0.1
    )
    specs.append(RunSpec(mapping="transpose", link_error=0.02, duration=0.05, noise=1e-3))
    specs.append(RunSpec(arm="panda", mapping="inverse", duration=0.05))  # J⁻¹ of a 3x7 J
    one = _physics([run_spec(s) for s in specs])
    assert _physics(run_specs(specs)) == one
    assert one[-1]["status"] == "failed" and "MappingError" in str(one[-1]["message"])
    res = ts.sweep(specs, out=None, scheduler="serial", progress=False, batch=3)
    assert _physics(res.rows) == one
    with pytest.raises(ParameterError, match="batch must be a positive integer"):
        ts.sweep(specs, out=None, scheduler="serial", progress=False, batch=0)


def test_benchmark_verdict_and_measurement() -> None:
    """benchmarks/batch.py: the verdict comes from both ratios; a tiny measurement runs."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "batch.py"
    spec = importlib.util.spec_from_file_location("bench_batch", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.verdict(6.0, 5.2).startswith("meets the goal")
    assert bench.verdict(6.0, 4.9) == "misses the goal (4.90x < 5x)"
    assert bench.verdict(4.0, 7.0) == "misses the goal (4.00x < 5x)"
    specs = ts.sweep_grid(link_error=0.05, seed=range(3), duration=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch, one, n_one = bench.measure(specs, 2)
        compiled, _, _ = bench.measure(specs, 2, loop="auto")
    assert n_one == 2 and min(batch.wall, batch.cpu, one.wall, one.cpu, compiled.cpu) > 0
    T = bench.Timing
    assert bench.should_use(T(1.0, 1.0), T(2.0, 2.0)) == "yes"
    assert bench.should_use(T(1.0, 3.0), T(2.0, 2.0)) == "no"
    assert bench.compiled_kind(specs[0])[0] in ("compiled", "python")


@pytest.mark.filterwarnings("ignore::taskspace.errors.SimulationWarning")
def test_run_specs_with_the_compiled_loop_equals_run_spec_with_it() -> None:
    """``loop="auto"``: the rows of run_spec(spec, "auto"); the Python rows to 1e-9."""
    from taskspace.studies.sweep_batch import run_specs
    from taskspace.studies.sweep_run import run_spec

    specs = ts.sweep_grid(link_error=[0.0, 0.05], seed=[0, 1], duration=0.05)
    specs.append(RunSpec(arm="panda", link_error=0.05, duration=0.03))
    auto = _physics(run_specs(specs, loop="auto"))
    assert auto == _physics([run_spec(s, "auto") for s in specs])
    python = _physics(run_specs(specs))
    for a, p in zip(auto, python, strict=True):
        assert a["status"] == p["status"] and a["samples"] == p["samples"]
        for key in ("max_error", "rms_error", "final_error", "min_manipulability"):
            assert a[key] == pytest.approx(p[key], rel=1e-9, abs=1e-15)
    with pytest.raises(ParameterError, match="loop must be one of"):
        run_specs(specs, loop="fast")
    for batch in (1, 3):
        res = ts.sweep(
            specs, out=None, scheduler="serial", progress=False, batch=batch, loop="auto"
        )
        assert _physics(res.rows) == auto
    with pytest.raises(ParameterError, match="sweep: loop must be one of"):
        ts.sweep(specs, out=None, scheduler="serial", progress=False, loop="fast")
