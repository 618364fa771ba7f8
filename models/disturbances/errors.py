"""Error type of the disturbance models."""

from __future__ import annotations

__all__ = ["DisturbanceError"]


class DisturbanceError(ValueError):
    """Invalid disturbance-model input; the message names the offending field and value."""
