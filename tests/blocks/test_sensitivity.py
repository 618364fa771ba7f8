"""Analytic RMS gradients against central finite differences on a fixed grid."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic import flexible_loop

from blocks import WhiteSpectrum
from blocks.errors import PerformanceError
from blocks.freqgrid import frequency_grid
from blocks.sensitivity import (
    directional_rms_gradient,
    finite_difference_gradient,
    rms_gradient,
)

WHITE = {"iso.u": WhiteSpectrum([1.0, 2.0, 1.0, 0.5, 0.5, 0.3])}
BLOCK_PARAMETERS = [
    "iso.corner_hz",
    "iso.damping",
    "oc.bandwidth_hz",
    "acs.bandwidth_hz",
    "acs.damping",
    "plant.zeta",
]


@pytest.fixture(scope="module")
def model():
    d = flexible_loop(n_modes=25, n_perf=3, zeta=1e-2, noise_rms=3e-3)
    return d, frequency_grid(d, input_spectra=WHITE)


def rel_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| relative to |b|, per entry."""
    return float(np.max(np.abs(a - b) / np.abs(b)))


def test_block_parameter_gradients_match_finite_differences(model):
    d, grid = model
    analytic = rms_gradient(d, BLOCK_PARAMETERS, grid, WHITE)
    fd = finite_difference_gradient(d, BLOCK_PARAMETERS, grid, WHITE, rel_step=1e-4)
    assert np.all(fd.d_rms != 0)
    assert rel_error(analytic.d_rms, fd.d_rms) < 1e-5
    np.testing.assert_allclose(analytic.rms, fd.rms, rtol=1e-13)


def test_source_parameter_gradients_match_finite_differences(model):
    # the sensor noise alone, so its variance is not lost in the disturbance's rounding
    d, grid = model
    params = ["noise.level", "noise.corner_hz"]
    analytic = rms_gradient(d, params, grid)
    fd = finite_difference_gradient(d, params, grid, rel_step=1e-4)
    assert rel_error(analytic.d_rms, fd.d_rms) < 1e-5
    # variance is quadratic in the level: d var / d level = 2 var / level at level 1
    np.testing.assert_allclose(analytic.d_variance[:, 0], 2 * analytic.rms**2, rtol=1e-8)


def test_contracted_block_derivatives_match_the_full_response_derivatives(model):
    """rms_gradient contracts each block's dH with the adjoint
    (Block.contracted_response_derivative); the directional path forms dT = T_b dH U_b in full:
    the two agree to rounding, column by column, also with parameters repeated and interleaved
    across blocks."""
    d, grid = model
    params = ["plant.zeta", "iso.damping", "acs.bandwidth_hz", "plant.zeta", "iso.corner_hz"]
    contracted = rms_gradient(d, params, grid, WHITE)
    directions = []
    for ref in params:
        name, param = ref.split(".")
        block = d.block(name)
        directions.append({name: lambda f, b=block, p=param: b.response_derivative(f, p)})
    _, rms, dvar, _ = directional_rms_gradient(d, grid, directions, input_spectra=WHITE)
    assert np.all(dvar != 0)
    np.testing.assert_allclose(contracted.rms, rms, rtol=1e-13)
    np.testing.assert_allclose(contracted.d_variance, dvar, rtol=1e-10, atol=0)
    np.testing.assert_array_equal(contracted.d_variance[:, 0], contracted.d_variance[:, 3])


def test_mixed_inputs_chain_rule(model):
    d, grid = model
    res = rms_gradient(d, ["iso.damping", "noise.level"], grid, WHITE)
    np.testing.assert_allclose(res.d_rms, res.d_variance / (2 * res.rms[:, None]), rtol=1e-14)
    assert res.of("OPD1", "noise.level") == res.d_rms[1, 1]


def test_bad_parameter_references(model):
    d, grid = model
    with pytest.raises(PerformanceError, match="no parameter 'nope'"):
        rms_gradient(d, ["iso.nope"], grid, WHITE)
    with pytest.raises(PerformanceError, match="no block 'ghost'"):
        rms_gradient(d, ["ghost.zeta"], grid, WHITE)
    with pytest.raises(PerformanceError, match="'block.parameter'"):
        rms_gradient(d, ["zeta"], grid, WHITE)
