"""Result files: ``.npz`` written atomically and read defensively, CSV and pandas.

:meth:`Result.save <taskspace.Result.save>` writes every series and the JSON ``meta`` to
a compressed ``.npz`` through :func:`taskspace._files.atomic_write`, so an interrupted or
failed save (``kill -9``, full disk) leaves the previous file intact.
:meth:`Result.load <taskspace.Result.load>` checks the file before numpy allocates
anything: it must be a zip archive (a CSV, a ``.npy`` or a text file is named as such),
every member's ``.npy`` header must describe a float array whose byte count matches the
size the archive records for it (a header claiming gigabytes over a few stored bytes is
refused), and the total must stay under ``max_bytes``. Every failure is a
:class:`~taskspace.FileFormatError` that names the file and what is wrong.

Column labels (CSV header, pandas columns) come from ``meta``: ``q.<coordinate> [rad]``,
``v.<joint> [rad/s]``, ``x.<row> [m]``, ``torque.<joint> [N m]``, … (:func:`arm_labels`
writes the names and units into ``meta["labels"]`` when :func:`~taskspace.simulate` runs).
"""

from __future__ import annotations

import json
import stat
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ._files import atomic_write
from ._model_text import by_content, fresh
from ._typing import JsonDict
from .errors import FileFormatError

if TYPE_CHECKING:
    import pandas as pd

    from .arm import Arm
    from .result import Result

MAX_BYTES = 2**31
"""Default bound [bytes] on the arrays :func:`load_arrays` will allocate (2 GiB)."""

_TASK_ROWS = (("x", "m"), ("y", "m"), ("z", "m"), ("rx", "rad"), ("ry", "rad"), ("rz", "rad"))
_SERIES_UNITS = {  # series -> (names in meta["labels"], unit kind)
    "q": ("q", "q"),
    "v": ("v", "v"),
    "x": ("task", "x"),
    "x_des": ("task", "x"),
    "error": ("task", "x"),
    "x_measured": ("task", "x"),
    "torque": ("v", "tau"),
    "voltage": ("v", "V"),
    "current": ("v", "A"),
}


def arm_labels(arm: Arm) -> JsonDict:
    """``{"labels": …}``: names and units of the coordinates, joints and task rows, for ``meta``.

    A revolute joint's coordinate is in rad (velocity rad/s, effort N m), a prismatic
    one's in m (m/s, N); a continuous or multi-coordinate joint (cos/sin, quaternions)
    has dimensionless coordinates ``name.0``, ``name.1``, …
    """
    coords, coord_units, joints, joint_units = fresh(
        by_content(arm.model, "joint_labels", lambda: _joint_labels(arm.model))
    )
    rows = [int(r) for r in arm.task_rows]
    return {
        "labels": {
            "q": coords,
            "q_units": coord_units,
            "v": joints,
            "v_units": joint_units,
            "task": [_TASK_ROWS[r][0] for r in rows],
            "task_units": [_TASK_ROWS[r][1] for r in rows],
        }
    }


def _joint_labels(model: pin.Model) -> tuple[list[str], list[str], list[str], list[str]]:
    """Coordinate and DOF names and units of ``model`` (:func:`arm_labels`)."""
    coords: list[str] = []
    coord_units: list[str] = []
    joints: list[str] = []
    joint_units: list[str] = []
    for jid in range(1, model.njoints):
        joint, name = model.joints[jid], model.names[jid]
        prismatic = "Prismatic" in joint.shortname() or joint.shortname().startswith("JointModelP")
        if joint.nq == 1:
            coords.append(name)
            coord_units.append("m" if prismatic else "rad")
        else:
            coords += [f"{name}.{k}" for k in range(joint.nq)]
            coord_units += ["-"] * joint.nq
        if joint.nv == 1:
            joints.append(name)
            joint_units.append("m" if prismatic else "rad")
        else:
            joints += [f"{name}.{k}" for k in range(joint.nv)]
            joint_units += ["rad"] * joint.nv
    return coords, coord_units, joints, joint_units


def _unit(kind: str, base: str) -> str:
    if kind == "q":
        return base
    if kind == "v":
        return f"{base}/s"
    if kind == "tau":
        return "N" if base == "m" else "N m"
    return {"x": base, "V": "V", "A": "A"}[kind]


