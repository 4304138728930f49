"""Checks on the mesh paths of a URDF: warnings only, nothing is opened or fetched.

The kinematics and dynamics do not need the meshes, so a suspicious path is a
:class:`~taskspace.errors.UrdfWarning`, not an error.
"""

from __future__ import annotations

import os
import posixpath
import re
from collections.abc import Sequence
from pathlib import Path

from ._problems import Problems, names
from .text import parse

_URI_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*://")


def check_mesh_paths(text: str, package_dirs: Sequence[str], source: str) -> None:
    """Warn (UrdfWarning) about mesh paths that escape their package or do not exist.

    Only the paths are examined (nothing is opened, nothing is fetched).

    Parameters
    ----------
    text :
        The URDF document.
    package_dirs :
        Folders searched for ``package://<pkg>/<path>`` as ``<dir>/<pkg>/<path>`` (or
        ``<dir>/<path>`` when ``<dir>`` is the package folder itself), followed by the
        entries of ``ROS_PACKAGE_PATH``, as Pinocchio does.
    source :
        Path of the URDF file, or a label for text. Relative mesh paths are resolved
        against the file's folder and must stay inside its package (the nearest folder
        above it holding a ``package.xml``, else the folder above the file's); for text
        that is not a file they cannot be resolved and are not checked.
    """
    urdf = parse(text, source)
    base = Path(source).resolve().parent if os.path.isfile(source) else None
    ros = [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs = [str(d) for d in package_dirs] + ros
    problems, seen = Problems(source), set()
    for link in urdf.links:
        for mesh in [
            *link.iterfind("visual/geometry/mesh"),
            *link.iterfind("collision/geometry/mesh"),
        ]:
            filename = mesh.get("filename", "")
            if filename in seen:
                continue
            seen.add(filename)
            issue = _mesh_issue(filename, dirs, base)
            if issue:
                problems.warnings.append(f"link {link.get('name')!r}: mesh {filename!r} {issue}")
    problems.finish()


def _mesh_issue(filename: str, dirs: list[str], base: Path | None) -> str | None:
    """Why a mesh path is suspicious, or None."""
    if not filename:
        return "has an empty filename"
    if filename.startswith("package://"):
        return _package_issue(filename[len("package://") :], dirs)
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    elif _URI_SCHEME.match(filename):
        return (
            "uses a URI scheme taskspace does not resolve (only package://, file:// and file "
            "paths); it is never fetched"
        )
    path = Path(filename)
    if not path.is_absolute():
        if base is None:
            return None
        root = _package_root(base)
        path = Path(os.path.normpath(base / path))
        if not path.is_relative_to(root):
            return f"escapes its package {str(root)!r}; keep meshes inside the package"
    return None if path.is_file() else f"does not exist ({str(path)!r})"


def _package_issue(rest: str, dirs: list[str]) -> str | None:
    """Why ``package://<rest>`` is suspicious, or None."""
    package = rest.split("/", 1)[0]  # "" for package:///path (relative to the dirs)
    inner = posixpath.normpath(rest.lstrip("/")) if rest.strip("/") else ""
    crossed = bool(package) and inner.split("/", 1)[0] != package
    if not inner or inner.startswith("..") or crossed or inner == package:
        return (
            f"escapes its package {package!r}: a package:// path must name a file inside "
            "the package folder (no '..')"
        )
    if not dirs:
        return f"cannot be resolved: pass package_dirs=[folder containing {package!r}]"
    in_package = inner.split("/", 1)[-1]
    for d in map(Path, dirs):
        if (d / inner).is_file() or (d.name == package and (d / in_package).is_file()):
            return None
    return f"does not exist: no {inner} under the package dirs {names(dirs, 4)}"


def _package_root(folder: Path) -> Path:
    """Nearest folder at or above ``folder`` holding package.xml, else its parent."""
    for candidate in [folder, *list(folder.parents)[:4]]:
        if (candidate / "package.xml").is_file():
            return candidate
    return folder.parent
