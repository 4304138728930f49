"""``--config study.toml``: a command's options read from a TOML file.

The keys are the long option names, with dashes or underscores (``duration = 2.0``,
``link-errors = 0.001``, ``mapping = "dls"``, ``two-link = true``), at the top level of the
file or in a table named after the command (``[simulate]``, ``[compare]``, ``[sweep]``;
the table wins). Options given on the command line override the file; an arm source
given on the command line (``--urdf``/``--example``/``--two-link``) replaces the file's.
A relative ``urdf`` path is taken relative to the file's folder. Every value is checked
against its option (number, integer, choice, list, flag) before anything runs: an unknown
key or a wrong type is a usage error naming the key.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .._typing import JsonDict
from ._common import UsageError

CONFIG_COMMANDS = ("simulate", "compare", "sweep")
"""The subcommands that take ``--config``."""


def _load_toml(path: Path) -> JsonDict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as err:
        raise UsageError(f"--config {str(path)!r}: no such file") from err
    except OSError as err:
        raise UsageError(f"--config {str(path)!r}: cannot read it ({err.strerror or err})") from err
    except tomllib.TOMLDecodeError as err:
        raise UsageError(f"--config {str(path)!r} is not valid TOML: {err}") from err
    except UnicodeDecodeError as err:
        raise UsageError(f"--config {str(path)!r} is not UTF-8 text") from err


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """``key -> action`` for every long option name (and alias) and destination."""
    out: dict[str, argparse.Action] = {}
    for a in parser._actions:
        if not a.option_strings or a.dest in ("help", "config", "version"):
            continue
        out[a.dest] = a
        for opt in a.option_strings:
            if opt.startswith("--"):
                out[opt[2:].replace("-", "_")] = a
    return out


def _check_one(key: str, action: argparse.Action, value: object, path: Path) -> object:
    where = f"--config {path.name}: {key}"
    if action.nargs == "?" and isinstance(value, bool) and action.choices is not None:
        allowed = list(action.choices)  # --motors on|off: true is the bare flag, false "off"
        value = action.const if value else ("off" if "off" in allowed else action.default)
    if action.nargs == 0:  # a flag
        if not isinstance(value, bool):
            raise UsageError(f"{where} must be true or false, got {value!r}")
        return value if action.const is True or action.const is None else (not value)
    if isinstance(value, (dict, bool)) or value is None:
        raise UsageError(f"{where} must be a value of {action.option_strings[-1]}, got {value!r}")
    kind = action.type
    if kind in (float, int) and not isinstance(value, (int, float)):
        raise UsageError(f"{where} must be a number, got {value!r}")
    if kind is int and not isinstance(value, int):
        raise UsageError(f"{where} must be an integer, got {value!r}")
    if kind is float and isinstance(value, (int, float)):  # checked to be a number above
        value = float(value)
    elif callable(kind) and isinstance(value, str):
        try:
            value = kind(value)
        except (TypeError, ValueError, argparse.ArgumentTypeError) as err:
            raise UsageError(f"{where}: {err}") from err
    if action.choices is not None and value not in action.choices:
        choices = ", ".join(map(str, action.choices))
        raise UsageError(f"{where} must be one of {choices}, got {value!r}")
    return value


def _check(key: str, action: argparse.Action, value: object, path: Path) -> object:
    if action.nargs in ("+", "*") or (isinstance(action.nargs, int) and action.nargs > 1):
        items = value if isinstance(value, list) else [value]
        if action.nargs == "+" and not items:
            raise UsageError(f"--config {path.name}: {key} needs at least one value")
        return [_check_one(key, action, v, path) for v in items]
    if isinstance(value, list):
        raise UsageError(f"--config {path.name}: {key} takes one value, got a list")
    return _check_one(key, action, value, path)


def config_defaults(
    parser: argparse.ArgumentParser, command: str, path_text: str, given: set[str]
) -> dict[str, object]:
    """The checked option values of the file (``dest -> value``), minus those in ``given``."""
    path = Path(path_text).expanduser()
    data = _load_toml(path)
    values = {k: v for k, v in data.items() if not isinstance(v, dict)}
    table = data.get(command)
    if isinstance(table, dict):
        values.update(table)
    unknown_tables = [k for k, v in data.items() if isinstance(v, dict) and k != command]
    options = _options(parser)
    out: dict[str, object] = {}
    for key, value in values.items():
        dest = key.replace("-", "_")
        if dest not in options:
            hint = (
                f" (tables for other commands are ignored: {unknown_tables})"
                if unknown_tables
                else ""
            )
            raise UsageError(
                f"--config {path.name}: unknown key {key!r} for `taskspace {command}`; "
                f"keys are its long options, e.g. {', '.join(sorted(options)[:6])}, …{hint}"
            )
        out[options[dest].dest] = _check(key, options[dest], value, path)
    urdf = out.get("urdf")
    if isinstance(urdf, str) and not Path(urdf).is_absolute():
        out["urdf"] = str(path.parent / urdf)
    for group in parser._mutually_exclusive_groups:  # the command line's arm source wins
        dests = {a.dest for a in group._group_actions}
        if dests & given:
            for d in dests - given:
                out.pop(d, None)
    return {k: v for k, v in out.items() if k not in given}


def given_on_command_line(parser: argparse.ArgumentParser, argv: Sequence[str]) -> set[str]:
    """The options written in ``argv`` (``--kp 3`` or ``--kp=3``), as destinations."""
    words = {w.split("=", 1)[0] for w in argv if w.startswith("-")}
    return {
        action.dest
        for action in _options(parser).values()
        if any(opt in words for opt in action.option_strings)
    }


__all__ = ["CONFIG_COMMANDS", "config_defaults", "given_on_command_line"]
