"""Benchmark: cold and warm `run_simulation` (all 12 variants) and the python-control route.

Cold: FE solve + Cmatrix ray trace + 12 variants, with an empty FE cache. Warm: the same with the
FE solution cached. Reference: python-control's `frequency_response` of one variant's
`to_statespace()` (CL_ACS, the RWA source replaced by its six loads as inputs) on a subset of the
same grid, extrapolated linearly to the full grid, against our fast path on the full grid; the
two are compared on the subset.

Usage: ``python benchmarks/bench_simulation.py [--fast]`` (``--fast``: f_max 30 Hz model).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import control as ct
import numpy as np

from blocks.frequency import frequency_response
from tpf_sci.design.vector import ConstantsVector
from tpf_sci.model.integrated import with_disturbance_input
from tpf_sci.model.simulation import run_simulation


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--fast", action="store_true", help="f_max 30 Hz model")
    parser.add_argument("--subset", type=int, default=400, help="frequencies for python-control")
    args = parser.parse_args()
    constants = ConstantsVector(f_max_hz=30.0) if args.fast else ConstantsVector()
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        cold = run_simulation(constants=constants, cache_dir=cache)
        t_cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = run_simulation(constants=constants, cache_dir=cache)
        t_warm = time.perf_counter() - t0
    model = warm.model
    f = model.grid.f_hz
    n_variants = len(warm.results)
    print(f"model: {model.solution.modes.frequencies_hz.size} modes, grid {f.size} frequencies")
    print(f"cold run_simulation ({n_variants} variants): {t_cold:8.1f} s")
    print(
        f"warm run_simulation ({n_variants} variants): {t_warm:8.1f} s  "
        f"(FE cached; per variant {t_warm / n_variants:.2f} s)"
    )
    for name, seconds in cold.timings_s.items():
        print(f"    cold {name:<18} {seconds:8.2f} s")

    diagram = with_disturbance_input(model.variant("CL_ACS"))
    t0 = time.perf_counter()
    sys = diagram.to_statespace()
    t_interconnect = time.perf_counter() - t0
    subset = f[:: max(1, f.size // args.subset)]
    t0 = time.perf_counter()
    ref = ct.frequency_response(sys, 2 * np.pi * subset).frdata
    t_ct = (time.perf_counter() - t0) * f.size / subset.size
    t0 = time.perf_counter()
    fast_full = frequency_response(diagram, f)
    t_fast = time.perf_counter() - t0
    ours = frequency_response(diagram, subset).data
    ref = np.moveaxis(ref, -1, 0)
    dense = np.stack(
        [
            sys.C @ np.linalg.solve(2j * np.pi * fk * np.eye(sys.nstates) - sys.A, sys.B)
            for fk in subset
        ]
    )
    err_ct, err_dense = _relative_error(ours, ref), _relative_error(ours, dense)
    print(f"CL_ACS state space: {sys.nstates} states, interconnect {t_interconnect:.1f} s")
    print(
        f"python-control frequency_response, {f.size} freqs (extrapolated from "
        f"{subset.size}): {t_ct:.1f} s"
    )
    print(
        f"fast path frequency_response, {f.size} freqs: {t_fast:.2f} s "
        f"(shape {fast_full.data.shape})"
    )
    print(f"ratio python-control / fast path: {t_ct / t_fast:.0f}x")
    print(
        "max difference per output row and frequency, relative to the row's largest entry: "
        f"vs python-control {err_ct:.1e}, vs dense LU solve of the same A, B, C, D "
        f"{err_dense:.1e}, python-control vs dense {_relative_error(ref, dense):.1e}"
    )


def _relative_error(H: np.ndarray, reference: np.ndarray) -> float:
    """Largest |H - reference| per output row and frequency over that row's largest entry."""
    scale = np.max(np.abs(reference), axis=2, keepdims=True)
    return float(np.max(np.abs(H - reference) / np.where(scale > 0, scale, 1.0)))


if __name__ == "__main__":
    main()
