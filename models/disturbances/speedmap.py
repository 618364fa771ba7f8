"""Speed-resolved analysis: output RMS versus wheel speed (a speed map or "waterfall").

All wheels run at the same speed ``R`` (their phases independent); for each speed on a grid the
tonal variance of every output is computed (`tonal`), with each tone's contribution kept so the
map can be drawn as a waterfall (frequency versus speed). The speed ranges where the RMS peaks are
those to avoid. Averaging the variance over a uniform speed distribution recovers the broadband
variance (`SpeedMap.mean_variance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.disturbances.assembly import WheelAssembly
from models.disturbances.broadband import SpeedRange
from models.disturbances.errors import DisturbanceError
from models.disturbances.tonal import FrequencyResponse, assembly_tones, evaluate_response

__all__ = ["SpeedMap", "speed_map"]


@dataclass(frozen=True)
class SpeedMap:
    """Output variance versus wheel speed.

    Attributes
    ----------
    speeds_rpm : ndarray, shape (n_s,)
        Wheel speeds, rpm (increasing).
    tone_frequency_hz : ndarray, shape (n_s, n_tones)
        Frequency of every tone at every speed, Hz.
    tone_variance : ndarray, shape (n_s, n_tones, n_out)
        Variance of every output due to every tone (output units squared).
    tone_wheel : ndarray of int, shape (n_tones,)
        Wheel producing each tone.
    """

    speeds_rpm: np.ndarray
    tone_frequency_hz: np.ndarray
    tone_variance: np.ndarray
    tone_wheel: np.ndarray

    @property
    def variance(self) -> np.ndarray:
        """Output variance at each speed, shape (n_s, n_out)."""
        return self.tone_variance.sum(axis=1)

    @property
    def rms(self) -> np.ndarray:
        """Output RMS at each speed, shape (n_s, n_out)."""
        return np.sqrt(self.variance)

    def wheel_variance(self) -> np.ndarray:
        """Variance per wheel, shape (n_s, n_wheels, n_out) (wheels add in variance)."""
        n_w = int(self.tone_wheel.max()) + 1
        return np.stack(
            [self.tone_variance[:, self.tone_wheel == w].sum(axis=1) for w in range(n_w)], axis=1
        )

    def mean_variance(self, speeds: SpeedRange) -> np.ndarray:
        """Variance averaged over a uniform speed distribution (trapezoid rule), shape (n_out,).

        The grid must cover ``speeds``; only the points inside it are used, so include its ends.
        """
        R = self.speeds_rpm
        keep = (speeds.lo_rpm <= R) & (speeds.hi_rpm >= R)
        if R[keep].size < 2 or R[keep][0] > speeds.lo_rpm or R[keep][-1] < speeds.hi_rpm:
            raise DisturbanceError(
                f"speed grid [{R[0]}, {R[-1]}] rpm must include the range ends "
                f"{speeds.lo_rpm} and {speeds.hi_rpm} rpm"
            )
        return np.trapezoid(self.variance[keep], R[keep], axis=0) / speeds.width_rpm


def speed_map(G: FrequencyResponse, assembly: WheelAssembly, speeds_rpm: np.ndarray) -> SpeedMap:
    """Tonal output variance on a grid of wheel speeds.

    Parameters
    ----------
    G : callable
        ``G(f_hz) -> (n_f, n_out, 6)`` frequency response from the RWA node (body frame).
    assembly : WheelAssembly
        Wheels and mounts.
    speeds_rpm : array_like
        Increasing speeds >= 0, rpm (e.g. ``np.linspace(0, 3000, 601)``).
    """
    R = np.asarray(speeds_rpm, dtype=float)
    if R.ndim != 1 or R.size == 0 or not np.all(np.isfinite(R)):
        raise DisturbanceError(f"speeds_rpm must be a non-empty 1-D finite array, got {R!r}")
    if np.any(R < 0.0):
        raise DisturbanceError(f"speeds_rpm must be >= 0 rpm, got min {R.min()}")
    if np.any(np.diff(R) <= 0.0):
        raise DisturbanceError("speeds_rpm must be strictly increasing")
    unit = assembly_tones(assembly, 1.0)  # frequency scales as R, amplitude as R^2
    freqs = R[:, None] * unit.frequency_hz
    phasors = (R**2)[:, None, None] * unit.phasor
    unique, inverse = np.unique(freqs, return_inverse=True)
    table = evaluate_response(G, unique)
    Gf = table[inverse.reshape(freqs.shape)]
    y = np.einsum("stok,stk->sto", Gf, phasors)
    return SpeedMap(
        speeds_rpm=R,
        tone_frequency_hz=freqs,
        tone_variance=0.5 * np.abs(y) ** 2,
        tone_wheel=unit.wheel,
    )
