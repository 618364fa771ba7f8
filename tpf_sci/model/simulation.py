"""`run_simulation`: the thesis's RunSimulation (Fig. 1-6) on the integrated TPF SCI model.

Design and constants vectors -> FE model and modes (cached) -> modal plant; optical design ->
Cmatrix (unless given); wheel data -> RWA disturbance; all blocks -> the integrated diagram ->
each requested variant analysed by the fast frequency-domain engine on one converged grid.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from blocks import Block, Diagram, FunctionSpectrum, GainBlock, SourceBlock
from blocks.freqgrid import FrequencyGrid, frequency_grid
from blocks.performance import LEAN, Detail, PerformanceResult, analyze_variants
from blocks.shaping import SOURCE_PSDS, with_shaping_spectrum
from blocks.spectra import clipped_bands
from blocks.stability import DirectoryPoleStore, StabilityChecker
from models.control import AttitudeController
from models.disturbances.assembly import WheelAssembly
from models.disturbances.broadband import SpeedRange
from models.disturbances.rwa import rwa_source
from models.disturbances.shaping import ShapingOptions
from models.filters import Isolator, OpticalControl, sensor_noise
from models.structure.eigen import Modes
from models.structure.plant import ModalPlant
from tpf_sci.design.diagnose import user_terms
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import (
    MODEL_NAMES,
    IntegratedOptions,
    attitude_controller,
    build_integrated,
    components_of,
    force_port,
    node_port,
    performance_port,
    select_variant,
)
from tpf_sci.model.sources import (
    BuildContext,
    Component,
    DisturbanceSource,
    OptionalFilter,
    added_tokens,
    node_id,
)
from tpf_sci.optics.cmatrix import Cmatrix
from tpf_sci.optics.cmatrix_cache import cached_cmatrix
from tpf_sci.structure.fe_cache import FESolution, fe_solution
from tpf_sci.structure.fe_cache import cache_dir as fe_cache_dir
from tpf_sci.structure.mode_shapes import mode_table
from tpf_sci.structure.spacecraft import Spacecraft, StructureOptions, build_spacecraft
from tpf_sci.vocabulary import OUTPUTS, sensor_noise_level
from tpf_sci.wiring import BLOCKS, BlockSpec

__all__ = [
    "RWA_SHAPING",
    "SHAPING_DECADES_ABOVE",
    "ModelResult",
    "SimulationOptions",
    "SimulationResult",
    "TPFModel",
    "analysis_grid",
    "band_limited",
    "build_model",
    "first_flexible_hz",
    "model_components",
    "run_simulation",
    "rwa_disturbance",
    "sensor_noise_levels",
    "structural_plant",
]

Progress = Callable[[str], None]

RWA_SHAPING = ShapingOptions(
    order=12,
    allpass_sections=12,
    edge="elliptic",
    ripple_db=0.05,
    attenuation_db=50.0,
    band_limit_margin=0.01,
    quadrature_low_hz=0.05,
)
"""Default RWA shaping filter of the integrated model (band limit set from ``f_max_hz``).

