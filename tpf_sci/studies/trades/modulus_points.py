"""The chapter-8 truss-modulus study of any variant, on the reduced basis, on any study backend.

Each point is a truss-modulus scale factor ``s``: the reduced eigenproblem
(`tpf_sci.studies.trades.fe.plant_modes`, on the basis rows at the plant's nodes) gives the modes,
the inertia follows to first order (exact: the truss modulus does not change the mass), the plant
and ACS are rebuilt (`TPFModel.with_structure`) and the variant is analysed on a graded grid with
the model's density, its RMS computed from the plant's modal terms (`variant_psd`: the core of
`tpf_sci.studies.explore_core`, with the far modes by their series; the engine,
`blocks.performance.analyze`, gives the same numbers to rounding and serves diagrams wired
otherwise, ``evaluator="engine"``). By default every point grades one lattice chosen for the study
(`study_lattice`, `tpf_sci.studies.lattice`: limits and spacing of the extreme points' grids),
inside its own band, and reads the source spectra from tables evaluated and checked once per
process; the RMS then differ from those on the point's own grid by less than that grid's error
estimate (measured: 4e-6 on the nominal model). The points run through `blocks.studies.run_study`,
so a process or Dask backend receives the nominal model and the basis rows (`ModulusData`,
megabytes) once per worker, and a study gives the same numbers on every backend.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from blocks.atomic import write_text_atomic
from blocks.execution import Backend, make_backend
from blocks.studies import run_study
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import OUTPUTS, components_of
from tpf_sci.studies.explore_core import EVALUATORS, variant_rms
from tpf_sci.studies.lattice import GridLattice, lattice_of, on_lattice
from tpf_sci.studies.trades.fe import (
    BASIS_MARGIN,
    PlantBasis,
    plant_basis,
    plant_modes,
    required_margin,
)
from tpf_sci.studies.trades.modulus import check_modulus_basis
from tpf_sci.vocabulary import report_scale, report_unit

__all__ = [
    "ModulusData",
    "ModulusPoint",
    "VariantModulusStudy",
    "modulus_main",
    "study_lattice",
    "variant_modulus_study",
]


@dataclass(frozen=True)
class ModulusData:
    """Shared data of a modulus study: the nominal model and its `PlantBasis`.

    Attributes
    ----------
    model : the nominal `tpf_sci.model.simulation.TPFModel`
    plant : the truss-modulus reanalysis basis cut to the plant's nodes
    """

    model: Any
    plant: PlantBasis

    @classmethod
    def from_reanalysis(cls, data: Any) -> ModulusData:
        """From a `tpf_sci.studies.uncertainty.ReanalysisData` (model and full basis)."""
        return cls(data.model, plant_basis(data.model, data.basis))


@dataclass(frozen=True)
class ModulusPoint:
    """Work function ``(scale, shared, rng) -> {"rms": (n_outputs,), "first_hz": ()}``.

    ``shared`` is a `ModulusData` of the truss modulus; RMS in SI units (m, rad), the first
    flexible mode in Hz. With a ``lattice`` (`tpf_sci.studies.lattice`, what
    `variant_modulus_study` gives) each point's graded grid is a subset of it and the source
    spectra are read from tables evaluated once per process; without, each point has its own
    grid and evaluates its spectra (as `tpf_sci.model.simulation.build_model`). ``evaluator``:
    ``"core"`` (default, `variant_psd`; the engine for a diagram it cannot evaluate, such as one
    with another disturbance source: `wiring_problem`) or ``"engine"``
    (`blocks.performance.analyze`), the same RMS to rounding.
    """

    variant: str
    lattice: GridLattice | None = None
    evaluator: str = "core"

    def __post_init__(self) -> None:
        components_of(self.variant)
        if self.evaluator not in EVALUATORS:
            raise DesignError(
                f"modulus study: evaluator must be one of {EVALUATORS}, got {self.evaluator!r}"
            )

    def diagram(self, scale: float, shared: Any) -> tuple[Any, Any]:
        """``(full diagram, modes)`` at truss-modulus scale factor ``scale``."""
        model, plant = shared.model, shared.plant
        ds = float(scale) - 1.0
        modes = plant_modes(plant, [ds], model.constants.f_max_hz)
        inertia = np.diag(model.solution.inertia) + plant.d_inertia[0] * ds
        return model.with_structure(modes, inertia).full, modes

    def __call__(self, scale: float, shared: Any, rng: Any = None) -> dict[str, np.ndarray]:
        """Analyse the variant at truss-modulus scale factor ``scale`` (``rng`` unused)."""
        from tpf_sci.model.simulation import analysis_grid

        full, modes = self.diagram(scale, shared)
        if self.lattice is None:
            grid = analysis_grid(full, shared.model.options)
        else:
            full = on_lattice(full, self.lattice, [b.name for b in full.sources])
            grid = self.lattice.grid(full)
        first_hz = np.array(modes.frequencies_hz[modes.n_rigid])
        return {
            "rms": variant_rms(full, grid, self.variant, evaluator=self.evaluator),
            "first_hz": first_hz,
        }


def study_lattice(shared: Any, scales: Sequence[float], variant: str) -> GridLattice:
    """The lattice of a modulus study: the spacing and the limits (widened by 1 %) of the own
    grids of its smallest and largest scale factors (every eigenvalue of ``K0 + ds dK`` grows
    with ``ds``, ``dK`` being positive semi-definite, so the extremes bound every point's band)."""
    from tpf_sci.model.simulation import analysis_grid

    point = ModulusPoint(variant)
    ppb = shared.model.options.points_per_bandwidth
    grids = [
        analysis_grid(point.diagram(s, shared)[0], shared.model.options)
        for s in (float(np.min(scales)), float(np.max(scales)))
    ]
    return lattice_of(grids, ppb, widening=1.01)


@dataclass(frozen=True)
class VariantModulusStudy:
    """RMS of every output of one variant versus truss-modulus scale factor.

    Attributes
    ----------
    variant : the model variant
    scales : (n,) scale factors on the nominal truss modulus
    output_names : the outputs (Table 7.4 order)
    rms : (n, n_outputs) RMS, SI units (m, rad)
    first_hz : (n,) first flexible mode, Hz
    """

    variant: str
    scales: np.ndarray
    output_names: tuple[str, ...]
    rms: np.ndarray
    first_hz: np.ndarray

    def to_json(self) -> dict:
        """Scales, first mode and the RMS per point (SI units)."""
        return {
            "variant": self.variant,
            "units": "SI: OPD and DBS in m, DWT in rad; first_hz in Hz",
            "outputs": list(self.output_names),
            "scales": self.scales.tolist(),
            "first_hz": self.first_hz.tolist(),
            "rms": self.rms.tolist(),
        }

    def write_csv(self, path: str | Path) -> None:
        """One row per scale factor: scale, first mode (Hz), RMS in nm / nrad / um; written
        atomically."""
        cols = [(report_scale(o), report_unit(o)) for o in self.output_names]
        fh = io.StringIO(newline="")
        w = csv.writer(fh)
        w.writerow(
            [
                "scale",
                "first_hz",
                *(f"{o}_{u}" for o, (_, u) in zip(self.output_names, cols, strict=True)),
            ]
        )
        for s, f1, row in zip(self.scales, self.first_hz, self.rms, strict=True):
            w.writerow(
                [
                    f"{s:.10g}",
                    f"{f1:.10g}",
                    *(f"{k * v:.10g}" for (k, _), v in zip(cols, row, strict=True)),
                ]
            )
        write_text_atomic(path, fh.getvalue())

    def text(self) -> str:
        """Each output's RMS at the ends of the range, its minimum and maximum."""
        lo, hi = self.scales[0], self.scales[-1]
        lines = [
            f"{self.variant}: RMS versus truss-modulus scale, {self.scales.size} points "
            f"over {lo:g}-{hi:g} (first mode {self.first_hz[0]:.3f}-{self.first_hz[-1]:.3f} "
            "Hz)",
            f"{'output':8} {'unit':>4} {f'at {lo:g}':>10} {f'at {hi:g}':>10} "
            f"{'min':>10} {'max':>10}",
        ]
        for k, name in enumerate(self.output_names):
            scale, unit = report_scale(name), report_unit(name)
            y = scale * self.rms[:, k]
            lines.append(
                f"{name:8} {unit:>4} {y[0]:10.4g} {y[-1]:10.4g} {y.min():10.4g} {y.max():10.4g}"
            )
        return "\n".join(lines)


def variant_modulus_study(
    shared: Any,
    scales: Sequence[float],
    variant: str,
    backend: Backend | None = None,
    chunk_size: int = 25,
    progress: bool | None = None,
    shared_grid: bool = True,
) -> VariantModulusStudy:
    """RMS of every output of ``variant`` at each truss-modulus scale factor.

    Parameters
    ----------
    shared : `ModulusData` of ``("truss_modulus",)``, complete to at
        least ``f_max / sqrt(min(scales))`` (`required_margin`)
    scales : scale factors on the nominal truss modulus
    backend : `blocks.execution` backend (default serial); the shared data go once per worker
    chunk_size : points per task
    progress : None (default): a bar on a terminal, else one line per chunk; False: none
    shared_grid : every point's grid on one lattice, spectra evaluated once per process
        (`study_lattice`, default); False: each point's own grid and spectra

    Raises
    ------
    DesignError
        A basis of other fields, or not complete far enough above f_max for the smallest scale.
    """
    scales = np.asarray(scales, float)
    check_modulus_basis(shared.plant, shared.model.constants.f_max_hz, float(scales.min()))
    func = ModulusPoint(variant, study_lattice(shared, scales, variant) if shared_grid else None)
    res = run_study(
        func,
        scales,
        shared,
        backend,
        chunk_size=chunk_size,
        progress=progress,
        shared_fingerprint="modulus-study",
    )
    return VariantModulusStudy(variant, scales, tuple(OUTPUTS), res["rms"], res["first_hz"])


def modulus_main(args: argparse.Namespace) -> None:
    """Run ``tpf-sci modulus-study`` (arguments checked by `tpf_sci.cli.modulus`)."""
    from tpf_sci.design.vector import ConstantsVector, DesignVector, load_design
    from tpf_sci.model.simulation import build_model
    from tpf_sci.studies.uncertainty import ReanalysisData

    design, constants = (
        load_design(args.design) if args.design else (DesignVector(), ConstantsVector())
    )
    lo, hi = args.range
    say = None if args.quiet else (lambda m: print(f"... {m}", file=sys.stderr, flush=True))
    model = build_model(design, constants, cache_dir=args.cache, progress=say)
    if say:
        say("reanalysis basis (cached after the first run)")
    margin = max(BASIS_MARGIN, required_margin(lo))
    shared = ModulusData.from_reanalysis(ReanalysisData.build(model, margin, cache_dir=args.cache))
    backend = make_backend(args.backend)
    try:
        study = variant_modulus_study(
            shared,
            np.linspace(lo, hi, args.points),
            args.variant,
            backend,
            args.chunk_size,
            progress=False if (args.no_progress or args.quiet) else None,
        )
    finally:
        backend.close()
    if args.out is not None:
        study.write_csv(args.out)
        print(f"wrote {args.out}", file=sys.stderr)
    print(json.dumps(study.to_json()) if args.json else study.text())
