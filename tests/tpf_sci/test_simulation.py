"""The integrated model end to end on a reduced band (modes and disturbance to 30 Hz).

Checks the trends of Table 7.4, the exact sensor-noise increment, and the fast path against
python-control on the interconnected state space.
"""

import control as ct
import numpy as np
import pytest

from blocks.freqgrid import frequency_grid
from blocks.frequency import frequency_response
from blocks.performance import analyze
from blocks.stability import StabilityChecker
from tpf_sci.design.vector import ConstantsVector
from tpf_sci.model.integrated import MODEL_NAMES, OUTPUTS, VariantError, with_disturbance_input
from tpf_sci.model.simulation import run_simulation, sensor_noise_levels

FAST = ConstantsVector(f_max_hz=30.0)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return run_simulation(constants=FAST, cache_dir=tmp_path_factory.mktemp("fe"))


def _rms(result, name):
    return np.array([result.rms(name, o) for o in OUTPUTS])


def test_all_variants_finite_with_small_error_estimates(result):
    assert set(result.results) == set(MODEL_NAMES)
    for name in MODEL_NAMES:
        rms = _rms(result, name)
        err = np.array([result.results[name].rms_error[o] for o in OUTPUTS])
        assert np.all(np.isfinite(rms)) and np.all(rms > 0), name
        assert np.all(err < 1e-2 * rms), (name, np.max(err / rms))


def test_optical_control_reduces_every_metric_several_fold(result):
    for base in ("OL", "OL_ISO", "CL_ACS", "CL_ISO_ACS"):
        with_oc = base.replace("OL", "CL") + "_OC" if base.startswith("OL") else base + "_OC"
        ratio = _rms(result, base) / _rms(result, with_oc)
        assert np.all(ratio > 3), (base, ratio.min())


def test_isolator_reduces_every_metric(result):
    for base, iso in (
        ("OL", "OL_ISO"),
        ("CL_OC", "CL_ISO_OC"),
        ("CL_ACS_SN_OC", "CL_ISO_ACS_SN_OC"),
    ):
        assert np.all(_rms(result, iso) < _rms(result, base)), base


def test_acs_changes_rms_by_less_than_one_percent(result):
    for off, on in (
        ("OL", "CL_ACS"),
        ("CL_OC", "CL_ACS_OC"),
        ("OL_ISO", "CL_ISO_ACS"),
        ("CL_ISO_SN_OC", "CL_ISO_ACS_SN_OC"),
    ):
        change = np.abs(_rms(result, on) / _rms(result, off) - 1)
        assert np.all(change < 0.01), (on, change.max())


def test_sensor_noise_adds_exactly_its_filtered_variance(result):
    """var(X_SN_OC) - var(X_OC) = sigma^2/pi [atan x - x/(1+x^2)] over the grid (x = f/f_oc)."""
    x = result.model.grid.f_hz[[0, -1]] / result.model.design.oc_bandwidth_hz
    fraction = np.diff(np.arctan(x) - x / (1 + x**2))[0] / np.pi
    expected = sensor_noise_levels(result.model.constants) ** 2 * fraction
    for without, with_sn in (("CL_OC", "CL_SN_OC"), ("CL_ISO_ACS_OC", "CL_ISO_ACS_SN_OC")):
        increase = _rms(result, with_sn) ** 2 - _rms(result, without) ** 2
        np.testing.assert_allclose(increase, expected, rtol=2e-3)
        assert np.all(_rms(result, with_sn) > _rms(result, without))


def _relative_error(H, reference):
    """Largest error per output row and frequency, relative to that row's largest entry."""
    scale = np.max(np.abs(reference), axis=1, keepdims=True)
    return np.max(np.abs(H - reference) / scale)


