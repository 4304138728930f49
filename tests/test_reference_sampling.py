"""The compiled loop's references in a few calls equal the Python loop's blocks bit for bit."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

import taskspace as ts
from taskspace import _reference_sampling as rs
from taskspace._bounds import sample_references
from taskspace.simulate import _References

T = ts.trajectories
BLOCK = _References.BLOCK
POSE_A = [0.4, 0.1, 0.3, 0.1, 0.2, 0.3]
POSE_B = [0.5, 0.0, 0.2, -0.4, 0.9, 1.2]
KINDS: dict[str, Any] = {
    "fixed": lambda: T.Fixed([0.3, -0.2, 0.5]),
    "line": lambda: T.Line([0.5, 0.5], [0.8, 0.3], 0.37),
    "minjerk_pose": lambda: T.MinJerk(POSE_A, POSE_B, 0.3),
    "circle": lambda: T.Circle(center=[0.6, 0.4], radius=0.1, period=0.9),
    "circle_ramp": lambda: T.Circle(center=[0.6, 0.4, 0.2], radius=0.1, period=0.5, ramp_time=0.2),
    "circle_turning": lambda: T.Circle(
        center=POSE_A,
        radius=0.3,
        period=0.2,
        axes=[[1, 0, 0, 0, 0, 0.7], [0, 1, 0, 0.5, 0, 0]],
        ramp_time=0.05,
    ),
    "paper": T.paper_two_link,
}


def _blockwise(traj: ts.Trajectory, n: int, dt: float) -> list[np.ndarray]:
    """What the Python loop samples: one call per block of BLOCK samples."""
    parts = [
        sample_references(traj, np.arange(k, min(k + BLOCK, n)) * dt, traj.dim)
        for k in range(0, n, BLOCK)
    ]
    return [np.concatenate([p[j] for p in parts]) for j in range(3)]


def _assert_identical(got: tuple[np.ndarray, ...], want: list[np.ndarray]) -> None:
    for a, b in zip(got, want, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape and a.flags.c_contiguous
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("n", [2, 255, 256, 257, 1001, 4001])
def test_one_call_equals_the_blocks(kind: str, n: int) -> None:
    traj = KINDS[kind]()
    assert type(traj) in rs.ROW_WISE
    _assert_identical(rs.sample_run(traj, n, 1e-3, traj.dim, BLOCK), _blockwise(traj, n, 1e-3))


@pytest.mark.parametrize("n", [1025, 1281, 1537, 2049])
def test_chunk_edges_and_a_last_single_sample(n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks of 512 samples; the loop's last block of one sample stays a call of its own.

    A single time takes Pinocchio's exp/log in ``so3.compose``, which differs in the last
    bits from SciPy's: sampling it with its neighbours would change the reference.
    """
    monkeypatch.setattr(rs, "CHUNK", 2 * BLOCK)
    for kind in ("minjerk_pose", "circle_turning"):
        traj = KINDS[kind]()
        _assert_identical(rs.sample_run(traj, n, 2e-4, 6, BLOCK), _blockwise(traj, n, 2e-4))
    edges = rs.cuts(KINDS["circle_turning"](), n, BLOCK)
    assert (
        edges[0] == 0
        and edges[-1] == n
        and all(b - a <= 2 * BLOCK for a, b in itertools.pairwise(edges))
    )
    assert (edges[-2] == n - 1) == (n % BLOCK == 1)


def test_the_single_sample_rule_is_needed() -> None:
    """Without the separate last call the orientation rows differ: the rule is not idle."""
    traj, n = KINDS["minjerk_pose"](), BLOCK + 1
    one = sample_references(traj, np.arange(n) * 1e-3, 6)
    assert not np.array_equal(one.x, _blockwise(traj, n, 1e-3)[0])
    assert rs.cuts(traj, n, BLOCK) == [0, n - 1, n]


class _Counting(T.Circle):
    """A user's subclass: its sample_many might depend on the times it is given."""

    calls: list[int]

    def sample_many(self, ts_: Any) -> T.Reference:
        self.calls.append(len(ts_))
        return super().sample_many(ts_)


def test_other_trajectories_are_sampled_block_by_block() -> None:
    traj = _Counting(center=[0.6, 0.4], radius=0.1, period=0.9)
    traj.calls = []
    rs.sample_run(traj, 600, 1e-3, 2, BLOCK)
    assert traj.calls == [256, 256, 88]
    way = T.Waypoints([[0.1, 0.2], [0.3, 0.1], [0.2, 0.4]], [0.0, 0.5, 1.0])
    assert rs.cuts(way, 600, BLOCK) == [0, 256, 512, 600]


def test_a_compiled_run_takes_the_references_of_the_python_loop() -> None:
    """x_des of both loops, bit for bit, on a run whose last block is one sample."""
    pytest.importorskip("taskspace_loop")
    arm = ts.Arm.two_link()
    traj = T.Circle(center=[0.6, 0.4], radius=0.1, period=0.9)
    runs = {
        loop: ts.simulate(
            ts.Plant(arm),
            ts.TaskSpaceController(arm, ts.gains.suggest(arm, "transpose"), "transpose"),
            traj,
            0.512,
            q0=T.paper_two_link().start_q(),
            loop=loop,
        )
        for loop in ("python", "compiled")
    }
    assert runs["compiled"].meta["loop"]["kind"] == "compiled"
    assert runs["compiled"].x_des.tobytes() == runs["python"].x_des.tobytes()
