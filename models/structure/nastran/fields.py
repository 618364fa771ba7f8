"""NASTRAN field values: parsing (including the compact real notation) and fixed-width formatting.

A NASTRAN real must contain a decimal point or an exponent; the exponent letter may be omitted
when the exponent is signed (``7.4851-4`` is 7.4851e-4, ``1.+3`` is 1000). An integer has no
decimal point. We also read Python's ``1e-05`` (unambiguous), but never write it.
"""

from __future__ import annotations

import math
import numbers
import re

__all__ = ["format_field", "format_real", "is_integer", "parse_integer", "parse_real"]

_INT = re.compile(r"[+-]?\d+")
_REAL = re.compile(r"([+-]?(?:\d+\.\d*|\.\d+|\d+))(?:[EeDd]([+-]?\d+)|([+-]\d+))?")


def is_integer(text: str) -> bool:
    """True when ``text`` is a NASTRAN integer field (digits with an optional sign)."""
    return _INT.fullmatch(text) is not None


def parse_integer(text: str) -> int | None:
    """The integer in ``text``, or None if it is not an integer field."""
    return int(text) if _INT.fullmatch(text) else None


def parse_real(text: str) -> float | None:
    """The real in ``text`` (``1.5``, ``-.5``, ``1.5E-3``, ``1.5D-3``, ``1.5-3``), else None.

    Integers (no decimal point, no exponent) are not reals, as in NASTRAN.
    """
    m = _REAL.fullmatch(text)
    if m is None:
        return None
    mantissa, exp_letter, exp_compact = m.groups()
    if "." not in mantissa and exp_letter is None:
        return None
    exponent = exp_letter if exp_letter is not None else exp_compact
    return float(f"{mantissa}e{exponent}") if exponent else float(mantissa)


def _trim_mantissa(text: str) -> str:
    """Drop trailing zeros after the point and a leading zero before it ("0.50" -> ".5")."""
    if "." not in text:
        text += "."
    text = text.rstrip("0")
    if text.startswith("0.") and len(text) > 2:
        text = text[1:]
    elif text.startswith("-0.") and len(text) > 3:
        text = "-" + text[2:]
    return text


def _positional(value: float, width: int) -> str | None:
    for decimals in range(width, -1, -1):
        text = _trim_mantissa(f"{value:.{decimals}f}")
        if len(text) <= width:
            return text
    return None


def _exponential(value: float, width: int) -> str | None:
    for digits in range(width, -1, -1):
        mantissa, exponent = f"{value:.{digits}e}".split("e")
        text = f"{_trim_mantissa(mantissa)}{int(exponent):+d}"
        if len(text) <= width:
            return text
    return None


def format_real(value: float, width: int) -> str:
    """The most accurate NASTRAN real of at most ``width`` characters for ``value``.

    Tries plain decimal and compact-exponent forms and keeps the one closest to ``value``
    (the shorter on a tie). Raises ValueError for non-finite values.
    """
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite real {value!r} to a NASTRAN field")
    if value == 0.0:
        return "0."
    candidates = [c for c in (_positional(value, width), _exponential(value, width)) if c]
    if not candidates:
        raise ValueError(f"real {value!r} does not fit in {width} characters")
    return min(candidates, key=lambda c: (abs(parse_real(c) - value), len(c)))


def format_field(value: int | float | str | None, width: int) -> str:
    """One field of ``width`` characters, left-justified; None is a blank field."""
    if value is None:
        text = ""
    elif isinstance(value, bool):
        raise ValueError(f"cannot write the boolean {value!r} to a NASTRAN field")
    elif isinstance(value, numbers.Integral):
        text = str(int(value))
    elif isinstance(value, numbers.Real):
        text = format_real(float(value), width)
    else:
        text = str(value)
    if len(text) > width:
        raise ValueError(f"field {text!r} is longer than {width} characters")
    return text.ljust(width)
