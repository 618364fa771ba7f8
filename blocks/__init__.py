"""blocks: typed blocks with named ports, diagrams, and frequency-domain performance analysis.

The framework knows nothing about structures, optics or TPF; see `models` and `tpf_sci`.
"""

from blocks.block import (
    Block,
    BlockError,
    ChannelFilter,
    FrequencyBlock,
    GainBlock,
    SourceBlock,
    StateSpaceBlock,
    SumBlock,
)
from blocks.diagram import Connection, Diagram, DiagramError, Export
from blocks.ports import Port, PortError
from blocks.spectra import (
    FunctionSpectrum,
    LineSpectrum,
    PowerBand,
    Spectrum,
    SpectrumError,
    TabulatedSpectrum,
    WhiteSpectrum,
)

__all__ = [
    "Block",
    "BlockError",
    "ChannelFilter",
    "Connection",
    "Diagram",
    "DiagramError",
    "Export",
    "FrequencyBlock",
    "FunctionSpectrum",
    "GainBlock",
    "LineSpectrum",
    "Port",
    "PortError",
    "PowerBand",
    "SourceBlock",
    "Spectrum",
    "SpectrumError",
    "StateSpaceBlock",
    "SumBlock",
    "TabulatedSpectrum",
    "WhiteSpectrum",
]

# ----- frequency-domain performance engine ----------------------------------------------------
from blocks.closed_form import ClosedFormResult, closed_form_analysis
from blocks.errors import PerformanceError
from blocks.freqgrid import FrequencyGrid, GridSizeError, frequency_grid
from blocks.frequency import TransferFunctionData, frequency_response
from blocks.lyapunov import LyapunovResult, lyapunov_rms
from blocks.performance import PerformanceResult, UnstableError, analyze
from blocks.sensitivity import GradientResult, finite_difference_gradient, rms_gradient

__all__ += [
    "ClosedFormResult",
    "FrequencyGrid",
    "GradientResult",
    "GridSizeError",
    "LyapunovResult",
    "PerformanceError",
    "PerformanceResult",
    "TransferFunctionData",
    "UnstableError",
    "analyze",
    "closed_form_analysis",
    "finite_difference_gradient",
    "frequency_grid",
    "frequency_response",
    "lyapunov_rms",
    "rms_gradient",
]
