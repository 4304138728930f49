"""How a sweep runs: its results file (JSON lines) and its executors (processes, Dask).

Split from :mod:`taskspace.studies.sweep`, which holds the public entry points.

Files. Each finished row is one JSON line, flushed at once (:class:`RowWriter`);
:func:`load_rows` reads them back by ``run_id``, skipping a last line cut by a kill.

Executors. :func:`execute` yields ``(spec, row)`` as runs finish on local processes (a
fork-server :class:`~concurrent.futures.ProcessPoolExecutor`, one per core), a Dask
cluster (``client.get_executor()``) or any :class:`concurrent.futures.Executor`, all
through the same ``submit`` / ``as_completed`` code; on an error it first yields the runs
already done.
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.context
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed, wait
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, cast

import numpy as np

from ..errors import ParameterError, SimulationWarning, TaskspaceWarning
from .sweep_rows import Row
from .sweep_run import RunSpec

if TYPE_CHECKING:
    from distributed import Client


Runner = Callable[[RunSpec], Row]
"""``spec → row`` (picklable for processes and Dask)."""

BatchRunner = Callable[[Sequence[RunSpec]], list[Row]]
"""``specs → rows`` in spec order: a runner that takes several specs at once."""

DRAIN_TIMEOUT = 600.0
"""Longest wait [s], after an interrupt, for the runs in flight to finish and be kept."""

CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a Dask scheduler to answer before giving up."""


class HasExecutor(Protocol):
    """A ``distributed.Client``: anything with ``get_executor(pure=...)``."""

    def get_executor(self, **kwargs: bool) -> Executor: ...


Scheduler = str | Executor | HasExecutor | None
"""``None`` / ``"processes"``, ``"serial"``, a Dask address, a Client or an Executor."""


# ----------------------------------------------------------------------------- files
def load_rows(path: str | Path) -> dict[str, Row]:
    """Rows of a results file by ``run_id`` (later lines win; a broken last line is skipped)."""
    path = Path(path)
    rows: dict[str, Row] = {}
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


class RowWriter:
    """Appends one JSON line per finished run and flushes it at once."""

    def __init__(self, path: Path | None, truncate: bool) -> None:
        self.file = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            if not truncate and path.exists():
                _drop_cut_line(path)
            self.file = path.open("w" if truncate else "a", encoding="utf-8")

    def write(self, row: Row) -> None:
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


def _json_default(x: object) -> object:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serializable")


# ----------------------------------------------------------------------------- executors
def execute(
    todo: list[RunSpec],
    runner: Runner,
    scheduler: Scheduler,
    workers: int | None,
    batch_runner: BatchRunner | None = None,
    batch: int = 1,
) -> Iterator[tuple[RunSpec, Row]]:
    """Yield ``(spec, row)`` as runs finish; on an error, first yield those already done.

    With ``batch_runner``, the specs go to it in chunks of at most ``batch`` (one task
    per chunk, rows yielded as each chunk finishes); else one task per spec to ``runner``.
    """
    if not todo:
        return
    chunks = [todo[k : k + batch] for k in range(0, len(todo), batch)] if batch_runner else []
    if scheduler == "serial":
        if batch_runner is not None:
            for chunk in chunks:
                yield from zip(chunk, batch_runner(chunk), strict=True)
            return
        for spec in todo:
            yield spec, runner(spec)
        return
    jobs = len(chunks) if batch_runner is not None else len(todo)
    with _executor(scheduler, workers, jobs) as executor:
        futures: dict[Future[list[Row]], list[RunSpec]] = {}
        if batch_runner is not None:
            futures.update({executor.submit(batch_runner, chunk): chunk for chunk in chunks})
        else:
            futures.update({executor.submit(_one, runner, spec): [spec] for spec in todo})
        seen: set[Future[list[Row]]] = set()

        def rows(fut: Future[list[Row]]) -> Iterator[tuple[RunSpec, Row]]:
            return zip(futures[fut], fut.result(), strict=True)

        try:
            for fut in as_completed(futures):
                seen.add(fut)
                yield from rows(fut)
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
                    yield from rows(fut)
            raise
        finally:
            for fut in futures:
                fut.cancel()


def _one(runner: Runner, spec: RunSpec) -> list[Row]:
    """One spec as a chunk of one (a worker task)."""
    return [runner(spec)]


@contextmanager
def _executor(scheduler: Scheduler, workers: int | None, n_runs: int) -> Iterator[Executor]:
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
    elif isinstance(scheduler, Executor):
        yield scheduler
    elif callable(getattr(scheduler, "get_executor", None)):  # a distributed.Client
        yield cast(HasExecutor, scheduler).get_executor(pure=False)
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


def _dask_client(address: str) -> Client:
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


__all__ = [
    "CONNECT_TIMEOUT",
    "DRAIN_TIMEOUT",
    "BatchRunner",
    "Row",
    "RowWriter",
    "Runner",
    "Scheduler",
    "execute",
    "load_rows",
]
