"""Variance contributions of a block's inputs: exact split of analyze's variance, the
closed form for independent inputs, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic import flexible_loop

from blocks import Diagram, GainBlock, Port, SourceBlock, WhiteSpectrum
from blocks.contributions import input_contributions
from blocks.freqgrid import frequency_grid
from blocks.performance import PerformanceError, analyze

WHITE = {"iso.u": WhiteSpectrum([1.0, 2.0, 1.0, 0.5, 0.5, 0.3])}


@pytest.fixture(scope="module")
def loop():
    return flexible_loop(n_modes=20, n_perf=4, zeta=2e-3, noise_rms=1e-3)


@pytest.fixture(scope="module")
def grid(loop):
    return frequency_grid(loop, points_per_bandwidth=1.0, input_spectra=WHITE)


def test_contributions_sum_to_the_variance_and_the_bypass_is_the_noise(loop, grid):
    split = input_contributions(loop, "cmat", grid, input_spectra=WHITE)
    ref = analyze(loop, grid, input_spectra=WHITE, modal=False)
    np.testing.assert_allclose(split.total, ref.variance, rtol=1e-10)
    quiet = analyze(loop.variant(disable=["noise"]), grid, input_spectra=WHITE, modal=False)
    np.testing.assert_allclose(split.remainder, ref.variance - quiet.variance, rtol=1e-6)
    assert split.input_names == tuple(loop.block("cmat").input_names)
    shares = split.grouped("OPD0", key=lambda name: "all")
    assert shares["all"] + shares["bypass"] == pytest.approx(1.0, rel=1e-10)


def test_independent_white_inputs_give_c_squared_times_variance():
    u = Port("u", ("a", "b"), "m")
    y = Port("y", ("p", "q", "r"), "nm")
    C = np.array([[1.0, 2.0], [-3.0, 0.5], [0.0, 4.0]])
    d = Diagram("gain")
    d.add(SourceBlock("src", u, WhiteSpectrum([0.7, 0.2])))
    d.add(GainBlock("c", C, [u.renamed("u")], [y]))
    d.connect("src.u", "c.u")
    d.export_output("c.y", prefix="")
    f = np.linspace(1.0, 11.0, 11)
    split = input_contributions(d, "c", f)
    np.testing.assert_allclose(split.variance, C**2 * np.array([0.7, 0.2]) * 10.0, rtol=1e-12)
    np.testing.assert_array_equal(split.remainder, 0.0)
    assert list(split.shares("p")) == ["c:u:b", "c:u:a"]


def test_blocks_in_loops_sources_and_unknown_names_are_refused(loop, grid):
    with pytest.raises(PerformanceError, match="inside a feedback loop"):
        input_contributions(loop, "plant", grid, input_spectra=WHITE)
    with pytest.raises(PerformanceError, match="non-source"):
        input_contributions(loop, "noise", grid, input_spectra=WHITE)
    with pytest.raises(PerformanceError, match="no block 'nope'"):
        input_contributions(loop, "nope", grid, input_spectra=WHITE)
    split = input_contributions(loop, "cmat", grid, input_spectra=WHITE)
    with pytest.raises(PerformanceError, match="no output 'X'"):
        split.shares("X")
