"""The compiled loop's model cache: a model text parsed once, each run its own copy.

The extension keeps the Pinocchio models parsed from the last few distinct model texts
(``ext/src/model_cache.hpp``, least recently used evicted, the whole text compared). A run
from a cached model must be the run from a freshly parsed one, bit for bit, and a run on
another arm (another text) must never receive a stale model: each compiled run here equals
its Python-loop run to 1e-12, whatever the cache held before it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import taskspace as ts
from taskspace.result import _ARRAYS
from taskspace.trajectories import MinJerk, paper_two_link, paper_two_link_start_q
from tests.test_compiled import (  # noqa: F401  (_current_reference: the autouse fixture)
    _MODULE,
    _assert_equal,
    _both,
    _current_reference,
    needs_ext,
)

_NOMINAL = ts.Arm.two_link()
_Q0 = paper_two_link_start_q(1.0, 0.5) + np.array([0.05, -0.04])


def _cache(clear: bool = False) -> dict[str, int]:
    """The extension's model-cache counters (hits, misses, size, capacity)."""
    assert _MODULE is not None and hasattr(_MODULE, "model_cache"), "extension without cache"
    return dict(_MODULE.model_cache(clear=clear))


def _perturbed(scale: float, armature: float = 0.0) -> Any:
    """The two-link arm with l1 scaled by ``scale`` (and an armature) as the true arm."""
    true_arm = _NOMINAL.with_link_errors(length_scale=[scale, 1.0])
    if armature:
        true_arm = true_arm.with_armature([armature, armature])

    def make() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
        ctrl = ts.TaskSpaceController(_NOMINAL, ts.PID(400.0, 200.0, 40.0), "dls")
        return ts.Plant(true_arm), ctrl, paper_two_link(1.0, 0.5, 2.0)

    return make


def _panda() -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
    arm = ts.Arm.from_example("panda")
    x0 = arm.task_position(_PANDA_Q0)
    traj = MinJerk(x0, x0 + np.array([0.05, -0.04, 0.03]), 0.2)
    ctrl = ts.TaskSpaceController(arm, ts.PID(300.0, 50.0, 30.0), "dls", joint_damping=2.0)
    return ts.Plant(arm), ctrl, traj


_PANDA_Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])


def _identical(a: ts.Result, b: ts.Result) -> None:
    for name in _ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.meta == b.meta


@needs_ext
def test_a_run_from_the_cached_model_is_the_run_from_a_parsed_one_bit_for_bit() -> None:
    """The Panda twice: the first run parses both texts, the second copies them."""
    _cache(clear=True)
    runs = []
    for _ in range(2):
        plant, ctrl, traj = _panda()
        runs.append(ts.simulate(plant, ctrl, traj, 0.05, q0=_PANDA_Q0, loop="compiled"))
    assert runs[0].meta["loop"]["kind"] == "compiled"
    _identical(runs[0], runs[1])
    stats = _cache()
    assert stats["misses"] == stats["size"] == 2  # the plant's and the controller's text
    assert stats["hits"] == 2  # both found by the second run


@needs_ext
def test_an_arm_then_a_modified_arm_then_the_first_each_equal_the_python_loop() -> None:
    """A stale model (the previous run's) would put the true arm's l1 back: not within 1e-12."""
    _cache(clear=True)
    results = {}
    for key, make in [
        ("nominal", _perturbed(1.0)),
        ("longer", _perturbed(1.05)),
        ("heavier", _perturbed(1.05, armature=0.02)),
        ("nominal again", _perturbed(1.0)),
    ]:
        fast, slow = _both(make, 0.2, q0=_Q0)
        _assert_equal(fast, slow)
        results[key] = fast
    _identical(results["nominal"], results["nominal again"])
    for a, b in [("nominal", "longer"), ("longer", "heavier")]:  # the arms really differ
        assert np.max(np.abs(results[a].q - results[b].q)) > 1e-6, (a, b)


@needs_ext
def test_more_arms_than_the_cache_holds_each_equal_the_python_loop() -> None:
    """capacity + 2 true arms twice round: every text evicted before it comes back."""
    capacity = _cache(clear=True)["capacity"]
    scales = [1.0 + 0.01 * k for k in range(1, capacity + 3)]
    for _ in range(2):
        for scale in scales:
            fast, slow = _both(_perturbed(scale), 0.05, q0=_Q0)
            _assert_equal(fast, slow)
    stats = _cache()
    assert stats["size"] == capacity
    # the controller's text stays cached; each true arm's text was evicted before its return
    assert stats["misses"] == 1 + 2 * len(scales)
    assert stats["hits"] == 2 * len(scales) - 1


@needs_ext
def test_the_least_recently_used_text_is_evicted_first() -> None:
    """Touching the oldest text keeps it; the next oldest is evicted instead."""
    capacity = _cache(clear=True)["capacity"]
    scales = [1.0 + 0.01 * k for k in range(1, capacity)]  # capacity - 1 true arms + controller
    for scale in scales:
        ts.simulate(*_perturbed(scale)(), 0.01, q0=_Q0, loop="compiled")
    before = _cache()
    assert before["size"] == capacity
    ts.simulate(*_perturbed(scales[0])(), 0.01, q0=_Q0, loop="compiled")  # touched: a hit
    ts.simulate(*_perturbed(2.0)(), 0.01, q0=_Q0, loop="compiled")  # evicts scales[1]'s
    ts.simulate(*_perturbed(scales[0])(), 0.01, q0=_Q0, loop="compiled")  # still cached
    after = _cache()
    assert after["misses"] == before["misses"] + 1
    ts.simulate(*_perturbed(scales[1])(), 0.01, q0=_Q0, loop="compiled")  # was evicted
    assert _cache()["misses"] == after["misses"] + 1
