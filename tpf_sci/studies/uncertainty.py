"""Uncertainty analysis of the TPF SCI integrated model: distribution of each RMS output.

Uncertain parameters (`PARAMETERS`), each mapped onto the integrated diagram of
`tpf_sci.model.simulation.build_model`:

- ``modal_damping``: modal damping ratio of every flexible mode (the plant's ``zeta``);
- ``sensor_noise``: factor on the sensor-noise RMS levels (the ``sn`` source's ``level``;
  1 = half the requirements, thesis 5.2);
- ``wheel_speed_max_rpm``: upper end of the uniform wheel-speed range (the RWA source is rebuilt);
- ``truss_modulus``: truss Young's modulus, Pa. With `ReanalysisData` as the shared data (what
  `run_uncertainty` builds, ``truss_method="reduced"``), by the reduced-basis reanalysis of
  `tpf_sci.studies.trades.fe` (nominal modes and their modulus derivatives as the basis; plant and
  ACS rebuilt); with a bare model (``truss_method="full"``), the FE model is regenerated and
  re-solved for each sample: exact, and as costly as a new design.

`TPFUncertaintyModel` is the work function ``params -> {output: RMS}`` (SI units); the shared
data, broadcast once to every worker, is the nominal `tpf_sci.model.simulation.TPFModel` or a
`ReanalysisData` (or a `tpf_sci.studies.trades.modulus_points.ModulusData`, its basis rows at the
plant's nodes only, what `run_uncertainty` broadcasts) holding it with the reduced basis. Each
sample gets its own graded grid with the model's density whenever the modal content or the
disturbance band changes, so each RMS is converged: by default on a lattice shared by all
samples, with the nominal spectra tabulated once per process (`TPFUncertaintyModel`
``shared_grid``, `tpf_sci.studies.lattice`); with ``shared_grid=False`` and nominal values the
evaluation is exactly that of `run_simulation`. `TPFUncertaintyModel.gradient` gives the analytic
gradient (`blocks.sensitivity.rms_gradient`) for damping and sensor noise and central differences
for the wheel speed and the truss modulus, for first-order propagation.

The command line (`add_uncertainty_parser`, `uncertainty_main`) prints, per output, the Monte
Carlo mean and standard deviation, the first-order ones, and the probability of meeting the
requirement (Table 4.1) with its confidence interval.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from blocks.execution import Backend, make_backend
from blocks.freqgrid import ZETA_FLOOR, model_poles
from blocks.performance import analyze
from blocks.sensitivity import rms_gradient
from blocks.studies import fingerprint
from blocks.uncertainty import (
    Distribution,
    FirstOrderResult,
    MonteCarloResult,
    ProbabilityEstimate,
    UncertaintyError,
    first_order,
    monte_carlo,
    parse_distribution,
    probability_of_meeting,
)
from tpf_sci.cli.study import DEFAULT_VARIANT, PARAMETERS, add_uncertainty_parser
from tpf_sci.design.diagnose import user_terms
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import components_of, select_variant
from tpf_sci.studies.lattice import GridLattice, on_lattice
from tpf_sci.vocabulary import OUTPUTS, report_scale, requirements

__all__ = [
    "DEFAULT_VARIANT",
    "PARAMETERS",
    "ReanalysisData",
    "TPFUncertaintyModel",
    "UncertaintyReport",
    "add_uncertainty_parser",
    "run_uncertainty",
    "uncertainty_main",
]

#: Diagram parameter of each parameter with an analytic RMS gradient.
_ANALYTIC = {"modal_damping": "plant.zeta", "sensor_noise": "sn.level"}
#: Relative central-difference step of the other parameters (of the parameter value). Each side
#: is evaluated on its own converged grid, so the step must dwarf the grid's RMS error.
FD_RELATIVE_STEP = 1e-2


@dataclass(frozen=True)
class ReanalysisData:
    """Shared data with a reduced basis for the truss modulus (`tpf_sci.studies.trades.fe`).

    Attributes
    ----------
    model : TPFModel
        The nominal model.
    basis : ReanalysisBasis
        Nominal modes (to ``(1 + margin) f_max``) and their derivatives for a scale factor on
        ``truss_modulus``.
    """

    model: Any
    basis: Any

    @classmethod
    def build(cls, model: Any, margin: float | None = None, cache_dir=None) -> ReanalysisData:
        """Reduced basis of ``model`` for the truss modulus (``margin`` default
        `tpf_sci.studies.trades.fe.BASIS_MARGIN`; FE solution, sensitivities and basis cached in
        ``cache_dir``, `tpf_sci.studies.basis_cache`)."""
        from tpf_sci.studies.trades.fe import BASIS_MARGIN, reanalysis_basis

        margin = BASIS_MARGIN if margin is None else margin
        return cls(model, reanalysis_basis(model, ["truss_modulus"], margin, cache_dir=cache_dir))


def _model_of(shared: Any) -> Any:
    return shared.model if _is_reduced(shared) else shared


def _is_reduced(shared: Any) -> bool:
    """A `ReanalysisData` or a `tpf_sci.studies.trades.modulus_points.ModulusData` (model and
    basis)."""
    return isinstance(shared, ReanalysisData) or hasattr(shared, "model")


@dataclass(frozen=True)
class TPFUncertaintyModel:
    """Work function: uncertain parameters -> RMS of the 15 outputs of one variant.

    Parameters
    ----------
    variant : str
        Model variant (Table 7.3 name), default `DEFAULT_VARIANT`.
    shared_grid : bool
        A sample that needs a new grid gets a graded grid on a lattice of fixed limits (the
        nominal grid's widened by `LATTICE_WIDENING`) and spacing (the sample's lightest damping
        rounded down to a quarter octave of the nominal), and the nominal model's spectra are
        read from tables evaluated once per process on that lattice (`tpf_sci.studies.lattice`).
        False: the sample's own `frequency_grid` and spectra evaluated per sample.
    check_stability : bool
        Check each sample's closed-loop poles (`blocks.performance.analyze`); on the nominal
        model that is an eigenvalue problem of the ~1100-state ACS loop, 60 % of a sample's CPU.
    """

    variant: str = DEFAULT_VARIANT
    shared_grid: bool = True
    check_stability: bool = True

    def __post_init__(self) -> None:
        components_of(self.variant)

    def check(self, names: Sequence[str]) -> None:
        """Raise `UncertaintyError` for unknown parameters or ones the variant ignores."""
        for name in names:
            if name not in PARAMETERS:
                raise UncertaintyError(
                    f"unknown uncertain parameter {name!r}; choose from {sorted(PARAMETERS)}"
                )
        if "sensor_noise" in names and "sn" not in components_of(self.variant):
            raise UncertaintyError(
                f"sensor_noise has no effect on variant {self.variant} (no sensor noise)"
            )

    def evaluate(self, params: Mapping[str, float], shared: Any):
        """``(variant diagram, grid)`` of the model with the parameters applied.

        ``shared`` is a `TPFModel` or a `ReanalysisData` (see the module notes).
        """
        from tpf_sci.model.simulation import analysis_grid

        self.check(list(params))
        model = _model_of(shared)
        full = model.full.copy()
        if "truss_modulus" in params:
            modulus = float(params["truss_modulus"])
            if _is_reduced(shared):
                _reduced_structure(full, shared, modulus)
            else:
                model = _regenerate(model, truss_modulus=modulus)
                full = model.full.copy()
        if "modal_damping" in params:
            plant = full.block("plant")
            _require(plant, "zeta")
            full.replace(plant.with_parameters(zeta=float(params["modal_damping"])))
        if "sensor_noise" in params:
            full.replace(full.block("sn").with_parameters(level=float(params["sensor_noise"])))
        if "wheel_speed_max_rpm" in params:
            full.replace(_rwa(model, float(params["wheel_speed_max_rpm"])))
        if not set(params) - {"sensor_noise"}:
            return select_variant(full, self.variant), model.grid
        sampled = {k: float(v) for k, v in params.items() if hasattr(model.constants, k)}
        with user_terms(model.design, model.constants.replace(**sampled)):
            if not self.shared_grid:
                return select_variant(full, self.variant), analysis_grid(full, model.options)
            lattice = _lattice(model, full)
            nominal = [
                b.name for b in full.sources if b.spectrum is model.full.block(b.name).spectrum
            ]
            # a sampled noise level is the nominal noise spectrum times level^2: its table
            scaled, sn = {}, model.full.block("sn") if "sensor_noise" in params else None
            if sn is not None and sn.parameters["level"] > 0:
                ratio = float(params["sensor_noise"]) / sn.parameters["level"]
                scaled["sn"] = (sn.spectrum, ratio**2)
            full = on_lattice(full, lattice, nominal, scaled)
            return select_variant(full, self.variant), lattice.grid(full)

    def __call__(self, params: Mapping[str, float], model: Any) -> dict[str, float]:
        """RMS of each output, SI units."""
        diagram, grid = self.evaluate(params, model)
        perf = analyze(diagram, grid, modal=False, check_stability=self.check_stability)
        return dict(zip(perf.output_names, map(float, perf.rms), strict=True))

    def gradient(self, params: Mapping[str, float], model: Any) -> dict[str, dict[str, float]]:
        """d RMS / d parameter at ``params``: analytic where possible, else central differences."""
        diagram, grid = self.evaluate(params, model)
        analytic = [p for p in params if p in _ANALYTIC]
        grad: dict[str, dict[str, float]] = {o: {} for o in OUTPUTS}
        if analytic:
            g = rms_gradient(diagram, [_ANALYTIC[p] for p in analytic], grid)
            for i, out in enumerate(g.output_names):
                for k, p in enumerate(analytic):
                    grad[out][p] = float(g.d_rms[i, k])
        for p in params:
            if p in _ANALYTIC:
                continue
            h = FD_RELATIVE_STEP * abs(float(params[p]))
            up = self({**params, p: params[p] + h}, model)
            down = self({**params, p: params[p] - h}, model)
            for out in grad:
                grad[out][p] = (up[out] - down[out]) / (2 * h)
        return grad


#: Factor by which the lattice of the shared grids extends the nominal grid's limits (down and
#: up): room for the poles of the sampled modulus and damping.
LATTICE_WIDENING = 2.0
#: Steps per octave of the lattice damping (a sample's grid has at most 2**(1/4) times the
#: points of its own grid near the lightest poles).
LATTICE_STEPS_PER_OCTAVE = 4


def _lattice(model: Any, full: Any) -> GridLattice:
    """Lattice of a sample's shared grid (`TPFUncertaintyModel` ``shared_grid``)."""
    zeta = model_poles(full)[1]
    z = max(float(zeta.min()), ZETA_FLOOR) if zeta.size else model.grid.zeta_min
    steps = math.floor(LATTICE_STEPS_PER_OCTAVE * math.log2(z / model.grid.zeta_min) + 1e-9)
    f = model.grid.f_hz
    return GridLattice(
        float(f[0]) / LATTICE_WIDENING,
        float(f[-1]) * LATTICE_WIDENING,
        model.grid.zeta_min * 2.0 ** (steps / LATTICE_STEPS_PER_OCTAVE),
        model.options.points_per_bandwidth,
    )


