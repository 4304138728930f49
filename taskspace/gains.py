"""PID gains that mean something on any arm and any mapping (paper section 4).

J⁻¹ and Jᵀ outputs have different units (section 4): with Jᵀ the PID output is a task
force, ``kp`` in N/m; with J⁻¹ it becomes a joint torque through J⁻¹, ``kp`` in
N·m/rad (see :mod:`taskspace.controller`). The same numbers cannot serve both, and a
gain that is gentle on a 1 m arm can make a 0.15 m arm diverge. :func:`suggest` sizes
the gains from the arm's inertia instead.

Model
-----
Linearise the closed loop ``M q̈ = T(J) (K_P e + K_D ė + K_I ∫e)`` (gravity cancelled) at
a configuration q. In task coordinates (``ë = −J q̈``)::

    ë + A K_D ė + A K_P e + A K_I ∫e = 0,        A(q) = J M⁻¹ T(J)    (m × m)

* Jᵀ:   ``A = J M⁻¹ Jᵀ = Λ⁻¹``, the inverse task-space inertia (Khatib's Λ = (J M⁻¹ Jᵀ)⁻¹).
* J⁻¹:  ``A = J M⁻¹ J⁻¹``, similar to ``M⁻¹`` (scalar gains act on the joints' inertia).
* J⁺, DLS: ``A = J M⁻¹ J⁺`` (resp. the DLS matrix).

With scalar gains (per block of rows: position and orientation rows for Jᵀ, whose
gains have different units there; a single block for J⁻¹, J⁺ and DLS, whose gains are
all N·m/rad since ``u = k J⁻¹ e ≈ k δq``) each eigenvalue ``λ_i`` of ``A`` gives a mode::

    s³ + λ_i k_d s² + λ_i k_p s + λ_i k_i = s³ + λ_i k_d (s² + (k_p/k_d) s + k_i/k_d)

:func:`suggest` takes ``λ_hi`` = the largest eigenvalue and
``λ_lo = max(λ_min, λ_hi / spread)`` and places the *slowest* (most inert) mode with
natural frequency ω (``bandwidth``) and damping ratio ζ of its PD part. With more task rows
than joints (m > nv, e.g. x and z of a pendulum) ``A`` has rank ≤ nv: its m − nv zero
eigenvalues are directions the arm cannot move, not slow modes, so ``λ_min`` is the
smallest of the nv largest::

    k_p = ω² / λ_lo,      k_d = 2 ζ ω / λ_lo,      k_i = ρ · λ_lo k_d k_p = 2 ρ ζ ω³ / λ_lo

ρ (``integral_ratio`` < 1) is the fraction of the Routh–Hurwitz limit ``k_i < λ k_d k_p``
of the slowest mode; every mode with ``λ_i > ρ λ_lo`` stays stable with the integral.

The faster modes are *not* simply faster: as ``λ_i → ∞`` one pole goes to
``−λ_i k_d`` and the other two go to the zeros of the PID, the roots of
``s² + (ω / 2ζ) s + ρ ω²``. On an arm with a wide inertia spread (the UR5's wrist joint
is 100–300 times lighter than its shoulder) those zeros set the convergence rate of most
directions. The default ``ρ = 1 / (16 ζ²)`` makes them a double real zero at
``s = −ω / (4ζ)`` (no slow, lightly damped integral tail), and the default ζ = 0.7 gives,
over every ``λ_i ≥ λ_lo``, a decay rate ≥ 0.25 ω and a damping ratio ≥ 0.68 (the
earlier ζ = 1, ρ = 0.1 gave complex zeros with real part ω/4 at a 1.4× smaller ω for
the same ``k_d`` bound below).

Sampling limits: the fastest damping pole is ``λ_peak k_d`` (``λ_peak`` = the largest
``λ_hi`` over the sampled configurations: the gains are constant while q moves). With a
control period ``dt`` (zero-order hold, velocity loop ``q̇_{k+1} = (1 − λ k_d dt) q̇_k``,
unstable beyond 2) or motor electrical time constants ``L/R``, ω is lowered until
``ω T ≤ 0.3`` and ``λ_peak k_d T ≤ 1`` with ``T = max(dt, L/R)``. With motors the
reflected rotor inertias ``N² J_m`` are added to ``M`` (the plant's armature).

Why not per-axis (position vs orientation) gains for J⁻¹? With a diagonal task gain
``D``, ``A D = J M⁻¹ J⁻¹ D`` is similar to ``M⁻¹ (J⁻¹ D J)``, a product of an SPD matrix
and a non-symmetric one: on the UR5 pose task with ``D = diag(I₃, 0.05 I₃)`` (orientation
rows 20 times softer) it has eigenvalues with negative real part at ill-conditioned
configurations (κ(J) ≳ 100), i.e. the loop is unstable there. Scalar gains
keep ``A`` similar to ``M⁻¹`` (all eigenvalues real and positive); the price is that the
slowest mode is bounded by ``λ_lo k_d ≤ 1 / (κ(M) T)``: a joint-space PID with equal gains
cannot be fast on both a heavy shoulder and a light wrist. With Jᵀ, ``A D = Λ⁻¹ D`` is
similar to an SPD matrix for any positive D, so the position and orientation blocks get
their own gains.

With ``q=None`` the eigenvalues are the medians over the neutral configuration and 15
seeded random ones (configurations where the mapping fails, e.g. J⁻¹ at a singularity,
are skipped), so a new URDF gets gains that do not hinge on one pose.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ._validation import positive
from .arm import Arm
from .errors import ControlWarning, MappingError, ParameterError, SingularJacobianError
from .mappings import Mapping, OperationalSpace, make_mapping
from .motor import DCMotor, stack_motors
from .pid import PID


class TaskModes(NamedTuple):
    """Eigenvalue summary of ``A = J M⁻¹ T(J)`` per block of task rows."""

    blocks: list[np.ndarray]  #: row indices (into the task) of each block
    high: np.ndarray  #: λ_hi per block [1/(kg) or 1/(kg·m²) for Jᵀ; 1/(kg·m²) for J⁻¹]
    low: np.ndarray  #: λ_lo per block (clipped to λ_hi / spread)
    peak: np.ndarray  #: largest λ_hi per block over the sampled configurations


def _blocks(arm: Arm, mapping: Mapping) -> list[np.ndarray]:
    if mapping.inverts:  # u ≈ k δq: one joint-space gain [N·m/rad] for every row
        return [np.arange(arm.task_dim)]
    return [b for b in (arm.rows.linear, arm.rows.angular) if b.size]


def _armature(arm: Arm, motors: Sequence[DCMotor] | None) -> np.ndarray:
    if motors is None:
        return np.zeros(arm.nv)
    return stack_motors(motors, arm.nv).reflected_inertia


def task_modes(
    arm: Arm,
    mapping: str | Mapping = "transpose",
    q: np.ndarray | None = None,
    *,
    motors: Sequence[DCMotor] | None = None,
    spread: float = 100.0,
) -> TaskModes:
    """Eigenvalues of the linearised task-space loop matrix ``A = J M⁻¹ T(J)`` (module doc).

    Raises
    ------
    MappingError
        If the mapping cannot be applied to the arm's Jacobian (J⁻¹ of a rectangular J),
        or fails at every sampled configuration.
    """
    mapping = make_mapping(mapping)
    blocks = _blocks(arm, mapping)
    armature = _armature(arm, motors)
    if q is None:
        rng = np.random.default_rng(0)
        configs = [arm.neutral()] + [arm.random_configuration(rng) for _ in range(15)]
    else:
        configs = [arm.check_q(q)]
    highs, lows = [], []
    last_err: Exception | None = None
    for qc in configs:
        J = arm.jacobian(qc)
        if mapping.name == "inverse" and J.shape[0] != J.shape[1]:
            mapping.task_to_joint(J, np.zeros(J.shape[0]))  # raises the MappingError
        M = arm.mass_matrix(qc) + np.diag(armature)
        if isinstance(mapping, OperationalSpace):  # Λ from the model arm, M with the motors
            mapping.prepare(arm.mass_matrix(qc))
        try:
            A = J @ np.linalg.solve(M, mapping.matrix(J))
        except (SingularJacobianError, MappingError) as err:
            last_err = err
            continue
        hi, lo = [], []
        for b in blocks:
            # descending; with more rows than joints only the nv largest are modes: rank A ≤ nv
            lam = np.sort(np.linalg.eigvals(A[np.ix_(b, b)]).real)[::-1][: arm.nv]
            lam_hi = float(lam[0])
            if not lam_hi > 0:
                break
            hi.append(lam_hi)
            lo.append(max(float(lam[-1]), lam_hi / spread))
        else:
            highs.append(hi)
            lows.append(lo)
    if not highs:
        raise MappingError(
            f"mapping {mapping!r} fails at every sampled configuration of {arm.name!r}; "
            "pass a well-conditioned q"
        ) from last_err
    return TaskModes(
        blocks, np.median(highs, axis=0), np.median(lows, axis=0), np.max(highs, axis=0)
    )


def suggest(
    arm: Arm,
    mapping: str | Mapping = "transpose",
    q: np.ndarray | None = None,
    *,
    bandwidth: float = 10.0,
    damping_ratio: float = 0.7,
    integral_ratio: float | None = None,
    motors: Sequence[DCMotor] | None = None,
    dt: float | None = 1e-3,
    spread: float = 100.0,
) -> PID:
    """A :class:`~taskspace.PID` sized for ``arm`` and ``mapping`` (formulas in the module doc).

    Parameters
    ----------
    arm :
        The model arm (its mass matrix and Jacobian are used).
    mapping :
        The mapping the gains are for; the units follow (N/m for Jᵀ, N·m/rad for J⁻¹).
    q :
        Configuration to linearise at; ``None`` takes medians over 16 configurations.
    bandwidth :
        ω [rad/s], natural frequency of the slowest task mode (an upper bound: it is
        lowered to respect ``dt`` and the motors' ``L/R``).
    damping_ratio :
        ζ [-] of the PD part of the slowest mode.
    integral_ratio :
        ρ in (0, 1): ``k_i`` as a fraction of the Routh–Hurwitz limit of the slowest mode;
        default ``min(1 / (16 ζ²), 0.5)`` (double real PID zero at ``s = −ω / (4ζ)``).
    motors :
        The nominal motors (adds ``N² J_m`` to M; their ``L/R`` limits ω).
    dt :
        Control period [s] (limits ω); ``None`` for no limit.
    spread :
        Largest ratio λ_hi/λ_lo taken into account (near-singular directions beyond it
        are ignored when sizing the gains).

    Returns
    -------
    PID
        Scalar gains for a single-block task (``"xy"``, ``"position"``), per-axis gains
        for a task with position and orientation rows.
    """
    omega = positive("bandwidth", bandwidth)
    zeta = positive("damping_ratio", damping_ratio)
    if integral_ratio is None:
        integral_ratio = min(1.0 / (16.0 * zeta * zeta), 0.5)
    rho = positive("integral_ratio", integral_ratio)
    if rho >= 1.0:
        raise ParameterError(f"integral_ratio must be < 1 (Routh-Hurwitz margin), got {rho!r}")
    modes = task_modes(arm, mapping, q, motors=motors, spread=positive("spread", spread))
    lag = 0.0 if dt is None else positive("dt", dt)
    if motors is not None:
        lag = max(lag, float(max(m.inductance / m.resistance for m in motors)))
    kp, kd, ki = (np.zeros(arm.task_dim) for _ in range(3))
    lowered = []
    for b, lo, peak in zip(modes.blocks, modes.low, modes.peak, strict=True):
        w = omega
        if lag > 0:  # ω T ≤ 0.3 and λ_peak k_d T ≤ 1 (module docstring)
            w = min(w, 0.3 / lag, lo / (2.0 * zeta * peak * lag))
        if w < 0.999 * omega:
            lowered.append(f"{w:.3g} rad/s on rows {b.tolist()}")
        kp[b] = w * w / lo
        kd[b] = 2.0 * zeta * w / lo
        ki[b] = rho * lo * kd[b] * kp[b]
    if lowered:
        _warn_lowered(arm, modes, omega, lag, lowered, motors is not None)
    if len(modes.blocks) == 1:
        return PID(float(kp[0]), float(ki[0]), float(kd[0]))
    return PID(kp, ki, kd)


def _warn_lowered(
    arm: Arm, modes: TaskModes, omega: float, lag: float, lowered: list[str], motors: bool
) -> None:
    """ControlWarning: the requested bandwidth was lowered (sampling / motor limits)."""
    spread = float(np.max(modes.peak / modes.low))
    warnings.warn(
        f"gains.suggest: bandwidth {omega:g} rad/s lowered to {', '.join(lowered)} of "
        f"{arm.name!r}: with a lag T = {lag:g} s (dt"
        + (" or motor L/R" if motors else "")
        + f") the loop needs ω T ≤ 0.3 and λ_peak k_d T ≤ 1, and the modes spread "
        f"λ_peak/λ_lo = {spread:.3g}; a smaller dt allows more, and mapping='osc' (one "
        "unit-mass mode per row, spread 1) gives every row the full bandwidth",
        ControlWarning,
        stacklevel=3,
    )


def joint_damping(
    arm: Arm,
    dt: float | None = 1e-3,
    q: np.ndarray | None = None,
    *,
    motors: Sequence[DCMotor] | None = None,
    pid: PID | None = None,
    mapping: str | Mapping = "transpose",
    ceiling: float = 1.0,
    fraction: float = 0.5,
    task_fraction: float = 0.1,
) -> float:
    """A joint damping ``D`` [N·m·s/rad] for ``TaskSpaceController(joint_damping=D)``.

    ``D`` damps the self-motion of a redundant arm (task rows < joints), which the task
    PID cannot see; an arm without self-motion gets ``D = 0`` (the paper's control law).
    The controller applies ``−D q̇`` once per control period (zero-order hold), so a
    joint of inertia ``m`` sees the velocity loop ``q̇_{k+1} = (1 − D dt / m) q̇_k``,
    unstable beyond ``D dt / m = 2``. With ``λ_min`` the smallest eigenvalue of ``M(q)``
    (plus the motors' ``N² J_m``) over the neutral, ``q`` and 8 seeded random
    configurations::

        D = min(ceiling, fraction · λ_min / dt[, task_fraction · β_min])

    ``ceiling`` = 1 N·m·s/rad suits the UR5 and the Panda; the ``fraction`` 0.5 keeps
    ``D dt / λ_min ≤ 0.5`` on light arms (the SO-101's wrist, λ_min ≈ 4e-5 kg·m²,
    gets D = 0.02 at dt = 1 ms, where D = 1 diverges within 15 ms).

    With the task ``pid`` and its ``mapping`` given, ``D`` is also kept below
    ``task_fraction`` of the joint damping the task PID itself applies: ``β_min`` is the
    smallest of the ``rank J`` largest eigenvalues of the symmetric part of
    ``T(J) K_D J`` at ``q`` (default neutral) [N·m·s/rad], so that ``−D q̇`` does not fight
    the task where its gains are soft (the orientation rows of a pose task on a light
    wrist: Panda "pose" with Jᵀ, peak error 0.14 → 0.076 over the CLI's 5 s circle).
    """
    if arm.task_dim >= arm.nv:
        return 0.0
    ceiling, fraction = positive("ceiling", ceiling), positive("fraction", fraction)
    if dt is None:
        return ceiling
    rng = np.random.default_rng(0)
    configs = [arm.neutral()] + [arm.random_configuration(rng) for _ in range(8)]
    if q is not None:
        configs.append(arm.check_q(q))
    armature = np.diag(_armature(arm, motors))
    lam = min(float(np.linalg.eigvalsh(arm.mass_matrix(c) + armature)[0]) for c in configs)
    d = min(ceiling, fraction * lam / positive("dt", dt))
    if pid is not None:
        qc = arm.neutral() if q is None else arm.check_q(q)
        d = min(d, positive("task_fraction", task_fraction) * _task_damping(arm, mapping, pid, qc))
    return float(d)


def _task_damping(arm: Arm, mapping: str | Mapping, pid: PID, q: np.ndarray) -> float:
    """β_min [N·m·s/rad]: smallest row-space eigenvalue of sym(T(J) K_D J) at q."""
    J = arm.jacobian(q)
    try:
        T = make_mapping(mapping).matrix(J)
    except (SingularJacobianError, MappingError):
        return float("inf")  # no cap where undefined (J⁻¹ fails; osc projects D anyway)
    kd = np.broadcast_to(np.asarray(pid.kd, dtype=float), (arm.task_dim,))
    B = T @ (kd[:, None] * J)
    rank = max(1, int(np.linalg.matrix_rank(J)))
    return float(np.sort(np.linalg.eigvalsh(0.5 * (B + B.T)))[::-1][rank - 1])


__all__ = ["TaskModes", "joint_damping", "suggest", "task_modes"]
