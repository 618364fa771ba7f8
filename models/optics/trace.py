"""Sequential, coordinate-free ray trace (Redding and Breckenridge style).

Rays are points plus unit directions in the global frame. At each surface the ray is moved to the
surface's local frame, intersected (conic: closed-form quadratic root on the vertex branch,
refined by one Newton step on the implicit surface; planes: closed form), checked against the
clear aperture, reflected (r' = r - 2 (r.n) n) and moved back. The optical path (vacuum, index 1)
accumulates the geometric distances. Everything is analytic in the inputs, so complex-step
derivatives pass through (norms are written as sqrt(sum(x*x)), never abs or np.linalg.norm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from models.optics.surfaces import ConicMirror, FlatMirror, ImagePlane, Surface

__all__ = [
    "ApertureMissError",
    "NoIntersectionError",
    "OpticsError",
    "Rays",
    "SurfaceBehindError",
    "TraceResult",
    "trace",
]


class OpticsError(ValueError):
    """Invalid optical input or a failed trace; the message names the surface."""


class ApertureMissError(OpticsError):
    """A ray lands outside a surface's clear aperture."""


class NoIntersectionError(OpticsError):
    """A ray has no real intersection with a conic."""


class SurfaceBehindError(OpticsError):
    """A surface lies behind the previous one along the ray (non-positive distance)."""


@dataclass(frozen=True, eq=False)
class Rays:
    """A bundle of rays.

    Attributes
    ----------
    points : ndarray (n, 3)
        Current ray points, global frame, m.
    directions : ndarray (n, 3)
        Unit propagation directions.
    opl : ndarray (n,)
        Optical path accumulated from the ray origins, m.
    """

    points: np.ndarray
    directions: np.ndarray
    opl: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        p = np.atleast_2d(np.asarray(self.points))
        d = np.atleast_2d(np.asarray(self.directions))
        if p.shape[1:] != (3,) or d.shape != p.shape:
            raise OpticsError(
                f"rays: points and directions must both be (n, 3), got {p.shape}, {d.shape}"
            )
        d = d / np.sqrt(np.sum(d * d, axis=1))[:, None]
        opl = np.zeros(len(p)) if self.opl is None else np.asarray(self.opl)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "directions", d)
        object.__setattr__(self, "opl", opl)

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True, eq=False)
class TraceResult:
    """Ray data after every surface.

    Attributes
    ----------
    surfaces : tuple of str
        Surface names in trace order.
    points : ndarray (n_surfaces, n_rays, 3)
        Intersection points, global frame, m.
    directions : ndarray (n_surfaces, n_rays, 3)
        Directions after each surface (after reflection for mirrors).
    opl : ndarray (n_surfaces, n_rays)
        Cumulative optical path at each intersection, m.
    local_points : ndarray (n_surfaces, n_rays, 3)
        Intersection points in each surface's local frame, m.
    vignetted : dict
        Surface name -> indices of rays outside its clear aperture (only with ``on_miss="report"``).
    """

    surfaces: tuple[str, ...]
    points: np.ndarray
    directions: np.ndarray
    opl: np.ndarray
    local_points: np.ndarray
    vignetted: dict[str, np.ndarray]

    def at(self, name: str) -> int:
        """Index of a surface by name."""
        try:
            return self.surfaces.index(name)
        except ValueError:
            raise OpticsError(f"no surface named {name!r} in the trace") from None


def trace(surfaces: Sequence[Surface], rays: Rays, *, on_miss: str = "raise") -> TraceResult:
    """Trace a bundle sequentially through ``surfaces``.

    Parameters
    ----------
    surfaces : sequence of Surface
        In the order light meets them; reflection at mirrors, the last is usually an ImagePlane.
    rays : Rays
    on_miss : {"raise", "report"}
        Rays outside a clear aperture raise `ApertureMissError` (default) or are listed in
        ``TraceResult.vignetted`` and traced on.

    Raises
    ------
    NoIntersectionError, SurfaceBehindError, ApertureMissError
        Each naming the surface.
    """
    if on_miss not in ("raise", "report"):
        raise OpticsError(f"on_miss must be 'raise' or 'report', got {on_miss!r}")
    names = [s.name for s in surfaces]
    if len(set(names)) != len(names):
        raise OpticsError(f"surface names must be unique, got {names}")
    p, d, opl = rays.points, rays.directions, rays.opl
    out_p, out_d, out_opl, out_loc, vignetted = [], [], [], [], {}
    for s in surfaces:
        p, d, step, loc = _intersect_and_reflect(s, p, d)
        opl = opl + step
        radius2 = np.real(loc[:, 0] ** 2 + loc[:, 1] ** 2)
        missed = np.flatnonzero(radius2 > s.aperture_radius**2)
        if missed.size:
            if on_miss == "raise":
                worst = np.sqrt(radius2.max())
                raise ApertureMissError(
                    f"surface {s.name!r}: {missed.size} of {len(p)} rays miss the clear aperture "
                    f"(radius {s.aperture_radius:.6g} m, ray at {worst:.6g} m from the vertex)"
                )
            vignetted[s.name] = missed
        out_p.append(p)
        out_d.append(d)
        out_opl.append(opl)
        out_loc.append(loc)
    return TraceResult(
        tuple(names),
        np.array(out_p),
        np.array(out_d),
        np.array(out_opl),
        np.array(out_loc),
        vignetted,
    )


