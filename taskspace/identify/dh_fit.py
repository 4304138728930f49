"""D-H calibration: fit a Denavit–Hartenberg table (with Hayati's β) by nonlinear least squares.

Unknowns are the deviations of the table's rows, of the base and of the tool from
the nominal table: per row a, α, θ and either d or Hayati's β (for consecutive
axes within ``parallel_tol`` of parallel, see :mod:`taskspace.description.dh`),
and six each for the base and the tool transforms, moved as

.. math:: B(δ) = (R_B \\exp_3(ω_B),\\; p_B + Δp_B), \\quad T(δ) = (R_T \\exp_3(ω_T),\\; p_T + Δp_T).

Forward kinematics is the product of elementary motions (R_z(θ + q), T_z(d),
T_x(a), R_x(α), R_y(β) per row); a parameter of an elementary rotation about
the unit axis k (world) through the point o moves the end effector as

.. math:: ∂p/∂φ = k × (p − o), \\quad ∂ϑ/∂φ = k; \\qquad
          \\text{translation along } k: ∂p/∂t = k, \\quad ∂ϑ/∂t = 0,

the analytic identification Jacobian. The fit, its stopping rule, robust loss,
identifiability analysis and minimum-norm treatment of undetermined directions
are those of :func:`~taskspace.identify.kinematics` (:mod:`._solver`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from threadpoolctl import threadpool_limits

from .._validation import positive
from ..description.dh_frames import parallel_pairs
from ..errors import ParameterError
from ._chain import SUFFIXES, _skew
from ._data import Samples
from ._estimate import estimate, validate_options
from .fit import Fit

if TYPE_CHECKING:
    from ..description.dh import DH

_OPS = {  # elementary motions of a row: (rotation?, local axis, field)
    "standard": (
        (True, 2, "theta"),
        (False, 2, "d"),
        (False, 0, "a"),
        (True, 0, "alpha"),
        (True, 1, "beta"),
    ),
    "modified": (
        (True, 0, "alpha"),
        (False, 0, "a"),
        (True, 1, "beta"),
        (True, 2, "theta"),
        (False, 2, "d"),
    ),
}
FIELDS = ("a", "alpha", "d", "theta", "beta")


def _elementary(rotation: bool, axis: int, value: np.ndarray) -> np.ndarray:
    """(N, 4, 4) rotations about / translations along a local axis by ``value`` (N,)."""
    M = np.tile(np.eye(4), (value.size, 1, 1))
    if not rotation:
        M[:, axis, 3] = value
        return M
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    c, s = np.cos(value), np.sin(value)
    M[:, i, i], M[:, i, j], M[:, j, i], M[:, j, j] = c, -s, s, c
    return M


class DHChain:
    """A D-H table whose rows, base and tool can be perturbed, with its Jacobian."""

    def __init__(self, table: DH, parallel_tol: float) -> None:
        self.table = table
        n = table.n
        axes = [F[:3, 2] for F in table.joint_frames()[:-1]]
        pairs = parallel_pairs(axes, parallel_tol)
        shift = 0 if table.convention == "standard" else 1
        self.beta_rows = {j + shift for j in range(n - 1) if pairs[j]}
        frozen_d = {j for j in range(n - 1) if pairs[j]}
        self.slots: list[tuple[int, str]] = []
        for i in range(n):
            for field in ("a", "alpha", "d", "theta", "beta"):
                if (field == "d" and i in frozen_d) or (
                    field == "beta" and i not in self.beta_rows
                ):
                    continue
                self.slots.append((i, field))
        self.index = {slot: k for k, slot in enumerate(self.slots)}
        self.names = tuple(f"{table.joint_names[i]}.{f}" for i, f in self.slots) + tuple(
            f"{part}.{s}" for part in ("base", "tool") for s in SUFFIXES
        )
        self.n_params = len(self.names)
        self.nominal = {f: np.array(getattr(table, f), dtype=float) for f in FIELDS}

    def fitted(self, theta: np.ndarray) -> DH:
        """The table at the deviations ``theta``."""
        rows = {f: v.copy() for f, v in self.nominal.items()}
        for (i, field), value in zip(self.slots, theta, strict=False):
            rows[field][i] += value
        b = len(self.slots)
        base = _moved(self.table.base, theta[b : b + 6])
        tool = _moved(self.table.tool, theta[b + 6 : b + 12])
        return self.table.replace(**rows, base=base, tool=tool)

    def evaluate(
        self, theta: np.ndarray, Q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """End-effector positions (N, 3), rotations (N, 3, 3), ∂p/∂θ and ∂ϑ/∂θ (N, 3, p)."""
        dh = self.fitted(theta)
        N, b = Q.shape[0], len(self.slots)
        W = np.tile(dh.base, (N, 1, 1))
        columns: list[tuple[int, bool, np.ndarray, np.ndarray]] = []
        for i in range(dh.n):
            prismatic = dh.joint_types[i] == "prismatic"
            for rotation, axis, field in _OPS[dh.convention]:
                value = np.full(N, getattr(dh, field)[i])
                if field == ("d" if prismatic else "theta"):
                    value = value + Q[:, i]
                k = self.index.get((i, field))
                if k is not None:
                    columns.append((k, rotation, W[:, :3, axis].copy(), W[:, :3, 3].copy()))
                W = W @ _elementary(rotation, axis, value)
        T = W @ dh.tool
        P, R = T[:, :3, 3], T[:, :3, :3]
        Jp = np.zeros((N, 3, self.n_params))
        Jo = np.zeros((N, 3, self.n_params))
        for k, rotation, kw, o in columns:
            Jp[:, :, k] = np.cross(kw, P - o) if rotation else kw
            if rotation:
                Jo[:, :, k] = kw
        Rb = dh.base[:3, :3] @ pin.Jexp3(theta[b + 3 : b + 6])
        Jp[:, :, b : b + 3] = np.eye(3)
        Jp[:, :, b + 3 : b + 6] = -_skew(P - dh.base[:3, 3]) @ Rb
        Jo[:, :, b + 3 : b + 6] = Rb
        Jp[:, :, b + 6 : b + 9] = W[:, :3, :3]
        Jo[:, :, b + 9 : b + 12] = W[:, :3, :3] @ (dh.tool[:3, :3] @ pin.Jexp3(theta[b + 9 :]))
        return P, R, Jp, Jo


def _moved(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ pin.exp3(d[3:])
    out[:3, 3] = T[:3, 3] + d[:3]
    return out


def dh(
    table: DH,
    q: ArrayLike,
    x: ArrayLike,
    *,
    orientation: ArrayLike | None = None,
    orientation_weight: float = 1.0,
    parallel_tol: float = 0.1,
    rcond: float = 1e-7,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    loss: str = "linear",
    loss_scale: float | None = None,
) -> Fit:
    """Fit a D-H table (rows, Hayati's β, base, tool) to joint angles and end-effector data.

    Parameters
    ----------
    table :
        The nominal :class:`~taskspace.DH` table (by hand, or ``DH.from_arm``).
    q :
        Joint variables, shape (N, n) [rad or m], one per row (continuous joints
        as angles, as :meth:`~taskspace.DH.forward_kinematics` takes them).
    x :
        Measured end-effector positions [m] in the world frame, shape (N, 3).
    orientation :
        Optional measured orientations, (N, 3, 3) or rotation vectors (N, 3) [rad].
    orientation_weight :
        w [m/rad] on the orientation residual (σ_position / σ_orientation).
    parallel_tol :
        [rad] consecutive axes of the nominal table closer than this to parallel
        get β in place of d (standard: the same row; modified: β in the next row,
        d of this row held).
    rcond, max_iterations, tolerance, loss, loss_scale :
        As in :func:`~taskspace.identify.kinematics`.

    Returns
    -------
    Fit
        ``parameters`` are the deviations from ``table`` named
        ``"<joint>.a|alpha|d|theta|beta"``, ``"base.x … rz"``, ``"tool.x … rz"``;
        ``dh`` is the fitted table (written into the source URDF by
        ``fit.dh.to_urdf`` when the table came from ``DH.from_arm``); ``arm`` its
        Arm (the source arm with the fitted kinematics when there is one);
        ``unidentifiable`` says in words which combinations the data leave open.
    """
    from ..description.dh import DH as _DH

    if not isinstance(table, _DH):
        raise ParameterError(f"table must be a taskspace.DH, got {type(table).__name__}")
    w = positive("orientation_weight", orientation_weight)
    tol = positive("parallel_tol", parallel_tol)
    options = validate_options(rcond, max_iterations, tolerance, loss, loss_scale)
    data = Samples(q, x, orientation, table.n, [0, 1, 2], table.name)
    chain = DHChain(table, tol)

    def evaluate(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return data.residual(*chain.evaluate(theta, data.q), w)

    with threadpool_limits(1, user_api="blas"):
        fields = estimate("identify.dh", evaluate, chain.names, data, w, options, list)
    fitted = chain.fitted(fields["parameters"])
    fields["unidentifiable"] = tuple(_words(u) for u in fields["unidentifiable"])
    fields["extra"].update(nominal=table, beta_rows=sorted(chain.beta_rows))
    arm = fitted.source_arm() if fitted.source is not None else fitted.to_arm()
    return Fit(arm=arm, dh=fitted, **fields)


def _words(direction: str) -> str:
    """An undetermined direction ``1·A −0.5·B`` in words."""
    terms = [t.split("·", 1) for t in direction.split()]
    if len(terms) == 1:
        return f"{terms[0][1]} has no effect on these data"
    moves = ", ".join(f"{name} by {coef}" for coef, name in terms)
    together = " and ".join(n for _, n in terms)
    return f"{together} act alike: changing {moves} together leaves every measurement unchanged"
