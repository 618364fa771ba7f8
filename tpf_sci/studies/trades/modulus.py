"""The chapter-8 truss-modulus study (thesis Figs. 8-1, 8-2) on the reduced basis.

OPD of the open-loop model (``OL``: RWA -> plant -> Cmatrix) versus a scale factor on the truss
modulus, with the RWA disturbance or unit white noise (1 per Hz on each of the six RWA loads, up
to ``f_max_hz``). Each point solves the reduced eigenproblem and swaps the plant
(`TPFModel.with_structure`). Its RMS is exact, with no grid: OL is an open-loop modal chain and
both spectra are sums of power-law bands (white; ``K f^4`` on each wheel harmonic's band), so
`blocks.closed_form.closed_form_analysis` integrates every mode pair in closed form over the
band. Given a grid, the engine (`blocks.performance.analyze`) also gives the output PSDs on it:
integrating them on the fine grid, on its every-other-point half grid and on a deliberately
coarse subgrid measures each grid's error against the exact value at every point.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks import FrequencyGrid, WhiteSpectrum
from blocks.closed_form import closed_form_analysis
from blocks.performance import analyze, trapezoid_weights
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import with_disturbance_input
from tpf_sci.studies.trades.fe import ReanalysisBasis, reduced_modes, required_margin

__all__ = [
    "DEFAULT_F_MIN_HZ",
    "EdgeCrossing",
    "ModulusStudy",
    "check_modulus_basis",
    "edge_crossings",
    "modulus_study",
    "swing_summary",
]

DEFAULT_F_MIN_HZ = 0.05
"""Lower end of the study band without a grid, Hz (the study grids' lower end). The band must
start above 0: the white-noise variance of the rigid-body modes, which OPD sees, grows as
``f_min^-3``."""

DISTURBANCES = ("rwa", "white")


@dataclass(frozen=True)
class ModulusStudy:
    """RMS of the OPD outputs versus truss-modulus scale, exact and on three nested grids (SI, m).

    Attributes
    ----------
    scales : (n_scales,) truss-modulus scale factors
    outputs : the OPD outputs
    rms : ``rms[disturbance][key]`` is ``(n_scales, n_outputs)``, m, for disturbance in
        ``("rwa", "white")`` and key ``"exact"`` (closed form) and, with a grid, ``"fine"``,
        ``"half"``, ``"coarse"``
    grid_sizes : points of each grid (empty without a grid)
    first_hz : (n_scales,) first flexible mode, Hz
    mode_hz : (n_scales, n_max) flexible-mode frequencies below f_max, Hz (NaN-padded: fewer
        modes are below f_max at higher scales)
    mode_share : (n_scales, n_max, n_outputs) each flexible mode's exact share of the output's
        RWA variance (DOCS contribution over the variance; NaN-padded)
    rigid_share : (n_scales, n_outputs) the rigid-body modes' share (with ``mode_share``, sums
        to 1 at each scale)
    band_hz : ``(f_lo, f_hi)`` of the exact integrals, Hz
    """

    scales: np.ndarray
    outputs: tuple[str, ...]
    rms: dict
    grid_sizes: dict
    first_hz: np.ndarray
    mode_hz: np.ndarray
    mode_share: np.ndarray
    rigid_share: np.ndarray | None = None
    band_hz: tuple[float, float] | None = None


def modulus_study(
    model,
    basis: ReanalysisBasis,
    scales: Sequence[float],
    grid: FrequencyGrid | None = None,
    coarse_stride: int = 16,
    outputs: Sequence[str] = ("OPD12", "OPD13", "OPD14"),
    band: tuple[float, float] | None = None,
) -> ModulusStudy:
    """OPD versus truss-modulus scale factor (``model`` a `tpf_sci.model.simulation.TPFModel`).

    Parameters
    ----------
    basis : `reanalysis_basis` of ``("truss_modulus",)``, complete to at least
        ``f_max / sqrt(min(scales))`` (`required_margin`)
    scales : truss-modulus scale factors (1 = nominal)
    grid : the fine frequency grid, Hz; None: the exact RMS alone
    coarse_stride : the coarse subgrid takes every ``coarse_stride``-th fine point (and the
        breakpoints)
    outputs : OPD outputs evaluated
    band : band of the exact RMS, Hz; default the grid's ends, or ``(DEFAULT_F_MIN_HZ, f_max)``

    Raises
    ------
    DesignError
        The basis is not of the truss modulus alone, or does not reach far enough above f_max
        for the smallest scale.
    """
    check_modulus_basis(basis, model.constants.f_max_hz, min(scales))
    subgrids = {} if grid is None else _subgrids(grid, coarse_stride)
    if band is None:
        f_max = model.constants.f_max_hz
        band = (DEFAULT_F_MIN_HZ, f_max) if grid is None else (grid.f_hz[0], grid.f_hz[-1])
    band = (float(band[0]), float(band[1]))
    keys = ("exact",) if grid is None else ("exact", "fine", "half", "coarse")
    res = {d: {k: np.zeros((len(scales), len(outputs))) for k in keys} for d in DISTURBANCES}
    first, rigid = np.zeros(len(scales)), np.zeros((len(scales), len(outputs)))
    mode_hz, mode_share = [], []
    white = WhiteSpectrum(1.0, 6, band=(0.0, model.constants.f_max_hz))
    inertia = np.diag(model.solution.inertia)  # OL has no ACS: the inertia plays no part
    for n, s in enumerate(scales):
        modes = reduced_modes(model, basis, [s - 1.0])
        first[n] = modes.frequencies_hz[modes.n_rigid]
        mode_hz.append(modes.frequencies_hz[modes.n_rigid :])
        ol = model.with_structure(modes, inertia).variant("OL")
        driven = with_disturbance_input(ol)
        white_in = {_exported(driven): white}
        rwa = closed_form_analysis(ol, band, outputs=outputs, modes=True)
        res["rwa"]["exact"][n] = rwa.rms
        res["white"]["exact"][n] = closed_form_analysis(driven, band, white_in, outputs).rms
        shares = rwa.mode_variance / rwa.variance[:, None]
        mode_share.append(shares[:, modes.n_rigid :].T)
        rigid[n] = shares[:, : modes.n_rigid].sum(axis=1)
        if grid is not None:
            psd = {
                "rwa": analyze(ol, grid, outputs=outputs, check_stability=False).auto_psd,
                "white": analyze(driven, grid, white_in, outputs, check_stability=False).auto_psd,
            }
            for dist, (key, (idx, w)) in itertools.product(DISTURBANCES, subgrids.items()):
                res[dist][key][n] = np.sqrt(w @ psd[dist][idx])
    sizes = {k: int(i.size) for k, (i, _) in subgrids.items()}
    return ModulusStudy(
        np.asarray(scales, float),
        tuple(outputs),
        res,
        sizes,
        first,
        _padded(mode_hz),
        _padded(mode_share),
        rigid,
        band,
    )


def _subgrids(grid: FrequencyGrid, coarse_stride: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Indices into the fine grid and trapezoid weights of the fine, half and coarse grids."""
    f = grid.f_hz
    coarse = np.unique(
        np.concatenate([np.arange(0, f.size, coarse_stride), np.flatnonzero(grid.keep)])
    )
    idx = {"fine": np.arange(f.size), "half": grid.half(), "coarse": coarse}
    return {k: (i, trapezoid_weights(f[i])) for k, i in idx.items()}


