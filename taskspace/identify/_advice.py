"""Reasons the measured end-effector data may not fit the nominal model, found from the data.

Each check compares numbers and names what it saw:

* units: the spread of the measured positions against the spread of the
  model's predictions (a ratio near 1000 is millimetres given as metres);
* end-effector frame: the RMS distance of the data to every frame of the model
  (a frame much closer than the end effector is probably the one measured);
* a nominal error beyond what a local fit can absorb (tens of centimetres).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from ..arm import Arm

_FAR = 0.1  # [m] RMS between data and nominal model beyond which a local fit is doubtful


def units(predicted: np.ndarray, measured: np.ndarray) -> list[str]:
    """Advice when the data's spread differs from the model's by a unit factor."""
    spread_model = float(np.sqrt(np.sum(np.var(predicted, axis=0))))
    spread_data = float(np.sqrt(np.sum(np.var(measured, axis=0))))
    if spread_model <= 0.0 or spread_data <= 0.0:
        return []
    ratio = spread_data / spread_model
    if ratio > 20.0:
        unit = "millimetres" if 300.0 < ratio < 3000.0 else "a smaller unit than metres"
        return [
            f"the measured positions spread {ratio:.3g}× wider than the model's predictions "
            f"(data in {unit}? x must be in metres)"
        ]
    if ratio < 0.05:
        return [
            f"the measured positions spread only {ratio:.3g}× as wide as the model's "
            "predictions (x in a larger unit than metres, or q in degrees?)"
        ]
    return []


def distance(predicted: np.ndarray, measured: np.ndarray) -> list[str]:
    """Advice when the nominal model is far from the data."""
    rms = float(np.sqrt(np.mean(np.sum((predicted - measured) ** 2, axis=1))))
    if rms > _FAR:
        return [
            f"the nominal model is {rms:.3g} m RMS from the data, more than a calibration "
            "corrects (wrong robot, joint order, or zero offsets of the encoders?)"
        ]
    return []


def frames(arm: Arm, q: np.ndarray, x: np.ndarray, rows: list[int]) -> list[str]:
    """Advice when another frame of the model explains the data much better than the ee."""
    model = arm.model
    data = model.createData()
    sq = np.zeros(model.nframes)
    for qk, xk in zip(q, x, strict=True):
        pin.framesForwardKinematics(model, data, qk)
        for f in range(model.nframes):
            sq[f] += float(np.sum((data.oMf[f].translation[rows] - xk) ** 2))
    rms = np.sqrt(sq / len(q))
    best = int(np.argmin(rms))
    if best != arm.ee_id and rms[best] < 0.5 * rms[arm.ee_id] and rms[arm.ee_id] > 1e-3:
        return [
            f"the data are {rms[best]:.3g} m RMS from frame {model.frames[best].name!r} but "
            f"{rms[arm.ee_id]:.3g} m from the end effector {arm.ee!r}: wrong ee frame?"
        ]
    return []


def for_arm(arm: Arm, q: np.ndarray, x: np.ndarray, rows: list[int]) -> list[str]:
    """Frame and distance advice for an :class:`~taskspace.Arm` (units are checked first)."""
    predicted = np.array([arm.frame_placement(qk).translation[rows] for qk in q])
    return frames(arm, q, x, rows) + distance(predicted, x)
