"""Mirror meshes of the TPF SCI collectors (thesis section 3.2, Tables 3.3-3.4, Fig. 3-5).

Grid points follow the thesis's MATLAB algorithm for the upper-right quadrant: with
``r = D / 2``, ``dr = r / res`` and ``thstep = pi / (2 res)``, "spoke" n (n = 0 .. res - 1) is the
straight line from ``(n dr, 0)`` to the rim point at angle ``pi/2 - n thstep``, divided into
``res - n`` equal edges. The extracted thesis code stops at n = res - 1 and so never produces the
rim point ``(r, 0)`` (its formula is 0/0 there); we add it as spoke n = res (a single point), so
that the x radius has ``res`` edges as the text states. The quadrant is reflected about the y axis
and the half disc about the x axis, shared points are merged (no duplicates).

Elements: between spokes n and n+1 lie ``res - n - 1`` quadrilaterals and one triangle at the rim,
the thesis's CQUAD8/CTRIA6 pattern. We use linear (4- and 3-node) flat shells on the same corner
nodes (no mid-side nodes); the mesh rim is a regular ``4 res``-gon.

Surface: z from the conic sag (thesis eq. 3.1), ``z(r) = c r^2 / (1 + sqrt(1 - (1 + K) c^2 r^2))``
with ``c = 1 / R``, in the mirror's local frame whose +z is the mirror's facing direction. The
primary faces +z (toward the star; R > 0 so it is concave toward +z); the secondary faces -z
(toward the primary; its local frame is the global one rotated 180 deg about x, and R < 0 makes it
convex toward the primary). Node 0 of every mesh is the vertex (the critical node).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpf_sci.design.vector import DesignError

__all__ = ["MirrorMesh", "conic_sag", "mirror_mesh", "quadrant_grid_points"]


def quadrant_grid_points(diameter: float, res: int) -> np.ndarray:
    """Grid points of the upper-right quadrant, in the thesis's order, plus ``(r, 0)`` last.

    Parameters
    ----------
    diameter : float
        Mirror diameter D, m.
    res : int
        Mesh resolution: element edges along each axis radius (>= 1).

    Returns
    -------
    ndarray, shape (res (res + 1) / 2 + res + 1, 2)
        x, y of the points, m (spoke n = 0 .. res, point m = 0 .. res - n along the spoke).
    """
    _check_mesh_input(diameter, res)
    r = diameter / 2.0
    thstep = np.pi / 2.0 / res
    dr = r / res
    points = []
    for n in range(res):
        th = np.pi / 2.0 - thstep * n
        dx = (r * np.cos(th) - dr * n) / (res - n)
        dy = (r * np.sin(th)) / (res - n)
        for m in range(res - n + 1):
            points.append((dx * m + n * dr, dy * m))
    points.append((r, 0.0))
    return np.array(points)


def conic_sag(r: np.ndarray, roc: float, conic: float, name: str = "roc") -> np.ndarray:
    """Conic sag z(r) of thesis eq. 3.1, m (positive toward the centre of curvature if R > 0).

    Raises `DesignError` naming ``name`` if the aperture exceeds the conic's domain.
    """
    c = 1.0 / roc
    arg = 1.0 - (1.0 + conic) * c**2 * np.asarray(r, dtype=float) ** 2
    if np.any(arg < 0.0):
        raise DesignError(
            f"{name}={roc} with conic {conic} is undefined at radius {float(np.max(r))} m "
            "(1 - (1 + K) c^2 r^2 < 0)"
        )
    return c * np.asarray(r) ** 2 / (1.0 + np.sqrt(arg))


@dataclass(frozen=True)
class MirrorMesh:
    """A mirror mesh in its local frame (origin at the vertex, +z the facing direction).

    Attributes
    ----------
    xy : ndarray, shape (n, 2)
        Node x, y, m; row 0 is the vertex (0, 0).
    z : ndarray, shape (n,)
        Node sag, m.
    quads : ndarray of int, shape (n_quads, 4)
        Quadrilaterals, nodes counter-clockwise seen from local +z.
    trias : ndarray of int, shape (n_trias, 3)
        Triangles, counter-clockwise seen from local +z.
    rim : ndarray of int
        Nodes on the rim, counter-clockwise from angle 0.
    """

    xy: np.ndarray
    z: np.ndarray
    quads: np.ndarray
    trias: np.ndarray
    rim: np.ndarray

    @property
    def points(self) -> np.ndarray:
        """Local 3D coordinates, shape (n, 3), m."""
        return np.column_stack([self.xy, self.z])

    def element_areas(self) -> np.ndarray:
        """Areas of the quads then the trias in 3D, m^2 (quads split along their 0-2 diagonal)."""
        p = self.points
        quads = _tri_area(p, self.quads[:, [0, 1, 2]]) + _tri_area(p, self.quads[:, [0, 2, 3]])
        return np.concatenate([quads, _tri_area(p, self.trias)])

    def area(self) -> float:
        """Total 3D surface area of the mesh, m^2."""
        return float(self.element_areas().sum())

    def projected_area(self) -> float:
        """Area of the mesh projected on the local x-y plane, m^2."""
        flat = MirrorMesh(self.xy, np.zeros_like(self.z), self.quads, self.trias, self.rim)
        return flat.area()

    def node_nearest(self, xy: np.ndarray) -> int:
        """Index of the node nearest to a local (x, y) point (ties: lowest index)."""
        return int(np.argmin(np.linalg.norm(self.xy - np.asarray(xy), axis=1)))


def mirror_mesh(
    diameter: float, res: int, roc: float, conic: float, name: str = "roc"
) -> MirrorMesh:
    """Full-disc mesh with conic sag.

    Parameters
    ----------
    diameter : float
        Mirror diameter, m.
    res : int
        Mesh resolution (``constants.mesh_res``).
    roc, conic : float
        Vertex radius of curvature (m) and conic constant of eq. 3.1, in the local frame.
    name : str
        Field name reported if the prescription is undefined over the aperture.
    """
    quadrant = quadrant_grid_points(diameter, res)
    quad_q, tria_q = _quadrant_elements(res)
    keys: dict[tuple[int, int], int] = {}
    xy: list[tuple[float, float]] = []
    quads: list[list[int]] = []
    trias: list[list[int]] = []
    scale = 1e9 / diameter
    for sx, sy in ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)):
        index = []
        for px, py in quadrant:
            p = (sx * px if px else 0.0, sy * py if py else 0.0)
            key = (round(p[0] * scale), round(p[1] * scale))
            if key not in keys:
                keys[key] = len(xy)
                xy.append(p)
            index.append(keys[key])
        index_arr = np.array(index)
        reverse = sx * sy < 0  # a reflection turns counter-clockwise into clockwise
        quads.extend((index_arr[q[::-1]] if reverse else index_arr[q]).tolist() for q in quad_q)
        trias.extend((index_arr[t[::-1]] if reverse else index_arr[t]).tolist() for t in tria_q)
    xy_arr = np.array(xy)
    radius = np.hypot(xy_arr[:, 0], xy_arr[:, 1])
    rim = np.flatnonzero(np.isclose(radius, diameter / 2.0, rtol=1e-9))
    rim = rim[np.argsort(np.mod(np.arctan2(xy_arr[rim, 1], xy_arr[rim, 0]), 2.0 * np.pi))]
    return MirrorMesh(
        xy=xy_arr,
        z=conic_sag(radius, roc, conic, name),
        quads=np.array(quads, dtype=int).reshape(-1, 4),
        trias=np.array(trias, dtype=int).reshape(-1, 3),
        rim=rim,
    )


def _quadrant_elements(res: int) -> tuple[np.ndarray, np.ndarray]:
    """Quad and tria connectivity of the quadrant, as indices into `quadrant_grid_points`."""
    start = np.concatenate([[0], np.cumsum([res - n + 1 for n in range(res)])])

    def point(n: int, m: int) -> int:
        return int(start[n] + m)

    quads, trias = [], []
    for n in range(res):
        # spoke n + 1 lies at a smaller polar angle than spoke n: n + 1 -> n is counter-clockwise
        for m in range(res - n - 1):
            quads.append([point(n + 1, m), point(n + 1, m + 1), point(n, m + 1), point(n, m)])
        top = res - n - 1
        trias.append([point(n + 1, top), point(n, top + 1), point(n, top)])
    return np.array(quads, dtype=int).reshape(-1, 4), np.array(trias, dtype=int).reshape(-1, 3)


def _tri_area(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def _check_mesh_input(diameter: float, res: int) -> None:
    if isinstance(res, bool) or not isinstance(res, int | np.integer) or res < 1:
        raise DesignError(f"mesh_res must be an integer >= 1, got {res!r}")
    if not np.isfinite(diameter) or diameter <= 0:
        raise DesignError(f"mirror diameter must be finite and > 0, got {diameter!r}")
