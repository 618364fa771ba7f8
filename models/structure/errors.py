"""The one exception type of the finite-element package."""

from __future__ import annotations

__all__ = ["FEError"]


class FEError(ValueError):
    """Invalid finite-element input or an ill-posed model (names the offending item)."""
