"""What every ``tpf-sci`` command reads from its parsed arguments: the design and constants
vectors (``--design``) and the progress reporter (``--quiet``). Standard library only beside
the design vectors, so ``--help`` stays fast."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from tpf_sci.design.vector import ConstantsVector, DesignVector, load_design

__all__ = ["loaded_vectors", "reporter"]


def loaded_vectors(args: argparse.Namespace) -> tuple[DesignVector, ConstantsVector]:
    """The vectors of ``--design`` (the nominal ones without it), loaded once into
    ``args.vectors``."""
    if getattr(args, "vectors", None) is None:
        nominal = (DesignVector(), ConstantsVector())
        args.vectors = nominal if args.design is None else load_design(args.design)
    return args.vectors


def reporter(enabled: bool) -> Callable[[str], None] | None:
    """A progress callback printing ``... message`` on stderr, or None when ``enabled`` is
    false (``--quiet``)."""
    if not enabled:
        return None

    def say(message: str) -> None:
        print(f"... {message}", file=sys.stderr, flush=True)

    return say
