"""Small helpers for the messages the command lines print."""

from __future__ import annotations


def counted(count: int, noun: str, plural: str | None = None) -> str:
    """'1 model', '2 models' (`plural` for nouns that do not take an s)."""
    return f"{count} {noun if count == 1 else (plural or noun + 's')}"
