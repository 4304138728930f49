"""Many sweep runs in lock-step batches: :func:`run_specs`, the sweep's default runner.

``run_specs(specs)`` returns the rows :func:`~taskspace.studies.sweep_run.run_spec`
returns for those specs, one by one, in order (every field but ``wall_time`` and
``sim_rate``), but simulates the specs of equal ``duration`` and ``dt`` together with
:func:`taskspace.simulate_batch` (each run bit-identical to its own
:func:`taskspace.simulate`). :func:`taskspace.studies.sweep` hands each worker process
(or Dask task) a chunk of specs, so a 1000-run Monte Carlo pays the Python overhead of
a control period once per chunk instead of once per run (``benchmarks/batch.py``).

A row's ``wall_time`` is the time to build and summarise that run plus an equal share
of its batch's simulation time.

``run_specs(specs, loop="auto")`` instead simulates each spec by
:func:`taskspace.simulate` with that ``loop`` (the compiled loop where the extension is
installed and covers the run, one run at a time: it has no lock-step form), still
sharing what the specs share; its rows are those of ``run_spec(spec, loop="auto")``
(equal to the Python loop's to ~1e-12, not bit for bit). ``benchmarks/batch.py`` reports
both forms against one at a time with the same loop.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ..batch import simulate_batch
from ..errors import ParameterError, TaskspaceError
from ..result import Result
from .sweep_rows import Row, finish_row, new_row
from .sweep_run import RunInputs, RunSpec, build_run, simulate_inputs

DEFAULT_BATCH = 256
"""Most specs :func:`taskspace.studies.sweep` hands one worker at a time."""


LOOPS = ("python", "auto", "compiled")
"""The ``loop`` values :func:`run_specs` takes (:func:`taskspace.simulate`'s)."""


def run_specs(specs: Sequence[RunSpec], loop: str = "python") -> list[Row]:
    """Simulate ``specs`` in lock-step batches; their rows in order (module docstring).

    ``loop="python"`` (default): lock-step batches, rows bit for bit those of
    ``run_spec(spec)``. ``"auto"`` / ``"compiled"``: one :func:`taskspace.simulate` per
    spec with that loop, rows those of ``run_spec(spec, loop)``.
    """
    if loop not in LOOPS:
        raise ParameterError(f"run_specs: loop must be one of {LOOPS}, got {loop!r}")
    resolved = [s.resolved() for s in specs]
    rows = [new_row(s) for s in resolved]
    values: list[Result | TaskspaceError | None] = [None] * len(resolved)
    own = [0.0] * len(resolved)  # [s] building each run
    shares = [0.0] * len(resolved)
    groups: dict[tuple[float, float], list[tuple[int, RunInputs]]] = {}
    shared: dict[object, object] = {}  # one nominal arm, path and start per kind of spec
    for k, (spec, row) in enumerate(zip(resolved, rows, strict=True)):
        start = time.perf_counter()
        try:
            run = build_run(spec, row, shared)
        except TaskspaceError as err:
            values[k] = err
            continue
        finally:
            own[k] = time.perf_counter() - start
        if loop == "python":
            groups.setdefault((spec.duration, spec.dt), []).append((k, run))
            continue
        start = time.perf_counter()
        values[k] = _alone(spec, run, loop)
        shares[k] = time.perf_counter() - start
    for (duration, dt), members in groups.items():
        t0 = time.perf_counter()
        runs = [r for _, r in members]
        out = simulate_batch(
            [r.plant for r in runs],
            [r.controller for r in runs],
            [r.path for r in runs],
            duration,
            dt,
            [r.q0 for r in runs],
            sensors=[r.sensors for r in runs],
            return_errors=True,
            describe=False,  # a row keeps a summary, not the run's description
        )
        share = (time.perf_counter() - t0) / len(members)
        for (k, _), result in zip(members, out, strict=True):
            values[k], shares[k] = result, share
    done = []
    for k, (spec, row, got) in enumerate(zip(resolved, rows, values, strict=True)):
        assert got is not None
        done.append(finish_row(spec, row, got, time.perf_counter() - own[k], shares[k]))
    return done


def _alone(spec: RunSpec, run: RunInputs, loop: str) -> Result | TaskspaceError:
    try:
        return simulate_inputs(spec, run, loop)
    except TaskspaceError as err:
        return err


__all__ = ["DEFAULT_BATCH", "LOOPS", "run_specs"]
