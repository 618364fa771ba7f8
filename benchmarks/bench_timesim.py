"""Benchmark: time-domain simulation throughput (simulated seconds per wall second) of a TPF
variant, `blocks.timesim` against ``control.forced_response`` on the same variant, same run.

The variant is driven by the wheels' harmonic forces at a constant speed (deterministic, the
sensor noise off). `blocks.timesim.discretize` steps the modal plant per mode and the other
blocks in state space; ``control.forced_response`` propagates the dense interconnected model
(`blocks.assembly.assemble` of the variant with the RWA loads as inputs). Prints states, steps,
wall and CPU seconds of each (set-up and stepping), simulated s per wall s, the largest
difference of the two histories relative to their largest value, and the load average.

Run: ``.venv/bin/python benchmarks/bench_timesim.py [--f-max 278] [--variant NAME]
[--duration 0.5] [--rpm 1500] [--cache DIR]``
"""

from __future__ import annotations

import argparse
import os
import time

import control as ct
import numpy as np

from blocks.assembly import assemble
from blocks.timesim import discretize
from models.disturbances.timehistory import SpeedProfile, harmonic_forces
from tpf_sci.analysis.timedomain import DEFAULT_STEPS_PER_CYCLE, wheel_assembly
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import with_disturbance_input
from tpf_sci.model.simulation import build_model


def _timed(func):
    wall, cpu = time.perf_counter(), time.process_time()
    out = func()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--f-max", type=float, default=278.0, help="Hz")
    parser.add_argument("--variant", default="CL_ISO_ACS_SN_OC")
    parser.add_argument("--duration", type=float, default=0.5, help="simulated s")
    parser.add_argument("--rpm", type=float, default=1500.0)
    parser.add_argument("--cache", default=None)
    args = parser.parse_args()
    model = build_model(DesignVector(), ConstantsVector(f_max_hz=args.f_max), cache_dir=args.cache)
    diagram = model.variant(args.variant)
    wheels, profile = wheel_assembly(model), SpeedProfile.constant(args.rpm)
    top = max(args.f_max, 6.39 * args.rpm / 60.0)
    dt = 1.0 / (DEFAULT_STEPS_PER_CYCLE * top)
    n = round(args.duration / dt)
    t = np.arange(n + 1) * dt
    loads = harmonic_forces(wheels, profile, t)

    sim, w_set, c_set = _timed(lambda: discretize(diagram, dt, driven=["rwa"]))
    ours, w_run, c_run = _timed(
        lambda: sim.run(n, lambda tt: loads[np.rint(tt / dt).astype(int)]).outputs
    )
    A, B, C, D = assemble(with_disturbance_input(diagram))
    sys = ct.ss(A, B, C, D)
    U = np.zeros((B.shape[1], t.size))
    U[:6] = loads.T  # the RWA loads, then the (silent) noise inputs of the other sources
    ref, w_ref, c_ref = _timed(lambda: np.asarray(ct.forced_response(sys, t, U).outputs).T)
    diff = np.max(np.abs(ours - ref)) / np.max(np.abs(ref))
    print(
        f"{args.variant}, f_max {args.f_max:g} Hz: {A.shape[0]} states, {n} steps of "
        f"{dt:.3g} s ({args.duration:g} s simulated, wheels at {args.rpm:g} rpm)"
    )
    print(f"{'method':<24}{'wall s':>9}{'cpu s':>9}{'sim s / wall s':>16}")
    print(f"{'timesim set-up':<24}{w_set:>9.2f}{c_set:>9.2f}")
    print(f"{'timesim steps':<24}{w_run:>9.2f}{c_run:>9.2f}{args.duration / w_run:>16.3g}")
    print(
        f"{'control.forced_response':<24}{w_ref:>9.2f}{c_ref:>9.2f}{args.duration / w_ref:>16.3g}"
    )
    print(
        f"speed-up (wall, all included): {w_ref / (w_set + w_run):.1f}x; steps only "
        f"{w_ref / w_run:.1f}x; max |difference| / max |output| = {diff:.2e}"
    )
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
