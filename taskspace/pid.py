"""Task-space PID law, eq. (16) / (21) of the paper.

.. math::

    v = K_P e + K_I \\int e\\,dt + K_D \\dot e, \\qquad e = x_d - x

The PID knows nothing about Jacobians or motors: :class:`~taskspace.TaskSpaceController`
hands it the task error ``e``, its derivative ``e_dot`` and a saturation signal for
anti-windup. The controller computes the derivative from the *measured joint velocity*,
not by differencing the (possibly noisy, possibly dropped-out) camera position:

.. math::

    \\dot e = \\dot x_d - J(q)\\,\\dot q \\qquad \\text{(model Jacobian, eq. (8))}

so the D term needs no filter and is exact on the model arm. The units of the gains
depend on the mapping that follows (section 4): with Jᵀ, ``v`` is a task force and
``kp`` is in N/m; with J⁻¹ it is turned into joint torques by J⁻¹ and ``kp`` is in
N·m/rad (see :mod:`taskspace.controller` and :func:`taskspace.gains.suggest`).
"""

from __future__ import annotations

import copy
from typing import Literal

import numpy as np
from scipy.linalg.blas import daxpy as _daxpy

from ._validation import as_vector, positive
from .errors import DimensionError, ParameterError

AntiWindup = Literal["conditional", "back_calculation", "none"]
_ANTI_WINDUP = ("conditional", "back_calculation", "none")
_GAIN_TEXTS: dict[tuple[object, ...], str] = {}  # np.array2string of gains, by content


_IMMUTABLE = (type(None), bool, int, float, str, np.generic)


def _plain_copy(pid: PID) -> PID | None:
    """``copy.deepcopy(pid)`` of a PID holding only scalars and numeric arrays, else ``None``.

    Each array is copied as ``deepcopy`` copies it (``ndarray.copy(order="K")``, an array
    that appears twice stays one array: deepcopy's memo), each scalar shared; without
    deepcopy's generic machinery (~0.25 ms per controller built).
    """
    copies: dict[int, np.ndarray] = {}
    state = {}
    for name, value in vars(pid).items():
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            if id(value) not in copies:
                copies[id(value)] = value.copy(order="K")
            state[name] = copies[id(value)]
        elif type(value) in _IMMUTABLE or isinstance(value, np.generic):
            state[name] = value
        else:
            return None
    new = object.__new__(PID)
    new.__dict__.update(state)
    return new


def gain_text(a: np.ndarray) -> str:
    """``np.array2string(a, precision=4)``, remembered by the array's bytes and print options.

    The text is a function of the dtype, shape and bytes of ``a`` and of numpy's print
    options, which make the key; a user ``formatter`` (a function, maybe with a state of
    its own) or a non-numeric array is never cached. ``repr(PID)`` is in every
    simulation's ``meta`` and ``array2string`` costs ~0.2 ms per gain.
    """
    options = np.get_printoptions()
    if options.get("formatter") is not None or a.dtype.kind not in "biuf":
        return np.array2string(a, precision=4)
    key = (a.dtype.str, a.shape, a.tobytes(), repr(options))
    text = _GAIN_TEXTS.get(key)
    if text is None:
        text = np.array2string(a, precision=4)
        if len(_GAIN_TEXTS) >= 256:
            _GAIN_TEXTS.clear()
        _GAIN_TEXTS[key] = text
    return text


def _gain(name: str, value: float | np.ndarray) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64) if not np.iscomplexobj(value) else None
    except (TypeError, ValueError) as err:
        raise ParameterError(
            f"PID gain {name} must be a number or an array of numbers, got {value!r:.80}"
        ) from err
    if arr is None:
        raise ParameterError(f"PID gain {name} must be real, got {value!r:.80}")
    if arr.ndim > 1:
        raise DimensionError(
            f"PID gain {name} must be a scalar or a 1-D per-axis array, got shape {arr.shape}"
        )
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ParameterError(f"PID gain {name} must be finite and >= 0, got {value!r}")
    return arr


