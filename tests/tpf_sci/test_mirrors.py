"""Mirror grid points (thesis 3.2 algorithm), mesh topology, area, sag and mass."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from models.structure import FEModel, Material, mass_properties
from tpf_sci.design.vector import ConstantsVector, DesignError
from tpf_sci.structure.mirrors import conic_sag, mirror_mesh, quadrant_grid_points

D1, R1, K1 = 3.5, 7.0, -0.9999964


def _signed_areas(xy: np.ndarray, elements: np.ndarray) -> np.ndarray:
    p = xy[elements]
    x, y = p[..., 0], p[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)


@pytest.mark.parametrize("res", [1, 2, 3, 6, 9])
def test_quadrant_spokes_follow_the_thesis_algorithm(res):
    r, dr = D1 / 2, D1 / 2 / res
    pts = quadrant_grid_points(D1, res)
    assert len(pts) == res * (res + 1) // 2 + res + 1
    start = 0
    for n in range(res):
        spoke = pts[start : start + res - n + 1]
        start += res - n + 1
        th = math.pi / 2 - n * math.pi / 2 / res
        assert np.allclose(spoke[0], [n * dr, 0.0])
        assert np.allclose(spoke[-1], [r * math.cos(th), r * math.sin(th)])
        steps = np.linalg.norm(np.diff(spoke, axis=0), axis=1)
        assert np.allclose(steps, steps[0])  # equal edges along the spoke
    assert np.allclose(pts[-1], [r, 0.0])  # the x-axis rim point the extracted code omits


@pytest.mark.parametrize("res", [1, 2, 4, 6, 11])
def test_full_disc_points_unique_symmetric_and_counted(res):
    m = mirror_mesh(D1, res, R1, K1)
    n = len(m.xy)
    assert n == 2 * res**2 + 2 * res + 1
    dist = np.linalg.norm(m.xy[:, None] - m.xy[None], axis=2) + np.eye(n)
    assert dist.min() > 1e-3 * D1 / res  # no duplicates
    keys = {tuple(np.round(p, 9)) for p in m.xy}
    for flip in ([-1, 1], [1, -1], [-1, -1]):
        assert {tuple(np.round(p * flip, 9)) for p in m.xy} == keys
    assert np.allclose(m.xy[0], 0.0) and m.z[0] == 0.0  # vertex = node 0


@pytest.mark.parametrize("res", [1, 2, 6, 9])
def test_mesh_is_a_conforming_oriented_disc(res):
    m = mirror_mesh(D1, res, R1, K1)
    assert m.quads.shape == (2 * res * (res - 1), 4)
    assert m.trias.shape == (4 * res, 3)
    assert np.all(_signed_areas(m.xy, m.quads) > 0)
    assert np.all(_signed_areas(m.xy, m.trias) > 0)
    edges = Counter()
    for el in [*m.quads.tolist(), *m.trias.tolist()]:
        for a, b in zip(el, el[1:] + el[:1], strict=True):
            edges[(min(a, b), max(a, b))] += 1
    assert set(edges.values()) <= {1, 2}
    boundary = [e for e, c in edges.items() if c == 1]
    assert len(boundary) == 4 * res == len(m.rim)
    n_faces = len(m.quads) + len(m.trias)
    assert len(m.xy) - len(edges) + n_faces == 1  # Euler characteristic of a disc


@pytest.mark.parametrize("res", [1, 3, 6])
def test_projected_area_is_the_regular_rim_polygon(res):
    m = mirror_mesh(D1, res, R1, K1)
    n = 4 * res
    polygon = 0.5 * n * (D1 / 2) ** 2 * math.sin(2 * math.pi / n)
    assert m.projected_area() == pytest.approx(polygon, rel=1e-12)


def test_area_converges_to_the_disc():
    disc = math.pi * D1**2 / 4
    errors = [abs(mirror_mesh(D1, res, 1e6, 0.0).area() - disc) / disc for res in (6, 12, 24)]
    assert errors[0] < 0.012
    assert errors[2] < 1e-3
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.05)  # O(res^-2)


def test_sag_of_parabola_and_sphere():
    r = np.linspace(0.0, 1.75, 8)
    assert np.allclose(conic_sag(r, 7.0, -1.0), r**2 / 14.0, rtol=1e-14, atol=0)
    assert np.allclose(conic_sag(r, 7.0, 0.0), 7.0 - np.sqrt(49.0 - r**2), rtol=1e-12)
    assert np.allclose(conic_sag(r, -0.4, -1.0), -(r**2) / 0.8)  # odd in the curvature


def test_mesh_sag_is_the_prescription():
    m = mirror_mesh(D1, 6, R1, K1)
    r = np.hypot(m.xy[:, 0], m.xy[:, 1])
    c = 1 / R1
    expected = c * r**2 / (1 + np.sqrt(1 - (1 + K1) * c**2 * r**2))
    assert np.allclose(m.z, expected, rtol=1e-14, atol=0)
    assert m.z[m.rim].min() == pytest.approx(1.75**2 / 14, rel=1e-5)


def test_mirror_mass_is_areal_density_times_area():
    c = ConstantsVector()
    m = mirror_mesh(D1, c.mesh_res, R1, K1)
    model = FEModel()
    for i, p in enumerate(m.points):
        model.add_node(i + 1, p)
    mat = Material(3e13, c.mirror_poisson, c.mirror_density)
    for el in [*m.quads.tolist(), *m.trias.tolist()]:
        model.add_shell([k + 1 for k in el], c.mirror_thickness, mat)
    fe_mass = mass_properties(model).mass
    assert fe_mass == pytest.approx(c.mirror_areal_density * m.area(), rel=2e-3)
    # the curved 3D area exceeds the flat polygon by about (r/R)^2 / 4
    assert m.area() / m.projected_area() == pytest.approx(1 + (1.75 / 7) ** 2 / 4, rel=1e-3)


def test_bad_mesh_input_names_the_field():
    with pytest.raises(DesignError, match="mesh_res"):
        quadrant_grid_points(D1, 0)
    with pytest.raises(DesignError, match="mesh_res"):
        ConstantsVector(mesh_res=0)
    with pytest.raises(DesignError, match="diameter"):
        mirror_mesh(-1.0, 6, R1, K1)
    with pytest.raises(DesignError, match="roc"):
        conic_sag(np.array([2.0]), 1.0, 0.0)  # a sphere of R = 1 has no point at r = 2