def _reduced_structure(full: Any, shared: Any, modulus: float) -> None:
    from tpf_sci.studies.trades.fe import plant_basis, plant_modes, required_margin

    model = shared.model
    if not (math.isfinite(modulus) and modulus > 0):
        raise UncertaintyError(f"truss_modulus must be finite and > 0, got {modulus}")
    plant_b = shared.plant if hasattr(shared, "plant") else plant_basis(model, shared.basis)
    ds = modulus / model.design.truss_modulus - 1.0
    reach = plant_b.complete_to_hz / model.constants.f_max_hz - 1.0
    if ds < 0 and required_margin(1.0 + ds) > reach:
        raise UncertaintyError(
            f"truss_modulus {modulus} is {ds:.1%} off nominal, beyond the reduced basis (modes to "
            f"{plant_b.complete_to_hz:.1f} Hz): build ReanalysisData with a margin >= "
            f"{required_margin(1.0 + ds):.3f}"
        )
    modes = plant_modes(plant_b, [ds], model.constants.f_max_hz)
    inertia = np.diag(model.solution.inertia) + plant_b.d_inertia[0] * ds
    plant, acs = model.structure_blocks(modes, inertia)
    full.replace(plant)
    full.replace(acs)


def _require(block: Any, parameter: str) -> None:
    if parameter not in block.parameters:
        raise UncertaintyError(
            f"block {block.name!r} has no parameter {parameter!r} (it has "
            f"{sorted(block.parameters)}); per-mode damping cannot be perturbed uniformly"
        )