class PID:
    """Task-space PID controller with anti-windup, eq. (16) / (21).

    Parameters
    ----------
    kp :
        Proportional gain, a scalar or one value per task axis (diagonal K_P).
    ki :
        Integral gain (diagonal K_I).
    kd :
        Derivative gain (diagonal K_D).
    anti_windup :
        How the integral reacts when the controller reports saturated actuators:

        ``"conditional"`` (default)
            conditional integration: while saturated, an axis whose error would grow
            ``|∫e|`` further is not integrated (integration that unwinds continues).
        ``"back_calculation"``
            back-calculation (Åström & Hägglund) from the actuator output: with
            ``Δv = v_sat − v`` the part of the last task command the actuators did not
            deliver (passed by the controller as ``deficit``, computed from the clipped
            motor voltages and mapped back into task space),
            ``İ = e + Δv / (k_i T_t)``, i.e. the integral term ``k_i I`` is pulled
            towards the delivered command with time constant ``T_t``. If only a scalar
            ``ratio`` (delivered / commanded, in [0, 1]) is known, the integral leaks
            instead: ``İ = e − (1 − ratio) I / T_t``.
        ``"none"``
            plain integration.
    integral_limit :
        Optional clamp on each component of the integral state ``|∫e dt| ≤ limit``
        [task unit · s]; scalar or per axis. Applies with every ``anti_windup`` mode.
    tracking_time :
        Back-calculation time constant T_t [s]. Default ``sqrt(T_i T_d)`` with
        ``T_i = kp/ki`` and ``T_d = kd/kp`` (Åström & Hägglund), or 0.1 s if undefined.

    Notes
    -----
    Discrete update with control period ``dt`` (backward rectangle)::

        I_k = I_{k-1} + e_k dt            (subject to anti-windup)
        v_k = kp e_k + ki I_k + kd e_dot_k

    Gains are stored as float64 arrays of shape ``()`` or ``(task_dim,)``; :meth:`update`
    writes into a preallocated output and allocates nothing after the first call. The
    state ``[e; ė; ∫e]`` is one ``(3, task_dim)`` array whose rows are the attributes
    ``error``, ``error_rate`` and ``integral``; a caller may compute ``e`` and ``ė``
    directly into ``error`` and ``error_rate`` and pass those (no copy).
    """

    def __init__(
        self,
        kp: float | np.ndarray,
        ki: float | np.ndarray = 0.0,
        kd: float | np.ndarray = 0.0,
        *,
        anti_windup: AntiWindup = "conditional",
        integral_limit: float | np.ndarray | None = None,
        tracking_time: float | None = None,
    ) -> None:
        self.kp = _gain("kp", kp)
        self.ki = _gain("ki", ki)
        self.kd = _gain("kd", kd)
        if anti_windup not in _ANTI_WINDUP:
            raise ParameterError(f"anti_windup must be one of {_ANTI_WINDUP}, got {anti_windup!r}")
        self.anti_windup: AntiWindup = anti_windup
        self._conditional = anti_windup == "conditional"
        self._back_calculation = anti_windup == "back_calculation"
        self.integral_limit = (
            None if integral_limit is None else _gain("integral_limit", integral_limit)
        )
        if tracking_time is None:
            tracking_time = self._default_tracking_time()
        self.tracking_time = positive("tracking_time [s]", tracking_time)
        sizes = {a.shape[0] for a in (self.kp, self.ki, self.kd) if a.ndim == 1}
        if len(sizes) > 1:
            raise DimensionError(f"per-axis PID gains must have equal lengths, got {sorted(sizes)}")
        self.dim: int | None = sizes.pop() if sizes else None
        self._scalar = self.dim is None
        # gains stacked to multiply the state rows [e; ė; ∫e] in one BLAS call
        shape = () if self.dim is None else (self.dim,)
        self._gains = np.array([np.broadcast_to(g, shape) for g in (self.kp, self.kd, self.ki)])
        self._allocate(self.dim or 0)

    def _allocate(self, n: int) -> None:
        self._state = np.zeros((3, n))
        self.error, self.error_rate, self.integral = self._state  # row views
        self._out = np.zeros(n)
        self._tmp = np.zeros(n)
        self._prod = np.zeros((3, n))

    def _default_tracking_time(self) -> float:
        kp, ki, kd = (float(np.max(g)) for g in (self.kp, self.ki, self.kd))
        if kp > 0 and ki > 0 and kd > 0:
            return float(np.sqrt((kp / ki) * (kd / kp)))
        return 0.1

    def __repr__(self) -> str:
        def fmt(a: np.ndarray) -> str:
            return f"{float(a):g}" if a.ndim == 0 else gain_text(a)

        return (
            f"PID(kp={fmt(self.kp)}, ki={fmt(self.ki)}, kd={fmt(self.kd)}, "
            f"anti_windup={self.anti_windup!r})"
        )

    def copy(self) -> PID:
        """A new PID with the same gains and settings and a zero state (``e``, ``ė``, ``∫e``)."""
        new = _plain_copy(self) if type(self) is PID else None
        if new is None:
            new = copy.deepcopy(self)
        new._allocate(self.integral.shape[0])
        return new

    def reset(self, dim: int | None = None) -> None:
        """Zero the integral state; ``dim`` sets the task dimension for scalar gains."""
        if dim is not None:
            if self.dim is not None and dim != self.dim:
                raise DimensionError(
                    f"PID has per-axis gains (kp, ki, kd) of length {self.dim}, but the task has "
                    f"{dim} rows; give {dim} gains per axis (shape ({dim},)) or scalar gains"
                )
            n = dim
        else:
            n = self.dim if self.dim is not None else self.integral.shape[0]
        self._allocate(n)

    def update(
        self,
        e: np.ndarray,
        e_dot: np.ndarray,
        dt: float,
        saturated: bool = False,
        ratio: float = 1.0,
        deficit: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance the integral by one period and return the PID output ``v``.

        (Over 60 lines for its parameter list; the body is one straight pass of ~30
        lines in the order the compiled loop mirrors, kept whole on purpose.)

        Parameters
        ----------
        e :
            Task error ``x_d − x``, shape ``(task_dim,)`` [m, rad].
        e_dot :
            Task error rate ``ẋ_d − J q̇``, shape ``(task_dim,)`` [m/s, rad/s].
        dt :
            Control period [s].
        saturated :
            True if the actuators saturated on the previous command (anti-windup).
        ratio :
            Fraction of the previous command the actuators delivered, in [0, 1]
            (used by ``"back_calculation"`` when ``deficit`` is not given).
        deficit :
            ``v_sat − v`` of the previous step, shape ``(task_dim,)`` [gain unit × error
            unit]: the task-space command the actuators did not deliver (used by
            ``"back_calculation"``; ``None`` when nothing saturated).

        Returns
        -------
        numpy.ndarray
            ``v``, shape ``(task_dim,)``, a view of an internal buffer overwritten by
            the next call (copy it to keep it). Units: gain unit × error unit.
        """
        integral, tmp, out = self.integral, self._tmp, self._out
        if e is not self.error:  # callers may write into pid.error / pid.error_rate (no copy)
            if e.shape != integral.shape:
                self.reset(e.shape[0])
                integral, tmp, out = self.integral, self._tmp, self._out
            self.error[:] = e
        if e_dot is not self.error_rate:
            self.error_rate[:] = e_dot
        if saturated and self._conditional:
            # integrate only the axes where the step reduces |I| (unwinding)
            np.multiply(self.error, dt, out=tmp)
            tmp[tmp * integral > 0.0] = 0.0
            integral += tmp
        else:
            _daxpy(self.error, integral, a=dt)  # ∫e += e dt, in place (one BLAS call)
        if self._back_calculation:
            if deficit is not None:  # İ = e + Δv / (k_i T_t) on the axes with k_i > 0
                ki = np.broadcast_to(self.ki, integral.shape)
                np.divide(deficit, ki * self.tracking_time, out=tmp, where=ki > 0)
                tmp[ki <= 0] = 0.0
                _daxpy(tmp, integral, a=dt)
            elif ratio < 1.0:
                integral *= max(0.0, 1.0 - (1.0 - max(ratio, 0.0)) * dt / self.tracking_time)
        if self.integral_limit is not None:
            np.clip(integral, -self.integral_limit, self.integral_limit, out=integral)
        if self._scalar:
            np.dot(self._gains, self._state, out=out)  # kp e + kd ė + ki ∫e
        else:
            np.multiply(self._gains, self._state, out=self._prod)
            np.add.reduce(self._prod, axis=0, out=out)
        return out

    def __call__(self, e: np.ndarray, e_dot: np.ndarray, dt: float) -> np.ndarray:
        """Validated convenience form of :meth:`update` (copies the output)."""
        e = as_vector("e", e)
        e_dot = as_vector("e_dot", e_dot, e.shape[0])
        return self.update(e, e_dot, positive("dt", dt)).copy()

    def scaled(self, factor: float) -> PID:
        """A copy with all three gains multiplied by ``factor`` (same anti-windup)."""
        return PID(
            self.kp * factor,
            self.ki * factor,
            self.kd * factor,
            anti_windup=self.anti_windup,
            integral_limit=self.integral_limit,
            tracking_time=self.tracking_time,
        )


__all__ = ["PID"]
