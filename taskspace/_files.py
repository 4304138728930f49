"""Writing outputs atomically and refusing a second writer of the same ``--out``.

Every file taskspace writes goes through :func:`atomic_write`: the bytes go to a
temporary file in the same folder, are flushed to disk (``fsync``) and only then
renamed over the target with :func:`os.replace`, which POSIX and Windows make atomic
within one file system. A run killed mid-write (``kill -9``), a full disk (``ENOSPC``)
or an exception in the writer therefore leaves the previous file at that path exactly
as it was; the partial temporary file is removed when Python still runs (it stays
behind, named ``.<name>.<random>.tmp``, only after a hard kill).

:func:`out_lock` takes an exclusive advisory lock (``fcntl.flock`` on the folder) for
the duration of a command, so that two commands writing into the same ``--out`` cannot
interleave their files: the second is refused at once with an
:class:`~taskspace.OutputError`.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

from .errors import OutputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()  # what open() would give a new file


def _describe(err: OSError, path: Path) -> str:
    if err.errno == errno.ENOSPC:
        why = "no space left on the device"
    elif err.errno == errno.EDQUOT:
        why = "disk quota exceeded"
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        why = "no permission to write there"
    else:
        why = err.strerror or type(err).__name__
    return (
        f"cannot write {str(path)!r}: {why}; the previous file at that path (if any) is "
        f"unchanged — free space or pick another location and run again"
    )


@contextmanager
def atomic_write(
    path: str | Path, mode: str = "wb", *, encoding: str | None = None, newline: str | None = None
) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success rename it over ``path``.

    Parameters
    ----------
    path :
        The file to (re)write.
    mode :
        ``"wb"`` (default) or ``"w"`` (text, with ``encoding``/``newline``).

    Raises
    ------
    OutputError
        When any write, the flush, ``fsync`` or the rename fails with an :class:`OSError`
        (disk full, permission, ...): the message says why and that the old file is intact.
        Other exceptions from the caller's block propagate unchanged; in every failure the
        temporary file is removed and ``path`` is untouched.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise OutputError(_describe(err, path)) from err
    try:
        try:
            mode_bits = path.stat().st_mode & 0o7777 if path.exists() else _FILE_MODE
            os.chmod(tmp, mode_bits)
            with os.fdopen(fd, mode, encoding=encoding, newline=newline) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except OSError as err:
            raise OutputError(_describe(err, path)) from err
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """``Path.write_text`` made atomic (:func:`atomic_write`)."""
    with atomic_write(path, "w", encoding=encoding, newline="") as f:
        f.write(text)
    return Path(path)


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig(path)`` made atomic; the format comes from ``path``'s suffix."""
    path = Path(path)
    fmt = kwargs.pop("format", None) or (path.suffix[1:] or None)
    with atomic_write(path) as f:
        fig.savefig(f, format=fmt, **kwargs)
    return path


@contextmanager
def out_lock(out: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on the folder ``out`` while the block runs.

    The lock is an advisory ``flock`` on the folder itself (no lock file is created); it
    is released when the block ends or the process dies, even by ``kill -9``. Where
    ``fcntl`` does not exist (Windows) no lock is taken.

    Raises
    ------
    OutputError
        If another process holds it: "another taskspace run is writing into …".
    """
    out = Path(out)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield out
        return
    try:
        fd = os.open(out, os.O_RDONLY)
    except OSError as err:
        raise OutputError(_describe(err, out)) from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            raise OutputError(
                f"another taskspace run is writing into --out {str(out)!r}; wait for it to "
                f"finish or pick another --out"
            ) from err
        yield out
    finally:
        os.close(fd)  # closing releases the flock


__all__ = ["atomic_write", "out_lock", "save_figure", "write_text"]
