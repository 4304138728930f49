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

import itertools
import json
import math
import multiprocessing
import multiprocessing.context
import os
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._run_report import SATURATION_WARNING_TIME
from ..errors import ParameterError, SimulationError, SimulationWarning, TaskspaceWarning
from .sweep_run import RunSpec, run_spec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DEFAULT_OUT = Path("out") / "sweep.jsonl"
"""Default results file (relative to the working directory)."""

DRAIN_TIMEOUT = 600.0
"""Longest wait [s], after an interrupt, for the runs in flight to finish and be kept."""

Runner = Callable[[RunSpec], dict[str, Any]]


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


def as_specs(specs: Iterable[RunSpec | dict[str, Any]]) -> list[RunSpec]:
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


# ----------------------------------------------------------------------------- files
def load_rows(path: str | Path) -> dict[str, dict[str, Any]]:
    """Rows of a results file by ``run_id`` (later lines win; a broken last line is skipped)."""
    path = Path(path)
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    lines = path.read_text().splitlines()
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            rows[str(row["run_id"])] = row
        except (json.JSONDecodeError, KeyError, TypeError):
            if k != len(lines) - 1:
                warnings.warn(
                    f"{path}:{k + 1}: not a sweep row, skipped", TaskspaceWarning, stacklevel=2
                )
    return rows


class _Writer:
    """Appends one JSON line per finished run and flushes it at once."""

    def __init__(self, path: Path | None, truncate: bool) -> None:
        self.file = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            if not truncate and path.exists():
                _drop_cut_line(path)
            self.file = path.open("w" if truncate else "a", encoding="utf-8")

    def write(self, row: dict[str, Any]) -> None:
        if self.file is not None:
            self.file.write(json.dumps(row, allow_nan=False, default=_json_default) + "\n")
            self.file.flush()

    def close(self) -> None:
        if self.file is not None:
            os.fsync(self.file.fileno())
            self.file.close()


def _drop_cut_line(path: Path, block: int = 1 << 16) -> None:
    """Truncate a last line without its newline (a write cut by a kill)."""
    with path.open("rb+") as f:
        end = f.seek(0, os.SEEK_END)
        pos = end
        while pos > 0:
            start = max(0, pos - block)
            f.seek(start)
            chunk = f.read(pos - start)
            k = chunk.rfind(b"\n")
            if k >= 0:
                cut = start + k + 1
                break
            pos = start
        else:
            cut = 0
        if cut != end:
            f.truncate(cut)


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serializable")


# ----------------------------------------------------------------------------- running
def sweep(
    specs: Iterable[RunSpec | dict[str, Any]],
    *,
    out: str | Path | None = DEFAULT_OUT,
    scheduler: Any = None,
    workers: int | None = None,
    resume: bool = True,
    progress: bool = True,
    runner: Runner = run_spec,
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
    writer = _Writer(path, truncate=not resume)
    bar = _bar(progress, len(order), len(rows))
    try:
        with warnings.catch_warnings():
            if scheduler == "serial":  # one summary below instead of a warning per run
                warnings.simplefilter("ignore", SimulationWarning)
            for spec, row in _execute(todo, runner, scheduler, workers):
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


def _warn_saturation(rows: list[dict[str, Any]]) -> None:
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


def _bar(progress: bool, total: int, initial: int) -> Any:
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="sweep")


def _execute(
    todo: list[RunSpec], runner: Runner, scheduler: Any, workers: int | None
) -> Iterator[tuple[RunSpec, dict[str, Any]]]:
    """Yield ``(spec, row)`` as runs finish; on an error, first yield those already done."""
    if not todo:
        return
    if scheduler == "serial":
        for spec in todo:
            yield spec, runner(spec)
        return
    with _executor(scheduler, workers, len(todo)) as executor:
        futures: dict[Future[dict[str, Any]], RunSpec] = {
            executor.submit(runner, spec): spec for spec in todo
        }
        seen: set[Future[dict[str, Any]]] = set()
        try:
            for fut in as_completed(futures):
                seen.add(fut)
                yield futures[fut], fut.result()
        except GeneratorExit:
            raise
        except BaseException:
            # stop what has not started, let the runs in flight finish, keep every result
            rest = [fut for fut in futures if fut not in seen]
            for fut in rest:
                fut.cancel()
            wait(rest, timeout=DRAIN_TIMEOUT)
            for fut in rest:
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    yield futures[fut], fut.result()
            raise
        finally:
            for fut in futures:
                fut.cancel()


