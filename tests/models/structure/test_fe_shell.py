"""Flat shell against plate theory (Navier, Leissa), patch tests and rigid-body invariance."""

from __future__ import annotations

import numpy as np
import pytest
from fe_helpers import STEEL, random_rotation, square_plate

from models.structure import FEModel, assemble, rigid_body_modes, solve_modes
from models.structure.shell import triangle_stiffness

A_SIDE, T = 1.0, 0.01
D_PLATE = STEEL.E * T**3 / (12 * (1 - STEEL.nu**2))
#: sqrt(D / (rho t)) / (2 pi a^2): frequency in Hz per unit of lambda = w a^2 sqrt(rho t / D).
HZ_PER_LAMBDA = np.sqrt(D_PLATE / (STEEL.rho * T)) / (2 * np.pi * A_SIDE**2)
#: Leissa (1969), completely free square plate, nu = 0.3: first three lambda.
LEISSA_FREE = np.array([13.468, 19.596, 24.270])


def _simply_supported(n: int, kind: str) -> np.ndarray:
    model, ids = square_plate(n, A_SIDE, T, STEEL, kind)
    for (i, j), nid in ids.items():
        model.add_spc(nid, "126")  # flat plate: membrane DOF play no part
        if i in (0, n) or j in (0, n):
            model.add_spc(nid, "3")
    f_max = 7 * np.pi**2 * HZ_PER_LAMBDA
    return solve_modes(model, f_max, n_rigid=0).frequencies_hz


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_simply_supported_plate_converges_to_navier(kind):
    """w_mn = pi^2 ((m/a)^2 + (n/a)^2) sqrt(D / rho t); modes (1,1) and (1,2)."""
    exact = np.pi**2 * HZ_PER_LAMBDA * np.array([2.0, 5.0])
    err = {}
    for n in (4, 8, 16):
        f = _simply_supported(n, kind)
        err[n] = np.abs(np.array([f[0], f[1]]) / exact - 1)
    assert np.all(err[8] < err[4]) and np.all(err[16] < err[8])
    assert np.all(err[8] / err[16] > 3.5)  # O(h^2)
    assert err[16][0] < 6e-3 and err[16][1] < 1.6e-2


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_free_plate_six_rigid_modes_and_leissa(kind):
    err = {}
    for n in (8, 16):
        model, _ = square_plate(n, A_SIDE, T, STEEL, kind)
        modes = solve_modes(model, 30 * HZ_PER_LAMBDA, n_rigid=6)
        assert modes.n_rigid == 6 and modes.frequencies_hz[6] > 10 * HZ_PER_LAMBDA
        err[n] = np.abs(modes.frequencies_hz[6:9] / HZ_PER_LAMBDA / LEISSA_FREE - 1)
    assert np.all(err[16] < err[8])
    assert np.all(err[16] < 5e-3)


_CORNERS = [(0.0, 0.0, 0.0), (1.1, 0.1, 0.0), (0.9, 0.8, 0.0), (-0.1, 0.7, 0.0)]


def _area(kind: str) -> float:
    """Shoelace area of the flat test element."""
    x, y = np.array(_CORNERS[: 3 if kind == "tri" else 4])[:, :2].T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _single(kind: str, rot: np.ndarray, warp: float = 0.0) -> FEModel:
    model = FEModel()
    for i, p in enumerate(_CORNERS[: 3 if kind == "tri" else 4]):
        p = np.array(p) + np.array([0.0, 0.0, warp * (i == 2)])
        model.add_node(i + 1, rot @ p + np.array([1.0, 2.0, -0.5]))
    model.add_shell(tuple(model.node_ids), T, STEEL)
    return model


@pytest.mark.parametrize("kind", ["tri", "quad", "warped quad"])
def test_rigid_body_motion_has_zero_strain_energy(kind):
    model = _single("tri" if kind == "tri" else "quad", random_rotation(7), 0.2 * (kind[0] == "w"))
    K, _ = assemble(model)
    R = rigid_body_modes(model.coordinates, reference=np.array([0.3, -0.2, 0.4]))
    assert np.abs(K @ R).max() < 1e-10 * abs(K).max()


def _local_field(model: FEModel, rot: np.ndarray, field) -> np.ndarray:
    """Full DOF vector of a field given in the element plane (local coords x, y)."""
    x0 = model.coordinates[0]
    q = np.zeros(model.n_dof)
    for i, X in enumerate(model.coordinates):
        x, y, _ = rot.T @ (X - x0)
        disp, angles = field(x, y)
        q[6 * i : 6 * i + 3] = rot @ disp
        q[6 * i + 3 : 6 * i + 6] = rot @ angles
    return q


