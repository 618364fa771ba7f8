"""First-order isoparametric solids: tetrahedron (4 nodes), wedge (6) and hexahedron (8).

Translational DOF only (a node connected only to solids has no rotational stiffness: constrain
its rotations, as NASTRAN's AUTOSPC does). Node order as NASTRAN's CTETRA, CPENTA and CHEXA:

* tetrahedron G1..G4, any orientation;
* wedge: triangle G1 G2 G3, then G4 G5 G6 opposite G1 G2 G3;
* hexahedron: face G1 G2 G3 G4 (around its edge), then G5..G8 opposite G1..G4.

Formulation
-----------
Isotropic linear elasticity, Voigt order (xx, yy, zz, xy, yz, zx) with engineering shear
strains. Tetrahedron: constant strain (exact). Wedge: linear triangle x linear in the third
direction, 3-point triangle rule x 2-point Gauss. Hexahedron: trilinear, 2x2x2 Gauss, with
Wilson's incompatible bending modes (1 - xi^2 etc., 9 internal DOF condensed statically) in
Taylor's form (their derivatives taken with the centre Jacobian, scaled by det J0 / det J), so
that it passes the patch test and bends without shear locking: a rectangular hexahedron
represents pure bending exactly.

Mass: consistent ``rho integral N^T N dV`` (exact with these rules for straight-edged
elements) or lumped ``rho V / n`` per node and direction.
"""

from __future__ import annotations

import numpy as np

from models.structure.errors import FEError

__all__ = ["SOLID_MASS_OPTIONS", "check_solid", "solid_mass", "solid_stiffness"]

SOLID_MASS_OPTIONS = ("consistent", "lumped")

_G = 1.0 / np.sqrt(3.0)
_HEX_CORNERS = np.array(
    [
        [-1, -1, -1],
        [1, -1, -1],
        [1, 1, -1],
        [-1, 1, -1],
        [-1, -1, 1],
        [1, -1, 1],
        [1, 1, 1],
        [-1, 1, 1],
    ],
    dtype=float,
)
_HEX_POINTS = _G * _HEX_CORNERS
_HEX_WEIGHTS = np.ones(8)
_TRI = np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]])
_WEDGE_POINTS = np.array([[a, b, z] for z in (-_G, _G) for a, b in _TRI])
_WEDGE_WEIGHTS = np.full(6, 1.0 / 6.0)  # triangle area 1/2 over 3 points, times 1 per Gauss pt
_TET_POINTS = np.array([[0.25, 0.25, 0.25]])
_TET_WEIGHTS = np.array([1.0 / 6.0])
_A, _B = (5.0 - np.sqrt(5.0)) / 20.0, (5.0 + 3.0 * np.sqrt(5.0)) / 20.0
_TET_MASS_POINTS = np.array([[_A, _A, _A], [_B, _A, _A], [_A, _B, _A], [_A, _A, _B]])
_TET_MASS_WEIGHTS = np.full(4, 1.0 / 24.0)


def _hex(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trilinear shape functions (8,) and derivatives d/dxi (3, 8) at p = (xi, eta, zeta)."""
    c = _HEX_CORNERS
    f = 1.0 + c * p  # (8, 3)
    n = f.prod(axis=1) / 8.0
    d = np.stack([c[:, k] * np.prod(np.delete(f, k, axis=1), axis=1) / 8.0 for k in range(3)])
    return n, d


def _wedge(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wedge shape functions at p = (L2, L3, zeta): triangle L1 = 1 - L2 - L3."""
    a, b, z = p
    tri = np.array([1.0 - a - b, a, b])
    dtri = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])
    lo, hi = (1.0 - z) / 2.0, (1.0 + z) / 2.0
    n = np.concatenate([tri * lo, tri * hi])
    d = np.vstack(
        [np.concatenate([dtri * lo, dtri * hi], axis=1), np.concatenate([-tri, tri]) / 2.0]
    )
    return n, d


