"""The per-run cost of ``ts.simulate`` around its loop, against an older tree, same run.

Every case of ``cases.py`` is run through :func:`cases.taskspace_run` with the Python and
the compiled loop, at two durations (default 1 s and 4 s); each (tree, case, loop,
duration) is timed ``--runs`` times in one subprocess (median wall and CPU time per run),
and the subprocesses alternate old and new tree ``--rounds`` times (the median over the
rounds is kept), so both trees see the same machine load. The old tree is the package as
it was at ``--ref`` (``git archive``); both use the same ``cases.py`` and the same installed
extension. The loop's own cost grows with the duration and the rest does not: with
``T₁ < T₂`` the fixed cost per run is estimated as ``t(T₁) − T₁ (t(T₂) − t(T₁)) / (T₂ − T₁)``.
The old and new results are compared too (``same``: every array bit-identical and
``meta`` equal).

    python benchmarks/fixed_cost.py [--ref REV] [--rounds 3] [--runs 5] [--durations 1 4]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF = "1eb6720"  # main before the fixed per-run costs were cut

TIMER = r"""
import hashlib, json, pickle, sys, time, warnings
sys.path.insert(0, sys.argv[1])
import numpy as np
from cases import cases, taskspace_run
durations, runs, out = json.loads(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
rows, digests = [], {}
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    for case in cases():
        for loop in ("python", "compiled"):
            taskspace_run(case, 0.1, loop=loop)  # imports, caches of the first run
            for duration in durations:
                wall, cpu = [], []
                for _ in range(runs):
                    w, c = time.perf_counter(), time.process_time()
                    res = taskspace_run(case, duration, loop=loop)
                    wall.append(time.perf_counter() - w)
                    cpu.append(time.process_time() - c)
                rows.append([case.name, loop, duration, sorted(wall)[runs // 2],
                             sorted(cpu)[runs // 2]])
                arrays = {k: v for k, v in vars(res).items() if isinstance(v, np.ndarray)}
                blob = pickle.dumps(({k: v.tobytes() for k, v in arrays.items()}, res.meta))
                digests[f"{case.name}/{loop}/{duration}"] = hashlib.sha256(blob).hexdigest()
with open(out, "w") as f:
    json.dump({"rows": rows, "digests": digests}, f)
"""


def old_tree(ref: str) -> Path:
    """The package at ``ref`` in a temporary folder."""
    tmp = Path(tempfile.mkdtemp(prefix="ts_fixed_cost_"))
    archive = subprocess.run(
        ["git", "archive", ref, "taskspace"], cwd=ROOT, check=True, capture_output=True
    )
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive.stdout, check=True)
    return tmp


def time_tree(tree: Path, durations: list[float], runs: int) -> dict[str, object]:
    """One subprocess timing every case with ``tree`` first on the path."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = f.name
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")])
    )
    args = [str(ROOT / "benchmarks"), json.dumps(durations), str(runs), out]
    subprocess.run([sys.executable, "-c", TIMER, *args], env=env, check=True)
    with open(out) as f:
        data: dict[str, object] = json.load(f)
    os.unlink(out)
    return data


def _medians(rounds: list[dict[str, object]]) -> dict[tuple[str, str, float], tuple[float, float]]:
    table: dict[tuple[str, str, float], list[tuple[float, float]]] = {}
    for data in rounds:
        for name, loop, duration, wall, cpu in data["rows"]:  # type: ignore[attr-defined]
            table.setdefault((name, loop, float(duration)), []).append((wall, cpu))
    return {
        k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
        for k, v in table.items()
    }


def _fixed(t: dict[float, float], durations: list[float]) -> float:
    a, b = durations[0], durations[-1]
    return t[a] - a * (t[b] - t[a]) / (b - a)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default=DEFAULT_REF)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--durations", type=float, nargs="+", default=[1.0, 4.0])
    args = parser.parse_args(argv)
    durations = sorted(args.durations)
    old = old_tree(args.ref)
    trees = {"old": old, "new": ROOT}
    rounds: dict[str, list[dict[str, object]]] = {"old": [], "new": []}
    load = [os.getloadavg()[0]]
    for _ in range(args.rounds):
        for label, tree in trees.items():
            rounds[label].append(time_tree(tree, durations, args.runs))
            load.append(os.getloadavg()[0])
    med = {label: _medians(r) for label, r in rounds.items()}
    same = {
        k: rounds["old"][0]["digests"][k] == rounds["new"][0]["digests"][k]  # type: ignore[index]
        for k in rounds["new"][0]["digests"]  # type: ignore[attr-defined]
    }
    loads = f"{min(load):.2f}-{max(load):.2f}"
    print(f"old = {args.ref}, new = working tree; load average (1 min) {loads}")
    print(f"median of {args.rounds} rounds x median of {args.runs} runs; ms per run")
    head = f"{'case':10} {'loop':8} {'T [s]':>5} {'old wall':>9} {'new wall':>9} {'ratio':>6}"
    print(head + f" {'old cpu':>8} {'new cpu':>8} {'ratio':>6}  same")
    for (name, loop, duration), (w_new, c_new) in med["new"].items():
        w_old, c_old = med["old"][(name, loop, duration)]
        print(
            f"{name:10} {loop:8} {duration:5g} {1e3 * w_old:9.2f} {1e3 * w_new:9.2f} "
            f"{w_old / w_new:6.2f} {1e3 * c_old:8.2f} {1e3 * c_new:8.2f} {c_old / c_new:6.2f}  "
            f"{same[f'{name}/{loop}/{duration}']}"
        )
    print("\nfixed cost per run (wall, ms; from the two durations):")
    for name, loop in sorted({(k[0], k[1]) for k in med["new"]}):
        fixed = {}
        for label in ("old", "new"):
            t = {d: med[label][(name, loop, d)][0] for d in durations}
            fixed[label] = _fixed(t, durations)
        print(f"  {name:10} {loop:8} old {1e3 * fixed['old']:6.2f}  new {1e3 * fixed['new']:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
