"""The C++ floor: ``floor.cpp`` built with g++ against the pin wheel, called through ctypes.

:func:`build` compiles ``floor.cpp`` once into a cache directory (keyed by the source,
the flags and the Pinocchio version; ``TASKSPACE_BENCH_CACHE`` or
``~/.cache/taskspace-bench``) with the headers and libraries of the installed wheels
(``site-packages/cmeel.prefix/{include,lib}``: Pinocchio, Boost, and Eigen from
``cmeel-eigen``), ``-O2``, no ``-ffast-math``, and links ``libpinocchio_default``. Where
there is no compiler or no headers it returns the reason, and ``run.py`` skips the C++
rows with it.

:meth:`Floor.run` is one closed-loop run of a :class:`cases.Case`, timed from Python
like the others: the trajectory sampled with ``sample_many`` (as ``lean.py`` does), the
loop in C++ (``floor.cpp``), the motor torque of the log computed from the currents. The
models are passed as their numbers (joint types, parents, placements, inertias, armature,
gravity and the end-effector frame; built once per case): the same model, for arms of
one-axis revolute or prismatic joints. (Pinocchio's text serialization would pass any
model, but its Boost headers made one build take more than ten minutes of a loaded
2-core machine.)
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from cases import Case  # type: ignore[import-not-found]
from lean import _motor_constants, _plant_model  # type: ignore[import-not-found]
from lean_osc import EPS as OSC_EPS  # type: ignore[import-not-found]

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "floor.cpp"
FLAGS = [
    "-O2", "-std=c++17", "-shared", "-fPIC", "-DNDEBUG",
    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
]  # fmt: skip
"""Compiler flags (``-O2``, no ``-ffast-math``: the same IEEE arithmetic as numpy)."""

_P, _I, _L = ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.POINTER(ctypes.c_long)


class _Motors(ctypes.Structure):
    _fields_ = [(name, _P) for name in ("E", "i_u", "i_v", "tau_i", "tau_v", "tau_u", "a", "b",
                                        "vmax", "kt", "bm")]  # fmt: skip


class _Spec(ctypes.Structure):
    _fields_ = [
        *((name, _I) for name in ("n", "substeps", "ee", "m", "pose", "motors", "nstops")),
        ("dt", ctypes.c_double), ("rows", _L),
        *((name, _P) for name in ("kp", "ki", "kd", "damping", "plant_damping", "q0", "xd",
                                  "xd_dot")),
        ("mot", _Motors), ("stop_q", _L), ("lower", _P), ("upper", _P),
        ("osc", _I), ("eps", ctypes.c_double), ("xd_ddot", _P),
    ]  # fmt: skip


class _ModelSpec(ctypes.Structure):
    _fields_ = [
        ("njoints", _I), ("types", ctypes.POINTER(ctypes.c_int)),
        ("parents", ctypes.POINTER(ctypes.c_int)), ("placements", _P), ("inertias", _P),
        ("armature", _P), ("gravity", _P), ("frame_joint", _I), ("frame_placement", _P),
        ("damping", _P),
    ]  # fmt: skip


JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelPX": 3,
               "JointModelPY": 4, "JointModelPZ": 5}  # fmt: skip
"""The joints ``floor.cpp`` rebuilds (one-axis revolute and prismatic joints)."""


def unsupported(model: pin.Model) -> list[str]:
    """The joint types of ``model`` the floor cannot rebuild (empty: it can)."""
    return sorted({j.shortname() for j in model.joints[1:]} - set(JOINT_TYPES))


def _se3(M: pin.SE3) -> np.ndarray:
    return np.concatenate([np.asarray(M.rotation).ravel(), np.asarray(M.translation)])


def model_spec(model: pin.Model, frame: int, keep: list[np.ndarray]) -> _ModelSpec:
    """The numbers of ``model`` for ``floor.cpp``'s ``build`` (``keep`` holds the arrays)."""

    def arr(a: object, dtype: type = np.float64) -> np.ndarray:
        out = np.ascontiguousarray(a, dtype=dtype)
        keep.append(out)
        return out

    joints = list(range(1, model.njoints))
    inertias = [
        [I.mass, *np.asarray(I.lever), *np.asarray(I.inertia).ravel()]
        for I in (model.inertias[j] for j in joints)
    ]
    f = model.frames[frame]
    return _ModelSpec(
        len(joints),
        arr([JOINT_TYPES[model.joints[j].shortname()] for j in joints], np.intc).ctypes.data_as(
            ctypes.POINTER(ctypes.c_int)),
        arr([model.parents[j] for j in joints], np.intc).ctypes.data_as(
            ctypes.POINTER(ctypes.c_int)),
        arr([_se3(model.jointPlacements[j]) for j in joints]).ctypes.data_as(_P),
        arr(inertias).ctypes.data_as(_P),
        arr(model.armature).ctypes.data_as(_P),
        arr(model.gravity.linear).ctypes.data_as(_P),
        int(f.parentJoint),
        arr(_se3(f.placement)).ctypes.data_as(_P),
        arr(model.damping).ctypes.data_as(_P),
    )  # fmt: skip


