"""Time assembly and eigen solution of a 2000-node beam lattice (models.structure).

Lattice: 40 x 5 x 10 nodes at 1 m spacing, aluminium rods of radius 0.01016 m (the TPF truss
members) on every lattice edge plus one diagonal per x-y and x-z face, free-free, with 500 kg
point masses on two rigid spiders. Modes are solved to 278 Hz (the TPF cutoff).

Run: ``.venv/bin/python benchmarks/bench_fe_core.py``. OpenBLAS threads are limited to one
(set before numpy loads): on a shared 2-core machine its spinning threads made dense
eigensolves 20-200 times slower.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time

import numpy as np

from models.structure import (
    BeamSection,
    FEModel,
    Material,
    assemble,
    mass_properties,
    reduce,
    solve_modes,
)

SHAPE = (40, 5, 10)
F_MAX_HZ = 278.0


def lattice() -> FEModel:
    """The benchmark lattice (see module docstring)."""
    model = FEModel()
    nx, ny, nz = SHAPE
    nid = {}
    for i, j, k in np.ndindex(nx, ny, nz):
        nid[i, j, k] = model.add_node(len(nid) + 1, (float(i), float(j), float(k)))
    sec, alu = BeamSection.rod(0.01016), Material(E=72e9, nu=0.3, rho=2800.0)
    steps = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1)]
    for (i, j, k), a in nid.items():
        for s in steps:
            b = nid.get((i + s[0], j + s[1], k + s[2]))
            if b is not None:
                orient = (0.0, 0.0, 1.0) if s[2] == 0 else (0.0, 1.0, 0.0)
                model.add_beam(a, b, sec, alu, orient)
    for centre, legs in (
        (90001, [nid[9, 2, 0], nid[10, 1, 0], nid[10, 3, 0]]),
        (90002, [nid[29, 2, 9], nid[30, 1, 9], nid[30, 3, 9]]),
    ):
        xyz = model.coordinates[[model.node_index(n) for n in legs]].mean(axis=0)
        model.add_node(centre, xyz)
        model.add_rigid(centre, legs)
        model.add_mass(centre, 500.0, np.diag([50.0, 50.0, 80.0]))
    return model


def main() -> None:
    t0 = time.perf_counter()
    model = lattice()
    t1 = time.perf_counter()
    K, M = assemble(model)
    t2 = time.perf_counter()
    Kr, _, _, _ = reduce(model, K, M)
    t3 = time.perf_counter()
    modes = solve_modes(model, F_MAX_HZ)
    t4 = time.perf_counter()
    lumped = solve_modes(model, F_MAX_HZ, beam_mass="lumped")
    t5 = time.perf_counter()
    props = mass_properties(model)
    print(
        f"lattice: {len(model.node_ids)} nodes, {len(model.beams)} beams, "
        f"{Kr.shape[0]} reduced DOF, mass {props.mass:.1f} kg"
    )
    print(f"build model          {t1 - t0:8.3f} s")
    print(f"assemble K, M        {t2 - t1:8.3f} s")
    print(f"reduce (T^T K T)     {t3 - t2:8.3f} s")
    print(
        f"solve_modes consist. {t4 - t3:8.3f} s  ({modes.n_modes} modes <= {F_MAX_HZ} Hz, "
        f"first flexible {modes.frequencies_hz[6]:.4f} Hz)"
    )
    print(f"solve_modes lumped   {t5 - t4:8.3f} s  ({lumped.n_modes} modes)")


if __name__ == "__main__":
    main()