@pytest.mark.parametrize("name", ["CL_ACS", "CL_ISO_ACS_SN_OC"])
def test_fast_path_equals_python_control(result, name):
    """Fast path vs python-control on ``to_statespace()``, and vs a dense LU solve of it.

    python-control's ``frequency_response`` (slycot tb05ad) on these 60-102-state loops is
    less accurate than a direct solve of the same A, B, C, D once the isolator and optical-control
    filters are in (measured 2.8e-7 to 8.5e-7 from the dense solve over five fresh FE solves,
    once above 1e-6 in a suite run; on CL_ACS all three agree to 1e-11), so the dense solve is
    the 1e-9 oracle and python-control is checked to its own accuracy (1e-5).
    """
    diagram = with_disturbance_input(result.model.variant(name))
    sys = diagram.to_statespace()
    loads = list(sys.input_labels[:6])
    f = np.geomspace(0.05, 200.0, 20)
    ours = frequency_response(diagram, f, inputs=loads).data
    dense = np.stack(
        [
            sys.C @ np.linalg.solve(2j * np.pi * fk * np.eye(sys.nstates) - sys.A, sys.B[:, :6])
            for fk in f
        ]
    )
    python_control = np.moveaxis(ct.frequency_response(sys[:, :6], 2 * np.pi * f).frdata, -1, 0)
    assert _relative_error(ours, dense) < 1e-9
    assert _relative_error(ours, python_control) < 1e-5, _relative_error(dense, python_control)


def test_unknown_variant_is_refused_before_any_work():
    with pytest.raises(VariantError, match="CL_XYZ"):
        run_simulation(variants=["OL", "CL_XYZ"])


def test_report_figures_are_written_with_report_units(result, tmp_path):
    from tpf_sci.analysis.figures import fig_mode_contributions, write_figures

    paths = write_figures(result, tmp_path)
    names = {p.stem for p in paths}
    assert {"fig7_2_transfer_acs", "fig7_4_cumulative_acs", "table7_4_bars"} <= names
    assert all(p.stat().st_size > 10_000 for p in paths)
    fig = fig_mode_contributions(result, "CL_ISO_ACS_SN_OC", "OPD13")
    bars = sum(patch.get_height() for patch in fig.axes[0].patches)
    total_nm2 = result.rms("CL_ISO_ACS_SN_OC", "OPD13") ** 2 * 1e18
    assert 0.5 * total_nm2 < bars < 1.01 * total_nm2


def test_shared_analysis_equals_each_variant_alone(result):
    """`run_simulation` analyses the 12 variants together; each alone gives the same RMS."""
    for name in MODEL_NAMES:
        alone = analyze(result.model.variant(name), result.model.grid)
        np.testing.assert_allclose(_rms(result, name), alone.rms, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(
            result.results[name].performance.auto_psd,
            alone.auto_psd,
            rtol=1e-12,
            atol=0,
            err_msg=name,
        )


def test_stability_is_checked_once_per_distinct_loop(result):
    """12 variants hold two distinct attitude loops (with and without the isolator)."""
    checker = StabilityChecker()
    for name in MODEL_NAMES:
        checker.check(result.model.variant(name))
    assert checker.eigen_solves == 2


def test_lazy_mode_contributions_equal_eager(result):
    name = "CL_ISO_ACS_SN_OC"
    lazy = result.results[name].performance
    eager = analyze(result.model.variant(name), result.model.grid, modal=True)
    np.testing.assert_allclose(
        lazy.mode_variance, eager.mode_variance, rtol=1e-10, atol=1e-12 * eager.variance.max()
    )
    np.testing.assert_allclose(
        lazy.mode_variance.sum(axis=1) + lazy.nonmodal_variance, lazy.variance, rtol=1e-12
    )


def test_graded_grid_against_a_much_finer_grid(result):
    """The graded default grid against a regular grid at 4x its density (16 points per
    half-power bandwidth): the difference lies within the reported error estimate."""
    model = result.model
    fine = frequency_grid(model.full, points_per_bandwidth=16.0, grading=None)
    assert fine.f_hz.size > 6 * model.grid.f_hz.size
    for name in ("OL", "CL_ISO_ACS_SN_OC"):
        ref = analyze(model.variant(name), fine, check_stability=False)
        ours = result.results[name].performance
        diff = np.abs(ours.rms - ref.rms)
        assert np.all(diff <= ours.rms_error), (name, np.max(diff / ours.rms_error))
        assert np.max(diff / ref.rms) < 1e-4, name