def _rwa(model: Any, hi_rpm: float):
    from tpf_sci.model.simulation import rwa_disturbance

    c = model.constants
    if not hi_rpm > c.wheel_speed_min_rpm:
        raise UncertaintyError(
            f"wheel_speed_max_rpm must exceed wheel_speed_min_rpm = {c.wheel_speed_min_rpm}, "
            f"got {hi_rpm}"
        )
    return rwa_disturbance(c.replace(wheel_speed_max_rpm=hi_rpm), model.options)


def _regenerate(model: Any, truss_modulus: float):
    from tpf_sci.model.simulation import build_model

    if not (math.isfinite(truss_modulus) and truss_modulus > 0):
        raise UncertaintyError(f"truss_modulus must be finite and > 0, got {truss_modulus}")
    with tempfile.TemporaryDirectory(prefix="tpf_uq_fe_") as tmp:
        return build_model(
            model.design.replace(truss_modulus=truss_modulus),
            model.constants,
            cmatrix=model.cmatrix,
            options=model.options,
            cache_dir=tmp,
        )


def model_fingerprint(model: Any) -> str:
    """Identity of a `TPFModel` for study keys: FE key, Cmatrix, vectors and options."""
    return fingerprint(
        {
            "fe": model.solution.key,
            "cmatrix": np.asarray(model.cmatrix.matrix, dtype=float),
            "design": model.design,
            "constants": model.constants,
            "options": repr(model.options),
            "grid": np.asarray(model.grid.f_hz, dtype=float),
        }
    )


