"""The ipywidgets panel of `tpf_sci.studies.explore.Explorer` (the optional ``explore`` extra).

One slider per explorer field over its plausible range (log-scaled where the range spans a
decade or more), a variant and an output selector, a line of status (CPU time of the last update,
flags, refusals) and the explorer's figure (`tpf_sci.studies.explore.draw_explorer`), redrawn on
every change. Sliders report on release (``continuous_update=False``). The callbacks are plain
methods (`ExplorerWidget.on_field`, ...), so they can be driven without a browser.
"""

from __future__ import annotations

import html
import math
import time

try:
    import ipywidgets as widgets
except ImportError as exc:  # pragma: no cover - exercised by hiding the module in the tests
    raise ImportError(
        "Explorer.widget needs ipywidgets: pip install 'tpf-sci[explore]' (make run's "
        "environment has it); without it, Explorer.figure(**fields) draws the same panels"
    ) from exc
from typing import TYPE_CHECKING

from IPython.display import display

from blocks.errors import PerformanceError
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import MODEL_NAMES, OUTPUTS

if TYPE_CHECKING:  # annotations only: `Explorer.widget` imports this module
    from tpf_sci.studies.explore import ExploreField, Explorer

__all__ = ["ExplorerWidget"]

#: Steps across a slider's range.
STEPS = 200


def _slider(field: ExploreField, value: float) -> widgets.Widget:
    lo, hi = field.plausible
    common = {
        "description": field.label,
        "continuous_update": False,
        "readout_format": ".4g",
        "style": {"description_width": "12em"},
        "layout": widgets.Layout(width="32em"),
    }
    if field.log and lo > 0:
        a, b = math.log10(lo), math.log10(hi)
        return widgets.FloatLogSlider(
            value=value, base=10.0, min=a, max=b, step=(b - a) / STEPS, **common
        )
    return widgets.FloatSlider(value=value, min=lo, max=hi, step=(hi - lo) / STEPS, **common)


class ExplorerWidget(widgets.VBox):
    """Sliders, selectors and the live figure of an `Explorer`.

    Attributes
    ----------
    explorer : Explorer
    sliders : dict of field name to slider
    variant, output : Dropdown
    contributions : Checkbox
        Draw the node and axis shares: off by default (one modal product per output shown,
        then a few small products per change: about 0.1 s on the nominal model).
    status : HTML (last update's CPU time, flags or the refusal)
    figure : matplotlib Figure last drawn
    """

    def __init__(self, explorer: Explorer, output: str = "OPD13") -> None:
        self.explorer = explorer
        self.sliders = {n: _slider(f, explorer.values[n]) for n, f in explorer.fields.items()}
        self.variant = widgets.Dropdown(
            options=MODEL_NAMES, value=explorer.variant, description="variant"
        )
        self.output = widgets.Dropdown(options=OUTPUTS, value=output, description="output")
        self.contributions = widgets.Checkbox(value=False, description="node/axis shares")
        self.status = widgets.HTML()
        self.plot = widgets.Output()
        self.figure = None
        for name, slider in self.sliders.items():
            slider.observe(lambda change, name=name: self.on_field(name, change["new"]), "value")
        self.variant.observe(lambda change: self.on_variant(change["new"]), "value")
        self.output.observe(lambda _change: self.redraw(), "value")
        self.contributions.observe(lambda _change: self.redraw(), "value")
        controls = widgets.HBox([self.variant, self.output, self.contributions])
        columns = widgets.Layout(grid_template_columns="repeat(2, 34em)")
        sliders = widgets.GridBox(list(self.sliders.values()), layout=columns)
        super().__init__([controls, sliders, self.status, self.plot])
        self.redraw()

    def on_field(self, name: str, value: float) -> None:
        """A slider moved: `Explorer.update` and redraw. A refusal (a value outside its range)
        or a design the engine cannot analyse (e.g. a modal damping whose converged grid
        exceeds the engine's size limit) is shown, not raised; the explorer keeps its state."""
        start = time.process_time()
        try:
            self.explorer.update(**{name: value})
        except (DesignError, PerformanceError) as exc:
            self._say(f"refused: {exc}", error=True)
            return
        self.redraw(time.process_time() - start)

    def on_variant(self, name: str) -> None:
        """The variant selector changed."""
        start = time.process_time()
        self.explorer.variant = name
        self.redraw(time.process_time() - start)

    def redraw(self, cpu_s: float | None = None) -> None:
        """Draw the explorer's figure for the current values into the output area."""
        self.figure = self.explorer.figure(self.output.value, self.contributions.value)
        with self.plot:
            self.plot.clear_output(wait=True)
            display(self.figure)
        timing = "" if cpu_s is None else f"update {cpu_s:.3f} s CPU. "
        flags = "; ".join(self.explorer.warnings)
        self._say(
            timing + (f"flagged: {flags}" if flags else "within the plausible ranges"),
            error=bool(flags),
        )

    def _say(self, text: str, error: bool = False) -> None:
        color = "#b00" if error else "#333"
        self.status.value = f'<span style="color:{color}">{html.escape(text)}</span>'
