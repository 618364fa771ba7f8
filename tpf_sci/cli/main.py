"""Command line ``tpf-sci``: tables, modes, mass, Cmatrix, contributions, elasticities, report,
sweeps, uncertainty, NASTRAN deck.

Every command accepts ``--design FILE.toml`` (``[design]`` and ``[constants]`` tables; any field
of `DesignVector` / `ConstantsVector`) and ``--cache DIR``. Bad input gives one line on stderr
and exit status 2, never a traceback.

Parsing needs only the standard library, and every command checks its variant and output names
(the commands defined here also the design file) before it imports the numerical modules, so
``--help`` and usage errors take a fraction of a second.
"""

from __future__ import annotations

import os

# Before numpy loads: one BLAS thread per process unless the user says otherwise (the engine's
# many small products run 4-200x slower with threaded OpenBLAS on an oversubscribed machine).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from tpf_sci.cli.args import loaded_vectors, reporter
from tpf_sci.cli.outputs import (
    OutputError,
    check_cache_dir,
    check_output_dir,
    check_output_file,
)
from tpf_sci.cli.progress import heartbeat
from tpf_sci.design.validity import check_design
from tpf_sci.design.vector import DesignError
from tpf_sci.model.variants import MODEL_NAMES, VariantError, components_of
from tpf_sci.vocabulary import OUTPUTS

__all__ = ["main"]

EXIT_USAGE = 2
#: The variant whose drivers the report lists (every subsystem on).
NOMINAL = "CL_ISO_ACS_SN_OC"


class CLIError(Exception):
    """A user error reported as one line."""


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def validate(args: argparse.Namespace) -> list[str]:
    """Check the cache location and the design's validity ranges (`tpf_sci.design.validity`) before
    any computation; print each warning on stderr and keep them in ``args.warnings`` (the JSON
    outputs list them). ``--strict`` turns a warning into an error.

    Raises
    ------
    CLIError
        With ``--strict``, on the first warning.
    """
    check_cache_dir(getattr(args, "cache", None))
    args.warnings = check_design(*loaded_vectors(args))
    if args.warnings and getattr(args, "strict", False):
        raise CLIError(f"--strict: {args.warnings[0]}")
    for warning in args.warnings:
        print(f"tpf-sci: warning: {warning}", file=sys.stderr)
    return args.warnings


def _print_json(args: argparse.Namespace, data: dict[str, Any]) -> None:
    """Print ``data`` with the validity warnings of the design as ``"warnings"``."""
    print(json.dumps({**data, "warnings": list(getattr(args, "warnings", []))}, indent=2))


def _variants(args: argparse.Namespace) -> list[str]:
    names = args.variants or list(MODEL_NAMES)
    for name in names:
        components_of(name)
    return names


def _simulate(args: argparse.Namespace, variants: Sequence[str]):
    design, constants = loaded_vectors(args)
    from tpf_sci.model.simulation import run_simulation

    return run_simulation(
        design,
        constants,
        variants=variants,
        cache_dir=args.cache,
        progress=reporter(not args.quiet),
    )


def _model(args: argparse.Namespace):
    design, constants = loaded_vectors(args)
    from tpf_sci.model.simulation import build_model

    return build_model(design, constants, cache_dir=args.cache, progress=reporter(not args.quiet))


def cmd_table(args: argparse.Namespace) -> None:
    result = _simulate(args, _variants(args))
    from tpf_sci.analysis.report import table_json, table_text

    if args.json:
        _print_json(args, table_json(result))
    else:
        print(table_text(result))


def cmd_modes(args: argparse.Namespace) -> None:
    model = _model(args)
    from tpf_sci.analysis.report import modes_json, modes_text

    if args.json:
        _print_json(args, {"modes": modes_json(model)})
    else:
        print(modes_text(model))


def cmd_mass(args: argparse.Namespace) -> None:
    model = _model(args)
    from tpf_sci.analysis.report import mass_json, mass_text

    if args.json:
        _print_json(args, mass_json(model))
    else:
        print(mass_text(model))


def cmd_cmatrix(args: argparse.Namespace) -> None:
    if args.out:
        check_output_file(args.out, "--out", args.force)
    design, constants = loaded_vectors(args)
    from tpf_sci.optics.cmatrix_cache import cached_cmatrix

    C = cached_cmatrix(design, constants, args.cache)
    if args.out:
        C.save(args.out)
        print(f"wrote {args.out}")
        return
    if args.json:
        _print_json(
            args, {"rows": list(C.rows), "columns": list(C.columns), "matrix": C.matrix.tolist()}
        )
        return
    for i, row in enumerate(C.rows):
        terms = [
            f"{C.matrix[i, j]:+.6g}*{col}"
            for j, col in enumerate(C.columns)
            if abs(C.matrix[i, j]) > 1e-9
        ]
        print(f"{row} = " + " ".join(terms))


