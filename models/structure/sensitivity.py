"""Eigenvalue and mode-shape derivatives of ``K phi = lambda M phi`` (Nelson's method).

For a simple eigenpair ``(lambda_k, phi_k)`` with ``phi_k^T M phi_k = 1`` and matrix derivatives
``dK, dM`` with respect to a parameter ``p``::

    d lambda_k = phi_k^T (dK - lambda_k dM) phi_k
    (K - lambda_k M) v = -(dK - lambda_k dM) phi_k + d lambda_k M phi_k,   v_j = 0
    d phi_k = v + c phi_k,   c = -phi_k^T M v - 1/2 phi_k^T dM phi_k

(Nelson 1976): the singular system is made regular by pinning the DOF ``j`` where the mode is
largest, and ``c`` restores the normalisation ``d(phi^T M phi) = 0``. It needs no other mode, so
it is exact for a truncated modal set; one sparse LU per mode serves every parameter. The
eigenpairs must be accurate: the result inherits their residual.

Rigid-body modes (the first ``n_rigid``, ``lambda = 0``): a parameter that keeps rigid motions
strain-free (``dK Phi_r = 0``: any stiffness of a free structure) leaves them at zero frequency,
and the derivative of the (degenerate) rigid basis is taken as
``d Phi_r = -1/2 Phi_r (Phi_r^T dM Phi_r)``, which keeps ``Phi_r^T M Phi_r = I`` and the rigid
subspace; only the projector ``Phi_r Phi_r^T`` is physical, and its derivative is exact.

Matrix derivatives: `matrix_derivatives` differentiates any assembly ``p -> (K, M)`` by
Richardson-extrapolated central differences (`central_difference`), exact up to rounding for
matrices polynomial of degree <= 4 in ``p`` (moduli, densities, a rod's area r^2 and bending
inertia r^4) and fourth-order accurate otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from models.structure.errors import FEError

__all__ = ["ModalSensitivity", "central_difference", "matrix_derivatives", "modal_sensitivities"]

Matrix = sp.spmatrix | np.ndarray


@dataclass(frozen=True)
class ModalSensitivity:
    """Derivatives of the modes with respect to one parameter.

    Attributes
    ----------
    d_eigenvalues : (n_modes,) d lambda / dp, (rad/s)^2 per parameter unit; 0 for rigid modes
    d_shapes : (n_dof, n_modes) d phi / dp in the space of the given shapes
    eigenvalues : (n_modes,) the nominal lambda = omega^2
    """

    d_eigenvalues: np.ndarray
    d_shapes: np.ndarray
    eigenvalues: np.ndarray

    @property
    def d_omega(self) -> np.ndarray:
        """d omega / dp, rad/s per parameter unit (0 for rigid modes)."""
        omega = np.sqrt(np.maximum(self.eigenvalues, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(omega > 0, self.d_eigenvalues / (2 * omega), 0.0)

    @property
    def d_frequencies_hz(self) -> np.ndarray:
        """d f / dp, Hz per parameter unit."""
        return self.d_omega / (2 * np.pi)


def _sparse(A: Matrix | None, n: int) -> sp.csc_matrix:
    if A is None:
        return sp.csc_matrix((n, n))
    A = sp.csc_matrix(A)
    if A.shape != (n, n):
        raise FEError(f"matrix derivative has shape {A.shape}, expected {(n, n)}")
    return A


def modal_sensitivities(
    K: Matrix,
    M: Matrix,
    dK: Matrix | Sequence[Matrix | None] | None,
    dM: Matrix | Sequence[Matrix | None] | None,
    eigenvalues: np.ndarray,
    shapes: np.ndarray,
    n_rigid: int = 0,
    rigid_tol: float = 1e-6,
) -> list[ModalSensitivity]:
    """Exact derivatives of the given eigenpairs for one or more parameters.

    Parameters
    ----------
    K, M : (n, n) sparse or dense, symmetric
        Stiffness and mass in the space of ``shapes`` (e.g. after constraint reduction).
    dK, dM : matrix, None (zero), or a sequence of them (one per parameter, same length)
        Derivatives of K and M with respect to each parameter.
    eigenvalues : (m,) lambda = omega^2, rad^2/s^2, ascending; the first ``n_rigid`` are rigid
    shapes : (n, m) M-normalised eigenvectors
    n_rigid : int
        Number of leading rigid-body modes.
    rigid_tol : float
        Largest accepted ``|dK Phi_r| / |dK|`` (a parameter that strains rigid motions).

    Returns
    -------
    list of ModalSensitivity, one per parameter.

    Raises
    ------
    FEError
        Shape mismatch, a repeated flexible eigenvalue (singular bordered system), or a
        parameter that strains the rigid-body modes.
    """
    single = not isinstance(dK, list | tuple)
    dKs = [dK] if single else list(dK)
    dMs = [dM] if single and not isinstance(dM, list | tuple) else list(dM)  # type: ignore[arg-type]
    if len(dKs) != len(dMs):
        raise FEError(f"{len(dKs)} stiffness derivatives but {len(dMs)} mass derivatives")
    K, M = sp.csc_matrix(K), sp.csc_matrix(M)
    n = K.shape[0]
    lam = np.asarray(eigenvalues, float)
    phi = np.asarray(shapes, float)
    if phi.shape != (n, lam.size):
        raise FEError(f"shapes have shape {phi.shape}, expected {(n, lam.size)}")
    dKs = [_sparse(A, n) for A in dKs]
    dMs = [_sparse(A, n) for A in dMs]
    d_lam = np.zeros((len(dKs), lam.size))
    d_phi = np.zeros((len(dKs), n, lam.size))
    Mphi = M @ phi
    for p, (A, B) in enumerate(zip(dKs, dMs, strict=True)):
        _rigid(A, B, phi[:, :n_rigid], rigid_tol, d_phi[p])
    for k in range(n_rigid, lam.size):
        _flexible(K, M, dKs, dMs, lam[k], phi[:, k], Mphi[:, k], k, d_lam[:, k], d_phi[:, :, k])
    return [ModalSensitivity(d_lam[p], d_phi[p], lam) for p in range(len(dKs))]


def _rigid(dK, dM, phi_r: np.ndarray, tol: float, out: np.ndarray) -> None:
    if phi_r.shape[1] == 0:
        return
    strain = np.abs(dK @ phi_r).max(initial=0.0)
    scale = abs(dK).max() * np.abs(phi_r).max() if dK.nnz else 0.0
    if scale and strain > tol * scale:
        raise FEError(
            f"parameter strains the rigid-body modes (|dK Phi_r| = {strain:.3g}, "
            f"relative {strain / scale:.3g}): rigid modes would not stay at zero frequency"
        )
    out[:, : phi_r.shape[1]] = -0.5 * phi_r @ (phi_r.T @ (dM @ phi_r))


def _flexible(K, M, dKs, dMs, lam_k, phi_k, Mphi_k, k, d_lam_k, d_phi_k) -> None:
    """Nelson's method: pin the largest DOF of the mode, solve the sparse remainder of
    ``(K - lambda M) v = -(dK - lambda dM) phi + d lambda M phi``, then add ``c phi`` to keep the
    normalisation. Pinning keeps the system sparse (a dense border would fill the LU)."""
    n = K.shape[0]
    j = int(np.argmax(np.abs(phi_k) * np.sqrt(np.abs(M.diagonal()) + 1e-300)))
    keep = np.r_[0:j, j + 1 : n]
    A = (K - lam_k * M)[keep][:, keep].tocsc()
    rhs = np.zeros((n, len(dKs)))
    for p, (dK, dM) in enumerate(zip(dKs, dMs, strict=True)):
        F = dK @ phi_k - lam_k * (dM @ phi_k)
        d_lam_k[p] = phi_k @ F
        rhs[:, p] = -F + d_lam_k[p] * Mphi_k
    try:
        sol = spla.splu(A).solve(rhs[keep])
    except RuntimeError as exc:
        raise FEError(
            f"mode {k}: Nelson system singular (repeated eigenvalue {lam_k:.6g}); "
            "derivatives of degenerate modes are not unique"
        ) from exc
    v = np.zeros((n, len(dKs)))
    v[keep] = sol
    for p, dM in enumerate(dMs):
        c = -(Mphi_k @ v[:, p]) - 0.5 * phi_k @ (dM @ phi_k)
        d_phi_k[p] = v[:, p] + c * phi_k


def central_difference(fun: Callable[[float], Any], p: float, rel_step: float = 0.1) -> Any:
    """``d fun / dp`` by Richardson-extrapolated central differences.

    ``(4 D(h/2) - D(h)) / 3`` with ``D(h) = (fun(p + h) - fun(p - h)) / (2 h)`` and
    ``h = rel_step |p|`` (``rel_step`` if p = 0): exact for ``fun`` polynomial of degree <= 4 in
    ``p`` (a modulus or density enters linearly, a rod's area as r^2, its bending inertia as r^4),
    error O(h^4) otherwise. The rounding error is about ``eps |fun| p / h``; a large step matters
    when the result is contracted against near-null vectors (the strain energy of a stiffened,
    nearly rigid mirror): with ``rel_step = 1e-4`` the eigenvalue derivatives of the stiffened
    TPF mirror were 5.6e-4 off, with 0.1 they agree with finite differences of the eigenvalues.
    ``fun`` returns anything closed under subtraction and scaling (arrays, sparse matrices).
    """
    h = rel_step * (abs(p) if p != 0 else 1.0)

    def central(step: float):
        return (fun(p + step) - fun(p - step)) / (2 * step)

    return (4 * central(h / 2) - central(h)) / 3


def matrix_derivatives(
    build: Callable[[float], tuple[Matrix, Matrix]], p: float, rel_step: float = 0.1
) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    """``(dK/dp, dM/dp)`` of an assembly ``build(p) -> (K, M)`` by `central_difference`.

    Raises
    ------
    FEError
        The assembly changes size with the parameter.
    """
    shapes = set()

    def stacked(q: float) -> sp.csc_matrix:
        K, M = (sp.csc_matrix(a) for a in build(q))
        shapes.add((K.shape, M.shape))
        if len(shapes) > 1:
            raise FEError("the assembly changes size with the parameter (topology must be fixed)")
        return sp.block_diag([K, M], format="csc")

    d = central_difference(stacked, p, rel_step)
    n = next(iter(shapes))[0][0]
    return sp.csc_matrix(d[:n, :n]), sp.csc_matrix(d[n:, n:])
