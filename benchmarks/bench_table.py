"""Benchmark: Table 7.4 (12 variants of the nominal TPF model) by the shared path and one by one.

In one run, on the nominal model (FE solution cached first):

* warm 12-variant analysis by `analyze_variants` (shared block responses, steps and spectra)
  and by `analyze` on each variant alone, CPU and wall seconds, their ratio and the largest
  relative RMS difference between them on the same grid;
* the graded default grid against the regular (dense) grid it thins: point counts and the
  largest relative difference over all 180 RMS numbers;
* stability of the 12 variants: eigenvalue problems solved (one per distinct loop) and time;
* the warm ``tpf-sci table --json`` command as a subprocess (CPU, wall, peak memory) and the
  cold one (empty cache: FE solution, Cmatrix, loop poles);
* the load average before and after, since this machine is shared.

Run: ``.venv/bin/python benchmarks/bench_table.py [--skip-cold]``
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from blocks.freqgrid import frequency_grid
from blocks.performance import analyze, analyze_variants
from blocks.stability import StabilityChecker
from tpf_sci.model.integrated import MODEL_NAMES
from tpf_sci.model.simulation import build_model

CLI = Path(sys.executable).with_name("tpf-sci")


def timed(func):
    """``(result, cpu_s, wall_s)`` of ``func()``."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = func()
    return out, time.process_time() - cpu, time.perf_counter() - wall


def max_relative(a: dict, b: dict) -> float:
    return max(float(np.max(np.abs(a[n].rms / b[n].rms - 1))) for n in MODEL_NAMES)


def command(args: list[str]) -> tuple[float, float, float]:
    """CPU seconds (user + sys), wall seconds and peak memory (MB) of a ``tpf-sci`` run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    subprocess.run([str(CLI), *args], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, after.ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-cold", action="store_true", help="skip the cold command run")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    model = build_model()
    variants = {name: model.variant(name) for name in MODEL_NAMES}
    grid = model.grid
    analyze_variants(variants, grid, check_stability=False)  # warm caches and imports
    shared, cpu_s, wall_s = timed(lambda: analyze_variants(variants, grid, check_stability=False))
    alone, cpu_a, wall_a = timed(
        lambda: {n: analyze(d, grid, check_stability=False) for n, d in variants.items()}
    )
    print(f"grid: {grid.f_hz.size} points (graded, grading={grid.grading})")
    print(f"12 variants, shared path:   {cpu_s:6.2f} s CPU {wall_s:6.2f} s wall")
    print(f"12 variants, one by one:    {cpu_a:6.2f} s CPU {wall_a:6.2f} s wall")
    print(
        f"ratio {cpu_a / cpu_s:.1f}x CPU; max relative RMS difference "
        f"{max_relative(shared, alone):.2e}"
    )

    dense = frequency_grid(model.full, grading=None)
    reference, cpu_d, _ = timed(lambda: analyze_variants(variants, dense, check_stability=False))
    print(
        f"dense regular grid: {dense.f_hz.size} points ({cpu_d:.2f} s CPU shared); graded grid "
        f"{grid.f_hz.size} points ({grid.f_hz.size / dense.f_hz.size:.0%}): max relative "
        f"difference over 180 RMS {max_relative(shared, reference):.2e}"
    )
    worst_estimate = max(float(np.max(shared[n].rms_error / shared[n].rms)) for n in MODEL_NAMES)
    print(f"largest relative error estimate on the graded grid: {worst_estimate:.2e}")

    checker = StabilityChecker()
    _, cpu_p, _ = timed(lambda: [checker.check(d, n) for n, d in variants.items()])
    print(
        f"stability of 12 variants: {checker.eigen_solves} eigenvalue problems "
        f"(distinct loops), {cpu_p:.2f} s CPU"
    )

    command(["table", "--json", "--quiet"])  # warm the FE, Cmatrix and pole caches
    cpu, wall, peak = command(["table", "--json", "--quiet"])
    print(f"warm `tpf-sci table --json`: {cpu:.2f} s CPU {wall:.2f} s wall, peak {peak:.0f} MB")
    if not args.skip_cold:
        with tempfile.TemporaryDirectory() as empty:
            cpu, wall, _ = command(["table", "--json", "--quiet", "--cache", empty])
        print(f"cold `tpf-sci table --json` (empty cache): {cpu:.2f} s CPU {wall:.2f} s wall")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
