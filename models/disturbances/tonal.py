"""Tonal (fixed-speed) wheel disturbance: a set of sinusoids and the response variance.

At wheel speed ``R`` rpm each harmonic ``(h, C)`` is a sinusoid at ``f = h R / 60`` Hz with
amplitude ``A = C R^2``. A tone is written ``u(t) = Re(a exp(2j pi f t + j phase))`` with a complex
phasor ``a`` over the six channels (Fx, Fy, Fz, Tx, Ty, Tz): the radial pair of a wheel spinning
right-handed about +z is ``Fx = A cos(theta)``, ``Fy = A sin(theta)``, i.e. ``a = A (1, -1j s)``
with spin sense ``s`` (the same convention as `broadband`). Tones have independent random phases,
so their responses add in variance: through a frequency response ``G`` the expected variance is
``sum_i |G(f_i) a_i|^2 / 2`` (for a single channel, ``|G|^2 A^2 / 2``).

Frequency responses are any callable ``G(f_hz) -> ndarray (n_f, n_out, 6)`` (complex, evaluated at
``s = 2j pi f``), so this module does not depend on the frequency engine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from models.disturbances.assembly import WheelAssembly
from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import WheelModel

__all__ = [
    "FrequencyResponse",
    "ToneSet",
    "assembly_tones",
    "evaluate_response",
    "tonal_rms",
    "tonal_variance",
    "tone_variances",
    "wheel_tones",
]

FrequencyResponse = Callable[[np.ndarray], np.ndarray]
"""``G(f_hz) -> (n_f, n_out, 6)`` complex frequency response from the six RWA channels."""

_KINDS = ("radial_force", "axial_force", "radial_torque")


@dataclass(frozen=True)
class ToneSet:
    """Sinusoids with independent phases.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n,)
        Tone frequencies, Hz.
    phasor : ndarray, shape (n, 6)
        Complex amplitude per channel (N, N*m); ``|phasor|`` is the amplitude per channel.
    wheel : ndarray of int, shape (n,)
        Index of the wheel producing each tone (0 for a single wheel).
    kind : tuple of str
        ``radial_force``, ``axial_force`` or ``radial_torque`` per tone.
    harmonic : ndarray, shape (n,)
        Harmonic number per tone.
    """

    frequency_hz: np.ndarray
    phasor: np.ndarray
    wheel: np.ndarray
    kind: tuple[str, ...]
    harmonic: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        """Amplitude per tone and channel, shape (n, 6), N or N*m."""
        return np.abs(self.phasor)

    def variance(self) -> np.ndarray:
        """Mean square of each channel, shape (6,): ``sum_i |a_i|^2 / 2``."""
        return 0.5 * np.sum(np.abs(self.phasor) ** 2, axis=0)


def wheel_tones(wheel: WheelModel, speed_rpm: float, spin_sense: int = 1) -> ToneSet:
    """Tones of one wheel at ``speed_rpm`` in its own frame (spin axis +z).

    Raises
    ------
    DisturbanceError
        If ``speed_rpm`` is negative or not finite, or ``spin_sense`` is not +1/-1.
    """
    R = _speed(speed_rpm, "speed_rpm")
    if spin_sense not in (1, -1):
        raise DisturbanceError(f"spin_sense must be +1 or -1, got {spin_sense!r}")
    freqs, phasors, kinds, harmonics = [], [], [], []
    for kind in _KINDS:
        table = getattr(wheel, kind)
        A = table.amplitudes(R)
        a = np.zeros((A.size, 6), dtype=complex)
        if kind == "axial_force":
            a[:, 2] = A
        else:
            i = 0 if kind == "radial_force" else 3
            a[:, i] = A
            a[:, i + 1] = -1j * spin_sense * A
        freqs.append(table.frequencies(R))
        phasors.append(a)
        kinds.extend([kind] * A.size)
        harmonics.append(table.h_array)
    return ToneSet(
        frequency_hz=np.concatenate(freqs),
        phasor=np.concatenate(phasors),
        wheel=np.zeros(len(kinds), dtype=int),
        kind=tuple(kinds),
        harmonic=np.concatenate(harmonics),
    )


def assembly_tones(assembly: WheelAssembly, speed_rpm: float | Sequence[float]) -> ToneSet:
    """Tones of all wheels in the body frame at the RWA node.

    Parameters
    ----------
    assembly : WheelAssembly
        The wheels and their mounts.
    speed_rpm : float or sequence of float
        One speed for all wheels, or one per wheel, rpm (>= 0).
    """
    if np.ndim(speed_rpm) > 0 and np.size(speed_rpm) != assembly.n_wheels:
        raise DisturbanceError(
            f"speed_rpm needs 1 or {assembly.n_wheels} values, got {np.size(speed_rpm)}"
        )
    speeds = np.broadcast_to(np.asarray(speed_rpm, dtype=float), (assembly.n_wheels,))
    sets = []
    for w, (mount, R) in enumerate(zip(assembly.mounts, speeds, strict=True)):
        t = wheel_tones(assembly.wheel, float(R), mount.spin_sense)
        sets.append((t, w, t.phasor @ mount.transform.T))
    return ToneSet(
        frequency_hz=np.concatenate([t.frequency_hz for t, _, _ in sets]),
        phasor=np.concatenate([p for _, _, p in sets]),
        wheel=np.concatenate([np.full(t.frequency_hz.size, w) for t, w, _ in sets]),
        kind=tuple(k for t, _, _ in sets for k in t.kind),
        harmonic=np.concatenate([t.harmonic for t, _, _ in sets]),
    )


def tone_variances(G: FrequencyResponse, tones: ToneSet) -> np.ndarray:
    """Variance contributed by each tone to each output, shape (n_tones, n_out)."""
    Gf = evaluate_response(G, tones.frequency_hz)
    y = np.einsum("tok,tk->to", Gf, tones.phasor)
    return 0.5 * np.abs(y) ** 2


def tonal_variance(G: FrequencyResponse, tones: ToneSet) -> np.ndarray:
    """Expected output variance ``sum_i |G(f_i) a_i|^2 / 2`` (random phases), shape (n_out,)."""
    return tone_variances(G, tones).sum(axis=0)


def tonal_rms(G: FrequencyResponse, tones: ToneSet) -> np.ndarray:
    """Output RMS under the tones, shape (n_out,)."""
    return np.sqrt(tonal_variance(G, tones))


def evaluate_response(G: FrequencyResponse, f_hz: np.ndarray) -> np.ndarray:
    """Call ``G`` on ``f_hz`` and check it returns finite values of shape (n_f, n_out, 6)."""
    f = np.asarray(f_hz, dtype=float)
    Gf = np.asarray(G(f))
    if Gf.ndim != 3 or Gf.shape[0] != f.size or Gf.shape[2] != 6:
        raise DisturbanceError(
            f"frequency response must return shape (n_f={f.size}, n_out, 6), got {Gf.shape}"
        )
    if not np.all(np.isfinite(Gf)):
        raise DisturbanceError("frequency response returned non-finite values")
    return Gf


def _speed(value: float, name: str) -> float:
    R = float(value)
    if not math.isfinite(R) or R < 0.0:
        raise DisturbanceError(f"{name} must be a finite speed >= 0 rpm, got {value!r}")
    return R
