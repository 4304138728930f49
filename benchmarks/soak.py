"""Soak: the paper's two-link arm with PMDC motors, going back and forth for hours.

The paper case of section 6 (``l1 = 1 m, l2 = 0.5 m, m1 = 2 kg, m2 = 1 kg``, both joints
:meth:`~taskspace.DCMotor.paper_default`, gain set 2 with Jᵀ and gravity compensation,
control period 1 ms) tracks :func:`~taskspace.trajectories.paper_two_link` out (5 s) and
back (5 s, time-reversed), over and over. The run checks that nothing becomes NaN and
that the energy balance of the plant closes:

.. math::

    \\underbrace{\\int v^\\top i\\,dt}_{\\text{electrical input}}
    = \\underbrace{\\int i^\\top R\\, i\\,dt}_{\\text{resistive}}
    + \\underbrace{\\int \\dot q^\\top N^2 B_m \\dot q\\,dt}_{\\text{motor friction}}
    + \\Delta\\Big[\\tfrac12 \\dot q^\\top (M(q) + N^2 J_m)\\dot q + U(q)\\Big]
    + \\Delta\\Big[\\tfrac12 i^\\top L\\, i\\Big]

(the URDF has no joint friction; ``N² Jm`` is in the plant's mass matrix). It follows from
the plant equations of :mod:`taskspace.plant`: multiply the current equation by ``i`` and
the arm equation by ``q̇``; the back-EMF power ``Kb N q̇ i`` equals the motor's mechanical
power ``N Km i q̇`` because ``Kb = Km``.

Quadrature (from the logged samples only, at the control instants ``t_k = k dt``). The
voltage ``u_k`` is held over ``[t_k, t_k+1)``; over that interval the current solves
``L di/dt = u_k − R i − Kb N q̇`` with ``q̇`` nearly constant, so it is fitted exactly by
``i(t) = i∞ + (i_k − i∞) e^{−tR/L}`` through ``i_k`` and ``i_k+1``, and ``∫ i dt``,
``∫ i² dt`` are taken in closed form for that exponential. ``∫ q̇² dt`` is the
trapezoidal rule. Stored energies are exact state functions
(:meth:`~taskspace.Plant.energy`).

Tolerance. The plant's default integrator is second order in the substep ``h``, so its
energy error per unit time is ``O(h²)``; the quadrature above is second order in ``dt``
with a much smaller constant (its only approximation is that ``q̇`` is linear over one
period). Measured on this case (20 s, largest ``|residual| / input`` over 20 checkpoints):

=====================  ==========  ==========  ==========  ==========  ==========
substep h              0.5 ms      0.2 ms      0.1 ms      0.05 ms     0.025 ms
=====================  ==========  ==========  ==========  ==========  ==========
dt = 1 ms              5.8e-6      8.7e-7      2.0e-7      6.7e-8      4.0e-8
dt = 0.5 ms            —           —           2.2e-7      5.3e-8      1.7e-8
=====================  ==========  ==========  ==========  ==========  ==========

so the residual is the integrator's ≈ 2e-7 (h / 0.1 ms)² above a quadrature floor of
a few 1e-8 that shrinks with ``dt``. The default (``dt = 1 ms``, two substeps of
``h = 0.5 ms``) gives 6e-6; ``tests/test_soak.py`` runs ``h = 0.1 ms`` (2e-7) and allows
1e-6 (five times that). Leaving out any term of the
balance (the rotor's kinetic energy, say) errs by 1e-3 or more. The hour's figures are in
``docs/guide/simulation.md`` ("Soak").

Usage::

    python benchmarks/soak.py --hours 1          # one simulated hour (minutes of CPU)
    python benchmarks/soak.py --seconds 20 --scaling
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any, NamedTuple

import numpy as np

import taskspace as ts
from taskspace.simulate import default_substeps
from taskspace.trajectories import PaperTwoLink, Reference, Trajectory


class BackAndForth(Trajectory):
    """A path run forward over ``[0, T]`` and backward over ``[T, 2T]``, periodically.

    ``x(t) = p(τ)`` for ``τ = t mod 2T ≤ T`` and ``p(2T − τ)`` after (so ``ẋ = −ṗ``,
    ``ẍ = p̈`` there). ``p`` starts and ends at rest (min-jerk), so the joins are C².
    """

    def __init__(self, path: PaperTwoLink) -> None:
        self.path = path
        self.dim = path.dim
        self.duration = None
        assert path.duration is not None  # a paper path always ends (min-jerk)
        self._T = float(path.duration)

    def sample(self, t: float) -> Reference:
        T = self._T
        phase = math.fmod(float(t), 2.0 * T)
        if phase <= T:
            return self.path.sample(phase)
        r = self.path.sample(2.0 * T - phase)
        return Reference(r.x, -r.xd, r.xdd)


class Balance(NamedTuple):
    """Energy terms [J] of a run (see the module docstring)."""

    electrical_input: float
    resistive: float
    friction: float
    mechanical_change: float
    magnetic_change: float

    @property
    def residual(self) -> float:
        """Input minus every loss and storage change [J]."""
        return (
            self.electrical_input
            - self.resistive
            - self.friction
            - self.mechanical_change
            - self.magnetic_change
        )

    @property
    def relative_residual(self) -> float:
        """``|residual| / electrical input``."""
        return abs(self.residual) / abs(self.electrical_input)


def paper_setup(substeps: int | None = None) -> tuple[ts.Plant, ts.TaskSpaceController, Any]:
    """Plant, controller (set 2, Jᵀ, gravity) and back-and-forth path of the paper case."""
    arm = ts.Arm.two_link(l1=1.0, l2=0.5, m1=2.0, m2=1.0)
    plant = ts.Plant(arm, motors=[ts.DCMotor.paper_default()] * arm.nv)
    ctrl = ts.TaskSpaceController(arm, ts.PID(2000.0, 10000.0, 100.0), mapping="transpose")
    return plant, ctrl, BackAndForth(ts.trajectories.paper_two_link(1.0, 0.5, 5.0))


def energy_balance(plant: ts.Plant, res: ts.Result, upto: int | None = None) -> Balance:
    """The energy terms of ``res`` from sample 0 to sample ``upto`` (default: the last)."""
    m = plant.motor_arrays
    assert m is not None, "the energy balance needs a voltage-driven plant"
    n = len(res) - 1 if upto is None else upto
    dt = float(res.meta["dt"])
    i0, i1 = res.current[:n], res.current[1 : n + 1]
    u, v = res.voltage[:n], res.v[: n + 1]
    lam = dt * m.resistance / m.inductance
    tau = m.inductance / m.resistance
    E, F, F2 = np.exp(-lam), -np.expm1(-lam) / lam, -np.expm1(-2.0 * lam) / (2.0 * lam)
    G = tau * tau * (-np.expm1(-lam) - lam * E)  # ∫₀^dt s e^{-s/τ} ds
    # i(s) = α + β s + c e^{-s/τ} through i_k and i_k+1, β from the back-EMF ramp
    beta = -m.back_emf_gain * (v[1:] - v[:-1]) / (m.resistance * dt)
    alpha = (i1 - beta * dt - E * i0) / (1.0 - E)
    c = i0 - alpha
    int_i = alpha * dt + 0.5 * beta * dt * dt + c * dt * F
    int_i2 = (
        alpha * alpha * dt
        + alpha * beta * dt * dt
        + beta * beta * dt**3 / 3.0
        + 2.0 * c * (alpha * dt * F + beta * G)
        + c * c * dt * F2
    )
    int_v2 = dt * (v[:-1] ** 2 + v[:-1] * v[1:] + v[1:] ** 2) / 3.0  # v linear over dt

    def stored(k: int) -> tuple[float, float]:
        state = ts.PlantState(res.q[k], res.v[k], res.current[k])
        magnetic = 0.5 * float(np.dot(m.inductance * res.current[k], res.current[k]))
        return plant.energy(state) - magnetic, magnetic

    (mech0, mag0), (mech1, mag1) = stored(0), stored(n)
    return Balance(
        electrical_input=float(np.sum(u * int_i)),
        resistive=float(np.sum(m.resistance * int_i2)),
        friction=float(np.sum(m.reflected_friction * int_v2)),
        mechanical_change=mech1 - mech0,
        magnetic_change=mag1 - mag0,
    )


def run(
    seconds: float, dt: float = 1e-3, substeps: int | None = None
) -> tuple[ts.Plant, ts.Result]:
    """Simulate ``seconds`` of the soak; returns the plant and the result."""
    plant, ctrl, traj = paper_setup()
    q0 = traj.path.start_q()
    n = round(seconds / dt)
    res = ts.simulate(
        plant, ctrl, traj, duration=n * dt, dt=dt, q0=q0, substeps=substeps, max_samples=n + 1
    )
    return plant, res


def non_finite_fields(res: ts.Result) -> list[str]:
    """Names of the result's time series that hold NaN or Inf."""
    names = ("q", "v", "x", "x_des", "error", "torque", "voltage", "current")
    return [f for f in names if not np.isfinite(getattr(res, f)).all()]


