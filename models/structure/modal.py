"""Modal helpers independent of the block framework: influence matrices and modal responses.

Conventions: modal coordinates q with mass-normalised shapes, physical DOF u = Phi q. For forces
F at input DOF and displacements y at output DOF,

    q'' + 2 zeta w q' + w^2 q = Phi_in^T F,    y = Phi_out q,

so the transfer function is ``H(s) = sum_k phi_out_k phi_in_k^T / (s^2 + 2 zeta_k w_k s + w_k^2)``
(N -> m, N m -> rad, per mode). A point is a pair ``(node id, dofs)`` with dofs an integer 0..5
or a NASTRAN string such as ``"123"`` (rows in the order given, digits sorted).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.dof import MOTION_LABELS
from models.structure.eigen import Modes
from models.structure.errors import FEError
from models.structure.model import parse_dofs

__all__ = [
    "dof_labels",
    "expand_points",
    "modal_damping",
    "modal_response",
    "modal_transfer",
    "modal_transfer_derivative",
    "mode_rows",
]

Point = tuple[int, int | str]


def expand_points(points: Sequence[Point]) -> list[tuple[int, int]]:
    """Expand ``(nid, dofs)`` points to a list of ``(nid, dof 0..5)`` rows."""
    rows = []
    for point in points:
        try:
            nid, dofs = point
        except (TypeError, ValueError):
            raise FEError(f"a point must be (node id, dofs), got {point!r}") from None
        if isinstance(dofs, str):
            rows.extend((int(nid), d) for d in parse_dofs(dofs))
        elif isinstance(dofs, int | np.integer) and 0 <= dofs <= 5:
            rows.append((int(nid), int(dofs)))
        else:
            raise FEError(f"DOF of node {nid} must be 0..5 or a string like '123', got {dofs!r}")
    return rows


def dof_labels(points: Sequence[Point]) -> tuple[str, ...]:
    """Signal labels ``"<nid>.<x|y|z|rx|ry|rz>"`` of the expanded points."""
    return tuple(f"{nid}.{MOTION_LABELS[d]}" for nid, d in expand_points(points))


def mode_rows(modes: Modes, points: Sequence[Point]) -> np.ndarray:
    """Rows of the mode shapes at the points: Phi (n_rows, n_modes), m or rad per unit q."""
    index = [modes.row(nid, d) for nid, d in expand_points(points)]
    return modes.shapes[index]


def modal_damping(modes: Modes, zeta: float | Sequence[float]) -> np.ndarray:
    """Modal damping ratios (n_modes,) from a scalar or per-mode sequence (each in [0, 1))."""
    if np.ndim(zeta) > 1 or np.size(zeta) not in (1, modes.n_modes):
        raise FEError(f"damping must be a scalar or {modes.n_modes} values, got {np.size(zeta)}")
    z = np.broadcast_to(np.asarray(zeta, dtype=float), (modes.n_modes,)).copy()
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise FEError(f"damping ratios must lie in [0, 1), got {z.min()}..{z.max()}")
    return z


def modal_transfer(
    omega: np.ndarray, zeta: np.ndarray, f_hz: np.ndarray, modes_first: bool = False
) -> np.ndarray:
    """Per-mode ``1 / (w_k^2 - w^2 + 2 i zeta_k w_k w)`` at frequencies f_hz.

    Parameters
    ----------
    omega : (n_modes,) natural frequencies, rad/s
    zeta : (n_modes,) damping ratios
    f_hz : (n_f,) frequencies, Hz
    modes_first : bool
        Return the ``(n_modes, n_f)`` transpose (contiguous) instead of ``(n_f, n_modes)``.

    Returns
    -------
    complex array, (n_f, n_modes) or (n_modes, n_f), 1 / (rad/s)^2
        Computed in real arithmetic as ``(a - i b) / (a^2 + b^2)``.
    """
    w = 2 * np.pi * np.asarray(f_hz, dtype=float)[None, :]
    wk, zk = np.asarray(omega, float)[:, None], np.asarray(zeta, float)[:, None]
    a = wk**2 - w**2
    b = (-2 * zk * wk) * w
    scale = a * a
    scale += b * b
    np.reciprocal(scale, out=scale)
    g = np.empty(a.shape, dtype=complex)
    np.multiply(a, scale, out=g.real)
    np.multiply(b, scale, out=g.imag)
    return g if modes_first else np.ascontiguousarray(g.T)


def modal_transfer_derivative(
    g: np.ndarray,
    omega: np.ndarray,
    zeta: np.ndarray,
    f_hz: np.ndarray,
    d_eigenvalue: np.ndarray | float = 0.0,
    d_omega: np.ndarray | float = 0.0,
    d_zeta: np.ndarray | float = 0.0,
) -> np.ndarray:
    """First-order change of `modal_transfer` ``g`` (``(n_f, n_modes)``, given) for changes of
    the eigenvalues ``w_k^2`` (rad^2/s^2), the frequencies in the damping term ``w_k`` (rad/s)
    and the damping ratios: ``dg = -g^2 (d lambda + 2 i w (zeta d omega + omega d zeta))``
    (``d_eigenvalue = 2 w_k d_omega`` when both follow one change; each argument broadcasts
    over the modes)."""
    w = 2 * np.pi * np.asarray(f_hz, dtype=float)[:, None]
    d_stiffness = d_eigenvalue + 2j * w * (np.asarray(zeta) * d_omega + np.asarray(omega) * d_zeta)
    return -(g**2) * d_stiffness


def modal_response(
    omega: np.ndarray,
    zeta: np.ndarray,
    phi_out: np.ndarray,
    phi_in: np.ndarray,
    f_hz: np.ndarray,
) -> np.ndarray:
    """Frequency response H(2 pi i f), shape (n_f, n_out, n_in), O(modes) per frequency."""
    g = modal_transfer(omega, zeta, f_hz)
    return np.einsum("ok,fk,ik->foi", phi_out, g, phi_in, optimize=True)
