"""The compiled loop's C++ cost per control period against the C++ floor's, same run.

For each case of ``cases.py`` the configuration ``ts.simulate(..., loop="compiled")`` hands
the extension is captured once per duration, and ``taskspace_loop._loop.run`` is then timed
on it directly (no Python around it), next to the C++ floor (``floor.py``'s
``Floor.run``, which also samples its trajectory). Both are run at two durations
``T₁ < T₂``; the cost per period is the slope ``(t(T₂) − t(T₁)) / (n₂ − n₁)`` (best of
``--repeat`` runs, both clocks), which leaves out what a run pays once (loading the
models, converting the arrays). The last column is the period's share of a whole
``taskspace_run(case, T₂, loop="compiled")``: the rest of that run is its fixed cost.

``--other DIR`` (a folder holding another build of ``taskspace_loop``, e.g.
``/work/wt/NAME/.ext``) times that build too, in the same process and in turns with the
installed one, and says whether its results are bit-identical (every array of the run).

    python benchmarks/cpp_period.py [--cases two_link panda pmdc] [--durations 1 4]
        [--repeat 5] [--other DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import cases as bench_cases  # type: ignore[import-not-found]
import floor as bench_floor  # type: ignore[import-not-found]
import numpy as np

import taskspace.compiled as compiled

Args = tuple[dict[str, Any], dict[str, Any], dict[str, Any]]


def captured(module: ModuleType, case: bench_cases.Case, duration: float) -> Args:
    """The (plant, controller, run) configuration the compiled loop gets for ``case``."""
    seen: list[Args] = []
    real = module.run

    def spy(plant: dict[str, Any], ctrl: dict[str, Any], run: dict[str, Any]) -> Any:
        seen.append((plant, ctrl, dict(run, progress=None)))
        return real(plant, ctrl, run)

    module.run = spy
    try:
        res = bench_cases.taskspace_run(case, duration, loop="compiled")
    finally:
        module.run = real
    if res.meta["loop"]["kind"] != "compiled":
        raise SystemExit(f"{case.name}: not run by the compiled loop: {res.meta['loop']}")
    return seen[-1]


def best(fn: Callable[[float], object], duration: float, repeat: int) -> tuple[float, float]:
    """The best wall and CPU time of ``repeat`` calls ``fn(duration)`` [s]."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn(duration)
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def load_other(folder: str) -> ModuleType:
    """``taskspace_loop._loop`` of another build, under another package name."""
    found = sorted(Path(folder).glob("taskspace_loop/_loop.*.so"))
    if not found:
        raise SystemExit(f"no taskspace_loop/_loop.*.so under {folder}")
    spec = importlib.util.spec_from_file_location("other_build._loop", found[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def identical(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Are two results of ``_loop.run`` the same, array for array and bit for bit?"""
    if a.keys() != b.keys():
        return False
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True):
                return False
        elif isinstance(x, float) and isinstance(y, float):
            if not (x == y or (np.isnan(x) and np.isnan(y))):
                return False
        elif x != y:
            return False
    return True


def time_case(
    case: Any,
    builds: dict[str, ModuleType],
    floor: Any,
    durations: tuple[float, float],
    repeat: int,
) -> None:
    """Print the per-period cost of each build and of the floor on ``case``."""
    t1, t2 = durations
    args = {t: captured(builds["installed"], case, t) for t in durations}
    n = {t: args[t][2]["n_steps"] for t in durations}
    if "other" in builds:
        same = identical(builds["installed"].run(*args[t2]), builds["other"].run(*args[t2]))
        print(f"{case.name:10s} other build bit-identical to the installed one: {same}")

    def of(module: ModuleType) -> Callable[[float], object]:
        return lambda t: module.run(*args[t])

    timed = {**{k: of(m) for k, m in builds.items()}, "floor": lambda t: floor.run(case, t)}
    slope: dict[str, list[float]] = {}
    for _ in range(2):  # in turns, so that every loop sees the same load
        for label, fn in timed.items():
            w1, c1 = best(fn, t1, repeat)
            w2, c2 = best(fn, t2, repeat)
            per = [(w2 - w1) / (n[t2] - n[t1]), (c2 - c1) / (n[t2] - n[t1])]
            old = slope.get(label, [np.inf, np.inf])
            slope[label] = [min(old[0], per[0]), min(old[1], per[1])]

    def whole_run(t: float) -> object:
        return bench_cases.taskspace_run(case, t, loop="compiled")

    whole, _ = best(whole_run, t2, repeat)
    fw, fc = slope["floor"]
    for label, (w, c) in slope.items():
        share = "" if label == "floor" else f"{w * n[t2] / whole:6.0%}"
        print(
            f"{case.name:10s} {label:9s} {w * 1e6:8.3f} {c * 1e6:8.3f} "
            f"{w / fw:4.2f}/{c / fc:4.2f} {share}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["two_link", "panda", "pmdc"])
    ap.add_argument("--durations", nargs=2, type=float, default=[1.0, 4.0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--other", default=None, help="a folder holding another build")
    a = ap.parse_args()
    module, why = compiled.extension()
    if module is None:
        raise SystemExit(f"no compiled loop: {why}")
    floor = bench_floor.build()
    if isinstance(floor, str):
        raise SystemExit(floor)
    builds = {"installed": module}  # the build taskspace imports
    if a.other:
        builds["other"] = load_other(a.other)
    for name, mod in builds.items():
        print(f"{name}: {mod.__file__}")
    t1, t2 = a.durations
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min)")
    print(f"{'case':10s} {'loop':9s} {'wall us':>8s} {'CPU us':>8s} {'vs floor':>9s} {'share':>6s}")
    for name in a.cases:
        time_case(bench_cases.case_named(name), builds, floor, (t1, t2), a.repeat)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min)")


if __name__ == "__main__":
    main()
