"""The chapter-8 truss-modulus study (thesis Figs. 8-1, 8-2) on the reduced basis.

OPD of the open-loop model (``OL``: RWA -> plant -> Cmatrix) versus a scale factor on the truss
modulus, with the RWA disturbance or unit white noise (1 per Hz on each of the six RWA loads, up
to ``f_max_hz``). Each point solves the reduced eigenproblem, swaps the plant
(`TPFModel.with_structure`) and has the engine (`blocks.performance.analyze`) give the output
PSDs on a fine grid; integrating them on the fine grid, on its every-other-point half grid and on
a deliberately coarse subgrid measures the grid convergence at every point.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks import FrequencyGrid, FunctionSpectrum
from blocks.performance import analyze, trapezoid_weights
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import with_disturbance_input
from tpf_sci.studies.trades.fe import ReanalysisBasis, reduced_modes, required_margin
from tpf_sci.vocabulary import OUTPUTS

__all__ = [
    "EdgeCrossing",
    "ModulusStudy",
    "check_modulus_basis",
    "edge_crossings",
    "modulus_study",
    "swing_summary",
]


@dataclass(frozen=True)
class ModulusStudy:
    """RMS of the OPD outputs versus truss-modulus scale, on three nested grids (SI, m).

    Attributes
    ----------
    scales : (n_scales,) truss-modulus scale factors
    outputs : the OPD outputs
    rms : ``rms[disturbance][grid]`` is ``(n_scales, n_outputs)``, m, for disturbance in
        ``("rwa", "white")`` and grid in ``("fine", "half", "coarse")``
    grid_sizes : points of each grid
    first_hz : (n_scales,) first flexible mode, Hz
    mode_hz : (n_scales, n_max) flexible-mode frequencies below f_max, Hz (NaN-padded: fewer
        modes are below f_max at higher scales)
    mode_share : (n_scales, n_max, n_outputs) each mode's share of the output's RWA variance,
        isolated-mode estimate ``|c_k|^2 phi_k^T S(f_k) phi_k / (8 zeta w_k^3)`` normalised per
        scale (NaN-padded)
    """

    scales: np.ndarray
    outputs: tuple[str, ...]
    rms: dict
    grid_sizes: dict
    first_hz: np.ndarray
    mode_hz: np.ndarray
    mode_share: np.ndarray


def modulus_study(
    model,
    basis: ReanalysisBasis,
    scales: Sequence[float],
    grid: FrequencyGrid,
    coarse_stride: int = 16,
    outputs: Sequence[str] = ("OPD12", "OPD13", "OPD14"),
) -> ModulusStudy:
    """OPD versus truss-modulus scale factor (``model`` a `tpf_sci.model.simulation.TPFModel`).

    Parameters
    ----------
    basis : `reanalysis_basis` of ``("truss_modulus",)``, complete to at least
        ``f_max / sqrt(min(scales))`` (`required_margin`)
    scales : truss-modulus scale factors (1 = nominal)
    grid : the fine frequency grid, Hz
    coarse_stride : the coarse subgrid takes every ``coarse_stride``-th fine point (and the
        breakpoints)
    outputs : OPD outputs evaluated

    Raises
    ------
    DesignError
        The basis is not of the truss modulus alone, or does not reach far enough above f_max
        for the smallest scale.
    """
    check_modulus_basis(basis, model.constants.f_max_hz, min(scales))
    f = grid.f_hz
    half = grid.half()
    coarse = np.unique(
        np.concatenate([np.arange(0, f.size, coarse_stride), np.flatnonzero(grid.keep)])
    )
    idx = {"fine": np.arange(f.size), "half": half, "coarse": coarse}
    weights = {k: trapezoid_weights(f[i]) for k, i in idx.items()}
    rows = [OUTPUTS.index(o) for o in outputs]
    C = model.cmatrix.matrix[rows]
    zeta = model.constants.modal_damping
    res = {d: {k: np.zeros((len(scales), len(rows))) for k in idx} for d in ("rwa", "white")}
    first = np.zeros(len(scales))
    mode_hz, mode_share = [], []
    nodes = model.solution.critical_nodes
    spectrum = model.full.block("rwa").spectrum
    white = _white_loads(model.constants.f_max_hz)
    inertia = np.diag(model.solution.inertia)  # OL has no ACS: the inertia plays no part
    for n, s in enumerate(scales):
        modes = reduced_modes(model, basis, [s - 1.0])
        first[n] = modes.frequencies_hz[modes.n_rigid]
        phi_c = np.vstack([modes.at(nodes[name]) for name in CRITICAL_NODES])
        mode_hz.append(modes.frequencies_hz[modes.n_rigid :])
        phi_in = modes.at(nodes["rwa"])
        mode_share.append(_isolated_shares(modes, C @ phi_c, phi_in, spectrum, zeta))
        ol = model.with_structure(modes, inertia).variant("OL")
        driven = with_disturbance_input(ol)
        white_in = {_exported(driven): white}
        psd = {
            "rwa": analyze(ol, f, outputs=outputs, check_stability=False).auto_psd,
            "white": analyze(driven, f, white_in, outputs, check_stability=False).auto_psd,
        }
        for dist, key in itertools.product(psd, idx):
            res[dist][key][n] = np.sqrt(weights[key] @ psd[dist][idx[key]])
    sizes = {k: int(i.size) for k, i in idx.items()}
    return ModulusStudy(
        np.asarray(scales, float),
        tuple(outputs),
        res,
        sizes,
        first,
        _padded(mode_hz),
        _padded(mode_share),
    )


def _exported(diagram) -> str:
    """``"block.port"`` of the diagram's one exported input."""
    (export,) = diagram.exported_inputs
    return f"{export.block}.{export.port}"


