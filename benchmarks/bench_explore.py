"""CPU time of the design explorer (issue 20): building it, one `Explorer.update` per field
kind, the stability check and the node/axis shares of the panel, against the engine on the same
design in the same run.

For each field, ``--repeat`` updates take distinct values across a range (no update is a cache
hit: the explorer keeps the last few isolator settings);
the median CPU time is printed with the worst relative difference from the reference:
`blocks.performance.analyze` of the variant at the explorer's design on its grid (what
`run_simulation` does after building the model) for block fields, and `run_simulation` with a
new FE solution (an empty cache, the same Cmatrix) for the structural scale factors (timed
once). Targets of the issue: <= 0.1 s per block-field update, <= 1 s per structural update.
The stability check (a Nyquist count, inside every update that moves the isolator, the damping
or the structure) is timed alone against the eigenvalues of the assembled loop
(`blocks.stability.StabilityChecker`), at the nominal values and at an unstable isolator. The
shares by node and axis are timed for a new output (one modal product) and after an isolator
move (the output's rows kept), against `blocks.contributions.input_contributions`.

The reduced basis of the truss and mirror moduli is read from the cache (``--cache``, default
``$TPF_SCI_CACHE`` or ``.tpf_cache``); a cold build of the nominal model's basis took 97 s CPU
here, and is reported as such if it happens.

Usage: ``python benchmarks/bench_explore.py [--small] [--repeat N] [--cache DIR]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from blocks.contributions import input_contributions
from blocks.performance import analyze
from blocks.stability import StabilityChecker, classify_poles
from tpf_sci.analysis.contributions import grouped_shares
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import OUTPUTS, select_variant
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model, run_simulation
from tpf_sci.studies.explore import Explorer
from tpf_sci.studies.explore_core import unstable_poles

VARIANT = "CL_ISO_ACS_SN_OC"
#: The range of each field's updates: ``--repeat`` distinct values across it, in turn.
VALUES = {
    "isolator_corner_hz": (5.0, 7.0),
    "isolator_damping": (0.3, 0.5),
    "oc_bandwidth_hz": (50.0, 150.0),
    "sensor_noise_scale": (2.0, 0.5),
    "modal_damping": (0.002, 0.0015),
    "truss_modulus_scale": (0.9, 1.1),
    "mirror_modulus_scale": (0.9, 1.1),
}


def cpu(fn):
    """``(result, cpu seconds, wall seconds)`` of ``fn()``."""
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def reference(explorer: Explorer, structural: bool) -> np.ndarray:
    design, constants = explorer.design()
    if structural:  # a new FE solution (empty cache; the Cmatrix does not change)
        with tempfile.TemporaryDirectory() as cache:
            result = run_simulation(
                design, constants, explorer.model.cmatrix, variants=[VARIANT], cache_dir=cache
            )
        return np.array([result.rms(VARIANT, o) for o in OUTPUTS])
    diagram = select_variant(explorer._full(), VARIANT)
    perf = analyze(diagram, explorer._grid, outputs=OUTPUTS, check_stability=False)
    return np.asarray(perf.rms)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--small", action="store_true", help="the reduced-size model of the tests")
    ap.add_argument("--repeat", type=int, default=6, help="updates timed per field")
    ap.add_argument("--cache", default=None)
    args = ap.parse_args()
    print(
        f"load {os.getloadavg()[0]:.2f} (1-min average); OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    d, c = small_model() if args.small else (DesignVector(), ConstantsVector())
    model, m_cpu, m_wall = cpu(lambda: build_model(d, c, cache_dir=args.cache))
    print(
        f"build_model (FE and Cmatrix cached): {m_cpu:.2f} s CPU, {m_wall:.2f} s wall; "
        f"grid {len(model.grid)} points, {model.solution.modes.n_modes} modes"
    )
    _, b_cpu, b_wall = cpu(lambda: Explorer(model, VARIANT, structural=False))
    print(f"Explorer(structural=False): {b_cpu:.2f} s CPU, {b_wall:.2f} s wall")
    ex, s_cpu, s_wall = cpu(lambda: Explorer(model, VARIANT, cache_dir=args.cache))
    print(
        f"Explorer (with the truss+mirror basis from the cache): {s_cpu:.2f} s CPU, "
        f"{s_wall:.2f} s wall"
    )
    print(
        f"{'field':22} {'kind':10} {'median CPU':>10} {'max CPU':>8} {'wall':>7} "
        f"{'reference CPU':>13} {'ratio':>6} {'max rel diff':>12}"
    )
    for field, (lo, hi) in VALUES.items():
        kind = ex.fields[field].kind
        times, walls = [], []
        for k in range(args.repeat):
            change = {field: lo * (hi / lo) ** (k / max(args.repeat - 1, 1))}
            _, t_c, t_w = cpu(lambda change=change: ex.update(**change))
            times.append(t_c)
            walls.append(t_w)
        structural = kind == "structural"
        ref, r_cpu, _ = cpu(lambda s=structural: reference(ex, s))
        diff = np.max(np.abs(np.array([ex.rms[o] for o in OUTPUTS]) / ref - 1))
        print(
            f"{field:22} {kind:10} {np.median(times):10.3f} {max(times):8.3f} "
            f"{np.median(walls):7.3f} {r_cpu:13.2f} {r_cpu / np.median(times):6.0f} "
            f"{diff:12.2e}"
        )
        ex.reset()
    stability(ex)
    shares(ex)
    _, i_cpu, _ = cpu(lambda: ex.figure("OPD13", contributions=False))
    print(f"first figure (imports matplotlib): {i_cpu:.2f} s CPU")
    _, f_cpu, f_wall = cpu(lambda: ex.figure("OPD13", contributions=False))
    _, g_cpu, g_wall = cpu(lambda: ex.figure("OPD13", contributions=True))
    print(
        f"figure: {f_cpu:.2f} s CPU ({f_wall:.2f} s wall); with node/axis shares "
        f"{g_cpu:.2f} s CPU ({g_wall:.2f} s wall)"
    )
    print(f"load {os.getloadavg()[0]:.2f} at the end")


def eigen_unstable(ex: Explorer) -> int:
    """Right-half-plane poles from the eigenvalues of every assembled loop of the variant."""
    diagram = select_variant(ex._full(), ex.variant)
    return sum(
        classify_poles(p, a)[0].size for p, a in StabilityChecker()._component_poles(diagram)
    )


def stability(ex: Explorer) -> None:
    """The Nyquist count alone (parts cached) and the eigenvalues, nominal and unstable."""
    for fields in ({}, {"isolator_corner_hz": 0.05, "isolator_damping": 0.01}):
        ex.reset()
        ex.update(**fields)
        full = ex._full()
        parts = ex._core_parts(full, True)
        iso = full.block("iso")
        F = parts.transfer(iso.scalar_response(ex.f_hz))[1]
        count, n_cpu, _ = cpu(lambda p=parts, i=iso, F=F: unstable_poles(p, i, F))
        eig, e_cpu, _ = cpu(lambda: eigen_unstable(ex))
        print(
            f"stability {fields or 'nominal'}: Nyquist {count} unstable pole(s) in "
            f"{n_cpu:.3f} s CPU; eigenvalues of the loops {eig} in {e_cpu:.2f} s CPU "
            f"(ratio {e_cpu / n_cpu:.0f}); explorer.stable = {ex.stable}"
        )
    ex.reset()


def shares(ex: Explorer) -> None:
    """The panel's node and axis shares: a new output, then after an isolator move."""

    def both():
        return ex.contributions("DWTx12", "node"), ex.contributions("DWTx12", "axis")

    _, new_cpu, _ = cpu(both)
    ex.update(isolator_corner_hz=7.0)
    _, kept_cpu, _ = cpu(both)
    ref, r_cpu, _ = cpu(
        lambda: input_contributions(select_variant(ex._full(), VARIANT), "cmatrix", ex._grid)
    )
    diff = 0.0
    for by in ("node", "axis"):
        engine = grouped_shares(ref, "DWTx12", by)
        diff = max([diff] + [abs(v - engine[k]) for k, v in ex.contributions("DWTx12", by).items()])
    print(
        f"node+axis shares of one output: {new_cpu:.3f} s CPU (new output), "
        f"{kept_cpu:.3f} s CPU (after an isolator move); engine split {r_cpu:.2f} s CPU; "
        f"max share difference {diff:.1e}"
    )
    ex.reset()


if __name__ == "__main__":
    main()
