"""Spacecraft assembly: mass (Table 7.2), modes (Table 7.1), geometry, mounts, descriptions."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from models.structure import Modes, mass_properties
from tpf_sci.design.layout import CRITICAL_NODES, critical_points
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.structure.mirrors import mirror_mesh
from tpf_sci.structure.mode_shapes import describe_mode, mode_table
from tpf_sci.structure.plots import plot_mirror_mesh, plot_mode_shape, plot_model
from tpf_sci.structure.spacecraft import StructureOptions, build_spacecraft


def test_mass_breakdown_vs_table_7_2_and_fe(nominal_spacecraft):
    sc = nominal_spacecraft
    b = sc.mass_breakdown()
    assert b["truss"] == pytest.approx(585.0, rel=0.10)
    assert b["total"] == pytest.approx(2206.0, rel=0.05)
    assert (b["bus"], b["combiner"]) == (520.0, 430.0)
    assert b["RWA"] == pytest.approx(3 * 10.8)
    assert b["total"] == pytest.approx(sum(v for k, v in b.items() if k != "total"))
    # the breakdown comes from the geometry; the FE mass matrix is an independent second method
    assert mass_properties(sc.model).mass == pytest.approx(b["total"], rel=1e-3)
    mirrors = sum(sc.component_masses[f"primary{i}"] for i in range(1, 5))
    disc = 4 * 15.0 * np.pi * 1.75**2
    assert mirrors == pytest.approx(disc, rel=0.02)


def test_centre_of_mass_on_the_symmetry_plane(nominal_spacecraft):
    props = mass_properties(nominal_spacecraft.model)
    assert abs(props.center[0]) < 1e-9


def test_first_flexible_modes_vs_table_7_1(nominal_spacecraft, nominal_modes):
    f = nominal_modes.frequencies_hz
    assert np.all(f[:6] == 0.0) and f[6] > 0.1
    assert f[6] == pytest.approx(1.2121, rel=0.10)
    assert f[7] == pytest.approx(1.243, rel=0.10)
    assert describe_mode(nominal_spacecraft, nominal_modes, 6) == "1st bending about y-axis"
    assert describe_mode(nominal_spacecraft, nominal_modes, 7) == "1st bending about z-axis"
    table = mode_table(nominal_spacecraft, nominal_modes, range(6, 12))
    assert [row[0] for row in table] == [7, 8, 9, 10, 11, 12]
    assert [row[2] for row in table[:2]] == ["1st bending about y-axis", "1st bending about z-axis"]
    torsion = [row for row in table if "torsion mode" in row[2]]
    assert torsion and torsion[0][2].startswith("1st torsion mode")


def test_first_bending_is_symmetric(nominal_spacecraft, nominal_modes):
    sc = nominal_spacecraft
    z = [nominal_modes.at(sc.critical_nodes[f"primary{i}"])[2, 6] for i in range(1, 5)]
    # Eigenvector precision ~ eigenvalue precision (1e-7 on this ill-conditioned model, see
    # models.structure.eigen) / relative gap to mode 8 (2.6%): 1e-5 still rejects any asymmetry.
    assert z[0] == pytest.approx(z[3], rel=1e-5) and z[1] == pytest.approx(z[2], rel=1e-5)
    assert np.sign(z[0]) != np.sign(z[1])  # ends against the middle apertures


def test_critical_nodes_at_the_layout_points(nominal_spacecraft):
    sc = nominal_spacecraft
    xyz = sc.model.coordinates
    index = {n: i for i, n in enumerate(sc.model.node_ids)}
    points = critical_points(sc.design, sc.constants)
    assert set(sc.critical_nodes) == {*CRITICAL_NODES, "rwa", "bus"}
    for name, nid in sc.critical_nodes.items():
        assert np.allclose(xyz[index[nid]], points[name], atol=1e-12), name


def test_mirror_orientation(nominal_spacecraft):
    """Primary rims above their vertex (concave to +z); secondary rims above theirs (convex
    toward the primary below)."""
    sc = nominal_spacecraft
    xyz = sc.model.coordinates
    index = {n: i for i, n in enumerate(sc.model.node_ids)}
    for part, sag in (("primary", 1.75**2 / 14.0), ("secondary", 0.2**2 / (2 * 0.4076273))):
        z = xyz[[index[n] for n in sc.node_groups[f"{part}1"]], 2]
        vertex = xyz[index[sc.critical_nodes[f"{part}1"]], 2]
        assert z.min() == pytest.approx(vertex)
        assert z.max() - vertex == pytest.approx(sag, rel=1e-4)


def test_spacecraft_is_mirror_symmetric_about_x0(nominal_spacecraft):
    xyz = nominal_spacecraft.model.coordinates
    keys = {tuple(np.round(p, 9)) for p in xyz}
    assert {tuple(np.round(p * [-1, 1, 1], 9)) for p in xyz} == keys


@pytest.mark.parametrize("aperture", [1, 2, 3, 4])
def test_hexapod_is_kinematic(nominal_spacecraft, aperture):
    """The 6 strut lines (Pluecker coordinates) are independent: all 6 rigid motions held."""
    sc = nominal_spacecraft
    xyz = sc.model.coordinates
    index = {n: i for i, n in enumerate(sc.model.node_ids)}
    eids = set(sc.element_groups[f"hexapod{aperture}"])
    struts = [b for b in sc.model.beams if b.eid in eids]
    assert len(struts) == 6
    lines = []
    for b in struts:
        p, q = xyz[index[b.n1]], xyz[index[b.n2]]
        d = (q - p) / np.linalg.norm(q - p)
        lines.append(np.concatenate([d, np.cross(p, d)]))
    assert np.linalg.matrix_rank(np.array(lines), tol=1e-6) == 6
    base = {b.n2 for b in struts}
    assert base == set(sc.node_groups[f"mount{aperture}"])


def test_secondary_struts_join_the_rims(nominal_spacecraft):
    sc = nominal_spacecraft
    xyz = sc.model.coordinates
    index = {n: i for i, n in enumerate(sc.model.node_ids)}
    eids = set(sc.element_groups["struts2"])
    struts = [b for b in sc.model.beams if b.eid in eids]
    assert len(struts) == 4
    vertex = xyz[index[sc.critical_nodes["primary2"]]]
    for b in struts:
        p, s = xyz[index[b.n1]] - vertex, xyz[index[b.n2]] - vertex
        assert np.hypot(p[0], p[1]) == pytest.approx(1.75)
        assert np.hypot(s[0], s[1]) == pytest.approx(0.2)


def test_stiffening_factor_is_explicit():
    d, c = DesignVector(), ConstantsVector()
    default = build_spacecraft(d, c)
    plain = build_spacecraft(d, c, StructureOptions(stiffening_factor=1.0))
    assert default.model.shells[0].material.E == pytest.approx(300e9 * 100)
    assert plain.model.shells[0].material.E == pytest.approx(300e9)
    struts = set(plain.element_groups["hexapod1"])
    assert {b.material.E for b in plain.model.beams if b.eid in struts} == {72e9}


def _fake_modes(sc, field) -> Modes:
    xyz = sc.model.coordinates
    shapes = np.zeros((6 * len(xyz), 1))
    shapes.reshape(-1, 6)[:, :3] = field(xyz)
    return Modes(np.array([5.0]), np.array([10 * np.pi]), shapes, sc.model.node_ids, 0)


def test_describe_synthetic_shapes(nominal_spacecraft):
    """Independent check of the classifier on prescribed displacement fields."""
    sc = nominal_spacecraft

    def bend_z(p):
        return np.column_stack([0 * p[:, 0], 0 * p[:, 0], np.cos(np.pi * p[:, 0] / 20)])

    def twist(p):
        theta = np.sin(np.pi * p[:, 0] / 40)
        return np.cross(np.column_stack([theta, 0 * theta, 0 * theta]), p * [0, 1, 1])

    def axial(p):
        return np.column_stack([np.sin(np.pi * p[:, 0] / 40), 0 * p[:, 0], 0 * p[:, 0]])

    assert describe_mode(sc, _fake_modes(sc, bend_z), 0) == "1st bending about y-axis"
    assert describe_mode(sc, _fake_modes(sc, axial), 0) == "1st axial mode"
    assert describe_mode(sc, _fake_modes(sc, twist), 0) == (
        "1st torsion mode. Apertures 1&2 in phase, 3&4 in phase"
    )

    primary = set(sc.node_groups["primary3"])

    def piston3(p):
        u = np.zeros_like(p)
        u[[n in primary for n in sc.model.node_ids], 2] = 1.0
        return u

    assert describe_mode(sc, _fake_modes(sc, piston3), 0) == (
        "mirror-local: primary piston, aperture 3"
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mount_radius_fraction": 0.0}, "mount_radius_fraction"),
        ({"hexapod_strut_radius": -1.0}, "hexapod_strut_radius"),
        ({"secondary_strut_elements": 0}, "secondary_strut_elements"),
        ({"rwa_attach_face": "side"}, "rwa_attach_face"),
        ({"stiffening_factor": 0.0}, "stiffening_factor"),
    ],
)
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(DesignError, match=field):
        StructureOptions(**kwargs)


def test_rwa_attachment_outside_the_truss_is_rejected():
    with pytest.raises(DesignError, match="rwa_attach_frames"):
        build_spacecraft(
            DesignVector(), ConstantsVector(), StructureOptions(rwa_attach_frames=(21,))
        )


def test_secondary_strut_subdivision_keeps_the_mass():
    d, c = DesignVector(), ConstantsVector()
    one = build_spacecraft(d, c).mass_breakdown()
    three = build_spacecraft(d, c, StructureOptions(secondary_strut_elements=3))
    assert three.mass_breakdown()["collectors"] == pytest.approx(one["collectors"], rel=1e-12)
    assert len(three.node_groups["struts1"]) == 8
    assert mass_properties(three.model).mass == pytest.approx(one["total"], rel=1e-3)


def test_plots_draw_every_element(nominal_spacecraft, nominal_modes):
    sc = nominal_spacecraft
    fig = plot_model(sc)
    assert isinstance(fig, Figure)
    FigureCanvasAgg(fig).draw()  # 3D collections project their segments when drawn
    ax = fig.axes[0]
    n_segments = sum(
        len(col.get_segments()) for col in ax.collections if hasattr(col, "get_segments")
    )
    n_links = sum(len(r.dependents) for r in sc.model.rigids)
    assert n_segments == len(sc.model.beams) + n_links
    mesh = mirror_mesh(3.5, 6, 7.0, -0.9999964)
    ax2 = plot_mirror_mesh(mesh).axes[0]
    assert sum(len(col.get_paths()) for col in ax2.collections) == len(mesh.quads) + len(mesh.trias)
    fig3 = plot_mode_shape(sc, nominal_modes, 6)
    assert "1st bending about y-axis" in fig3.axes[0].get_title()


def test_undefined_prescription_names_the_field():
    sphere = DesignVector(primary_roc=1.0, primary_conic=0.0)  # no sphere of R = 1 spans 3.5 m
    with pytest.raises(DesignError, match="primary_roc"):
        build_spacecraft(sphere, ConstantsVector())
