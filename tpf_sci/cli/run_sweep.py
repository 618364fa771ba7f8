"""The work of ``tpf-sci sweep`` (its parser is `tpf_sci.cli.study.add_sweep_parser`): the
regeneration sweep (`tpf_sci.studies.trades.regeneration.design_sweep`), its JSON file and its
table of OPD13 per value."""

from __future__ import annotations

import argparse
import json

import numpy as np

from blocks.atomic import write_text_atomic
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector, load_design
from tpf_sci.studies.trades.regeneration import design_sweep, field_values

__all__ = ["cmd_sweep"]


def cmd_sweep(args: argparse.Namespace) -> None:
    """Run the ``sweep`` command."""
    if args.n < 1:
        raise DesignError(f"N must be >= 1, got {args.n}")
    design, constants = (
        (DesignVector(), ConstantsVector()) if args.design is None else load_design(args.design)
    )
    if args.field != "taper":
        field_values(design, constants, args.field, args.start)
    variants = args.sweep_variants or ["CL_ISO_ACS_SN_OC"]
    res = design_sweep(
        args.field,
        np.linspace(args.start, args.stop, args.n),
        design,
        constants,
        variants,
        getattr(args, "cache", None),
    )
    data = {**res.to_json(), "warnings": list(getattr(args, "warnings", []))}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.out / "sweep.json", json.dumps(data, indent=2))
    if args.json:
        print(json.dumps(data, indent=2))
        return
    print(f"{'value':>12} {'f1 [Hz]':>9} " + " ".join(f"{v + ':OPD13':>22}" for v in variants))
    k = res.output_names.index("OPD13")
    for i, value in enumerate(res.values):
        row = " ".join(f"{res.rms[v][i, k] * 1e9:19.4f} nm" for v in variants)
        print(f"{value:12.6g} {res.first_flexible_hz[i]:9.4f} {row}")
