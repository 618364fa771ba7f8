"""Design trades of the TPF SCI model (thesis 7.2 and 8.2).

* `block_trades` (on `blocks.sweep`): block-parameter sweeps reusing cached block responses, with
  analytic gradients; isoperformance grids and contour following.
* `core_trades`: the isolator corner and optical-control bandwidth on the explorer's core (one
  structural product per grid), for isoperformance grids and contours on the full model.
* `fe`: FE eigen-sensitivities, analytic d(RMS)/d(structural parameter), reduced-basis and
  full re-analysis.
* `modulus`: the chapter-8 truss-modulus study (open loop, OPD, grid convergence);
  `modulus_points`: the same for all 15 outputs of any variant, on the study backends.
* `elasticities`: d ln RMS / d ln p of every output for block and structural fields.
* `regeneration`: DesignVector sweeps that rebuild the model (taper), the ``sweep`` command.
"""

from blocks.sweep import BlockSweep, SweepPoint
from tpf_sci.studies.trades.block_trades import (
    BLOCK_FIELDS,
    ContourPath,
    IsoGrid,
    SweepResult,
    TradeEvaluator,
    block_sweep,
    follow_contour,
    isoperformance_grid,
    trade_evaluator,
)
from tpf_sci.studies.trades.core_trades import CORE_FIELDS, CoreTrades, core_applies
from tpf_sci.studies.trades.elasticities import DEFAULT_FIELDS, Elasticities, elasticities
from tpf_sci.studies.trades.fe import (
    BASIS_MARGIN,
    FESensitivities,
    PlantBasis,
    ReanalysisBasis,
    fe_rms_gradient,
    fe_sensitivities,
    plant_basis,
    plant_modes,
    reanalysis_basis,
    reanalyze,
    reduced_basis,
    reduced_modes,
    required_margin,
    scaled,
    structural_solution,
    with_solution,
)
from tpf_sci.studies.trades.modulus import (
    EdgeCrossing,
    ModulusStudy,
    edge_crossings,
    modulus_study,
    swing_summary,
)
from tpf_sci.studies.trades.modulus_points import (
    ModulusData,
    ModulusPoint,
    VariantModulusStudy,
    variant_modulus_study,
)
from tpf_sci.studies.trades.regeneration import (
    RegenerationSweep,
    design_sweep,
    taper_design,
    taper_sweep,
)

__all__ = [
    "BASIS_MARGIN",
    "BLOCK_FIELDS",
    "CORE_FIELDS",
    "DEFAULT_FIELDS",
    "BlockSweep",
    "ContourPath",
    "CoreTrades",
    "EdgeCrossing",
    "Elasticities",
    "FESensitivities",
    "IsoGrid",
    "ModulusData",
    "ModulusPoint",
    "ModulusStudy",
    "PlantBasis",
    "ReanalysisBasis",
    "RegenerationSweep",
    "SweepPoint",
    "SweepResult",
    "TradeEvaluator",
    "VariantModulusStudy",
    "block_sweep",
    "core_applies",
    "design_sweep",
    "edge_crossings",
    "elasticities",
    "fe_rms_gradient",
    "fe_sensitivities",
    "follow_contour",
    "isoperformance_grid",
    "modulus_study",
    "plant_basis",
    "plant_modes",
    "reanalysis_basis",
    "reanalyze",
    "reduced_basis",
    "reduced_modes",
    "required_margin",
    "scaled",
    "structural_solution",
    "swing_summary",
    "taper_design",
    "taper_sweep",
    "trade_evaluator",
    "variant_modulus_study",
    "with_solution",
]
