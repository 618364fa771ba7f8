"""Generic filter blocks: RWA isolator, optical control, sensor-noise shaping (thesis 5.2, 6.1-6.2).

Frequencies are in Hz in the parameters; transfer functions use s in rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from blocks import BlockError, ChannelFilter, FunctionSpectrum, Port, SourceBlock

__all__ = ["Isolator", "OpticalControl", "sensor_noise", "sensor_noise_psd"]

TWO_PI = 2.0 * np.pi


class Isolator(ChannelFilter):
    """Second-order low-pass per channel (thesis eq. 6.1).

    ``G(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)`` with ``wn = 2 pi corner_hz``.
    Parameters: ``corner_hz`` (nominal 10 Hz), ``damping`` (nominal 0.4).
    """

    def __init__(
        self,
        name: str,
        port_in: Port,
        port_out: Port,
        corner_hz: float = 10.0,
        damping: float = 0.4,
    ) -> None:
        super().__init__(name, port_in, port_out, {"corner_hz": corner_hz, "damping": damping})

    def _validate(self, params: dict[str, float]) -> None:
        if not params["corner_hz"] > 0:
            raise BlockError(
                f"isolator {self.name!r}: corner_hz must be > 0, got {params['corner_hz']}"
            )
        if not params["damping"] > 0:
            raise BlockError(
                f"isolator {self.name!r}: damping must be > 0, got {params['damping']}"
            )

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        wn, z = TWO_PI * self._parameters["corner_hz"], self._parameters["damping"]
        return np.array([wn**2]), np.array([1.0, 2 * z * wn, wn**2])

    def coefficient_derivatives(self, parameter: str) -> tuple[np.ndarray, np.ndarray]:
        wn, z = TWO_PI * self._parameters["corner_hz"], self._parameters["damping"]
        if parameter == "corner_hz":
            return np.array([2 * wn * TWO_PI]), np.array([0.0, 2 * z * TWO_PI, 2 * wn * TWO_PI])
        return np.array([0.0]), np.array([0.0, 2 * wn, 0.0])


class OpticalControl(ChannelFilter):
    """First-order high-pass per channel (thesis eq. 6.2): ``G(s) = s / (s + 2 pi bandwidth_hz)``.

    Parameter: ``bandwidth_hz`` (nominal 100 Hz), the -3 dB corner.
    """

    def __init__(
        self, name: str, port_in: Port, port_out: Port, bandwidth_hz: float = 100.0
    ) -> None:
        super().__init__(name, port_in, port_out, {"bandwidth_hz": bandwidth_hz})

    def _validate(self, params: dict[str, float]) -> None:
        if not params["bandwidth_hz"] > 0:
            raise BlockError(
                f"optical control {self.name!r}: bandwidth_hz must be > 0, got "
                f"{params['bandwidth_hz']}"
            )

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([1.0, 0.0]), np.array([1.0, TWO_PI * self._parameters["bandwidth_hz"]])

    def coefficient_derivatives(self, parameter: str) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0, 0.0]), np.array([0.0, TWO_PI])


def sensor_noise_psd(f_hz: np.ndarray, rms: np.ndarray, corner_hz: float) -> np.ndarray:
    """One-sided PSD per Hz of first-order low-pass noise with a given RMS per channel.

    ``S_i(f) = 4 rms_i^2 a / (w^2 + a^2)``, ``a = 2 pi corner_hz``, ``w = 2 pi f``, whose integral
    over ``f >= 0`` is ``rms_i^2``. Returns diagonal matrices ``(n_freq, n, n)``.
    """
    a = TWO_PI * corner_hz
    w = TWO_PI * np.asarray(f_hz)
    levels = 4.0 * np.asarray(rms) ** 2 * a / (w[:, None] ** 2 + a**2)
    S = np.zeros((w.size, levels.shape[1], levels.shape[1]), dtype=complex)
    i = np.arange(levels.shape[1])
    S[:, i, i] = levels
    return S


def sensor_noise(
    name: str,
    port: Port,
    rms: Sequence[float],
    corner_hz: float,
    level: float = 1.0,
) -> SourceBlock:
    """Sensor noise: low-pass filtered white noise whose RMS per channel is ``level * rms``.

    The shaping filter per channel is ``G(s) = c a / (s + a)`` with ``a = 2 pi corner_hz`` and
    ``c = 2 rms / sqrt(a)``, driven by unit white noise of one-sided PSD 1 per Hz: its output
    variance over the infinite band is exactly ``rms^2`` (thesis eq. 5.10-5.13 with this
    project's one-sided PSD convention; the thesis sets ``a`` from the optical-control
    bandwidth and ``rms`` to half the requirement).

    Parameters
    ----------
    name : str
    port : Port
        Output port (e.g. the 15 performance signals).
    rms : sequence of float
        Nominal RMS per channel, in the port's units.
    corner_hz : float
        Low-pass corner, Hz (perturbable).
    level : float
        Scale factor on every RMS (perturbable; 1 = nominal).
    """
    rms_arr = np.asarray(rms, dtype=float)
    if rms_arr.shape != (port.size,):
        raise BlockError(
            f"sensor noise {name!r}: {rms_arr.size} RMS values for "
            f"{port.size} signals of port {port.name!r}"
        )
    if np.any(rms_arr < 0) or not np.all(np.isfinite(rms_arr)):
        raise BlockError(f"sensor noise {name!r}: RMS values must be finite and >= 0")
    if not corner_hz > 0:
        raise BlockError(f"sensor noise {name!r}: corner_hz must be > 0, got {corner_hz}")
    if not level >= 0:
        raise BlockError(f"sensor noise {name!r}: level must be >= 0, got {level}")
    scaled = level * rms_arr
    a = TWO_PI * corner_hz
    c = 2.0 * scaled / np.sqrt(a)
    n = port.size
    shaping = (-a * np.eye(n), np.diag(c * a), np.eye(n), np.zeros((n, n)))
    spectrum = FunctionSpectrum(lambda f: sensor_noise_psd(f, scaled, corner_hz), n)

    def rebuild(params: dict[str, float]) -> SourceBlock:
        return sensor_noise(name, port, rms, params["corner_hz"], params["level"])

    return SourceBlock(
        name,
        port,
        spectrum,
        shaping,
        parameters={"corner_hz": corner_hz, "level": level},
        rebuild=rebuild,
    )