@pytest.mark.parametrize("kind", ["tri", "quad"])
def test_membrane_patch_constant_strain(kind):
    """Constant strain (plus its rigid rotation): energy = A t eps^T D eps / 2 exactly."""
    rot = random_rotation(11)
    model = _single(kind, rot)
    ex, ey, gxy, w = 1e-4, -3e-5, 7e-5, 2e-5

    def field(x, y):
        u, v = ex * x + (gxy / 2 - w) * y, (gxy / 2 + w) * x + ey * y
        return np.array([u, v, 0.0]), np.array([0.0, 0.0, w])

    q = _local_field(model, rot, field)
    K, _ = assemble(model)
    area = _area(kind)
    c = STEEL.E / (1 - STEEL.nu**2)
    D = c * np.array([[1, STEEL.nu, 0], [STEEL.nu, 1, 0], [0, 0, (1 - STEEL.nu) / 2]])
    eps = np.array([ex, ey, gxy])
    assert 0.5 * q @ K @ q == pytest.approx(0.5 * area * T * eps @ D @ eps, rel=1e-10)


@pytest.mark.parametrize("kind", ["tri", "quad"])
def test_bending_patch_constant_curvature(kind):
    """w = (kx x^2 + ky y^2 + 2 kxy x y)/2: energy = A k^T Db k / 2 exactly (DKT patch test)."""
    rot = random_rotation(5)
    model = _single(kind, rot)
    kx, ky, kxy = 0.02, -0.01, 0.015

    def field(x, y):
        wx, wy = kx * x + kxy * y, ky * y + kxy * x
        w = 0.5 * (kx * x**2 + ky * y**2) + kxy * x * y
        return np.array([0.0, 0.0, w]), np.array([wy, -wx, 0.0])  # rx = w,y ; ry = -w,x

    q = _local_field(model, rot, field)
    K, _ = assemble(model)
    area = _area(kind)
    Db = D_PLATE * np.array([[1, STEEL.nu, 0], [STEEL.nu, 1, 0], [0, 0, (1 - STEEL.nu) / 2]])
    kappa = np.array([kx, ky, 2 * kxy])
    assert 0.5 * q @ K @ q == pytest.approx(0.5 * area * kappa @ Db @ kappa, rel=1e-10)


def test_in_plane_cantilever_strip_converges():
    """Membrane with drilling DOF: in-plane bending of a 10 x 1 strip tends to beam theory
    (Timoshenko shear lowers the Euler value by about 0.3% at L/b = 10)."""
    length, depth = 10.0, 1.0
    inertia = T * depth**3 / 12
    euler = (
        1.8751040687**2
        / (2 * np.pi * length**2)
        * np.sqrt(STEEL.E * inertia / (STEEL.rho * T * depth))
    )
    ratios = []
    for nx, ny in ((5, 1), (10, 2), (20, 4)):
        model = FEModel()
        for i in range(nx + 1):
            for j in range(ny + 1):
                model.add_node(i * (ny + 1) + j, (length * i / nx, depth * j / ny, 0.0))
                model.add_spc(i * (ny + 1) + j, "345")
                if i == 0:
                    model.add_spc(j, "126")
        for i in range(nx):
            for j in range(ny):
                a = i * (ny + 1) + j
                model.add_shell((a, a + ny + 1, a + ny + 2, a + 1), T, STEEL)
        ratios.append(solve_modes(model, 2 * euler, n_rigid=0).frequencies_hz[0] / euler)
    assert ratios[0] > ratios[1] > ratios[2] > 1.0
    assert ratios[2] < 1.04


def test_shell_mass_options_total_mass():
    model, _ = square_plate(3, A_SIDE, T, STEEL, "quad")
    R = rigid_body_modes(model.coordinates)
    for kind in ("consistent", "lumped"):
        _, M = assemble(model, shell_mass=kind)
        np.testing.assert_allclose(np.diag(R.T @ M @ R)[:3], STEEL.rho * T, rtol=1e-12)


def test_triangle_stiffness_symmetric_positive_semidefinite():
    X = np.array([[[0, 0, 0], [1, 0, 0.1], [0.2, 0.9, 0.0]]], dtype=float)
    k = triangle_stiffness(X, np.array([T]), np.array([STEEL.E]), np.array([STEEL.nu]))[0]
    np.testing.assert_allclose(k, k.T, rtol=0, atol=1e-9 * np.abs(k).max())
    ev = np.linalg.eigvalsh(k)
    assert np.sum(ev < 1e-9 * ev.max()) == 6  # exactly the rigid-body modes
