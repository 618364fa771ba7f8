"""Broadband wheel PSD: integral against the analytic mean square, structure, bad input."""

import itertools

import numpy as np
import pytest

from models.disturbances.broadband import (
    SpeedRange,
    band_edges,
    harmonic_mean_square,
    table_psd,
    wheel_psd,
)
from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import HarmonicTable, ithaco_e_wheel


def gauss_integral(fun, breakpoints, f_max, n_seg=4, n_nodes=6):
    """Integral of fun over [0, f_max]; exact for piecewise polynomials of degree < 12."""
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    edges = np.unique(np.concatenate([[0.0, f_max], breakpoints]))
    edges = np.unique(
        np.concatenate([np.linspace(a, b, n_seg + 1) for a, b in itertools.pairwise(edges)])
    )
    lo, hi = edges[:-1, None], edges[1:, None]
    f = (0.5 * (lo + hi) + 0.5 * (hi - lo) * x).ravel()
    return np.tensordot((0.5 * (hi - lo) * w).ravel(), fun(f), axes=1)


@pytest.mark.parametrize("speeds", [SpeedRange(0.0, 3000.0), SpeedRange(500.0, 2200.0)])
def test_integral_equals_analytic_mean_square_per_harmonic(speeds):
    wheel = ithaco_e_wheel()
    for table in (wheel.radial_force, wheel.axial_force, wheel.radial_torque):
        for h, C in zip(table.h, table.C, strict=True):
            one = HarmonicTable(table.name, (h,), (C,), table.unit)
            edges = np.array([h * speeds.lo_rpm, h * speeds.hi_rpm]) / 60.0
            got = gauss_integral(lambda f, t=one: table_psd(t, f, speeds), edges, 400.0)
            assert got == pytest.approx(harmonic_mean_square(C, speeds), rel=1e-6)


def test_mean_square_matches_monte_carlo_of_amplitudes():
    speeds = SpeedRange(0.0, 3000.0)
    R = np.random.default_rng(1).uniform(0.0, 3000.0, 400_000)
    mc = np.mean((2e-8 * R**2) ** 2 / 2)
    assert harmonic_mean_square(2e-8, speeds) == pytest.approx(mc, rel=1e-2)


def test_one_sided_is_double_melody_two_sided():
    speeds = SpeedRange(0.0, 3000.0)
    t = HarmonicTable("axial_force", (2.0,), (1e-8,), "N/rpm^2")
    f = np.array([20.0, 70.0])
    melody = 60**5 * 1e-8**2 * f**4 / (4 * 2.0**5 * 3000.0)
    assert table_psd(t, f, speeds) == pytest.approx(2 * melody, rel=1e-12)


def test_harmonics_add_and_total_integral():
    wheel = ithaco_e_wheel()
    speeds = SpeedRange()
    S = lambda f: wheel_psd(wheel, f, speeds)  # noqa: E731
    total = gauss_integral(
        lambda f: np.real(np.trace(S(f), axis1=1, axis2=2)), band_edges(wheel, speeds), 400.0
    )
    expected = sum(
        k * harmonic_mean_square(C, speeds)
        for k, t in ((2, wheel.radial_force), (1, wheel.axial_force), (2, wheel.radial_torque))
        for C in t.C
    )
    assert total == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("spin", [1, -1])
def test_quadrature_cross_spectra(spin):
    wheel = ithaco_e_wheel()
    f = np.linspace(0.0, 330.0, 500)
    S = wheel_psd(wheel, f, SpeedRange(), spin)
    assert np.allclose(S, np.conj(np.transpose(S, (0, 2, 1))))
    for i, j in ((0, 1), (3, 4)):
        assert np.allclose(S[:, i, j], 1j * spin * S[:, i, i].real)
        assert np.allclose(np.abs(S[:, i, j]), S[:, j, j].real)
    assert np.all(S[:, 2, [0, 1, 3, 4, 5]] == 0)
    assert np.all(S[:, 5, :] == 0)
    assert np.all(S[:, :3, 3:] == 0)
    # PSD matrices are positive semi-definite
    assert np.min(np.linalg.eigvalsh(S)) > -1e-12 * np.max(S.real)


def test_band_edges_and_value_at_edge():
    wheel = ithaco_e_wheel()
    speeds = SpeedRange(0.0, 3000.0)
    edges = band_edges(wheel, speeds)
    assert edges[0] == 0.0 and edges[-1] == pytest.approx(6.39 * 50.0)
    t = HarmonicTable("axial_force", (1.0,), (1e-8,), "N/rpm^2")
    inside = table_psd(t, np.array([50.0 - 1e-9]), speeds)[0]
    assert table_psd(t, np.array([50.0]), speeds)[0] == pytest.approx(inside / 2)
    assert table_psd(t, np.array([50.0 + 1e-9]), speeds)[0] == 0.0


@pytest.mark.parametrize(
    ("lo", "hi", "message"),
    [
        (-1.0, 3000.0, "lo_rpm must be >= 0"),
        (3000.0, 3000.0, "lo_rpm < hi_rpm"),
        (2000.0, 1000.0, "lo_rpm < hi_rpm"),
        (0.0, float("nan"), "finite"),
    ],
)
def test_bad_speed_range(lo, hi, message):
    with pytest.raises(DisturbanceError, match=message):
        SpeedRange(lo, hi)


def test_bad_frequencies_and_spin():
    wheel = ithaco_e_wheel()
    with pytest.raises(DisturbanceError, match=">= 0 Hz"):
        wheel_psd(wheel, np.array([-1.0]), SpeedRange())
    with pytest.raises(DisturbanceError, match="spin_sense"):
        wheel_psd(wheel, np.array([1.0]), SpeedRange(), 0)
