"""The per-run cost of ``ts.simulate`` around its loop, against an older tree, same run.

Every case of ``cases.py`` is run through :func:`cases.taskspace_run` with the Python and
the compiled loop, at each duration of ``--durations`` (default 0.02 s, 1 s and 4 s). Two
worker processes stay up, one importing the old tree and one this tree, and the runs
alternate between them one by one (old, new, new, old, ...; ``--runs`` of each), so both
see the same machine load; the table gives the median and the minimum wall and CPU time
per run and the old/new ratios. The old tree is the package as it was at ``--ref``
(``git archive``), or the ``taskspace/`` in the folder ``--old-tree``; both use the same
``cases.py`` and the same installed extension, unless ``--old-ext`` / ``--new-ext`` name a
folder holding another build of ``taskspace_loop`` (``/work/wt/NAME/.ext``, put first on
that worker's path; the header names the module each worker loaded): then the compiled
loops of two builds are compared. The loop's own cost grows with the duration and the rest
does not: the 0.02 s run is nearly all fixed cost, and with ``T₁ < T₂`` the fixed cost per
run is also estimated as ``t(T₁) − T₁ (t(T₂) − t(T₁)) / (T₂ − T₁)``. The old and new
results are compared too (``same``: every array bit-identical and ``meta`` equal).

    python benchmarks/fixed_cost.py [--ref REV | --old-tree DIR] [--runs 9]
        [--durations 0.02 1 4] [--cases panda ...] [--loops compiled]
        [--old-ext DIR] [--new-ext DIR]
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

WORKER = r"""
import hashlib, json, sys, time, warnings
sys.path[:1] = [sys.argv[2], sys.argv[1]]  # this tree's taskspace, then cases.py (not the cwd)
import numpy as np
import taskspace
assert taskspace.__file__.startswith(sys.argv[2]), (taskspace.__file__, sys.argv[2])
from cases import case_named, taskspace_run
warnings.simplefilter("ignore")
cases = {}
for line in sys.stdin:
    job = json.loads(line)
    case = cases.setdefault(job["case"], case_named(job["case"]))
    w, c = time.perf_counter(), time.process_time()
    res = taskspace_run(case, job["duration"], loop=job["loop"])
    w, c = time.perf_counter() - w, time.process_time() - c
    digest = hashlib.sha256(json.dumps(res.meta, sort_keys=True).encode())
    for k, v in sorted(vars(res).items()):
        if isinstance(v, np.ndarray):
            digest.update(k.encode() + str(v.dtype).encode() + str(v.shape).encode() + v.tobytes())
    digest = digest.hexdigest()
    ext = getattr(sys.modules.get("taskspace_loop._loop"), "__file__", None)
    print(json.dumps({"wall": w, "cpu": c, "digest": digest, "ext": ext}), flush=True)
