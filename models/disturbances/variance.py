"""Output variance of a frequency response under a tabulated one-sided PSD matrix.

``var = integral_0^f_max diag(G S G^H) df`` by Gauss-Legendre quadrature on the segments between
sorted breakpoints (the PSD band edges, where it jumps), each segment split to at most
``max_step_hz``. Used to report shaping-filter fit errors; independent of the frequency engine.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from models.disturbances.errors import DisturbanceError
from models.disturbances.tonal import FrequencyResponse

__all__ = ["quadrature_grid", "response_variance"]


def quadrature_grid(
    breakpoints: np.ndarray,
    f_max_hz: float,
    max_step_hz: float,
    n_nodes: int = 8,
    rel_step: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[0, f_max_hz]``, no segment straddling a breakpoint.

    Segments are at most ``max_step_hz`` wide and, with ``rel_step``, split further by a geometric
    grid of ratio ``1 + rel_step`` (for lightly damped modes: about half the smallest damping).

    Returns
    -------
    f_hz, weights : ndarray
        Nodes (Hz) and weights (Hz), shape (n,).
    """
    if not (f_max_hz > 0.0 and max_step_hz > 0.0):
        raise DisturbanceError(
            f"f_max_hz and max_step_hz must be > 0, got {f_max_hz} and {max_step_hz}"
        )
    b = np.asarray(breakpoints, dtype=float)
    edges = np.unique(np.concatenate([[0.0, f_max_hz], b[(b > 0.0) & (b < f_max_hz)]]))
    pieces = []
    for lo, hi in itertools.pairwise(edges):
        n = int(np.ceil((hi - lo) / max_step_hz))
        pieces.append(np.linspace(lo, hi, n + 1))
    if rel_step is not None:
        if not rel_step > 0.0:
            raise DisturbanceError(f"rel_step must be > 0, got {rel_step}")
        f_geo = min(1e-3, max_step_hz, 1e-3 * f_max_hz)
        pieces.append(np.geomspace(f_geo, f_max_hz, int(np.log(f_max_hz / f_geo) / rel_step) + 2))
    nodes = np.unique(np.concatenate(pieces))
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    lo, hi = nodes[:-1, None], nodes[1:, None]
    f = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x
    weights = 0.5 * (hi - lo) * w
    return f.ravel(), weights.ravel()


def response_variance(
    G: FrequencyResponse,
    psd: Callable[[np.ndarray], np.ndarray],
    breakpoints: np.ndarray,
    f_max_hz: float,
    max_step_hz: float = 0.25,
    n_nodes: int = 8,
    rel_step: float | None = None,
) -> np.ndarray:
    """Output variances ``integral diag(G S G^H) df`` over ``[0, f_max_hz]``, shape (n_out,).

    Parameters
    ----------
    G : callable
        ``G(f_hz) -> (n_f, n_out, n_in)`` frequency response.
    psd : callable
        ``psd(f_hz) -> (n_f, n_in, n_in)`` one-sided PSD matrix.
    breakpoints : array_like
        Frequencies where ``psd`` is discontinuous, Hz.
    f_max_hz : float
        Upper integration limit, Hz (above the last band edge).
    max_step_hz : float
        Largest quadrature segment, Hz; resolve the narrowest resonance (2 zeta f_n).
    n_nodes : int
        Gauss-Legendre nodes per segment.
    rel_step : float, optional
        Also limit segments to ``rel_step * f`` (see `quadrature_grid`).
    """
    f, w = quadrature_grid(breakpoints, f_max_hz, max_step_hz, n_nodes, rel_step)
    Gf = np.asarray(G(f))
    S = np.asarray(psd(f))
    if Gf.ndim != 3 or S.shape != (f.size, Gf.shape[2], Gf.shape[2]) or Gf.shape[0] != f.size:
        raise DisturbanceError(
            f"G returned shape {Gf.shape} and psd {S.shape}: need (n_f, n_out, n_in) and "
            "(n_f, n_in, n_in)"
        )
    if not (np.all(np.isfinite(Gf)) and np.all(np.isfinite(S))):
        raise DisturbanceError("G or psd returned non-finite values")
    density = np.einsum("fij,fjk,fik->fi", Gf, S, Gf.conj()).real
    return w @ density
