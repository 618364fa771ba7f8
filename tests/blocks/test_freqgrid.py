"""Frequency grids: spacing from the model's damping, limits, breakpoints, analytic integrals."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic import SyntheticModalPlant, flexible_loop

from blocks import Diagram, GainBlock, Port, SourceBlock, WhiteSpectrum, freqgrid
from blocks.errors import PerformanceError
from blocks.freqgrid import (
    BREAKPOINT_GAP,
    MAX_STRIDE,
    FrequencyGrid,
    GridSizeError,
    frequency_grid,
    grid_plan,
    model_poles,
)
from blocks.performance import analyze

X = Port("x", ("a",))


def test_spacing_follows_lightest_damping():
    d = flexible_loop(n_modes=20, zeta=2e-3)
    fn, zeta = model_poles(d)
    grid = frequency_grid(d, grading=None)
    assert grid.zeta_min == pytest.approx(zeta.min())
    assert zeta.min() == pytest.approx(2e-3)
    ratio = np.diff(grid.f_hz) / grid.f_hz[:-1]
    assert ratio.max() <= 2e-3 / 2 * (1 + 1e-9)
    # limits: two decades below the lowest pole, one above the highest (no band limits)
    assert grid.f_hz[0] == pytest.approx(fn.min() / 100)
    assert grid.f_hz[-1] == pytest.approx(fn.max() * 10)


def test_graded_grid_keeps_the_regular_density_near_every_pole():
    d = flexible_loop(n_modes=20, zeta=2e-3)
    fn, zeta = model_poles(d)
    regular, graded = frequency_grid(d, grading=None), frequency_grid(d)
    step = np.diff(np.log(regular.f_hz)).max()
    assert graded.f_hz.size < regular.f_hz.size / 2
    assert np.all(np.isin(graded.f_hz, regular.f_hz)), "a subset of the regular grid"
    gaps = np.diff(np.log(graded.f_hz))
    mid = np.log(graded.f_hz[:-1]) + gaps / 2
    assert gaps.max() <= MAX_STRIDE * step * (1 + 1e-9)
    for f_n, z in zip(fn, zeta, strict=True):
        if z < 0.01:  # lightly damped: regular spacing across 10 half-power bandwidths
            near = np.abs(mid - np.log(f_n)) < 10 * 2 * z
            assert near.sum() > 20
            np.testing.assert_allclose(gaps[near], step, rtol=1e-9)


@pytest.mark.parametrize("nearest", [True, False], ids=["nearest feature", "window"])
def test_graded_points_follow_the_brute_force_demand(nearest, monkeypatch):
    """The grading keeps exactly the points of its definition: stride from the smallest demand
    ``max(floor_k, grading |ln f - ln c_k|)`` over every pole and breakpoint, whether it reads
    the nearest feature of each floor or every feature within reach (`NEAREST_LEVELS` 0)."""
    if not nearest:
        monkeypatch.setattr(freqgrid, "NEAREST_LEVELS", 0)
    d = flexible_loop(n_modes=20, zeta=2e-3)
    fn, zeta = model_poles(d)
    regular, graded = frequency_grid(d, grading=None), frequency_grid(d, grading=0.05)
    r = regular.relative_spacing
    u = np.log(regular.f_hz)
    local = np.maximum((2 * zeta / 4.0)[None], 0.05 * np.abs(u[:, None] - np.log(fn)[None]))
    demand = np.minimum(local.min(axis=1), MAX_STRIDE * r)
    stride = 2 ** np.floor(np.log2(np.clip(demand / r, 1, MAX_STRIDE))).astype(int)
    keep = np.arange(u.size) % stride == 0
    keep[[0, -1]] = True
    np.testing.assert_array_equal(graded.f_hz, regular.f_hz[keep])


def test_points_per_bandwidth_and_limits():
    d = flexible_loop(n_modes=5)
    grid = frequency_grid(
        d, f_min=1.0, f_max=10.0, zeta_min=0.01, points_per_bandwidth=8, grading=None
    )
    assert grid.f_hz[0] == pytest.approx(1.0) and grid.f_hz[-1] == pytest.approx(10.0)
    assert np.max(np.diff(np.log(grid.f_hz))) <= np.log1p(2 * 0.01 / 8) * (1 + 1e-9)


def two_band_sources() -> Diagram:
    d = Diagram("bands")
    d.add(SourceBlock("s1", X, WhiteSpectrum(2.0, size=1, band=(1.0, 10.0))))
    d.add(SourceBlock("s2", X, WhiteSpectrum(5.0, size=1, band=(3.0, 4.0))))
    d.add(GainBlock("sum", [[1.0, 1.0]], [X, X.renamed("y")], [X.renamed("z")]))
    d.connect("s1.x", "sum.x")
    d.connect("s2.x", "sum.y", {"a": "a"})
    d.export_output("sum.z", prefix="")
    return d


def test_breakpoints_make_band_limited_white_noise_exact():
    d = two_band_sources()
    grid = frequency_grid(d)
    assert grid.f_hz[0] == pytest.approx(1.0) and grid.f_hz[-1] == pytest.approx(10.0)
    for b in (3.0, 4.0):
        k = np.searchsorted(grid.f_hz, b)
        assert grid.f_hz[k - 1] == pytest.approx(b * (1 - BREAKPOINT_GAP), rel=1e-15)
        assert grid.f_hz[k] == pytest.approx(b * (1 + BREAKPOINT_GAP), rel=1e-15)
        assert grid.keep[k - 1] and grid.keep[k]
    res = analyze(d, grid)
    # independent sources add: 2 * 9 Hz + 5 * 1 Hz
    assert res.variance[0] == pytest.approx(23.0, rel=1e-8)
    assert res.rms_error_grid[0] < 1e-7 * res.rms[0]


def test_single_mode_rms_matches_analytic_integral():
    # integral_0^inf |1 / (wn^2 - w^2 + 2 j z wn w)|^2 df = 1 / (8 z wn^3) for one-sided S0 = 1
    fn, zeta = 3.0, 1e-3
    plant = SyntheticModalPlant(
        "plant", np.array([fn]), zeta, np.ones((1, 1)), np.ones((1, 1)), [X], [X.renamed("y")]
    )
    d = Diagram("sdof")
    d.add(plant)
    d.export_input("plant.x", prefix="u")
    d.export_output("plant.y", prefix="y")
    res = analyze(d, input_spectra={"plant.x": WhiteSpectrum(1.0, size=1)})
    wn = 2 * np.pi * fn
    exact = np.sqrt(1 / (8 * zeta * wn**3))
    assert res.rms[0] == pytest.approx(exact, rel=1e-5)
    assert abs(res.rms[0] - exact) <= res.rms_error[0]


def test_user_array_grid_keeps_breakpoints_in_half_grid():
    f = np.array([1.0, 2.0, 3.0 * (1 - BREAKPOINT_GAP), 3.0 * (1 + BREAKPOINT_GAP), 5.0, 6.0])
    grid = FrequencyGrid.from_array(f, breakpoints=[3.0])
    assert list(grid.half()) == [0, 2, 3, 4, 5]


def test_bad_grid_requests():
    with pytest.raises(PerformanceError, match="cannot choose the grid limits"):
        frequency_grid(None)
    with pytest.raises(PerformanceError, match="cannot choose the grid limits"):
        frequency_grid(flexible_loop(n_modes=5), f_min=10.0, f_max=1.0)
    with pytest.raises(PerformanceError, match="max_points"):
        frequency_grid(flexible_loop(n_modes=5), zeta_min=1e-6, max_points=1000)
    with pytest.raises(PerformanceError, match="must be > 0"):
        frequency_grid(flexible_loop(n_modes=5), points_per_bandwidth=0)


@pytest.mark.parametrize("grading", [None, 0.02])
def test_grid_plan_tells_when_the_grid_changes_without_building_it(grading):
    """Equal plans build identical grids; moving a well-damped pole that is not at the ends of
    the band (the isolator corner) keeps the plan, a lightly damped mode's damping changes it."""
    d = flexible_loop(n_modes=30, zeta=2e-3, iso_corner_hz=10.0)
    plan = grid_plan(d, grading=grading)
    grid = frequency_grid(d, grading=grading)
    built = plan.build()
    assert np.array_equal(built.f_hz, grid.f_hz) and np.array_equal(built.keep, grid.keep)
    moved = flexible_loop(n_modes=30, zeta=2e-3, iso_corner_hz=12.0)
    assert grid_plan(moved, grading=grading).same_as(plan)
    assert np.array_equal(frequency_grid(moved, grading=grading).f_hz, grid.f_hz)
    damped = flexible_loop(n_modes=30, zeta=3e-3, iso_corner_hz=10.0)
    assert not grid_plan(damped, grading=grading).same_as(plan)


@pytest.mark.parametrize("zeta_min", [1e-12, 1e-300])
def test_huge_grid_refused_before_allocation_with_its_numbers(zeta_min):
    """10^9 points and far more (1.8e301) are refused at once; the error carries the count,
    which is ln(f_max / f_min) / ln(1 + zeta_min / 2) + 1 (rounded up)."""
    import time

    start = time.process_time()
    with pytest.raises(GridSizeError) as info:
        frequency_grid(flexible_loop(n_modes=5), f_min=0.1, f_max=1e3, zeta_min=zeta_min)
    assert time.process_time() - start < 0.5
    err = info.value
    assert err.points == pytest.approx(np.log(1e4) / np.log1p(zeta_min / 2) + 1, rel=1e-9)
    assert (err.f_min_hz, err.f_max_hz, err.zeta_min) == (0.1, 1e3, zeta_min)
    assert isinstance(err, PerformanceError)
