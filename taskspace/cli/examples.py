"""``taskspace examples``: the robots ``--example`` accepts."""

from __future__ import annotations

import argparse

from ._common import Subparsers


def add_parser(subparsers: Subparsers) -> argparse.ArgumentParser:
    """Add ``taskspace examples`` to ``subparsers``; return its parser."""
    p = subparsers.add_parser(
        "examples",
        help="list the example robots usable with --example",
        description="List the robots of example-robot-data that --example accepts.",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Print one line per example robot. Exit code 0."""
    from ..description.examples import EXAMPLES

    for name in sorted(EXAMPLES):
        print(f"{name:28s} {EXAMPLES[name].description} (ee {EXAMPLES[name].ee_label})")
    return 0
