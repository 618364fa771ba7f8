"""Small model builders shared by the structure tests."""

from __future__ import annotations

import numpy as np

from models.structure import BeamSection, FEModel, Material

STEEL = Material(E=200e9, nu=0.3, rho=7800.0)
ALU = Material(E=70e9, nu=0.33, rho=2700.0)
#: A section with distinct Iy, Iz and J (J != Iy + Iz, so torsion inertia uses Ip).
SECTION = BeamSection(A=1e-3, Iy=2e-7, Iz=5e-7, J=3e-7)


def beam_line(n_el: int, length: float, section=SECTION, material=ALU, orientation=(0, 1, 0)):
    """Straight beam along x from 0 to length, nodes 1..n_el+1."""
    model = FEModel()
    for i in range(n_el + 1):
        model.add_node(i + 1, (length * i / n_el, 0.0, 0.0))
    for i in range(n_el):
        model.add_beam(i + 1, i + 2, section, material, orientation)
    return model


def square_plate(n: int, a: float, t: float, material, kind: str) -> tuple[FEModel, dict]:
    """Flat a x a plate in the x-y plane, n x n cells of quads or triangles (alternating
    diagonals). Returns the model and {(i, j): node id}."""
    model = FEModel()
    ids = {}
    for i in range(n + 1):
        for j in range(n + 1):
            ids[i, j] = model.add_node(i * (n + 1) + j + 1, (a * i / n, a * j / n, 0.0))
    for i in range(n):
        for j in range(n):
            q = (ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1])
            if kind == "quad":
                model.add_shell(q, t, material)
            elif (i + j) % 2:
                model.add_shell((q[0], q[1], q[3]), t, material)
                model.add_shell((q[1], q[2], q[3]), t, material)
            else:
                model.add_shell((q[0], q[1], q[2]), t, material)
                model.add_shell((q[0], q[2], q[3]), t, material)
    return model, ids


def random_rotation(seed: int) -> np.ndarray:
    """A proper rotation matrix drawn from a seeded generator."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q
