"""Benchmark: study throughput serial vs 2 local workers; Monte Carlo vs first-order agreement.

The study is the TPF uncertainty Monte Carlo (`tpf_sci.studies.uncertainty`): modal damping
(log-normal about nominal, sigma 0.2) and sensor-noise level (uniform 0.5-1.5) -> RMS of the 15
outputs of CL_ISO_ACS_SN_OC. The same samples (same seed) run on the serial backend, on 2 local
processes and on a 2-worker Dask LocalCluster; the results must be identical, and the
throughputs (design points per second, pool/cluster start-up included and excluded) and their
ratios are printed. Then the Monte Carlo mean and standard deviation of each output are compared
with first-order propagation through the analytic gradients.

By default a small spacecraft (4 bays, mirror mesh 2, modes to 15 Hz, 1% damping, coarse grid)
keeps one evaluation to about a second; ``--nominal`` uses the thesis model (minutes per point).
The load average is printed: on a shared 2-core machine the speed-up is bounded by the idle cores.
Every process runs one BLAS thread (``OMP_NUM_THREADS=1`` unless exported otherwise).

Run: ``.venv/bin/python benchmarks/bench_studies.py [--samples 24] [--mc-samples 200]``
"""

from __future__ import annotations

import os

# One BLAS thread in every process (this one, the pool's, Dask's: Dask sets the same), so the
# ratio measures the workers, not BLAS threads oversubscribing the cores. Override by exporting.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from blocks.execution import DaskBackend, ProcessBackend, SerialBackend  # noqa: E402
from blocks.uncertainty import LogNormal, Uniform, first_order, monte_carlo  # noqa: E402
from tpf_sci.design.vector import ConstantsVector, DesignVector  # noqa: E402
from tpf_sci.model.integrated import OUTPUTS  # noqa: E402
from tpf_sci.model.simulation import SimulationOptions, build_model  # noqa: E402
from tpf_sci.studies.uncertainty import TPFUncertaintyModel, model_fingerprint  # noqa: E402


def small_model(cache: str | None):
    design = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
    constants = ConstantsVector(mesh_res=2, f_max_hz=15.0, modal_damping=0.01)
    return build_model(
        design, constants, options=SimulationOptions(points_per_bandwidth=2.0), cache_dir=cache
    )


def timed_run(backend, func, dists, n, model, warm: bool):
    """Wall time of one Monte Carlo (after a warm-up chunk if ``warm``)."""
    if warm:
        monte_carlo(
            func, dists, 2, shared=model, seed=99, backend=backend, chunk_size=1, progress=False
        )
    start = time.perf_counter()
    mc = monte_carlo(
        func, dists, n, shared=model, seed=1, backend=backend, chunk_size=1, progress=False
    )
    return time.perf_counter() - start, mc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=24, help="points per throughput run")
    parser.add_argument("--mc-samples", type=int, default=200, help="points for MC vs FO")
    parser.add_argument("--nominal", action="store_true", help="the full thesis model")
    parser.add_argument("--cache", default=None, help="FE cache directory")
    args = parser.parse_args()

    model = build_model(cache_dir=args.cache) if args.nominal else small_model(args.cache)
    zeta = model.constants.modal_damping
    dists = {"modal_damping": LogNormal(zeta, 0.2), "sensor_noise": Uniform(0.5, 1.5)}
    func = TPFUncertaintyModel()
    print(
        f"model: {model.solution.modes.n_modes} modes, {model.grid.f_hz.size} frequencies; "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )

    rows, reference = [], None
    for name, make in (
        ("serial", SerialBackend),
        ("processes:2", lambda: ProcessBackend(2)),
        ("dask:2", lambda: DaskBackend(n_workers=2)),
    ):
        start = time.perf_counter()
        with make() as backend:
            cold, mc = timed_run(backend, func, dists, args.samples, model, warm=False)
            warm, _ = timed_run(backend, func, dists, args.samples, model, warm=True)
        total = time.perf_counter() - start
        if reference is None:
            reference = mc
        same = all(np.array_equal(mc.outputs[o], reference.outputs[o]) for o in OUTPUTS)
        rows.append((name, args.samples / cold, args.samples / warm, same, total))
    base_cold, base_warm = rows[0][1], rows[0][2]
    print(f"\nthroughput, {args.samples} points (design points per second)")
    print(
        f"{'backend':12} {'cold':>8} {'warm':>8} {'ratio cold':>11} {'ratio warm':>11} "
        f"{'identical':>9}"
    )
    for name, cold, warm, same, _ in rows:
        print(
            f"{name:12} {cold:8.3f} {warm:8.3f} {cold / base_cold:11.2f} "
            f"{warm / base_warm:11.2f} {same!s:>9}"
        )
    print(
        "cold: first run on a fresh backend (pool / cluster start-up and the broadcast of the "
        "shared model included); warm: a second run on the same backend"
    )

    start = time.perf_counter()
    with ProcessBackend(2) as backend:
        mc = monte_carlo(
            func,
            dists,
            args.mc_samples,
            shared=model,
            seed=7,
            backend=backend,
            chunk_size=8,
            progress=False,
            shared_fingerprint=model_fingerprint(model),
        )
    t_mc = time.perf_counter() - start
    start = time.perf_counter()
    fo = first_order(func, dists, gradient=func.gradient, shared=model)
    t_fo = time.perf_counter() - start
    mean, std = mc.mean(), mc.std()
    n = args.mc_samples
    print(f"\nMonte Carlo ({n} samples, {t_mc:.0f} s) vs first order ({t_fo:.1f} s)")
    print(
        f"{'output':8} {'MC mean':>10} {'FO mean':>10} {'d mean':>8} {'+-SE':>7} "
        f"{'MC std':>10} {'FO std':>10} {'d std':>8} {'+-SE':>7}"
    )
    for o in OUTPUTS:
        se_mean = std[o] / np.sqrt(n) / mean[o]
        se_std = 1 / np.sqrt(2 * (n - 1))
        print(
            f"{o:8} {mean[o]:10.4g} {fo.mean[o]:10.4g} {fo.mean[o] / mean[o] - 1:+8.2%} "
            f"{se_mean:7.2%} {std[o]:10.4g} {fo.std[o]:10.4g} "
            f"{fo.std[o] / std[o] - 1:+8.2%} {se_std:7.2%}"
        )
    share = fo.contributions["OPD12"]
    print(
        "first-order variance shares of OPD12: "
        + ", ".join(f"{k} {v:.0%}" for k, v in share.items())
    )


if __name__ == "__main__":
    main()
