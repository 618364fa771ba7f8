"""Split a NASTRAN input file into executive control, case control and raw bulk-data cards.

Bulk data may be in small-field (8-column), large-field (``NAME*``, 16-column) or free-field
(comma-separated) format, mixed freely line by line. A line whose first field is blank or starts
with ``+`` (small) or ``*`` (large) continues the card above it. ``$`` starts a comment; blank
lines are ignored (as NASTRAN does); tabs are expanded to 8-column stops. ``INCLUDE 'file'`` is
expanded in place in any section, the path relative to the including file's folder.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from models.structure.nastran.errors import NastranError, NastranWarning, Source

__all__ = ["RawCard", "Sections", "read_lines", "split_sections", "tokenize_bulk"]

_NAME = re.compile(r"[A-Z][A-Z0-9]*")
_INCLUDE = re.compile(r"\s*INCLUDE(?=[\s']|$)", re.IGNORECASE)
_MAX_INCLUDE_DEPTH = 20


@dataclass(frozen=True)
class RawCard:
    """One bulk-data entry as text fields.

    ``fields[i]`` is data field ``i % 8 + 2`` of logical line ``i // 8`` (0: the parent line),
    stripped and upper-cased ('' when blank); ``sources[i]`` is the physical line it came from.
    """

    name: str
    fields: tuple[str, ...]
    sources: tuple[Source, ...]
    source: Source


@dataclass(frozen=True)
class Sections:
    """An input file split at CEND and BEGIN BULK; each item is (source, text)."""

    executive: tuple[tuple[Source, str], ...]
    case_control: tuple[tuple[Source, str], ...]
    bulk: tuple[tuple[Source, str], ...]


def _include_target(first: str, rest: Iterator[tuple[Source, str]], source: Source) -> str:
    """File name of an INCLUDE statement; a quoted name may continue on the following lines."""
    text = _INCLUDE.sub("", first, count=1).strip()
    if not text.startswith("'"):
        if not text:
            raise NastranError("INCLUDE without a file name", source)
        return text.split()[0]
    while text.count("'") < 2:
        nxt = next(rest, None)
        if nxt is None:
            raise NastranError("INCLUDE file name has no closing quote", source)
        text += nxt[1].strip()
    return text[1 : text.index("'", 1)]


def read_lines(
    text: str, file: str = "<string>", base: Path | None = None, _depth: int = 0
) -> list[tuple[Source, str]]:
    """Lines of ``text`` with INCLUDE statements replaced by the included files' lines."""
    out: list[tuple[Source, str]] = []
    numbered = ((Source(file, i + 1), line) for i, line in enumerate(text.splitlines()))
    for source, line in numbered:
        if not _INCLUDE.match(line.split("$", 1)[0]):
            out.append((source, line))
            continue
        target = Path(_include_target(line, numbered, source))
        path = target if target.is_absolute() else (base or Path.cwd()) / target
        if _depth >= _MAX_INCLUDE_DEPTH:
            raise NastranError(
                f"INCLUDE nested deeper than {_MAX_INCLUDE_DEPTH} (a cycle?)", source
            )
        try:
            included = path.read_text(errors="replace")
        except OSError as exc:
            raise NastranError(f"cannot read INCLUDE file {str(path)!r}: {exc}", source) from None
        out.extend(read_lines(included, str(path), path.parent, _depth + 1))
    return out


def _keyword(line: str) -> str:
    return " ".join(line.split("$", 1)[0].upper().split())


def split_sections(lines: list[tuple[Source, str]]) -> Sections:
    """Split at CEND and BEGIN BULK; a file without BEGIN BULK is all bulk data."""
    keys = [_keyword(text) for _, text in lines]
    bulk_at = next((i for i, k in enumerate(keys) if k.startswith("BEGIN BULK")), None)
    begin = next((i for i, k in enumerate(keys) if k.startswith("BEGIN ")), None)
    if begin is not None and begin != bulk_at:
        raise NastranError(
            f"unsupported section {keys[begin]!r} (only BEGIN BULK)", lines[begin][0]
        )
    cend = next((i for i, k in enumerate(keys[:bulk_at]) if k == "CEND"), None)
    if bulk_at is None:
        if cend is not None:
            raise NastranError(
                "CEND but no BEGIN BULK: the bulk data section is missing", lines[cend][0]
            )
        return Sections((), (), tuple(lines))
    executive = tuple(lines[:cend]) if cend is not None else ()
    case = tuple(lines[(cend + 1 if cend is not None else 0) : bulk_at])
    return Sections(executive, case, tuple(lines[bulk_at + 1 :]))


