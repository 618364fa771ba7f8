"""`models.structure.modal_sum.modal_sum` (far modes by their series) against the same sum term
by term (`models.structure.modal.modal_transfer`), and its series against their bound."""

from __future__ import annotations

import numpy as np
import pytest

from models.structure.modal import modal_transfer
from models.structure.modal_sum import SERIES_TOL, modal_sum, series_terms


def spread_modes(rng, n_modes: int, n_rigid: int):
    """Rigid-body modes, then flexible ones over more than two decades (unsorted)."""
    omega = np.concatenate([np.zeros(n_rigid), rng.uniform(5.0, 2000.0, n_modes - n_rigid)])
    return rng.permutation(omega)


def term_by_term(omega, zeta, R, f_hz):
    """``sum_k R[:, k] g_k(f)`` from the modal transfer, ``(nf, n_rows)``."""
    return modal_transfer(omega, zeta, f_hz) @ R.T


@pytest.mark.parametrize("far_ratio", [1.5, 2.0, 4.0])
@pytest.mark.parametrize("zeta", [0.002, 0.05, 0.3])
def test_far_modes_by_their_series_equal_the_term_by_term_sum(far_ratio, zeta):
    """Errors below 1e-14 of the sum of the terms' magnitudes (the rounding of any evaluation
    of a sum of residues of both signs), at frequencies across and beyond the modes, with
    rigid-body modes and a partial last band."""
    rng = np.random.default_rng(3)
    omega = spread_modes(rng, 389, 6)
    zetas = np.full(omega.size, zeta) * rng.uniform(0.5, 1.0, omega.size)
    R = rng.standard_normal((7, omega.size))
    f = np.concatenate([np.geomspace(1e-3, 3000.0, 900), rng.uniform(1.0, 300.0, 700)])
    f = np.sort(f)
    exact = term_by_term(omega, zetas, R, f)
    scale = np.abs(modal_transfer(omega, zetas, f)) @ np.abs(R).T
    error = np.abs(modal_sum(omega, zetas, R, f, far_ratio=far_ratio) - exact) / scale
    assert error.max() < 1e-14


def test_without_series_it_is_the_term_by_term_sum():
    rng = np.random.default_rng(4)
    omega = spread_modes(rng, 40, 3)
    R = rng.standard_normal((5, omega.size))
    f = np.geomspace(0.01, 500.0, 300)
    exact = term_by_term(omega, np.full(omega.size, 0.01), R, f)
    got = modal_sum(omega, np.full(omega.size, 0.01), R, f, far_ratio=np.inf)
    np.testing.assert_allclose(got, exact, rtol=1e-13, atol=0)


def test_heavy_damping_sums_term_by_term():
    """Above ZETA_SERIES_MAX the series converge slowly: every mode is summed exactly."""
    rng = np.random.default_rng(5)
    omega = spread_modes(rng, 200, 0)
    zeta = np.full(omega.size, 0.8)
    R = rng.standard_normal((3, omega.size))
    f = np.geomspace(0.1, 1000.0, 1200)
    exact = term_by_term(omega, zeta, R, f)
    np.testing.assert_allclose(modal_sum(omega, zeta, R, f), exact, rtol=1e-12, atol=0)


@pytest.mark.parametrize("far_ratio", [1.5, 2.0, 3.0])
def test_series_tail_is_below_its_tolerance_at_the_far_limit(far_ratio):
    """At ``x = 1 / far_ratio`` the terms of ``1 / (1 + 2 i zeta x - x^2)`` after the first
    `series_terms` sum to less than SERIES_TOL of it (the bound of `series_terms`, checked with
    the recursion's coefficients, the tail summed alone to 400 terms)."""
    for zeta in (0.0, 0.01, 0.3, 0.49):
        n = series_terms(far_ratio, zeta)
        x = 1.0 / far_ratio
        c = [1.0, -2j * zeta]
        for _ in range(2, 400):
            c.append(-2j * zeta * c[-1] + c[-2])
        tail = sum(c[k] * x**k for k in range(n, 400))
        exact = 1.0 / (1.0 + 2j * zeta * x - x * x)
        assert abs(tail) <= SERIES_TOL * abs(exact)


def test_a_far_ratio_of_one_or_less_is_refused_by_name():
    with pytest.raises(ValueError, match="far_ratio"):
        modal_sum(np.ones(3), np.full(3, 0.01), np.ones((2, 3)), np.ones(4), far_ratio=1.0)
