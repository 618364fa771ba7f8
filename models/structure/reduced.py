"""Fast modal re-analysis for large parameter changes on a reduced basis.

The basis is the nominal modes plus their parameter derivatives (`modal_sensitivities`),
M-orthonormalised: the modes whole, so the nominal point is reproduced exactly, and the
derivatives' complement to them (directions with relative weight below ``drop_tol`` dropped). With
``K(p) = K0 + sum_i dp_i dK_i`` and ``M(p) = M0 + sum_i dp_i dM_i`` (exact for parameters that
enter linearly, such as a modulus or a density; a first-order model otherwise) the projected
problem ``V^T K(p) V q = lambda V^T M(p) V q`` is small and dense and is solved per point; the
modes are ``phi = V q``. The projected matrices are formed once, so one point costs one dense
generalised eigenproblem of the basis size; when the mass does not depend on the parameters (a
modulus), the standard form ``L^-1 K(p) L^-T`` (``M0 = L L^T``) is formed once too and each point
is one standard symmetric eigenproblem (`ReducedBasis.eigen_shapes`: shapes without the
coefficients, the eigenvectors back-transformed at the basis rows only: cut the basis to the rows
needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg import lapack

from models.structure.errors import FEError

__all__ = [
    "DROP_TOL",
    "EIGEN_METHODS",
    "ReducedBasis",
    "ReducedModes",
    "check_drop_tol",
    "orthonormal_complement",
]

#: Default relative Gram eigenvalue below which a derivative direction leaves the basis.
DROP_TOL = 1e-8
#: Relative size of what a projection leaves of a vector inside the projected-off span.
_ROUNDING = 1e-12

#: How `ReducedBasis.eigen_shapes` solves the standard form.
EIGEN_METHODS = ("tridiagonal", "evd")
#: LAPACK workspace per row, enough for the blocked algorithms (block size 64).
_LWORK_PER_ROW = 64


@dataclass(frozen=True)
class ReducedModes:
    """Modes from a reduced-basis solve.

    Attributes
    ----------
    eigenvalues : (m,) lambda = omega^2, rad^2/s^2 (rigid modes set to exactly 0)
    coefficients : (n_basis, m) q, M(p)-normalised
    n_rigid : int
    """

    eigenvalues: np.ndarray
    coefficients: np.ndarray
    n_rigid: int

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies, rad/s (sign-preserving square root)."""
        return np.sign(self.eigenvalues) * np.sqrt(np.abs(self.eigenvalues))

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies, Hz."""
        return self.omega / (2 * np.pi)


class ReducedBasis:
    """Projected stiffness and mass on a basis ``V`` (use `from_modes`).

    Parameters
    ----------
    V : (n, nb) basis (M0-orthonormal)
    k0, m0 : (nb, nb) projected nominal matrices
    dk, dm : sequences of (nb, nb) projected parameter derivatives
    n_rigid : int
        Rigid-body modes expected at every point.
    """

    def __init__(self, V, k0, m0, dk, dm, n_rigid: int = 0) -> None:
        self.V = np.asarray(V, float)
        self.k0, self.m0 = np.asarray(k0, float), np.asarray(m0, float)
        self.dk = [np.asarray(a, float) for a in dk]
        self.dm = [np.asarray(a, float) for a in dm]
        self.n_rigid = int(n_rigid)
        self._standard = _standard_form(self.k0, self.m0, self.dk, self.dm)

    @classmethod
    def from_modes(
        cls,
        K,
        M,
        shapes: np.ndarray,
        derivative_shapes: Sequence[np.ndarray],
        dK: Sequence,
        dM: Sequence,
        n_rigid: int = 0,
        drop_tol: float = DROP_TOL,
    ) -> ReducedBasis:
        """Basis of the nominal modes and their derivatives.

        The modes are kept whole (M-orthonormalised), so the basis reproduces the nominal point
        exactly; the derivatives enter through their M-orthogonal complement to the modes, of
        which the directions with an eigenvalue of its mass Gram matrix below ``drop_tol`` times
        the largest are dropped (`orthonormal_complement`).

        Parameters
        ----------
        K, M : (n, n) nominal matrices (sparse or dense)
        shapes : (n, m) nominal M-normalised modes
        derivative_shapes : sequence of (n, m) d phi / dp_i (e.g. `ModalSensitivity.d_shapes`)
        dK, dM : sequences of (n, n) dK/dp_i, dM/dp_i (None for zero)
        n_rigid : int
        drop_tol : float
            Relative Gram eigenvalue below which a derivative direction is dropped, in (0, 1)
            (default `DROP_TOL`; smaller keeps more directions: a larger basis, closer to the
            full solve away from the nominal point).
        """
        if len(dK) != len(dM):
            raise FEError(f"{len(dK)} stiffness derivatives but {len(dM)} mass derivatives")
        check_drop_tol(drop_tol)
        K, M = sp.csr_matrix(K), sp.csr_matrix(M)
        modes = _m_orthonormal(np.asarray(shapes, float), M)
        derivatives = np.hstack([np.asarray(d, float) for d in derivative_shapes])
        V = np.hstack([modes, orthonormal_complement(derivatives, modes, M, drop_tol)])

        def project(A):
            if A is None:
                return np.zeros((V.shape[1], V.shape[1]))
            P = V.T @ (sp.csr_matrix(A) @ V)
            return 0.5 * (P + P.T)

        return cls(
            V, project(K), project(M), [project(a) for a in dK], [project(a) for a in dM], n_rigid
        )

    @property
    def size(self) -> int:
        """Number of basis vectors."""
        return self.V.shape[1]

    def matrices(self, dp: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Projected ``K(p), M(p)`` for parameter changes ``dp`` (one per derivative)."""
        dp = np.atleast_1d(np.asarray(dp, float))
        if dp.size != len(self.dk):
            raise FEError(f"{dp.size} parameter changes for {len(self.dk)} parameters")
        k = self.k0 + sum(d * a for d, a in zip(dp, self.dk, strict=True))
        m = self.m0 + sum(d * a for d, a in zip(dp, self.dm, strict=True))
        return k, m

    def solve(self, dp: Sequence[float], lambda_max: float | None = None) -> ReducedModes:
        """Modes at ``p0 + dp`` (eigenvalues up to ``lambda_max`` if given, rad^2/s^2)."""
        lam, q = self._eigen(dp, lambda_max)
        if self._standard is not None:
            q = sla.solve_triangular(self._standard.L, q, lower=True, trans="T")
        return ReducedModes(lam, q, self.n_rigid)

    def eigen_shapes(
        self, dp: Sequence[float], lambda_max: float | None = None, method: str = "tridiagonal"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (rad^2/s^2, rigid modes exactly 0) and mode shapes ``V q`` (n, m) at
        ``p0 + dp``, up to ``lambda_max`` if given: what `solve` and `shapes` give together,
        without forming the coefficients ``q`` when the mass does not depend on the parameters.

        ``method`` (`EIGEN_METHODS`, used with a parameter-independent mass): ``"tridiagonal"``
        (default) reduces the standard form to tridiagonal and applies its Householder
        reflectors to the rows of ``V L^-T`` only (`_tridiagonal_eigen`; use it on a basis cut
        to the rows needed, whose ``V`` is small); ``"evd"`` solves the whole standard form
        (``eigh(driver="evd")``) and multiplies ``V L^-T`` by all its eigenvectors: the same
        eigenpairs, slower (kept for comparison)."""
        if method not in EIGEN_METHODS:
            raise FEError(f"eigen_shapes: method must be one of {EIGEN_METHODS}, got {method!r}")
        if self._standard is not None and method == "tridiagonal":
            lam, shapes = _tridiagonal_eigen(self._standard_matrix(dp), self._standard_shapes)
            return self._kept(lam, shapes, lambda_max)
        lam, q = self._eigen(dp, lambda_max)
        return lam, (self.V if self._standard is None else self._standard_shapes) @ q

    @cached_property
    def _standard_shapes(self) -> np.ndarray:
        """``V L^-T``, the basis of the standard-form coefficients (n, nb)."""
        return sla.solve_triangular(self._standard.L, self.V.T, lower=True).T

    def _standard_matrix(self, dp: Sequence[float]) -> np.ndarray:
        """``L^-1 K(p) L^-T`` at ``p0 + dp``."""
        dp = np.atleast_1d(np.asarray(dp, float))
        if dp.size != len(self.dk):
            raise FEError(f"{dp.size} parameter changes for {len(self.dk)} parameters")
        st = self._standard
        return st.k0 + sum(d * a for d, a in zip(dp, st.dk, strict=True))

    def _eigen(self, dp: Sequence[float], lambda_max: float | None) -> tuple[np.ndarray, ...]:
        """Eigenvalues (rigid set to 0) and eigenvectors: M-normalised coefficients, or with a
        parameter-independent mass those of the standard form ``L^-1 K(p) L^-T``."""
        # measured on the nominal TPF basis (n = 680, one thread, load 7): the standard form by
        # evd 105-136 ms, by evr with a subset 168 ms, the generalised gvd 210 ms
        if self._standard is not None:
            k = self._standard_matrix(dp)
            lam, q = sla.eigh(k, driver="evd", overwrite_a=True, check_finite=False)
        else:
            k, m = self.matrices(dp)
            lam, q = sla.eigh(k, m, driver="gvd")
        return self._kept(lam, q, lambda_max)

    def _kept(
        self, lam: np.ndarray, vectors: np.ndarray, lambda_max: float | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ascending eigenpairs up to ``lambda_max``, the rigid eigenvalues set to 0."""
        if lambda_max is not None:
            keep = int(np.searchsorted(lam, float(lambda_max), side="right"))
            lam, vectors = lam[:keep], vectors[:, :keep]
        if lam.size < self.n_rigid:
            raise FEError(f"only {lam.size} modes found, fewer than n_rigid={self.n_rigid}")
        lam = lam.copy()
        lam[: self.n_rigid] = 0.0
        return lam, vectors

    def shapes(self, modes: ReducedModes, rows: np.ndarray | slice | None = None) -> np.ndarray:
        """Mode shapes ``V[rows] q`` in the space of the basis, (n_rows, m)."""
        V = self.V if rows is None else self.V[rows]
        return V @ modes.coefficients


def check_drop_tol(drop_tol: float) -> None:
    """Raise `FEError` unless ``drop_tol`` is in (0, 1) (`ReducedBasis.from_modes`)."""
    if not 0 < drop_tol < 1:
        raise FEError(f"drop_tol must be in (0, 1), got {drop_tol!r}")


def _m_orthonormal(shapes: np.ndarray, M) -> np.ndarray:
    """``shapes`` made M-orthonormal by the Cholesky factor of their mass Gram matrix (the same
    span; M-normalised modes are left unchanged to rounding)."""
    gram = shapes.T @ (M @ shapes)
    try:
        L = np.linalg.cholesky(0.5 * (gram + gram.T))
    except np.linalg.LinAlgError:
        raise FEError("the nominal mode shapes are linearly dependent in the mass norm") from None
    return sla.solve_triangular(L, shapes.T, lower=True).T


def orthonormal_complement(X: np.ndarray, Q: np.ndarray, M, drop_tol: float) -> np.ndarray:
    """An M-orthonormal basis of the part of ``span(X)`` M-orthogonal to the M-orthonormal
    ``Q``: ``X`` projected off ``Q`` twice (classical Gram-Schmidt, twice is enough), then the
    eigenvectors of its mass Gram matrix whose eigenvalue exceeds ``drop_tol`` times the
    largest, and a last projection off ``Q`` against rounding. The Gram matrix weighs each
    column by its size, so a large derivative (a mode that changes much) counts for more.
    Measured on the TPF truss-modulus basis (587 modes to 1.15 f_max, 581 nonzero
    derivatives), flexible frequencies against full FE re-solves at truss-modulus scales 0.8 /
    1.2: drop_tol 1e-7: 692 vectors, 1.0e-5 / 8.0e-6; 1e-8: 711, 2.8e-6 / 8.5e-7; 1e-10: 749,
    1.2e-6 / 2.9e-8 (the former basis, of the modes and derivatives dropped together: 680
    vectors, 1.7e-5 / 1.1e-5, and 4.1e-6 at the nominal point itself)."""
    if X.shape[1] == 0:
        return np.zeros((Q.shape[0], 0))
    # what the projection leaves of a column inside span(Q) is rounding: never a direction
    floor = _ROUNDING**2 * float(np.max(np.einsum("ij,ij->j", X, M @ X)))
    for _ in range(2):
        X = X - Q @ (Q.T @ (M @ X))
    gram = X.T @ (M @ X)
    w, U = np.linalg.eigh(0.5 * (gram + gram.T))
    keep = w > max(drop_tol * w[-1], floor)
    Y = X @ (U[:, keep] / np.sqrt(w[keep]))
    return Y - Q @ (Q.T @ (M @ Y))


@dataclass(frozen=True)
class _StandardForm:
    """``M0 = L L^T`` and the projected stiffness in standard form, ``L^-1 K L^-T``."""

    L: np.ndarray
    k0: np.ndarray
    dk: tuple[np.ndarray, ...]


def _standard_form(k0, m0, dk, dm) -> _StandardForm | None:
    """The standard form of ``K(p) q = lambda M0 q`` when the mass does not depend on the
    parameters (formed once: each point is then one standard symmetric eigenproblem), else
    None."""
    if any(np.any(a) for a in dm):
        return None
    try:
        L = np.linalg.cholesky(m0)
    except np.linalg.LinAlgError:
        raise FEError("projected mass m0 is not positive definite") from None

    def congruent(A: np.ndarray) -> np.ndarray:
        X = sla.solve_triangular(L, A, lower=True)
        X = sla.solve_triangular(L, X.T, lower=True)
        return 0.5 * (X + X.T)

    return _StandardForm(L, congruent(k0), tuple(congruent(a) for a in dk))


def _tridiagonal_eigen(k: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues of the symmetric ``k`` (nb, nb) and its eigenvectors seen through
    ``rows`` (r, nb): ``rows @ Q``, ``Q`` orthonormal, with ``k = Q diag(lam) Q^T``.

    ``k = H T H^T`` by Householder reflectors (``dsytrd``), ``T = Z diag(lam) Z^T`` by divide
    and conquer (``dstevd``), and ``rows @ H`` by the reflectors applied from the right
    (``dormqr``): the same eigenpairs as ``eigh(driver="evd")`` (which runs the same reduction
    and tridiagonal solver), without the back-transformation of all ``nb`` rows of ``Z``
    (measured on the TPF plant basis, 66 rows, one thread, in the same runs: 47 ms CPU
    against 61 ms with nb = 680, 56 ms against 75 ms with nb = 711).
    """
    n = k.shape[0]
    if n == 1:
        return k[0].copy(), rows.copy()
    c, d, e, tau, info = lapack.dsytrd(k, lower=1, lwork=_LWORK_PER_ROW * n)
    if info == 0:
        lam, z, info = lapack.dstevd(d, e)
    if info != 0:
        raise FEError(f"reduced eigenproblem: LAPACK tridiagonal solve failed (info={info})")
    # H = diag(1, H'), H' the QR-form product of the reflectors stored below the subdiagonal
    tail, _, info = lapack.dormqr(
        "R", "N", c[1:, :-1], tau, rows[:, 1:], lwork=_LWORK_PER_ROW * max(rows.shape[0], 1)
    )
    if info != 0:
        raise FEError(f"reduced eigenproblem: LAPACK reflector product failed (info={info})")
    return lam, np.hstack([rows[:, :1], tail]) @ z
