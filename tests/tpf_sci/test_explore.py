"""The design explorer on the reduced-size spacecraft: `update` against `run_simulation` at the
same design (block fields to rounding, structural fields to the reduced basis's accuracy),
validity flags and refusals, the figure's numbers, and the widget's callbacks without a browser."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from blocks.contributions import input_contributions
from blocks.errors import PerformanceError
from blocks.stability import StabilityChecker, classify_poles
from tpf_sci.analysis.contributions import grouped_shares
from tpf_sci.design.validity import ValidityError
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import OUTPUTS, select_variant
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model, run_simulation
from tpf_sci.studies import explore_core
from tpf_sci.studies.explore import STRUCTURAL_RTOL, Explorer, explore_figure
from tpf_sci.studies.explore_core import LoopForm
from tpf_sci.vocabulary import requirement

VARIANT = "CL_ISO_ACS_SN_OC"
DESIGN, CONSTANTS = small_model()


@pytest.fixture(scope="module")
def explorer(cache):
    model = build_model(DESIGN, CONSTANTS, cache_dir=cache)
    return Explorer(model, VARIANT, cache_dir=cache)


@pytest.fixture
def fresh(explorer):
    explorer.variant = VARIANT
    explorer.reset()
    return explorer


def _reference(explorer, cache, variants=(VARIANT,)):
    """RMS of ``variants`` by `run_simulation` at the explorer's design: a new model, its own
    grid, its own FE solution (structural fields), the engine's full composition."""
    design, constants = explorer.design()
    result = run_simulation(design, constants, variants=list(variants), cache_dir=cache)
    return {v: np.array([result.rms(v, o) for o in OUTPUTS]) for v in variants}


def _array(rms):
    return np.array([rms[o] for o in OUTPUTS])


def test_block_fields_equal_run_simulation(fresh, cache):
    """Each kind of block field, one after the other (each update keeps the previous ones):
    the isolator (the cached cut), a sharp isolator (a new grid), the optical control (the
    output stage; on this 20 Hz model it also moves the grid), the noise level, the modal
    damping (a new plant and grid)."""
    steps = [
        {"isolator_corner_hz": 6.5, "isolator_damping": 0.2},
        {"isolator_damping": 0.01},
        {"oc_bandwidth_hz": 40.0, "sensor_noise_scale": 3.0, "isolator_damping": 0.3},
        {"modal_damping": 0.002, "isolator_corner_hz": 2.0},
    ]
    for fields in steps:
        rms = _array(fresh.update(**fields))
        ref = _reference(fresh, cache)[VARIANT]
        assert np.max(np.abs(rms / ref - 1)) < 1e-9, fields


def test_every_variant_equals_run_simulation(fresh, cache):
    fresh.update(isolator_corner_hz=4.0, oc_bandwidth_hz=60.0)
    variants = ("OL", "CL_OC", "CL_ISO_ACS", "CL_ISO_SN_OC", "CL_ACS_SN_OC")
    ref = _reference(fresh, cache, variants)
    for v in variants:
        fresh.variant = v
        assert np.max(np.abs(_array(fresh.rms) / ref[v] - 1)) < 1e-9, v


def test_structural_fields_match_a_full_reanalysis(fresh, cache):
    for fields in ({"truss_modulus_scale": 0.8}, {"mirror_modulus_scale": 1.2}):
        rms = _array(fresh.update(**fields))
        ref = _reference(fresh, cache)[VARIANT]  # FE re-solve at the scaled moduli
        assert np.max(np.abs(rms / ref - 1)) < STRUCTURAL_RTOL, fields
    # a block field moved on the new structure keeps the reduced-basis plant
    again = _array(fresh.update(isolator_corner_hz=7.0))
    assert np.max(np.abs(again / _reference(fresh, cache)[VARIANT] - 1)) < STRUCTURAL_RTOL


def test_values_outside_ranges_are_flagged_or_refused(fresh):
    nominal = dict(fresh.rms)
    with pytest.raises(ValidityError, match="isolator_damping = 50"):
        fresh.update(isolator_damping=50.0)
    with pytest.raises(ValidityError, match="truss_modulus_scale = 0.5"):
        fresh.update(truss_modulus_scale=0.5)  # below the reduced basis's range
    with pytest.raises(DesignError, match="unknown explorer field"):
        fresh.update(truss_modulus=1.0)
    assert fresh.rms == nominal and fresh.values["isolator_damping"] == 0.4  # nothing computed
    with pytest.raises(PerformanceError, match="max_points"):  # plausible, but its grid is not
        fresh.update(modal_damping=1e-5)
    assert fresh.rms == nominal and fresh.values["modal_damping"] == CONSTANTS.modal_damping
    fresh.update(isolator_corner_hz=0.2)  # computed, flagged
    assert any("isolator_corner_hz = 0.2" in w for w in fresh.warnings)
    fresh.update(isolator_corner_hz=5.0)
    assert not any("isolator_corner_hz" in w for w in fresh.warnings)
    lo, hi = fresh.fields["truss_modulus_scale"].plausible
    assert lo == pytest.approx(1 / 1.15**2) and hi > 1


