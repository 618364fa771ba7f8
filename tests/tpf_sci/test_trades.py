"""Trades on a reduced-size TPF model: cached block sweeps against the engine, analytic
gradients against central differences of full re-analyses, trends, isoperformance, FE
sensitivities and the reduced basis against full FE re-solves."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from blocks.freqgrid import frequency_grid
from blocks.performance import analyze
from tpf_sci.cli.study import add_sweep_parser
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import IntegratedOptions
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import SimulationOptions, build_model
from tpf_sci.studies.trades import (
    BLOCK_FIELDS,
    BlockSweep,
    CoreTrades,
    TradeEvaluator,
    core_applies,
    fe_rms_gradient,
    fe_sensitivities,
    follow_contour,
    isoperformance_grid,
    reanalyze,
    scaled,
    structural_solution,
    trade_evaluator,
    with_solution,
)

VARIANT = "CL_ISO_ACS_SN_OC"
DESIGN, CONSTANTS = small_model()


@pytest.fixture(scope="module")
def model(cache):
    return build_model(DESIGN, CONSTANTS, cache_dir=cache)


@pytest.fixture(scope="module")
def grid(model):
    """A coarse grid (every comparison is on the same grid)."""
    return frequency_grid(model.variant(VARIANT), points_per_bandwidth=0.5, f_max=60.0)


def _changed(diagram, values):
    out = diagram.copy()
    for ref, value in values.items():
        block, param = ref.split(".")
        out.replace(out.block(block).with_parameters(**{param: value}))
    return out


@pytest.fixture(scope="module")
def sweep(model, grid):
    return BlockSweep(
        model.variant(VARIANT), ["iso.corner_hz", "oc.bandwidth_hz", "sn.corner_hz"], grid
    )


@pytest.mark.parametrize(
    "values",
    [
        {},
        {"iso.corner_hz": 2.5},
        {"oc.bandwidth_hz": 30.0, "sn.corner_hz": 30.0},
        {"iso.corner_hz": 22.0, "oc.bandwidth_hz": 180.0, "sn.corner_hz": 180.0},
    ],
)
def test_block_sweep_equals_engine(model, grid, sweep, values):
    ref = analyze(
        _changed(model.variant(VARIANT), values), grid, modal=False, check_stability=False
    )
    point = sweep.evaluate(values)
    assert np.max(np.abs(point.rms / ref.rms - 1)) < 1e-10


@pytest.mark.parametrize("corner", [1.5, 10.0, 24.0])
def test_scalar_filter_path_equals_engine_and_general_path(model, grid, sweep, corner):
    """One swept isolator takes the eigen-decomposed quadratic form; it must agree with the
    engine and with the general solve (the three-parameter sweep) to rounding."""
    scalar = BlockSweep(model.variant(VARIANT), ["iso.corner_hz", "iso.damping"], grid)
    assert scalar.uses_scalar_path and not sweep.uses_scalar_path
    point = scalar.evaluate({"iso.corner_hz": corner}, gradient=True)
    ref = analyze(
        _changed(model.variant(VARIANT), {"iso.corner_hz": corner}),
        grid,
        modal=False,
        check_stability=False,
    )
    assert np.max(np.abs(point.rms / ref.rms - 1)) < 1e-10
    general = sweep.evaluate({"iso.corner_hz": corner}, gradient=True)
    k = sweep.parameters.index("iso.corner_hz")
    scale = np.abs(general.d_rms[:, k]).max()
    assert np.max(np.abs(point.d_rms[:, 0] - general.d_rms[:, k])) < 1e-8 * scale
    h = 1e-4 * 0.4
    damped = [
        analyze(
            _changed(model.variant(VARIANT), {"iso.corner_hz": corner, "iso.damping": 0.4 + s * h}),
            grid,
            modal=False,
            check_stability=False,
        ).rms
        for s in (1, -1)
    ]
    fd = (damped[0] - damped[1]) / (2 * h)
    assert np.max(np.abs(point.d_rms[:, 1] - fd)) < 1e-4 * np.abs(fd).max()


@pytest.mark.parametrize("scalar", [True, False])
def test_sweep_psd_equals_engine_auto_psd(model, grid, sweep, scalar):
    """Per-frequency auto-PSDs of a point, on the scalar-filter form and the general solve."""
    values = {"iso.corner_hz": 3.5}
    cut = BlockSweep(model.variant(VARIANT), ["iso.corner_hz"], grid) if scalar else sweep
    assert cut.uses_scalar_path == scalar
    point = cut.evaluate(values, psd=True)
    ref = analyze(
        _changed(model.variant(VARIANT), values), grid, modal=False, check_stability=False
    )
    assert point.psd.shape == ref.auto_psd.shape
    assert np.max(np.abs(point.psd - ref.auto_psd)) < 1e-10 * ref.auto_psd.max()
    assert cut.evaluate(values).psd is None


def test_block_gradients_equal_finite_differences(model, grid, sweep):
    values = {"iso.corner_hz": 4.0, "oc.bandwidth_hz": 60.0, "sn.corner_hz": 60.0}
    point = sweep.evaluate(values, gradient=True)
    for k, ref in enumerate(sweep.parameters):
        h = 1e-4 * values[ref]
        plus = analyze(
            _changed(model.variant(VARIANT), {**values, ref: values[ref] + h}),
            grid,
            modal=False,
            check_stability=False,
        )
        minus = analyze(
            _changed(model.variant(VARIANT), {**values, ref: values[ref] - h}),
            grid,
            modal=False,
            check_stability=False,
        )
        fd = (plus.rms - minus.rms) / (2 * h)
        scale = np.abs(fd).max()
        assert np.max(np.abs(point.d_rms[:, k] - fd)) < 1e-4 * scale, ref


def test_trends_isolator_and_bandwidth(model, grid):
    """Lower isolator corner and higher control bandwidth improve every metric."""
    ev = TradeEvaluator(model, VARIANT, ["isolator_corner_hz", "oc_bandwidth_hz"], grid)
    # corners below this model's 20 Hz modal cutoff: above it the isolator's resonant peak
    # (damping 0.4) moves off the last modes and RMS falls again (measured: at 25 Hz)
    for corner in (1.0, 5.0, 10.0, 15.0):
        for bw in (10.0, 50.0, 100.0, 200.0):
            _, d = ev([corner, bw])
            assert np.all(d[:, 0] > 0), (corner, bw)
            assert np.all(d[:, 1] < 0), (corner, bw)


def test_contour_following_matches_grid(model, grid):
    ev = TradeEvaluator(model, VARIANT, ["isolator_corner_hz", "oc_bandwidth_hz"], grid)
    iso = isoperformance_grid(
        model, VARIANT, np.geomspace(1, 15, 3), np.geomspace(10, 200, 3), grid
    )
    z = iso.of("OPD13")
    level = float(np.sqrt(z.min() * z.max()))
    start = [5.0, float(np.sqrt(10 * 200))]
    path = follow_contour(ev, "OPD13", level, start, [(1, 25), (10, 200)], step=0.5, max_points=5)
    assert path.points.shape[0] > 3
    assert np.max(np.abs(path.residual)) < 1e-6
    # an independent evaluation (no gradient) at every followed point
    for c, b in path.points:
        rms, _ = ev([c, b], gradient=False)
        assert abs(rms[ev.output_names.index("OPD13")] / level - 1) < 1e-5


@pytest.fixture(scope="module")
def exact_model(model):
    """The model with dense (exact) modes, so FE finite differences are not solver noise."""
    return with_solution(
        model, structural_solution(DESIGN, CONSTANTS, model.options.structure, "dense")
    )


@pytest.mark.parametrize(
    "field", ["truss_modulus", "truss_density", "element_radius", "mirror_modulus"]
)
def test_fe_gradient_equals_full_reanalysis(exact_model, grid, field):
    _check_fe_gradient(exact_model, grid, field)


def _check_fe_gradient(exact_model, grid, field):
    sens = fe_sensitivities(exact_model, [field])
    grad = fe_rms_gradient(exact_model, VARIANT, sens, grid)
    # Steps h, h/2, h/4 with h moving the modes by 10 % of a half-power bandwidth, combined by
    # Richardson extrapolation (error O(h^6)): smaller steps drown in eigen-solver rounding.
    flex = exact_model.solution.modes.frequencies_hz[6:]
    rate = np.abs(sens.d_frequencies_hz(field)[6:]) / flex
    h0 = min(1e-2, 0.2 * CONSTANTS.modal_damping / rate.max())
    fd = []
    for h in (h0, h0 / 2, h0 / 4):
        plus = reanalyze(exact_model, VARIANT, field, 1 + h, grid, solver="dense")
        minus = reanalyze(exact_model, VARIANT, field, 1 - h, grid, solver="dense")
        fd.append((plus.rms - minus.rms) / (2 * h))
    r1 = [(4 * fd[1] - fd[0]) / 3, (4 * fd[2] - fd[1]) / 3]
    rich = (16 * r1[1] - r1[0]) / 15
    for kind in ("OPD", "DWT", "DBS"):
        rows = [i for i, n in enumerate(grad.output_names) if n.startswith(kind)]
        scale = np.abs(rich[rows]).max()
        assert np.max(np.abs(grad.d_rms[rows, 0] - rich[rows])) < 1e-4 * scale, kind


def test_unknown_field_is_named():
    with pytest.raises(DesignError, match="no_such_field"):
        scaled(DESIGN, CONSTANTS, "no_such_field", 1.1)
    parser = argparse.ArgumentParser()
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--design", default=None)
    common.add_argument("--cache", default=None)
    common.add_argument("--quiet", action="store_true")
    add_sweep_parser(parser.add_subparsers(dest="command"), common)
    args = parser.parse_args(["sweep", "no_such_field", "1", "2", "3", "--quiet"])
    with pytest.raises(DesignError, match="no_such_field"):
        args.func(args)


def test_taper_keeps_truss_mass():
    from tpf_sci.structure.spacecraft import build_spacecraft
    from tpf_sci.studies.trades import taper_design

    base = DESIGN
    tapered = taper_design(0.4, base, CONSTANTS)
    m0 = build_spacecraft(base, CONSTANTS).component_masses["truss"]
    m1 = build_spacecraft(tapered, CONSTANTS).component_masses["truss"]
    assert abs(m1 / m0 - 1) < 1e-12
    assert tapered.frame_width[0] == pytest.approx(0.6) and tapered.frame_width[4] == pytest.approx(
        1.4
    )


def test_block_field_sweep_needs_no_regeneration_and_matches_run_simulation(model, tmp_path):
    from tpf_sci.model.simulation import run_simulation
    from tpf_sci.studies.trades import design_sweep

    sweep = design_sweep("isolator_corner_hz", [2.0, 12.0], DESIGN, CONSTANTS, cache_dir=tmp_path)
    for k, corner in enumerate(sweep.values):
        res = run_simulation(
            DESIGN.replace(isolator_corner_hz=corner),
            CONSTANTS,
            variants=[VARIANT],
            cache_dir=tmp_path,
        )
        ref = np.array([res.rms(VARIANT, o) for o in sweep.output_names])
        assert np.max(np.abs(sweep.rms[VARIANT][k] / ref - 1)) < 1e-10
    assert np.all(sweep.first_flexible_hz == model.first_flexible_hz)
    with pytest.raises(DesignError, match="needs block 'iso'"):
        design_sweep(
            "isolator_corner_hz", [2.0], DESIGN, CONSTANTS, variants=["OL"], cache_dir=tmp_path
        )


def test_elasticities_combine_block_and_structural_gradients(exact_model, grid):
    from tpf_sci.studies.trades import elasticities

    fields = ("isolator_corner_hz", "truss_modulus", "mirror_modulus")
    e = elasticities(exact_model, VARIANT, fields, grid)
    grad = fe_rms_gradient(exact_model, VARIANT, fe_sensitivities(exact_model, fields[1:]), grid)
    np.testing.assert_allclose(e.rms, grad.rms, rtol=1e-10)
    np.testing.assert_allclose(e.values[:, 1:], grad.d_rms / grad.rms[:, None], rtol=1e-12)
    # the block column against central differences of ln RMS on the value path
    ev = TradeEvaluator(exact_model, VARIANT, ["isolator_corner_hz"], grid)
    p, h = DESIGN.isolator_corner_hz, 1e-4
    up, down = (ev([p * (1 + s * h)], gradient=False)[0] for s in (1, -1))
    np.testing.assert_allclose(
        e.values[:, 0], (np.log(up) - np.log(down)) / (2 * h), rtol=1e-5, atol=1e-7
    )
    assert e.best("OPD12")[0] in fields
    ol = elasticities(exact_model, "OL", fields, grid)
    assert np.all(ol.values[:, 0] == 0.0) and "OPD12" in ol.text(["OPD12"])
    with pytest.raises(DesignError, match="twice"):
        elasticities(exact_model, VARIANT, ["truss_modulus", "truss_modulus"], grid)


# ------------------------------------------------------------------ trades on the explorer core
CORE_POINTS = [(3.0, 50.0), (12.0, 150.0), (22.0, 15.0)]


def _core_fields(variant):
    needs = {"isolator_corner_hz": "ISO", "oc_bandwidth_hz": "OC"}
    return [f for f in BLOCK_FIELDS if needs[f] in variant.split("_")]


@pytest.mark.parametrize("variant", [VARIANT, "OL_ISO", "CL_ISO_OC", "CL_ACS_SN_OC"])
def test_core_trades_equal_trade_evaluator(model, grid, variant):
    """The core's values and gradients against the cut diagram (`BlockSweep`), with and
    without the attitude loop, the isolator and the sensor noise."""
    fields = _core_fields(variant)
    old = TradeEvaluator(model, variant, fields, grid)
    new = CoreTrades(model, variant, fields, grid)
    assert new.output_names == old.output_names
    for point in CORE_POINTS:
        values = [point[BLOCK_FIELDS.index(f)] for f in fields]
        r0, d0 = old(values)
        r1, d1 = new(values)
        assert np.max(np.abs(r1 / r0 - 1)) < 1e-9, point
        assert np.max(np.abs(d1 - d0) / np.abs(d0).max(axis=0)) < 1e-9, point
        assert new(values, gradient=False)[1] is None


def test_core_trades_untied_sensor_noise(grid, cache):
    """With its own sensor-noise corner the bandwidth moves the optical control only."""
    options = SimulationOptions(integrated=IntegratedOptions(sensor_noise_corner_hz=40.0))
    untied = build_model(DESIGN, CONSTANTS, options=options, cache_dir=cache)
    old = TradeEvaluator(untied, VARIANT, BLOCK_FIELDS, grid)
    new = CoreTrades(untied, VARIANT, BLOCK_FIELDS, grid)
    r0, d0 = old([6.0, 80.0])
    r1, d1 = new([6.0, 80.0])
    assert np.max(np.abs(r1 / r0 - 1)) < 1e-9
    assert np.max(np.abs(d1 - d0) / np.abs(d0).max(axis=0)) < 1e-9


def test_core_gradients_equal_finite_differences(model, grid):
    """Analytic d RMS / d field against central differences of engine analyses."""
    new = CoreTrades(model, VARIANT, BLOCK_FIELDS, grid)
    values = {"iso.corner_hz": 4.0, "oc.bandwidth_hz": 60.0, "sn.corner_hz": 60.0}
    _, d = new([4.0, 60.0])
    steps = [["iso.corner_hz"], ["oc.bandwidth_hz", "sn.corner_hz"]]  # sn follows the bandwidth
    for k, moved in enumerate(steps):
        h = 1e-4 * values[moved[0]]
        rms = []
        for s in (1, -1):
            changed = {**values, **{p: values[p] + s * h for p in moved}}
            diagram = _changed(model.variant(VARIANT), changed)
            rms.append(analyze(diagram, grid, modal=False, check_stability=False).rms)
        fd = (rms[0] - rms[1]) / (2 * h)
        assert np.max(np.abs(d[:, k] - fd)) < 1e-4 * np.abs(fd).max(), BLOCK_FIELDS[k]


def test_isoperformance_grid_core_equals_sweep(model, grid):
    corners, bws = np.geomspace(1, 25, 3), np.geomspace(10, 200, 4)
    core = isoperformance_grid(model, VARIANT, corners, bws, grid, method="core")
    sweep = isoperformance_grid(model, VARIANT, corners, bws, grid, method="sweep")
    assert core.rms.shape == (3, 4, 15) and core.d_rms.shape == (3, 4, 15, 2)
    assert np.max(np.abs(core.rms / sweep.rms - 1)) < 1e-9
    scale = np.abs(sweep.d_rms).max(axis=(0, 1, 2))
    assert np.max(np.abs(core.d_rms - sweep.d_rms) / scale) < 1e-9
    auto = isoperformance_grid(model, VARIANT, corners, bws, grid)
    np.testing.assert_array_equal(auto.rms, core.rms)


def test_core_trades_bad_input(model, grid):
    assert isinstance(trade_evaluator(model, VARIANT, BLOCK_FIELDS, grid), CoreTrades)
    assert not core_applies(model, VARIANT, ["isolator_damping"])
    with pytest.raises(DesignError, match="isolator_corner_hz.*'iso'"):
        CoreTrades(model, "CL_ACS_SN_OC", ["isolator_corner_hz"], grid)
    with pytest.raises(DesignError, match="'isolator_damping' is not a core trade"):
        CoreTrades(model, VARIANT, ["isolator_damping"], grid)
    with pytest.raises(DesignError, match="method must be"):
        isoperformance_grid(model, VARIANT, [1.0], [10.0], grid, method="fast")