def _tet(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear tetrahedron shape functions at p = (L2, L3, L4)."""
    n = np.array([1.0 - p.sum(), *p])
    d = np.hstack([-np.ones((3, 1)), np.eye(3)])
    return n, d


_RULES = {
    4: (_tet, _TET_POINTS, _TET_WEIGHTS, _TET_MASS_POINTS, _TET_MASS_WEIGHTS),
    6: (_wedge, _WEDGE_POINTS, _WEDGE_WEIGHTS, _WEDGE_POINTS, _WEDGE_WEIGHTS),
    8: (_hex, _HEX_POINTS, _HEX_WEIGHTS, _HEX_POINTS, _HEX_WEIGHTS),
}


def _jacobians(X: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(ne, 3, 3) Jacobians dx/dxi (rows: d/dxi_k) of elements X (ne, n, 3)."""
    return np.einsum("kn,enj->ekj", d, X)


def check_solid(X: np.ndarray, what: str) -> None:
    """FEError unless det J has one sign, bounded away from 0, at every integration point."""
    shape, points, *_ = _RULES[len(X)]
    det = np.array([np.linalg.det(_jacobians(X[None], shape(p)[1])[0]) for p in points])
    scale = np.max(np.ptp(X, axis=0)) ** 3
    if not (np.all(det > 1e-10 * scale) or np.all(det < -1e-10 * scale)):
        raise FEError(f"{what} is inverted, degenerate or badly distorted (det J = {det})")


def _elasticity(E: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """(ne, 6, 6) isotropic elasticity matrices, Voigt order xx yy zz xy yz zx."""
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    D = np.zeros((E.size, 6, 6))
    D[:, :3, :3] = lam[:, None, None]
    D[:, [0, 1, 2], [0, 1, 2]] += 2.0 * mu[:, None]
    D[:, [3, 4, 5], [3, 4, 5]] = mu[:, None]
    return D


def _strain(g: np.ndarray) -> np.ndarray:
    """(ne, 6, 3 n) strain-displacement matrices from gradients g (ne, 3, n) = dN/dx."""
    ne, _, n = g.shape
    B = np.zeros((ne, 6, 3, n))
    for i in range(3):
        B[:, i, i] = g[:, i]
    for row, (i, j) in zip((3, 4, 5), ((0, 1), (1, 2), (2, 0)), strict=True):
        B[:, row, i] = g[:, j]
        B[:, row, j] = g[:, i]
    return B.transpose(0, 1, 3, 2).reshape(ne, 6, 3 * n)


def _incompatible(p: np.ndarray) -> np.ndarray:
    """d/dxi (3, 3) of Wilson's modes 1 - xi^2, 1 - eta^2, 1 - zeta^2 (columns)."""
    return np.diag(-2.0 * p)


def solid_stiffness(X: np.ndarray, E: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """(ne, 3 n, 3 n) stiffness over (x, y, z) of each node, for elements X (ne, n, 3), m.

    ``E`` (Pa) and ``nu`` per element. Hexahedra carry the condensed incompatible modes.
    """
    ne, n, _ = X.shape
    shape, points, weights, *_ = _RULES[n]
    D = _elasticity(E, nu)
    K = np.zeros((ne, 3 * n, 3 * n))
    hexa = n == 8
    if hexa:
        J0 = _jacobians(X, shape(np.zeros(3))[1])
        inv0, det0 = np.linalg.inv(J0), np.linalg.det(J0)
        Kci, Kii = np.zeros((ne, 3 * n, 9)), np.zeros((ne, 9, 9))
    for p, w in zip(points, weights, strict=True):
        d = shape(p)[1]
        J = _jacobians(X, d)
        det = np.linalg.det(J)
        B = _strain(np.linalg.solve(J, np.broadcast_to(d, (ne, 3, n))))
        dv = (w * np.abs(det))[:, None, None]
        DB = D @ B
        K += dv * np.einsum("eki,ekj->eij", B, DB)
        if hexa:
            gi = np.einsum("eij,jk->eik", inv0, _incompatible(p)) * (det0 / det)[:, None, None]
            Bi = _strain(gi)
            Kci += dv * np.einsum("eki,ekj->eij", DB, Bi)
            Kii += dv * np.einsum("eki,ekj->eij", Bi, D @ Bi)
    if hexa:
        K -= Kci @ np.linalg.solve(Kii, Kci.transpose(0, 2, 1))
    return 0.5 * (K + K.transpose(0, 2, 1))


def solid_mass(X: np.ndarray, rho: np.ndarray, kind: str) -> np.ndarray:
    """(ne, 3 n, 3 n) mass over (x, y, z) of each node; ``rho`` kg/m^3 per element."""
    if kind not in SOLID_MASS_OPTIONS:
        raise FEError(f"solid mass must be one of {SOLID_MASS_OPTIONS}, got {kind!r}")
    ne, n, _ = X.shape
    shape, _, _, points, weights = _RULES[n]
    scalar = np.zeros((ne, n, n))
    for p, w in zip(points, weights, strict=True):
        N, d = shape(p)
        det = np.abs(np.linalg.det(_jacobians(X, d)))
        scalar += (w * det)[:, None, None] * np.outer(N, N)[None]
    scalar *= rho[:, None, None]
    if kind == "lumped":
        total = scalar.sum(axis=(1, 2))
        scalar = (total / n)[:, None, None] * np.eye(n)[None]
    return np.einsum("eij,kl->eikjl", scalar, np.eye(3)).reshape(ne, 3 * n, 3 * n)