def _intersect_and_reflect(
    s: Surface, p: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rot = s.rotation
    pl = (p - s.position) @ rot
    dl = d @ rot
    if isinstance(s, ConicMirror):
        t = _conic_distance(s, pl, dl)
    elif isinstance(s, FlatMirror | ImagePlane):
        if np.any(np.abs(np.real(dl[:, 2])) < 1e-14):
            raise NoIntersectionError(f"surface {s.name!r}: rays run parallel to the plane")
        t = -pl[:, 2] / dl[:, 2]
    else:
        raise OpticsError(f"surface {s.name!r}: unsupported type {type(s).__name__}")
    if np.any(np.real(t) <= 0):
        raise SurfaceBehindError(
            f"surface {s.name!r} lies behind the previous surface along the ray "
            f"(distance {np.real(t).min():.6g} m)"
        )
    hit = pl + t[:, None] * dl
    if s.reflects:
        n = _normal(s, hit)
        dl = dl - 2.0 * np.sum(dl * n, axis=1)[:, None] * n
    return hit @ rot.T + s.position, dl @ rot.T, t, hit


def _conic_distance(s: ConicMirror, pl: np.ndarray, dl: np.ndarray) -> np.ndarray:
    """Distance to the conic along each ray: the nearest positive root on the vertex branch.

    The vertex branch is where 1 - c (1 + K) z > 0 (it holds the vertex; it excludes the far
    half of a sphere or ellipsoid and the second sheet of a hyperboloid).
    """
    c, k1 = s.curvature, 1.0 + s.conic
    w = np.array([1.0, 1.0, k1])
    a = c * np.sum(w * dl * dl, axis=1)
    b = c * np.sum(w * pl * dl, axis=1) - dl[:, 2]
    cc = c * np.sum(w * pl * pl, axis=1) - 2.0 * pl[:, 2]
    disc = b * b - a * cc
    if np.any(np.real(disc) < 0):
        raise NoIntersectionError(f"surface {s.name!r}: a ray has no real intersection")
    # numerically stable pair of roots of a t^2 + 2 b t + cc = 0
    q = -(b + np.where(np.real(b) >= 0, 1.0, -1.0) * np.sqrt(disc))
    big = np.abs(np.real(a)) > 1e-14 * np.abs(np.real(q)) + 1e-300
    roots = [
        np.where(big, q / np.where(big, a, 1.0), np.inf),
        np.where(np.real(q) != 0, cc / np.where(np.real(q) != 0, q, 1.0), np.inf),
    ]
    finite = [np.isfinite(np.real(t)) for t in roots]
    on_branch = [
        ok & (np.real(1.0 - c * k1 * (pl[:, 2] + np.where(ok, t, 0.0) * dl[:, 2])) > 0)
        for t, ok in zip(roots, finite, strict=True)
    ]
    ahead = [ok & (np.real(t) > 0) for t, ok in zip(roots, on_branch, strict=True)]
    first = ahead[0] & (~ahead[1] | (np.real(roots[0]) < np.real(roots[1])))
    t = np.where(first, roots[0], roots[1])
    found = ahead[0] | ahead[1]
    if not np.all(found):
        if np.any((on_branch[0] | on_branch[1]) & ~found):
            raise SurfaceBehindError(
                f"surface {s.name!r} lies behind the previous surface along the ray"
            )
        raise NoIntersectionError(f"surface {s.name!r}: a ray misses the conic's vertex branch")
    # one Newton step on F(p + t d) = c (w.q^2) - 2 q_z, dF/dt = grad F . d
    hit = pl + t[:, None] * dl
    f = c * np.sum(w * hit * hit, axis=1) - 2.0 * hit[:, 2]
    df = 2.0 * c * np.sum(w * hit * dl, axis=1) - 2.0 * dl[:, 2]
    return t - f / df


def _normal(s: Surface, hit: np.ndarray) -> np.ndarray:
    if isinstance(s, ConicMirror):
        c, k1 = s.curvature, 1.0 + s.conic
        g = np.column_stack([c * hit[:, 0], c * hit[:, 1], c * k1 * hit[:, 2] - 1.0])
        return g / np.sqrt(np.sum(g * g, axis=1))[:, None]
    n = np.zeros_like(hit)
    n[:, 2] = 1.0
    return n
