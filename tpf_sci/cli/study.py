"""Argument parsers of the study commands ``sweep`` and ``uncertainty``.

Standard library only: ``tpf-sci --help`` and usage errors must not load the numerical stack.
Each command checks its variant names, then imports and runs its implementation
(`tpf_sci.cli.run_sweep.cmd_sweep`, `tpf_sci.cli.run_uncertainty.uncertainty_main`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tpf_sci.cli.args import loaded_vectors, reporter
from tpf_sci.cli.outputs import check_output_dir
from tpf_sci.cli.progress import heartbeat
from tpf_sci.design.validity import check_design
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.model.variants import DEFAULT_VARIANT, components_of
from tpf_sci.wiring import UNCERTAIN_PARAMETERS

__all__ = [
    "MAX_SWEEP_POINTS",
    "add_sweep_parser",
    "add_uncertainty_parser",
    "sweep_endpoint_warnings",
]

#: Largest ``sweep`` N: every point is a new FE solve and analysis (minutes each, nominal).
MAX_SWEEP_POINTS = 1000


def add_sweep_parser(subparsers, common_parent_parser) -> argparse.ArgumentParser:
    """Register ``sweep FIELD START STOP N [--variant NAME] [--json] [--out DIR]``.

    The command's ``func(args)`` uses ``args.design`` / ``args.cache`` / ``args.quiet`` of the
    common parser (as `tpf_sci.cli.main` defines them).
    """
    p = subparsers.add_parser(
        "sweep",
        parents=[common_parent_parser],
        help="regenerate and analyse over a range of one design/constants field",
        description="FIELD: any numeric DesignVector/ConstantsVector field (vector fields are "
        "scaled uniformly by the values), or 'taper' (square-section taper at constant mass).",
    )
    p.add_argument("field", help="DesignVector/ConstantsVector field name, or 'taper'")
    p.add_argument(
        "start",
        type=float,
        help="first value (SI units of the field; a factor "
        "for vector fields; the taper fraction for 'taper')",
    )
    p.add_argument("stop", type=float, help="last value (same units as START)")
    p.add_argument(
        "n",
        type=int,
        metavar="N",
        help=f"number of values, START to STOP evenly (1 to {MAX_SWEEP_POINTS})",
    )
    p.add_argument(
        "--variant",
        action="append",
        dest="sweep_variants",
        default=None,
        help="model variant, repeatable (default CL_ISO_ACS_SN_OC)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write DIR/sweep.json (DIR created if missing; sweep.json replaced)",
    )
    p.set_defaults(func=_sweep)
    return p


def _sweep(args: argparse.Namespace) -> None:
    for name in args.sweep_variants or ():
        components_of(name)
    if not 1 <= args.n <= MAX_SWEEP_POINTS:
        raise DesignError(f"N must be in [1, {MAX_SWEEP_POINTS}], got {args.n}")
    for name in ("start", "stop"):
        if not math.isfinite(getattr(args, name)):
            raise DesignError(f"{name.upper()} must be a finite number, got {getattr(args, name)}")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    design, constants = loaded_vectors(args)
    warnings = sweep_endpoint_warnings(design, constants, args.field, args.start, args.stop)
    if warnings and getattr(args, "strict", False):
        raise DesignError(f"--strict: {warnings[0]}")
    for warning in warnings:
        print(f"tpf-sci: warning: {warning}", file=sys.stderr)
    args.warnings = [*getattr(args, "warnings", []), *warnings]
    from tpf_sci.cli.run_sweep import cmd_sweep

    say = reporter(not args.quiet)
    with heartbeat(f"sweep of {args.field} over {args.n} value(s)", say):
        cmd_sweep(args)


def sweep_endpoint_warnings(
    design: DesignVector, constants: ConstantsVector, field: str, start: float, stop: float
) -> list[str]:
    """Validity warnings (`tpf_sci.design.validity`) of a sweep's two end points, each prefixed with
    the point; a trade may leave the plausible range on purpose, but never silently.

    Raises
    ------
    DesignError
        An unknown field, or an end point where the model means nothing.
    """
    out = []
    for label, value in (("START", start), ("STOP", stop)):
        try:
            d, c = _at(design, constants, field, value)
            warnings = check_design(d, c)
        except DesignError as exc:
            raise DesignError(f"sweep {label} = {value:g}: {exc}") from None
        out += [f"sweep {label} = {value:g}: {w}" for w in warnings]
    return list(dict.fromkeys(out))


def _at(design: DesignVector, constants: ConstantsVector, field: str, value: float):
    """The vectors with ``field`` at ``value`` as ``sweep`` sets it (vectors scaled)."""
    if field == "taper":
        return DesignVector.tapered(value), constants
    for vec in (design, constants):
        if field in {f for f in vec.__dataclass_fields__}:
            current = getattr(vec, field)
            if isinstance(current, tuple):
                new = tuple(v * value for v in current)
            elif isinstance(current, bool) or not isinstance(current, int | float):
                raise DesignError(f"field {field!r} is not numeric")
            else:
                new = round(value) if isinstance(current, int) else value
            changed = vec.replace(**{field: new})
            return (changed, constants) if vec is design else (design, changed)
    raise DesignError(f"unknown design or constants field {field!r}")


def add_uncertainty_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser] = ()):
    """Register ``uncertainty`` on an argparse subparsers object; returns the subparser.

    Arguments: ``--param NAME=KIND:A,B[,C]`` (repeatable; NAME from
    `tpf_sci.wiring.UNCERTAIN_PARAMETERS`, KIND normal, uniform, lognormal or triangular; default
    ``modal_damping=lognormal:<nominal>,0.3`` and ``sensor_noise=uniform:0.5,1.5``),
    ``--variant`` (default `tpf_sci.model.variants.DEFAULT_VARIANT`), ``--samples``
    (50), ``--seed`` (0), ``--method random|lhs``, ``--backend serial|processes[:N]|dask[:N]|
    tcp://host:port``, ``--store DIR`` (resumable chunk files), ``--chunk-size`` (4),
    ``--confidence`` (0.95), ``--interval wilson|clopper-pearson``, ``--no-first-order``,
    ``--points-per-bandwidth`` (grid density, default the simulation's), ``--truss-method
    reduced|full``, ``--json``,
    ``--no-progress``; and, unless given through ``parents``, ``--design FILE.toml``,
    ``--cache DIR``, ``--quiet``. Sets ``func`` to run
    `tpf_sci.cli.run_uncertainty.uncertainty_main`.
    """
    p = subparsers.add_parser(
        "uncertainty",
        parents=list(parents),
        help="Monte Carlo and first-order uncertainty of the RMS outputs, P(meet requirement)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    own = {a.dest for parent in parents for a in parent._actions}
    if "design" not in own:
        p.add_argument("--design", metavar="FILE.toml", help="design/constants overrides")
    if "cache" not in own:
        p.add_argument("--cache", metavar="DIR", help="FE and Cmatrix cache directory")
    if "quiet" not in own:
        p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=KIND:A,B",
        help="uncertain parameter (repeatable): NAME one of "
        f"{sorted(UNCERTAIN_PARAMETERS)}; "
        "KIND:A,B one of normal:MEAN,STD, uniform:LOW,HIGH, lognormal:MEDIAN,"
        "SIGMA, triangular:LOW,MODE,HIGH; default modal_damping=lognormal:"
        "<nominal>,0.3 and sensor_noise=uniform:0.5,1.5",
    )
    p.add_argument("--variant", default=DEFAULT_VARIANT, help="model variant (Table 7.3)")
    p.add_argument("--samples", type=int, default=50, help="Monte Carlo samples")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument(
        "--method",
        choices=("random", "lhs"),
        default="random",
        help="plain random or Latin-hypercube sampling",
    )
    p.add_argument("--backend", default="serial", help="serial, processes[:N], dask[:N], tcp://..")
    p.add_argument("--store", metavar="DIR", help="store chunks here; rerun to resume")
    p.add_argument("--chunk-size", type=int, default=4, help="samples per stored chunk")
    p.add_argument(
        "--confidence",
        type=float,
        default=0.95,
        help="confidence level of the interval on P(meet requirement)",
    )
    p.add_argument(
        "--interval",
        choices=("wilson", "clopper-pearson"),
        default="wilson",
        help="binomial confidence interval",
    )
    p.add_argument(
        "--no-first-order", action="store_true", help="skip the first-order (gradient) estimate"
    )
    p.add_argument(
        "--points-per-bandwidth",
        type=float,
        default=None,
        help="RMS grid density per half-power bandwidth (None: the simulation's, 4)",
    )
    p.add_argument(
        "--truss-method",
        choices=("reduced", "full"),
        default="reduced",
        help="truss_modulus samples: reduced basis or a new FE solve",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_uncertainty)
    return p


def _uncertainty(args: argparse.Namespace) -> None:
    components_of(args.variant)
    from tpf_sci.cli.run_uncertainty import uncertainty_main

    uncertainty_main(args)
