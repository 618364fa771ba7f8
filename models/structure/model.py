"""FEModel: nodes, elements and constraints of a 3D finite-element model.

Conventions: SI units; every node has 6 DOF in the order (x, y, z, rx, ry, rz), translations
and small right-handed rotations about the global axes. DOF ``d`` (0..5) of the node with
index ``i`` (insertion order) sits at ``6 i + d`` of the full vector. NASTRAN-style DOF strings
("123456") number the same DOF from 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.structure.errors import FEError
from models.structure.properties import BeamSection, Material

__all__ = ["Beam", "FEModel", "PointMass", "Rigid", "Shell", "parse_dofs"]

#: sin of the smallest accepted angle between a beam and its orientation vector.
PARALLEL_TOL = 1e-6


def parse_dofs(dofs: str) -> tuple[int, ...]:
    """Convert a NASTRAN DOF string such as ``"1246"`` to sorted 0-based DOF indices."""
    if not isinstance(dofs, str) or not dofs or any(c not in "123456" for c in dofs):
        raise FEError(f"DOF string must be made of the digits 1..6, got {dofs!r}")
    return tuple(sorted({int(c) - 1 for c in dofs}))


@dataclass(frozen=True)
class Beam:
    """3D Euler-Bernoulli beam between nodes n1 and n2 (local x from n1 to n2)."""

    eid: int
    n1: int
    n2: int
    section: BeamSection
    material: Material
    orientation: tuple[float, float, float]


@dataclass(frozen=True)
class Shell:
    """Flat shell triangle (3 nodes) or quadrilateral (4 nodes, in order around the edge)."""

    eid: int
    nodes: tuple[int, ...]
    thickness: float
    material: Material


@dataclass(frozen=True)
class Rigid:
    """RBE2: every DOF of the dependent nodes follows the independent node rigidly."""

    eid: int
    independent: int
    dependents: tuple[int, ...]


@dataclass(frozen=True)
class PointMass:
    """CONM2-like lumped mass at ``offset`` from its node, inertia about the mass centre."""

    eid: int
    nid: int
    mass: float
    inertia: np.ndarray
    offset: np.ndarray


def _vector3(value: object, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise FEError(f"{what} must be 3 finite numbers, got {value!r}")
    return arr


class FEModel:
    """A mutable container of nodes, beams, shells, rigid links, point masses and SPCs.

    Element ids are assigned in creation order from 1, shared by all element kinds.
    """

    def __init__(self) -> None:
        self._index: dict[int, int] = {}
        self._xyz: list[np.ndarray] = []
        self.beams: list[Beam] = []
        self.shells: list[Shell] = []
        self.rigids: list[Rigid] = []
        self.masses: list[PointMass] = []
        self.spcs: dict[int, set[int]] = {}
        self._dependent_of: dict[int, int] = {}
        self._next_eid = 1

    # ----------------------------------------------------------------- nodes
    def add_node(self, nid: int, xyz: Sequence[float]) -> int:
        """Add node ``nid`` at global position ``xyz`` (m); returns nid."""
        if not isinstance(nid, int | np.integer) or isinstance(nid, bool):
            raise FEError(f"node id must be an integer, got {nid!r}")
        nid = int(nid)
        if nid in self._index:
            raise FEError(f"duplicate node id {nid}")
        self._xyz.append(_vector3(xyz, f"node {nid} coordinates"))
        self._index[nid] = len(self._xyz) - 1
        return nid

    @property
    def node_ids(self) -> tuple[int, ...]:
        """Node ids in insertion order (the order of the full DOF vector)."""
        return tuple(self._index)

    @property
    def coordinates(self) -> np.ndarray:
        """Node coordinates, shape (n_nodes, 3), m, in ``node_ids`` order."""
        return np.array(self._xyz, dtype=float).reshape(-1, 3)

    @property
    def n_dof(self) -> int:
        """Size of the full DOF vector, 6 n_nodes."""
        return 6 * len(self._xyz)

    def node_index(self, nid: int, owner: str = "") -> int:
        """Position of node ``nid`` in ``node_ids``; FEError naming ``owner`` if unknown."""
        try:
            return self._index[int(nid)]
        except (KeyError, TypeError, ValueError):
            where = f" in {owner}" if owner else ""
            raise FEError(f"unknown node {nid!r}{where}") from None

    def dof_index(self, nid: int, dof: int) -> int:
        """Index of DOF ``dof`` (0..5: x, y, z, rx, ry, rz) of node ``nid`` in the full vector."""
        if dof not in range(6):
            raise FEError(f"DOF must be 0..5, got {dof!r}")
        return 6 * self.node_index(nid) + dof

    def _new_eid(self) -> int:
        eid = self._next_eid
        self._next_eid += 1
        return eid

    # -------------------------------------------------------------- elements
    def add_beam(
        self,
        n1: int,
        n2: int,
        section: BeamSection,
        material: Material,
        orientation: Sequence[float],
    ) -> int:
        """Add a beam from n1 to n2; returns its element id.

        ``orientation`` is any vector in the local x-y plane (not parallel to the member): local
        z = x cross orientation, local y = z cross x. ``section.Iz`` resists bending in the local
        x-y plane, ``section.Iy`` in the local x-z plane.
        """
        eid = self._next_eid
        what = f"beam {eid} (nodes {n1}, {n2})"
        i1, i2 = self.node_index(n1, what), self.node_index(n2, what)
        if not isinstance(section, BeamSection) or not isinstance(material, Material):
            raise FEError(f"{what}: section must be a BeamSection and material a Material")
        axis = self._xyz[i2] - self._xyz[i1]
        length = np.linalg.norm(axis)
        if length == 0.0:
            raise FEError(f"{what} has zero length")
        v = _vector3(orientation, f"{what} orientation")
        norm_v = np.linalg.norm(v)
        if norm_v == 0.0 or np.linalg.norm(np.cross(axis / length, v / norm_v)) < PARALLEL_TOL:
            raise FEError(f"{what}: orientation {tuple(v)} is parallel to the member axis")
        self.beams.append(Beam(self._new_eid(), int(n1), int(n2), section, material, tuple(v)))
        return eid

    def add_shell(self, nodes: Sequence[int], thickness: float, material: Material) -> int:
        """Add a flat shell triangle or quadrilateral (see models.structure.shell)."""
        eid = self._next_eid
        nodes = tuple(int(n) for n in nodes)
        what = f"shell {eid} (nodes {nodes})"
        if len(nodes) not in (3, 4) or len(set(nodes)) != len(nodes):
            raise FEError(f"{what} needs 3 or 4 distinct nodes")
        idx = [self.node_index(n, what) for n in nodes]
        if not (isinstance(thickness, int | float) and np.isfinite(thickness) and thickness > 0):
            raise FEError(f"{what}: thickness must be positive, got {thickness!r}")
        if not isinstance(material, Material):
            raise FEError(f"{what}: material must be a Material")
        x = np.array([self._xyz[i] for i in idx])
        corners = [(0, 1, 2)] if len(nodes) == 3 else [(0, 1, 2), (0, 2, 3), (0, 1, 3), (1, 2, 3)]
        scale = np.max(np.ptp(x, axis=0)) ** 2
        for a, b, c in corners:
            if np.linalg.norm(np.cross(x[b] - x[a], x[c] - x[a])) <= 1e-10 * scale:
                raise FEError(f"{what} is degenerate (zero-area corner triangle)")
        self.shells.append(Shell(self._new_eid(), nodes, float(thickness), material))
        return eid

    def add_rigid(self, independent: int, dependents: Sequence[int]) -> int:
        """Add an RBE2 (all 6 DOF) from ``independent`` to ``dependents``; returns its id."""
        eid = self._next_eid
        deps = tuple(int(n) for n in dependents)
        what = f"rigid {eid} (independent {independent})"
        self.node_index(independent, what)
        for d in deps:
            self.node_index(d, what)
        if not deps or len(set(deps)) != len(deps) or int(independent) in deps:
            raise FEError(f"{what}: dependents {deps} must be distinct and exclude the independent")
        for d in deps:
            if d in self._dependent_of:
                raise FEError(f"{what}: node {d} is already dependent in another rigid element")
        for d in deps:
            self._dependent_of[d] = int(independent)
        self.rigids.append(Rigid(self._new_eid(), int(independent), deps))
        return eid

    def add_mass(
        self,
        nid: int,
        mass: float,
        inertia: Sequence[Sequence[float]] | None = None,
        offset: Sequence[float] | None = None,
    ) -> int:
        """Add a CONM2-like point mass (kg) at ``offset`` (m, global axes) from node ``nid``.

        ``inertia`` (kg m^2, 3x3 symmetric, global axes) is about the mass centre, i.e. about
        the node when ``offset`` is None.
        """
        eid = self._next_eid
        what = f"mass {eid} (node {nid})"
        self.node_index(nid, what)
        if not (isinstance(mass, int | float) and np.isfinite(mass) and mass >= 0):
            raise FEError(f"{what}: mass must be a finite non-negative number, got {mass!r}")
        inertia_arr = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
        if inertia_arr.shape != (3, 3) or not np.all(np.isfinite(inertia_arr)):
            raise FEError(f"{what}: inertia must be a finite 3x3 matrix")
        if not np.allclose(inertia_arr, inertia_arr.T, rtol=1e-12, atol=0.0):
            raise FEError(f"{what}: inertia must be symmetric")
        if np.linalg.eigvalsh(inertia_arr).min() < -1e-12 * max(1.0, np.abs(inertia_arr).max()):
            raise FEError(f"{what}: inertia must be positive semi-definite")
        off = np.zeros(3) if offset is None else _vector3(offset, f"{what} offset")
        self.masses.append(PointMass(self._new_eid(), int(nid), float(mass), inertia_arr, off))
        return eid

    def add_spc(self, nid: int, dofs: str) -> None:
        """Constrain DOF ``dofs`` (NASTRAN string, e.g. "123456") of node ``nid`` to zero."""
        self.node_index(nid, f"SPC {dofs!r}")
        self.spcs.setdefault(int(nid), set()).update(parse_dofs(dofs))

    def dependent_of(self) -> dict[int, int]:
        """Map dependent node id -> its (direct) independent node id over all rigid elements."""
        return dict(self._dependent_of)
