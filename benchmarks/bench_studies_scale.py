"""Studies at scale (issue 15): the chapter-8 modulus study and a Monte Carlo of a variant.

Prints, in one run, with wall and CPU time (this process and its finished worker processes) and
the load average:

1. the reanalysis basis (FE solve to 1.15 f_max, Nelson sensitivities, projection): first call
   (cold with ``--cold``: an empty temporary cache) and second call (cached);
2. per point (CPU, best of 3): the reduced eigensolve alone, and one whole point (eigensolve,
   plant/ACS, grid, analysis of the variant): by the engine on its own grid with its spectra
   evaluated (the first method) and on the study's shared lattice (`tpf_sci.studies.lattice`),
   and from the plant's modal terms on the lattice (`variant_psd`, the default);
3. the N-point modulus study (default 1000 over 0.8-1.2) on ``--backend`` (default processes:2);
4. with ``--check K`` (default 5): accuracy against full re-solves (new FE solve, own grid) at K
   scale factors across the range: flexible-mode frequencies and the 15 RMS (max relative);
5. with ``--mc M`` (default 1000): a Monte Carlo of M samples (modal damping log-normal, sensor
   noise uniform, truss modulus uniform +-10 %) on the same backend, each sample on the shared
   lattice; the closed-loop stability is checked at the samples of extreme modulus and damping
   (not at every sample: see ``--mc-stability``); the probability of meeting each requirement
   with its 95 % Wilson interval.

Usage: ``python benchmarks/bench_studies_scale.py [--small] [--points N] [--backend B]
[--check K] [--cold] [--mc M] [--mc-stability]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time

import numpy as np

from blocks.execution import make_backend
from blocks.performance import analyze
from blocks.uncertainty import LogNormal, Uniform
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import OUTPUTS
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model, run_simulation
from tpf_sci.studies.trades import reduced_modes, scaled
from tpf_sci.studies.trades.fe import plant_modes, structural_solution
from tpf_sci.studies.trades.modulus_points import (
    ModulusData,
    ModulusPoint,
    study_lattice,
    variant_modulus_study,
)
from tpf_sci.studies.uncertainty import ReanalysisData, TPFUncertaintyModel
from tpf_sci.studies.uncertainty_report import run_uncertainty

VARIANT = "CL_ISO_ACS_SN_OC"


class Clock:
    """Wall and CPU time (this process plus reaped children) since construction."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), _cpu()

    def __str__(self) -> str:
        load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
        return (
            f"{time.perf_counter() - self.wall:.1f} s wall, {_cpu() - self.cpu:.1f} s CPU "
            f"(load {load})"
        )


def _cpu() -> float:
    own, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--small", action="store_true", help="the reduced-size model of the tests")
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--backend", default="processes:2")
    ap.add_argument("--check", type=int, default=5, help="full re-solves compared")
    ap.add_argument("--cold", action="store_true", help="time the basis from an empty cache")
    ap.add_argument("--mc", type=int, default=1000, help="Monte Carlo samples (0: none)")
    ap.add_argument("--mc-stability", action="store_true", help="check every sample's poles")
    args = ap.parse_args()
    d, c = small_model() if args.small else (DesignVector(), ConstantsVector())
    model = build_model(d, c)
    print(f"model: {model.solution.modes.n_modes} modes, nominal grid {len(model.grid)} points")
    with tempfile.TemporaryDirectory(prefix="bench_basis_") as tmp:
        where = tmp if args.cold else None
        clock = Clock()
        shared = ReanalysisData.build(model, cache_dir=where)
        print(
            f"basis first call ({'cold' if args.cold else 'default cache'}): {clock}; "
            f"{shared.basis.basis.size} vectors, modes to {shared.basis.complete_to_hz:.1f} Hz"
        )
        clock = Clock()
        shared = ReanalysisData.build(model, cache_dir=where)
        print(f"basis cached: {clock}")
    data = ModulusData.from_reanalysis(shared)
    scales = np.linspace(0.8, 1.2, args.points)
    per_point(model, data, scales)
    backend = make_backend(args.backend)
    clock = Clock()
    try:
        study = variant_modulus_study(data, scales, VARIANT, backend, progress=False)
    finally:
        backend.close()
    print(f"{args.points}-point modulus study of {VARIANT} on {args.backend}: {clock}")
    print(
        f"  first mode {study.first_hz[0]:.4f}-{study.first_hz[-1]:.4f} Hz; OPD13 "
        f"{1e9 * study.rms[0, 1]:.2f}-{1e9 * study.rms[-1, 1]:.2f} nm"
    )
    if args.check:
        accuracy(model, shared, study, args.check)
    if args.mc:
        monte_carlo(model, data, args)