def cmd_contributions(args: argparse.Namespace) -> None:
    components_of(args.variant)
    outputs = args.outputs or ["OPD12", "DWTx12", "DBSx12"]
    unknown = sorted(set(outputs) - set(OUTPUTS))
    if unknown:
        raise CLIError(f"unknown outputs {unknown}; outputs: {list(OUTPUTS)}")
    from tpf_sci.analysis.contributions import (
        SIGNED_SHARES,
        cmatrix_contributions,
        contributions_text,
        grouped_shares,
    )

    model = _model(args)
    if args.by == "source":
        return _source_contributions(args, model, outputs)
    with heartbeat(f"contributions of {args.variant}", reporter(not args.quiet)):
        split = cmatrix_contributions(model, args.variant)
    if args.json:
        _print_json(args, {out: grouped_shares(split, out, args.by) for out in outputs})
        return
    print(f"{args.variant}: shares of each output's variance by {args.by}")
    print(contributions_text(split, outputs, args.by, args.top))
    print(SIGNED_SHARES)


def _source_contributions(args: argparse.Namespace, model, outputs: list[str]) -> None:
    from tpf_sci.model.sources import source_contributions

    with heartbeat(f"contributions of {args.variant} by source", reporter(not args.quiet)):
        split = source_contributions(model, args.variant)
    if args.json:
        _print_json(args, {out: split.to_json()[out] for out in outputs})
        return
    print(split.text(outputs))


def cmd_elasticities(args: argparse.Namespace) -> None:
    components_of(args.variant)
    model = _model(args)
    from tpf_sci.studies.trades import DEFAULT_FIELDS, elasticities

    with heartbeat(f"elasticities of {args.variant}", reporter(not args.quiet)):
        e = elasticities(model, args.variant, args.fields or DEFAULT_FIELDS)
    if args.json:
        _print_json(
            args,
            {
                "variant": e.variant,
                "fields": list(e.fields),
                "rms": dict(zip(e.output_names, e.rms.tolist(), strict=True)),
                "elasticities": {
                    o: dict(zip(e.fields, row.tolist(), strict=True))
                    for o, row in zip(e.output_names, e.values, strict=True)
                },
            },
        )
        return
    print(e.text())
    for out in ("OPD12", "DWTx12", "DBSx12"):
        field, value = e.best(out)
        print(f"{out}: largest effect from {field} ({value:+.3f} per unit relative change)")


def cmd_report(args: argparse.Namespace) -> None:
    variants = _variants(args)
    out = check_output_dir(args.out, "--out")
    result = _simulate(args, variants)
    from blocks.atomic import write_text_atomic
    from tpf_sci.analysis.contributions import drivers_text
    from tpf_sci.analysis.figures import write_figures
    from tpf_sci.analysis.report import mass_text, modes_text, table_json, table_text

    driven = NOMINAL if NOMINAL in variants else variants[-1]
    with heartbeat(f"what drives {driven}", reporter(not args.quiet)):
        drivers = drivers_text(result.model, driven)
    notes = [f"warning: {w}" for w in args.warnings]
    text = "\n\n".join(
        [
            "TPF SCI nominal integrated-model analysis (tpf-sci)",
            *notes,
            "Mass breakdown (Table 7.2)\n" + mass_text(result.model),
            "First flexible modes (Table 7.1)\n" + modes_text(result.model),
            table_text(result),
            drivers,
        ]
    )
    print(text)
    out.mkdir(exist_ok=True)
    write_text_atomic(out / "report.txt", text + "\n")
    table = {**table_json(result), "warnings": list(args.warnings)}
    write_text_atomic(out / "table7_4.json", json.dumps(table, indent=2) + "\n")
    paths = write_figures(result, out, reporter(not args.quiet))
    print(f"\nwrote {out / 'report.txt'}, {out / 'table7_4.json'} and {len(paths)} figures")