def _exported(diagram) -> str:
    """``"block.port"`` of the diagram's one exported input."""
    (export,) = diagram.exported_inputs
    return f"{export.block}.{export.port}"


def _padded(rows: list[np.ndarray]) -> np.ndarray:
    out = np.full((len(rows), max(r.shape[0] for r in rows), *rows[0].shape[1:]), np.nan)
    for i, r in enumerate(rows):
        out[i, : r.shape[0]] = r
    return out


@dataclass(frozen=True)
class EdgeCrossing:
    """A mode crossing a disturbance band edge between two neighbouring scales.

    Attributes
    ----------
    scale : the first scale after the crossing
    mode_hz : the mode's frequency before the crossing, Hz (``inf`` after: it left the modal
        model at f_max)
    edge_hz : the edge crossed, Hz
    share : the mode's share of the output's variance before the crossing
    rms_change : relative change of the RMS from ``window`` steps before to ``window`` after
    """

    scale: float
    mode_hz: float
    edge_hz: float
    share: float
    rms_change: float


def edge_crossings(
    study: ModulusStudy,
    edges: Sequence[float],
    output: int = 1,
    disturbance: str = "rwa",
    min_share: float = 0.01,
    window: int = 10,
    key: str | None = None,
) -> tuple[EdgeCrossing, ...]:
    """Modes carrying at least ``min_share`` of the output's variance that cross one of
    ``edges`` (Hz; the wheel-harmonic band edges, `models.disturbances.band_edges`, and f_max)
    as the scale grows, with the RMS change around each crossing on the ``key`` curve of
    ``study.rms`` (default ``"exact"``, else ``"fine"``).

    A lightly damped mode crossing an edge of the disturbance spectrum changes the RMS over
    about its half-power bandwidth, ``2 zeta`` in relative frequency (``4 zeta`` in a stiffness
    scale): a physical step in RMS versus modulus, unlike the grid artifacts.
    """
    curves = study.rms[disturbance]
    y = curves[key or ("exact" if "exact" in curves else "fine")][:, output]
    edges = np.sort(np.asarray(edges, float))
    # a padded (NaN) entry is a mode above f_max: leaving the band crosses the last edge
    hz, share = np.nan_to_num(study.mode_hz, nan=np.inf), study.mode_share[:, :, output]
    lo, hi = np.minimum(hz[:-1], hz[1:]), np.maximum(hz[:-1], hz[1:])
    crossed = np.searchsorted(edges, hi) > np.searchsorted(edges, lo)
    out = []
    for i, k in zip(*np.nonzero(crossed & (np.nan_to_num(share[:-1]) >= min_share)), strict=True):
        edge = edges[np.searchsorted(edges, lo[i, k])]
        before, after = y[max(i - window + 1, 0)], y[min(i + window, y.size - 1)]
        out.append(
            EdgeCrossing(
                float(study.scales[i + 1]),
                float(hz[i, k]),
                float(edge),
                float(share[i, k]),
                float(after / before - 1),
            )
        )
    return tuple(sorted(out, key=lambda c: c.scale))