@dataclass(frozen=True)
class UncertaintyReport:
    """Monte Carlo and first-order results with the probability of meeting each requirement.

    Attributes
    ----------
    variant : str
    monte_carlo : MonteCarloResult
    first_order : FirstOrderResult or None
    requirements : dict of str to float
        RMS requirement per output, SI.
    probability : dict of str to ProbabilityEstimate
        Monte Carlo probability of meeting each requirement, and ``"all"`` (every output at once).
    """

    variant: str
    monte_carlo: MonteCarloResult
    first_order: FirstOrderResult | None
    requirements: dict[str, float]
    probability: dict[str, ProbabilityEstimate]

    def agreement(self) -> dict[str, tuple[float, float]]:
        """Per output, (FO mean / MC mean - 1, FO std / MC std - 1)."""
        if self.first_order is None:
            return {}
        mc_mean, mc_std = self.monte_carlo.mean(), self.monte_carlo.std()
        return {
            o: (
                self.first_order.mean[o] / float(mc_mean[o]) - 1.0,
                self.first_order.std[o] / float(mc_std[o]) - 1.0 if mc_std[o] > 0 else math.nan,
            )
            for o in OUTPUTS
        }

    def to_json(self) -> dict:
        """Plain-data form (SI units)."""
        mc_mean, mc_std = self.monte_carlo.mean(), self.monte_carlo.std()
        fo = self.first_order
        rows = {}
        for o in OUTPUTS:
            p = self.probability[o]
            rows[o] = {
                "requirement": self.requirements[o],
                "mc_mean": float(mc_mean[o]),
                "mc_std": float(mc_std[o]),
                "fo_mean": None if fo is None else fo.mean[o],
                "fo_std": None if fo is None else fo.std[o],
                "p_meet": p.probability,
                "p_meet_ci": [p.low, p.high],
                "fo_p_meet": None
                if fo is None
                else fo.probability_of_meeting({o: self.requirements[o]})[o],
            }
        allp = self.probability["all"]
        return {
            "variant": self.variant,
            "n_samples": self.monte_carlo.n,
            "confidence": allp.confidence,
            "interval": allp.method,
            "outputs": rows,
            "p_meet_all": allp.probability,
            "p_meet_all_ci": [allp.low, allp.high],
        }

    def text(self) -> str:
        """A table in thesis units (nm, nrad, um)."""
        head = (
            f"Uncertainty of {self.variant}: {self.monte_carlo.n} Monte Carlo samples"
            f" ({100 * self.probability['all'].confidence:g}% {self.probability['all'].method}"
            " intervals)"
        )
        cols = f"{'output':8} {'req':>8} {'MC mean':>9} {'MC std':>9} {'FO mean':>9} {'FO std':>9}"
        lines = [head, cols + f" {'P(meet) [CI]':>24} {'FO P':>6}"]
        data = self.to_json()["outputs"]
        for o in OUTPUTS:
            r, s = data[o], report_scale(o)
            fo = [
                f"{r[k] * s:9.4g}" if r[k] is not None else f"{'-':>9}"
                for k in ("fo_mean", "fo_std")
            ]
            fop = f"{r['fo_p_meet']:6.3f}" if r["fo_p_meet"] is not None else f"{'-':>6}"
            lines.append(
                f"{o:8} {r['requirement'] * s:8.4g} {r['mc_mean'] * s:9.4g} "
                f"{r['mc_std'] * s:9.4g} {fo[0]} {fo[1]} "
                f"{r['p_meet']:8.3f} [{r['p_meet_ci'][0]:.3f}, {r['p_meet_ci'][1]:.3f}] {fop}"
            )
        lines.append(f"all outputs: P(meet) = {self.probability['all']}")
        lines.append("units: OPD and DBS in nm and um, DWT in nrad")
        return "\n".join(lines)