class _Log(ctypes.Structure):
    _fields_ = [(name, _P) for name in ("q", "v", "i", "x", "u", "e", "det", "manip", "cond")]


def prefix() -> Path:
    """``site-packages/cmeel.prefix`` of the pin wheel (headers and shared libraries)."""
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"


def _command(out: Path) -> list[str]:
    p = prefix()
    return [
        os.environ.get("CXX", "g++"), *FLAGS, f"-I{p / 'include'}",
        f"-I{p / 'include' / 'eigen3'}", str(SOURCE), "-o", str(out), f"-L{p / 'lib'}",
        f"-Wl,-rpath,{p / 'lib'}", "-lpinocchio_default",
    ]  # fmt: skip


def _cache_dir() -> Path:
    root = os.environ.get("TASKSPACE_BENCH_CACHE") or Path.home() / ".cache" / "taskspace-bench"
    return Path(root)


def _library() -> Path:
    """The cached library's path: keyed by the source, the command and Pinocchio's version."""
    key = hashlib.sha256(
        SOURCE.read_bytes() + " ".join(_command(Path("x"))).encode() + pin.__version__.encode()
    ).hexdigest()[:16]
    return _cache_dir() / f"floor-{key}.so"


def cached() -> bool:
    """Is the library of the current source already built?"""
    return _library().exists()


def build() -> Floor | str:
    """The compiled floor, or why it cannot be built here (the text ``run.py`` prints)."""
    cxx = os.environ.get("CXX", "g++")
    if shutil.which(cxx) is None:
        return f"skipped: no C++ compiler ({cxx!r} not found; set CXX or install g++)"
    p = prefix()
    missing = [
        str(path)
        for path in (p / "include" / "pinocchio", p / "include" / "eigen3" / "Eigen",
                     p / "lib" / "libpinocchio_default.so")
        if not path.exists()
    ]  # fmt: skip
    if missing:
        return f"skipped: the pin wheel's C++ files are missing ({', '.join(missing)}; " \
               "pip install pin cmeel-eigen)"  # fmt: skip
    lib = _library()
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            out = Path(tmp) / lib.name
            done = subprocess.run(_command(out), capture_output=True, text=True, check=False)
            if done.returncode != 0:
                return f"skipped: g++ failed to build floor.cpp: {done.stderr[-1500:]}"
            out.replace(lib)  # atomic: a concurrent build never sees half a file
    return Floor(lib)


