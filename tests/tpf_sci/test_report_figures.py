"""What a newcomer reads: the gap to the thesis explained under Table 7.4, signed shares
explained, thesis bars beside ours, a readable mode shape, Fig. 7-4 limited to the band.

Runs on the small spacecraft of the trade tests (`tpf_sci.model.presets.small_model`).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.collections import LineCollection

from tpf_sci.analysis.figures import fig_cumulative_acs, fig_table_bars
from tpf_sci.analysis.report import GAP_CAUSES, table_text
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import run_simulation
from tpf_sci.structure.plots import VIEWS, plot_mode_views
from tpf_sci.thesis import TABLE_7_4, TABLE_7_4_OUTPUTS
from tpf_sci.vocabulary import report_scale

VARIANTS = ["OL", "CL_ACS", "CL_ISO_ACS_SN_OC"]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    design, constants = small_model()
    return run_simulation(
        design, constants, variants=VARIANTS, cache_dir=tmp_path_factory.mktemp("fe")
    )


def test_table_explains_the_gap_with_this_runs_ratios(result):
    text = table_text(result)
    assert max(len(x) for x in text.split("Why ours differs")[1].splitlines()) <= 100
    text = " ".join(text.split())  # unwrapped
    line = text.split("Why ours differs")[1]
    for k, output in enumerate(TABLE_7_4_OUTPUTS):
        ratios = [result.rms(v, output) * report_scale(output) / TABLE_7_4[v][k] for v in VARIANTS]
        lo, hi = re.search(rf"{output} ([\d.e+-]+)-([\d.e+-]+)x", line).groups()
        assert float(lo) == pytest.approx(min(ratios), rel=0.05)
        assert float(hi) == pytest.approx(max(ratios), rel=0.05)
    assert "f_max_hz = 20" in text  # the small model's band: not a comparison
    assert all(cause in text for cause in GAP_CAUSES)
    assert "75 %" in text and "40 %" in text  # the causes' measured sizes


def test_bar_chart_has_thesis_bars_beside_ours(result):
    fig = fig_table_bars(result)
    for k, (ax, output) in enumerate(zip(fig.axes, TABLE_7_4_OUTPUTS, strict=True)):
        ours, theirs = ax.containers[0], ax.containers[1]
        assert [p.get_height() for p in theirs] == pytest.approx(
            [TABLE_7_4[v][k] for v in VARIANTS]
        )
        expected = [result.rms(v, output) * report_scale(output) for v in VARIANTS]
        assert [p.get_height() for p in ours] == pytest.approx(expected)
        assert "thesis" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_fig7_4_axis_stops_at_the_band(result):
    fig = fig_cumulative_acs(result)
    assert fig.axes[1].get_xlim()[1] == pytest.approx(result.model.constants.f_max_hz)


def test_mode_shape_views_show_the_deformation(result):
    spacecraft = result.model.spacecraft
    fig = plot_mode_views(spacecraft, result.model.solution.modes, 6)
    assert [ax.get_title() for ax in fig.axes] == [v[0] for v in VIEWS]
    side = fig.axes[0]
    lines = [c for c in side.collections if isinstance(c, LineCollection)]
    grey, orange = (np.concatenate(c.get_segments()) for c in lines)
    # the deformed truss departs from the undeformed one by a visible part of the plot height
    height = np.ptp(side.get_ylim())
    assert np.max(np.abs(orange[:, 1] - grey[:, 1])) > 0.05 * height
    assert fig.get_suptitle().startswith("Mode 7: ")
