"""Broadband (stochastic) PSD of one wheel with a uniformly distributed speed (Melody 1995).

With the wheel speed uniform on ``[R_lo, R_hi]`` rpm, a harmonic ``(h, C)`` of amplitude
``C R^2`` at ``f = h R / 60`` Hz has the one-sided PSD (double of Melody's two-sided formula)::

    S(f) = 60^5 C^2 f^4 / (2 h^5 (R_hi - R_lo))   for h R_lo / 60 < f < h R_hi / 60

and zero outside; harmonics add. Its integral is ``E[(C R^2)^2 / 2]`` (`harmonic_mean_square`).
At a band edge exactly the PSD takes the mean of its two one-sided limits.

Cross-spectra (wheel frame, spin axis +z, right-handed spin): a rotating imbalance gives
``Fx = A cos(theta)``, ``Fy = A sin(theta)`` with ``theta = 2 pi f t + phase``, so the radial pair
is in quadrature and ``S_FxFy = +1j * s * S_FxFx`` (``s = +1`` for right-handed spin, ``-1``
reversed); radial torque the same for (Tx, Ty). The matrix is ``S_ij = E[U_i U_j^*]``, so an output
``y = G u`` (``G`` evaluated at ``s = 2j pi f``) has the PSD ``G S G^H``. Axial force has a phase
independent of the radial terms (zero cross-spectrum). Forces and torques are treated as
independent even at equal harmonic numbers: the data gives no relative phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from blocks.spectra import PowerBand
from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import HarmonicTable, WheelModel

__all__ = [
    "SpeedRange",
    "band_edges",
    "harmonic_mean_square",
    "table_bands",
    "table_psd",
    "wheel_bands",
    "wheel_psd",
]


@dataclass(frozen=True)
class SpeedRange:
    """Range of a uniformly distributed wheel speed.

    Attributes
    ----------
    lo_rpm, hi_rpm : float
        Lower and upper speed, rpm; ``0 <= lo_rpm < hi_rpm`` (nominal 0-3000, thesis 5.1).
    """

    lo_rpm: float = 0.0
    hi_rpm: float = 3000.0

    def __post_init__(self) -> None:
        for field in ("lo_rpm", "hi_rpm"):
            v = getattr(self, field)
            if not isinstance(v, int | float) or not math.isfinite(v):
                raise DisturbanceError(f"SpeedRange.{field} must be a finite number, got {v!r}")
            if v < 0.0:
                raise DisturbanceError(f"SpeedRange.{field} must be >= 0 rpm, got {v}")
        if self.lo_rpm >= self.hi_rpm:
            raise DisturbanceError(
                f"SpeedRange needs lo_rpm < hi_rpm, got {self.lo_rpm} >= {self.hi_rpm}"
            )

    @property
    def width_rpm(self) -> float:
        """``hi_rpm - lo_rpm``, rpm."""
        return self.hi_rpm - self.lo_rpm


def harmonic_mean_square(C: float, speeds: SpeedRange) -> float:
    """Analytic mean square ``E[(C R^2)^2 / 2]`` of one harmonic, R uniform on ``speeds``."""
    lo, hi = speeds.lo_rpm, speeds.hi_rpm
    return C**2 * (hi**5 - lo**5) / (10.0 * (hi - lo))


def table_psd(table: HarmonicTable, f_hz: np.ndarray, speeds: SpeedRange) -> np.ndarray:
    """One-sided PSD of one axis of a harmonic table, summed over harmonics.

    Parameters
    ----------
    table : HarmonicTable
        Harmonic table (C in N/rpm^2 or N*m/rpm^2).
    f_hz : array_like
        Frequencies, Hz (>= 0).
    speeds : SpeedRange
        Wheel-speed distribution.

    Returns
    -------
    ndarray
        PSD, N^2/Hz or (N*m)^2/Hz, shape of ``f_hz``.
    """
    f = _frequencies(f_hz)
    lo, hi, level = (x[:, None] for x in table_bands(table, speeds))
    inside = 0.5 * (np.sign(f - lo) - np.sign(f - hi))
    return np.sum(level * inside * f**4, axis=0)


def table_bands(
    table: HarmonicTable, speeds: SpeedRange
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each harmonic's band ``h R_lo / 60``, ``h R_hi / 60`` (Hz) and level ``K`` of its PSD
    ``K f^4`` (N^2/Hz^5 or (N*m)^2/Hz^5), three ``(n_harmonics,)`` arrays."""
    h, C = table.h_array, table.c_array
    level = 60.0**5 * C**2 / (2.0 * h**5 * speeds.width_rpm)
    return h * speeds.lo_rpm / 60.0, h * speeds.hi_rpm / 60.0, level


