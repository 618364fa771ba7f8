"""Reduced-basis re-analysis against full dense re-solves of the same frame."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from models.structure import FEError
from models.structure.reduced import ReducedBasis, _tridiagonal_eigen, orthonormal_complement
from models.structure.sensitivity import matrix_derivatives, modal_sensitivities
from tests.models.structure._frame import eig, matrices

N_RIGID, N_MODES = 6, 24


@pytest.fixture(scope="module")
def basis():
    K, M = matrices()
    lam, v = eig(K, M)
    dK, dM = matrix_derivatives(lambda s: matrices(e_scale=s), 1.0)
    (sens,) = modal_sensitivities(K, M, dK, dM, lam[:N_MODES], v[:, :N_MODES], N_RIGID)
    return ReducedBasis.from_modes(K, M, v[:, :N_MODES], [sens.d_shapes], [dK], [dM], N_RIGID)


def test_nominal_point_is_exact(basis):
    lam, _ = eig(*matrices())
    rm = basis.solve([0.0])
    assert np.allclose(rm.eigenvalues[N_RIGID:N_MODES], lam[N_RIGID:N_MODES], rtol=1e-10)


@pytest.mark.parametrize("ds", [-0.2, 0.2])
def test_large_modulus_change_within_half_percent(basis, ds):
    """Modes + derivatives: frequencies within 0.5 % at +-20 % chord modulus."""
    K, M = matrices(e_scale=1 + ds)
    lam, v = eig(K, M)
    rm = basis.solve([ds])
    f_full = np.sqrt(lam[N_RIGID:16])
    f_red = np.sqrt(rm.eigenvalues[N_RIGID:16])
    assert np.max(np.abs(f_red / f_full - 1)) < 5e-3
    # Rayleigh-Ritz: reduced eigenvalues bound the exact ones from above
    assert np.all(rm.eigenvalues[N_RIGID:16] >= lam[N_RIGID:16] * (1 - 1e-12))
    # shapes: M-orthonormal and close to the full modes
    phi = basis.shapes(rm)[:, N_RIGID:12]
    assert np.allclose(phi.T @ M @ phi, np.eye(phi.shape[1]), atol=1e-8)
    mac = (phi.T @ M @ v[:, N_RIGID:12]) ** 2
    assert np.all(np.diag(mac) > 0.99)


def test_cutoff_and_errors(basis):
    rm = basis.solve([0.1], lambda_max=(2 * np.pi * 50) ** 2)
    assert np.all(rm.frequencies_hz <= 50)
    with pytest.raises(FEError, match="parameter changes"):
        basis.solve([0.1, 0.2])


def test_standard_form_matches_the_generalised_problem(basis):
    """The once-formed standard form (mass independent of the parameter) against LAPACK's
    generalised solver on the projected matrices, and its shapes without the coefficients."""
    ds, lam_max = 0.15, (2 * np.pi * 60) ** 2
    assert basis._standard is not None  # the chord modulus leaves the mass alone
    k, m = basis.matrices([ds])
    lam, q = sla.eigh(k, m, driver="gvd")
    keep = int(np.searchsorted(lam, lam_max, side="right"))
    rm = basis.solve([ds], lambda_max=lam_max)
    assert rm.eigenvalues.size == keep
    assert np.allclose(rm.eigenvalues[N_RIGID:], lam[N_RIGID:keep], rtol=1e-11)
    # same M-normalised vectors up to sign (no repeated flexible eigenvalues on the frame)
    flex = slice(N_RIGID, keep)
    signs = np.sign(np.sum(rm.coefficients[:, flex] * q[:, flex], axis=0))
    assert np.allclose(rm.coefficients[:, flex] * signs, q[:, flex], atol=1e-8)
    for method in ("tridiagonal", "evd"):
        eig_lam, shapes = basis.eigen_shapes([ds], lambda_max=lam_max, method=method)
        np.testing.assert_allclose(eig_lam, rm.eigenvalues, rtol=1e-13)
        assert np.allclose(shapes, basis.shapes(rm), rtol=0, atol=1e-10 * np.abs(shapes).max())
    with pytest.raises(FEError, match="method must be one of"):
        basis.eigen_shapes([ds], method="qr")


def test_mass_must_be_positive_definite(basis):
    m0 = basis.m0.copy()
    m0[0, 0] = -1.0
    with pytest.raises(FEError, match="positive definite"):
        ReducedBasis(basis.V, basis.k0, m0, basis.dk, basis.dm, N_RIGID)


def test_tridiagonal_eigen_rows_match_the_full_eigenvectors():
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.standard_normal((40, 40)))
    lam = np.sort(np.concatenate([[0.0, 0.0], rng.uniform(1, 100, 34), [50.0] * 4]))
    k = (Q * lam) @ Q.T
    k = 0.5 * (k + k.T)
    rows = rng.standard_normal((7, 40))
    got_lam, got_rows = _tridiagonal_eigen(k, rows)
    ref_lam, ref_q = sla.eigh(k)
    assert np.allclose(got_lam, ref_lam, rtol=0, atol=1e-12 * lam.max())
    # the repeated eigenvalues (0 twice, 50 four times) only fix their subspace: compare the
    # projectors onto each cluster, seen through the rows
    for value in np.unique(np.round(ref_lam, 8)):
        c = np.abs(ref_lam - value) < 1e-8
        ref_rows = rows @ ref_q[:, c]
        P_got, P_ref = got_rows[:, c] @ got_rows[:, c].T, ref_rows @ ref_rows.T
        assert np.allclose(P_got, P_ref, atol=1e-10)


def test_tridiagonal_eigen_of_one_dof():
    lam, rows = _tridiagonal_eigen(np.array([[4.0]]), np.array([[2.0], [3.0]]))
    assert lam.tolist() == [4.0] and rows.tolist() == [[2.0], [3.0]]


def _random_pencil(n: int = 60):
    rng = np.random.default_rng(2)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    return rng, A @ A.T + n * np.eye(n), B @ B.T / n + np.eye(n)


def test_nominal_modes_are_kept_whole_beside_nearly_dependent_derivatives():
    """Derivatives almost inside the span of the modes, and large: dropping directions of the
    modes and derivatives together tilted the modes (2.4e-11 here; 4e-6 on the TPF basis); the
    complement keeps them, so the nominal point is reproduced to rounding."""
    rng, K, M = _random_pencil()
    lam, V = sla.eigh(K, M)
    modes = V[:, :10]
    D = 1e4 * (modes @ rng.standard_normal((10, 10)) + 1e-7 * rng.standard_normal((60, 10)))
    dK = np.diag(rng.uniform(0, 1, 60))
    rm = ReducedBasis.from_modes(K, M, modes, [D], [dK], [None]).solve([0.0])
    np.testing.assert_allclose(rm.eigenvalues[:10], lam[:10], rtol=1e-13)
    with pytest.raises(FEError, match="drop_tol must be in"):
        ReducedBasis.from_modes(K, M, modes, [D], [dK], [None], drop_tol=0.0)


def test_orthonormal_complement_is_m_orthonormal_and_off_the_modes():
    rng, K, M = _random_pencil()
    Q = sla.eigh(K, M)[1][:, :8]
    X = np.hstack([rng.standard_normal((60, 5)), Q[:, :3] @ rng.standard_normal((3, 4))])
    Y = orthonormal_complement(X, Q, M, 1e-10)
    assert Y.shape == (60, 5)  # the columns inside span(Q) add nothing
    np.testing.assert_allclose(Y.T @ M @ Y, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(Q.T @ M @ Y, 0, atol=1e-12)
    assert orthonormal_complement(Q, Q, M, 1e-10).shape == (60, 0)
