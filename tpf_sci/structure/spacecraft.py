"""The TPF SCI spacecraft finite-element model (thesis chapter 3, Fig. 3-2, Tables 7.1-7.2).

`build_spacecraft` assembles the truss (`tpf_sci.structure.truss`), the centre body (thesis Fig.
3-4) and the four collectors (primary and secondary mirrors of `tpf_sci.structure.mirrors`, the
primary's hexapod and the secondary's four struts) into one `models.structure.FEModel`. The choices
the thesis leaves open are the fields of `StructureOptions`, each with its default and why.

Centre body: point masses at `tpf_sci.design.layout.critical_points` ``rwa`` (``n_wheels
wheel_mass``, no wheel inertia), ``bus`` (``bus_mass``) and ``combiner`` (``combiner_mass``). The
RWA node is the independent node of an RBE2 to six truss nodes (see
`StructureOptions.rwa_attach_frames`); the bus is rigidly attached to the RWA and the combiner to
the bus (the thesis's "RBA" elements, modelled as RBE2).

Collector i (aperture i, numbered from -x): the primary mesh with its vertex at ``primary{i}``,
facing +z; the secondary mesh with its vertex at ``secondary{i}``, facing -z. Mirror material:
``E = mirror_modulus * stiffening``, ``nu = mirror_poisson``, ``rho = mirror_density``, thickness
``constants.mirror_thickness``. Mount and strut material: ``E = support_modulus * stiffening``,
``support_poisson``, ``support_density``. The hexapod: three mirror points at radius
``mount_radius_fraction * D1 / 2`` and polar angles 90, 210 and 330 deg (the nearest primary mesh
nodes), and the four truss top-face nodes nearest the primary vertex (ties toward the truss
centre; two frames, x_a < x_b, at
-y and +y: A = (x_a, -y), B = (x_a, +y), C = (x_b, +y), D = (x_b, -y)). Struts: P(90) to B and C,
P(210) to A and B, P(330) to C and D: three bipods, six struts whose lines are independent, so
as pin-jointed rods they would constrain each rigid-body motion of the mirror once (kinematic).
Each strut is one beam (like the thesis's CBARs, so the mount also has some bending stiffness)
between mesh nodes on the mirror mid-surface and the truss (no offsets). Secondary: four struts
from the primary rim nodes at 0, 90, 180, 270 deg to the secondary rim nodes at the same angles.

The names of its mode shapes are `tpf_sci.structure.mode_shapes`.

Node ids are 1, 2, ... in build order: the truss (``4 j + c + 1`` for corner c of frame j), the
RWA, bus and combiner, then per aperture the primary mesh, the secondary mesh and any inner strut
nodes. Element ids are those returned by the FE model.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np

from models.structure import BeamSection, FEModel, Material
from tpf_sci.design.layout import critical_points
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.structure.mirrors import MirrorMesh, mirror_mesh
from tpf_sci.structure.truss import TrussGeometry, build_truss_geometry

__all__ = ["Spacecraft", "StructureOptions", "build_spacecraft"]

_NOMINAL_ROD_RADIUS = 0.01016
_HEXAPOD_ANGLES_DEG = (90.0, 210.0, 330.0)
_SPIDER_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)


@dataclass(frozen=True)
class StructureOptions:
    """Modeling choices not fixed by the thesis (all lengths in m).

    Attributes
    ----------
    diagonal_pattern : {"parallel", "helical"}
        Truss side-diagonal pattern (`tpf_sci.structure.truss.DIAGONAL_PATTERNS`); default
        "parallel" (no torsion-extension coupling within a bay).
    stiffening_factor : float or None
        Factor on the mirror and mount moduli; None (default) takes
        ``constants.stiffening_factor`` (100, thesis chapter 7).
    mount_radius_fraction : float
        Radius of the hexapod's mirror points as a fraction of the primary radius; default 2/3
        (near the 0.645 optimum of a three-point support; a mesh node for res = 6).
    hexapod_strut_radius : float
        Rod radius of the six hexapod struts; default 0.01016 (the nominal truss rod).
    secondary_strut_radius : float
        Rod radius of the four secondary struts; default 0.01016 (the nominal truss rod).
    secondary_strut_elements : int
        Beam elements per secondary strut; default 1 (the thesis's single CBAR).
    rwa_attach_frames : tuple of int
        Frames carrying the RWA's RBE2, as offsets from the centre frame; default (-1, 0, 1):
        the frames at x = -L, 0, +L (L the bay length), 2 nodes each (the thesis's "6 circled
        points" of Fig. 3-4 cannot be read from the text).
    rwa_attach_face : {"bottom", "top"}
        Truss face of those nodes; default "bottom", the face the RWA sits on.
    """

    diagonal_pattern: Literal["parallel", "helical"] = "parallel"
    stiffening_factor: float | None = None
    mount_radius_fraction: float = 2.0 / 3.0
    hexapod_strut_radius: float = _NOMINAL_ROD_RADIUS
    secondary_strut_radius: float = _NOMINAL_ROD_RADIUS
    secondary_strut_elements: int = 1
    rwa_attach_frames: tuple[int, ...] = (-1, 0, 1)
    rwa_attach_face: Literal["bottom", "top"] = "bottom"

    def __post_init__(self) -> None:
        if self.stiffening_factor is not None and not self.stiffening_factor > 0:
            raise DesignError(f"stiffening_factor must be > 0, got {self.stiffening_factor}")
        if not 0.0 < self.mount_radius_fraction <= 1.0:
            raise DesignError(
                f"mount_radius_fraction must be in (0, 1], got {self.mount_radius_fraction}"
            )
        for name in ("hexapod_strut_radius", "secondary_strut_radius"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise DesignError(f"{name} must be finite and > 0, got {getattr(self, name)}")
        n_el = self.secondary_strut_elements
        if isinstance(n_el, bool) or not isinstance(n_el, int) or n_el < 1:
            raise DesignError(f"secondary_strut_elements must be an integer >= 1, got {n_el!r}")
        frames = tuple(self.rwa_attach_frames)
        if not frames or len(set(frames)) != len(frames):
            raise DesignError(f"rwa_attach_frames must be distinct offsets, got {frames!r}")
        if self.rwa_attach_face not in ("bottom", "top"):
            raise DesignError(
                f"rwa_attach_face must be 'bottom' or 'top', got {self.rwa_attach_face!r}"
            )

    def stiffening(self, constants: ConstantsVector) -> float:
        """The stiffening factor in effect."""
        if self.stiffening_factor is None:
            return constants.stiffening_factor
        return self.stiffening_factor


@dataclass(frozen=True)
class Spacecraft:
    """A built spacecraft model.

    Attributes
    ----------
    model : FEModel
        The finite-element model (no SPCs: free-free).
    design, constants, options
        The inputs it was built from.
    critical_nodes : Mapping[str, int]
        Node id of every `tpf_sci.design.layout.CRITICAL_NODES` name plus ``rwa`` and ``bus``.
    element_groups : Mapping[str, tuple[int, ...]]
        Element ids per component: ``truss``, ``centre`` (rigid elements and point masses),
        ``primary{i}``, ``secondary{i}``, ``hexapod{i}``, ``struts{i}``.
    node_groups : Mapping[str, tuple[int, ...]]
        Node ids per component: ``truss``, ``centre``, ``primary{i}``, ``secondary{i}``,
        ``struts{i}`` (inner strut nodes), ``mount{i}`` (the 4 truss nodes of hexapod i).
    component_masses : Mapping[str, float]
        Mass of every element group, kg, from the geometry (independent of the FE mass matrix).
    node_masses : ndarray
        Lumped translational mass per node (``model.node_ids`` order), kg: half of each beam, an
        equal share of each shell, the point masses. Used to weight mode-shape descriptions.
    """

    model: FEModel
    design: DesignVector
    constants: ConstantsVector
    options: StructureOptions
    critical_nodes: Mapping[str, int]
    element_groups: Mapping[str, tuple[int, ...]]
    node_groups: Mapping[str, tuple[int, ...]]
    component_masses: Mapping[str, float]
    node_masses: np.ndarray = field(repr=False)

    def mass_breakdown(self) -> dict[str, float]:
        """Mass per component like thesis Table 7.2, kg.

        Keys ``truss``, ``bus``, ``combiner``, ``RWA``, ``collectors`` (4 primaries,
        secondaries, hexapods and secondary struts) and ``total``.
        """
        c = self.constants
        masses = self.component_masses
        collectors = sum(
            masses[f"{part}{i}"]
            for i in range(1, c.n_apertures + 1)
            for part in ("primary", "secondary", "hexapod", "struts")
        )
        out = {
            "truss": masses["truss"],
            "bus": c.bus_mass,
            "combiner": c.combiner_mass,
            "RWA": c.n_wheels * c.wheel_mass,
            "collectors": collectors,
        }
        out["total"] = sum(out.values())
        return out


def build_spacecraft(
    design: DesignVector,
    constants: ConstantsVector,
    options: StructureOptions | None = None,
) -> Spacecraft:
    """Build the free-free FE model of the spacecraft.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
    options : StructureOptions, optional
        Open modeling choices (defaults documented on the class).

    Returns
    -------
    Spacecraft
    """
    options = options or StructureOptions()
    builder = _Builder(design, constants, options)
    truss = build_truss_geometry(design, constants, options.diagonal_pattern)
    builder.add_truss(truss)
    builder.add_centre(truss)
    points = critical_points(design, constants)
    for i in range(1, constants.n_apertures + 1):
        builder.add_collector(i, truss, points)
    return builder.finish()


class _Builder:
    """Accumulates nodes, elements, groups and masses while the model is built."""

    def __init__(self, design: DesignVector, constants: ConstantsVector, options: StructureOptions):
        self.design, self.constants, self.options = design, constants, options
        self.model = FEModel()
        self.next_nid = 1
        self.xyz: dict[int, np.ndarray] = {}
        self.node_mass: dict[int, float] = {}
        self.critical: dict[str, int] = {}
        self.elements: dict[str, list[int]] = {}
        self.nodes: dict[str, list[int]] = {}
        self.masses: dict[str, float] = {}
        self.truss_nids: np.ndarray = np.zeros(0, dtype=int)
        s = options.stiffening(constants)
        self.truss_material = Material(
            design.truss_modulus, constants.truss_poisson, design.truss_density
        )
        self.mirror_material = Material(
            design.mirror_modulus * s, constants.mirror_poisson, constants.mirror_density
        )
        self.support_material = Material(
            design.support_modulus * s, constants.support_poisson, design.support_density
        )

    # ------------------------------------------------------------------ primitives
    def node(self, xyz: np.ndarray, group: str) -> int:
        nid = self.model.add_node(self.next_nid, [float(v) for v in xyz])
        self.next_nid += 1
        self.xyz[nid] = np.asarray(xyz, dtype=float)
        self.node_mass[nid] = 0.0
        self.nodes.setdefault(group, []).append(nid)
        return nid

    def beam(self, n1: int, n2: int, radius: float, material: Material, group: str) -> float:
        p1, p2 = self.xyz[n1], self.xyz[n2]
        eid = self.model.add_beam(
            n1, n2, BeamSection.rod(float(radius)), material, _orientation(p2 - p1)
        )
        mass = float(np.linalg.norm(p2 - p1) * np.pi * radius**2 * material.rho)
        self._record(group, eid, mass, (n1, n2))
        return mass

    def _record(self, group: str, eid: int, mass: float, nids: tuple[int, ...]) -> None:
        self.elements.setdefault(group, []).append(eid)
        self.masses[group] = self.masses.get(group, 0.0) + mass
        for nid in nids:
            self.node_mass[nid] += mass / len(nids)

    # ------------------------------------------------------------------ components
    def add_truss(self, truss: TrussGeometry) -> None:
        self.truss_nids = np.array([self.node(p, "truss") for p in truss.nodes])
        for (a, b), r in zip(truss.members, truss.radius, strict=True):
            self.beam(
                int(self.truss_nids[a]), int(self.truss_nids[b]), r, self.truss_material, "truss"
            )

    def add_centre(self, truss: TrussGeometry) -> None:
        c, opt = self.constants, self.options
        points = critical_points(self.design, c)
        for name in ("rwa", "bus", "combiner"):
            self.critical[name] = self.node(points[name], "centre")
        centre_frame = self.design.n_bays // 2
        corners = (0, 1) if opt.rwa_attach_face == "bottom" else (2, 3)
        attach = []
        for offset in opt.rwa_attach_frames:
            frame = centre_frame + offset
            if not 0 <= frame < truss.n_frames:
                raise DesignError(
                    f"rwa_attach_frames offset {offset} is outside the truss "
                    f"({self.design.n_bays} bays)"
                )
            attach.extend(int(self.truss_nids[truss.node_index(frame, k)]) for k in corners)
        rwa, bus, combiner = (self.critical[k] for k in ("rwa", "bus", "combiner"))
        group = self.elements.setdefault("centre", [])
        group.append(self.model.add_rigid(rwa, attach))
        group.append(self.model.add_rigid(rwa, [bus]))
        group.append(self.model.add_rigid(bus, [combiner]))
        for nid, mass in (
            (rwa, c.n_wheels * c.wheel_mass),
            (bus, c.bus_mass),
            (combiner, c.combiner_mass),
        ):
            self._record("centre", self.model.add_mass(nid, mass), mass, (nid,))

    def add_collector(self, i: int, truss: TrussGeometry, points: dict[str, np.ndarray]) -> None:
        d, c = self.design, self.constants
        primary = mirror_mesh(
            d.primary_diameter, c.mesh_res, d.primary_roc, d.primary_conic, "primary_roc"
        )
        secondary = mirror_mesh(
            d.secondary_diameter, c.mesh_res, d.secondary_roc, d.secondary_conic, "secondary_roc"
        )
        p_ids = self.add_mirror(primary, points[f"primary{i}"], +1.0, f"primary{i}")
        s_ids = self.add_mirror(secondary, points[f"secondary{i}"], -1.0, f"secondary{i}")
        self.critical[f"primary{i}"] = p_ids[0]
        self.critical[f"secondary{i}"] = s_ids[0]
        self.add_hexapod(i, primary, p_ids, points[f"primary{i}"], truss)
        self.add_secondary_struts(i, primary, p_ids, secondary, s_ids)

    def add_mirror(
        self, mesh: MirrorMesh, vertex: np.ndarray, facing: float, group: str
    ) -> list[int]:
        """Add a mesh facing +z (facing=+1) or -z (facing=-1: rotated 180 deg about x)."""
        local = mesh.points * np.array([1.0, facing, facing])
        ids = [self.node(vertex + p, group) for p in local]
        t = self.constants.mirror_thickness
        areas = mesh.element_areas()
        conn = [*mesh.quads.tolist(), *mesh.trias.tolist()]
        for element, area in zip(conn, areas, strict=True):
            nids = tuple(ids[k] for k in element)
            eid = self.model.add_shell(nids, t, self.mirror_material)
            self._record(group, eid, float(area * t * self.mirror_material.rho), nids)
        return ids

    def add_hexapod(
        self, i: int, mesh: MirrorMesh, p_ids: list[int], vertex: np.ndarray, truss: TrussGeometry
    ) -> None:
        a, b, cc, dd = self.mount_nodes(vertex, truss)
        self.nodes[f"mount{i}"] = [a, b, cc, dd]
        radius = self.options.mount_radius_fraction * self.design.primary_diameter / 2.0
        p90, p210, p330 = (
            p_ids[mesh.node_nearest(radius * np.array([np.cos(t), np.sin(t)]))]
            for t in np.deg2rad(_HEXAPOD_ANGLES_DEG)
        )
        r_strut = self.options.hexapod_strut_radius
        for top, base in ((p90, b), (p90, cc), (p210, a), (p210, b), (p330, cc), (p330, dd)):
            self.beam(top, base, r_strut, self.support_material, f"hexapod{i}")

    def mount_nodes(self, vertex: np.ndarray, truss: TrussGeometry) -> tuple[int, int, int, int]:
        """The 4 truss top-face nodes nearest the vertex (ties toward the truss centre)."""
        top = [truss.node_index(j, k) for j in range(truss.n_frames) for k in (2, 3)]
        p = truss.nodes[top]
        dist = np.round(np.linalg.norm(p - vertex, axis=1), 9)
        order = np.lexsort((p[:, 1], np.abs(p[:, 0]), dist))[:4]
        chosen = sorted(order, key=lambda k: (p[k, 0], p[k, 1]))
        if not (
            np.isclose(p[chosen[0], 0], p[chosen[1], 0])
            and np.isclose(p[chosen[2], 0], p[chosen[3], 0])
        ):
            raise DesignError("the 4 truss nodes nearest a primary do not span two frames")
        (a, b), (d, cc) = chosen[:2], chosen[2:]
        return tuple(int(self.truss_nids[top[k]]) for k in (a, b, cc, d))

    def add_secondary_struts(
        self, i: int, primary: MirrorMesh, p_ids: list[int], secondary: MirrorMesh, s_ids: list[int]
    ) -> None:
        n_el = self.options.secondary_strut_elements
        for angle in np.deg2rad(_SPIDER_ANGLES_DEG):
            u = np.array([np.cos(angle), np.sin(angle)])
            p_node = p_ids[primary.node_nearest(u * self.design.primary_diameter / 2.0)]
            # the secondary's local y is global -y (180 deg about x)
            s_local = u * np.array([1.0, -1.0]) * self.design.secondary_diameter / 2.0
            s_node = s_ids[secondary.node_nearest(s_local)]
            p1, p2 = self.xyz[p_node], self.xyz[s_node]
            chain = [p_node]
            for k in range(1, n_el):
                chain.append(self.node(p1 + (p2 - p1) * k / n_el, f"struts{i}"))
            chain.append(s_node)
            for n1, n2 in itertools.pairwise(chain):
                self.beam(
                    n1, n2, self.options.secondary_strut_radius, self.support_material, f"struts{i}"
                )

    def finish(self) -> Spacecraft:
        node_ids = self.model.node_ids
        groups = {k: tuple(v) for k, v in self.elements.items()}
        return Spacecraft(
            model=self.model,
            design=self.design,
            constants=self.constants,
            options=self.options,
            critical_nodes=MappingProxyType(dict(self.critical)),
            element_groups=MappingProxyType(groups),
            node_groups=MappingProxyType({k: tuple(v) for k, v in self.nodes.items()}),
            component_masses=MappingProxyType(dict(self.masses)),
            node_masses=np.array([self.node_mass[n] for n in node_ids]),
        )


def _orientation(axis: np.ndarray) -> tuple[float, float, float]:
    """The global axis least aligned with a member (a valid beam orientation vector)."""
    v = np.zeros(3)
    v[int(np.argmin(np.abs(axis)))] = 1.0
    return (float(v[0]), float(v[1]), float(v[2]))
