"""Reaction-wheel assembly: several wheels at one node, their PSDs rotated into the body frame.

Each wheel has a mount: a rotation ``R`` whose columns are the wheel-frame axes (x, y, spin z)
expressed in the body frame, a spin sense, and an optional offset ``r`` of the wheel centre from
the RWA node (default zero, i.e. offsets neglected). The wheel's forces and torques at the node are
``[F; T]_body = T_w [F; T]_wheel`` with ``T_w = [[R, 0], [skew(r) R, R]]`` (``r x F`` moment).
Wheels are independent, so the body-frame PSD at the RWA node is ``sum_w T_w S_w T_w^T``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from blocks.spectra import PowerBand
from models.disturbances.broadband import (
    SpeedRange,
    band_edges,
    table_psd,
    wheel_bands,
    wheel_psd,
    wheel_psd_terms,
)
from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import WheelModel, ithaco_e_wheel

__all__ = [
    "MAGIC_CONE_ANGLE_DEG",
    "WheelAssembly",
    "WheelMount",
    "orthogonal_mounts",
    "pyramid_mounts",
]

MAGIC_CONE_ANGLE_DEG = math.degrees(math.acos(1.0 / math.sqrt(3.0)))
"""Cone half-angle (54.7356 deg) at which three pyramid spin axes are mutually orthogonal."""

_ROTATION_TOL = 1e-9


@dataclass(frozen=True)
class WheelMount:
    """Orientation, spin sense and offset of one wheel in the body frame.

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        Proper rotation; column k is wheel axis k (x, y, spin z) in body coordinates.
    spin_sense : {+1, -1}
        +1: the wheel spins right-handed about its spin axis (+z of the wheel frame).
    offset_m : ndarray, shape (3,)
        Wheel centre minus RWA node position, body frame, m (default zero: neglected).
    """

    rotation: np.ndarray
    spin_sense: int = 1
    offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        R = np.asarray(self.rotation, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise DisturbanceError(f"WheelMount.rotation must be a finite 3x3 matrix, got {R!r}")
        if np.max(np.abs(R.T @ R - np.eye(3))) > _ROTATION_TOL or np.linalg.det(R) < 0.0:
            raise DisturbanceError(
                "WheelMount.rotation is not a rotation (needs R^T R = I and det R = +1), got "
                f"{R.tolist()}"
            )
        r = np.asarray(self.offset_m, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise DisturbanceError(f"WheelMount.offset_m must be 3 finite numbers, got {r!r}")
        if self.spin_sense not in (1, -1):
            raise DisturbanceError(f"WheelMount.spin_sense must be +1 or -1, got {self.spin_sense}")
        R.flags.writeable = False
        r.flags.writeable = False
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "offset_m", r)

    @property
    def spin_axis(self) -> np.ndarray:
        """Unit spin axis in the body frame."""
        return self.rotation[:, 2]

    @property
    def transform(self) -> np.ndarray:
        """6x6 map from wheel-frame (F, T) to body-frame (F, T) at the RWA node."""
        R = self.rotation
        x, y, z = self.offset_m
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        T = np.zeros((6, 6))
        T[:3, :3] = R
        T[3:, 3:] = R
        T[3:, :3] = skew @ R
        return T


def orthogonal_mounts() -> tuple[WheelMount, WheelMount, WheelMount]:
    """Three wheels with spin axes along body x, y and z (the default; thesis Fig. 5-3)."""
    perm = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return (WheelMount(perm), WheelMount(perm.T), WheelMount(np.eye(3)))


def pyramid_mounts(
    n_wheels: int = 3, cone_angle_deg: float = MAGIC_CONE_ANGLE_DEG, azimuth0_deg: float = 0.0
) -> tuple[WheelMount, ...]:
    """Wheels on a pyramid about body +z.

    Spin axis k is ``(sin a cos p_k, sin a sin p_k, cos a)`` with cone half-angle ``a`` and
    azimuth ``p_k = azimuth0 + 360 k / n_wheels`` deg. The wheel x axis is the azimuthal direction.
    With 3 wheels and the default ``a`` = 54.7356 deg the spin axes are mutually orthogonal.
    """
    if not isinstance(n_wheels, int) or n_wheels < 1:
        raise DisturbanceError(f"n_wheels must be a positive integer, got {n_wheels!r}")
    if not 0.0 <= cone_angle_deg <= 180.0:
        raise DisturbanceError(f"cone_angle_deg must be in [0, 180], got {cone_angle_deg}")
    a = math.radians(cone_angle_deg)
    mounts = []
    for k in range(n_wheels):
        p = math.radians(azimuth0_deg) + 2.0 * math.pi * k / n_wheels
        spin = np.array([math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), math.cos(a)])
        ex = np.array([-math.sin(p), math.cos(p), 0.0])
        mounts.append(WheelMount(np.column_stack([ex, np.cross(spin, ex), spin])))
    return tuple(mounts)


@dataclass(frozen=True)
class WheelAssembly:
    """Independent reaction wheels of one model at the RWA node.

    Attributes
    ----------
    wheel : WheelModel
        Harmonic model shared by all wheels (default: Ithaco E-wheel).
    mounts : tuple of WheelMount
        One mount per wheel (default: three orthogonal wheels along the body axes).
    speeds : SpeedRange
        Speed distribution of every wheel (default uniform 0-3000 rpm, thesis 5.1).
    wheel_mass_kg : float
        Mass of one wheel, kg (thesis Table 3.3: 10.8; the NEXUS E-wheel data says 10.6). Used by
        the structural model, not by the disturbance spectra.
    """

    wheel: WheelModel = field(default_factory=ithaco_e_wheel)
    mounts: tuple[WheelMount, ...] = field(default_factory=orthogonal_mounts)
    speeds: SpeedRange = field(default_factory=SpeedRange)
    wheel_mass_kg: float = 10.8

    def __post_init__(self) -> None:
        object.__setattr__(self, "mounts", tuple(self.mounts))
        if not self.mounts:
            raise DisturbanceError("WheelAssembly.mounts is empty")
        for i, m in enumerate(self.mounts):
            if not isinstance(m, WheelMount):
                raise DisturbanceError(f"WheelAssembly.mounts[{i}] must be a WheelMount, got {m!r}")
        if not isinstance(self.speeds, SpeedRange):
            raise DisturbanceError(
                f"WheelAssembly.speeds must be a SpeedRange, got {self.speeds!r}"
            )
        if not (math.isfinite(self.wheel_mass_kg) and self.wheel_mass_kg > 0.0):
            raise DisturbanceError(
                f"WheelAssembly.wheel_mass_kg must be > 0, got {self.wheel_mass_kg}"
            )

    @property
    def n_wheels(self) -> int:
        """Number of wheels."""
        return len(self.mounts)

    @property
    def total_mass_kg(self) -> float:
        """Mass of all wheels, kg."""
        return self.n_wheels * self.wheel_mass_kg

    def wheel_psds(self, f_hz: np.ndarray) -> np.ndarray:
        """Each wheel's 6x6 PSD in the body frame at the RWA node, shape (n_wheels, n_f, 6, 6)."""
        out = []
        for m in self.mounts:
            S = wheel_psd(self.wheel, f_hz, self.speeds, m.spin_sense)
            T = m.transform
            out.append(T @ S @ T.T)
        return np.stack(out)

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """One-sided 6x6 body-frame PSD at the RWA node, shape (n_f, 6, 6), summed over wheels.

        DOF order (Fx, Fy, Fz, Tx, Ty, Tz); convention ``S_ij = E[U_i U_j^*]`` (see `broadband`).
        """
        f = np.asarray(f_hz, dtype=float)
        S = np.zeros((f.size, 6, 6), dtype=complex)
        patterns: dict[int, np.ndarray] = {}  # per table: its pattern summed over the mounts
        tables = {}
        for m in self.mounts:
            T = m.transform
            for table, pattern in wheel_psd_terms(self.wheel, m.spin_sense):
                tables[id(table)] = table
                patterns[id(table)] = patterns.get(id(table), 0.0) + T @ pattern @ T.T
        for key, table in tables.items():  # the wheels are identical: one scalar PSD per table
            S += table_psd(table, f, self.speeds)[:, None, None] * patterns[key]
        return S

    def power_bands(self) -> tuple[PowerBand, ...]:
        """`psd` as an exact sum of ``K f^4`` bands (`blocks.spectra.PowerBand`), body frame:
        each wheel's bands rotated (``T_w L T_w^T``), bands with equal edges summed."""
        merged: dict[tuple[float, float], np.ndarray] = {}
        for m in self.mounts:
            T = m.transform
            for b in wheel_bands(self.wheel, self.speeds, m.spin_sense):
                key = (b.lo_hz, b.hi_hz)
                merged[key] = merged.get(key, 0) + T @ b.level @ T.T
        return tuple(PowerBand(lo, hi, 4, L) for (lo, hi), L in sorted(merged.items()))

    def band_edges(self) -> np.ndarray:
        """Frequencies (Hz) where the PSD is discontinuous; put them on integration grids."""
        return band_edges(self.wheel, self.speeds)
