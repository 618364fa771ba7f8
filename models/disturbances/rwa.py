"""The RWA disturbance source block: broadband wheel-assembly spectrum plus its shaping filter.

`rwa_source` returns a `blocks.SourceBlock` whose single output port carries the six loads at the
RWA node (body frame: Fx, Fy, Fz in N; Tx, Ty, Tz in N*m). The frequency-domain engine uses the
attached spectrum exactly: it evaluates the analytic broadband PSD of the assembly at every grid
frequency (a `blocks.FunctionSpectrum`; breakpoints = all band edges, so grids include them). The
state-space realization, used by ``Diagram.to_statespace()`` and time-domain simulation, is the
fitted shaping filter (`models.disturbances.shaping`) driven by unit white noise.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from blocks import FunctionSpectrum, Port, SourceBlock
from models.disturbances.assembly import WheelAssembly
from models.disturbances.broadband import SpeedRange
from models.disturbances.reference_plant import ReferencePlant
from models.disturbances.shaping import (
    DEFAULT_REFERENCE,
    ShapingFilter,
    ShapingOptions,
    fit_shaping_filter,
)
from models.disturbances.wheel import CHANNELS
from models.dof import LOAD_UNITS

__all__ = [
    "DEFAULT_OPTIONS",
    "RWASource",
    "filter_spectrum",
    "rwa_source",
    "rwa_spectrum",
]


DEFAULT_OPTIONS = ShapingOptions()
"""Default shaping-filter options (see `ShapingOptions`)."""


class RWASource(SourceBlock):
    """`SourceBlock` of a wheel assembly; keeps the assembly and the shaping-filter fit report.

    The filter is fitted on first use (`shaping_fit`, `SourceBlock.shaping`, the filter's
    PSD): the frequency-domain engine on the exact PSD never pays for it.

    Attributes
    ----------
    assembly : WheelAssembly
        The wheels, mounts and speed range of the spectrum.
    """

    def __init__(
        self,
        name: str,
        assembly: WheelAssembly,
        port: str,
        fit: Callable[[], ShapingFilter] | None,
        rebuild,
    ) -> None:
        self.assembly = assembly
        self._fit, self._fitted = fit, None
        psd = None if fit is None else filter_spectrum(lambda: self.shaping_fit, assembly)
        super().__init__(
            name,
            Port(port, CHANNELS, LOAD_UNITS),
            rwa_spectrum(assembly),
            shaping=None if fit is None else (lambda: self.shaping_fit.statespace),
            shaping_spectrum=psd,
            parameters={
                "speed_lo_rpm": assembly.speeds.lo_rpm,
                "speed_hi_rpm": assembly.speeds.hi_rpm,
            },
            rebuild=rebuild,
        )

    @property
    def shaping_fit(self) -> ShapingFilter | None:
        """The fitted filter and its reference-plant RMS error (None without a filter)."""
        if self._fitted is None and self._fit is not None:
            self._fitted = self._fit()
        return self._fitted


def rwa_spectrum(assembly: WheelAssembly) -> FunctionSpectrum:
    """Exact broadband body-frame PSD of ``assembly`` as a `blocks.FunctionSpectrum`, with its
    ``K f^4`` bands (`WheelAssembly.power_bands`) for the closed-form analysis."""
    edges = assembly.band_edges()
    return FunctionSpectrum(
        assembly.psd,
        6,
        breakpoints=[float(e) for e in edges if e > 0.0],
        band=(float(edges[0]), float(edges[-1])),
        power_bands=assembly.power_bands(),
    )


def filter_spectrum(fit: Callable[[], ShapingFilter], assembly: WheelAssembly) -> FunctionSpectrum:
    """The shaping filter's PSD ``G G^H`` of ``assembly`` as a `blocks.FunctionSpectrum`.

    ``fit()`` gives the filter, called at each evaluation (so the fit waits for the first).
    Evaluated from the filter's factors (`ShapingFilter.analytic_psd`), O(harmonics) per
    frequency; smooth, so no breakpoints; band ``(0, inf)`` (the edge filters' tails).
    """
    return FunctionSpectrum(lambda f: fit().analytic_psd(f, assembly.mounts), 6)


def rwa_source(
    name: str = "rwa",
    assembly: WheelAssembly | None = None,
    options: ShapingOptions | None = DEFAULT_OPTIONS,
    port: str = "y",
    reference: ReferencePlant | None = DEFAULT_REFERENCE,
) -> RWASource:
    """The RWA source block.

    Parameters
    ----------
    name : str
        Block name.
    assembly : WheelAssembly, optional
        Wheels and speed range (default: three orthogonal Ithaco E-wheels, 0-3000 rpm).
    options : ShapingOptions or None
        Shaping-filter order and fit settings; None: no filter (frequency domain only).
    port : str
        Name of the output port (signals Fx, Fy, Fz, Tx, Ty, Tz).
    reference : ReferencePlant or None
        Plant on which the filter's RMS error is reported (``block.shaping_fit``); None: skip.

    Notes
    -----
    Perturbable parameters ``speed_lo_rpm`` and ``speed_hi_rpm`` (the uniform speed range);
    changing them rebuilds the spectrum and refits the filter.
    """
    assembly = WheelAssembly() if assembly is None else assembly
    fit = None if options is None else partial(fit_shaping_filter, assembly, options, reference)

    def rebuild(params: dict[str, float]) -> RWASource:
        speeds = SpeedRange(params["speed_lo_rpm"], params["speed_hi_rpm"])
        new = WheelAssembly(assembly.wheel, assembly.mounts, speeds, assembly.wheel_mass_kg)
        return rwa_source(name, new, options, port, reference)

    return RWASource(name, assembly, port, fit, rebuild)
