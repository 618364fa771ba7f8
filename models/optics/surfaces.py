"""Optical surfaces with a pose in the global frame.

Each surface has a local frame given by ``position`` (its vertex, m, global frame) and
``rotation`` (3 x 3; its columns are the local x, y, z axes expressed in global coordinates).
The local z axis is the surface axis: a conic's centre of curvature lies at ``+roc`` along local z,
a flat mirror and the image plane lie in the local x-y plane. Poses may hold complex numbers
(complex-step differentiation); every operation here is analytic in them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "ConicMirror",
    "FlatMirror",
    "ImagePlane",
    "Surface",
    "frame_from_normal",
    "perturb",
    "rotation_from_vector",
]


@dataclass(frozen=True, eq=False)
class Surface:
    """Base class: a named surface with a pose and a circular clear aperture.

    Attributes
    ----------
    name : str
        Unique name, used in error messages and sensitivity tables.
    position : ndarray (3,)
        Vertex in the global frame, m.
    rotation : ndarray (3, 3)
        Columns are the local x, y, z axes in global coordinates (proper rotation).
    aperture_radius : float
        Clear-aperture radius in the local x-y plane, m (``inf`` for none).
    """

    name: str
    position: np.ndarray
    rotation: np.ndarray
    aperture_radius: float = np.inf

    reflects = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position))
        object.__setattr__(self, "rotation", np.asarray(self.rotation))
        if self.position.shape != (3,):
            raise ValueError(f"surface {self.name!r}: position must have shape (3,)")
        if self.rotation.shape != (3, 3):
            raise ValueError(f"surface {self.name!r}: rotation must have shape (3, 3)")
        if not self.aperture_radius > 0:
            raise ValueError(
                f"surface {self.name!r}: aperture_radius must be > 0, got {self.aperture_radius}"
            )
        r = self.rotation.real
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise ValueError(f"surface {self.name!r}: rotation must be a proper rotation matrix")

    @property
    def normal_axis(self) -> np.ndarray:
        """Local z axis in global coordinates."""
        return self.rotation[:, 2]

    def with_pose(self, position: np.ndarray, rotation: np.ndarray) -> Surface:
        """A copy with a new pose."""
        return replace(self, position=position, rotation=rotation)


@dataclass(frozen=True, eq=False)
class ConicMirror(Surface):
    """Conic of revolution: c (x^2 + y^2 + (1 + K) z^2) - 2 z = 0 in the local frame.

    Attributes
    ----------
    roc : float
        Vertex radius of curvature, m; positive when the centre of curvature is at +z local
        (concave toward +z).
    conic : float
        Conic constant K (0 sphere, -1 paraboloid).
    """

    roc: float = np.inf
    conic: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.roc == 0 or not np.isfinite(self.conic):
            raise ValueError(
                f"surface {self.name!r}: roc must be non-zero and conic finite, "
                f"got roc={self.roc}, conic={self.conic}"
            )

    @property
    def curvature(self) -> float:
        """Vertex curvature 1/roc, 1/m."""
        return 1.0 / self.roc


@dataclass(frozen=True, eq=False)
class FlatMirror(Surface):
    """Plane mirror in the local x-y plane."""


@dataclass(frozen=True, eq=False)
class ImagePlane(Surface):
    """Detector plane in the local x-y plane; rays stop here, nothing is reflected.

    Its local x and y axes are the axes of beam shear and wavefront tilt; local z should be the
    nominal propagation direction of the arriving beam.
    """

    reflects = False


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]], dtype=v.dtype)


def rotation_from_vector(theta: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``theta`` (rad, right-handed, global axes).

    Rodrigues' formula written without ``abs`` or ``norm`` so that complex ``theta`` (complex
    step) gives the analytic continuation; for tiny angles a series replaces the ratios.
    """
    theta = np.asarray(theta)
    k = _skew(theta)
    a2 = np.sum(theta * theta)
    if abs(a2) < 1e-12:
        s = 1.0 - a2 / 6.0 + a2 * a2 / 120.0
        c = 0.5 - a2 / 24.0 + a2 * a2 / 720.0
    else:
        a = np.sqrt(a2)
        s = np.sin(a) / a
        c = (1.0 - np.cos(a)) / a2
    return np.eye(3) + s * k + c * (k @ k)


def frame_from_normal(normal: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Rotation whose local z is ``normal`` and local x is ``x_hint`` made orthogonal to it."""
    z = np.asarray(normal, dtype=float)
    z = z / np.sqrt(z @ z)
    x = np.asarray(x_hint, dtype=float)
    x = x - (x @ z) * z
    if x @ x < 1e-20:
        raise ValueError(f"x_hint {x_hint} is parallel to normal {normal}")
    x = x / np.sqrt(x @ x)
    return np.column_stack([x, np.cross(z, x), z])


def perturb(surface: Surface, dof: np.ndarray, pivot: np.ndarray) -> Surface:
    """Rigid-body motion of a surface by 6 DOF about ``pivot``.

    Parameters
    ----------
    surface : Surface
    dof : array (6,)
        (x, y, z, rx, ry, rz): translation of the pivot, m, then a right-handed rotation vector
        about the global axes through the pivot, rad.
    pivot : array (3,)
        Point of the body the DOF refer to (its critical node), global frame, m.

    Returns
    -------
    Surface
        position' = pivot + t + R (position - pivot), rotation' = R rotation.
    """
    dof = np.asarray(dof)
    if dof.shape != (6,):
        raise ValueError(f"surface {surface.name!r}: dof must have shape (6,), got {dof.shape}")
    pivot = np.asarray(pivot, dtype=float)
    r = rotation_from_vector(dof[3:])
    position = pivot + dof[:3] + r @ (surface.position - pivot)
    return surface.with_pose(position, r @ surface.rotation)
