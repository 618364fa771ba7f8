"""Flat shell triangle and quadrilateral, 6 DOF per node, batched over elements.

Formulation
-----------
Triangle (3 nodes, flat): element axes e1 along edge 1-2, e3 the normal (nodes counter-clockwise
about e3), e2 = e3 x e1; local DOF per node (u, v, w, rx, ry, rz).

* Membrane: Allman's triangle (Allman 1984), a 6-node quadratic (LST) displacement field whose
  mid-side values are ``(u_i + u_j)/2 + (L_ij / 8)(rz_j - rz_i) n_ij`` (n_ij the outward edge
  normal), integrated exactly with 3 points. Its spurious mode (equal drilling rotations, no
  displacement) is removed by a Hughes-Brezzi-type penalty
  ``DRILLING_PENALTY * G * t * A * (mean(rz) - omega_c)^2 / 2`` with omega_c the in-plane rotation
  (dv/dx - du/dy)/2 at the centroid; it vanishes in rigid motion and constant strain.
* Bending: the discrete Kirchhoff triangle (DKT, Batoz-Bathe-Ho 1980): quadratic slope fields,
  Kirchhoff constraints at corners and mid-sides, cubic w and linear normal slope along edges;
  thin-plate (no transverse shear), 3-point exact integration.
* Membrane-bending coupling only through the element's orientation in space (flat facets).

Quadrilateral (4 nodes around the edge, may be warped): the average of the two diagonal
splits, i.e. the four corner triangles (1,2,3), (1,3,4), (1,2,4), (2,3,4) each with weight 1/2.
Each facet is flat, so warping needs no correction, and the result does not depend on which
diagonal is chosen.

Mass: translational only (rotary inertia of the thin plate neglected), linear consistent
``rho t A / 12 (1 + delta_ij)`` per direction, or lumped ``rho t A / 3`` per node.
"""

from __future__ import annotations

import numpy as np

from models.structure.errors import FEError

__all__ = [
    "DRILLING_PENALTY",
    "SHELL_MASS_OPTIONS",
    "shell_triangles",
    "triangle_mass",
    "triangle_stiffness",
]

#: Drilling penalty factor (times G t A): removes the zero-energy drilling mode of Allman's
#: triangle. It stiffens in-plane bending: a 5 x 1 quad in-plane cantilever strip (L/b = 10)
#: gave first-frequency errors +34% (1e-4), +35% (1e-3), +41% (1e-2), +56% (1); 1e-3 is within
#: 1% of the unpenalised element while keeping the rigid-body count exact.
DRILLING_PENALTY = 1e-3
SHELL_MASS_OPTIONS = ("consistent", "lumped")

_EDGES = ((0, 1), (1, 2), (2, 0))  # mid-side nodes 3, 4, 5
_GAUSS = np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
_MEMBRANE = np.array([0, 1, 5])  # u, v, rz within a node's 6 local DOF
_BENDING = np.array([2, 3, 4])  # w, rx, ry
_QUAD_SPLIT = ((0, 1, 2), (0, 2, 3), (0, 1, 3), (1, 2, 3))


def shell_triangles(connectivity: list[tuple[int, ...]]) -> tuple[np.ndarray, np.ndarray]:
    """Corner-triangle node triples (nt, 3) and weights (nt,) of triangles and quads."""
    tris, weights = [], []
    for nodes in connectivity:
        if len(nodes) == 3:
            tris.append(nodes)
            weights.append(1.0)
        else:
            tris.extend(tuple(nodes[i] for i in t) for t in _QUAD_SPLIT)
            weights.extend([0.5] * 4)
    return np.array(tris, dtype=int).reshape(-1, 3), np.array(weights)


