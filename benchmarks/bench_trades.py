"""Timing of the trades (issue 8), all methods in the same run.

1. A 100-point isolator-corner sweep with `TradeEvaluator` (one cached cut, gradients at every
   point) versus independent `run_simulation` calls (timed on a sample and extrapolated).
2. The 1000-point truss-modulus sweep with the reduced basis (timed on a sample) versus full FE
   re-solves (one timed, extrapolated).

3. With ``--iso M``: the M x M isoperformance grid of the notebook (isolator corner 1-25 Hz x
   optical-control bandwidth 10-200 Hz, with gradients) by `CoreTrades` against the
   `TradeEvaluator` path on a sample of its points (CPU and wall time per point, the largest
   differences).

4. With ``--modulus N``: the chapter-8 study itself (N points over 0.8-1.2, reduced basis, RWA
   and white noise, exact closed-form RMS and the fine/half/coarse grids, or with ``--ppb 0``
   the exact RMS alone) and its swing summary.

Usage: ``python benchmarks/bench_trades.py [--small] [--sample N] [--iso M] [--modulus N
[--out CSV]]``;
``--small`` uses the reduced-size model of the tests (n_bays 8, mesh_res 1, f_max 20 Hz).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from blocks.atomic import write_atomic
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model, run_simulation
from tpf_sci.studies.trades import (
    CoreTrades,
    TradeEvaluator,
    follow_contour,
    reanalysis_basis,
    reduced_modes,
    scaled,
)
from tpf_sci.studies.trades.block_trades import BLOCK_FIELDS
from tpf_sci.studies.trades.fe import structural_solution

VARIANT = "CL_ISO_ACS_SN_OC"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--sample", type=int, default=3, help="run_simulation calls timed")
    ap.add_argument("--modulus", type=int, default=0, help="run the modulus study, N points")
    ap.add_argument("--iso", type=int, default=0, help="time the M x M isoperformance grid")
    ap.add_argument("--sweep-only", action="store_true", help="only the isolator sweep timing")
    ap.add_argument("--out", default=None, help="CSV file for the modulus study")
    ap.add_argument(
        "--ppb", type=float, default=4.0, help="fine-grid points per bandwidth (0: exact only)"
    )
    args = ap.parse_args()
    if args.small:
        d, c = small_model()
    else:
        d, c = DesignVector(), ConstantsVector()
    model = build_model(d, c)
    print(f"grid {len(model.grid)} points, {model.solution.modes.n_modes} modes")
    if args.modulus:
        modulus(model, args.modulus, args.ppb, args.out)
        return
    if args.iso:
        iso_grid(model, args.iso, args.sample)
        return
    corners = np.linspace(1, 25, 100)
    t = time.perf_counter()
    ev = TradeEvaluator(model, VARIANT, ["isolator_corner_hz"])
    t_cut = time.perf_counter() - t
    t = time.perf_counter()
    for corner in corners:
        ev([corner])
    t_sweep = time.perf_counter() - t
    t = time.perf_counter()
    t_analysis, worst = 0.0, 0.0
    for corner in corners[: args.sample]:
        # the FE cache keys on structural fields only: these calls reuse the modes
        res = run_simulation(d.replace(isolator_corner_hz=float(corner)), c, variants=[VARIANT])
        t_analysis += res.timings_s["variants"] / args.sample
        ref = np.array([res.rms(VARIANT, o) for o in ev.output_names])
        worst = max(worst, float(np.max(np.abs(ev([corner], gradient=False)[0] / ref - 1))))
    t_run = (time.perf_counter() - t) / args.sample
    print(
        f"sweep path: {'scalar filter' if ev.sweep.uses_scalar_path else 'general'}; max "
        f"relative RMS difference from run_simulation {worst:.1e}"
    )
    print(
        f"run_simulation analysis step alone {t_analysis:.2f} s/call -> ratio "
        f"{100 * t_analysis / (t_cut + t_sweep):.1f}x"
    )
    print(
        f"isolator sweep: cut {t_cut:.2f} s + 100 points {t_sweep:.2f} s (with gradients); "
        f"run_simulation {t_run:.2f} s/call -> 100 calls {100 * t_run:.1f} s; "
        f"ratio {100 * t_run / (t_cut + t_sweep):.1f}x"
    )
    if args.sweep_only:
        return
    t = time.perf_counter()
    basis = reanalysis_basis(model, ["truss_modulus"])
    t_basis = time.perf_counter() - t
    scales = np.linspace(0.8, 1.2, 1000)
    t = time.perf_counter()
    for s in scales[:: 1000 // 20]:
        reduced_modes(model, basis, [s - 1])
    t_red = (time.perf_counter() - t) / 20
    t = time.perf_counter()
    # the sample is the study's softest point, where modes enter the band from above f_max
    full = structural_solution(
        *scaled(d, c, "truss_modulus", 0.8), model.options.structure, "sparse"
    ).modes
    t_full = time.perf_counter() - t
    red = reduced_modes(model, basis, [-0.2])
    n = min(red.n_modes, full.n_modes)
    err = np.max(np.abs(red.frequencies_hz[6:n] / full.frequencies_hz[6:n] - 1))
    print(
        f"modulus sweep: basis {basis.basis.size} vectors built in {t_basis:.1f} s; reduced "
        f"solve {t_red:.3f} s/point -> 1000 points {t_basis + 1000 * t_red:.0f} s; full FE "
        f"re-solve {t_full:.1f} s/point -> 1000 points {1000 * t_full:.0f} s; ratio "
        f"{1000 * t_full / (t_basis + 1000 * t_red):.1f}x (eigen-solutions only); at 0.8x "
        f"{red.n_modes} vs {full.n_modes} modes, max frequency error {err:.1e}"
    )


def _timed(fn, *args):
    """``(result, cpu s, wall s)`` of one call."""
    c, w = time.process_time(), time.perf_counter()
    out = fn(*args)
    return out, time.process_time() - c, time.perf_counter() - w


def iso_grid(model, m: int, sample: int) -> None:
    """The M x M isoperformance grid by `CoreTrades`, against `TradeEvaluator` on ``sample``
    of its points (same run)."""
    corners, bws = np.geomspace(1, 25, m), np.geomspace(10, 200, m)
    core, c_setup, w_setup = _timed(CoreTrades, model, VARIANT, BLOCK_FIELDS, model.grid)
    (rms, d), c_grid, w_grid = _timed(core.grid_values, corners, bws)
    old, c_cut, w_cut = _timed(TradeEvaluator, model, VARIANT, BLOCK_FIELDS, model.grid)
    rng = np.random.default_rng(0)
    picks = [(int(i), int(j)) for i, j in rng.integers(0, m, size=(sample, 2))]
    c_old = w_old = 0.0
    err_rms = err_d = 0.0
    for i, j in picks:
        (r0, d0), c, w = _timed(old, [corners[i], bws[j]])
        c_old, w_old = c_old + c / sample, w_old + w / sample
        err_rms = max(err_rms, float(np.max(np.abs(rms[i, j] / r0 - 1))))
        err_d = max(err_d, float(np.max(np.abs(d[i, j] - d0) / np.abs(d0).max(axis=0))))
    (_, _), c_pt, w_pt = _timed(core, [corners[1], bws[1]])
    n = m * m
    print(f"load {os.getloadavg()[0]:.2f}; {len(core.f_hz)} frequencies")
    print(
        f"iso grid {m}x{m} by CoreTrades: setup {c_setup:.2f} s CPU ({w_setup:.2f} s wall) + "
        f"grid {c_grid:.2f} s CPU ({w_grid:.2f} s wall) = {(c_setup + c_grid) / n:.4f} s CPU "
        f"per point; one point alone {c_pt:.3f} s CPU ({w_pt:.3f} s wall)"
    )
    print(
        f"TradeEvaluator: cut {c_cut:.2f} s CPU ({w_cut:.2f} s wall), {c_old:.2f} s CPU "
        f"({w_old:.2f} s wall) per point over {sample} points -> grid "
        f"{c_cut + n * c_old:.0f} s CPU; ratio {(c_cut + n * c_old) / (c_setup + c_grid):.0f}x "
        f"(grid), {c_old / c_pt:.0f}x (one point)"
    )
    print(f"max relative difference: RMS {err_rms:.1e}, gradient {err_d:.1e}")
    k = core.output_names.index("OPD13")
    level = float(np.sqrt(rms[..., k].min() * rms[..., k].max()))
    calls = []

    def counted(values, gradient=True):
        calls.append(1)
        return core(values, gradient)

    counted.output_names = core.output_names
    start = [5.0, float(np.sqrt(10 * 200))]
    bounds = [(1, 25), (10, 200)]
    path, c_path, w_path = _timed(follow_contour, counted, "OPD13", level, start, bounds, 0.1, 60)
    print(
        f"OPD13 contour at {level:.3e}: {len(path.points)} points, {len(calls)} evaluations in "
        f"{c_path:.1f} s CPU ({w_path:.1f} s wall), {c_path / len(calls):.3f} s CPU each"
    )


def modulus(model, n: int, ppb: float, out: str | None) -> None:
    """The chapter-8 study on the reduced basis, with its grid-convergence summary."""
    from blocks.freqgrid import frequency_grid
    from tpf_sci.studies.trades import edge_crossings, modulus_study, swing_summary

    t = time.perf_counter()
    basis = reanalysis_basis(model, ["truss_modulus"])
    print(
        f"basis modes to {basis.complete_to_hz:.1f} Hz, sensitivities + basis "
        f"({basis.basis.size} vectors): {time.perf_counter() - t:.0f} s"
    )
    grid = None  # ppb 0: the exact (closed-form) RMS alone
    if ppb > 0:
        grid = frequency_grid(
            model.variant("OL"),
            points_per_bandwidth=ppb,
            f_min=0.05,
            f_max=model.constants.f_max_hz * 1.0001,
            grading=None,  # regular: a grid graded for the nominal modes misses moved ones
        )
    t, cpu = time.perf_counter(), time.process_time()
    band = (0.05, model.constants.f_max_hz * 1.0001)  # the grid's ends, with or without it
    study = modulus_study(model, basis, np.linspace(0.8, 1.2, n), grid, band=band)
    print(
        f"{n} points: {time.perf_counter() - t:.0f} s wall, {time.process_time() - cpu:.0f} s "
        f"CPU (load {os.getloadavg()[0]:.1f}), grids {study.grid_sizes}, exact band "
        f"{study.band_hz[0]}-{study.band_hz[1]:.4f} Hz"
    )
    if out:
        save_study(study, out)
    y = study.rms["rwa"]["exact"][:, 1]
    typical = np.median(np.abs(y[20:] / y[:-20] - 1))
    print(
        f"OPD13 rwa exact: crossings of band edges by modes with >= 1% of the variance (RMS "
        f"change over +-10 steps; median change over 20 steps anywhere {typical:.2%}):"
    )
    crossings = edge_crossings(study, model.full.block("rwa").spectrum.breakpoints)
    if out:
        from tpf_sci.studies.trades.plots import plot_modulus_study

        plot_modulus_study(study.scales, study.rms, crossings=crossings).savefig(
            Path(out).with_suffix(".png"), dpi=120
        )
    for c in crossings:
        print(
            f"  scale {c.scale:.4f}: mode {c.mode_hz:.3f} Hz crosses {c.edge_hz:.1f} Hz, share "
            f"{c.share:.1%}, RMS change {c.rms_change:+.2%}"
        )
    for (dist, key), v in swing_summary(study).items():
        vs = ", ".join(f"{k.replace('_', ' ')} {x:.3%}" for k, x in v.items() if k.startswith("vs"))
        print(f"OPD13 {dist:5} {key:6}: swing {v['swing']:.3%}, extrema {v['extrema']}, {vs}")


def save_study(study, path: str) -> None:
    """The study as CSV (scale, first flexible mode in Hz, then OPD RMS in nm per disturbance,
    grid and output), written atomically."""
    cols = {"scale": study.scales, "first_hz": study.first_hz}
    for dist, grids in study.rms.items():
        for key, rms in grids.items():
            for k, name in enumerate(study.outputs):
                cols[f"{name}_{dist}_{key}_nm"] = 1e9 * rms[:, k]
    table = np.column_stack(list(cols.values()))
    write_atomic(
        path,
        lambda fh: np.savetxt(
            fh, table, delimiter=",", fmt="%.10g", header=",".join(cols), comments=""
        ),
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