def test_margins_cumulative_rms_and_mode_bands(fresh):
    fresh.update(isolator_corner_hz=3.0)
    for o in OUTPUTS:
        assert fresh.margins[o] == pytest.approx(
            requirement(fresh.model.constants, o) / fresh.rms[o], rel=1e-12
        )
        assert fresh.cumulative_rms(o)[-1] == pytest.approx(fresh.rms[o], rel=1e-12)
    fn, share = fresh.mode_bands("OPD13")
    assert np.all(np.diff(fn) >= 0) and np.all(share >= 0) and share.sum() <= 1 + 1e-12
    assert fn[0] == pytest.approx(fresh.model.first_flexible_hz)


def _bar_heights(fig):
    """``now`` bars (RMS / requirement) of the figure's first axes."""
    ax = fig.axes[0]
    return np.array([p.get_height() for p in ax.containers[0]])


def _expected_heights(explorer, rms):
    return np.array([rms[o] / requirement(explorer.model.constants, o) for o in OUTPUTS])


def test_static_figure_draws_the_updated_numbers(fresh):
    fig = explore_figure(fresh, "DWTx12", contributions=True, oc_bandwidth_hz=30.0)
    np.testing.assert_allclose(_bar_heights(fig), _expected_heights(fresh, fresh.rms), rtol=1e-12)
    cum = fig.axes[1].lines[0].get_ydata()
    assert cum[-1] == pytest.approx(1e9 * fresh.rms["DWTx12"], rel=1e-12)  # nrad
    shares = [p.get_width() for p in fig.axes[2].containers[0]]
    node = list(fresh.contributions("DWTx12", "node").values())
    assert shares[0] == pytest.approx(node[0]) and len(fig.axes) == 3
    with pytest.raises(DesignError, match="no output 'OPD99'"):
        explore_figure(fresh, "OPD99")


def test_widget_callbacks_redraw_with_the_update_numbers(fresh):
    pytest.importorskip("ipywidgets")
    panel = fresh.widget("OPD12")
    assert set(panel.sliders) == set(fresh.fields)
    corner = panel.sliders["isolator_corner_hz"]
    assert corner.min == pytest.approx(np.log10(0.5)) and corner.max == pytest.approx(2.0)
    assert not panel.contributions.value and len(panel.figure.axes) == 2  # shares on request
    corner.value = 4.0  # what a browser's slider does
    assert fresh.values["isolator_corner_hz"] == 4.0
    expected = _expected_heights(fresh, fresh.update())
    np.testing.assert_allclose(_bar_heights(panel.figure), expected, rtol=1e-12)
    panel.variant.value = "OL_ISO"
    assert fresh.variant == "OL_ISO"
    np.testing.assert_allclose(
        _bar_heights(panel.figure), _expected_heights(fresh, fresh.update()), rtol=1e-12
    )
    panel.on_field("isolator_damping", 50.0)  # refused: shown, state kept
    assert "refused" in panel.status.value and fresh.values["isolator_damping"] == 0.4
    panel.output.value = "DBSx14"
    assert "DBSx14" in panel.figure.axes[1].get_ylabel()
    panel.variant.value = VARIANT
    panel.on_field("isolator_corner_hz", 0.05)
    panel.on_field("isolator_damping", 0.01)  # destabilises the attitude loop: said in red
    assert "flagged: closed loop of CL_ISO_ACS_SN_OC is UNSTABLE" in panel.status.value
    assert "#b00" in panel.status.value
    assert np.all(np.isnan(_bar_heights(panel.figure)))


def test_without_ipywidgets_the_widget_names_the_extra(fresh, monkeypatch):
    monkeypatch.setitem(sys.modules, "ipywidgets", None)
    monkeypatch.delitem(sys.modules, "tpf_sci.studies.explore_widget", raising=False)
    with pytest.raises(ImportError, match=r"tpf-sci\[explore\]"):
        fresh.widget()
    assert explore_figure(fresh, contributions=False).axes  # the fallback still draws


def _eigen_unstable(explorer):
    """Right-half-plane poles of the variant at the explorer's values from the eigenvalues of
    each assembled loop (`blocks.stability`), the independent count."""
    diagram = select_variant(explorer._full(), explorer.variant)
    count = 0
    for poles, a_norm in StabilityChecker()._component_poles(diagram):
        count += classify_poles(poles, a_norm)[0].size
    return count