def cmd_nastran_deck(args: argparse.Namespace) -> None:
    check_output_file(args.out, "--out", args.force)
    design, constants = loaded_vectors(args)
    from tpf_sci.cli.nastran import write_design_deck

    write_design_deck(args.out, design, constants)
    print(f"wrote {args.out}")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tpf-sci",
        description="Integrated model of the TPF structurally connected interferometer.",
    )
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--design", metavar="FILE.toml", help="design/constants overrides")
    common.add_argument("--cache", metavar="DIR", help="FE and Cmatrix cache directory")
    common.add_argument("--quiet", action="store_true", help="no progress messages")
    common.add_argument(
        "--strict",
        action="store_true",
        help="a design outside its plausible range is an error, not a warning",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, func: Callable, help: str, **kw: Any) -> argparse.ArgumentParser:
        p = sub.add_parser(name, parents=[common], help=help, **kw)
        p.set_defaults(func=func)
        return p

    for name, func, help in (
        ("table", cmd_table, "Table 7.4: RMS of all outputs for the variants, with requirements"),
        ("modes", cmd_modes, "Table 7.1: first flexible modes"),
        ("mass", cmd_mass, "Table 7.2: mass breakdown"),
    ):
        p = add(name, func, help)
        p.add_argument("--json", action="store_true", help="machine-readable output")
        if name == "table":
            p.add_argument("--variants", nargs="+", metavar="NAME", help="model names")
    p = add("cmatrix", cmd_cmatrix, "the 15 x 54 optical sensitivity matrix")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", metavar="FILE.npz", help="save it (the directory must exist)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p = add(
        "contributions",
        cmd_contributions,
        "which element and axis (or which source) drive each output: shares of its variance",
    )
    p.add_argument("variant", help="model name, e.g. OL or CL_ISO_ACS_SN_OC")
    p.add_argument("--outputs", nargs="+", metavar="NAME", help="default OPD12 DWTx12 DBSx12")
    p.add_argument(
        "--by",
        choices=("node", "axis", "column", "source"),
        default="node",
        help="Cmatrix column groups, or the independent disturbance sources (rwa, sn, ...)",
    )
    p.add_argument("--top", type=_positive_int, default=5, help="shares listed per output")
    p.add_argument("--json", action="store_true")
    p = add(
        "elasticities",
        cmd_elasticities,
        "d ln RMS / d ln p of every output for block and structural fields (analytic)",
    )
    p.add_argument("variant", nargs="?", default=NOMINAL, help=f"model name (default {NOMINAL})")
    p.add_argument(
        "--fields",
        nargs="+",
        metavar="FIELD",
        help="default: the block trades and the thesis's structural fields",
    )
    p.add_argument("--json", action="store_true")
    p = add("report", cmd_report, "Table 7.4 beside the thesis and all figures into a folder")
    p.add_argument(
        "--out",
        default="results",
        metavar="DIR",
        help="created if missing (its parent must exist); the report's own files "
        "in it are replaced",
    )
    p.add_argument("--variants", nargs="+", metavar="NAME")
    p = add(
        "nastran-deck",
        cmd_nastran_deck,
        "write the spacecraft (nominal, or --design) as a NASTRAN deck",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE.dat", help="deck to write (the directory must exist)"
    )
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    _add_study_commands(sub, common)
    from tpf_sci.cli.simulate import add_simulate_parser

    add_simulate_parser(sub, common)
    return parser


def _add_study_commands(sub: Any, common: argparse.ArgumentParser) -> None:
    """``sweep`` (design regeneration trades) and ``uncertainty`` (Monte Carlo), from
    `tpf_sci.cli.study`, and ``modulus-study`` (chapter 8), from `tpf_sci.cli.modulus`; all three
    print their throughput at the end."""
    from tpf_sci.cli.modulus import add_modulus_parser, with_throughput
    from tpf_sci.cli.study import add_sweep_parser, add_uncertainty_parser

    for parser, name, count in (
        (add_sweep_parser(sub, common), "sweep", "n"),
        (add_uncertainty_parser(sub, [common]), "uncertainty", "samples"),
        (add_modulus_parser(sub, common), "modulus-study", "points"),
    ):
        parser.set_defaults(func=with_throughput(parser.get_default("func"), name, count))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(args)


def _show_warning(message: Warning | str, *_args: Any, **_kw: Any) -> None:
    """Python warnings (a rebuilt cache file, ...) as one line like the design warnings."""
    print(f"tpf-sci: warning: {message}", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    try:
        validate(args)
        args.func(args)
    except (DesignError, VariantError, CLIError, OutputError) as exc:
        print(f"tpf-sci: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"tpf-sci: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("tpf-sci: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
