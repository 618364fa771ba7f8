"""Reduced-basis re-analysis of large truss-modulus changes against full FE re-solves, on the
reduced-size TPF model (issue 8 acceptance: frequencies within 0.5 %, RMS within 1 % at
+-20 %)."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.freqgrid import frequency_grid
from blocks.performance import analyze
from models.structure import FEError
from tpf_sci.design.vector import DesignError
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model
from tpf_sci.studies.trades import (
    ModulusStudy,
    edge_crossings,
    modulus_study,
    reanalysis_basis,
    reanalyze,
    reduced_modes,
    required_margin,
    scaled,
    structural_solution,
    with_solution,
)

VARIANT = "CL_ISO_ACS_SN_OC"
DESIGN, CONSTANTS = small_model()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """The reduced-size model with dense (exact) modes."""
    m = build_model(DESIGN, CONSTANTS, cache_dir=tmp_path_factory.mktemp("fe"))
    return with_solution(m, structural_solution(DESIGN, CONSTANTS, m.options.structure, "dense"))


@pytest.fixture(scope="module")
def basis(model):
    return reanalysis_basis(model, ["truss_modulus"], solver="dense")


def _full(model, ds):
    d, c = scaled(DESIGN, CONSTANTS, "truss_modulus", 1 + ds)
    return structural_solution(d, c, model.options.structure, "dense").modes


@pytest.mark.parametrize("ds", [-0.2, 0.2])
def test_frequencies_match_full_resolve(model, basis, ds):
    """Every mode of the full re-solve below f_max is found, within 0.5 % (measured ~1e-5)."""
    reduced, full = reduced_modes(model, basis, [ds]), _full(model, ds)
    assert reduced.n_modes == full.n_modes
    flex = slice(full.n_rigid, None)
    assert np.max(np.abs(reduced.frequencies_hz[flex] / full.frequencies_hz[flex] - 1)) < 5e-3


def test_basis_without_margin_misses_modes_entering_the_band(model):
    """With modes only to f_max, a mode that starts above f_max is missing at -20 %: the reason
    for the margin (this model has one, as the nominal model had seven)."""
    bare = reanalysis_basis(model, ["truss_modulus"], margin=0.0, solver="dense")
    assert reduced_modes(model, bare, [-0.2]).n_modes < _full(model, -0.2).n_modes


def test_modes_enter_only_from_below_the_margin_bound(model):
    """lambda_k(s) >= s lambda_k(1): no nominal mode above f_max / sqrt(s) falls below f_max."""
    s = 0.8
    cutoff = (1 + required_margin(s)) * CONSTANTS.f_max_hz
    d, c = scaled(DESIGN, CONSTANTS.replace(f_max_hz=1.5 * cutoff), "truss_modulus", 1.0)
    nominal = structural_solution(d, c, model.options.structure, "dense").modes.frequencies_hz
    d, c = scaled(DESIGN, CONSTANTS.replace(f_max_hz=1.5 * cutoff), "truss_modulus", s)
    soft = structural_solution(d, c, model.options.structure, "dense").modes.frequencies_hz
    k = np.arange(6, min(nominal.size, soft.size))
    assert np.all(soft[k] >= np.sqrt(s) * nominal[k] * (1 - 1e-9))
    assert np.all(soft[k] <= nominal[k] * (1 + 1e-9))


@pytest.mark.parametrize("ds", [-0.2, 0.2])
def test_rms_matches_full_reanalysis(model, basis, ds):
    grid = frequency_grid(model.variant(VARIANT), points_per_bandwidth=0.5, f_max=60.0)
    modes = reduced_modes(model, basis, [ds])
    d, c = scaled(DESIGN, CONSTANTS, "truss_modulus", 1 + ds)
    inertia = structural_solution(d, c, model.options.structure, "dense").inertia
    diagram = model.with_structure(modes, np.diag(inertia)).variant(VARIANT)
    red = analyze(diagram, grid, modal=False, check_stability=False)
    ref = reanalyze(model, VARIANT, "truss_modulus", 1 + ds, grid, solver="dense")
    assert np.max(np.abs(red.rms / ref.rms - 1)) < 1e-2


def test_modulus_study_rejects_a_short_basis(model):
    bare = reanalysis_basis(model, ["truss_modulus"], margin=0.05, solver="dense")
    grid = frequency_grid(model.variant("OL"), points_per_bandwidth=0.5, f_max=20.0)
    with pytest.raises(DesignError, match=r"margin>=0\.118"):
        modulus_study(model, bare, [0.8, 1.0], grid)
    assert modulus_study(model, bare, [0.95, 1.2], grid).rms["rwa"]["fine"].shape == (2, 3)


def test_bad_margin_and_field_are_named(model):
    for margin in (-0.1, float("nan")):
        with pytest.raises(DesignError, match="margin"):
            reanalysis_basis(model, ["truss_modulus"], margin=margin)
    with pytest.raises(DesignError, match="no_such_field"):
        reanalysis_basis(model, ["no_such_field"])
    for drop_tol in (0.0, 1.0, float("nan")):  # refused before any FE solve
        with pytest.raises(FEError, match="drop_tol"):
            reanalysis_basis(model, ["truss_modulus"], drop_tol=drop_tol)


def test_a_mode_leaving_the_band_is_an_edge_crossing(model, basis):
    """Between scales 0.841 and 0.842 the 19.9997 Hz mode leaves the 20 Hz band (modal model
    and RWA band limit): the crossing is found, and OPD13 drops across it."""
    grid = frequency_grid(
        model.variant("OL"), points_per_bandwidth=4.0, f_min=0.05, f_max=CONSTANTS.f_max_hz * 1.0001
    )
    study = modulus_study(model, basis, np.linspace(0.835, 0.85, 16), grid)
    shares = np.nansum(study.mode_share, axis=1) + study.rigid_share  # exact DOCS shares
    np.testing.assert_allclose(shares, 1.0, rtol=1e-12)
    assert np.all(study.mode_hz[:, 0] == study.first_hz)
    (crossing,) = edge_crossings(study, model.full.block("rwa").spectrum.breakpoints, window=1)
    assert crossing.edge_hz == CONSTANTS.f_max_hz and 19.99 < crossing.mode_hz < 20.0
    assert 0.8405 < crossing.scale < 0.8415
    y = study.rms["rwa"]["fine"][:, 1]
    steps = y[1:] / y[:-1] - 1  # the trend rises; the crossing step is the only fall
    assert crossing.rms_change < 0 and np.sum(steps < 0) == 1


def test_exact_rms_is_the_limit_of_the_grids(model, basis):
    """The closed-form RMS of the study (no grid) against the engine on the fine, half and
    coarse grids of the same band: the grid error falls at least 4x per halving of the spacing
    (trapezoid, second order), to below 1e-3 on the fine grid (measured 1.2e-4 off nominal:
    the grid is graded for the nominal modes, which move; 2.4e-6 at the nominal point)."""
    grid = frequency_grid(
        model.variant("OL"), points_per_bandwidth=4.0, f_min=0.05, f_max=CONSTANTS.f_max_hz * 1.0001
    )
    study = modulus_study(model, basis, [0.9, 1.1], grid)
    alone = modulus_study(model, basis, [0.9, 1.1], band=study.band_hz)
    assert study.band_hz == (grid.f_hz[0], grid.f_hz[-1]) and alone.grid_sizes == {}
    for dist, curves in study.rms.items():
        np.testing.assert_array_equal(alone.rms[dist]["exact"], curves["exact"])
        err = {k: np.max(np.abs(curves[k] / curves["exact"] - 1)) for k in curves}
        assert err["fine"] < 1e-3 and 4 * err["fine"] < err["half"] < err["coarse"], (dist, err)


def _synthetic(y, mode_hz, share):
    n = len(y)
    rms = {"rwa": {"fine": np.column_stack([y, y, y])}}
    return ModulusStudy(
        np.linspace(0.9, 1.1, n),
        ("OPD12", "OPD13", "OPD14"),
        rms,
        {},
        mode_hz[:, 0],
        mode_hz,
        share,
    )


def test_edge_crossings_on_constructed_modes():
    """Mode 0 (60 %) crosses 5 Hz between points 4 and 5, mode 1 (0.5 %) crosses 9 Hz."""
    y = np.array([0, 1, 2, 3, 4, 5, 4.5, 4.8, 5.2, 5.0, 4.9]) + 10.0
    mode_hz = np.column_stack([4.56 + 0.09 * np.arange(11), 8.51 + 0.09 * np.arange(11)])
    share = np.dstack([np.column_stack([np.full(11, 0.6), np.full(11, 0.005)])] * 3)
    (c,) = edge_crossings(_synthetic(y, mode_hz, share), [5.0, 9.0, 20.0], window=2)
    assert (c.scale, c.mode_hz, c.edge_hz, c.share) == (
        pytest.approx(1.0),
        pytest.approx(4.92),
        5.0,
        0.6,
    )
    assert c.rms_change == pytest.approx(y[6] / y[3] - 1)
    both = edge_crossings(_synthetic(y, mode_hz, share), [5.0, 9.0, 20.0], min_share=0.001)
    assert [b.edge_hz for b in both] == [5.0, 9.0]


def test_with_structure_swaps_plant_and_acs_and_nothing_else(model, basis):
    """Same modes and inertia: the same blocks' responses; other modes: the ACS bandwidth
    follows the new first flexible mode and its gains the new inertia, the rest is shared."""
    f = np.array([0.003, 0.5, 7.0])
    inertia = np.diag(model.solution.inertia)
    same = model.with_structure(model.solution.modes, inertia)
    for name in ("plant", "acs"):
        np.testing.assert_array_equal(
            same.full.block(name).response(f), model.full.block(name).response(f)
        )
    modes = reduced_modes(model, basis, [-0.2])
    soft = model.with_structure(modes, 1.1 * inertia)
    first = modes.frequencies_hz[modes.n_rigid]
    assert soft.first_flexible_hz == first < model.first_flexible_hz
    assert soft.acs.parameters["bandwidth_hz"] == DESIGN.acs_bandwidth_factor * first
    np.testing.assert_allclose(soft.acs.inertia, 1.1 * inertia)
    assert soft.plant.modes is modes and soft.solution is model.solution
    assert soft.full.block("iso") is model.full.block("iso")
    assert model.plant.modes is model.solution.modes  # the original is untouched