def run_uncertainty(
    distributions: Mapping[str, Distribution],
    n_samples: int,
    *,
    model: Any = None,
    design: DesignVector | None = None,
    constants: ConstantsVector | None = None,
    variant: str = DEFAULT_VARIANT,
    seed: int = 0,
    method: str = "random",
    backend: Backend | None = None,
    store_dir: str | None = None,
    chunk_size: int = 4,
    with_first_order: bool = True,
    confidence: float = 0.95,
    interval: str = "wilson",
    progress: bool | None = None,
    cache_dir: str | None = None,
    points_per_bandwidth: float | None = None,
    truss_method: str = "reduced",
    check_stability: bool = True,
) -> UncertaintyReport:
    """Monte Carlo (and first-order) uncertainty of every RMS output of one variant.

    Parameters
    ----------
    distributions : mapping of parameter name to Distribution
        Keys from `PARAMETERS`.
    n_samples : int
        Monte Carlo sample count.
    model : TPFModel, optional
        The nominal model; built from ``design``, ``constants`` (and ``points_per_bandwidth``,
        ``cache_dir``) when not given.
    variant, seed, method, backend, store_dir, chunk_size, progress :
        See `blocks.uncertainty.monte_carlo` (``store_dir`` makes the study resumable).
    with_first_order : bool
        Also propagate to first order with the gradients at the parameter means.
    truss_method : {"reduced", "full"}
        How a ``truss_modulus`` sample is analysed: reduced-basis reanalysis (default) or a new
        FE solve per sample.
    check_stability : bool
        Check every sample's closed-loop poles (`TPFUncertaintyModel`).
    confidence, interval :
        Confidence level and interval (``"wilson"`` or ``"clopper-pearson"``) of the
        probabilities of meeting the requirements.
    """
    func = TPFUncertaintyModel(variant, check_stability=check_stability)
    func.check(list(distributions))
    if model is None:
        from tpf_sci.model.simulation import SimulationOptions, build_model

        opts = (
            SimulationOptions()
            if points_per_bandwidth is None
            else SimulationOptions(points_per_bandwidth=points_per_bandwidth)
        )
        model = build_model(design, constants, options=opts, cache_dir=cache_dir)
    if truss_method not in ("reduced", "full"):
        raise UncertaintyError(f"truss_method must be 'reduced' or 'full', got {truss_method!r}")
    shared = model
    if "truss_modulus" in distributions and truss_method == "reduced":
        from tpf_sci.studies.trades.modulus_points import ModulusData

        # the basis rows at the plant's nodes only: megabytes to broadcast, not the full basis
        shared = ModulusData.from_reanalysis(ReanalysisData.build(model, cache_dir=cache_dir))
    mc = monte_carlo(
        func,
        distributions,
        n_samples,
        shared=shared,
        seed=seed,
        method=method,
        backend=backend,
        store_dir=store_dir,
        chunk_size=chunk_size,
        progress=progress,
        shared_fingerprint=f"{model_fingerprint(model)}:{truss_method}",
    )
    fo = (
        first_order(func, distributions, gradient=func.gradient, shared=shared)
        if (with_first_order)
        else None
    )
    reqs = requirements(model.constants)
    prob = mc.probability_of_meeting(reqs, confidence, interval)
    ratio = np.max([mc.outputs[o] / reqs[o] for o in OUTPUTS], axis=0)
    prob["all"] = probability_of_meeting(ratio, 1.0, confidence, interval)
    return UncertaintyReport(variant, mc, fo, reqs, prob)


# ---------------------------------------------------------------------------------------------
# command line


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
        if name not in PARAMETERS:
            raise UncertaintyError(
                f"unknown uncertain parameter {name!r}; choose from {sorted(PARAMETERS)}"
            )
        if name in out:
            raise UncertaintyError(f"parameter {name!r} given twice")
        out[name] = parse_distribution(dist)
    return out


def uncertainty_main(args: argparse.Namespace) -> None:
    """Run the ``uncertainty`` subcommand (arguments: see `add_uncertainty_parser`)."""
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
