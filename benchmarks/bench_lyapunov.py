"""Benchmark: Lyapunov RMS of every TPF variant at full size against the frequency domain.

Builds the integrated model (default nominal: all modes to 278 Hz) with the RWA shaping filter,
analyses every variant in the frequency domain twice (exact RWA PSD, and the filter's PSD on a
grid three decades above the highest pole), then solves each variant's Lyapunov equation on its
full state space (`blocks.lyapunov.lyapunov_rms`, ``realization="assemble"``, rigid-body
modes separated and dropped). Prints per variant: states, the filter's accuracy (max over the
15 outputs of ``|rms_filter / rms_exact - 1|``), the Lyapunov agreement (max of
``|rms_lyap / rms_filter - 1|``), wall and CPU seconds; and the load average.

Run: ``.venv/bin/python benchmarks/bench_lyapunov.py [--f-max 278] [--cache DIR] [VARIANT ...]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from blocks.lyapunov import lyapunov_rms
from blocks.performance import analyze_variants
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import MODEL_NAMES
from tpf_sci.model.simulation import SimulationOptions, build_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="*", default=list(MODEL_NAMES))
    parser.add_argument("--f-max", type=float, default=278.0, help="Hz")
    parser.add_argument("--cache", default=None, help="FE / Cmatrix cache directory")
    args = parser.parse_args()
    constants = ConstantsVector(f_max_hz=args.f_max)
    exact = build_model(DesignVector(), constants, cache_dir=args.cache)
    fitted = build_model(
        DesignVector(),
        constants,
        options=SimulationOptions(disturbance_psd="shaping"),
        cache_dir=args.cache,
    )
    start = time.perf_counter()
    ex = analyze_variants({n: exact.variant(n) for n in args.variants}, exact.grid)
    fi = analyze_variants({n: fitted.variant(n) for n in args.variants}, fitted.grid)
    wall = time.perf_counter() - start
    print(
        f"frequency domain, {len(args.variants)} variants x 2: {wall:.1f} s wall; "
        f"grids {len(exact.grid)}, {len(fitted.grid)}"
    )
    print(
        f"{'variant':<18}{'states':>7}{'filter err':>12}{'lyap vs fd':>12}"
        f"{'wall s':>9}{'cpu s':>9}{'residual':>10}"
    )
    for name in args.variants:
        wall, cpu = time.perf_counter(), time.process_time()
        ly = lyapunov_rms(fitted.variant(name), marginal="drop", realization="assemble")
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        n_states = _states(fitted.variant(name))
        acc = np.max(np.abs(fi[name].rms / ex[name].rms - 1))
        agree = np.max(np.abs(ly.rms / fi[name].rms - 1))
        print(
            f"{name:<18}{n_states:>7}{acc:>12.2e}{agree:>12.2e}{wall:>9.1f}{cpu:>9.1f}"
            f"{ly.residual:>10.1e}",
            flush=True,
        )
    print(f"load average {os.getloadavg()}")


def _states(diagram) -> int:
    from blocks.assembly import assemble

    return assemble(diagram)[0].shape[0]


if __name__ == "__main__":
    main()