class WorkerDiedError(SimulationError):
    """A local sweep worker process died; the finished rows are kept in ``out``."""


@contextmanager
def _executor(scheduler: Any, workers: int | None, n_runs: int) -> Iterator[Executor]:
    if scheduler is None or scheduler == "processes":
        n = workers if workers is not None else (os.cpu_count() or 1)
        if n < 1:
            raise ParameterError(f"workers must be >= 1, got {workers!r}")
        pool = ProcessPoolExecutor(
            max_workers=min(n, n_runs), mp_context=_process_context(), initializer=_quiet_worker
        )
        ok = False
        try:
            yield pool
            ok = True
        finally:
            pool.shutdown(wait=ok, cancel_futures=True)
    elif isinstance(scheduler, str):
        client = _dask_client(scheduler)
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
    elif callable(getattr(scheduler, "get_executor", None)):  # a distributed.Client
        yield scheduler.get_executor(pure=False)
    elif isinstance(scheduler, Executor):
        yield scheduler
    else:
        raise ParameterError(
            f"scheduler must be None, 'processes', 'serial', a Dask address 'tcp://HOST:PORT', "
            f"a distributed.Client or a concurrent.futures.Executor, got {scheduler!r}"
        )


def _process_context() -> multiprocessing.context.BaseContext:
    """Workers started by a fork server (Unix) or spawned, never forked from this process.

    Forking a process that runs threads (the pool's own manager thread, Dask, a GUI) can
    copy a held lock into the child and deadlock it (seen with Python 3.12 when a worker
    died and the pool restarted); the fork server is a clean single-threaded process.
    """
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["taskspace.studies.sweep_run"])  # imported once, not per worker
    return ctx


def _quiet_worker() -> None:
    """Process-pool initializer: no per-run SimulationWarning (the sweep sums them up)."""
    warnings.simplefilter("ignore", SimulationWarning)


def _dask_client(address: str) -> Any:
    if "://" not in address:
        raise ParameterError(
            f"scheduler {address!r} is not 'processes', 'serial' nor a Dask scheduler address "
            f"like 'tcp://127.0.0.1:8786'"
        )
    try:
        from distributed import Client
    except ImportError as err:
        raise ParameterError(
            "a Dask scheduler needs the 'distributed' package: pip install 'taskspace[sweep]'"
        ) from err
    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except OSError as err:  # nothing listening there, or not a Dask scheduler
        raise ParameterError(
            f"cannot reach a Dask scheduler at {address!r} within {CONNECT_TIMEOUT:g} s ({err}); "
            "start one (`dask scheduler`, then `dask worker ADDRESS`) or use the scheduler "
            "'processes'"
        ) from None


CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a Dask scheduler to answer before giving up."""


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

    def __init__(self, rows: Sequence[dict[str, Any]], path: Path | None = None) -> None:
        self.rows = list(rows)
        self.path = path

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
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
    ) -> list[dict[str, Any]]:
        """Rows grouped by equal ``by`` fields: n, median / p10 / p90 of ``value``, bad share.

        ``bad`` is the fraction of runs that diverged or failed; percentiles are over the
        runs that did neither.
        """
        groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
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


def _hashable(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _bad(row: dict[str, Any]) -> bool:
    """A run that diverged or failed (other statuses still give a number)."""
    return row.get("status") in ("diverged", "failed")


__all__ = [
    "DEFAULT_OUT",
    "RunSpec",
    "SweepResult",
    "as_specs",
    "load_rows",
    "run_spec",
    "sweep",
    "sweep_grid",
]