class Floor:
    """The loaded library; :meth:`run` runs a case like ``lean.lean_run``."""

    def __init__(self, lib: Path) -> None:
        self.dll = ctypes.CDLL(str(lib))
        self.dll.floor_load.restype = ctypes.c_void_p
        self.dll.floor_load.argtypes = [ctypes.POINTER(_ModelSpec), ctypes.POINTER(_ModelSpec)]
        self.dll.floor_frame.restype = ctypes.c_int
        self.dll.floor_frame.argtypes = [ctypes.c_void_p]
        self.dll.floor_free.argtypes = [ctypes.c_void_p]
        self.dll.floor_run.restype = ctypes.c_int
        self.dll.floor_run.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Spec), ctypes.POINTER(_Log)]
        self.handles: dict[str, tuple[int, int]] = {}

    def handle(self, case: Case) -> tuple[int, int]:
        """The C++ models of ``case`` (built once) and the end-effector frame's index."""
        if case.name not in self.handles:
            bad = unsupported(case.arm.model)
            if bad:
                raise ValueError(f"the C++ floor cannot rebuild joints of types {bad}")
            if case.mapping == "osc" and (case.pose or case.plant.motor_arrays is not None):
                raise ValueError("the C++ floor's OSC law is written for position tasks on "
                                 "torque drives")  # fmt: skip
            plant_model, _ = _plant_model(case)
            keep: list[np.ndarray] = []
            control = model_spec(case.arm.model, case.arm.ee_id, keep)
            plant = model_spec(plant_model, case.arm.ee_id, keep)
            h = self.dll.floor_load(ctypes.byref(control), ctypes.byref(plant))
            self.handles[case.name] = (h, self.dll.floor_frame(h))
        return self.handles[case.name]

    def run(self, case: Case, duration: float) -> dict[str, np.ndarray]:
        """One closed-loop run in C++; the logged series (as ``lean.lean_run``'s)."""
        handle, frame = self.handle(case)
        n = round(duration / case.dt)
        ref = case.traj.sample_many(np.arange(n + 1) * case.dt)
        keep: list[np.ndarray] = []  # the arrays ctypes points into stay alive here

        def ptr(a: object, dtype: type = np.float64) -> Any:
            arr = np.ascontiguousarray(a, dtype=dtype)
            keep.append(arr)
            return arr.ctypes.data_as(_L if dtype is np.int64 else _P)

        spec, nv, m = self._spec(case, n, ref, ptr, frame), case.arm.nv, case.arm.task_dim
        out = {k: np.zeros((n + 1, w)) for k, w in
               (("q", nv), ("v", nv), ("i", nv), ("x", m), ("u", nv), ("error", m))}  # fmt: skip
        out.update({k: np.zeros(n + 1) for k in ("det", "manip", "condition")})
        log = _Log(*(out[k].ctypes.data_as(_P) for k in
                     ("q", "v", "i", "x", "u", "error", "det", "manip", "condition")))  # fmt: skip
        failed = self.dll.floor_run(handle, ctypes.byref(spec), ctypes.byref(log))
        if failed:
            raise RuntimeError(
                f"C++ floor diverged or hit a stop at t = {(failed - 1) * case.dt:g} s"
            )
        ma = case.plant.motor_arrays
        out["x_des"] = np.asarray(ref[0])
        out["torque"] = out["u"].copy() if ma is None else ma.torque(out["i"], out["v"])
        if ma is None:
            out["i"][:] = np.nan
        return out

    @staticmethod
    def _spec(case: Case, n: int, ref: tuple[np.ndarray, ...], ptr: Any, frame: int) -> _Spec:
        motors = _motor_constants(case)
        _, d_plant = _plant_model(case)
        phys, ma = case.plant.physics, case.plant.motor_arrays
        zeros = np.zeros(case.arm.nv)
        mot = (*motors, ma.torque_gain, ma.reflected_friction) if motors and ma else (zeros,) * 11
        rows = np.arange(6) if case.pose else np.asarray(case.arm.task_rows)
        return _Spec(
            n, case.substeps, frame, case.arm.task_dim, int(case.pose),
            int(motors is not None), len(phys.stop_q), case.dt, ptr(rows, np.int64),
            ptr(case.kp), ptr(case.ki), ptr(case.kd), ptr(case.damping), ptr(d_plant),
            ptr(case.q0), ptr(ref[0]), ptr(ref[1]), _Motors(*(ptr(a) for a in mot)),
            ptr(phys.stop_q, np.int64), ptr(phys.lower), ptr(phys.upper),
            int(case.mapping == "osc"), OSC_EPS, ptr(ref[2]),
        )  # fmt: skip


if __name__ == "__main__":  # build only: python benchmarks/floor.py
    result = build()
    print(result if isinstance(result, str) else f"built {result.dll._name}")
    sys.exit(0 if not isinstance(result, str) else 1)
