"""Sums of modal terms over many modes at many frequencies, the far modes by their series.

For real residue rows ``R`` (one column per mode) the sum

    P(w) = sum_k R[:, k] g_k(w),    g_k(w) = 1 / (w_k^2 - w^2 + 2 i zeta_k w_k w)

(`models.structure.modal.modal_transfer`'s term) costs a product over every mode at every
frequency. A mode far above ``w`` (``w <= w_k / far_ratio``) is a power series in ``x = w / w_k``,
and one far below (``w_k <= w / far_ratio``) in ``y = w_k / w``::

    g_k = w_k^-2 sum_n c_n(zeta_k) x^n,    g_k = -w^-2 sum_n c_n(-zeta_k) y^n,
    c_0 = 1,  c_1 = -2 i zeta,  c_n = -2 i zeta c_(n-1) + c_(n-2),

so the far modes of a band of frequencies enter through a few moments (the residues summed
with the coefficients, once per band of modes) instead of one term per mode. For
``zeta < 1`` the roots of ``1 + 2 i zeta x - x^2`` lie on the unit circle, ``|c_n| <=
1 / sqrt(1 - zeta^2)``, and the series are cut where the tail is below `SERIES_TOL` of the
term itself (`series_terms`): the sum is exact to rounding. The moments of the modes above a
cut are kept normalised to the cut's lowest mode (and those below to their highest), so every
power is of a ratio below one and nothing overflows.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BLOCK",
    "CHUNK",
    "FAR_RATIO",
    "SERIES_MIN_FREQUENCIES",
    "SERIES_TOL",
    "ZETA_SERIES_MAX",
    "modal_sum",
    "series_terms",
]

#: Frequencies evaluated together (their modal terms stay in the L2 cache).
CHUNK = 128
#: Modes per band of the moments; a cut between near and far modes falls between bands.
BLOCK = 16
#: A mode is far from a frequency when their ratio is at least this (either way).
FAR_RATIO = 2.0
#: Largest tail of a series relative to its term.
SERIES_TOL = 1e-16
#: Above this damping ratio every mode is summed term by term (the series converge slowly).
ZETA_SERIES_MAX = 0.5
#: Fewer frequencies are summed term by term (the moments would cost more than they save).
SERIES_MIN_FREQUENCIES = 8 * CHUNK


def series_terms(far_ratio: float, zeta_max: float) -> int:
    """Terms of the far-mode series for a tail below `SERIES_TOL` of the term at every
    ``x <= 1 / far_ratio``: ``(1 + x)^2 x^N / ((1 - x) sqrt(1 - zeta^2))`` (``|g_k w_k^2| >=
    (1 + x)^-2`` bounds the term from below)."""
    x = 1.0 / far_ratio
    bound = (1 + x) ** 2 / ((1 - x) * np.sqrt(1 - zeta_max**2))
    return int(np.ceil(np.log(SERIES_TOL / bound) / np.log(x)))


def _coefficients(zeta: np.ndarray, terms: int) -> np.ndarray:
    """``c_n(zeta)`` ``(..., terms)`` complex (module notes)."""
    c = np.empty((*np.shape(zeta), terms), dtype=complex)
    c[..., 0] = 1.0
    if terms > 1:
        c[..., 1] = -2j * zeta
    for n in range(2, terms):
        c[..., n] = -2j * zeta * c[..., n - 1] + c[..., n - 2]
    return c


def _ratio_powers(ratio: np.ndarray, terms: int) -> np.ndarray:
    """``ratio^n`` ``(..., terms)`` for ``n = 0 .. terms - 1`` (``0^0 = 1``), by running
    products (the ``n``-th power to ``n`` roundings, on a term weighted by ``ratio^n <= 1``)."""
    ratio = np.asarray(ratio, float)
    out = np.empty((*ratio.shape, terms))
    out[..., 0] = 1.0
    if terms > 1:
        np.cumprod(np.broadcast_to(ratio[..., None], out[..., 1:].shape), axis=-1, out=out[..., 1:])
    return out


def _ratios(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` with ``0 / 0 = 0`` (rigid-body modes: only their ``n = 0`` moment)."""
    num, den = np.broadcast_arrays(np.asarray(num, float), np.asarray(den, float))
    return np.divide(num, den, out=np.zeros(num.shape), where=den > 0)