def report(seconds: float, dt: float, substeps: int | None, checkpoints: int = 6) -> Balance:
    """Run, print the figures and return the balance of the whole run."""
    t0 = time.perf_counter()
    plant, res = run(seconds, dt, substeps)
    wall = time.perf_counter() - t0
    bad = non_finite_fields(res)
    bal = energy_balance(plant, res)
    print(
        f"simulated {seconds:g} s (dt = {dt:g} s, substeps = {res.meta['substeps']}) "
        f"in {wall:.1f} s"
    )
    print(f"non-finite fields: {bad or 'none'}")
    err = res.error_norm
    settled = err[res.t >= 10.0] if res.t[-1] > 10.0 else err
    print(f"peak tracking error {err.max():.3g} m; after the first cycle {settled.max():.3g} m")
    print(
        f"max |voltage| {np.abs(res.voltage).max():.3g} V, "
        f"max |current| {np.abs(res.current).max():.3g} A"
    )
    for name in Balance._fields:
        print(f"  {name:18s} {getattr(bal, name):14.6f} J")
    print(f"  {'residual':18s} {bal.residual:14.3e} J   relative {bal.relative_residual:.3e}")
    if checkpoints > 1:
        ks = np.linspace(0, len(res) - 1, checkpoints + 1).astype(int)[1:]
        rel = [energy_balance(plant, res, int(k)).relative_residual for k in ks]
        print(
            "  relative residual at t = "
            + ", ".join(f"{res.t[k]:g} s: {r:.2e}" for k, r in zip(ks, rel, strict=False))
        )
    return bal


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=None, help="simulated hours")
    parser.add_argument("--seconds", type=float, default=None, help="simulated seconds")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    parser.add_argument("--substeps", type=int, default=None, help="physics substeps per dt")
    parser.add_argument("--scaling", action="store_true", help="also run 2x and 4x the substeps")
    args = parser.parse_args(argv)
    seconds = 3600.0 * args.hours if args.hours is not None else (args.seconds or 20.0)
    bal = report(seconds, args.dt, args.substeps)
    if args.scaling:
        base = args.substeps or default_substeps(paper_setup()[0], args.dt)
        for factor in (2, 4):
            print(f"--- substeps x{factor}")
            report(seconds, args.dt, base * factor, checkpoints=1)
    return 0 if math.isfinite(bal.residual) else 1


if __name__ == "__main__":
    sys.exit(main())