@dataclass
class _Line:
    """One physical bulk line cut into fields."""

    source: Source
    first: str
    data: list[str]
    marker: str
    large: bool


def _cut_fixed(source: Source, line: str) -> _Line:
    if len(line) > 80 and line[80:].strip():
        warnings.warn(
            f"{source}: text beyond column 80 ignored: {line[80:].strip()!r}",
            NastranWarning,
            stacklevel=4,
        )
    line = line[:80].ljust(80)
    first = line[:8].strip().upper()
    large = first.endswith("*") or first.startswith("*")
    width = 16 if large else 8
    data = [line[8 + k * width : 8 + (k + 1) * width] for k in range(64 // width)]
    return _Line(source, first, data, line[72:80].strip().upper(), large)


def _cut_free(source: Source, line: str) -> _Line:
    tokens = [t.strip() for t in line.split(",")]
    first = tokens[0].upper()
    large = first.endswith("*") or first.startswith("*")
    n_data = 4 if large else 8
    if len(tokens) > n_data + 2:
        raise NastranError(
            f"free-field line has {len(tokens)} fields, at most {n_data + 2} "
            f"(name, {n_data} data fields, continuation); continue on a new line",
            source,
        )
    data = tokens[1 : n_data + 1]
    marker = tokens[n_data + 1].upper() if len(tokens) > n_data + 1 else ""
    return _Line(source, first, data + [""] * (n_data - len(data)), marker, large)


def _physical_lines(bulk: tuple[tuple[Source, str], ...]) -> Iterator[_Line]:
    for source, raw in bulk:
        line = raw.split("$", 1)[0].rstrip("\r\n")
        if "\t" in line:
            line = line.expandtabs(8)
        if not line.strip():
            continue
        if line.strip().upper().startswith("ENDDATA"):
            return
        yield _cut_free(source, line) if "," in line else _cut_fixed(source, line)


def _is_continuation(first: str) -> bool:
    return first == "" or first.startswith(("+", "*"))


def _markers_match(parent: str, child: str) -> bool:
    """Markers match unless both carry a label (beyond a bare + or *) and the labels differ."""
    p, c = parent.lstrip("+*"), child.lstrip("+*")
    return not p or not c or p == c


class _Builder:
    """Accumulates the physical lines of one card."""

    def __init__(self, line: _Line) -> None:
        name = line.first.rstrip("*")
        if not _NAME.fullmatch(name):
            raise NastranError(f"bad card name {line.first!r}", line.source)
        self.name, self.source = name, line.source
        self.fields: list[str] = []
        self.sources: list[Source] = []
        self.half = False
        self.marker = ""
        self.marker_source = line.source
        self.add(line)

    def add(self, line: _Line) -> None:
        if self.half and not line.large:
            self._extend([""] * 4, line.source)
            self.half = False
        self._extend([d.strip().upper() for d in line.data], line.source)
        if line.large:
            self.half = not self.half
        self.marker, self.marker_source = line.marker, line.source

    def _extend(self, data: list[str], source: Source) -> None:
        self.fields.extend(data)
        self.sources.extend([source] * len(data))

    def card(self) -> RawCard:
        fields, sources = list(self.fields), list(self.sources)
        while fields and not fields[-1]:
            fields.pop()
            sources.pop()
        return RawCard(self.name, tuple(fields), tuple(sources), self.source)


def tokenize_bulk(bulk: tuple[tuple[Source, str], ...]) -> list[RawCard]:
    """Raw cards of the bulk-data section, in file order, continuations joined."""
    cards: list[RawCard] = []
    current: _Builder | None = None
    for line in _physical_lines(bulk):
        if _is_continuation(line.first):
            if current is None:
                raise NastranError("continuation line without a parent card", line.source)
            if not _markers_match(current.marker, line.first):
                raise NastranError(
                    f"continuation marker {line.first!r} does not match {current.marker!r} "
                    f"in field 10 of the {current.name} card above",
                    line.source,
                )
            current.add(line)
            continue
        if current is not None:
            _close(current, line.source)
            cards.append(current.card())
        current = _Builder(line)
    if current is not None:
        _close(current, None)
        cards.append(current.card())
    return cards


def _close(card: _Builder, next_source: Source | None) -> None:
    """A continuation marker in field 10 promises a continuation line: check it came."""
    if card.marker:
        where = f"line {next_source.line} starts a new card" if next_source else "the deck ends"
        raise NastranError(
            f"{card.name}: field 10 has continuation marker {card.marker!r} but {where} "
            "(missing continuation line)",
            card.marker_source,
        )