def wheel_psd(
    wheel: WheelModel, f_hz: np.ndarray, speeds: SpeedRange, spin_sense: int = 1
) -> np.ndarray:
    """One-sided 6x6 PSD matrix of one wheel in its own frame (spin axis +z).

    Parameters
    ----------
    wheel : WheelModel
        Harmonic model.
    f_hz : array_like
        Frequencies, Hz (>= 0), shape (n_f,).
    speeds : SpeedRange
        Wheel-speed distribution.
    spin_sense : {+1, -1}
        +1: the wheel spins right-handed about +z (``S_FxFy = +1j S_FxFx``); -1: reversed.

    Returns
    -------
    ndarray
        Hermitian PSD matrices, shape (n_f, 6, 6), DOF order (Fx, Fy, Fz, Tx, Ty, Tz), units
        N^2/Hz, N^2 m/Hz, (N*m)^2/Hz.
    """
    f = _frequencies(f_hz)
    S = np.zeros((f.size, 6, 6), dtype=complex)
    for table, pattern in wheel_psd_terms(wheel, spin_sense):
        S += table_psd(table, f, speeds)[:, None, None] * pattern
    return S


def wheel_psd_terms(
    wheel: WheelModel, spin_sense: int = 1
) -> list[tuple[HarmonicTable, np.ndarray]]:
    """`wheel_psd` as a sum of scalar PSDs times constant matrices: ``(table, pattern)`` pairs,
    ``S(f) = sum table_psd(table, f) * pattern`` (patterns ``(6, 6)`` complex, Hermitian:
    the radial pairs with their ``+/-1j`` rotating cross terms, the axial force)."""
    s = _spin(spin_sense)
    terms = []
    for table, (i, j) in ((wheel.radial_force, (0, 1)), (wheel.radial_torque, (3, 4))):
        pattern = np.zeros((6, 6), dtype=complex)
        pattern[i, i] = pattern[j, j] = 1.0
        pattern[i, j], pattern[j, i] = 1j * s, -1j * s
        terms.append((table, pattern))
    axial = np.zeros((6, 6), dtype=complex)
    axial[2, 2] = 1.0
    terms.append((wheel.axial_force, axial))
    return terms


def wheel_bands(wheel: WheelModel, speeds: SpeedRange, spin_sense: int = 1) -> list[PowerBand]:
    """`wheel_psd` as a sum of ``f^4`` bands (`blocks.spectra.PowerBand`), one per harmonic of
    each table, 6x6 levels in the wheel frame (the same quadrature pairs)."""
    s = _spin(spin_sense)
    radial = np.array([[1.0, 1j * s], [-1j * s, 1.0]])
    out = []
    for table, rows in (
        (wheel.radial_force, [0, 1]),
        (wheel.radial_torque, [3, 4]),
        (wheel.axial_force, [2]),
    ):
        block = radial if len(rows) == 2 else np.ones((1, 1))
        for lo, hi, level in zip(*table_bands(table, speeds), strict=True):
            L = np.zeros((6, 6), dtype=complex)
            L[np.ix_(rows, rows)] = level * block
            out.append(PowerBand(float(lo), float(hi), 4, L))
    return out


def band_edges(wheel: WheelModel, speeds: SpeedRange) -> np.ndarray:
    """Sorted unique band-edge frequencies ``h R_lo / 60`` and ``h R_hi / 60`` of all harmonics, Hz.

    The PSD is discontinuous at these frequencies: put them on any integration grid.
    """
    h = np.concatenate(
        [t.h_array for t in (wheel.radial_force, wheel.axial_force, wheel.radial_torque)]
    )
    return np.unique(np.concatenate([h * speeds.lo_rpm, h * speeds.hi_rpm]) / 60.0)


def _frequencies(f_hz: np.ndarray) -> np.ndarray:
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if f.ndim != 1:
        raise DisturbanceError(f"frequencies must be a 1-D array, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise DisturbanceError("frequencies must be finite and >= 0 Hz (one-sided PSD)")
    return f


def _spin(spin_sense: int) -> int:
    if spin_sense not in (1, -1):
        raise DisturbanceError(f"spin_sense must be +1 or -1, got {spin_sense!r}")
    return int(spin_sense)
