"""Benchmark: the tuning objective's RMS gradient, contracted in modal coordinates vs full dH.

One objective + gradient of `tpf_sci.studies.tuning.tune_masses` (RMS of OPD12-14 of
CL_ISO_ACS_SN_OC and its derivative with respect to the candidate masses) by two methods on the
same diagram and grid:

- contracted: `blocks.sensitivity.rms_gradient`, which calls
  `TunedModalPlant.contracted_response_derivative` (one real product over the grid shared by
  every mass, then O(n_modes^2) per mass);
- full dH: `blocks.sensitivity.directional_rms_gradient` with the plant's
  `response_derivative`, the (n_freq, n_out, n_in) derivative per mass composed in full (the
  path the tuning used before).

CPU time (``time.process_time``) and wall time are printed with the load average, the ratio of
the two, and the largest difference of the gradients relative to each output's largest entry.
By default the small spacecraft (4 bays, modes to 15 Hz) with its 16 candidates;
``--nominal`` the thesis model (558 modes, ~9,900 frequencies) with the notebook's 16
candidates, where ``--full-masses`` bounds the masses given to the full-dH path (its cost is
linear in them; the ratio is scaled to all candidates).

Run: ``.venv/bin/python benchmarks/bench_tuning.py [--nominal] [--full-masses 2]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from blocks.sensitivity import directional_rms_gradient, rms_gradient  # noqa: E402
from tpf_sci.model.integrated import select_variant  # noqa: E402
from tpf_sci.model.simulation import SimulationOptions, build_model  # noqa: E402
from tpf_sci.studies.tuning import TunedModalPlant, candidate_truss_nodes  # noqa: E402

OUTPUTS = ["OPD12", "OPD13", "OPD14"]


def timed(func):
    """``(result, cpu s, wall s)`` of ``func()``."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = func()
    return out, time.process_time() - cpu, time.perf_counter() - wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nominal", action="store_true", help="the full thesis model")
    parser.add_argument("--full-masses", type=int, default=None, help="masses for full dH")
    parser.add_argument("--cache", default=None, help="FE cache directory")
    args = parser.parse_args()
    if args.nominal:
        model = build_model(cache_dir=args.cache)
        stations = (1 / 3, 1.0)
    else:
        from tpf_sci.design.vector import ConstantsVector, DesignVector

        design = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
        constants = ConstantsVector(mesh_res=2, f_max_hz=15.0, modal_damping=0.01)
        options = SimulationOptions(points_per_bandwidth=2.0)
        model = build_model(design, constants, options=options, cache_dir=args.cache)
        stations = (0.5, 1.0)
    nodes = candidate_truss_nodes(model, stations=stations)
    tuned = TunedModalPlant(model.full.block("plant"), nodes, np.linspace(0.2, 1.5, len(nodes)))
    full = model.full.copy()
    full.replace(tuned)
    diagram = select_variant(full, "CL_ISO_ACS_SN_OC")
    n_full = len(nodes) if args.full_masses is None else min(args.full_masses, len(nodes))
    params = [f"plant.mass_{k}" for k in range(len(nodes))]
    print(
        f"model: {tuned.omega.size} modes, {model.grid.f_hz.size} frequencies, "
        f"{len(nodes)} candidate masses; load average {os.getloadavg()[0]:.2f} "
        f"on {os.cpu_count()} cores"
    )
    g, cpu_c, wall_c = timed(lambda: rms_gradient(diagram, params, model.grid, outputs=OUTPUTS))
    print(f"contracted ({len(nodes)} masses): cpu {cpu_c:.1f} s, wall {wall_c:.1f} s")
    directions = [
        {"plant": lambda f, p=p: tuned.response_derivative(f, p.split(".")[1])}
        for p in params[:n_full]
    ]
    (_, _, _, d_rms), cpu_f, wall_f = timed(
        lambda: directional_rms_gradient(diagram, model.grid, directions, outputs=OUTPUTS)
    )
    scale = len(nodes) / n_full
    print(f"full dH ({n_full} masses): cpu {cpu_f:.1f} s, wall {wall_f:.1f} s")
    print(
        f"ratio full dH / contracted, scaled to {len(nodes)} masses: "
        f"cpu {cpu_f * scale / cpu_c:.1f}x, wall {wall_f * scale / wall_c:.1f}x "
        f"(load average now {os.getloadavg()[0]:.2f})"
    )
    diff = np.abs(g.d_rms[:, :n_full] - d_rms) / np.abs(d_rms).max(axis=1, keepdims=True)
    print(f"largest gradient difference / largest entry per output: {diff.max():.1e}")


if __name__ == "__main__":
    main()
