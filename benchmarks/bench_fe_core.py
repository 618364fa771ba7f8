"""Time assembly and eigen solution of a 2000-node beam lattice (models.structure).

Lattice: 40 x 5 x 10 nodes at 0.5 m spacing, aluminium rods of radius 0.03 m on every lattice
edge plus one diagonal per x-y and x-z face, free-free, with 500 kg point masses on two rigid
spiders. Modes are solved to 278 Hz (the TPF cutoff), consistent and lumped beam mass.
With the TPF member radius (0.01016 m) the members' own bending modes fall below the cutoff:
3774 consistent-mass modes, 747 s on a heavily loaded machine; the radius is chosen to give a
mode count nearer the TPF model's (558).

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
SPACING = 0.5  # m
RADIUS = 0.03  # m: member bending modes mostly above the cutoff, as in the TPF model
F_MAX_HZ = 278.0


def lattice() -> FEModel:
    """The benchmark lattice (see module docstring)."""
    model = FEModel()
    nx, ny, nz = SHAPE
    nid = {}
    for i, j, k in np.ndindex(nx, ny, nz):
        nid[i, j, k] = model.add_node(len(nid) + 1, (SPACING * i, SPACING * j, SPACING * k))
    sec, alu = BeamSection.rod(RADIUS), Material(E=72e9, nu=0.3, rho=2800.0)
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


def _timed(label: str, func):
    t0 = time.perf_counter()
    out = func()
    print(f"{label:22s} {time.perf_counter() - t0:8.3f} s", flush=True)
    return out


def main() -> None:
    model = _timed("build model", lattice)
    K, M = _timed("assemble K, M", lambda: assemble(model))
    Kr, _, _, _ = _timed("reduce (T^T K T)", lambda: reduce(model, K, M))
    props = mass_properties(model)
    print(
        f"lattice: {len(model.node_ids)} nodes, {len(model.beams)} beams, "
        f"{Kr.shape[0]} reduced DOF, mass {props.mass:.1f} kg",
        flush=True,
    )
    for mass in ("consistent", "lumped"):
        modes = _timed(
            f"solve_modes {mass}", lambda m=mass: solve_modes(model, F_MAX_HZ, beam_mass=m)
        )
        print(
            f"  {modes.n_modes} modes <= {F_MAX_HZ} Hz, first flexible "
            f"{modes.frequencies_hz[6]:.4f} Hz",
            flush=True,
        )


if __name__ == "__main__":
    main()
