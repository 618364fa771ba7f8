"""Generic filter blocks against their analytic responses and variances."""

import control as ct
import numpy as np
import pytest
import scipy.linalg

from blocks import BlockError, Port
from models.filters import Isolator, OpticalControl, sensor_noise

P3 = Port("u", ("a", "b", "c"), "N")
F_TEST = np.array([0.3, 4.0, 10.0, 55.0])


def _lyapunov_variance(sys: ct.StateSpace, level: float = 1.0) -> np.ndarray:
    """Output variances for white inputs of one-sided PSD ``level`` (intensity level / 2)."""
    X = scipy.linalg.solve_continuous_lyapunov(sys.A, -sys.B @ sys.B.T * level / 2)
    return np.diag(sys.C @ X @ sys.C.T)


def test_isolator_response_and_variance():
    iso = Isolator("iso", P3, P3, corner_hz=10.0, damping=0.4)
    wn, s = 2 * np.pi * 10.0, 2j * np.pi * F_TEST
    expected = wn**2 / (s**2 + 0.8 * wn * s + wn**2)
    H = iso.response(F_TEST)
    np.testing.assert_allclose(H[:, 0, 0], expected, rtol=1e-13)
    np.testing.assert_allclose(H[:, 1, 1], expected, rtol=1e-13)
    assert np.all(H[:, 0, 1] == 0)
    assert abs(iso.response(np.array([10.0]))[0, 0, 0]) == pytest.approx(1 / 0.8)
    np.testing.assert_allclose(
        ct.frequency_response(iso.statespace(), 2 * np.pi * F_TEST).frdata[0, 0],
        expected,
        rtol=1e-12,
    )
    # one-sided unit white input: variance = wn / (8 zeta) (closed form) = Lyapunov
    np.testing.assert_allclose(_lyapunov_variance(iso.statespace()), wn / (8 * 0.4), rtol=1e-10)


def test_optical_control_response_and_cascade_variance():
    oc = OpticalControl("oc", P3, P3, bandwidth_hz=100.0)
    s = 2j * np.pi * F_TEST
    np.testing.assert_allclose(oc.response(F_TEST)[:, 2, 2], s / (s + 2 * np.pi * 100), rtol=1e-13)
    assert abs(oc.response(np.array([100.0]))[0, 0, 0]) == pytest.approx(2**-0.5)
    # sensor noise (low-pass at the same corner) through the high-pass keeps half its variance
    noise = sensor_noise("sn", P3, [1.0, 2.0, 3.0], corner_hz=100.0)
    chain = ct.series(noise.statespace(), oc.statespace())
    np.testing.assert_allclose(_lyapunov_variance(chain), np.array([1.0, 4.0, 9.0]) / 2, rtol=1e-10)


def test_sensor_noise_rms_is_exact_three_ways():
    rms = np.array([0.505e-9, 25.4e-9, 0.795e-6])
    noise = sensor_noise("sn", P3, rms, corner_hz=100.0)
    np.testing.assert_allclose(np.sqrt(_lyapunov_variance(noise.statespace())), rms, rtol=1e-10)
    # the spectrum equals |G|^2 of the shaping filter
    G = ct.frequency_response(noise.statespace(), 2 * np.pi * F_TEST).frdata
    S = noise.spectrum(F_TEST)
    np.testing.assert_allclose(S[:, 1, 1].real, np.abs(G[1, 1]) ** 2, rtol=1e-12)
    # and integrates to rms^2: analytic tail beyond 1e7 Hz is 4 rms^2 a / (4 pi^2 f) / ... small
    f = np.geomspace(1e-4, 1e8, 200_001)
    var = np.trapezoid(S_all := noise.spectrum(f), f, axis=0).real.diagonal()
    assert S_all.shape == (f.size, 3, 3)
    np.testing.assert_allclose(np.sqrt(var), rms, rtol=1e-5)
    louder = noise.with_parameters(level=2.0)
    np.testing.assert_allclose(
        np.sqrt(_lyapunov_variance(louder.statespace())), 2 * rms, rtol=1e-10
    )


@pytest.mark.parametrize("param", ["corner_hz", "damping"])
def test_isolator_analytic_derivative(param):
    iso = Isolator("iso", P3, P3, corner_hz=7.0, damping=0.3)
    p = iso.parameters[param]
    h = 1e-6 * p
    fd = (
        iso.with_parameters(**{param: p + h}).response(F_TEST)
        - iso.with_parameters(**{param: p - h}).response(F_TEST)
    ) / (2 * h)
    np.testing.assert_allclose(iso.response_derivative(F_TEST, param), fd, rtol=1e-6, atol=1e-12)


def test_optical_control_analytic_derivative():
    oc = OpticalControl("oc", P3, P3, bandwidth_hz=50.0)
    h = 1e-5
    fd = (
        oc.with_parameters(bandwidth_hz=50 + h).response(F_TEST)
        - oc.with_parameters(bandwidth_hz=50 - h).response(F_TEST)
    ) / (2 * h)
    np.testing.assert_allclose(
        oc.response_derivative(F_TEST, "bandwidth_hz"), fd, rtol=1e-6, atol=1e-14
    )


def test_bad_filter_parameters_are_named():
    with pytest.raises(BlockError, match="corner_hz must be > 0"):
        Isolator("iso", P3, P3, corner_hz=0.0)
    with pytest.raises(BlockError, match="'iso'.*damping must be > 0"):
        Isolator("iso", P3, P3).with_parameters(damping=-1)
    with pytest.raises(BlockError, match="no parameter"):
        OpticalControl("oc", P3, P3).with_parameters(corner=3)
    with pytest.raises(BlockError, match="2 RMS values for 3 signals"):
        sensor_noise("sn", P3, [1.0, 2.0], corner_hz=10)
    with pytest.raises(BlockError, match="level must be >= 0"):
        sensor_noise("sn", P3, [1.0, 2.0, 3.0], corner_hz=10, level=-1)