Elliptic upper edges of order 12 (pass band to stop band within +/-0.73 %, ripple 0.05 dB,
50 dB floor) with the band-limit edge's pass band ending at ``f_max`` (margin 1 %), 12 all-pass
sections fitted to quadrature from 0.05 Hz. Measured on the nominal TPF model: every output of
every variant within 0.7 % of the exact-PSD RMS, 1359 states (Butterworth order 12: up to 63 %,
from the 200:1 step of the PSD at the fundamental's edge, 50 Hz).
"""

SHAPING_DECADES_ABOVE = 3.0
"""Grid extent above the highest pole (decades) with ``disturbance_psd="shaping"``: the
filter's PSD has no band limit, and sensor noise through the optical control's high-pass decays
slowly (one decade leaves ~4e-3 of the RMS to the tail estimate, three 4e-5)."""


@dataclass(frozen=True)
class SimulationOptions:
    """Choices of an integrated analysis (defaults reproduce the thesis's setup).

    Attributes
    ----------
    integrated : IntegratedOptions
        ACS roll-off and damping, ACS torque path, sensor-noise corner.
    structure : StructureOptions
        Open FE modeling choices (mount geometry, centre-body attachment...).
    disturbance_band_limit : bool
        Limit the RWA spectrum to ``constants.f_max_hz`` as the thesis does ("a frequency range
        of 0-278 Hz", the same band as the modal model); default True. The shaping filter then
        stops there too (`ShapingOptions.band_limit_hz`).
    shaping : ShapingOptions or None
        The RWA shaping filter of the state-space model (`Diagram.to_statespace`, Lyapunov,
        time-domain simulation); default `RWA_SHAPING` (see there for its accuracy); None: no
        filter (frequency domain only).
    sources : tuple of DisturbanceSource
        Disturbance sources beside the wheels, each loading one node (`tpf_sci.model.sources`;
        default none).
    filters : tuple of OptionalFilter
        Optional pass-through blocks with their own variant tokens (`tpf_sci.model.sources`).
    disturbance_psd : {"exact", "shaping"}
        The RWA PSD of the frequency-domain analysis: the exact broadband PSD (default) or the
        shaping filter's PSD (the realised model, for comparison with Lyapunov).
    points_per_bandwidth : float
        Grid density: points per half-power bandwidth of the lightest-damped mode.
    cmatrix_kwargs : tuple of (str, value)
        Options passed to `tpf_sci.optics.cmatrix.compute_cmatrix` (tilt definition, chief ray...).
    """

    integrated: IntegratedOptions = field(default_factory=IntegratedOptions)
    structure: StructureOptions = field(default_factory=StructureOptions)
    disturbance_band_limit: bool = True
    shaping: ShapingOptions | None = RWA_SHAPING
    disturbance_psd: str = "exact"
    sources: tuple[DisturbanceSource, ...] = ()
    filters: tuple[OptionalFilter, ...] = ()
    points_per_bandwidth: float = 4.0
    cmatrix_kwargs: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        if self.disturbance_psd not in SOURCE_PSDS:
            raise ValueError(
                f"disturbance_psd must be one of {SOURCE_PSDS}, got {self.disturbance_psd!r}"
            )
        if self.disturbance_psd == "shaping" and self.shaping is None:
            raise ValueError("disturbance_psd='shaping' needs a shaping filter (shaping=None)")


@dataclass(frozen=True)
class ModelResult:
    """RMS of the 15 outputs of one variant (SI units) and the engine's full result."""

    name: str
    rms: dict[str, float]
    rms_error: dict[str, float]
    performance: PerformanceResult = field(repr=False)


@dataclass(frozen=True)
class TPFModel:
    """Everything the variants share: FE solution, Cmatrix, blocks, the full diagram, grid.

    The model owns its structure: the FE solution, the spacecraft it came from (`spacecraft`),
    and the two blocks a structural change reaches, the modal plant and the ACS (`plant`,
    `acs`; the ACS bandwidth follows the first flexible mode, its gains the inertia). Consumers
    read them here and never rebuild them; a re-analysis swaps them through `with_structure`.
    Every block's declaration and factory are `components` (`specs`); `rebuilt` makes one block
    anew for other design or constants values.
    """

    design: DesignVector
    constants: ConstantsVector
    options: SimulationOptions
    solution: FESolution = field(repr=False)
    cmatrix: Cmatrix = field(repr=False)
    full: Diagram = field(repr=False)
    grid: FrequencyGrid = field(repr=False)
    first_flexible_hz: float
    acs_bandwidth_hz: float

    @cached_property
    def spacecraft(self) -> Spacecraft:
        """The FE spacecraft of the design (regenerated on first access; the modes are cached)."""
        return build_spacecraft(self.design, self.constants, self.options.structure)

    @cached_property
    def mass_breakdown(self) -> dict[str, float]:
        """Mass by subsystem, kg (thesis Table 7.2)."""
        return self.spacecraft.mass_breakdown()

    @cached_property
    def mode_table(self) -> list[tuple]:
        """The first flexible modes with shape descriptions (thesis Table 7.1)."""
        return mode_table(self.spacecraft, self.solution.modes)

    @property
    def plant(self) -> ModalPlant:
        """The modal plant block ``plant`` of the full diagram."""
        return self.full.block("plant")

    @property
    def acs(self) -> AttitudeController:
        """The ACS block ``acs`` of the full diagram."""
        return self.full.block("acs")

    @property
    def components(self) -> tuple[Component, ...]:
        """Every block's declaration and factory, built-in and added (`model_components`)."""
        return model_components(self.options)

    @property
    def specs(self) -> tuple[BlockSpec, ...]:
        """Every block's declaration (`tpf_sci.wiring.BlockSpec`), built-in and added."""
        return tuple(c.spec for c in self.components)

    def rebuilt(
        self,
        name: str,
        design: DesignVector | None = None,
        constants: ConstantsVector | None = None,
    ) -> Block:
        """Block ``name`` rebuilt by its factory from other vectors (default the model's), on the
        model's FE solution and Cmatrix (for fields the block reads non-structurally)."""
        comp = next((c for c in self.components if c.spec.name == name), None)
        if comp is None:
            raise KeyError(f"no block {name!r}; the model has {[s.name for s in self.specs]}")
        context = BuildContext(
            design or self.design,
            constants or self.constants,
            self.options,
            self.solution,
            self.cmatrix.matrix,
        )
        return comp.make(context)

    def variant(self, name: str) -> Diagram:
        """The diagram of one variant (Table 7.3 name or any canonical combination)."""
        return select_variant(self.full, name, added_tokens(self.options))

    def structure_blocks(
        self, modes: Modes, inertia: Sequence[float]
    ) -> tuple[ModalPlant, AttitudeController]:
        """The plant and ACS of this model for other modes and inertia (kg m^2, principal).

        The plant keeps the model's nodes and damping; the ACS its options, with the bandwidth
        ``acs_bandwidth_factor`` times the first flexible mode of ``modes``.
        """
        plant = ModalPlant(
            "plant",
            modes,
            self.plant.input_nodes,
            self.plant.output_nodes,
            self.constants.modal_damping,
        )
        bandwidth = self.design.acs_bandwidth_factor * first_flexible_hz(modes)
        return plant, attitude_controller(inertia, bandwidth, self.options.integrated)

    def with_structure(
        self, modes: Modes, inertia: Sequence[float], solution: FESolution | None = None
    ) -> TPFModel:
        """This model with the plant and ACS of other modes and inertia (the grid is kept).

        ``solution``, if given, replaces the FE solution too (a new solve of the same design).
        """
        plant, acs = self.structure_blocks(modes, inertia)
        full = self.full.copy()
        full.replace(plant)
        full.replace(acs)
        return replace(
            self,
            solution=self.solution if solution is None else solution,
            full=full,
            first_flexible_hz=first_flexible_hz(modes),
            acs_bandwidth_hz=acs.parameters["bandwidth_hz"],
        )


@dataclass(frozen=True)
class SimulationResult:
    """Result of `run_simulation`.

    ``timings_s`` holds the wall seconds of ``"model"`` (FE solution, Cmatrix, blocks, grid)
    and ``"variants"`` (all variants, analysed together).
    """

    model: TPFModel
    results: dict[str, ModelResult]
    timings_s: dict[str, float]

    def rms(self, variant: str, output: str) -> float:
        """RMS of one output of one variant, SI units."""
        return self.results[variant].rms[output]


def first_flexible_hz(modes: Modes) -> float:
    """Frequency of the first flexible (non-rigid) mode, Hz."""
    return float(modes.frequencies_hz[modes.n_rigid])


def structural_plant(
    modes: Modes,
    critical_nodes: Mapping[str, int],
    constants: ConstantsVector,
    specs: Sequence[BlockSpec] = BLOCKS,
) -> ModalPlant:
    """The modal plant ``plant``: loads in at each source's node (an input port named after the
    source: ``rwa`` for the wheels), motions out at the critical nodes.

    Parameters
    ----------
    modes : Modes
        Mass-normalised modes with shapes at (at least) the nodes used.
    critical_nodes : mapping of str to int
        Node id of ``rwa``, ``bus`` and every name of `tpf_sci.design.layout.CRITICAL_NODES`.
    constants : ConstantsVector
        ``modal_damping``, the damping ratio of every mode.
    specs : sequence of BlockSpec
        The declarations of the model (`model_components`); each ``source`` names its node.
    """
    loads = {s.name: node_id(s, critical_nodes) for s in specs if s.kind == "source"}
    return ModalPlant(
        "plant",
        modes,
        inputs=loads,
        outputs={name: critical_nodes[name] for name in (*CRITICAL_NODES, "bus")},
        damping=constants.modal_damping,
    )


def sensor_noise_levels(constants: ConstantsVector) -> np.ndarray:
    """Sensor-noise RMS per performance output, SI (half the requirements, thesis 5.2)."""
    return np.array([sensor_noise_level(constants, name) for name in OUTPUTS])


def band_limited(source: SourceBlock, f_max_hz: float) -> SourceBlock:
    """The source with its spectrum set to zero above ``f_max_hz`` (a breakpoint of the grid)."""
    spectrum = source.spectrum
    # the wrapper checks the PSD matrices: a function spectrum inside is evaluated unchecked
    inner = spectrum.func if isinstance(spectrum, FunctionSpectrum) else spectrum

    def limited(f: np.ndarray) -> np.ndarray:
        return inner(f) * (f <= f_max_hz)[:, None, None]

    lo, hi = spectrum.band
    breaks = [b for b in spectrum.breakpoints if b < f_max_hz] + [f_max_hz]
    bands = spectrum.power_bands
    bands = None if bands is None else clipped_bands(bands, 0.0, f_max_hz)
    return SourceBlock(
        source.name,
        source.outputs[0],
        FunctionSpectrum(limited, spectrum.size, breaks, (lo, min(hi, f_max_hz)), bands),
        (lambda: source.shaping) if source.has_statespace else None,
        shaping_spectrum=source.shaping_spectrum,
    )


def rwa_disturbance(
    constants: ConstantsVector,
    options: SimulationOptions | None = None,
    assembly: WheelAssembly | None = None,
) -> SourceBlock:
    """The RWA source block ``rwa`` of the integrated model: its PSD and shaping filter.

    Parameters
    ----------
    constants : ConstantsVector
        Wheel speed range, wheel mass and ``f_max_hz`` (the band limit).
    options : SimulationOptions, optional
        ``disturbance_band_limit`` decides whether the PSD (and the filter) stop at
        ``f_max_hz``; ``shaping`` gives the filter; ``disturbance_psd`` whether the source's
        spectrum is the exact PSD or the filter's (`blocks.shaping.with_shaping_spectrum`).
    assembly : WheelAssembly, optional
        Wheels and mounts; default three orthogonal E-wheels over the constants' speed range.
    """
    options = options or SimulationOptions()
    if assembly is None:
        assembly = WheelAssembly(
            speeds=SpeedRange(constants.wheel_speed_min_rpm, constants.wheel_speed_max_rpm),
            wheel_mass_kg=constants.wheel_mass,
        )
    shaping = options.shaping
    if shaping is not None and options.disturbance_band_limit:
        shaping = replace(shaping, band_limit_hz=constants.f_max_hz)
    rwa = rwa_source("rwa", assembly, options=shaping, reference=None)
    if options.disturbance_psd == "shaping":
        return with_shaping_spectrum(rwa)
    return band_limited(rwa, constants.f_max_hz) if options.disturbance_band_limit else rwa


def model_components(options: SimulationOptions | None = None) -> tuple[Component, ...]:
    """Every block of the integrated model: the built-in ones (`tpf_sci.wiring.BLOCKS`, each with
    its factory) and the added sources and filters of ``options``, in that order."""
    options = options or SimulationOptions()
    builtin = tuple(Component(spec, _FACTORIES[spec.name]) for spec in BLOCKS)
    return (*builtin, *options.sources, *options.filters)


def _plant(c: BuildContext) -> ModalPlant:
    specs = [comp.spec for comp in model_components(c.options)]
    return structural_plant(c.solution.modes, c.solution.critical_nodes, c.constants, specs)


def _acs(c: BuildContext) -> AttitudeController:
    bandwidth = c.design.acs_bandwidth_factor * first_flexible_hz(c.solution.modes)
    return attitude_controller(np.diag(c.solution.inertia), bandwidth, c.options.integrated)


def _cmatrix(c: BuildContext) -> GainBlock:
    nodes = [node_port(n) for n in CRITICAL_NODES]
    return GainBlock("cmatrix", c.cmatrix, nodes, [performance_port("y")])


def _sensor_noise(c: BuildContext) -> Block:
    corner = c.options.integrated.sensor_noise_corner_hz or c.design.oc_bandwidth_hz
    return sensor_noise("sn", performance_port("noise"), sensor_noise_levels(c.constants), corner)


def _isolator(c: BuildContext) -> Isolator:
    d = c.design
    return Isolator(
        "iso", force_port("u"), force_port("y"), d.isolator_corner_hz, d.isolator_damping
    )


#: Factory of each built-in block of `tpf_sci.wiring.BLOCKS`.
_FACTORIES: dict[str, Callable[[BuildContext], Block]] = {
    "rwa": lambda c: rwa_disturbance(c.constants, c.options),
    "plant": _plant,
    "cmatrix": _cmatrix,
    "iso": _isolator,
    "acs": _acs,
    "sn": _sensor_noise,
    "oc": lambda c: OpticalControl(
        "oc", performance_port("u"), performance_port("y"), c.design.oc_bandwidth_hz
    ),
}


def build_model(
    design: DesignVector | None = None,
    constants: ConstantsVector | None = None,
    cmatrix: Cmatrix | None = None,
    options: SimulationOptions | None = None,
    cache_dir: str | Path | None = None,
    progress: Progress | None = None,
) -> TPFModel:
    """FE solution (cached), Cmatrix, blocks and the full integrated diagram of a design.

    Every block, built-in or added, comes from its `Component` (`model_components`) and is
    wired from its declaration (`tpf_sci.model.integrated.build_integrated`).
    """
    design = design or DesignVector()
    constants = constants or ConstantsVector()
    options = options or SimulationOptions()
    say = progress or (lambda _msg: None)
    say("finite-element model and modes")
    solution = fe_solution(design, constants, options.structure, cache_dir)
    if cmatrix is None:
        say("optical sensitivity matrix (ray trace)")
        cmatrix = cached_cmatrix(design, constants, cache_dir, **dict(options.cmatrix_kwargs))
    context = BuildContext(design, constants, options, solution, cmatrix.matrix)
    components = model_components(options)
    blocks = {comp.spec.name: comp.make(context) for comp in components}
    full = build_integrated(blocks, [comp.spec for comp in components], options.integrated)
    with user_terms(design, constants):
        grid = analysis_grid(full, options)
    return TPFModel(
        design=design,
        constants=constants,
        options=options,
        solution=solution,
        cmatrix=cmatrix,
        full=full,
        grid=grid,
        first_flexible_hz=first_flexible_hz(solution.modes),
        acs_bandwidth_hz=blocks["acs"].parameters["bandwidth_hz"],
    )


def analysis_grid(full: Diagram, options: SimulationOptions) -> FrequencyGrid:
    """The frequency grid of the variants of ``full`` (also after parameter changes).

    With the exact RWA PSD the RWA filter's poles are no grid features
    (`blocks.freqgrid.model_poles`): the grid is the one of the model without a filter. With
    the filter's PSD they are, and the grid reaches `SHAPING_DECADES_ABOVE` decades above the
    highest pole.
    """
    wide = {"decades_above": SHAPING_DECADES_ABOVE} if options.disturbance_psd == "shaping" else {}
    return frequency_grid(full, points_per_bandwidth=options.points_per_bandwidth, **wide)


def run_simulation(
    design: DesignVector | None = None,
    constants: ConstantsVector | None = None,
    cmatrix: Cmatrix | None = None,
    variants: Sequence[str] = MODEL_NAMES,
    options: SimulationOptions | None = None,
    cache_dir: str | Path | None = None,
    progress: Progress | None = None,
    detail: Detail = LEAN,
) -> SimulationResult:
    """RMS of all 15 outputs for each requested variant (thesis ``RunSimulation``).

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector, optional
        Default: the thesis's nominal values.
    cmatrix : Cmatrix, optional
        Optical sensitivity matrix; computed by ray tracing when not given (it depends only on
        the optical design).
    variants : sequence of str
        Model names (Table 7.3 or any canonical combination); default all twelve.
    options : SimulationOptions, optional
    cache_dir : path, optional
        FE cache directory (default ``$TPF_SCI_CACHE`` or ``./.tpf_cache``).
    progress : callable, optional
        Called with a short message before each long step.
    detail : Detail
        Extras computed now for every variant (default none; each result computes its
        cross-spectra, transfer data and mode contributions on first access otherwise).

    Returns
    -------
    SimulationResult
        Per variant: RMS and error estimate of every output (SI units), the engine's result
        (auto-PSDs, cumulative variance; on request modal contributions, transfer functions);
        and the model (mass breakdown, modes, Cmatrix, grid). The variants are analysed
        together (`blocks.performance.analyze_variants`): shared blocks are evaluated once.
    """
    for name in variants:
        components_of(name, added_tokens(options or SimulationOptions()))
    timings: dict[str, float] = {}
    start = time.perf_counter()
    model = build_model(design, constants, cmatrix, options, cache_dir, progress)
    timings["model"] = time.perf_counter() - start
    if progress:
        progress(f"{len(variants)} variant(s) on {len(model.grid)} frequencies")
    start = time.perf_counter()
    checker = StabilityChecker(DirectoryPoleStore(fe_cache_dir(cache_dir)))
    perfs = analyze_variants(
        {name: model.variant(name) for name in variants},
        model.grid,
        detail=detail,
        stability=checker,
    )
    timings["variants"] = time.perf_counter() - start
    results = {
        name: ModelResult(
            name,
            dict(zip(perf.output_names, map(float, perf.rms), strict=True)),
            dict(zip(perf.output_names, map(float, perf.rms_error), strict=True)),
            perf,
        )
        for name, perf in perfs.items()
    }
    return SimulationResult(model, results, timings)
