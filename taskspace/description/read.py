"""Reading a URDF: a file path or the XML text itself, safely, into a string.

A string starting with ``<`` (after whitespace and a byte-order mark) is URDF text; any
other string or :class:`~pathlib.Path` is a file path, which must name a regular file of
at most :data:`~taskspace.description.checks.MAX_URDF_BYTES` holding UTF-8 text, or
UTF-16 text with a byte-order mark. Everything else is a
:class:`~taskspace.errors.UrdfError` saying what was found.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import UrdfError
from .checks import MAX_URDF_BYTES

_MAX_PATH = 4096  # longer strings are not file paths (PATH_MAX on Linux)
_BOMS = (
    (b"\xef\xbb\xbf", "utf-8-sig"),
    (b"\xff\xfe", "utf-16"),
    (b"\xfe\xff", "utf-16"),
)


def read_urdf_text(path_or_text: str | Path) -> tuple[str, str]:
    """Return (text, source name) from a path or from URDF text itself.

    A string whose first character other than whitespace and a byte-order mark is ``<``
    is URDF text; any other string is a file path.

    Raises
    ------
    UrdfError
        A value that is neither; a path that does not exist, is a folder, a FIFO or
        another non-regular file, loops through symbolic links, is too long, or names a
        file that is too large or not text (UTF-8, or UTF-16 with a byte-order mark).
    """
    if isinstance(path_or_text, str):
        text = path_or_text.lstrip("\ufeff")
        if text.lstrip().startswith("<"):  # an XML declaration must come first: drop the rest
            return (text.lstrip() if text.lstrip().startswith("<?xml") else text), "<URDF string>"
        if len(path_or_text) > _MAX_PATH or "\n" in path_or_text:
            raise UrdfError(
                f"expected a URDF file path or URDF text, got a {len(path_or_text)}-character "
                f"string starting {excerpt(path_or_text)}: URDF text starts with '<' and a "
                "path holds no newline and is at most 4096 characters"
            )
    elif not isinstance(path_or_text, Path):
        raise UrdfError(
            f"expected a URDF file path or URDF text, got {type(path_or_text).__name__}"
        )
    path = Path(path_or_text)
    _check_regular_file(path)
    return _decode(path.read_bytes(), path), str(path)


def excerpt(text: str, size: int = 40) -> str:
    """``repr`` of the first ``size`` characters of ``text``, with ``...`` if cut."""
    return repr(text[:size]) + ("..." if len(text) > size else "")


def _check_regular_file(path: Path) -> None:
    """The path names an existing regular file of at most MAX_URDF_BYTES (UrdfError)."""
    shown = excerpt(str(path), 200)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise UrdfError(
            f"URDF file {shown} does not exist (text not starting with '<' is read as a "
            "file path); check the path, or pass the URDF XML itself"
        ) from None
    except (OSError, RuntimeError, ValueError, UnicodeError) as err:  # ELOOP, ENAMETOOLONG...
        raise UrdfError(f"URDF path {shown} cannot be read: {_os_reason(err)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise UrdfError(f"URDF path {shown} is a directory; pass the .urdf file inside it")
    if not stat.S_ISREG(info.st_mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "not a regular file"
        raise UrdfError(
            f"URDF path {shown} is {kind}; taskspace reads URDFs from regular files only "
            "(read the stream yourself and pass the text)"
        )
    if info.st_size > MAX_URDF_BYTES:
        raise UrdfError(
            f"{path}: {info.st_size / 1e6:.1f} MB is larger than the "
            f"{MAX_URDF_BYTES / 1e6:.0f} MB limit for a URDF; is this the right file?"
        )


def _os_reason(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return err.strerror.lower()
    return str(err) or type(err).__name__


def _decode(raw: bytes, path: Path) -> str:
    """UTF-8 (optionally with a BOM) or UTF-16 with a BOM; anything else is refused."""
    for bom, codec in _BOMS:
        if raw.startswith(bom):
            try:
                return raw.decode(codec)
            except UnicodeDecodeError as err:
                raise UrdfError(f"{path}: not valid {codec.upper()} text ({err})") from None
    if raw[:2] in (b"<\x00", b"\x00<"):
        raise UrdfError(
            f"{path}: UTF-16 text without a byte-order mark; save it as UTF-8 (or UTF-16 "
            "with a BOM)"
        )
    if b"\x00" in raw[:8192]:
        raise UrdfError(f"{path}: binary data, not a URDF (XML text) file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UrdfError(
            f"{path}: not UTF-8 text ({err}); a URDF must be an XML text file"
        ) from None


def default_package_dirs(source: str) -> list[str]:
    """The folder of a URDF file and three above it (for ``package://`` paths); none for text."""
    if not os.path.isfile(source):
        return []
    folder = Path(source).resolve().parent
    return [str(d) for d in [folder, *list(folder.parents)[:3]]]


__all__ = ["default_package_dirs", "excerpt", "read_urdf_text"]
