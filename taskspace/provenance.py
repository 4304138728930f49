"""What a run was, as numbers: the structured ``Result.meta["run"]`` and :func:`rerun`.

:func:`~taskspace.simulate` describes every ingredient of the run in ``meta["run"]``:

* ``plant`` and the controller's ``arm``: the Pinocchio model serialised exactly
  (``pin.Model.saveToString``, with its SHA-256), the end effector, task rows, the SHA-256
  of the source URDF; the plant's motors (every :class:`~taskspace.DCMotor` field);
* ``controller``, ``trajectory``, ``sensors``: the class and its constructor arguments
  read back from the object (gains as numbers, the mapping and its damping, the sensor
  seed, …), recursively;
* ``q0``, ``dt``, ``duration``, ``substeps``, ``integrator``;
* ``link_errors``: per joint, the placement offset true − model [m] (translation) and
  [rad] (rotation vector), for the reader;
* ``versions``: taskspace, pinocchio, numpy, python (and mujoco once imported).

:func:`rerun` rebuilds each object from that description and simulates again: with the
same library versions the result is the same bit for bit. Objects that cannot be
described (a controller class of your own, a trajectory from a lambda, sensors seeded
with ``None``) make ``meta["run"]["reproducible"]`` false with the reason; ``rerun``
then refuses with that reason. Only classes defined inside ``taskspace`` are rebuilt
from a file (nothing else is imported).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import os
import platform
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from . import _model_text
from ._typing import JsonDict
from .errors import FileFormatError, ParameterError

if TYPE_CHECKING:
    from .arm import Arm
    from .controller_base import Controller
    from .plants.base import PlantProtocol
    from .result import Result
    from .sensors import Sensors
    from .trajectories import Trajectory

SPEC_VERSION = 1
"""Version of the ``meta["run"]`` layout."""


class NotReproducibleError(Exception):
    """An ingredient of a run has no exact description (internal; becomes a reason)."""


def versions() -> dict[str, str]:
    """Versions of the libraries a run's numbers depend on."""
    from ._version import __version__

    out = {
        "taskspace": __version__,
        "pinocchio": str(pin.__version__),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    mujoco = sys.modules.get("mujoco")  # only when a MuJoCoPlant imported it
    if mujoco is not None:
        out["mujoco"] = str(getattr(mujoco, "__version__", "?"))
    return out


@functools.lru_cache(maxsize=64)
def _sha(text: str) -> str:
    """SHA-256 of ``text`` (remembered: a run hashes the same model texts and URDFs again)."""
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def describe_arm(arm: Arm) -> JsonDict:
    """An :class:`~taskspace.Arm` as data: its exact model, end effector and task."""
    model_text = _model_text.model_text(arm.model)  # saveToString, remembered by content
    task = arm.task if isinstance(arm.task, str) else [int(r) for r in arm.task_rows]
    return {
        "name": arm.name,
        "ee": arm.ee,
        "task": task,
        "nq": int(arm.nq),
        "nv": int(arm.nv),
        "model_sha256": _sha(model_text),
        "source_sha256": None if arm.source_urdf is None else _sha(arm.source_urdf),
        "model": model_text,
    }


def encode(value: object) -> object:
    """JSON-able form of a constructor argument (raises :class:`NotReproducibleError`)."""
    from .arm import Arm

    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise NotReproducibleError(f"an array of dtype {value.dtype}")
        return {"array": value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, (list, tuple)):
        return {"list": [encode(v) for v in value]}
    if isinstance(value, Arm):
        return {"arm": describe_arm(value)}
    return describe_object(value)


@functools.lru_cache(maxsize=256)
def _parameters(cls: Callable[..., object]) -> tuple[tuple[str, inspect.Parameter], ...]:
    """The constructor's parameters of ``cls`` (cached: ``inspect.signature`` is slow)."""
    return tuple(inspect.signature(cls).parameters.items())


def describe_object(obj: object) -> JsonDict:
    """``{"class": "taskspace.module.Name", "args": {...}}`` read back from ``obj``.

    The arguments are the constructor's parameters that ``obj`` keeps as attributes
    of the same name (a parameter it does not keep must have a default). A class can
    instead give its arguments with a ``spec_args()`` method.
    """
    cls = type(obj)
    if not cls.__module__.startswith("taskspace"):
        raise NotReproducibleError(f"{cls.__module__}.{cls.__qualname__} is not a taskspace class")
    spec = getattr(obj, "spec_args", None)
    given = dict(spec()) if callable(spec) else {}
    raw = {}
    for name, p in _parameters(cls):  # type: ignore[arg-type]  # mypy: type[object] not Hashable
        if name == "self" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if name in given:
            raw[name] = given[name]
        elif hasattr(obj, name):
            raw[name] = getattr(obj, name)
        elif p.default is p.empty:
            raise NotReproducibleError(f"{cls.__name__} does not keep its argument {name!r}")
    args = {k: encode(v) for k, v in raw.items()}
    return {"class": f"{cls.__module__}.{cls.__qualname__}", "args": args}


def _link_errors(true_arm: Arm, model_arm: Arm) -> list[JsonDict] | None:
    a, b = true_arm.model, model_arm.model
    if a.njoints != b.njoints:
        return None
    out = []
    for j in range(1, a.njoints):
        d = b.jointPlacements[j].inverse() * a.jointPlacements[j]
        out.append({
            "joint": a.names[j],
            "translation": d.translation.tolist(),
            "rotation": pin.log3(d.rotation).tolist(),
        })  # fmt: skip
    return out


def describe_run(
    plant: PlantProtocol,
    controller: Controller,
    trajectory: Trajectory,
    sensors: Sensors | None,
    q0: np.ndarray,
    **settings: object,
) -> JsonDict:
    """``meta["run"]``: everything :func:`rerun` needs (module docstring)."""
    run: JsonDict = {"spec_version": SPEC_VERSION, **settings, "q0": q0.tolist()}
    reasons = []
    for key, obj in (("plant", plant), ("controller", controller), ("trajectory", trajectory)):
        try:
            run[key] = describe_object(obj)
        except NotReproducibleError as err:
            run[key] = {"repr": repr(obj)[:200]}
            reasons.append(f"{key}: {err}")
    if sensors is None:
        run["sensors"] = None
    elif getattr(sensors, "seed", None) is None:
        run["sensors"] = {"repr": repr(sensors)[:200]}
        reasons.append("sensors: seeded with None (fresh noise each run); pass Sensors(seed=...)")
    else:
        try:
            run["sensors"] = describe_object(sensors)
        except NotReproducibleError as err:
            run["sensors"] = {"repr": repr(sensors)[:200]}
            reasons.append(f"sensors: {err}")
    model_arm = getattr(controller, "arm", None)
    run["link_errors"] = None if model_arm is None else _link_errors(plant.arm, model_arm)
    run["reproducible"] = not reasons
    run["not_reproducible_because"] = reasons
    run["versions"] = versions()
    return run


# ---------------------------------------------------------------------------- rebuilding
def _class(path: str) -> type:
    module, _, name = path.rpartition(".")
    if not (module == "taskspace" or module.startswith("taskspace.")) or not name:
        raise FileFormatError(f"run description names {path!r}, not a taskspace class")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise FileFormatError(f"run description names {path!r}, which does not exist") from err
    if not isinstance(cls, type):
        raise FileFormatError(f"run description names {path!r}, which is not a class")
    return cls


def build_arm(spec: JsonDict) -> Arm:
    """The :class:`~taskspace.Arm` of :func:`describe_arm` (model checked by its hash)."""
    from .arm import Arm

    text = spec["model"]
    if _sha(text) != spec["model_sha256"]:
        raise FileFormatError(f"the model of arm {spec['name']!r} does not match its SHA-256")
    model = pin.Model()
    model.loadFromString(text)
    return Arm(model, spec["ee"], spec["task"], name=spec["name"])


def decode(value: object) -> object:
    """Inverse of :func:`encode`."""
    if isinstance(value, dict):
        if "array" in value:
            return np.array(value["array"], dtype=value["dtype"])
        if "list" in value:
            return [decode(v) for v in value["list"]]
        if "arm" in value:
            return build_arm(value["arm"])
        if "class" in value:
            return build_object(value)
        raise FileFormatError(f"unknown entry in a run description: {sorted(value)[:5]}")
    return value


def build_object(spec: JsonDict) -> object:
    """The object of :func:`describe_object`."""
    cls = _class(spec["class"])
    args = {k: decode(v) for k, v in spec["args"].items()}
    try:
        return cls(**args)
    except TypeError as err:  # an argument the class no longer takes, or a missing one
        raise FileFormatError(
            f"cannot rebuild {spec['class']} from the run description: {err}"
        ) from err


def _build_plant(spec: JsonDict) -> PlantProtocol:
    """The plant of a run description: any taskspace class with the plant protocol."""
    from .plants.base import missing_members

    plant = build_object(spec)
    missing = missing_members(plant)
    if missing:
        raise FileFormatError(
            f"the run description names {spec['class']} as the plant, which lacks "
            f"{', '.join(missing)} of the plant protocol"
        )
    return plant  # type: ignore[return-value]  # checked member by member just above


def _not_a(spec: JsonDict, what: str) -> FileFormatError:
    return FileFormatError(f"the run description names {spec['class']} where {what} is expected")


def rerun(meta: Result | JsonDict | str | os.PathLike[str], **overrides: object) -> Result:
    """Simulate again the run that ``meta`` describes (a Result, its ``meta`` or a path).

    ``overrides`` replace :func:`~taskspace.simulate` arguments (e.g. ``viewer=``).

    Raises
    ------
    ParameterError
        If the run cannot be reproduced (the stored reason is given) or ``meta`` holds
        no run description (a file written before taskspace recorded one).
    """
    from .controller_base import Controller
    from .result import Result
    from .sensors import Sensors
    from .simulate import simulate
    from .trajectories import Trajectory

    if isinstance(meta, (str, os.PathLike)):
        meta = Result.load(meta).meta
    elif isinstance(meta, Result):
        meta = meta.meta
    run = meta.get("run") if isinstance(meta, dict) else None
    if not isinstance(run, dict) or "plant" not in run:
        raise ParameterError("this meta holds no run description (meta['run']); cannot rerun it")
    if not run.get("reproducible", False):
        why = "; ".join(run.get("not_reproducible_because", [])) or "unknown"
        raise ParameterError(f"this run cannot be reproduced from its description: {why}")
    try:
        kwargs: dict[str, Any] = {  # simulate's keyword arguments
            "q0": np.array(run["q0"], dtype=float),
            "substeps": int(run["substeps"]),
            "integrator": run["integrator"],
            "sensors": None if run["sensors"] is None else build_object(run["sensors"]),
        }
        plant = _build_plant(run["plant"])
        controller = build_object(run["controller"])
        trajectory = build_object(run["trajectory"])
        dt, duration = float(run["dt"]), float(run["duration"])
    except (KeyError, TypeError) as err:
        raise FileFormatError(f"the run description is incomplete or damaged: {err!r}") from err
    if not isinstance(kwargs["sensors"], (Sensors, type(None))):
        raise _not_a(run["sensors"], "a taskspace.Sensors")
    if not isinstance(controller, Controller):
        raise _not_a(run["controller"], "a controller (taskspace.Controller)")
    if not isinstance(trajectory, Trajectory):
        raise _not_a(run["trajectory"], "a taskspace.Trajectory")
    kwargs.update(overrides)
    return simulate(plant, controller, trajectory, duration, dt, **kwargs)


__all__ = ["SPEC_VERSION", "describe_arm", "describe_run", "rerun", "versions"]
