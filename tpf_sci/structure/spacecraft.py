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

__all__ = ["Spacecraft", "StructureOptions", "build_spacecraft", "describe_mode", "mode_table"]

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

    def describe_mode(self, modes: object, k: int) -> str:
        """Shape description of mode k (0-based); see `describe_mode`."""
        return describe_mode(self, modes, k)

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


# ---------------------------------------------------------------------- mode descriptions
#: Modes below this frequency are called rigid-body, Hz.
RIGID_BODY_HZ = 1e-3
#: Fraction of the kinetic energy in collector motion relative to the truss mount above which a
#: mode is "mirror-local".
MIRROR_LOCAL_FRACTION = 0.5
#: Fraction above which a global mode's description adds the dominant mirror motion.
MIRROR_MOTION_FRACTION = 0.05
#: Fraction of the section energy above which a global mode's second type is named too.
COUPLING_FRACTION = 0.25
_GLOBAL_TYPES = ("bending about y-axis", "bending about z-axis", "torsion mode", "axial mode")
_COUPLED_NAMES = ("bending about y", "bending about z", "torsion", "axial motion")
_RIGID_MOTIONS = ("lateral x", "lateral y", "piston", "tilt about x", "tilt about y", "clocking")
_AXES = np.eye(3)


@dataclass(frozen=True)
class _ModeClass:
    """Classification of one mode: kind (a `_GLOBAL_TYPES` entry or "mirror-local") + detail."""

    kind: str
    detail: str
    suffix: str


def describe_mode(spacecraft: Spacecraft, modes: object, k: int) -> str:
    """A short description of the shape of mode ``k`` (0-based column of ``modes.shapes``).

    Kinetic-energy weights are the lumped `Spacecraft.node_masses` times squared translations.
    Every truss frame's displacement is fitted (least squares) by a rigid section motion about its
    centre (x_j, 0, 0); every collector's mount nodes likewise about (x_mount, 0, 0). What the
    collector does beyond its mount's rigid motion is "relative" energy; if it exceeds
    `MIRROR_LOCAL_FRACTION` of the total, the mode is mirror-local, described by the dominant
    rigid motion of the most active part relative to the mount ("deformation" if rigid motions
    explain less than half). Otherwise each node's motion is attributed to its owner's section
    motion split into bending about y (z translation and y rotation), bending about z (y
    translation, z rotation), torsion (x rotation) and axial (x translation); the largest
    energy names the mode. Its order is its rank among the flexible modes of the same kind
    (so "2nd bending about z-axis" is the second mode classified so). Torsion modes also list
    which apertures twist in phase; a second type holding more than `COUPLING_FRACTION` of the
    section energy adds ", coupled with <type>" (torsion about the truss axis tilts the mirrors
    about x: the thesis's "with mirror tilt"); a global mode with more than
    `MIRROR_MOTION_FRACTION` relative collector energy adds " with <part> <motion>".

    Parameters
    ----------
    spacecraft : Spacecraft
    modes : object
        Has ``frequencies_hz``, ``shapes`` (6 n_nodes, n_modes) and ``node_ids``
        (e.g. `models.structure.Modes`).
    k : int
        Mode index, 0-based (thesis mode number k + 1).
    """
    f = np.asarray(modes.frequencies_hz)
    if abs(f[k]) < RIGID_BODY_HZ:
        return "rigid-body mode"
    context = _Context(spacecraft)
    this = context.classify(modes, k)
    if this.kind == "mirror-local":
        return f"mirror-local: {this.detail}"
    rank = 1 + sum(
        context.classify(modes, j).kind == this.kind for j in range(k) if abs(f[j]) >= RIGID_BODY_HZ
    )
    return f"{_ordinal(rank)} {this.kind}{this.detail}{this.suffix}"


