"""Uncertainty analysis of the TPF SCI integrated model: distribution of each RMS output.

Uncertain parameters (`tpf_sci.wiring.UNCERTAIN_PARAMETERS`), each mapped onto the integrated
diagram of `tpf_sci.model.simulation.build_model`:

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

The study (Monte Carlo and first-order propagation, probabilities of meeting the requirements) is
`tpf_sci.studies.uncertainty_report.run_uncertainty`; the command line
`tpf_sci.cli.run_uncertainty`.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from blocks.freqgrid import ZETA_FLOOR, model_poles
from blocks.sensitivity import rms_gradient
from blocks.studies import fingerprint
from blocks.uncertainty import UncertaintyError
from tpf_sci.design.diagnose import user_terms
from tpf_sci.model.integrated import components_of, select_variant
from tpf_sci.model.variants import DEFAULT_VARIANT
from tpf_sci.studies.explore_core import EVALUATORS, variant_rms
from tpf_sci.studies.lattice import GridLattice, on_lattice
from tpf_sci.vocabulary import OUTPUTS
from tpf_sci.wiring import BLOCKS, UNCERTAIN_PARAMETERS, readers

__all__ = ["ReanalysisData", "TPFUncertaintyModel", "model_fingerprint"]

#: Fields sampled as a block parameter in place (`tpf_sci.wiring.BlockSpec.parameters`).
_IN_PLACE = {f: (b.name, p) for b in BLOCKS for f, p in b.parameters.items()}
#: The sensor-noise source (its ``level`` is the factor ``sensor_noise``).
_NOISE = next(b.name for b in BLOCKS if b.kind == "noise")
#: Diagram parameter of each parameter with an analytic RMS gradient.
_ANALYTIC = {f: f"{b}.{p}" for f, (b, p) in _IN_PLACE.items()} | {"sensor_noise": f"{_NOISE}.level"}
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
        Model variant (Table 7.3 name), default `tpf_sci.model.variants.DEFAULT_VARIANT`.
    shared_grid : bool
        A sample that needs a new grid gets a graded grid on a lattice of fixed limits (the
        nominal grid's widened by `LATTICE_WIDENING`) and spacing (the sample's lightest damping
        rounded down to a quarter octave of the nominal), and the nominal model's spectra are
        read from tables evaluated once per process on that lattice (`tpf_sci.studies.lattice`).
        False: the sample's own `frequency_grid` and spectra evaluated per sample.
    check_stability : bool
        Check each sample's closed loop: an unstable one raises `blocks.stability.UnstableError`.
        With the core evaluator, by the Nyquist count of the attitude loop's return difference
        (`tpf_sci.studies.explore_core.unstable_poles`; the eigenvalues of the assembled loops,
        `blocks.performance.analyze`, where that count is undecided); with the engine, by those
        eigenvalues (on the nominal model an eigenproblem of the ~1100-state ACS loop, 60 % of a
        sample's CPU).
    evaluator : str
        ``"core"`` (default): the RMS from the plant's modal terms
        (`tpf_sci.studies.explore_core.variant_psd`), or the engine's for a diagram the core
        cannot evaluate (another disturbance source: `explore_core.wiring_problem`);
        ``"engine"``: `blocks.performance.analyze` of the variant. The same RMS to rounding.
    """

    variant: str = DEFAULT_VARIANT
    shared_grid: bool = True
    check_stability: bool = True
    evaluator: str = "core"

    def __post_init__(self) -> None:
        components_of(self.variant)
        if self.evaluator not in EVALUATORS:
            raise UncertaintyError(f"evaluator must be one of {EVALUATORS}, got {self.evaluator!r}")

    def check(self, names: Sequence[str]) -> None:
        """Raise `UncertaintyError` for unknown parameters or ones the variant ignores."""
        for name in names:
            if name not in UNCERTAIN_PARAMETERS:
                raise UncertaintyError(
                    f"unknown uncertain parameter {name!r}; "
                    f"choose from {sorted(UNCERTAIN_PARAMETERS)}"
                )
        if "sensor_noise" in names and _NOISE not in components_of(self.variant):
            raise UncertaintyError(
                f"sensor_noise has no effect on variant {self.variant} (no sensor noise)"
            )

    def evaluate(self, params: Mapping[str, float], shared: Any):
        """``(variant diagram, grid)`` of the model with the parameters applied.

        ``shared`` is a `TPFModel` or a `ReanalysisData` (see the module notes).
        """
        full, grid = self.applied(params, shared)
        return select_variant(full, self.variant), grid

    def applied(self, params: Mapping[str, float], shared: Any):
        """``(integrated diagram, grid)`` with the parameters applied (every block enabled)."""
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
        for name in set(params) & set(_IN_PLACE):
            block, parameter = _IN_PLACE[name]
            _require(full.block(block), parameter)
            full.replace(full.block(block).with_parameters(**{parameter: float(params[name])}))
        if "sensor_noise" in params:
            full.replace(full.block(_NOISE).with_parameters(level=float(params["sensor_noise"])))
        if "wheel_speed_max_rpm" in params:
            _rebuild_readers(
                full, model, "wheel_speed_max_rpm", float(params["wheel_speed_max_rpm"])
            )
        if not set(params) - {"sensor_noise"}:
            return full, model.grid
        sampled = {k: float(v) for k, v in params.items() if hasattr(model.constants, k)}
        with user_terms(model.design, model.constants.replace(**sampled)):
            if not self.shared_grid:
                return full, analysis_grid(full, model.options)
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
            return full, lattice.grid(full)

    def __call__(self, params: Mapping[str, float], model: Any) -> dict[str, float]:
        """RMS of each output, SI units."""
        full, grid = self.applied(params, model)
        rms = variant_rms(
            full, grid, self.variant, evaluator=self.evaluator, check_stability=self.check_stability
        )
        return dict(zip(OUTPUTS, map(float, rms), strict=True))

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


def _rebuild_readers(full: Any, model: Any, name: str, value: float) -> None:
    """Rebuild in ``full`` every block that reads constants field ``name`` (the description,
    `tpf_sci.wiring.readers`) with it set to ``value`` (the wheels for the speed range)."""
    try:
        constants = model.constants.replace(**{name: value})
        rebuilt = [model.rebuilt(b.name, constants=constants) for b in readers(name, model.specs)]
    except ValueError as e:
        raise UncertaintyError(f"{name} = {value}: {e}") from e
    for block in rebuilt:
        full.replace(block)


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
