"""How the paper study spends its two cores: run order, worker processes, figures meanwhile.

The study is 60 independent runs of one to seven seconds of CPU each, plus 13 figures
that each read a few of those runs. Three rules keep both cores busy until the end:

* **The runs go in the order the figures need them** (:func:`run_order`): first the
  runs of the earliest figure in the report, then those of the next one, and the runs
  no figure reads (the identification runs from the start offset) last; within each
  group the longest first (:func:`estimated_cost`), so the last runs to finish are
  short ones and no worker waits long for the other at the end.
* **The main process draws each figure as soon as its runs are in** (:func:`run_all`),
  while the workers go on with the remaining runs, instead of drawing them all after
  the last run. Drawing only reads finished runs, so each figure is the same file
  whenever it is drawn (a test compares the bytes with :func:`~.paper_figures.write_figures`).
* **The worker processes import the library once**, in the forkserver before it forks
  them (:func:`executed`), rather than once per worker.

Nothing here changes what a run computes: every run is :func:`~.paper_runs.run_spec` of
its own :class:`~.paper_runs.RunSpec`, in whatever process and order.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ParameterError, SimulationError
from .paper_runs import RunOutput, RunSpec, run_spec

if TYPE_CHECKING:
    from .paper import PaperStudy
    from .paper_figures import FigureJob

COST_FACTOR = {"exact": 1.0, "nominal": 1.5, "eq10": 1.5, "online": 3.5}
"""CPU time of a run relative to a perfect-model run of the same length, by model
(measured on the full study: the camera model and the online estimator's update at
every period cost extra)."""

_PRELOAD = ["__main__", "taskspace.studies.paper_runs", "taskspace.studies.paper_stability"]


def estimated_cost(spec: RunSpec) -> float:
    """Relative CPU cost of a run: control periods × :data:`COST_FACTOR`, +10 % for the
    frozen-pose analysis."""
    periods = (spec.duration + spec.hold) / spec.dt
    return periods * COST_FACTOR[spec.model] * (1.1 if spec.stability_step > 0 else 1.0)


def run_order(specs: Sequence[RunSpec], jobs: Sequence[FigureJob]) -> list[RunSpec]:
    """``specs`` sorted by the first figure (index in ``jobs``) that reads them, then by
    :func:`estimated_cost`, longest first; runs no figure reads come last."""
    first: dict[str, int] = {}
    for i, job in enumerate(jobs):
        for key in job.needs:
            first.setdefault(key, i)
    return sorted(specs, key=lambda s: (first.get(s.key, len(jobs)), -estimated_cost(s)))


def check_workers(workers: int) -> None:
    """Raise :class:`ParameterError` unless ``workers`` is an integer >= 1."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")


def executed(
    specs: Sequence[RunSpec], workers: int, started: Callable[[], None] = lambda: None
) -> Iterator[RunOutput]:
    """:func:`run_spec` of every spec, in-line (``workers == 1``) or in ``workers``
    processes; outputs in the order they finish. ``started()`` is called once the
    workers have their work (before the first run in-line). Work not started is
    cancelled when the caller stops early (an error while drawing)."""
    check_workers(workers)
    if workers == 1 or len(specs) == 1:
        started()
        yield from map(run_spec, specs)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing.context import BaseContext

    ctx: BaseContext
    if "forkserver" in multiprocessing.get_all_start_methods():
        server = multiprocessing.get_context("forkserver")
        server.set_forkserver_preload(_PRELOAD)  # imported once, before the workers fork
        ctx = server
    else:
        ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(specs)), mp_context=ctx)
    try:
        futures = [pool.submit(run_spec, s) for s in specs]
        started()
        for fut in as_completed(futures):
            yield fut.result()
    except BrokenProcessPool as err:
        raise SimulationError(
            "a paper-study worker process died: it was killed (out of memory?), or it re-ran "
            "your script on start-up, because workers start fresh and import __main__: call "
            'run_paper_study under `if __name__ == "__main__":`, or pass workers=1'
        ) from err
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_all(
    out: Path,
    study: PaperStudy,
    specs: Sequence[RunSpec],
    jobs: Sequence[FigureJob],
    workers: int,
    report: Callable[[RunOutput], None],
) -> list[Path]:
    """Execute ``specs`` into ``study.outputs`` / ``study.results`` (which fill up as the
    runs finish) and draw each of ``jobs`` once every run it needs is in; returns the
    figure files in the order of ``jobs``."""
    pending = list(range(len(jobs)))
    drawn: dict[int, Path] = {}

    def draw_ready() -> None:
        for i in [i for i in pending if jobs[i].needs <= study.outputs.keys()]:
            drawn[i] = jobs[i].draw(out, study)
            pending.remove(i)

    # the figures that read no run are drawn while the workers start
    for o in executed(run_order(specs, jobs), workers, started=draw_ready):
        study.outputs[o.spec.key] = o
        study.results[o.spec.key] = o.result
        report(o)
        draw_ready()
    return [drawn[i] for i in sorted(drawn)]


__all__ = ["COST_FACTOR", "check_workers", "estimated_cost", "executed", "run_all", "run_order"]
