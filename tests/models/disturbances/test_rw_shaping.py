"""Shaping filter: realization = its analytic PSD, quadrature, Lyapunov, accuracy on a plant."""

import numpy as np
import pytest

from models.disturbances.assembly import WheelAssembly, WheelMount
from models.disturbances.broadband import SpeedRange, table_psd
from models.disturbances.errors import DisturbanceError
from models.disturbances.reference_plant import ReferencePlant
from models.disturbances.shaping import (
    HarmonicFilters,
    ShapingOptions,
    fit_quadrature_pair,
    fit_shaping_filter,
    reference_rms_error,
)
from models.disturbances.variance import quadrature_grid
from models.disturbances.wheel import HarmonicTable, ithaco_e_wheel

ONE_WHEEL = WheelAssembly(mounts=(WheelMount(np.eye(3)),))


@pytest.fixture(scope="module")
def one_wheel_filter():
    return fit_shaping_filter(ONE_WHEEL, ShapingOptions(order=3), reference=None)


@pytest.mark.parametrize("speeds", [SpeedRange(), SpeedRange(300.0, 2500.0)])
def test_realization_psd_equals_analytic_band_model(speeds):
    a = WheelAssembly(mounts=(WheelMount(np.eye(3)),), speeds=speeds)
    sf = fit_shaping_filter(a, ShapingOptions(order=3), reference=None)
    f = np.linspace(0.5, 400.0, 1500)
    S = sf.psd(f)
    for i, name in (
        (0, "radial_force"),
        (1, "radial_force"),
        (2, "axial_force"),
        (3, "radial_torque"),
    ):
        ref = sf.fits[name].psd(f)
        assert np.max(np.abs(S[:, i, i].real - ref)) < 1e-9 * ref.max()
    assert np.all(np.abs(S[:, 5, :]) == 0.0)
    # quadrature: S_xy = 1j exp(1j e) S_xx with |e| below the reported phase error
    bound = np.sin(np.radians(sf.pair.max_phase_error_deg)) + 1e-12
    for i in (0, 3):
        band = (f > sf.pair.band_hz[0]) & (f < sf.pair.band_hz[1])
        dev = np.abs(S[band, i, i + 1] - 1j * S[band, i, i].real)
        assert np.all(dev <= bound * S[band, i, i].real + 1e-30)


def test_band_model_tends_to_exact_psd_and_halves_at_edges():
    t = HarmonicTable("axial_force", (2.0,), (1e-8,), "N/rpm^2")
    speeds = SpeedRange(600.0, 2400.0)
    exact = lambda f: table_psd(t, f, speeds)  # noqa: E731
    f_in = np.array([30.0, 50.0, 60.0])
    f_out = np.array([5.0, 120.0])
    leak = [HarmonicFilters(t, speeds, q).psd(f_out) for q in (4, 8, 16)]
    assert np.all(leak[0] > leak[1]) and np.all(leak[1] > leak[2])
    assert np.all(leak[2] < 1e-4 * exact(f_in).max())
    err_in = np.abs(HarmonicFilters(t, speeds, 16).psd(f_in) / exact(f_in) - 1)
    assert np.all(err_in < 1e-3)
    # at a band edge the Butterworth band is at half level, as broadband defines the PSD there
    bank = HarmonicFilters(t, speeds, 6)
    assert bank.psd(np.array([80.0]))[0] == pytest.approx(exact(np.array([80.0]))[0], rel=1e-9)


def test_lyapunov_covariance_equals_psd_integral(one_wheel_filter):
    """Unit white noise = one-sided PSD 1/Hz (intensity 1/2): two independent methods agree."""
    sf = one_wheel_filter
    f, w = quadrature_grid(ONE_WHEEL.band_edges(), 2.0e5, 1.0e6, rel_step=0.01)
    integral = np.einsum("f,fij->ij", w, sf.psd(f)).real
    cov = sf.covariance()
    assert np.allclose(np.diag(cov), np.diag(integral), rtol=2e-3)


def test_quadrature_pair_phase_accuracy_improves_with_sections():
    errors = [
        fit_quadrature_pair(lambda f: np.ones_like(f), (5.0, 320.0), m).max_phase_error_deg
        for m in (2, 3, 5)
    ]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.5


def test_stated_accuracy_on_reference_plant():
    """Stated accuracy: Butterworth order 6, 5 all-pass sections, one wheel, 0-3000 rpm: every
    output RMS of the default reference plant (8 modes 3-262 Hz, zeta 0.01) within 10%."""
    sf = fit_shaping_filter(ONE_WHEEL, ShapingOptions(order=6))
    assert sf.n_states == 29 * 6 + 4 * 5
    assert np.all(np.abs(sf.reference_rms_error) < 0.10)


