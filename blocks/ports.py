"""Ports: named, ordered groups of signals with units, and how two ports connect."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = ["Port", "PortError", "match_signals"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class PortError(ValueError):
    """A port is malformed or two ports do not fit; the message names the ports."""


@dataclass(frozen=True)
class Port:
    """A named port carrying an ordered tuple of signals.

    Parameters
    ----------
    name : str
        Port name, an identifier (``"u"``, ``"rwa"``, ``"combiner"``).
    labels : sequence of str
        Signal labels in order, e.g. ``("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")``; unique.
    units : str or sequence of str
        Unit of each signal (SI, e.g. ``"N"``, ``"N*m"``, ``"m"``, ``"rad"``); a single string
        applies to every signal. ``"1"`` means dimensionless.

    Examples
    --------
    >>> Port("u", ("Fx", "Tz"), ("N", "N*m")).size
    2
    """

    name: str
    labels: tuple[str, ...]
    units: tuple[str, ...] | str = "1"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise PortError(f"port name must be an identifier, got {self.name!r}")
        labels = (self.labels,) if isinstance(self.labels, str) else tuple(self.labels)
        if not labels:
            raise PortError(f"port {self.name!r} has no signals")
        if any(not isinstance(lab, str) or not lab for lab in labels):
            raise PortError(f"port {self.name!r}: labels must be non-empty strings, got {labels}")
        if len(set(labels)) != len(labels):
            raise PortError(f"port {self.name!r}: duplicate labels in {labels}")
        units = self.units
        units = (units,) * len(labels) if isinstance(units, str) else tuple(units)
        if len(units) != len(labels):
            raise PortError(f"port {self.name!r}: {len(units)} units for {len(labels)} signals")
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "units", units)

    @property
    def size(self) -> int:
        """Number of signals."""
        return len(self.labels)

    def index(self, label: str) -> int:
        """Position of a signal label in the port."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise PortError(
                f"port {self.name!r} has no signal {label!r}; it has {self.labels}"
            ) from None

    def renamed(self, name: str) -> Port:
        """The same signals under another port name."""
        return Port(name, self.labels, self.units)


def match_signals(
    src: Port,
    dst: Port,
    src_ref: str,
    dst_ref: str,
    mapping: Mapping[str, str] | Sequence[tuple[str, str]] | None = None,
) -> tuple[tuple[int, int], ...]:
    """Pairs ``(i_src, j_dst)`` of signal indices connecting two ports.

    Without ``mapping`` the ports must carry the same labels in the same order with the same
    units. With ``mapping`` (``{src_label: dst_label}`` or pairs) only the listed signals
    connect; units must agree pairwise.

    Raises
    ------
    PortError
        Naming both ports (``src_ref``, ``dst_ref``) and the mismatch.
    """
    where = f"cannot connect {src_ref} -> {dst_ref}"
    if mapping is None:
        if src.labels != dst.labels:
            raise PortError(
                f"{where}: signals differ ({src.labels} vs {dst.labels}); "
                "give a mapping to connect a subset"
            )
        pairs = [(i, i) for i in range(src.size)]
    else:
        items = mapping.items() if isinstance(mapping, Mapping) else mapping
        pairs = []
        for s, d in items:
            try:
                pairs.append((src.index(s), dst.index(d)))
            except PortError as exc:
                raise PortError(f"{where}: {exc}") from None
        if not pairs:
            raise PortError(f"{where}: empty mapping")
        targets = [j for _, j in pairs]
        if len(set(targets)) != len(targets):
            raise PortError(f"{where}: a destination signal is mapped twice")
    for i, j in pairs:
        if src.units[i] != dst.units[j]:
            raise PortError(
                f"{where}: unit of {src.labels[i]!r} is {src.units[i]!r} but "
                f"{dst.labels[j]!r} expects {dst.units[j]!r}"
            )
    return tuple(pairs)
