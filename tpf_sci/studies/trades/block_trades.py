"""Block-parameter trades of the TPF model: RMS versus isolator corner and optical-control
bandwidth (thesis Figs. 7-5 to 7-8), 2-D isoperformance grids (Figs. 7-9, 7-10) and
gradient-based following of a requirement contour (de Weck's isoperformance).

Trade parameters are named by their `DesignVector` fields. ``oc_bandwidth_hz`` moves the optical
control corner and, when the sensor-noise corner is tied to it (``IntegratedOptions.
sensor_noise_corner_hz is None``, the thesis's choice), the sensor-noise corner too, exactly as a
regenerated model would; its gradient is the sum of both partial derivatives.

`TradeEvaluator` cuts the diagram at the swept blocks (`blocks.sweep.BlockSweep`: any block
trade, added sources and filters included). The isolator corner and the optical-control
bandwidth of the built-in model are cheaper on the explorer's core (`CoreTrades`, equal to
rounding): `isoperformance_grid` uses it where it applies, and `trade_evaluator` picks it for
`follow_contour`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks import FrequencyGrid
from blocks.sweep import BlockSweep
from tpf_sci.design.vector import DesignError
from tpf_sci.studies.trades.core_trades import CoreTrades, core_applies
from tpf_sci.wiring import block_fields

__all__ = [
    "BLOCK_FIELDS",
    "FIELD_BLOCKS",
    "ContourPath",
    "IsoGrid",
    "SweepResult",
    "TradeEvaluator",
    "block_sweep",
    "follow_contour",
    "isoperformance_grid",
    "model_trades",
    "trade_evaluator",
]

#: Design fields available as block-parameter trades, and the block each acts on.
FIELD_BLOCKS = block_fields()
BLOCK_FIELDS = tuple(FIELD_BLOCKS)


def model_trades(model) -> dict[str, str]:
    """Design field -> the block it trades, over every declaration of ``model`` (the built-in
    blocks, `FIELD_BLOCKS`, then its added sources and filters: `TPFModel.specs`)."""
    return block_fields(model.specs)


def _block_params(model, field: str, variant_blocks: Sequence[str]) -> list[str]:
    """``"<block>.<parameter>"`` a field sets in the variant (`tpf_sci.wiring.BlockSpec.trades`;
    a tied block follows while the sensor-noise corner is tied to the optical control)."""
    specs = model.specs
    trades = block_fields(specs)
    if field not in trades:
        raise DesignError(f"{field!r} is not a block-parameter trade; choose from {tuple(trades)}")
    if trades[field] not in variant_blocks:
        raise DesignError(f"field {field!r} needs block {trades[field]!r} in the variant")
    tied = model.options.integrated.sensor_noise_corner_hz is None
    return [
        f"{b.name}.{p}"
        for b in sorted(specs, key=lambda b: b.tied)
        if field in b.trades and b.name in variant_blocks and (tied or not b.tied)
        for p in b.trades[field]
    ]


class TradeEvaluator:
    """RMS and gradient of a variant as a function of design fields, by `BlockSweep`.

    Parameters
    ----------
    model : tpf_sci.model.simulation.TPFModel
    variant : str
        Table 7.3 model name; must contain the blocks of ``fields``.
    fields : sequence of str, from `BLOCK_FIELDS` or the model's `model_trades`
    grid : FrequencyGrid or array, optional (default the model's converged grid)
    """

    def __init__(self, model, variant: str, fields: Sequence[str], grid=None) -> None:
        self.model, self.variant, self.fields = model, variant, tuple(fields)
        diagram = model.variant(variant)
        self._map = {f: _block_params(model, f, diagram.block_names) for f in self.fields}
        params = [p for f in self.fields for p in self._map[f]]
        self.grid = model.grid if grid is None else grid
        self.sweep = BlockSweep(diagram, params, self.grid)
        self.output_names = self.sweep.output_names

    def __call__(self, values: Sequence[float], gradient: bool = True):
        """``(rms (15,), d_rms (15, n_fields) or None)`` at field values (Hz)."""
        vals = {p: float(v) for f, v in zip(self.fields, values, strict=True) for p in self._map[f]}
        point = self.sweep.evaluate(vals, gradient=gradient)
        if not gradient:
            return point.rms, None
        cols = [
            sum(point.d_rms[:, self.sweep.parameters.index(p)] for p in self._map[f])
            for f in self.fields
        ]
        return point.rms, np.column_stack(cols)


def trade_evaluator(model, variant: str, fields: Sequence[str], grid=None):
    """The cheapest evaluator of block trades ``fields``: `CoreTrades` (one structural product,
    then the small isolator, attitude-loop and optical-control pieces per point) where it
    applies (`core_applies`), else `TradeEvaluator`; both called as ``ev(values)``."""
    if core_applies(model, variant, fields):
        return CoreTrades(model, variant, fields, grid)
    return TradeEvaluator(model, variant, fields, grid)


@dataclass(frozen=True)
class SweepResult:
    """A 1-D trade: RMS and d RMS / d value of every output at each value (SI; Hz)."""

    field: str
    variant: str
    values: np.ndarray
    output_names: tuple[str, ...]
    rms: np.ndarray
    d_rms: np.ndarray


def block_sweep(
    model, variant: str, field: str, values: Sequence[float], grid: FrequencyGrid | None = None
) -> SweepResult:
    """RMS of all outputs and their analytic gradient versus one block field."""
    ev = TradeEvaluator(model, variant, [field], grid)
    out = [ev([v]) for v in values]
    rms = np.array([o[0] for o in out])
    d_rms = np.array([o[1][:, 0] for o in out])
    return SweepResult(field, variant, np.asarray(values, float), ev.output_names, rms, d_rms)


@dataclass(frozen=True)
class IsoGrid:
    """RMS over a 2-D grid of isolator corner x optical-control bandwidth.

    ``rms[i, j, k]``: output k at ``corners[i]``, ``bandwidths[j]``; ``d_rms[..., 2]`` the
    derivatives with respect to corner and bandwidth (per Hz).
    """

    variant: str
    corners: np.ndarray
    bandwidths: np.ndarray
    output_names: tuple[str, ...]
    rms: np.ndarray
    d_rms: np.ndarray

    def of(self, output: str) -> np.ndarray:
        """``(n_corners, n_bandwidths)`` RMS of one output."""
        return self.rms[:, :, self.output_names.index(output)]


def isoperformance_grid(
    model,
    variant: str,
    corners: Sequence[float],
    bandwidths: Sequence[float],
    grid=None,
    method: str = "auto",
) -> IsoGrid:
    """The nested-loop grid of thesis 7.2.1 over isolator corner x optical-control bandwidth.

    Parameters
    ----------
    model : tpf_sci.model.simulation.TPFModel
    variant : str
    corners, bandwidths : sequences of float, Hz
    grid : FrequencyGrid or array, optional (default the model's converged grid)
    method : {"auto", "core", "sweep"}
        ``"core"``: `CoreTrades` (one core per corner, one filter per bandwidth, a matrix
        product for the grid); ``"sweep"``: `TradeEvaluator` (one cached cut, one small solve
        per frequency at each point); ``"auto"``: the core where it applies (`core_applies`).
    """
    if method not in ("auto", "core", "sweep"):
        raise DesignError(f"method must be 'auto', 'core' or 'sweep', got {method!r}")
    c, b = np.asarray(corners, float), np.asarray(bandwidths, float)
    use_core = method == "core" or (method == "auto" and core_applies(model, variant, BLOCK_FIELDS))
    if use_core:
        ev = CoreTrades(model, variant, BLOCK_FIELDS, grid)
        rms, d = ev.grid_values(c, b)
        return IsoGrid(variant, c, b, ev.output_names, rms, d)
    ev = TradeEvaluator(model, variant, BLOCK_FIELDS, grid)
    rms = np.zeros((c.size, b.size, len(ev.output_names)))
    d = np.zeros((*rms.shape, 2))
    for i, ci in enumerate(c):
        for j, bj in enumerate(b):
            rms[i, j], d[i, j] = ev([ci, bj])
    return IsoGrid(variant, c, b, ev.output_names, rms, d)


@dataclass(frozen=True)
class ContourPath:
    """Points ``(corner_hz, bandwidth_hz)`` on ``rms(output) = level`` and their residuals."""

    output: str
    level: float
    points: np.ndarray
    residual: np.ndarray


def follow_contour(
    evaluator: TradeEvaluator | CoreTrades,
    output: str,
    level: float,
    start: Sequence[float],
    bounds: Sequence[tuple[float, float]],
    step: float = 0.05,
    max_points: int = 200,
    tol: float = 1e-6,
) -> ContourPath:
    """Follow ``rms(output) = level`` in (corner, bandwidth) from near ``start`` (isoperformance).

    In log coordinates ``u = log(p)``: a Newton corrector along the gradient brings each point
    onto the contour (``|rms/level - 1| < tol``); the predictor steps ``step`` along the tangent
    (the null space of the gradient), keeping the direction of travel; it stops at ``bounds``.
    """
    k = evaluator.output_names.index(output)
    lo = np.log([b[0] for b in bounds])
    hi = np.log([b[1] for b in bounds])

    def value_grad(u):
        rms, d = evaluator(np.exp(u))
        return rms[k] / level - 1.0, d[k] * np.exp(u) / level

    def correct(u):
        for _ in range(30):
            r, g = value_grad(u)
            if abs(r) < tol:
                return u, r, g
            u = u - r * g / (g @ g)
        raise DesignError(f"isoperformance corrector did not converge on {output} = {level:g}")

    u, r, g = correct(np.log(np.asarray(start, float)))
    points, residuals = [np.exp(u)], [r]
    direction = None
    for _ in range(max_points - 1):
        t = np.array([-g[1], g[0]]) / np.hypot(*g)
        if direction is not None and t @ direction < 0:
            t = -t
        direction = t
        trial = u + step * t
        if np.any(trial < lo) or np.any(trial > hi):
            break
        u, r, g = correct(trial)
        points.append(np.exp(u))
        residuals.append(r)
    return ContourPath(output, level, np.array(points), np.array(residuals))
