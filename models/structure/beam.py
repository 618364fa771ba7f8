"""3D beam element (Euler-Bernoulli, optionally shear-flexible), batched over elements.

Local axes: x from node 1 to node 2, local z = x cross v (v the orientation vector), y = z cross
x. Element DOF order (u, v, w, rx, ry, rz) at node 1 then node 2. Bending in the local x-y plane
(v, rz = dv/dx) uses Iz; in the x-z plane (w, ry = -dw/dx) uses Iy. Axial and torsion are
linear. Bending is Euler-Bernoulli unless a shear parameter ``phi = 12 E I / (k G A L^2)`` is
given for the plane: the stiffness is then the exact shear-flexible (Timoshenko) two-node
stiffness, ``EI / (L^3 (1 + phi)) [[12, 6L, -12, 6L], [6L, (4 + phi) L^2, -6L, (2 - phi) L^2],
...]``, as NASTRAN's CBAR with K1/K2. The mass keeps the Euler-Bernoulli (Hermite) form and
neglects the rotary inertia of bending.

Mass options
------------
``"consistent"``: cubic-Hermite bending mass, linear axial mass, and torsional inertia
rho Ip L / 6 [[2, 1], [1, 2]] with Ip = Iy + Iz.
``"lumped"``: half the member mass on the three translations of each end, no rotational inertia
(like NASTRAN's default lumped mass for CBAR).
"""

from __future__ import annotations

import numpy as np

from models.structure.errors import FEError

__all__ = ["BEAM_MASS_OPTIONS", "beam_frames", "beam_mass", "beam_stiffness"]

BEAM_MASS_OPTIONS = ("consistent", "lumped")

_BEND_XY = np.array([1, 5, 7, 11])  # v1, rz1, v2, rz2
_BEND_XZ = np.array([2, 4, 8, 10])  # w1, ry1, w2, ry2
_SLOPE_SIGN_XZ = np.array([1.0, -1.0, 1.0, -1.0])  # ry = -dw/dx


def beam_frames(x1: np.ndarray, x2: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (ne,) and rotations (ne, 3, 3) whose rows are the local x, y, z axes."""
    axis = x2 - x1
    length = np.linalg.norm(axis, axis=1)
    ex = axis / length[:, None]
    ez = np.cross(ex, v)
    ez /= np.linalg.norm(ez, axis=1)[:, None]
    ey = np.cross(ez, ex)
    return length, np.stack([ex, ey, ez], axis=1)


def _hermite_stiffness(L: np.ndarray, phi: np.ndarray | None = None) -> np.ndarray:
    """Bending stiffness / EI for DOF (w1, w1', w2, w2'), shape (ne, 4, 4).

    ``phi`` (ne,) is the shear parameter 12 E I / (k G A L^2); None or 0: Euler-Bernoulli.
    """
    phi = np.zeros_like(L) if phi is None else phi
    k = np.array([[12, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]], dtype=float)
    shear = np.array([[0, 0, 0, 0], [0, 1, 0, -1], [0, 0, 0, 0], [0, -1, 0, 1]], dtype=float)
    p = np.array([0, 1, 0, 1])
    scale = L[:, None, None] ** (p[:, None] + p[None, :] - 3.0)
    return (k[None] + phi[:, None, None] * shear[None]) * scale / (1.0 + phi)[:, None, None]


def _hermite_mass(L: np.ndarray) -> np.ndarray:
    """Consistent bending mass / (rho A) for DOF (w1, w1', w2, w2'), shape (ne, 4, 4)."""
    m = np.array(
        [[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]], dtype=float
    )
    p = np.array([0, 1, 0, 1])
    return m[None] / 420.0 * L[:, None, None] ** (p[:, None] + p[None, :] + 1.0)


def _bar(values: np.ndarray) -> np.ndarray:
    """[[1, -1], [-1, 1]] times values (ne,)."""
    return np.array([[1.0, -1.0], [-1.0, 1.0]])[None] * values[:, None, None]


def _bar_mass(values: np.ndarray) -> np.ndarray:
    """[[2, 1], [1, 2]] / 6 times values (ne,)."""
    return np.array([[2.0, 1.0], [1.0, 2.0]])[None] / 6.0 * values[:, None, None]


def _to_global(local: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """T^T k T with T = blockdiag(rot, rot, rot, rot)."""
    ne = rot.shape[0]
    T = np.zeros((ne, 12, 12))
    for b in range(4):
        T[:, 3 * b : 3 * b + 3, 3 * b : 3 * b + 3] = rot
    return np.einsum("eji,ejk,ekl->eil", T, local, T, optimize=True)


def _place(target: np.ndarray, block: np.ndarray, dofs: np.ndarray) -> None:
    target[:, dofs[:, None], dofs[None, :]] += block


def beam_stiffness(
    L: np.ndarray,
    rot: np.ndarray,
    E: np.ndarray,
    G: np.ndarray,
    A,
    Iy,
    Iz,
    J,
    ky: np.ndarray | None = None,
    kz: np.ndarray | None = None,
) -> np.ndarray:
    """Global 12x12 stiffness matrices, shape (ne, 12, 12); all arguments arrays of (ne,).

    ``ky``, ``kz``: shear area factors per element (x-y and x-z planes); NaN or None means rigid
    in shear (Euler-Bernoulli).
    """
    k = np.zeros((L.size, 12, 12))
    _place(k, _bar(E * A / L), np.array([0, 6]))
    _place(k, _bar(G * J / L), np.array([3, 9]))
    phi_xy = _shear_parameter(E * Iz, ky, G * A, L)
    phi_xz = _shear_parameter(E * Iy, kz, G * A, L)
    _place(k, (E * Iz)[:, None, None] * _hermite_stiffness(L, phi_xy), _BEND_XY)
    s = np.outer(_SLOPE_SIGN_XZ, _SLOPE_SIGN_XZ)[None]
    _place(k, (E * Iy)[:, None, None] * _hermite_stiffness(L, phi_xz) * s, _BEND_XZ)
    return _to_global(k, rot)


def _shear_parameter(EI, k, GA, L) -> np.ndarray:
    """12 E I / (k G A L^2) per element, 0 where ``k`` is None or NaN."""
    if k is None:
        return np.zeros_like(L)
    k = np.asarray(k, dtype=float)
    with np.errstate(invalid="ignore"):
        phi = 12.0 * EI / (k * GA * L**2)
    return np.where(np.isnan(k), 0.0, phi)


def beam_mass(L: np.ndarray, rot: np.ndarray, rho, A, Ip, kind: str) -> np.ndarray:
    """Global 12x12 mass matrices, shape (ne, 12, 12), ``kind`` in BEAM_MASS_OPTIONS."""
    if kind not in BEAM_MASS_OPTIONS:
        raise FEError(f"beam_mass must be one of {BEAM_MASS_OPTIONS}, got {kind!r}")
    m = np.zeros((L.size, 12, 12))
    total = rho * A * L
    if kind == "lumped":
        diag = np.array([1, 1, 1, 0, 0, 0, 1, 1, 1, 0, 0, 0], dtype=float) / 2.0
        return total[:, None, None] * np.diag(diag)[None]
    _place(m, _bar_mass(total), np.array([0, 6]))
    _place(m, _bar_mass(rho * Ip * L), np.array([3, 9]))
    _place(m, (rho * A)[:, None, None] * _hermite_mass(L), _BEND_XY)
    s = np.outer(_SLOPE_SIGN_XZ, _SLOPE_SIGN_XZ)[None]
    _place(m, (rho * A)[:, None, None] * _hermite_mass(L) * s, _BEND_XZ)
    return _to_global(m, rot)
