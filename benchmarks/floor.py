"""The C++ floor (being written)."""

from __future__ import annotations


class Floor:
    def run(self, case: object, duration: float) -> dict:
        raise NotImplementedError


def build() -> Floor | str:
    return "skipped: not written yet"
