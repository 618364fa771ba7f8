"""Input spectra: one-sided power spectral density matrices per Hz.

Convention: for a signal vector w, ``S(f)`` is the one-sided PSD matrix per Hz, Hermitian and
positive semidefinite, so that ``E[w w^H] = integral_0^inf S(f) df``. A two-sided PSD is
converted by doubling. A white signal of one-sided level ``S0`` has intensity ``S0 / 2`` in the
Lyapunov sense (``A X + X A^T + B (S0 / 2) B^T = 0``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FunctionSpectrum",
    "LineSpectrum",
    "PowerBand",
    "Spectrum",
    "SpectrumError",
    "TabulatedSpectrum",
    "WhiteSpectrum",
    "check_frequencies",
    "check_psd_matrices",
    "clipped_bands",
    "power_band_psd",
]


class SpectrumError(ValueError):
    """A spectrum is malformed (wrong size, not Hermitian, negative) or badly evaluated."""


def check_frequencies(f_hz: np.ndarray, what: str = "frequencies") -> np.ndarray:
    """Return ``f_hz`` as a 1-D float array, checking it is finite, > 0 and increasing."""
    f = np.asarray(f_hz, dtype=float)
    if f.ndim != 1 or f.size == 0:
        raise SpectrumError(f"{what} must be a non-empty 1-D array, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise SpectrumError(f"{what} must be finite and > 0 Hz (min {np.min(f)!r})")
    if np.any(np.diff(f) <= 0):
        raise SpectrumError(f"{what} must be strictly increasing")
    return f


@dataclass(frozen=True)
class PowerBand:
    """One band of a piecewise power-law PSD: ``S(f) = f^power level`` on ``[lo_hz, hi_hz]``.

    A spectrum that is exactly a sum of such bands (white noise: ``power = 0``; a reaction
    wheel's broadband PSD: ``K f^4`` on each harmonic's band) can be integrated through modal
    dynamics in closed form (`blocks.closed_form`).

    Attributes
    ----------
    lo_hz, hi_hz : float
        Band, Hz, ``0 <= lo_hz < hi_hz`` (``hi_hz`` may be ``inf``).
    power : int
        Exponent, >= 0.
    level : (size, size) complex
        Hermitian positive semidefinite level, signal units^2 / Hz^(power + 1).
    """

    lo_hz: float
    hi_hz: float
    power: int
    level: np.ndarray

    def __post_init__(self) -> None:
        if not 0 <= self.lo_hz < self.hi_hz:
            raise SpectrumError(
                f"PowerBand: band must satisfy 0 <= lo_hz < hi_hz, got {self.lo_hz}, {self.hi_hz}"
            )
        if not isinstance(self.power, int | np.integer) or self.power < 0:
            raise SpectrumError(f"PowerBand: power must be an integer >= 0, got {self.power!r}")
        L = np.asarray(self.level, dtype=complex)
        if L.ndim != 2:
            raise SpectrumError(f"PowerBand: level must be a square matrix, got shape {L.shape}")
        L = check_psd_matrices(L, L.shape[0], "PowerBand level")
        L.flags.writeable = False
        object.__setattr__(self, "level", L)
        object.__setattr__(self, "power", int(self.power))

    def scaled(self, factor: float) -> PowerBand:
        """The band with its level multiplied by ``factor``."""
        return PowerBand(self.lo_hz, self.hi_hz, self.power, factor * self.level)


def clipped_bands(bands: Sequence[PowerBand], lo_hz: float, hi_hz: float) -> list[PowerBand]:
    """The parts of ``bands`` inside ``[lo_hz, hi_hz]`` (empty parts dropped)."""
    out = []
    for b in bands:
        lo, hi = max(b.lo_hz, lo_hz), min(b.hi_hz, hi_hz)
        if lo < hi:
            out.append(PowerBand(lo, hi, b.power, b.level))
    return out


def power_band_psd(bands: Sequence[PowerBand], f_hz: np.ndarray, size: int) -> np.ndarray:
    """The PSD ``(n_f, size, size)`` of a sum of bands at ``f_hz`` (inside each band's closed
    interval; a spectrum's own value exactly at an edge may differ, on a set of measure zero)."""
    f = np.asarray(f_hz, dtype=float)
    S = np.zeros((f.size, size, size), dtype=complex)
    for b in bands:
        inside = (f >= b.lo_hz) & (f <= b.hi_hz)
        S[inside] += (f[inside] ** b.power)[:, None, None] * b.level
    return S


class Spectrum(ABC):
    """One-sided PSD matrix of a vector signal, per Hz.

    Attributes
    ----------
    size : int
        Number of signals.
    breakpoints : tuple of float
        Frequencies (Hz) where the PSD is discontinuous or has a kink; grids include them.
    band : tuple of float
        ``(f_lo, f_hi)`` in Hz outside which the PSD is zero (``(0, inf)`` if unbounded).
    power_bands : tuple of PowerBand or None
        The density as an exact sum of power-law bands when it is one (white, ``K f^4`` per
        band), else None; used by the closed-form analysis (`blocks.closed_form`).
    """

    size: int
    breakpoints: tuple[float, ...] = ()
    band: tuple[float, float] = (0.0, np.inf)
    power_bands: tuple[PowerBand, ...] | None = None
    #: Discrete lines: frequencies (n_lines,) in Hz and powers (n_lines, size, size), signal
    #: units^2 (not per Hz); none for a pure density. See `LineSpectrum`.
    line_frequencies_hz: np.ndarray = np.zeros(0)
    line_powers: np.ndarray | None = None

    @property
    def checks_values(self) -> bool:
        """Whether every evaluation is already a checked PSD (finite, Hermitian, positive
        semidefinite), so the engine need not check it again: true for the library's
        `FunctionSpectrum` and `WhiteSpectrum` evaluations, false for any other ``_evaluate``."""
        return type(self)._evaluate in (
            FunctionSpectrum._evaluate,
            WhiteSpectrum._evaluate,
            LineSpectrum._evaluate,
        )

    @property
    def has_lines(self) -> bool:
        """Whether the spectrum has discrete lines (a `LineSpectrum`)."""
        return self.line_frequencies_hz.size > 0

    @abstractmethod
    def _evaluate(self, f: np.ndarray) -> np.ndarray: ...

    def __call__(self, f_hz: np.ndarray) -> np.ndarray:
        """PSD matrices at ``f_hz``, complex array ``(n_freq, size, size)``."""
        f = check_frequencies(f_hz)
        return self._evaluate(f)

    def auto_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The auto-spectra (the PSD matrices' diagonals) at ``f_hz``, real ``(n_freq, size)``,
        per Hz."""
        return np.einsum("fii->fi", self(f_hz)).real.copy()

    def variance(self, f_hz: np.ndarray) -> np.ndarray:
        """Trapezoid integral of the PSD over the given grid, ``(size, size)``."""
        return np.trapezoid(self(f_hz), f_hz, axis=0)

    def scaled(self, factor: float) -> Spectrum:
        """The spectrum multiplied by ``factor`` (>= 0)."""
        if not factor >= 0:
            raise SpectrumError(f"scale factor must be >= 0, got {factor}")
        bands = None if self.power_bands is None else [b.scaled(factor) for b in self.power_bands]
        return FunctionSpectrum(
            lambda f: factor * self(f), self.size, self.breakpoints, self.band, bands
        )


def check_psd_matrices(S: np.ndarray, size: int, what: str) -> np.ndarray:
    """PSD matrices ``(..., size, size)`` checked: finite, Hermitian, positive semidefinite.

    Raises
    ------
    SpectrumError
        Naming ``what`` and the failed property.
    """
    S = np.asarray(S, dtype=complex)
    if S.shape[-2:] != (size, size):
        raise SpectrumError(f"{what}: expected {size}x{size} PSD matrices, got {S.shape}")
    if not np.all(np.isfinite(S)):
        raise SpectrumError(f"{what}: PSD has non-finite values")
    scale = max(float(np.max(np.abs(S))), 1e-300)
    if np.max(np.abs(S - np.conj(np.swapaxes(S, -1, -2)))) > 1e-10 * scale:
        raise SpectrumError(f"{what}: PSD matrix is not Hermitian")
    low = _lowest_eigenvalue(S.reshape(-1, size, size), 1e-10 * scale)
    if low < -1e-10 * scale:
        raise SpectrumError(
            f"{what}: PSD matrix is not positive semidefinite (negative eigenvalue {low:.3g})"
        )
    return S


def _lowest_eigenvalue(S: np.ndarray, tol: float) -> float:
    """Smallest eigenvalue of Hermitian matrices ``(n, size, size)``, or 0 when all exceed
    ``-tol`` (shown by a Cholesky factorization of ``S + tol I``, cheaper than eigenvalues;
    diagonal matrices are read directly)."""
    diag = np.einsum("fii->fi", S).real
    if np.count_nonzero(S) == np.count_nonzero(diag):
        return float(np.min(diag, initial=np.inf))
    try:
        np.linalg.cholesky(S + tol * np.eye(S.shape[-1]))
        return 0.0
    except np.linalg.LinAlgError:
        return float(np.min(np.linalg.eigvalsh(S), initial=np.inf))


class WhiteSpectrum(Spectrum):
    """Constant one-sided PSD matrix over a band.

    Parameters
    ----------
    level : float, 1-D array or 2-D array
        One-sided PSD per Hz: a scalar (all channels, uncorrelated), per-channel levels, or a full
        Hermitian matrix.
    size : int, optional
        Number of channels when ``level`` is a scalar.
    band : (float, float)
        Frequency band of the power, Hz; zero outside.
    """

    def __init__(
        self,
        level: float | Sequence[float] | np.ndarray,
        size: int | None = None,
        band: tuple[float, float] = (0.0, np.inf),
    ) -> None:
        arr = np.asarray(level, dtype=complex)
        if arr.ndim == 0:
            if size is None or size < 1:
                raise SpectrumError("WhiteSpectrum: give size with a scalar level")
            arr = np.eye(size) * arr
        elif arr.ndim == 1:
            arr = np.diag(arr)
        self.size = arr.shape[0]
        self.matrix = check_psd_matrices(arr, self.size, "WhiteSpectrum")
        lo, hi = band
        if not 0 <= lo < hi:
            raise SpectrumError(f"WhiteSpectrum: band must satisfy 0 <= lo < hi, got {band}")
        self.band = (float(lo), float(hi))
        self.breakpoints = tuple(b for b in self.band if 0 < b < np.inf)
        self.power_bands = (PowerBand(self.band[0], self.band[1], 0, self.matrix),)

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        inside = (f >= self.band[0]) & (f <= self.band[1])
        return inside[:, None, None] * self.matrix[None]


class TabulatedSpectrum(Spectrum):
    """PSD matrices tabulated on a frequency grid, linearly interpolated, zero outside.

    Parameters
    ----------
    f_hz : 1-D array
        Increasing frequencies, Hz (> 0).
    psd : array ``(n_freq, n, n)`` or ``(n_freq, n)``
        One-sided PSD per Hz (diagonal if 2-D).
    breakpoints : sequence of float
        Discontinuities to put on analysis grids.
    """

    def __init__(
        self, f_hz: np.ndarray, psd: np.ndarray, breakpoints: Sequence[float] = ()
    ) -> None:
        f = check_frequencies(f_hz, "TabulatedSpectrum frequencies")
        S = np.asarray(psd, dtype=complex)
        if S.ndim == 2:
            S = np.einsum("fi,ij->fij", S, np.eye(S.shape[1]))
        if S.ndim != 3 or S.shape[0] != f.size:
            raise SpectrumError(
                f"TabulatedSpectrum: psd must be (n_freq={f.size}, n, n), got {S.shape}"
            )
        self.size = S.shape[1]
        self.f_hz = f
        self.psd = check_psd_matrices(S, self.size, "TabulatedSpectrum")
        self.band = (float(f[0]), float(f[-1]))
        self.breakpoints = tuple(sorted(set(float(b) for b in breakpoints)))

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        flat = self.psd.reshape(self.f_hz.size, -1)
        out = np.empty((f.size, flat.shape[1]), dtype=complex)
        for k in range(flat.shape[1]):
            out[:, k] = np.interp(f, self.f_hz, flat[:, k].real, left=0, right=0) + 1j * (
                np.interp(f, self.f_hz, flat[:, k].imag, left=0, right=0)
            )
        return out.reshape(f.size, self.size, self.size)


class FunctionSpectrum(Spectrum):
    """PSD matrices from a function of frequency.

    Parameters
    ----------
    func : callable
        ``func(f_hz) -> (n_freq, n, n)`` complex, one-sided per Hz. Checked on every call.
    size : int
        Number of channels.
    breakpoints, band :
        As in `Spectrum`.
    power_bands : sequence of PowerBand, optional
        The same density as an exact sum of power-law bands (``func`` evaluates it; the
        closed-form analysis integrates the bands), each ``size x size``.
    """

    def __init__(
        self,
        func: Callable[[np.ndarray], np.ndarray],
        size: int,
        breakpoints: Sequence[float] = (),
        band: tuple[float, float] = (0.0, np.inf),
        power_bands: Sequence[PowerBand] | None = None,
    ) -> None:
        self.func = func
        self.size = int(size)
        self.breakpoints = tuple(sorted(set(float(b) for b in breakpoints)))
        self.band = (float(band[0]), float(band[1]))
        if power_bands is not None:
            power_bands = tuple(power_bands)
            bad = [b for b in power_bands if b.level.shape != (self.size, self.size)]
            if bad:
                raise SpectrumError(
                    f"FunctionSpectrum: power band levels must be {self.size}x{self.size}, got "
                    f"{bad[0].level.shape}"
                )
        self.power_bands = power_bands

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        return check_psd_matrices(self._matrices(f), self.size, "FunctionSpectrum")

    def auto_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The auto-spectra, real ``(n_freq, size)`` per Hz, with only the diagonal checked
        (finite, real, >= 0: all an auto-spectrum needs, without the matrix check of
        `check_psd_matrices`)."""
        d = np.einsum("fii->fi", self._matrices(check_frequencies(f_hz)))
        if not np.all(np.isfinite(d)):
            raise SpectrumError("FunctionSpectrum: auto-spectra have non-finite values")
        tol = 1e-10 * max(float(np.max(np.abs(d), initial=0.0)), 1e-300)
        if np.any(np.abs(d.imag) > tol) or np.any(d.real < -tol):
            raise SpectrumError("FunctionSpectrum: auto-spectra must be real and >= 0")
        return d.real.copy()

    def _matrices(self, f: np.ndarray) -> np.ndarray:
        S = np.asarray(self.func(f), dtype=complex)
        if S.shape != (f.size, self.size, self.size):
            raise SpectrumError(
                f"FunctionSpectrum: function returned shape {S.shape}, expected "
                f"{(f.size, self.size, self.size)}"
            )
        return S


class LineSpectrum(Spectrum):
    """Discrete spectral lines (tones) and no density: the power of a stationary sum of
    sinusoids with independent random phases.

    A tone ``u(t) = Re(a exp(2j pi f0 t + j phi))`` with phasor ``a`` (one complex amplitude per
    signal) has the line power ``P = a a^H / 2`` at ``f0``; through a frequency response ``H`` its
    output variance is ``diag(H(f0) P H(f0)^H)``, exactly, with no frequency grid
    (`blocks.performance.analyze` adds it to the variance of the density). Evaluated as a
    density the spectrum is zero.

    Parameters
    ----------
    frequencies_hz : sequence of float
        Line frequencies, Hz (> 0, finite).
    powers : array (n_lines, size, size)
        Hermitian positive semidefinite power of each line, signal units^2.
    """

    def __init__(self, frequencies_hz: Sequence[float], powers: np.ndarray) -> None:
        f = np.asarray(frequencies_hz, dtype=float).reshape(-1)
        P = np.asarray(powers, dtype=complex)
        if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise SpectrumError(f"line frequencies must be finite and > 0 Hz, got {f}")
        if P.ndim != 3 or P.shape[0] != f.size or P.shape[1] != P.shape[2]:
            raise SpectrumError(
                f"line powers must have shape ({f.size}, n, n), one matrix per line; got {P.shape}"
            )
        self.size = P.shape[1]
        self.line_frequencies_hz = f
        self.line_powers = check_psd_matrices(P, self.size, "line powers")
        self.band = (float(f.min()), float(f.max()))
        self.power_bands = ()  # no density

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        return np.zeros((f.size, self.size, self.size), dtype=complex)

    def variance(self, f_hz: np.ndarray | None = None) -> np.ndarray:
        """Total power of the lines, ``(size, size)`` (no grid: ``f_hz`` is ignored)."""
        return self.line_powers.sum(axis=0)

    def scaled(self, factor: float) -> LineSpectrum:
        """The lines with their powers multiplied by ``factor`` (>= 0)."""
        if not factor >= 0:
            raise SpectrumError(f"scale factor must be >= 0, got {factor}")
        return LineSpectrum(self.line_frequencies_hz, factor * self.line_powers)
