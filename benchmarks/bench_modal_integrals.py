"""Closed-form open-loop RMS against the grid engine, per point of the modulus study (issue 15).

For N truss-modulus scales over 0.8-1.2 on the reduced basis: the reduced eigensolve (shared by
both methods), then the OL model's OPD RMS under the RWA and under unit white loads

* in closed form (`blocks.closed_form.closed_form_analysis`: partial fractions over mode pairs,
  the RWA's ``K f^4`` bands and the white band; no grid), without and with the per-mode
  contributions (`modulus_study` computes the RWA's);
* with the engine (`blocks.performance.analyze`) on the study's fine grid (``--ppb`` points per
  half-power bandwidth, 0.05 Hz to 1.0001 f_max; graded for the nominal modes, or with
  ``--regular`` the ungraded log grid), integrated on it and on its half grid;

and prints, in the same run, the CPU seconds per point of each (``time.process_time``, one BLAS
thread), the wall time, the load, the ratio, and the agreement ``max |rms_grid / rms_exact - 1|``
over the points, outputs and both disturbances.

Usage: ``python benchmarks/bench_modal_integrals.py [--small] [--points N] [--ppb P] [--regular]``
(``--small``: the reduced-size model of the tests).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from blocks import WhiteSpectrum
from blocks.closed_form import closed_form_analysis
from blocks.freqgrid import frequency_grid
from blocks.performance import analyze, trapezoid_weights
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import with_disturbance_input
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model
from tpf_sci.studies.trades import BASIS_MARGIN, reanalysis_basis, reduced_modes

OUTPUTS = ("OPD12", "OPD13", "OPD14")


class Clock:
    """Accumulated CPU and wall seconds of named steps."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self.wall: dict[str, float] = {}

    def run(self, name: str, func, *args, **kwargs):
        c, w = time.process_time(), time.perf_counter()
        out = func(*args, **kwargs)
        self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - c
        self.wall[name] = self.wall.get(name, 0.0) + time.perf_counter() - w
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--points", type=int, default=10)
    ap.add_argument("--ppb", type=float, default=4.0)
    ap.add_argument("--regular", action="store_true", help="the regular (ungraded) log grid")
    args = ap.parse_args()
    d, c = small_model() if args.small else (DesignVector(), ConstantsVector())
    model = build_model(d, c)
    basis = reanalysis_basis(model, ["truss_modulus"], margin=BASIS_MARGIN)
    band = (0.05, c.f_max_hz * 1.0001)
    grading = {"grading": None} if args.regular else {}
    grid = frequency_grid(
        model.variant("OL"), points_per_bandwidth=args.ppb, f_min=band[0], f_max=band[1], **grading
    )
    half = grid.half()
    w_fine, w_half = trapezoid_weights(grid.f_hz), trapezoid_weights(grid.f_hz[half])
    white = WhiteSpectrum(1.0, 6, band=(0.0, c.f_max_hz))
    inertia = np.diag(model.solution.inertia)
    clock = Clock()
    err = {"fine": 0.0, "half": 0.0}
    n_modes = []
    load0 = os.getloadavg()[0]
    for s in np.linspace(0.8, 1.2, args.points):
        modes = clock.run("eigensolve", reduced_modes, model, basis, [s - 1.0])
        n_modes.append(modes.n_modes)
        ol = model.with_structure(modes, inertia).variant("OL")
        driven = with_disturbance_input(ol)
        (export,) = driven.exported_inputs
        white_in = {f"{export.block}.{export.port}": white}
        cases = ((ol, None), (driven, white_in))
        exact = [
            clock.run("closed form", closed_form_analysis, dg, band, sp, OUTPUTS).rms
            for dg, sp in cases
        ]
        for dg, sp in cases[:1]:
            clock.run(
                "closed form + modes (RWA)", closed_form_analysis, dg, band, sp, OUTPUTS, True
            )
        for (dg, sp), ref in zip(cases, exact, strict=True):
            psd = clock.run("grid", analyze, dg, grid, sp, OUTPUTS, check_stability=False).auto_psd
            for key, rms in (("fine", w_fine @ psd), ("half", w_half @ psd[half])):
                err[key] = max(err[key], float(np.max(np.abs(np.sqrt(rms) / ref - 1))))
    load1 = os.getloadavg()[0]
    n = args.points
    print(
        f"{'small' if args.small else 'nominal'} model, {n} points over 0.8-1.2, "
        f"{min(n_modes)}-{max(n_modes)} modes below f_max = {c.f_max_hz} Hz, "
        f"fine grid {grid.f_hz.size} points ({args.ppb} per bandwidth, "
        f"{'regular' if args.regular else 'graded for the nominal modes'}), band {band[0]}-"
        f"{band[1]:.4f} Hz; load {load0:.1f} -> {load1:.1f}"
    )
    for name in clock.cpu:
        print(
            f"  {name:28}: {1e3 * clock.cpu[name] / n:8.1f} ms CPU/point, "
            f"{1e3 * clock.wall[name] / n:8.1f} ms wall/point"
        )
    ratio = clock.cpu["grid"] / clock.cpu["closed form"]
    print(f"  grid / closed form CPU: {ratio:.1f}x (RWA + white, {len(OUTPUTS)} outputs)")
    print(
        f"  agreement max |rms_grid / rms_exact - 1|: fine {err['fine']:.2e}, "
        f"half {err['half']:.2e}"
    )


if __name__ == "__main__":
    main()
