"""Keep the command's writes under ``--out``: matplotlib's config and cache folder, and the
text options that name files.

Matplotlib writes a font cache (and looks for a config) in ``~/.cache/matplotlib`` and
``~/.config/matplotlib`` unless ``MPLCONFIGDIR`` names another folder. Before any
matplotlib import the command points ``MPLCONFIGDIR`` at a per-user folder under the
system's temporary directory (reused, so the font cache is built once), unless the user
has set it.
"""

from __future__ import annotations

import argparse
import os
import stat
import sys
import tempfile


def isolate_matplotlib() -> None:
    """Set ``MPLCONFIGDIR`` to a private temporary folder unless it is set already."""
    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:
        return
    os.environ["MPLCONFIGDIR"] = _private_folder()


def _private_folder() -> str:
    """``<tmp>/taskspace-matplotlib-<uid>`` (0700, owned by us), else a fresh mkdtemp."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    folder = os.path.join(tempfile.gettempdir(), f"taskspace-matplotlib-{uid}")
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return tempfile.mkdtemp(prefix="taskspace-matplotlib-")
    info = os.lstat(folder)
    ours = stat.S_ISDIR(info.st_mode) and info.st_uid == uid and not info.st_mode & 0o077
    return folder if ours else tempfile.mkdtemp(prefix="taskspace-matplotlib-")


def string_problem(args: argparse.Namespace) -> str | None:
    """The first text option that cannot name a file: empty ``--out``, a NUL character, or
    bytes that are not UTF-8 (a lone surrogate from the command line)."""
    for key, value in sorted(vars(args).items()):
        values = value if isinstance(value, list) else [value]
        option = "--" + key.replace("_", "-")
        for text in values:
            if not isinstance(text, str):
                continue
            if key == "out" and not text.strip():
                return (
                    f"--out {text!r} is empty; give the folder for the outputs, e.g. --out results"
                )
            if "\x00" in text:
                return f"{option} {text!r} contains a NUL character, which no file name can hold"
            try:
                text.encode("utf-8")
            except UnicodeEncodeError:
                shown = text.encode("utf-8", "backslashreplace").decode("ascii", "replace")
                return (
                    f"{option} {shown!r} holds bytes that are not UTF-8 text; use UTF-8 "
                    "names (the outputs' metadata are UTF-8)"
                )
    return None
