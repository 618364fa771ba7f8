"""The RWA shaping filter in every variant of the 30 Hz TPF model: its accuracy against the exact
PSD, and Lyapunov at full size against the frequency domain on the filter's PSD."""

from __future__ import annotations

import numpy as np
import pytest

from blocks import SourceBlock
from blocks.freqgrid import frequency_grid
from blocks.lyapunov import lyapunov_rms
from blocks.performance import analyze_variants
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import MODEL_NAMES
from tpf_sci.model.simulation import SimulationOptions, build_model

FAST = ConstantsVector(f_max_hz=30.0)
FAST_VARIANTS = ["OL", "CL_ISO_ACS_SN_OC"]


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    cache = tmp_path_factory.mktemp("fe")
    exact = build_model(DesignVector(), FAST, cache_dir=cache)
    fitted = build_model(
        DesignVector(), FAST, cache_dir=cache, options=SimulationOptions(disturbance_psd="shaping")
    )
    return exact, fitted


def _rms(model, names):
    perfs = analyze_variants({n: model.variant(n) for n in names}, model.grid)
    return {n: p.rms for n, p in perfs.items()}


def test_every_variant_state_space_has_the_rwa_filter(models):
    exact, _ = models
    rwa = exact.full.block("rwa")
    assert rwa.shaping is not None
    for name in MODEL_NAMES:
        sys = exact.variant(name).to_statespace()
        assert sum(s.startswith("rwa:w:") for s in sys.input_labels) == rwa.shaping.ninputs
        assert sys.nstates >= rwa.shaping.nstates + 2 * exact.solution.modes.omega.size


def test_exact_psd_grid_ignores_the_filter(models):
    """The default (exact PSD) grid is the grid of the model without a filter."""
    exact, _ = models
    plain = exact.full.copy()
    rwa = plain.block("rwa")
    plain.replace(SourceBlock(rwa.name, rwa.outputs[0], rwa.spectrum))
    grid = frequency_grid(plain, points_per_bandwidth=exact.options.points_per_bandwidth)
    assert np.array_equal(exact.grid.f_hz, grid.f_hz)


def _accuracy(models, names):
    exact, fitted = models
    e, f = _rms(exact, names), _rms(fitted, names)
    return {n: np.max(np.abs(f[n] / e[n] - 1)) for n in names}


def test_filter_rms_within_2_percent_fast(models):
    worst = _accuracy(models, FAST_VARIANTS)
    assert max(worst.values()) < 0.02
    assert max(worst.values()) > 1e-5  # a different PSD: the comparison can fail


@pytest.mark.slow
def test_filter_rms_within_2_percent_every_variant(models):
    assert max(_accuracy(models, list(MODEL_NAMES)).values()) < 0.02


def _lyapunov_agreement(models, names):
    _, fitted = models
    fd = _rms(fitted, names)
    out = {}
    for n in names:
        ly = lyapunov_rms(fitted.variant(n), marginal="drop", realization="assemble")
        out[n] = np.max(np.abs(ly.rms / fd[n] - 1))
    return out


def test_lyapunov_equals_frequency_domain_with_filter_psd_fast(models):
    assert max(_lyapunov_agreement(models, FAST_VARIANTS).values()) < 1e-4


@pytest.mark.slow
def test_lyapunov_equals_frequency_domain_every_variant(models):
    assert max(_lyapunov_agreement(models, list(MODEL_NAMES)).values()) < 1e-4


def test_lyapunov_without_rigid_treatment_refuses(models):
    from blocks.stability import UnstableError

    with pytest.raises(UnstableError, match="marginal"):
        lyapunov_rms(models[1].variant("OL"), realization="assemble")


def test_assemble_equals_to_statespace(models):
    _, fitted = models
    d = fitted.variant("CL_ISO_ACS_SN_OC")
    a = lyapunov_rms(d, marginal="drop", realization="assemble")
    b = lyapunov_rms(d, marginal="drop")
    assert np.allclose(a.rms, b.rms, rtol=1e-8)
