"""Which design change helps most: elasticities ``d ln RMS / d ln p`` of every output of a
variant with respect to block fields and structural fields, all analytic.

An elasticity of -0.5 means a 1 % increase of the parameter lowers that output's RMS by about
0.5 %. Block fields (`BLOCK_FIELDS`: isolator corner, optical-control bandwidth; any added
source's or filter's, `tpf_sci.studies.trades.block_trades.model_trades`) come from the
cached cut (`TradeEvaluator`), structural fields (any numeric design/constants field that keeps
the FE topology: truss modulus and density, element radius, mirror modulus...) from Nelson's
eigen-sensitivities through `fe_rms_gradient`, whose derivatives are already per unit relative
change. Both are evaluated on the model's grid, so the table compares like with like.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tpf_sci.design.vector import DesignError
from tpf_sci.studies.trades.block_trades import BLOCK_FIELDS, TradeEvaluator, model_trades
from tpf_sci.studies.trades.fe import fe_rms_gradient, fe_sensitivities
from tpf_sci.vocabulary import OUTPUTS, report_scale, report_unit

__all__ = ["DEFAULT_FIELDS", "Elasticities", "elasticities"]

#: The fields of the default table: both block trades and the thesis's structural parameters.
DEFAULT_FIELDS = (
    *BLOCK_FIELDS,
    "truss_modulus",
    "truss_density",
    "element_radius",
    "mirror_modulus",
)


@dataclass(frozen=True)
class Elasticities:
    """``d ln RMS / d ln p`` per output (rows) and field (columns) of one variant.

    Attributes
    ----------
    variant : model name
    output_names, fields : labels of rows and columns
    rms : (n_outputs,) RMS at the design, SI
    values : (n_outputs, n_fields) elasticities, dimensionless
    """

    variant: str
    output_names: tuple[str, ...]
    fields: tuple[str, ...]
    rms: np.ndarray
    values: np.ndarray

    def best(self, output: str) -> tuple[str, float]:
        """The field whose relative change moves ``output`` most, and its elasticity."""
        row = self.values[self.output_names.index(output)]
        k = int(np.argmax(np.abs(row)))
        return self.fields[k], float(row[k])

    def text(self, outputs: Sequence[str] = OUTPUTS) -> str:
        """A table: RMS in report units and one column per field."""
        head = f"{'output':<8}{'rms':>12}  " + "".join(f"{f:>20}" for f in self.fields)
        lines = [f"{self.variant}: d ln RMS / d ln p", head]
        for out in outputs:
            i = self.output_names.index(out)
            unit, scale = report_unit(out), report_scale(out)
            cells = "".join(f"{v:>20.4f}" for v in self.values[i])
            lines.append(f"{out:<8}{self.rms[i] * scale:>8.4g} {unit:<4} {cells}")
        return "\n".join(lines)


def elasticities(
    model, variant: str, fields: Sequence[str] = DEFAULT_FIELDS, grid=None, sens=None
) -> Elasticities:
    """Analytic elasticities of every output of ``variant`` (module notes).

    ``model`` is a `tpf_sci.model.simulation.TPFModel`; a block field the variant lacks (the
    isolator in ``OL``) has elasticity 0. ``sens``: `fe_sensitivities` of ``model`` already computed
    for exactly the structural fields, in their order (they cost most of the time).

    Raises
    ------
    DesignError
        An unknown or non-numeric field, or one given twice.
    """
    fields = tuple(fields)
    if len(set(fields)) != len(fields):
        raise DesignError(f"fields given twice in {list(fields)}")
    grid = model.grid if grid is None else grid
    trades = model_trades(model)
    blocks = [f for f in fields if f in trades]
    structural = [f for f in fields if f not in trades]
    diagram_blocks = model.variant(variant).block_names
    present = [f for f in blocks if trades[f] in diagram_blocks]
    columns: dict[str, np.ndarray] = {}
    rms, names = None, None
    if structural:
        if sens is None:
            sens = fe_sensitivities(model, structural)
        elif tuple(sens.fields) != tuple(structural):
            raise DesignError(f"sens holds {list(sens.fields)}, the fields need {structural}")
        grad = fe_rms_gradient(model, variant, sens, grid)
        rms, names = grad.rms, grad.output_names
        for k, f in enumerate(structural):
            columns[f] = grad.d_rms[:, k] / grad.rms
    if present:
        ev = TradeEvaluator(model, variant, present, grid)
        if names is not None and tuple(ev.output_names) != tuple(names):
            raise DesignError(f"outputs differ: {ev.output_names} vs {names}")
        nominal = [float(getattr(model.design, f)) for f in present]
        rms, d = ev(nominal)
        names = ev.output_names
        for k, f in enumerate(present):
            columns[f] = d[:, k] * nominal[k] / rms
    if rms is None:
        raise DesignError(f"none of the fields {list(fields)} changes variant {variant!r}")
    values = np.column_stack([columns.get(f, np.zeros(rms.size)) for f in fields])
    return Elasticities(variant, tuple(names), fields, np.asarray(rms), values)
