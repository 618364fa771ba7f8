"""Errors and warnings of the NASTRAN reader, writer and f06 importer."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["F06Error", "NastranError", "NastranWarning", "Source"]


@dataclass(frozen=True)
class Source:
    """Where a line came from: file (or ``"<string>"``) and 1-based line number."""

    file: str
    line: int

    def __str__(self) -> str:
        return (
            f"{Path(self.file).name}:{self.line}"
            if self.file != "<string>"
            else f"line {self.line}"
        )


class NastranError(ValueError):
    """Invalid or unsupported NASTRAN input; the message names the card, field and line."""

    def __init__(self, message: str, source: Source | None = None) -> None:
        self.source = source
        super().__init__(f"{source}: {message}" if source is not None else message)


class F06Error(NastranError):
    """An .f06 file that cannot be read as a normal-modes result."""


class NastranWarning(UserWarning):
    """Input skipped or approximated because it cannot change the structural model."""
