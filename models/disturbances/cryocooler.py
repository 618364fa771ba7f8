"""Cryocooler disturbance (thesis 8.1.2 future work): tonal lines at a drive frequency and its
harmonics, along the compressor axis.

A linear compressor driven at ``f_d`` exerts on its mount a force along its axis ``e`` made of
sinusoids at the harmonics ``h f_d`` (h = 1, 2, ...) with amplitudes ``A_h`` (N); the harmonics
have independent random phases, so each is a spectral line of power ``P_h = A_h^2 e e^T / 2``
(`blocks.spectra.LineSpectrum`), whose response variance the engine computes exactly.

When the drive frequency is only known to lie in ``f_d (1 +- spread)`` (uniformly), the h-th
line is spread uniformly over ``h f_d (1 +- spread)``: a density ``P_h / (2 spread h f_d)`` on
that band (the same model as the wheels' speed range, `models.disturbances.broadband`), with the
band edges as breakpoints of the grid. The six channels are the loads at the mount node (Fx, Fy,
Fz, Tx, Ty, Tz; the torques are zero for a mount at the node).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks import FunctionSpectrum, LineSpectrum, Port, PowerBand, SourceBlock, Spectrum
from models.disturbances.errors import DisturbanceError
from models.dof import LOAD_LABELS, LOAD_UNITS

__all__ = ["Cryocooler", "cryocooler_source"]


@dataclass(frozen=True)
class Cryocooler:
    """A cryocooler compressor: drive frequency, harmonic amplitudes, force axis.

    Attributes
    ----------
    drive_hz : float
        Drive frequency ``f_d``, Hz (> 0).
    amplitudes_n : tuple of float
        Force amplitude of harmonics 1, 2, ... of the drive, N (>= 0).
    axis : tuple of 3 float
        Direction of the force in the global frame (normalised here).
    drive_spread : float
        Relative half-width of the uncertainty of the drive frequency, in [0, 1): 0 (default)
        gives exact tones, a positive value the broadband spectrum.
    """

    drive_hz: float = 40.0
    amplitudes_n: tuple[float, ...] = (0.1, 0.03, 0.01)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    drive_spread: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.drive_hz) and self.drive_hz > 0):
            raise DisturbanceError(f"drive_hz must be finite and > 0 Hz, got {self.drive_hz}")
        amps = tuple(float(a) for a in self.amplitudes_n)
        if not amps or not all(math.isfinite(a) and a >= 0 for a in amps):
            raise DisturbanceError(f"amplitudes_n must be finite and >= 0 N, got {amps}")
        axis = np.asarray(self.axis, dtype=float)
        norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
        if not (math.isfinite(norm) and norm > 0):
            raise DisturbanceError(f"axis must be a non-zero 3-vector, got {self.axis}")
        if not 0 <= self.drive_spread < 1:
            raise DisturbanceError(f"drive_spread must be in [0, 1), got {self.drive_spread}")
        object.__setattr__(self, "amplitudes_n", amps)
        object.__setattr__(self, "axis", tuple(float(v) for v in axis / norm))

    @property
    def harmonics_hz(self) -> np.ndarray:
        """Nominal frequencies ``h f_d`` of the harmonics, Hz."""
        return self.drive_hz * np.arange(1, len(self.amplitudes_n) + 1)

    def line_powers(self) -> np.ndarray:
        """``(n_harmonics, 6, 6)`` power ``A_h^2 e e^T / 2`` of each harmonic, N^2."""
        e = np.concatenate([self.axis, np.zeros(3)])
        return np.square(self.amplitudes_n)[:, None, None] / 2 * np.outer(e, e)[None]

    def spectrum(self) -> Spectrum:
        """The lines (``drive_spread == 0``) or their uniformly spread density, per Hz."""
        if self.drive_spread == 0:
            return LineSpectrum(self.harmonics_hz, self.line_powers())
        lo = self.harmonics_hz * (1 - self.drive_spread)
        hi = self.harmonics_hz * (1 + self.drive_spread)
        density = self.line_powers() / (hi - lo)[:, None, None]

        def psd(f: np.ndarray) -> np.ndarray:
            inside = (f[:, None] >= lo[None]) & (f[:, None] <= hi[None])
            return np.tensordot(inside.astype(float), density, axes=(1, 0)).astype(complex)

        bands = [
            PowerBand(float(a), float(b), 0, d) for a, b, d in zip(lo, hi, density, strict=True)
        ]
        return FunctionSpectrum(
            psd, 6, [*lo, *hi], (float(lo.min()), float(hi.max())), power_bands=bands
        )


def cryocooler_source(name: str, cryocooler: Cryocooler, port: str = "loads") -> SourceBlock:
    """The cryocooler as a source block with perturbable ``drive_hz`` and ``amplitude_<h>``.

    Parameters
    ----------
    name : str
        Block name.
    cryocooler : Cryocooler
    port : str
        Name of its output port (6 loads, ``Fx .. Tz`` in N and N m).
    """
    params = {"drive_hz": cryocooler.drive_hz}
    params |= {f"amplitude_{h}": a for h, a in enumerate(cryocooler.amplitudes_n, start=1)}

    def rebuild(p: dict[str, float]) -> SourceBlock:
        amps = tuple(p[f"amplitude_{h}"] for h in range(1, len(cryocooler.amplitudes_n) + 1))
        return cryocooler_source(name, _replace(cryocooler, p["drive_hz"], amps), port)

    return SourceBlock(
        name,
        Port(port, LOAD_LABELS, LOAD_UNITS),
        cryocooler.spectrum(),
        parameters=params,
        rebuild=rebuild,
    )


def _replace(c: Cryocooler, drive_hz: float, amplitudes: Sequence[float]) -> Cryocooler:
    return Cryocooler(drive_hz, tuple(amplitudes), c.axis, c.drive_spread)
