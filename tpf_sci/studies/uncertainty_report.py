"""The uncertainty study of the TPF SCI model and its report: the Monte Carlo distribution of every
RMS output of one variant, first-order propagation with the analytic gradients, and the
probability of meeting each requirement (Table 4.1) with its confidence interval.

`run_uncertainty` evaluates `tpf_sci.studies.uncertainty.TPFUncertaintyModel` over the samples
(`blocks.uncertainty.monte_carlo`, any backend, resumable); `UncertaintyReport` holds the results
and prints them in thesis units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from blocks.execution import Backend
from blocks.uncertainty import (
    Distribution,
    FirstOrderResult,
    MonteCarloResult,
    ProbabilityEstimate,
    UncertaintyError,
    first_order,
    monte_carlo,
    probability_of_meeting,
)
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.variants import DEFAULT_VARIANT
from tpf_sci.studies.uncertainty import ReanalysisData, TPFUncertaintyModel, model_fingerprint
from tpf_sci.vocabulary import OUTPUTS, report_scale, requirements

__all__ = ["UncertaintyReport", "run_uncertainty"]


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
        Keys from `tpf_sci.wiring.UNCERTAIN_PARAMETERS`.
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