class _Moments:
    """Normalised moments of the modes above and below each cut between bands of `BLOCK`
    modes (sorted by frequency): ``high[b]`` of the bands ``>= b`` with reference ``top[b]``
    their lowest mode, ``low[b]`` of the bands ``< b`` with reference ``bottom[b]`` their
    highest mode; ``(n_bands + 1, terms, 2 n_rows)`` real, the real parts then the imaginary."""

    def __init__(
        self, omega: np.ndarray, zeta: np.ndarray, R: np.ndarray, terms: int, far_ratio: float
    ) -> None:
        self.far_ratio = far_ratio
        nm, nr = omega.size, R.shape[0]
        nb = -(-nm // BLOCK)
        self.starts = np.minimum(np.arange(nb + 1) * BLOCK, nm)
        self.top = np.append(omega[self.starts[:-1]], np.inf)
        self.bottom = np.append(0.0, omega[self.starts[1:] - 1])
        pad = nb * BLOCK - nm  # padded modes carry zero residues
        w = np.append(omega, np.full(pad, omega[-1])).reshape(nb, BLOCK)
        z = np.append(zeta, np.zeros(pad)).reshape(nb, BLOCK)
        Rb = np.append(R, np.zeros((nr, pad)), axis=1).T.reshape(nb, BLOCK, nr)
        self.high = self._summed(self._high_terms(w, z, terms), Rb, self.top, reverse=True)
        self.low = self._summed(self._low_terms(w, z, terms), Rb, self.bottom, reverse=False)

    def _high_terms(self, w: np.ndarray, z: np.ndarray, terms: int) -> np.ndarray:
        """``c_n(zeta_k) (top_b / w_k)^n / w_k^2`` ``(n_bands, terms, BLOCK)`` (zero for the
        bands with a rigid-body mode: never far above a frequency)."""
        rigid = self.top[:-1] <= 0
        safe = np.where(rigid[:, None], 1.0, w)
        ratio = np.where(rigid[:, None], 0.0, self.top[:-1, None] / safe)
        q = _coefficients(z, terms) * _ratio_powers(ratio, terms) / safe[..., None] ** 2
        q[rigid] = 0.0
        return np.swapaxes(q, 1, 2)

    def _low_terms(self, w: np.ndarray, z: np.ndarray, terms: int) -> np.ndarray:
        """``c_n(-zeta_k) (w_k / bottom_(b+1))^n`` ``(n_bands, terms, BLOCK)``."""
        ratio = _ratios(w, self.bottom[1:, None])
        return np.swapaxes(_coefficients(-z, terms) * _ratio_powers(ratio, terms), 1, 2)

    @staticmethod
    def _summed(q: np.ndarray, Rb: np.ndarray, ref: np.ndarray, reverse: bool) -> np.ndarray:
        """Per band ``q_b R_b`` summed over the bands above (``reverse``) or below each cut,
        renormalised to the cut's reference frequency ``ref`` on the way."""
        nb, terms = q.shape[0], q.shape[1]
        per_band = np.concatenate([q.real @ Rb, q.imag @ Rb], axis=2)
        out = np.zeros((nb + 1, terms, per_band.shape[2]))
        renormalised = _ratio_powers(_ratios(ref[:-1], ref[1:]), terms)[:, :, None]
        for b in range(nb - 1, -1, -1) if reverse else range(nb):
            if reverse:  # the bands >= b, referred to top[b] <= top[b + 1]
                out[b] = per_band[b] + renormalised[b] * out[b + 1]
            else:  # the bands <= b, referred to bottom[b + 1] >= bottom[b]
                out[b + 1] = per_band[b] + renormalised[b] * out[b]
        return out

    def cuts(self, w_lo: float, w_hi: float, terms: int) -> tuple[int, int]:
        """Bands ``(below, above)``: the bands ``< below`` are far below ``w_lo`` and those
        ``>= above`` far above ``w_hi`` (``far_ratio``); a far set of fewer modes than
        ``terms`` is summed term by term (cheaper)."""
        above = int(np.searchsorted(self.top, self.far_ratio * w_hi, side="left"))
        below = int(np.searchsorted(self.bottom, w_lo / self.far_ratio, side="right")) - 1
        below = min(below, above)
        if self.starts[-1] - self.starts[above] < terms:
            above = self.starts.size - 1
        if self.starts[below] < terms or w_lo <= 0:
            below = 0
        return below, above


def _near(omega, zeta, RT, w, out) -> None:
    """Add the modes' terms one by one to ``out`` ``(nf, 2 n_rows)`` (real, imaginary)."""
    nr = RT.shape[1]
    a = omega**2 - (w**2)[:, None]
    b = w[:, None] * (-2 * zeta * omega)
    s = a * a
    s += b * b
    np.reciprocal(s, out=s)
    a *= s
    b *= s
    out[:, :nr] += a @ RT
    out[:, nr:] += b @ RT


def modal_sum(
    omega: np.ndarray,
    zeta: np.ndarray,
    R: np.ndarray,
    f_hz: np.ndarray,
    *,
    far_ratio: float = FAR_RATIO,
) -> np.ndarray:
    """``sum_k R[:, k] g_k(f)`` (module notes), exact to rounding.

    Parameters
    ----------
    omega, zeta : (n_modes,) natural frequencies (rad/s, >= 0) and damping ratios
    R : (n_rows, n_modes) real residues (output row times input row of each mode)
    f_hz : (nf,) frequencies, Hz
    far_ratio : float
        Frequency ratio (> 1) beyond which a mode enters by its series; ``inf``: every mode
        term by term.

    Returns
    -------
    complex ndarray (nf, n_rows), in the units of ``R`` per (rad/s)^2
    """
    if not far_ratio > 1:
        raise ValueError(f"modal_sum: far_ratio must be > 1, got {far_ratio}")
    order = np.argsort(omega, kind="stable")
    omega, zeta = np.asarray(omega, float)[order], np.asarray(zeta, float)[order]
    R = np.asarray(R, float)[:, order]
    nr = R.shape[0]
    RT = np.ascontiguousarray(R.T)
    parts = np.zeros((f_hz.size, 2 * nr))
    zeta_max = zeta.max(initial=0.0)
    series = bool(
        np.isfinite(far_ratio)
        and zeta.size
        and zeta_max < ZETA_SERIES_MAX
        and f_hz.size >= SERIES_MIN_FREQUENCIES
    )
    terms = series_terms(far_ratio, zeta_max) if series else 0
    moments = _Moments(omega, zeta, R, terms, far_ratio) if series else None
    for start in range(0, f_hz.size, CHUNK):
        w = 2 * np.pi * np.asarray(f_hz[start : start + CHUNK], float)
        out = parts[start : start + w.size]
        if moments is None:
            _near(omega, zeta, RT, w, out)
            continue
        below, above = moments.cuts(w.min(), w.max(), terms)
        near = slice(moments.starts[below], moments.starts[above])
        _near(omega[near], zeta[near], RT[near], w, out)
        if above < moments.starts.size - 1:
            out += _ratio_powers(w / moments.top[above], terms) @ moments.high[above]
        if below > 0:  # here w >= w_lo > 0
            Y = _ratio_powers(moments.bottom[below] / w, terms) * (-1 / w**2)[:, None]
            out += Y @ moments.low[below]
    result = np.empty((f_hz.size, nr), dtype=complex)
    result.real, result.imag = parts[:, :nr], parts[:, nr:]
    return result
