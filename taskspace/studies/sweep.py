"""Batch studies: gain grids and Monte Carlo over link-length errors and sensor noise.

The paper's question at scale: how do J⁻¹ (eq. 18) and Jᵀ (eq. 22) degrade as the
model error grows? A sweep is a list of :class:`~taskspace.studies.sweep_run.RunSpec` (plain
data), each turned into one summary row by :func:`~taskspace.studies.sweep_run.run_spec`::

    specs = ts.sweep_grid(mapping=["inverse", "transpose"],
                          link_error=[0.0, 0.01, 0.02, 0.05, 0.1], seed=range(20))
    res = ts.sweep(specs)                              # 2 local processes by default
    res = ts.sweep(specs, scheduler="tcp://host:8786")  # the same on a Dask cluster
    res.plot("out/sweep.png"); print(res.table())

Execution. Local processes (:class:`concurrent.futures.ProcessPoolExecutor`, one per
core) by default; ``scheduler="serial"`` runs in this process; a Dask scheduler address
or a ``distributed.Client`` runs on that cluster (through ``client.get_executor()``, the
same ``submit`` / ``as_completed`` code path); any ``concurrent.futures.Executor`` works.
A run depends only on its spec, so every backend gives the rows of a serial run (all
fields but ``wall_time`` and ``sim_rate``).

Files and resuming. Each finished row is appended at once as one JSON line to ``out``
(default ``out/sweep.jsonl``), keyed by the spec's stable ``run_id`` (a hash of the
resolved spec). Run again with the same file and the runs already there are not
redone: an interrupted sweep (Ctrl-C, a killed worker or machine) keeps what it
finished and resumes. A truncated last line (killed mid-write) is ignored.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import warnings
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._run_report import SATURATION_WARNING_TIME
from ..errors import ParameterError, SimulationError, SimulationWarning
from .sweep_batch import DEFAULT_BATCH, LOOPS, run_specs
from .sweep_exec import (
    CONNECT_TIMEOUT,
    DRAIN_TIMEOUT,
    BatchRunner,
    Row,
    RowWriter,
    Runner,
    Scheduler,
    execute,
    load_rows,
)
from .sweep_run import RunSpec, run_spec

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from tqdm import tqdm

DEFAULT_OUT = Path("out") / "sweep.jsonl"
"""Default results file (relative to the working directory)."""


# ----------------------------------------------------------------------------- specs
def sweep_grid(**axes: Any) -> list[RunSpec]:
    """The cartesian product of :class:`RunSpec` fields, later keywords varying fastest.

    A list, tuple, range or array is an axis; anything else (a string, a number, None)
    is held fixed. For ``gains`` one ``(kp, ki, kd)`` triple is fixed and a list of
    triples is an axis. Example: ``sweep_grid(mapping=["inverse", "transpose"],
    link_error=[0, 0.05], seed=range(10), duration=2.0)`` gives 40 specs.
    """
    names: list[str] = []
    values: list[list[Any]] = []
    for name, value in axes.items():
        names.append(name)
        values.append(_axis(name, value))
    return [RunSpec(**dict(zip(names, combo, strict=True))) for combo in itertools.product(*values)]


def _axis(name: str, value: Any) -> list[Any]:
    if name == "gains":
        if value is None or (len(value) == 3 and np.isscalar(value[0])):
            return [value]
        return [None if g is None else tuple(g) for g in value]
    if isinstance(value, (list, tuple, range, np.ndarray)):
        return [v.item() if isinstance(v, np.generic) else v for v in value]
    return [value]


def as_specs(specs: Iterable[RunSpec | Row]) -> list[RunSpec]:
    """RunSpecs from RunSpecs or dicts (e.g. rows of an earlier sweep)."""
    out = []
    for s in specs:
        if isinstance(s, RunSpec):
            out.append(s)
        elif isinstance(s, dict):
            out.append(RunSpec.from_dict(s))
        else:
            raise ParameterError(
                f"a sweep entry must be a RunSpec or a dict, got {type(s).__name__}"
            )
    return out


# ----------------------------------------------------------------------------- running
def _runners(runner: Runner, loop: str, chunk: int) -> tuple[Runner, BatchRunner | None]:
    """The one-spec runner and the batched one (``None``: spec by spec) of a sweep."""
    if loop not in LOOPS:
        raise ParameterError(f"sweep: loop must be one of {LOOPS}, got {loop!r}")
    if runner is not run_spec:
        return runner, None
    if loop == "python":
        return run_spec, run_specs if chunk > 1 else None
    return functools.partial(run_spec, loop=loop), (
        functools.partial(run_specs, loop=loop) if chunk > 1 else None
    )


def sweep(
    specs: Iterable[RunSpec | Row],
    *,
    out: str | Path | None = DEFAULT_OUT,
    scheduler: Scheduler = None,
    workers: int | None = None,
    resume: bool = True,
    progress: bool = True,
    runner: Runner = run_spec,
    batch: int | None = None,
    loop: str = "python",
) -> SweepResult:
    """Run every spec (once per distinct ``run_id``) and return their rows in spec order.

    Parameters
    ----------
    specs :
        :class:`RunSpec` objects (or dicts of their fields), e.g. from :func:`sweep_grid`.
    out :
        Results file (JSON lines), written as runs finish; ``None`` for none.
    scheduler :
        ``None`` / ``"processes"`` (local process pool), ``"serial"``, a Dask scheduler
        address ``"tcp://HOST:PORT"``, a ``distributed.Client`` or a
        ``concurrent.futures.Executor``.
    workers :
        Size of the local process pool (default: the number of cores).
    resume :
        Reuse the rows already in ``out``; ``False`` overwrites the file.
    progress :
        Show a tqdm progress bar.
    runner :
        ``spec → row`` (picklable for processes/Dask); default :func:`run_spec`.
    batch :
        With the default runner, the most specs one worker task simulates together in a
        lock-step batch (:func:`~taskspace.studies.sweep_batch.run_specs`, rows equal to
        :func:`run_spec`'s); default: :data:`~taskspace.studies.sweep_batch.DEFAULT_BATCH`,
        fewer so every worker gets a share. ``1`` runs spec by spec. A custom ``runner``
        always runs spec by spec.
    loop :
        With the default runner, :func:`taskspace.simulate`'s loop: ``"python"``
        (default; rows bit for bit the same on every machine) or ``"auto"`` /
        ``"compiled"``: the compiled loop per run where the extension is installed and
        covers the run (``run_specs(chunk, loop)``; ``benchmarks/batch.py`` measures it
        faster per run than the Python lock-step batches), rows equal to the Python
        loop's to ~1e-12, not bit for bit. A row does not record which loop made it.

    Raises
    ------
    KeyboardInterrupt, Exception
        Whatever stopped the sweep (Ctrl-C, a runner's bug, a killed worker). Runs not yet
        started are cancelled, those in flight are waited for (at most
        :data:`DRAIN_TIMEOUT`; a second Ctrl-C stops at once), and every finished row is
        in ``out``: the same call resumes from them.
    """
    spec_list = as_specs(specs)
    order = list(dict.fromkeys(s.run_id for s in spec_list))
    by_id = {s.run_id: s for s in spec_list}
    path = None if out is None else Path(out)
    done = load_rows(path) if path is not None and resume else {}
    rows = {rid: done[rid] for rid in order if rid in done}
    todo = [by_id[rid] for rid in order if rid not in rows]
    writer = RowWriter(path, truncate=not resume)
    bar = _bar(progress, len(order), len(rows))
    try:
        with warnings.catch_warnings():
            if scheduler == "serial":  # one summary below instead of a warning per run
                warnings.simplefilter("ignore", SimulationWarning)
            chunk = _chunk(batch, len(todo), scheduler, workers)
            one, batched = _runners(runner, loop, chunk)
            for spec, row in execute(todo, one, scheduler, workers, batched, chunk):
                row = {**row, "run_id": spec.run_id}
                rows[spec.run_id] = row
                writer.write(row)
                if bar is not None:
                    bar.update(1)
    except BrokenProcessPool as err:
        raise WorkerDiedError(
            f"a sweep worker process died ({len(rows)} of {len(order)} runs finished and kept"
            f"{' in ' + str(path) if path is not None else ''}): it was killed (out of memory?), "
            "or it re-ran your script on start-up, because workers start fresh and import "
            '__main__: call ts.sweep under `if __name__ == "__main__":`, or pass '
            "scheduler='serial'"
        ) from err
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    result = SweepResult([rows[rid] for rid in order], path)
    _warn_saturation(result.rows)
    return result


class WorkerDiedError(SimulationError):
    """A local sweep worker process died; the finished rows are kept in ``out``."""


def _chunk(batch: int | None, n: int, scheduler: Scheduler, workers: int | None) -> int:
    """Specs per worker task: ``batch``, or up to DEFAULT_BATCH shared over the workers."""
    if batch is not None:
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ParameterError(f"batch must be a positive integer, got {batch!r}")
        return batch
    if scheduler == "serial":
        return DEFAULT_BATCH
    local = scheduler is None or scheduler == "processes"
    share = workers if local and workers is not None else (os.cpu_count() or 1)
    return max(1, min(DEFAULT_BATCH, -(-n // max(share, 1))))


def _warn_saturation(rows: list[Row]) -> None:
    """One :class:`SimulationWarning` for the runs whose motor voltage sat at its limit.

    Counted like :func:`taskspace.simulate`'s per-run warning (which the sweep's runs do
    not show): at least :data:`SATURATION_WARNING_TIME` at ±max_voltage in total.
    """
    saturated = [
        r
        for r in rows
        if r.get("saturation") is not None
        and r["saturation"] * r.get("samples", 0) * r.get("dt", 0.0)
        >= SATURATION_WARNING_TIME - 1e-12
    ]
    if saturated:
        warnings.warn(
            f"{len(saturated)} of {len(rows)} runs had a motor voltage at ±max_voltage for "
            f">= {SATURATION_WARNING_TIME:g} s in total (row field 'saturation': the share of "
            "control periods); the commanded torque was not delivered there (check the gains "
            "or the trajectory)",
            SimulationWarning,
            stacklevel=3,
        )


def _bar(progress: bool, total: int, initial: int) -> tqdm | None:
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="sweep")


# ----------------------------------------------------------------------------- results
class SweepResult:
    """Rows of a sweep, in spec order (fields: :func:`~taskspace.studies.sweep_run.run_spec`).

    Attributes
    ----------
    rows :
        One dict per distinct run.
    path :
        The results file, or None.
    """

    def __init__(self, rows: Sequence[Row], path: Path | None = None) -> None:
        self.rows = list(rows)
        self.path = path

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[Row]:
        return iter(self.rows)

    def __repr__(self) -> str:
        seen = [r.get("status") for r in self.rows]
        counts = {s: seen.count(s) for s in dict.fromkeys(["ok", "diverged", "failed", *seen])}
        return (
            f"SweepResult({len(self)} runs, "
            + ", ".join(f"{v} {k}" for k, v in counts.items())
            + ")"
        )

    @classmethod
    def load(cls, path: str | Path) -> SweepResult:
        """Every row of a results file."""
        return cls(list(load_rows(path).values()), Path(path))

    def column(self, key: str) -> list[Any]:
        """The values of one field, row by row."""
        return [r.get(key) for r in self.rows]

    def aggregate(
        self, by: Sequence[str] = ("mapping", "noise", "link_error"), value: str = "max_error"
    ) -> list[Row]:
        """Rows grouped by equal ``by`` fields: n, median / p10 / p90 of ``value``, bad share.

        ``bad`` is the fraction of runs that diverged or failed; percentiles are over the
        runs that did neither.
        """
        groups: dict[tuple[object, ...], list[Row]] = {}
        for r in self.rows:
            groups.setdefault(tuple(_hashable(r.get(k)) for k in by), []).append(r)
        out = []
        for key in sorted(
            groups, key=lambda k: tuple((v is None, str(v) if isinstance(v, str) else v) for v in k)
        ):
            rs = groups[key]
            good = [r[value] for r in rs if not _bad(r) and r.get(value) is not None]
            q = np.percentile(good, [50, 10, 90]) if good else [math.nan] * 3
            out.append(
                {
                    **dict(zip(by, key, strict=True)),
                    "n": len(rs),
                    "median": float(q[0]),
                    "p10": float(q[1]),
                    "p90": float(q[2]),
                    "bad": sum(_bad(r) for r in rs) / len(rs),
                }
            )
        return out

    def table(
        self, by: Sequence[str] = ("mapping", "noise", "link_error"), value: str = "max_error"
    ) -> str:
        """:meth:`aggregate` as aligned text."""
        agg = self.aggregate(by, value)
        head = [*by, "n", f"median {value}", "p10", "p90", "diverged/failed"]
        lines = [head] + [
            [_fmt(a[k]) for k in by]
            + [
                str(a["n"]),
                _fmt(a["median"]),
                _fmt(a["p10"]),
                _fmt(a["p90"]),
                f"{100 * a['bad']:.0f} %",
            ]
            for a in agg
        ]
        widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
        return "\n".join(
            "  ".join(c.rjust(w) for c, w in zip(line, widths, strict=True)) for line in lines
        )

    def plot(self, path: str | Path | None = None, value: str = "max_error") -> Figure:
        """Error against model error ε, one line per mapping (and noise level).

        Left: median ``value`` over the seeds with its 10–90 % band (log scale); right:
        the share of runs that diverged or failed. Matplotlib is imported here (Agg when
        no display). Saves to ``path`` if given.
        """
        from .sweep_plot import plot_sweep

        return plot_sweep(self, path, value)


def _hashable(v: object) -> object:
    return tuple(v) if isinstance(v, list) else v


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _bad(row: Row) -> bool:
    """A run that diverged or failed (other statuses still give a number)."""
    return row.get("status") in ("diverged", "failed")


__all__ = [
    "CONNECT_TIMEOUT",
    "DEFAULT_OUT",
    "DRAIN_TIMEOUT",
    "RunSpec",
    "SweepResult",
    "WorkerDiedError",
    "as_specs",
    "load_rows",
    "run_spec",
    "sweep",
    "sweep_grid",
]