@pytest.mark.slow
def test_stated_accuracy_full_assembly_default_order():
    """Default options (order 6), three orthogonal wheels: within 10% on the reference plant."""
    sf = fit_shaping_filter(WheelAssembly(), ShapingOptions())
    assert sf.n_states == 3 * (29 * 6 + 4 * 5)
    assert np.all(np.abs(sf.reference_rms_error) < 0.10)


def test_accuracy_improves_with_order():
    plant = ReferencePlant()
    errs = [
        np.max(
            np.abs(
                reference_rms_error(
                    fit_shaping_filter(ONE_WHEEL, ShapingOptions(order=q), reference=None),
                    ONE_WHEEL,
                    plant,
                )
            )
        )
        for q in (3, 6)
    ]
    assert errs[1] < errs[0]


def test_bad_options():
    with pytest.raises(DisturbanceError, match="order must be an integer >= 3"):
        ShapingOptions(order=2)
    with pytest.raises(DisturbanceError, match="allpass_sections"):
        ShapingOptions(allpass_sections=0)
    with pytest.raises(DisturbanceError, match="quadrature band"):
        fit_quadrature_pair(lambda f: f, (0.0, 10.0), 3)
    assert ithaco_e_wheel().h_max == 6.39


ELLIPTIC = ShapingOptions(
    order=12,
    allpass_sections=12,
    edge="elliptic",
    ripple_db=0.05,
    attenuation_db=50.0,
    band_limit_hz=278.0,
    band_limit_margin=0.01,
    quadrature_low_hz=0.05,
)


def test_elliptic_realization_psd_equals_its_factors():
    """``H H^H`` of the state space = the chains' analytic PSD = `analytic_psd` (factors)."""
    sf = fit_shaping_filter(ONE_WHEEL, ELLIPTIC, reference=None)
    f = np.geomspace(0.1, 1000.0, 700)
    S = sf.psd(f)
    assert np.max(np.abs(S - sf.analytic_psd(f, ONE_WHEEL.mounts))) < 1e-9 * np.abs(S).max()
    for i, name in ((0, "radial_force"), (2, "axial_force"), (3, "radial_torque")):
        ref = sf.fits[name].psd(f)
        assert np.max(np.abs(S[:, i, i].real - ref)) < 1e-9 * ref.max()
    assert sf.pair.max_phase_error_deg < 0.05
    assert sf.pair.band_hz == (0.05, 278.0 * 1.01)


def test_elliptic_edge_is_flat_then_steep():
    """One harmonic, edge 100 Hz: within the ripple (+roll-off droop) up to 0.75 % below the
    edge, below the stop-band floor (50 dB under the harmonic's level) 0.75 % above it."""
    t = HarmonicTable("axial_force", (2.0,), (1e-8,), "N/rpm^2")
    speeds = SpeedRange()
    hf = HarmonicFilters(t, speeds, 12, np.inf, (0.05, 50.0, 3.0))
    f_in = np.linspace(1.0, 99.25, 400)
    ratio = hf.psd(f_in) / table_psd(t, f_in, speeds)
    assert np.all(np.abs(ratio - 1) < 10 ** (0.05 / 20) - 1 + 2e-3)
    assert np.abs(ratio - 1).max() > 1e-3  # the ripple is there: the test can see it
    f_out = np.geomspace(100.75, 5000.0, 400)
    level = table_psd(t, np.array([99.0]), speeds)[0] * (f_out / 99.0) ** 4
    assert np.all(hf.psd(f_out) <= 10 ** (-50 / 10) * level * 1.01)


def test_band_limit_caps_edges_and_merges_chains():
    t = ithaco_e_wheel().radial_force  # edges 50 h Hz; h = 5.6, 6, 6.39 lie above 278 Hz
    free = HarmonicFilters(t, SpeedRange(), 6)
    capped = HarmonicFilters(t, SpeedRange(), 6, 278.0)
    assert free.realization()[0].shape[0] == 6 * 10
    assert capped.realization()[0].shape[0] == 6 * 8
    f = np.array([10.0, 60.0, 120.0])  # far below the moved edges (278 instead of 280-320 Hz)
    assert np.allclose(capped.psd(f), free.psd(f), rtol=1e-4)
    above = np.array([300.0, 600.0])  # the capped edges are lower: less power above (~0.9x)
    assert np.all(capped.psd(above) < 0.95 * free.psd(above))


def test_elliptic_options_checked():
    with pytest.raises(DisturbanceError, match="even order"):
        ShapingOptions(order=11, edge="elliptic")
    with pytest.raises(DisturbanceError, match="edge must be one of"):
        ShapingOptions(edge="chebyshev")
    with pytest.raises(DisturbanceError, match="band_limit_hz > 0"):
        ShapingOptions(band_limit_hz=0.0)