def mode_table(spacecraft: Spacecraft, modes: object, ks: range = range(6, 12)) -> list[tuple]:
    """Rows (thesis mode number, frequency Hz, description) like thesis Table 7.1."""
    f = np.asarray(modes.frequencies_hz)
    context = _Context(spacecraft)
    kinds: list[str] = []
    rows = []
    for k in range(max(ks) + 1 if len(ks) else 0):
        if k >= f.size:
            break
        if abs(f[k]) < RIGID_BODY_HZ:
            text = "rigid-body mode"
        else:
            this = context.classify(modes, k)
            kinds.append(this.kind)
            if this.kind == "mirror-local":
                text = f"mirror-local: {this.detail}"
            else:
                rank = kinds.count(this.kind)
                text = f"{_ordinal(rank)} {this.kind}{this.detail}{this.suffix}"
        if k in ks:
            rows.append((k + 1, float(f[k]), text))
    return rows


class _Context:
    """Index arrays for classifying the modes of one spacecraft."""

    def __init__(self, sc: Spacecraft):
        self.sc = sc
        self.xyz = sc.model.coordinates
        self.m = sc.node_masses
        index = {n: i for i, n in enumerate(sc.model.node_ids)}
        self.frames = np.array([index[n] for n in sc.node_groups["truss"]]).reshape(-1, 4)
        self.centre = [index[n] for n in sc.node_groups["centre"]]
        self.apertures = range(1, sc.constants.n_apertures + 1)
        self.mounts = {i: [index[n] for n in sc.node_groups[f"mount{i}"]] for i in self.apertures}
        self.parts = {
            i: {
                part: [index[n] for n in sc.node_groups.get(f"{part}{i}", ())]
                for part in ("primary", "secondary", "struts")
            }
            for i in self.apertures
        }
        self.vertex = {
            i: {p: self.xyz[index[sc.critical_nodes[f"{p}{i}"]]] for p in ("primary", "secondary")}
            for i in self.apertures
        }
        self._cache: dict[tuple[int, int], _ModeClass] = {}

    def classify(self, modes: object, k: int) -> _ModeClass:
        key = (id(modes), k)
        if key not in self._cache:
            self._cache[key] = self._classify(_translations(self.sc, modes, k))
        return self._cache[key]

    def _classify(self, u: np.ndarray) -> _ModeClass:
        total = float(np.sum(self.m * np.sum(u**2, axis=1)))
        energy = np.zeros(4)
        relative: dict[int, dict[str, tuple[float, str]]] = {}
        twist_at = []
        for rows in self.frames:
            energy += self._section_energy(rows, rows, u)
        centre_frame = self.frames[len(self.frames) // 2]
        energy += self._section_energy(centre_frame, self.centre, u)
        for i in self.apertures:
            fit = self._fit(self.mounts[i], u)
            twist_at.append(fit[1][0])
            relative[i] = {}
            for part, rows in self.parts[i].items():
                if not rows:
                    continue
                energy += self._section_energy(self.mounts[i], rows, u, fit)
                rel = u[rows] - _rigid_field(fit, self.xyz[rows] - fit[2])
                e_rel = float(np.sum(self.m[rows] * np.sum(rel**2, axis=1)))
                vertex = self.vertex[i].get(part, self.xyz[rows].mean(axis=0))
                motion = _dominant_rigid_motion(self.xyz[rows], rel, self.m[rows], vertex)
                relative[i][part] = (e_rel, motion)
        rel_total = sum(e for parts in relative.values() for e, _ in parts.values())
        if rel_total > MIRROR_LOCAL_FRACTION * total:
            return _ModeClass("mirror-local", _describe_local(relative), "")
        order = np.argsort(energy)[::-1]
        kind = _GLOBAL_TYPES[order[0]]
        detail = ". " + _phase_groups(np.array(twist_at)) if kind == "torsion mode" else ""
        suffix = ""
        if energy[order[1]] > COUPLING_FRACTION * energy.sum():
            suffix += f", coupled with {_COUPLED_NAMES[order[1]]}"
        if rel_total > MIRROR_MOTION_FRACTION * total:
            i = max(relative, key=lambda a: sum(e for e, _ in relative[a].values()))
            part = max(relative[i], key=lambda p: relative[i][p][0])
            suffix = f" with {part} {relative[i][part][1]}"
        return _ModeClass(kind, detail, suffix)

    def _fit(self, rows: list[int], u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        origin = np.array([self.xyz[rows, 0].mean(), 0.0, 0.0])
        t, theta = _rigid_fit(self.xyz[rows], u[rows], origin)
        return t, theta, origin

    def _section_energy(self, fit_rows, rows, u, fit=None) -> np.ndarray:
        """Energy of the nodes ``rows`` moving with the section fitted on ``fit_rows``."""
        t, theta, origin = fit if fit is not None else self._fit(list(fit_rows), u)
        r = self.xyz[rows] - origin
        m = self.m[rows]
        fields = (
            t[2] * _AXES[2] + np.cross(theta[1] * _AXES[1], r),
            t[1] * _AXES[1] + np.cross(theta[2] * _AXES[2], r),
            np.cross(theta[0] * _AXES[0], r),
            np.broadcast_to(t[0] * _AXES[0], r.shape),
        )
        return np.array([np.sum(m * np.sum(np.atleast_2d(f) ** 2, axis=1)) for f in fields])


def _translations(spacecraft: Spacecraft, modes: object, k: int) -> np.ndarray:
    index = {int(n): i for i, n in enumerate(modes.node_ids)}
    rows = np.array([index[n] for n in spacecraft.model.node_ids])
    return np.asarray(modes.shapes)[:, k].reshape(-1, 6)[rows, :3]


def _rigid_field(fit: tuple, r: np.ndarray) -> np.ndarray:
    return fit[0] + np.cross(fit[1], r)


def _rigid_fit(points: np.ndarray, u: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, ...]:
    """Least-squares translation t and small rotation theta with u = t + theta x (p - origin)."""
    r = points - origin
    a = np.zeros((3 * len(r), 6))
    for n, (x, y, z) in enumerate(r):
        a[3 * n : 3 * n + 3, :3] = np.eye(3)
        a[3 * n : 3 * n + 3, 3:] = [[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]]
    sol = np.linalg.lstsq(a, u.reshape(-1), rcond=None)[0]
    return sol[:3], sol[3:]


def _dominant_rigid_motion(points, rel, m, vertex) -> str:
    """Largest rigid motion (about the vertex) in a relative displacement, or "deformation"."""
    t, theta = _rigid_fit(points, rel, vertex)
    r = points - vertex
    energies = [float(np.sum(m)) * t[c] ** 2 for c in range(3)]
    energies += [
        float(np.sum(m * np.sum(np.cross(theta[c] * _AXES[c], r) ** 2, axis=1))) for c in range(3)
    ]
    if sum(energies) < 0.5 * float(np.sum(m * np.sum(rel**2, axis=1))):
        return "deformation"
    return _RIGID_MOTIONS[int(np.argmax(energies))]


def _describe_local(relative: dict[int, dict[str, tuple[float, str]]]) -> str:
    energy = {i: sum(e for e, _ in parts.values()) for i, parts in relative.items()}
    peak = max(energy.values())
    active = [i for i in sorted(energy) if energy[i] > 0.2 * peak]
    lead = max(energy, key=energy.get)
    part = max(relative[lead], key=lambda p: relative[lead][p][0])
    who = "aperture" if len(active) == 1 else "apertures"
    return f"{part} {relative[lead][part][1]}, {who} " + "&".join(map(str, active))


def _phase_groups(values: np.ndarray) -> str:
    lead = np.sign(values[0])
    groups = [[i + 1 for i, v in enumerate(values) if np.sign(v) == s] for s in (lead, -lead)]
    groups = [g for g in groups if g]
    if len(groups) == 1:
        return "All apertures in phase"
    return "Apertures " + ", ".join("&".join(map(str, g)) + " in phase" for g in groups)


def _ordinal(n: int) -> str:
    suffix = {1: "st", 2: "nd", 3: "rd"}.get(n if n < 20 else n % 10, "th")
    return f"{n}{suffix}"
