"""Frequency grids for RMS integration, chosen from the model's modes and the input spectra.

The trapezoid error of a lightly damped mode is about ``2 exp(-2 pi zeta f_n / h)`` for local
spacing ``h`` (DESIGN.md), so the grid is logarithmic with relative spacing
``df / f = 2 zeta_min / points_per_bandwidth`` (default 4 points per half-power bandwidth
``2 zeta f_n``, i.e. ``df / f = zeta_min / 2``), over the band where the inputs have power and the
dynamics live. Every breakpoint of an input spectrum (a discontinuity or kink) is put on the grid
as a pair of points ``f_b (1 -/+ BREAKPOINT_GAP)`` so a jump is resolved over a negligible
interval. `FrequencyGrid.half` gives the every-other-point subgrid (keeping the ends and the
breakpoint pairs) used for the error estimate of each RMS.

The default grid is *graded*: a subset of that regular grid which keeps the regular density
across every lightly damped pole's half-power band and next to every breakpoint, and thins it
(in power-of-two strides, up to `MAX_STRIDE`) where the integrand is smooth on the scale of the
distance to the nearest feature: the decades below the first mode and above the last, and the
wide gaps between low modes. On the TPF model it keeps a third of the points and moves no
Table 7.4 number by more than 6e-7 (``benchmarks/bench_table.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks.block import Block
from blocks.diagram import Diagram
from blocks.errors import PerformanceError
from blocks.frequency import check_grid, is_modal
from blocks.spectra import Spectrum

__all__ = [
    "FrequencyGrid",
    "GridPlan",
    "GridSizeError",
    "frequency_grid",
    "grid_limits",
    "grid_plan",
    "model_poles",
]

BREAKPOINT_GAP = 1e-9
"""Relative half-width of the point pair that brackets each spectrum breakpoint."""

DEFAULT_ZETA = 0.02
"""Damping ratio assumed for spacing when the model exposes no poles (a 1 % log spacing)."""

ZETA_FLOOR = 1e-6
"""Smallest damping ratio used for spacing (undamped poles would ask for an infinite grid)."""

GRADING = 0.02
"""Default growth of the relative spacing with the log-distance from the nearest pole or
breakpoint (`frequency_grid`); chosen by measurement on the TPF model (see the benchmark
``bench_table.py``)."""

MAX_STRIDE = 16
"""Coarsest spacing of a graded grid, in multiples of the regular spacing."""

NEAREST_LEVELS = 8
"""Up to this many distinct floors (damping ratios of the sharp poles, and the breakpoints'),
the grading's demand is read from the nearest feature of each floor (`_nearest_demand`);
beyond, from every feature within reach (`_windowed_demand`)."""


class GridSizeError(PerformanceError):
    """A grid larger than ``max_points``, refused before any array is allocated.

    Attributes
    ----------
    points : float
        Points the regular grid would need (inf if its spacing underflows).
    f_min_hz, f_max_hz : float
        Its limits, Hz.
    zeta_min : float
        Damping ratio that set its spacing.
    max_points : int
        The limit.
    """

    def __init__(
        self, points: float, f_min_hz: float, f_max_hz: float, zeta_min: float, max_points: int
    ) -> None:
        super().__init__(
            f"grid from {f_min_hz:.3g} to {f_max_hz:.3g} Hz at zeta_min = {zeta_min:.3g} needs "
            f"{points:.4g} points (> max_points={max_points}); raise zeta_min or narrow f_min/f_max"
        )
        self.points, self.f_min_hz, self.f_max_hz = points, f_min_hz, f_max_hz
        self.zeta_min, self.max_points = zeta_min, max_points


@dataclass(frozen=True)
class FrequencyGrid:
    """An analysis grid.

    Attributes
    ----------
    f_hz : (nf,) increasing frequencies, Hz
    keep : (nf,) bool, points the half grid must keep (ends, breakpoint pairs)
    zeta_min : damping ratio that set the spacing
    relative_spacing : ``df / f`` of the regular points
    grading : growth of the spacing away from poles and breakpoints, None for a regular grid
    """

    f_hz: np.ndarray
    keep: np.ndarray
    zeta_min: float = DEFAULT_ZETA
    relative_spacing: float = DEFAULT_ZETA / 2
    grading: float | None = None

    @classmethod
    def from_array(cls, f_hz: np.ndarray, breakpoints: Iterable[float] = ()) -> FrequencyGrid:
        """Wrap a user grid; the half grid keeps its ends and points at/next to breakpoints."""
        f = check_grid(f_hz)
        keep = np.zeros(f.size, bool)
        keep[[0, -1]] = True
        for b in breakpoints:
            near = np.abs(f / b - 1) <= 2 * BREAKPOINT_GAP
            keep |= near
        return cls(f, keep, float("nan"), float("nan"))

    def half(self) -> np.ndarray:
        """Indices of the every-other-point subgrid (plus kept points), increasing."""
        idx = np.zeros(self.f_hz.size, bool)
        idx[::2] = True
        return np.flatnonzero(idx | self.keep)

    def __len__(self) -> int:
        return self.f_hz.size


def model_poles(diagram: Diagram | Sequence[Diagram]) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (Hz, > 0) and damping ratios of the blocks' own poles.

    Modal blocks give ``natural_frequencies_hz`` / ``damping_ratios``; other blocks with a
    realization give the eigenvalues of their A matrix. Closed-loop poles are not computed
    (the error estimate of each RMS checks the result). A block shared by several diagrams
    counts once. A source's shaping filter counts only when the source's ``spectrum`` is the
    filter's PSD (``spectrum is shaping_spectrum``, `blocks.shaping.with_shaping_spectra`): the
    engine integrates ``spectrum``, so otherwise the filter's poles are no feature of the
    integrand and would only change the grid.
    """
    fn, zeta = [], []
    for block in _distinct_blocks(_as_list(diagram)):
        f_b, z_b = _block_poles(block)
        keep = f_b > 0
        fn.append(f_b[keep])
        zeta.append(z_b[keep])
    return np.concatenate(fn) if fn else np.zeros(0), np.concatenate(zeta) if zeta else np.zeros(0)


def _block_poles(block: Block) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(block, "natural_frequencies_hz") and hasattr(block, "damping_ratios"):
        return (
            np.asarray(block.natural_frequencies_hz, float),
            np.asarray(block.damping_ratios, float),
        )
    if is_modal(block) or not block.has_statespace or _exact_source(block):
        return np.zeros(0), np.zeros(0)
    A = block.realization()[0]
    if A.size == 0:
        return np.zeros(0), np.zeros(0)
    p = np.linalg.eigvals(A)
    mag = np.abs(p)
    ok = mag > 0
    return mag[ok] / (2 * np.pi), -p.real[ok] / mag[ok]


def _exact_source(block: Block) -> bool:
    """A source whose integrated spectrum is not its shaping filter's PSD."""
    return block.is_source and block.spectrum is not getattr(block, "shaping_spectrum", None)


def _as_list(diagram: Diagram | Sequence[Diagram] | None) -> list[Diagram]:
    if diagram is None:
        return []
    return [diagram] if isinstance(diagram, Diagram) else list(diagram)


def _distinct_blocks(diagrams: list[Diagram]) -> list[Block]:
    seen: dict[int, Block] = {}
    for d in diagrams:
        for b in d.blocks:
            seen.setdefault(id(b), b)
    return list(seen.values())


def _spectra(diagrams: list[Diagram], extra: Mapping[str, Spectrum] | None) -> list[Spectrum]:
    found = [s.spectrum for s in _distinct_blocks(diagrams) if s.is_source]
    return found + list((extra or {}).values())


def frequency_grid(
    diagram: Diagram | Sequence[Diagram] | None = None,
    *,
    input_spectra: Mapping[str, Spectrum] | None = None,
    f_min: float | None = None,
    f_max: float | None = None,
    zeta_min: float | None = None,
    points_per_bandwidth: float = 4.0,
    decades_below: float = 2.0,
    decades_above: float = 1.0,
    breakpoints: Iterable[float] = (),
    max_points: int = 2_000_000,
    grading: float | None = GRADING,
) -> FrequencyGrid:
    """A log grid fine enough for the model's lightest damping, over the band with power.

    Parameters
    ----------
    diagram : Diagram or sequence of Diagram, optional
        Source spectra (bands, breakpoints) and block poles are read from it (from all of
        them: one grid for several variants).
    input_spectra : mapping of str to Spectrum, optional
        Spectra assigned to exported inputs for the analysis (bands and breakpoints used).
    f_min, f_max : float, optional
        Grid limits, Hz. Defaults: the band where the inputs have power, clipped to
        ``[f_lowest_pole / 10**decades_below, f_highest_pole * 10**decades_above]``.
    zeta_min : float, optional
        Damping ratio setting the spacing; default the smallest damping ratio of the blocks'
        poles (`model_poles`), or `DEFAULT_ZETA` if none.
    points_per_bandwidth : float
        Points per half-power bandwidth ``2 zeta_min f``; the relative spacing is
        ``2 zeta_min / points_per_bandwidth`` (default 4, i.e. ``df/f = zeta_min/2``).
    decades_below, decades_above : float
        Default extent beyond the lowest and highest pole, decades (defaults 2 and 1).
    breakpoints : iterable of float
        Extra frequencies (Hz) to put on the grid, in addition to the spectra's breakpoints.
    max_points : int
        Refuse grids larger than this.
    grading : float or None
        Thin the regular grid away from the features that need its density (default
        `GRADING`; None keeps every point). Near a pole of damping ``zeta`` the spacing stays
        ``df/f = 2 zeta / points_per_bandwidth``; at a log-distance ``d`` from every pole and
        breakpoint it may grow to ``grading * d`` (in power-of-two steps, up to `MAX_STRIDE`
        times the regular spacing), so a lightly damped mode keeps the regular density across
        its half-power band and its tails, where the integrand varies on the scale of ``d``,
        are sampled ``1 / grading`` times per ``d``. Points are a subset of the regular grid.

    Raises
    ------
    GridSizeError
        A grid above ``max_points`` (before allocating it).
    PerformanceError
        Bad limits, no way to choose a band.
    """
    return grid_plan(
        diagram,
        input_spectra=input_spectra,
        f_min=f_min,
        f_max=f_max,
        zeta_min=zeta_min,
        points_per_bandwidth=points_per_bandwidth,
        decades_below=decades_below,
        decades_above=decades_above,
        breakpoints=breakpoints,
        max_points=max_points,
        grading=grading,
    ).build()


@dataclass(frozen=True)
class GridPlan:
    """Everything a `frequency_grid` depends on, before the grid is built.

    Two equal plans (`same_as`) build identical grids, so a caller that changes a model can
    tell whether its grid changed without building it (the grading is the costly part).

    Attributes
    ----------
    lo, hi : grid limits, Hz
    n : points of the regular log grid
    zeta_min, relative_spacing : as in `FrequencyGrid`
    breakpoints : spectrum breakpoints inside ``(lo, hi)``, Hz
    floors, centres : the relative spacing each sharp feature (pole or breakpoint) asks for at
        its centre, and the centre's ``ln f``; only features that can ask for less than the
        coarsest stride (None without grading)
    grading : as in `frequency_grid`
    """

    lo: float
    hi: float
    n: int
    zeta_min: float
    relative_spacing: float
    breakpoints: tuple[float, ...]
    floors: np.ndarray | None
    centres: np.ndarray | None
    grading: float | None

    def same_as(self, other: GridPlan) -> bool:
        """Whether ``other`` builds the same grid."""
        scalars = (
            self.lo,
            self.hi,
            self.n,
            self.zeta_min,
            self.relative_spacing,
            self.breakpoints,
            self.grading,
        )
        theirs = (
            other.lo,
            other.hi,
            other.n,
            other.zeta_min,
            other.relative_spacing,
            other.breakpoints,
            other.grading,
        )
        if scalars != theirs or (self.floors is None) != (other.floors is None):
            return False
        return self.floors is None or (
            np.array_equal(self.floors, other.floors)
            and np.array_equal(self.centres, other.centres)
        )

    def build(self) -> FrequencyGrid:
        """The grid (`frequency_grid`)."""
        regular = np.geomspace(self.lo, self.hi, self.n)
        bps = list(self.breakpoints)
        if self.grading is not None:
            regular = regular[
                _graded(regular, self.relative_spacing, self.floors, self.centres, self.grading)
            ]
        pairs = np.array([b * (1 + s * BREAKPOINT_GAP) for b in bps for s in (-1, 1)])
        if pairs.size:
            near = np.min(np.abs(regular[:, None] / np.array(bps)[None] - 1), axis=1)
            regular = regular[near > 4 * BREAKPOINT_GAP]
        f = np.concatenate([regular, pairs])
        order = np.argsort(f)
        f = f[order]
        keep = np.concatenate([np.zeros(regular.size, bool), np.ones(pairs.size, bool)])[order]
        keep[[0, -1]] = True
        return FrequencyGrid(
            f, keep, float(self.zeta_min), float(self.relative_spacing), self.grading
        )


def grid_plan(
    diagram: Diagram | Sequence[Diagram] | None = None,
    *,
    input_spectra: Mapping[str, Spectrum] | None = None,
    f_min: float | None = None,
    f_max: float | None = None,
    zeta_min: float | None = None,
    points_per_bandwidth: float = 4.0,
    decades_below: float = 2.0,
    decades_above: float = 1.0,
    breakpoints: Iterable[float] = (),
    max_points: int = 2_000_000,
    grading: float | None = GRADING,
) -> GridPlan:
    """The `GridPlan` of `frequency_grid` with the same arguments (no grid built yet)."""
    diagrams = _as_list(diagram)
    spectra = _spectra(diagrams, input_spectra)
    fn, zeta = model_poles(diagrams)
    lo, hi = _limits(spectra, fn, f_min, f_max, decades_below, decades_above)
    if zeta_min is None:
        zeta_min = max(float(np.min(zeta)), ZETA_FLOOR) if zeta.size else DEFAULT_ZETA
    if not (zeta_min > 0 and points_per_bandwidth > 0):
        raise PerformanceError(
            f"zeta_min ({zeta_min}) and points_per_bandwidth ({points_per_bandwidth}) must be > 0"
        )
    r = 2 * zeta_min / points_per_bandwidth
    n = float(np.ceil(np.log(hi / lo) / np.log1p(r))) + 1  # a float: inf when r underflows
    if not n <= max_points:
        raise GridSizeError(n, lo, hi, float(zeta_min), max_points)
    n = int(n)
    bps = sorted({float(b) for s in spectra for b in s.breakpoints} | set(map(float, breakpoints)))
    bps = [b for b in bps if lo < b < hi]
    floors = centres = None
    if grading is not None:
        floors, centres = _sharp_features(r, fn, zeta, bps, points_per_bandwidth)
    return GridPlan(
        float(lo), float(hi), n, float(zeta_min), float(r), tuple(bps), floors, centres, grading
    )


def _sharp_features(r, fn, zeta, breakpoints, points_per_bandwidth):
    """Floors and centres (``ln f``) of the features that can ask for less than the coarsest
    stride, sorted (see `_graded`)."""
    floor = np.concatenate([2 * zeta / points_per_bandwidth, np.full(len(breakpoints), r)])
    centre = np.log(np.concatenate([fn, np.asarray(breakpoints, float)]))
    sharp = floor < MAX_STRIDE * r
    order = np.lexsort((floor[sharp], centre[sharp]))
    return floor[sharp][order], centre[sharp][order]


def grid_limits(
    diagram: Diagram | Sequence[Diagram] | None = None,
    *,
    input_spectra: Mapping[str, Spectrum] | None = None,
    decades_below: float = 2.0,
    decades_above: float = 1.0,
) -> tuple[float, float]:
    """The default limits of `frequency_grid` (Hz): the band where the inputs have power,
    clipped to ``[f_lowest_pole / 10**decades_below, f_highest_pole * 10**decades_above]``."""
    diagrams = _as_list(diagram)
    fn, _ = model_poles(diagrams)
    return _limits(_spectra(diagrams, input_spectra), fn, None, None, decades_below, decades_above)


def _graded(
    regular: np.ndarray, r: float, floor: np.ndarray, centre: np.ndarray, grading: float
) -> np.ndarray:
    """Which points of the regular log grid a graded grid keeps (see `frequency_grid`).

    Each pole asks for the relative spacing ``max(2 zeta / points_per_bandwidth, grading *
    |ln(f / f_n)|)`` around it and each breakpoint for ``max(r, grading * |ln(f / f_b)|)``; at
    each point the smallest demand, rounded down to a power-of-two multiple of ``r`` (at most
    `MAX_STRIDE`), is the stride: point ``i`` is kept when ``i`` is a multiple of its stride, so
    the kept points are nested and the regular spacing is kept where any feature asks for it.
    ``centre`` must be increasing (`_sharp_features`): each chunk of points looks only at the
    features within reach.
    """
    u = np.log(regular)
    cap = MAX_STRIDE * r
    levels = np.unique(floor)
    if levels.size <= NEAREST_LEVELS:
        demand = _nearest_demand(u, floor, centre, levels, grading, cap)
    else:
        demand = _windowed_demand(u, floor, centre, grading, cap)
    stride = 2 ** np.floor(np.log2(np.clip(demand / r, 1, MAX_STRIDE))).astype(int)
    keep = np.arange(u.size) % stride == 0
    keep[[0, -1]] = True
    return keep


def _nearest_demand(u, floor, centre, levels, grading, cap) -> np.ndarray:
    """The demand of `_graded` per group of features with the same floor: within a group the
    smallest ``max(floor, grading |u - c|)`` is that of the nearest centre (a searchsorted on
    either side), the same floating-point value as the minimum over the group."""
    demand = np.full(u.size, cap)
    for level in levels:
        c = centre[floor == level]
        k = np.searchsorted(c, u)
        left, right = c[np.clip(k - 1, 0, c.size - 1)], c[np.clip(k, 0, c.size - 1)]
        near = np.minimum(np.abs(u - left), np.abs(u - right))
        np.minimum(demand, np.maximum(level, grading * near), out=demand)
    return demand


def _windowed_demand(u, floor, centre, grading, cap) -> np.ndarray:
    """The demand of `_graded` by chunks of points against the features within reach."""
    reach = cap / grading  # a feature farther than this asks for at least the coarsest stride
    demand = np.full(u.size, cap)
    for start in range(0, u.size, 2048):
        block = u[start : start + 2048, None]
        a, b = np.searchsorted(centre, [block[0, 0] - reach, block[-1, 0] + reach])
        local = np.maximum(floor[None, a:b], grading * np.abs(block - centre[None, a:b]))
        demand[start : start + 2048] = np.min(local, axis=1, initial=cap)
    return demand


def _limits(
    spectra: list[Spectrum],
    fn: np.ndarray,
    f_min: float | None,
    f_max: float | None,
    below: float,
    above: float,
) -> tuple[float, float]:
    p_lo = min((s.band[0] for s in spectra), default=0.0)
    p_hi = max((s.band[1] for s in spectra), default=np.inf)
    d_lo = fn.min() / 10**below if fn.size else 0.0
    d_hi = fn.max() * 10**above if fn.size else np.inf
    lo = f_min if f_min is not None else max(p_lo, d_lo)
    hi = f_max if f_max is not None else min(p_hi, d_hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise PerformanceError(
            f"cannot choose the grid limits (f_min={lo}, f_max={hi} Hz): give finite "
            "0 < f_min < f_max, or a model with poles / spectra with a finite band"
        )
    return float(lo), float(hi)
