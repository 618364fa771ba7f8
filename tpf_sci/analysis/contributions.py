"""Which optical element, moving along which axis, makes each metric: the variance of every
output of a variant split over the Cmatrix columns (`blocks.contributions` applied to the
``cmatrix`` block, whose inputs are the six motions of each critical node).

Shares are fractions of the output's variance (they sum to 1 with the ``bypass`` part, the
sensor noise, which does not pass through the Cmatrix); a negative share is motion that cancels
part of the others'. Grouping ``by="node"`` sums the six DOF of a node (the surfaces attached to
it), ``by="axis"`` one DOF over all nodes, ``by="column"`` keeps the 54 columns.
"""

from __future__ import annotations

from collections.abc import Sequence

from blocks.contributions import InputContributions, input_contributions
from tpf_sci.model.sources import source_contributions
from tpf_sci.vocabulary import OUTPUTS, report_scale, report_unit

__all__ = [
    "GROUPINGS",
    "SIGNED_SHARES",
    "cmatrix_contributions",
    "contributions_text",
    "drivers_text",
    "grouped_shares",
]

GROUPINGS = ("node", "axis", "column")
#: How to read the shares (printed under every table of them).
SIGNED_SHARES = (
    "Shares are signed: they sum to 100 % of the variance, but correlated motions add cross "
    "terms,\nso one part may exceed 100 % while another is negative: a "
    "negative share is motion\nthat cancels part of the others' (removing it would raise the "
    "RMS). Compare magnitudes, not sums."
)


def cmatrix_contributions(model, variant: str, grid=None) -> InputContributions:
    """Split of every output of ``variant`` over the Cmatrix columns, on ``grid`` (default the
    model's); ``model`` is a `tpf_sci.model.simulation.TPFModel`."""
    return input_contributions(
        model.variant(variant), "cmatrix", model.grid if grid is None else grid
    )


def grouped_shares(split: InputContributions, output: str, by: str = "node") -> dict[str, float]:
    """Fractions of ``output``'s variance per node, axis or column, largest magnitude first.

    Raises
    ------
    ValueError
        ``by`` not in `GROUPINGS`.
    """
    if by not in GROUPINGS:
        raise ValueError(f"by must be one of {GROUPINGS}, got {by!r}")
    keys = {
        "node": lambda n: n.split(":")[1],
        "axis": lambda n: n.split(":")[2],
        "column": lambda n: ".".join(n.split(":")[1:]),
    }
    shares = split.grouped(output, keys[by])
    return dict(sorted(shares.items(), key=lambda kv: -abs(kv[1])))


def contributions_text(
    split: InputContributions, outputs: Sequence[str] = OUTPUTS, by: str = "node", top: int = 5
) -> str:
    """One line per output: RMS (nm, nrad, um) and the ``top`` largest shares."""
    lines = []
    for out in outputs:
        rms = float(split.total[split.output_names.index(out)]) ** 0.5
        unit, scale = report_unit(out), report_scale(out)
        shares = list(grouped_shares(split, out, by).items())[:top]
        terms = ", ".join(f"{name} {share:+.1%}" for name, share in shares)
        lines.append(f"{out:7} {rms * scale:.4g} {unit}: {terms}")
    return "\n".join(lines)


def drivers_text(
    model, variant: str, outputs: Sequence[str] = ("OPD12", "DWTx12", "DBSx12"), top: int = 4
) -> str:
    """The report's section: shares of each output's variance in ``variant`` by axis, by node
    and by independent source (`tpf_sci.model.sources.source_contributions`)."""
    split = cmatrix_contributions(model, variant)
    return "\n".join(
        [
            f"What drives {variant}: shares of each output's variance (tpf-sci contributions)",
            "by axis of the critical-node motions:",
            contributions_text(split, outputs, "axis", top),
            "by critical node:",
            contributions_text(split, outputs, "node", top),
            SIGNED_SHARES,
            "by independent source:",
            source_contributions(model, variant).text(outputs),
        ]
    )