def check_modulus_basis(basis: ReanalysisBasis, f_max_hz: float, min_scale: float) -> None:
    """Refuse a basis that is not a truss-modulus basis or stops too low for ``min_scale``
    (`required_margin`); ``basis`` needs ``fields`` and ``complete_to_hz`` (Hz)."""
    if basis.fields != ("truss_modulus",):
        raise DesignError(f"the modulus study needs a truss_modulus basis, got {basis.fields}")
    needed = required_margin(min_scale)
    if basis.complete_to_hz < (1.0 + needed) * f_max_hz * (1 - 1e-12):
        raise DesignError(
            f"basis complete to {basis.complete_to_hz:.1f} Hz, but at truss-modulus scale "
            f"{min_scale} modes from up to {(1 + needed) * f_max_hz:.1f} Hz enter the band: build "
            f"it with reanalysis_basis(..., margin>={needed:.3f})"
        )


def swing_summary(study: ModulusStudy, output: int = 1, degree: int = 3) -> dict:
    """Size of the swings of RMS versus modulus, exact and on each grid.

    For each disturbance and curve: ``swing`` = max |rms / trend - 1| with ``trend`` a
    polynomial fit of the given degree in the scale; ``extrema`` = number of local extrema of
    the curve; ``vs_exact`` = max |rms / rms_exact - 1| (grid error) and ``vs_fine`` = max
    |rms / rms_fine - 1| (``half`` is the fine grid's every-other-point subgrid, so ``half``
    vs ``fine`` is the grid-halving estimate), each when the study has that curve.
    """
    out = {}
    s = study.scales
    for dist, curves in study.rms.items():
        refs = {f"vs_{r}": curves[r][:, output] for r in ("exact", "fine") if r in curves}
        for key, values in curves.items():
            y = values[:, output]
            trend = np.polyval(np.polyfit(s, y, degree), s)
            dy = np.sign(np.diff(y))
            out[(dist, key)] = {
                "swing": float(np.max(np.abs(y / trend - 1))),
                "extrema": int(np.sum(dy[1:] != dy[:-1])),
                **{name: float(np.max(np.abs(y / ref - 1))) for name, ref in refs.items()},
            }
    return out