def column_labels(result: Result) -> dict[str, list[str]]:
    """``series -> [column label, …]`` for every multi-column series of ``result``."""
    labels = result.meta.get("labels")
    labels = labels if isinstance(labels, dict) else {}
    out: dict[str, list[str]] = {}
    for series, (source, kind) in _SERIES_UNITS.items():
        width = getattr(result, series).shape[1]
        names, bases = labels.get(source), labels.get(f"{source}_units")
        if not (isinstance(names, list) and isinstance(bases, list)) or len(names) != width:
            out[series] = [f"{series}{k}" for k in range(width)]  # unnamed (hand-made Result)
            continue
        out[series] = [
            f"{series}.{n} [{_unit(kind, str(b))}]" for n, b in zip(names, bases, strict=True)
        ]
    return out


def columns(result: Result, arrays: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Flat labelled columns in the order of ``arrays`` (``t [s]`` first)."""
    labels = column_labels(result)
    cols: dict[str, np.ndarray] = {"t [s]" if result.meta.get("labels") else "t": result.t}
    for name in arrays[1:]:
        arr = getattr(result, name)
        if arr.ndim == 1:
            cols[name] = arr
        else:
            for k, label in enumerate(labels[name]):
                cols[label] = arr[:, k]
        if name == "q" and result.q.shape[1] != result.v.shape[1]:
            cols.update(_angle_columns(result))  # continuous joints: θ next to (cos θ, sin θ)
    return cols


def _angle_columns(result: Result) -> dict[str, np.ndarray]:
    """``angle.<joint> [rad]`` columns (:meth:`Result.angles`) of an arm with nq ≠ nv."""
    theta = result.angles()
    labels = result.meta.get("labels")
    labels = labels if isinstance(labels, dict) else {}
    names, units = labels.get("v"), labels.get("v_units")
    nv = theta.shape[1]
    if not (isinstance(names, list) and isinstance(units, list) and len(names) == len(units) == nv):
        names, units = [str(k) for k in range(nv)], ["rad"] * nv
    pairs = zip(names, units, strict=True)
    return {f"angle.{n} [{u}]": theta[:, k] for k, (n, u) in enumerate(pairs)}


def write_csv(result: Result, path: Path, arrays: tuple[str, ...]) -> Path:
    """One row per sample, a header line of labels; ``repr``-exact floats (``%.17g``)."""
    cols = columns(result, arrays)
    data = np.column_stack(list(cols.values())) if len(result) else np.zeros((0, len(cols)))
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        np.savetxt(f, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    return path


def write_npz(result: Result, path: Path, arrays: tuple[str, ...]) -> Path:
    """The series and the JSON ``meta`` in one compressed ``.npz`` (atomic)."""
    data = {name: getattr(result, name) for name in arrays}
    meta = np.array(json.dumps(result.meta, default=str, allow_nan=True))
    with atomic_write(path) as f:
        np.savez_compressed(f, **data, meta=meta)
    return path


def _refuse_non_zip(path: Path) -> None:
    """Say what the file is when it is not a zip archive (the ``.npz`` container)."""
    try:
        info = path.stat()
    except FileNotFoundError as err:
        raise FileFormatError(f"{str(path)!r} does not exist") from err
    except OSError as err:
        raise FileFormatError(f"{str(path)!r} cannot be read: {err.strerror or err}") from err
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file (FIFO, device?)"
        raise FileFormatError(f"{str(path)!r} is {kind}; Result.load reads a .npz file")
    try:
        with path.open("rb") as f:
            head = f.read(8)
    except OSError as err:
        raise FileFormatError(f"{str(path)!r} cannot be read: {err.strerror or err}") from err
    if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):
        return
    if head.startswith(b"\x93NUMPY"):
        what = "a single .npy array"
    elif not head:
        what = "empty"
    elif all(32 <= b < 127 or b in (9, 10, 13) for b in head):
        what = "text (a CSV? read Result.to_csv files with pandas or numpy.loadtxt)"
    else:
        what = "not a zip archive"
    raise FileFormatError(
        f"{str(path)!r} is {what}, not a Result file written by Result.save (.npz)"
    )


def _member_bytes(zf: zipfile.ZipFile, member: zipfile.ZipInfo, path: Path) -> int:
    """Bytes the ``.npy`` header of ``member`` claims; refuse a claim the archive cannot back."""
    name = member.filename[:-4]
    with zf.open(member) as f:
        try:
            version = np.lib.format.read_magic(f)
            header = (
                np.lib.format.read_array_header_1_0(f)
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0(f)
            )
        except ValueError as err:
            raise FileFormatError(f"{str(path)!r}: array {name!r} is corrupt ({err})") from err
        offset = f.tell()
    shape, _, dtype = header
    if dtype.hasobject:
        raise FileFormatError(
            f"{str(path)!r}: array {name!r} holds Python objects (pickled data), which "
            f"Result.load never unpickles; it is not a file written by Result.save"
        )
    claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
    stored = member.file_size - offset
    if claimed != stored:
        raise FileFormatError(
            f"{str(path)!r}: array {name!r} claims shape {shape} ({claimed} bytes) but the "
            f"archive holds {stored} bytes for it; the file is corrupt or forged"
        )
    return claimed


def load_arrays(
    path: Path, arrays: tuple[str, ...], max_bytes: int = MAX_BYTES, optional: tuple[str, ...] = ()
) -> tuple[dict[str, np.ndarray], JsonDict]:
    """The series and the ``meta`` dict of a ``.npz`` written by :func:`write_npz`.

    ``optional`` series are read when the file has them (older files may not)."""
    _refuse_non_zip(path)
    try:
        with zipfile.ZipFile(path) as zf:
            members = {m.filename: m for m in zf.infolist()}
            missing = [n for n in arrays if f"{n}.npy" not in members]
            if missing:
                raise FileFormatError(
                    f"{str(path)!r} is not a taskspace Result file: missing {missing[0]!r}"
                    + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                )
            present = [n for n in optional if f"{n}.npy" in members]
            arrays = (*arrays, *present)
            wanted = [*arrays, *(["meta"] if "meta.npy" in members else [])]
            total = sum(_member_bytes(zf, members[f"{n}.npy"], path) for n in wanted)
            if total > max_bytes:
                raise FileFormatError(
                    f"{str(path)!r} would need {total / 2**30:.3g} GiB of memory, more than "
                    f"max_bytes = {max_bytes / 2**30:.3g} GiB; pass a larger max_bytes to "
                    f"Result.load if the file is genuine"
                )
        with np.load(path, allow_pickle=False) as f:
            data = {name: f[name] for name in arrays}
            meta_text = str(f["meta"]) if "meta" in f.files else "{}"
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, OSError) as err:
        raise FileFormatError(
            f"{str(path)!r} is damaged or not a Result file ({type(err).__name__}: {err})"
        ) from err
    return data, _parse_meta(meta_text, path)


def _parse_meta(text: str, path: Path) -> JsonDict:
    try:
        meta = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as err:
        raise FileFormatError(
            f"{str(path)!r}: its 'meta' entry is not valid JSON ({err}); the series can still "
            f"be read with numpy.load"
        ) from err
    if not isinstance(meta, dict):
        raise FileFormatError(
            f"{str(path)!r}: its 'meta' entry must be a JSON object, got {type(meta).__name__}"
        )
    return meta


def to_pandas(result: Result, arrays: tuple[str, ...]) -> pd.DataFrame:
    """A :class:`pandas.DataFrame` indexed by ``t [s]`` with the CSV's labelled columns."""
    try:
        import pandas as pd
    except ImportError as err:  # pragma: no cover - pandas is in the test extra
        raise ImportError("Result.to_pandas needs pandas: pip install 'taskspace[pandas]'") from err
    cols = columns(result, arrays)
    index_name = next(iter(cols))
    t = cols.pop(index_name)
    frame = pd.DataFrame(cols, index=pd.Index(t, name=index_name))
    frame.attrs["meta"] = dict(result.meta)
    return frame


__all__ = ["MAX_BYTES", "arm_labels", "column_labels", "load_arrays", "to_pandas", "write_csv"]