def _frames(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rotation (nt,3,3) rows e1,e2,e3; local x, y (nt,3); areas (nt,)."""
    d1, d2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    normal = np.cross(d1, d2)
    twice_area = np.linalg.norm(normal, axis=1)
    e1 = d1 / np.linalg.norm(d1, axis=1)[:, None]
    e3 = normal / twice_area[:, None]
    rot = np.stack([e1, np.cross(e3, e1), e3], axis=1)
    local = np.einsum("eij,enj->eni", rot, X - X[:, :1])
    return rot, local[..., 0], local[..., 1], twice_area / 2.0


def _shape_derivatives(x: np.ndarray, y: np.ndarray, area: np.ndarray, L: np.ndarray):
    """d/dx and d/dy of the 6 quadratic shape functions at area coordinates L, (nt, 6) each."""
    j, k = [1, 2, 0], [2, 0, 1]
    dLdx = (y[:, j] - y[:, k]) / (2 * area[:, None])
    dLdy = (x[:, k] - x[:, j]) / (2 * area[:, None])
    cols_x = [(4 * L[i] - 1) * dLdx[:, i] for i in range(3)]
    cols_y = [(4 * L[i] - 1) * dLdy[:, i] for i in range(3)]
    for a, b in _EDGES:
        cols_x.append(4 * (L[b] * dLdx[:, a] + L[a] * dLdx[:, b]))
        cols_y.append(4 * (L[b] * dLdy[:, a] + L[a] * dLdy[:, b]))
    return np.stack(cols_x, axis=1), np.stack(cols_y, axis=1)


def _allman_maps(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u and v at the 6 LST nodes from the 9 membrane DOF (u, v, rz per node): (nt, 6, 9) each."""
    nt = x.shape[0]
    Gu, Gv = np.zeros((nt, 6, 9)), np.zeros((nt, 6, 9))
    for a in range(3):
        Gu[:, a, 3 * a] = 1.0
        Gv[:, a, 3 * a + 1] = 1.0
    for m, (i, j) in enumerate(_EDGES):
        dx, dy = x[:, j] - x[:, i], y[:, j] - y[:, i]
        for n in (i, j):
            Gu[:, 3 + m, 3 * n] = 0.5
            Gv[:, 3 + m, 3 * n + 1] = 0.5
        # (L/8) n_out with n_out L = (dy, -dx) for counter-clockwise nodes.
        Gu[:, 3 + m, 3 * j + 2], Gu[:, 3 + m, 3 * i + 2] = dy / 8, -dy / 8
        Gv[:, 3 + m, 3 * j + 2], Gv[:, 3 + m, 3 * i + 2] = -dx / 8, dx / 8
    return Gu, Gv


def _dkt_maps(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slopes w,x and w,y at the 6 nodes from the 9 bending DOF (w, rx, ry): (nt, 6, 9) each.

    Small rotations give w,x = -ry and w,y = rx at the corners.
    """
    nt = x.shape[0]
    Bx, By = np.zeros((nt, 6, 9)), np.zeros((nt, 6, 9))
    for a in range(3):
        Bx[:, a, 3 * a + 2] = -1.0
        By[:, a, 3 * a + 1] = 1.0
    for m, (i, j) in enumerate(_EDGES):
        dx, dy = x[:, j] - x[:, i], y[:, j] - y[:, i]
        length = np.hypot(dx, dy)
        t = np.stack([dx, dy], axis=1) / length[:, None]
        n = np.stack([t[:, 1], -t[:, 0]], axis=1)
        # mid-side slope = t 1.5 (w_j - w_i)/L + (-t t^T / 4 + n n^T / 2)(slope_i + slope_j)
        P = -0.25 * np.einsum("ea,eb->eab", t, t) + 0.5 * np.einsum("ea,eb->eab", n, n)
        for node, sign in ((i, -1.0), (j, 1.0)):
            Bx[:, 3 + m, 3 * node] = sign * 1.5 * t[:, 0] / length
            By[:, 3 + m, 3 * node] = sign * 1.5 * t[:, 1] / length
            # corner slope (w,x, w,y) = (-ry, rx)
            Bx[:, 3 + m, 3 * node + 1] += P[:, 0, 1]
            Bx[:, 3 + m, 3 * node + 2] += -P[:, 0, 0]
            By[:, 3 + m, 3 * node + 1] += P[:, 1, 1]
            By[:, 3 + m, 3 * node + 2] += -P[:, 1, 0]
    return Bx, By


def _plane_stress(E: np.ndarray, nu: np.ndarray) -> np.ndarray:
    D = np.zeros((E.size, 3, 3))
    c = E / (1 - nu**2)
    D[:, 0, 0] = D[:, 1, 1] = c
    D[:, 0, 1] = D[:, 1, 0] = c * nu
    D[:, 2, 2] = c * (1 - nu) / 2
    return D


def _local_stiffness(x, y, area, t, E, nu) -> np.ndarray:
    """Local 18x18 stiffness (nt, 18, 18)."""
    nt = x.shape[0]
    D = _plane_stress(E, nu)
    Gu, Gv = _allman_maps(x, y)
    Sx, Sy = _dkt_maps(x, y)
    km, kb = np.zeros((nt, 9, 9)), np.zeros((nt, 9, 9))
    for L in _GAUSS:
        Nx, Ny = _shape_derivatives(x, y, area, L)
        Bm = np.stack(
            [
                np.einsum("ea,eaj->ej", Nx, Gu),
                np.einsum("ea,eaj->ej", Ny, Gv),
                np.einsum("ea,eaj->ej", Ny, Gu) + np.einsum("ea,eaj->ej", Nx, Gv),
            ],
            axis=1,
        )
        Bb = np.stack(
            [
                np.einsum("ea,eaj->ej", Nx, Sx),
                np.einsum("ea,eaj->ej", Ny, Sy),
                np.einsum("ea,eaj->ej", Ny, Sx) + np.einsum("ea,eaj->ej", Nx, Sy),
            ],
            axis=1,
        )
        w = (area / 3.0)[:, None, None]
        km += w * np.einsum("eki,ekl,elj->eij", Bm, D, Bm) * t[:, None, None]
        kb += w * np.einsum("eki,ekl,elj->eij", Bb, D, Bb) * (t**3 / 12.0)[:, None, None]
    Nx, Ny = _shape_derivatives(x, y, area, np.full(3, 1 / 3))
    omega = 0.5 * (np.einsum("ea,eaj->ej", Nx, Gv) - np.einsum("ea,eaj->ej", Ny, Gu))
    g = -omega
    g[:, 2::3] += 1.0 / 3.0
    G = E / (2 * (1 + nu))
    km += (DRILLING_PENALTY * G * t * area)[:, None, None] * np.einsum("ei,ej->eij", g, g)
    k = np.zeros((nt, 18, 18))
    mem = (6 * np.arange(3)[:, None] + _MEMBRANE[None]).ravel()
    ben = (6 * np.arange(3)[:, None] + _BENDING[None]).ravel()
    k[:, mem[:, None], mem[None, :]] = km
    k[:, ben[:, None], ben[None, :]] = kb
    return k


def triangle_stiffness(X: np.ndarray, t: np.ndarray, E: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Global 18x18 stiffness of flat triangles with corners X (nt, 3, 3), m; arrays (nt,)."""
    rot, x, y, area = _frames(X)
    k = _local_stiffness(x, y, area, t, E, nu)
    T = np.zeros((X.shape[0], 18, 18))
    for b in range(6):
        T[:, 3 * b : 3 * b + 3, 3 * b : 3 * b + 3] = rot
    return np.einsum("eji,ejk,ekl->eil", T, k, T, optimize=True)


def triangle_mass(X: np.ndarray, t: np.ndarray, rho: np.ndarray, kind: str) -> np.ndarray:
    """Global 18x18 translational mass of triangles, ``kind`` in SHELL_MASS_OPTIONS."""
    if kind not in SHELL_MASS_OPTIONS:
        raise FEError(f"shell_mass must be one of {SHELL_MASS_OPTIONS}, got {kind!r}")
    area = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    pattern = (np.ones((3, 3)) + np.eye(3)) / 12.0 if kind == "consistent" else np.eye(3) / 3.0
    m = np.zeros((X.shape[0], 18, 18))
    for d in range(3):
        idx = 6 * np.arange(3) + d
        m[:, idx[:, None], idx[None, :]] = pattern[None]
    return (rho * t * area)[:, None, None] * m