"""
CASES = ("two_link", "panda", "ur5_pose", "pmdc", "panda_osc")


def old_tree(ref: str) -> Path:
    """The package at ``ref`` in a temporary folder."""
    tmp = Path(tempfile.mkdtemp(prefix="ts_fixed_cost_"))
    archive = subprocess.run(
        ["git", "archive", ref, "taskspace"], cwd=ROOT, check=True, capture_output=True
    )
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive.stdout, check=True)
    return tmp


class Worker:
    """A process importing ``tree``'s taskspace that runs one case per request."""

    def __init__(self, tree: Path, ext: str | None = None) -> None:
        first = [str(tree)] + ([str(Path(ext).resolve())] if ext else [])
        path = os.pathsep.join([*first, os.environ.get("PYTHONPATH", "")])
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(ROOT / "benchmarks"), str(tree.resolve())],
            env=dict(os.environ, PYTHONPATH=path),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def run(self, case: str, loop: str, duration: float) -> dict[str, float | str]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps({"case": case, "loop": loop, "duration": duration}))
        self.proc.stdin.write("\n")
        self.proc.stdin.flush()
        out: dict[str, float | str] = json.loads(self.proc.stdout.readline())
        return out

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def _fixed(t: dict[float, float], a: float, b: float) -> float:
    return t[a] - a * (t[b] - t[a]) / (b - a)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default=DEFAULT_REF)
    parser.add_argument("--old-tree", help="a folder holding the old taskspace/ (instead of --ref)")
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--durations", type=float, nargs="+", default=[0.02, 1.0, 4.0])
    parser.add_argument("--cases", nargs="+", default=list(CASES))
    parser.add_argument("--loops", nargs="+", default=["python", "compiled"])
    parser.add_argument("--old-ext", help="a folder holding the old build of taskspace_loop")
    parser.add_argument("--new-ext", help="a folder holding the new build of taskspace_loop")
    args = parser.parse_args(argv)
    durations = sorted(args.durations)
    workers = {
        "old": Worker(Path(args.old_tree) if args.old_tree else old_tree(args.ref), args.old_ext),
        "new": Worker(ROOT, args.new_ext),
    }
    load = [os.getloadavg()[0]]
    rows = []
    for case in args.cases:
        for loop in args.loops:
            for w in workers.values():
                w.run(case, loop, 0.1)  # imports, the first run's caches
            for duration in durations:
                got: dict[str, list[dict[str, float | str]]] = {"old": [], "new": []}
                for r in range(args.runs):
                    for label in ("old", "new") if r % 2 == 0 else ("new", "old"):
                        got[label].append(workers[label].run(case, loop, duration))
                rows.append((case, loop, duration, got))
                load.append(os.getloadavg()[0])
    for w in workers.values():
        w.close()
    _print(args, rows, load, durations)
    return 0


def _stat(runs: list[dict[str, float | str]], key: str) -> tuple[float, float]:
    values = [float(r[key]) for r in runs]
    return 1e3 * statistics.median(values), 1e3 * min(values)


def _print(args: argparse.Namespace, rows: list, load: list[float], durations: list[float]) -> None:
    loads = f"{min(load):.2f}-{max(load):.2f}"
    old, new = args.old_tree or args.ref, "working tree"
    old += f" with {args.old_ext}" if args.old_ext else ""
    new += f" with {args.new_ext}" if args.new_ext else ""
    print(f"old = {old}, new = {new}; load average (1 min) {loads}")
    for label in ("old", "new"):
        print(f"{label} extension: {rows[-1][3][label][-1].get('ext')}")
    print(f"{args.runs} runs of each, alternating; ms per run: median (min)")
    print(
        f"{'case':10} {'loop':8} {'T [s]':>5} {'old wall':>15} {'new wall':>15} {'ratio':>5}"
        f" {'old cpu':>15} {'new cpu':>15} {'ratio':>5}  same"
    )
    med: dict[tuple[str, str, str, float], float] = {}
    for case, loop, duration, got in rows:
        cells, ratios = [], []
        for key in ("wall", "cpu"):
            (mo, lo), (mn, ln) = _stat(got["old"], key), _stat(got["new"], key)
            if key == "wall":
                med[("old", case, loop, duration)], med[("new", case, loop, duration)] = mo, mn
            cells.append(f"{mo:7.2f} ({lo:6.2f}) {mn:7.2f} ({ln:6.2f}) {mo / mn:5.2f}")
            ratios.append(mo / mn)
        same = all(r["digest"] == got["old"][0]["digest"] for r in got["old"] + got["new"])
        print(f"{case:10} {loop:8} {duration:5g} {cells[0]} {cells[1]}  {same}")
    if len(durations) >= 3:
        a, b = durations[1], durations[-1]
        print(
            f"\nfixed cost per run (median wall, ms): t({durations[0]:g} s); extrapolated from "
            f"{a:g} s and {b:g} s"
        )
        for case in args.cases:
            for loop in args.loops:
                parts = []
                for label in ("old", "new"):
                    t = {d: med[(label, case, loop, d)] for d in durations}
                    parts.append(f"{label} {t[durations[0]]:6.2f} / {_fixed(t, a, b):6.2f}")
                print(f"  {case:10} {loop:8} " + "   ".join(parts))


if __name__ == "__main__":
    raise SystemExit(main())
