"""Soak (short CI version): the paper case with motors, 30 s back and forth; energy balance.

The full hour is ``python benchmarks/soak.py --hours 1`` (4–5 min on one core, too long
for the suite; figures in ``docs/guide/simulation.md``, "Soak"). The balance, its
quadrature and the tolerance are documented in ``benchmarks/soak.py``: the relative
residual measured there is ~2e-7 for the substep h = 0.1 ms run here (the integrator's
O(h²) energy error; the quadrature floor is a few 1e-8), so 1e-6 leaves a factor of five
(the default h = 0.5 ms of a motor plant gives ~6e-6, 25 times more, as O(h²) says),
while leaving out any single term (e.g. the rotor inertia's kinetic energy, checked
below) breaks the balance by orders of magnitude.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import taskspace as ts

TOLERANCE = 1e-6
SECONDS = 30.0
SUBSTEPS = 10  # h = 0.1 ms: the tolerance above is for this substep


def _soak_module() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"
    spec = importlib.util.spec_from_file_location("taskspace_benchmark_soak", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


soak = _soak_module()


@pytest.fixture(scope="module")
def run() -> tuple[ts.Plant, ts.Result]:
    return soak.run(SECONDS, substeps=SUBSTEPS)


def test_soak_has_no_nan_and_keeps_tracking(run: tuple[ts.Plant, ts.Result]) -> None:
    _, res = run
    assert len(res) == round(SECONDS / 1e-3) + 1
    assert soak.non_finite_fields(res) == []
    assert res.error_norm.max() < 2e-3  # 2 mm over three out-and-back cycles
    late = res.error_norm[res.t > SECONDS - 10.0]
    first = res.error_norm[res.t <= 10.0]
    assert late.max() <= 1.05 * first.max()  # no drift from cycle to cycle


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75, 1.0])
def test_energy_balance_closes(run: tuple[ts.Plant, ts.Result], fraction: float) -> None:
    """∫v·i dt = ∫R i² dt + ∫N²Bm q̇² dt + Δ(kinetic + potential) + Δ(½ L i²), to 1e-6."""
    plant, res = run
    k = round(fraction * (len(res) - 1))
    bal = soak.energy_balance(plant, res, k)
    assert bal.electrical_input > 0.0 and bal.resistive > 0.0 and bal.friction > 0.0
    assert bal.relative_residual < TOLERANCE, bal


def test_balance_detects_a_missing_term(run: tuple[ts.Plant, ts.Result]) -> None:
    """Dropping the rotor inertia N²Jm from the kinetic energy mid-motion breaks the balance."""
    plant, res = run
    k = 2500  # t = 2.5 s: halfway out, joints moving
    bal = soak.energy_balance(plant, res, k)
    m = plant.motor_arrays
    assert m is not None
    rotor = 0.5 * float(np.sum(m.reflected_inertia * (res.v[k] ** 2 - res.v[0] ** 2)))
    wrong = bal._replace(mechanical_change=bal.mechanical_change - rotor)
    assert abs(rotor) > 1e3 * TOLERANCE * bal.electrical_input
    assert wrong.relative_residual > 100 * TOLERANCE