def _white_loads(f_max_hz: float) -> FunctionSpectrum:
    """Unit white noise, 1 per Hz on each of the six loads, up to ``f_max_hz``."""

    def level(f: np.ndarray) -> np.ndarray:
        return (f <= f_max_hz)[:, None, None] * np.eye(6)[None]

    return FunctionSpectrum(level, 6, [f_max_hz], (0.0, f_max_hz))


def _isolated_shares(modes, c_phi: np.ndarray, phi_in: np.ndarray, spectrum, zeta: float):
    """(n_flexible, n_outputs) isolated-mode share of each output's RWA variance."""
    flex = slice(modes.n_rigid, None)
    b = phi_in[:, flex]
    drive = np.einsum("ik,kij,jk->k", b, spectrum(modes.frequencies_hz[flex]), b).real
    var = c_phi[:, flex].T ** 2 * (drive / (8 * zeta * modes.omega[flex] ** 3))[:, None]
    total = var.sum(axis=0)
    return np.divide(var, total, out=np.zeros_like(var), where=total > 0)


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
) -> tuple[EdgeCrossing, ...]:
    """Modes carrying at least ``min_share`` of the output's variance that cross one of
    ``edges`` (Hz; the wheel-harmonic band edges, `models.disturbances.band_edges`, and f_max)
    as the scale grows, with the RMS change around each crossing (fine grid).

    A lightly damped mode crossing an edge of the disturbance spectrum changes the RMS over
    about its half-power bandwidth, ``2 zeta`` in relative frequency (``4 zeta`` in a stiffness
    scale): a physical step in RMS versus modulus, unlike the grid artifacts.
    """
    y = study.rms[disturbance]["fine"][:, output]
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
    """Size of the swings of RMS versus modulus on each grid.

    For each disturbance and grid: ``swing`` = max |rms / trend - 1| with ``trend`` a polynomial
    fit of the given degree in the scale; ``extrema`` = number of local extrema of the curve;
    and ``vs_fine`` = max |rms / rms_fine - 1| (grid error; ``half`` is the fine grid's
    every-other-point subgrid, so ``half`` vs ``fine`` is a grid twice as fine).
    """
    out = {}
    s = study.scales
    for dist, grids in study.rms.items():
        fine = grids["fine"][:, output]
        for key, values in grids.items():
            y = values[:, output]
            trend = np.polyval(np.polyfit(s, y, degree), s)
            dy = np.sign(np.diff(y))
            out[(dist, key)] = {
                "swing": float(np.max(np.abs(y / trend - 1))),
                "extrema": int(np.sum(dy[1:] != dy[:-1])),
                "vs_fine": float(np.max(np.abs(y / fine - 1))),
            }
    return out