def test_an_unstable_loop_is_flagged_not_reported(fresh):
    """A sharp isolator near the ACS bandwidth destabilises the attitude loop: the Nyquist count
    equals the eigenvalues' (0 nominal, 6 there, also with the modal damping or the truss
    changed), the RMS is NaN and the flag names the variant; back to a stable value, it goes."""
    assert fresh.stable and fresh.unstable_poles == 0 == _eigen_unstable(fresh)
    rms = fresh.update(isolator_corner_hz=0.05, isolator_damping=0.01)
    assert fresh.unstable_poles == 6 == _eigen_unstable(fresh) and fresh.stable is False
    assert all(np.isnan(v) for v in rms.values()) and all(
        np.isnan(fresh.margins[o]) for o in OUTPUTS
    )
    assert any("UNSTABLE" in w and VARIANT in w for w in fresh.warnings)
    fig = explore_figure(fresh, "OPD13", contributions=True)  # drawn, with the reason
    assert "unstable" in fig.axes[1].texts[0].get_text()
    for fields in ({"modal_damping": 0.002}, {"truss_modulus_scale": 0.9}):
        fresh.update(**fields)
        assert fresh.unstable_poles == _eigen_unstable(fresh) == 6, fields
    fresh.variant = "CL_ACS_SN_OC"  # no isolator in the loop: stable again
    assert fresh.unstable_poles == 0 == _eigen_unstable(fresh)
    assert not any("UNSTABLE" in w for w in fresh.warnings)
    fresh.variant = VARIANT
    fresh.update(isolator_corner_hz=0.05, isolator_damping=0.4)  # plausible-range flag only
    assert fresh.stable and _eigen_unstable(fresh) == 0 and np.isfinite(fresh.rms["OPD12"])
    assert not any("UNSTABLE" in w for w in fresh.warnings)


def test_node_and_axis_shares_equal_the_engine_split(fresh):
    """The shares of the panel (one output's groups, from the cached core) against the engine's
    split of the variant over the Cmatrix inputs (`input_contributions`, one composition)."""
    for fields, variant in (
        ({"isolator_corner_hz": 3.0, "sensor_noise_scale": 4.0}, VARIANT),
        ({"oc_bandwidth_hz": 30.0}, "CL_ACS_OC"),
    ):
        fresh.variant = variant
        fresh.update(**fields)
        split = input_contributions(select_variant(fresh._full(), variant), "cmatrix", fresh._grid)
        for output in ("OPD13", "DWTy12"):
            for by in ("node", "axis"):
                ours, engine = fresh.contributions(output, by), grouped_shares(split, output, by)
                assert list(ours) == list(engine)[: len(ours)] and set(ours) == set(engine)
                for k, v in engine.items():
                    assert ours[k] == pytest.approx(v, abs=1e-9), (variant, output, by, k)
    with pytest.raises(DesignError, match="by must be"):
        fresh.contributions("OPD13", "column")


def test_the_isolators_quadratic_form_equals_the_direct_solve(fresh):
    """`LoopForm` (eigen-decomposed loop, the isolator sweeps) against `CoreParts.transfer`
    (a 3 x 3 solve per frequency, the first setting on a new structure): the PSD, the return
    difference and the transfer, at a stable and an unstable isolator."""
    full = fresh._full()
    parts = fresh._core_parts(full, True)
    form = LoopForm.of(parts)
    for corner, damping in ((3.0, 0.3), (0.05, 0.01)):
        h = full.block("iso").with_parameters(corner_hz=corner, damping=damping)
        h = h.scalar_response(fresh.f_hz)
        W, F = parts.transfer(h)
        e = form.factors(h)
        np.testing.assert_allclose(form.output_psd(h, e), parts.output_psd(W), rtol=1e-9)
        np.testing.assert_allclose(form.return_difference(h), F, rtol=1e-9)
        np.testing.assert_allclose(form.transfer(h, e), W, rtol=1e-9, atol=1e-12 * np.abs(W).max())


def test_an_unresolved_stability_count_is_flagged(fresh, monkeypatch):
    """When the return difference's phase is not resolved (here: no refinement allowed and a
    tiny step limit) the explorer says the stability is undecided instead of guessing."""
    monkeypatch.setattr(explore_core, "MAX_PHASE_STEP", 1e-6)
    monkeypatch.setattr(explore_core, "REFINE_ROUNDS", 0)
    fresh.update(isolator_corner_hz=4.321)
    assert fresh.unstable_poles is None and fresh.stable is None
    assert any("stability undecided" in w for w in fresh.warnings)
    monkeypatch.undo()
    fresh.update(isolator_corner_hz=4.3)
    assert fresh.stable and not any("undecided" in w for w in fresh.warnings)


def test_solve_3x3_matches_lapack_and_flags_a_singular_matrix():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((50, 3, 3)) + 1j * rng.standard_normal((50, 3, 3))
    A[0] = np.eye(3) + 1e-3 * A[0]  # the loop's usual shape: near the identity
    A[1, 2] = A[1, 0] + A[1, 1]  # singular
    B = rng.standard_normal((50, 3, 6)) + 1j * rng.standard_normal((50, 3, 6))
    X, det = explore_core.solve_3x3(A, B)
    np.testing.assert_allclose(det, np.linalg.det(A), rtol=1e-12, atol=1e-13)
    assert abs(det[1]) < 1e-14 and not np.all(np.isfinite(X[1]) & (np.abs(X[1]) < 1e12))
    ok = np.arange(50) != 1
    np.testing.assert_allclose(X[ok], np.linalg.solve(A[ok], B[ok]), rtol=1e-10, atol=1e-12)
