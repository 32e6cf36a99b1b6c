"""Wording of messages people read: a count with its noun in the right number."""

from __future__ import annotations

__all__ = ["counted"]


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """`1 frame`, `0 frames`, `3 frame sets`; `plural` for a noun not made plural by an s."""
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"