def per_point(model, shared, scales) -> None:
    """CPU time of the reduced eigensolve and of one whole point (best of 3): by the engine on
    the point's own grid (the first method) and on the study's lattice, and from the plant's
    modal terms on the lattice (`variant_psd`, the default)."""
    lattice = study_lattice(shared, scales, VARIANT)
    points = {
        "engine, own grid": ModulusPoint(VARIANT, evaluator="engine"),
        "engine, lattice": ModulusPoint(VARIANT, lattice, "engine"),
        "core, lattice (default)": ModulusPoint(VARIANT, lattice),
    }
    points["core, lattice (default)"](1.0, shared)  # the lattice spectra, once per process
    eig, evd, times, rms = [], [], {name: [] for name in points}, {}
    for s in (0.85, 1.0, 1.15):
        t = time.process_time()
        modes = plant_modes(shared.plant, [s - 1], model.constants.f_max_hz)
        eig.append(time.process_time() - t)
        t = time.process_time()
        lam, shapes = shared.plant.basis.eigen_shapes(
            [s - 1], (2 * np.pi * model.constants.f_max_hz) ** 2, method="evd"
        )
        evd.append(time.process_time() - t)
        for name, point in points.items():
            t = time.process_time()
            rms[name] = point(s, shared)["rms"]
            times[name].append(time.process_time() - t)
    flex = slice(modes.n_rigid, modes.n_modes)
    omega = np.sqrt(lam[flex])
    signs = np.sign(np.sum(shapes * modes.shapes, axis=0))
    print(
        f"per point, CPU (load {os.getloadavg()[0]:.1f}): reduced eigensolve "
        f"{1e3 * min(eig):.0f} ms (the whole standard form by evd, every basis row "
        f"back-transformed: {1e3 * min(evd):.0f} ms, {min(evd) / min(eig):.2f}x; at 1.15 "
        f"frequencies equal to {np.max(np.abs(modes.omega[flex] / omega - 1)):.1e}, shapes to "
        f"{np.max(np.abs(modes.shapes * signs - shapes)) / np.max(np.abs(shapes)):.1e} of the "
        "largest); whole point "
        + ", ".join(f"{name} {1e3 * min(t):.0f} ms" for name, t in times.items())
    )
    engine, core = rms["engine, lattice"], rms["core, lattice (default)"]
    own = rms["engine, own grid"]
    core_vs_engine = np.max(np.abs(core / engine - 1))
    lattice_vs_own = np.max(np.abs(engine / own - 1))
    print(
        f"  at 1.15, RMS max rel: core vs engine on the lattice {core_vs_engine:.1e}, "
        f"lattice vs own grid {lattice_vs_own:.1e}"
    )


def monte_carlo(model, data, args) -> None:
    """A Monte Carlo of the variant (damping, sensor noise, truss modulus) on the backend."""
    E, zeta = model.design.truss_modulus, model.constants.modal_damping
    dists = {
        "modal_damping": LogNormal(zeta, 0.3),
        "sensor_noise": Uniform(0.5, 1.5),
        "truss_modulus": Uniform(0.9 * E, 1.1 * E),
    }
    backend = make_backend(args.backend)
    clock = Clock()
    try:
        report = run_uncertainty(
            dists,
            args.mc,
            model=model,
            variant=VARIANT,
            backend=backend,
            progress=False,
            chunk_size=10,
            with_first_order=False,
            check_stability=args.mc_stability,
        )
    finally:
        backend.close()
    print(f"{args.mc}-sample Monte Carlo of {VARIANT} on {args.backend}: {clock}")
    print(report.text())
    if not args.mc_stability:
        stability_at_extremes(report.monte_carlo, data)


def stability_at_extremes(mc, data) -> None:
    """Closed-loop poles checked at the samples of extreme modulus and of lowest damping."""
    p = mc.samples
    picks = {
        int(np.argmin(p["truss_modulus"])),
        int(np.argmax(p["truss_modulus"])),
        *map(int, np.argsort(p["modal_damping"])[:3]),
    }
    func = TPFUncertaintyModel(VARIANT)
    clock = Clock()
    for i in sorted(picks):
        diagram, grid = func.evaluate({k: float(v[i]) for k, v in p.items()}, data)
        analyze(diagram, grid, check_stability=True)  # raises UnstableError
    print(f"closed loop stable at the {len(picks)} extreme samples ({clock})")


def accuracy(model, shared, study, k: int) -> None:
    """Max relative differences from full re-solves at ``k`` scales across the range."""
    d, c = model.design, model.constants
    f_err, rms_err = [], []
    for s in np.linspace(study.scales[0], study.scales[-1], k):
        i = int(np.argmin(np.abs(study.scales - s)))
        s = float(study.scales[i])
        ds_design, ds_constants = scaled(d, c, "truss_modulus", s)
        full = structural_solution(ds_design, ds_constants, model.options.structure).modes
        red = reduced_modes(model, shared.basis, [s - 1])
        n = min(red.n_modes, full.n_modes)
        f_err.append(
            np.max(
                np.abs(
                    red.frequencies_hz[red.n_rigid : n] / full.frequencies_hz[full.n_rigid : n] - 1
                )
            )
        )
        ref = run_simulation(ds_design, ds_constants, variants=[VARIANT])
        rms = np.array([ref.rms(VARIANT, o) for o in OUTPUTS])
        rms_err.append(np.max(np.abs(study.rms[i] / rms - 1)))
        print(
            f"  scale {s:.4f}: {red.n_modes} vs {full.n_modes} modes, frequencies max rel "
            f"{f_err[-1]:.1e}, RMS max rel {rms_err[-1]:.1e}"
        )
    print(
        f"accuracy at {k} points vs full re-solves: frequencies <= {max(f_err):.1e}, "
        f"RMS <= {max(rms_err):.1e}"
    )


if __name__ == "__main__":
    main()
