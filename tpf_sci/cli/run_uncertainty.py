"""The work of ``tpf-sci uncertainty`` (its parser is `tpf_sci.cli.study.add_uncertainty_parser`):
the ``--param`` specifications to distributions, the study
(`tpf_sci.studies.uncertainty_report.run_uncertainty`) and its table or JSON."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from blocks.execution import make_backend
from blocks.uncertainty import Distribution, UncertaintyError, parse_distribution
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.studies.uncertainty_report import run_uncertainty
from tpf_sci.wiring import UNCERTAIN_PARAMETERS

__all__ = ["parse_params", "uncertainty_main"]


def parse_params(specs: Sequence[str], constants: ConstantsVector) -> dict[str, Distribution]:
    """``NAME=KIND:A,B`` specifications -> distributions (defaults when none given)."""
    if not specs:
        specs = [
            f"modal_damping=lognormal:{constants.modal_damping},0.3",
            "sensor_noise=uniform:0.5,1.5",
        ]
    out = {}
    for spec in specs:
        name, sep, dist = spec.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UncertaintyError(f"--param must be NAME=KIND:A,B, got {spec!r}")
        if name not in UNCERTAIN_PARAMETERS:
            raise UncertaintyError(
                f"unknown uncertain parameter {name!r}; choose from {sorted(UNCERTAIN_PARAMETERS)}"
            )
        if name in out:
            raise UncertaintyError(f"parameter {name!r} given twice")
        out[name] = parse_distribution(dist)
    return out


def uncertainty_main(args: argparse.Namespace) -> None:
    """Run ``tpf-sci uncertainty`` (arguments: `tpf_sci.cli.study.add_uncertainty_parser`)."""
    from tpf_sci.design.vector import load_design

    design, constants = (
        load_design(args.design) if args.design else (DesignVector(), ConstantsVector())
    )
    if args.samples < 2:
        raise UncertaintyError(f"--samples must be >= 2, got {args.samples}")
    dists = parse_params(args.param, constants)
    backend = make_backend(args.backend)
    try:
        report = run_uncertainty(
            dists,
            args.samples,
            design=design,
            constants=constants,
            variant=args.variant,
            seed=args.seed,
            method=args.method,
            backend=backend,
            store_dir=args.store,
            chunk_size=args.chunk_size,
            with_first_order=not args.no_first_order,
            confidence=args.confidence,
            interval=args.interval,
            progress=False if (args.no_progress or args.quiet) else None,
            cache_dir=args.cache,
            points_per_bandwidth=args.points_per_bandwidth,
            truss_method=args.truss_method,
        )
    finally:
        backend.close()
    if args.json:
        warnings = list(getattr(args, "warnings", []))
        print(json.dumps({**report.to_json(), "warnings": warnings}, indent=2))
    else:
        print(report.text())
