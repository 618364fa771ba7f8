"""Argument parser of ``modulus-study`` and the throughput line of the study commands.

Standard library only: ``tpf-sci --help`` and usage errors must not load the numerical stack.
``modulus-study`` checks all its arguments, then imports and runs
`tpf_sci.studies.trades.modulus_points.modulus_main`; `with_throughput` wraps a command (``sweep``,
``uncertainty``, ``modulus-study``) so that it prints its throughput on stderr at the end (points
per second, wall and CPU time of this process).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from pathlib import Path
from typing import Any

from tpf_sci.design.vector import DesignError
from tpf_sci.model.variants import DEFAULT_VARIANT, components_of

__all__ = [
    "MODULUS_POINTS",
    "MODULUS_RANGE",
    "add_modulus_parser",
    "check_modulus_args",
    "throughput",
    "with_throughput",
]


@contextmanager
def throughput(n_points: int, name: str, stream: Any = None) -> Iterator[None]:
    """Print ``name: N points in W s wall (C s CPU of this process), R points/s`` on ``stream``
    (default stderr) when the block finishes without an error."""
    wall, cpu = time.perf_counter(), time.process_time()
    yield
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    rate = n_points / max(wall, 1e-9)
    print(
        f"{name}: {n_points} points in {wall:.1f} s wall ({cpu:.1f} s CPU in this process), "
        f"{rate:.3g} points/s",
        file=stream or sys.stderr,
        flush=True,
    )


#: Defaults of ``modulus-study`` (thesis chapter 8: 1000 points over 0.8-1.2x).
MODULUS_POINTS, MODULUS_RANGE = 1000, (0.8, 1.2)


def add_modulus_parser(subparsers: Any, common_parent_parser: argparse.ArgumentParser):
    """Register ``modulus-study [--points N] [--range LO HI] [--variant V] [--json]
    [--out FILE.csv] [--backend B] [--chunk-size N] [--no-progress]``; returns the subparser."""
    p = subparsers.add_parser(
        "modulus-study",
        parents=[common_parent_parser],
        help="RMS of all outputs versus truss-modulus scale factor (reduced basis, thesis ch. 8)",
    )
    p.add_argument("--points", type=int, default=MODULUS_POINTS, help="scale factors (1000)")
    p.add_argument(
        "--range",
        type=float,
        nargs=2,
        default=MODULUS_RANGE,
        metavar=("LO", "HI"),
        help="scale-factor range on the nominal truss modulus (0.8 1.2)",
    )
    p.add_argument("--variant", default=DEFAULT_VARIANT, help="model variant (Table 7.3)")
    p.add_argument("--json", action="store_true", help="print JSON (scales and the RMS)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.csv", help="write CSV here")
    p.add_argument("--backend", default="serial", help="serial, processes[:N], dask[:N], tcp://..")
    p.add_argument("--chunk-size", type=int, default=25, help="points per task (25)")
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_modulus)
    return p


def check_modulus_args(args: argparse.Namespace) -> None:
    """Raise `DesignError` (one line) for bad ``modulus-study`` arguments."""
    components_of(args.variant)
    lo, hi = args.range
    if args.points < 1:
        raise DesignError(f"--points must be >= 1, got {args.points}")
    if args.chunk_size < 1:
        raise DesignError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise DesignError(f"--range must be 0 < LO <= HI, got {lo} {hi}")
    if args.points > 1 and lo == hi:
        raise DesignError(f"--range LO == HI = {lo} needs --points 1")
    if args.out is not None and not args.out.parent.is_dir():
        raise DesignError(f"--out {args.out}: directory {args.out.parent} does not exist")
    kind = args.backend.partition(":")[0]
    if "://" not in args.backend and kind not in ("serial", "processes", "dask"):
        raise DesignError(
            f"unknown backend {args.backend!r}; use serial, processes[:N], "
            "dask[:N] or tcp://host:port"
        )


def _modulus(args: argparse.Namespace) -> None:
    check_modulus_args(args)
    from tpf_sci.studies.trades.modulus_points import modulus_main

    modulus_main(args)


def with_throughput(
    command: Callable[[argparse.Namespace], None], name: str, count: str
) -> Callable[[argparse.Namespace], None]:
    """``command`` printing its `throughput` at the end; ``count`` names the argument holding
    the number of points."""

    @wraps(command)
    def run(args: argparse.Namespace) -> None:
        with throughput(getattr(args, count), name):
            command(args)

    return run
