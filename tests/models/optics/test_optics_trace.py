"""Ray tracer: intersections and reflections against analytic geometry; bad input."""

import numpy as np
import pytest

from models.optics import (
    ApertureMissError,
    ConicMirror,
    FlatMirror,
    ImagePlane,
    NoIntersectionError,
    OpticsError,
    Rays,
    SurfaceBehindError,
    frame_from_normal,
    perturb,
    rotation_from_vector,
    trace,
)

DOWN = np.array([0.0, 0.0, -1.0])


def _down_rays(heights, z0=5.0):
    p = np.array([[h, 0.3 * h, z0] for h in heights])
    return Rays(p, np.tile(DOWN, (len(heights), 1)))


def test_paraboloid_sends_axial_rays_through_focus():
    roc = 2.0
    mirror = ConicMirror("para", np.zeros(3), np.eye(3), 1.5, roc=roc, conic=-1.0)
    image = ImagePlane("img", np.array([0.0, 0.0, 3.0]), np.eye(3))
    res = trace([mirror, image], _down_rays([0.0, 0.1, 0.5, -0.9, 1.2]))
    focus = np.array([0.0, 0.0, roc / 2])
    hit, d = res.points[0], res.directions[0]
    miss = np.cross(focus - hit, d)
    assert np.max(np.abs(miss)) < 1e-14


def test_sphere_intersection_and_reflection_law():
    roc, h = 3.0, np.array([0.2, 0.7, 1.1])
    sphere = ConicMirror("sph", np.zeros(3), np.eye(3), 2.0, roc=roc, conic=0.0)
    res = trace([sphere], _down_rays(h))
    r2 = h**2 * (1 + 0.09)
    assert np.allclose(res.points[0][:, 2], roc - np.sqrt(roc**2 - r2), atol=1e-15, rtol=0)
    normal = (np.array([0, 0, roc]) - res.points[0]) / roc
    d_in, d_out = DOWN, res.directions[0]
    # equal angles, and the change of direction along the normal
    assert np.allclose(normal @ d_in, -np.sum(normal * d_out, axis=1), atol=1e-15)
    assert np.allclose(np.cross(d_out - d_in, normal), 0.0, atol=1e-15)
    assert np.allclose(np.sum(d_out**2, axis=1), 1.0, atol=1e-15)


def test_conic_newton_refinement_lands_on_surface_for_oblique_rays():
    c, k = -1 / 0.4076273, -0.9999393
    rot = rotation_from_vector(np.array([0.02, -0.01, 0.3]))
    mirror = ConicMirror(
        "sec", np.array([0.1, -0.2, 3.0]), rot @ np.diag([1, -1, -1]), 1.0, roc=-0.4076273, conic=k
    )
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(0.0, 0.2, 20), rng.uniform(-0.3, -0.1, 20), np.zeros(20)])
    d = np.column_stack([rng.uniform(-0.05, 0.05, 20), rng.uniform(-0.05, 0.05, 20), np.ones(20)])
    res = trace([mirror], Rays(p, d))
    q = res.local_points[0]
    f = c * (q[:, 0] ** 2 + q[:, 1] ** 2 + (1 + k) * q[:, 2] ** 2) - 2 * q[:, 2]
    assert np.max(np.abs(f)) < 1e-15


def test_opl_is_the_sum_of_segment_lengths():
    m1 = FlatMirror("m1", np.zeros(3), frame_from_normal([1, 0, 1], [1, 0, -1]), 1.0)
    img = ImagePlane("img", np.array([4.0, 0, 0]), frame_from_normal([1, 0, 0], [0, 0, 1]))
    rays = Rays(np.array([[0.0, 0.0, 2.0], [0.1, 0.2, 2.0]]), np.tile(DOWN, (2, 1)))
    res = trace([m1, img], rays)
    seg1 = np.sqrt(np.sum((res.points[0] - rays.points) ** 2, axis=1))
    seg2 = np.sqrt(np.sum((res.points[1] - res.points[0]) ** 2, axis=1))
    assert np.allclose(res.opl[-1], seg1 + seg2, rtol=1e-15)
    assert np.allclose(res.directions[0], [1, 0, 0], atol=1e-15)


def test_ray_outside_aperture_raises_naming_surface():
    mirror = ConicMirror("primary1", np.zeros(3), np.eye(3), 0.5, roc=7.0, conic=-1.0)
    with pytest.raises(ApertureMissError, match="primary1"):
        trace([mirror], _down_rays([0.1, 0.8]))


def test_report_mode_lists_vignetted_rays():
    mirror = ConicMirror("primary1", np.zeros(3), np.eye(3), 0.5, roc=7.0, conic=-1.0)
    res = trace([mirror], _down_rays([0.1, 0.8, 0.2]), on_miss="report")
    assert list(res.vignetted["primary1"]) == [1]


def test_surface_behind_previous_raises_naming_surface():
    fold = FlatMirror("fold", np.zeros(3), frame_from_normal([1, 0, 1], [1, 0, -1]), 1.0)
    behind = ImagePlane("detector", np.array([-3.0, 0, 0]), frame_from_normal([1, 0, 0], [0, 0, 1]))
    with pytest.raises(SurfaceBehindError, match="detector"):
        trace([fold, behind], _down_rays([0.0]))


def test_sphere_traced_from_inside_picks_the_vertex_half():
    sphere = ConicMirror("sph", np.zeros(3), np.eye(3), 3.0, roc=3.0, conic=0.0)
    res = trace([sphere], _down_rays([0.5], z0=5.0))
    assert res.points[0][0, 2] < 1.0


def test_conic_behind_previous_raises_naming_surface():
    mirror = ConicMirror("secondary1", np.array([0, 0, 4.0]), np.eye(3), 1.0, roc=7.0, conic=-1)
    with pytest.raises(SurfaceBehindError, match="secondary1"):
        trace([mirror], _down_rays([0.1], z0=2.0))


def test_conic_without_real_intersection_raises_naming_surface():
    sphere = ConicMirror("ball", np.zeros(3), np.eye(3), np.inf, roc=-1.0, conic=0.0)
    with pytest.raises(NoIntersectionError, match="ball"):
        trace([sphere], _down_rays([2.5]))


def test_ray_parallel_to_plane_raises():
    plane = ImagePlane("img", np.zeros(3), frame_from_normal([1, 0, 0], [0, 0, 1]))
    with pytest.raises(NoIntersectionError, match="img"):
        trace([plane], _down_rays([0.3]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(rotation=np.diag([1.0, 1.0, -1.0])), "proper rotation"),
        (dict(aperture_radius=0.0), "aperture_radius"),
        (dict(position=np.zeros(2)), "position"),
    ],
)
def test_bad_surface_definitions_raise(kwargs, match):
    base = dict(name="m", position=np.zeros(3), rotation=np.eye(3), aperture_radius=1.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        FlatMirror(**base)


def test_zero_radius_of_curvature_raises():
    with pytest.raises(ValueError, match="roc"):
        ConicMirror("p", np.zeros(3), np.eye(3), 1.0, roc=0.0)


def test_duplicate_surface_names_raise():
    m = FlatMirror("m", np.zeros(3), np.eye(3))
    with pytest.raises(OpticsError, match="unique"):
        trace([m, m], _down_rays([0.0]))


def test_rotation_from_vector_is_a_rotation_and_linearizes_to_cross_product():
    theta = np.array([0.3, -0.2, 0.5])
    r = rotation_from_vector(theta)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(r), 1.0)
    axis = theta / np.sqrt(theta @ theta)
    assert np.allclose(r @ axis, axis, atol=1e-15)
    # complex step: d(R v)/d theta_k = e_k x v exactly
    v = np.array([0.7, 1.1, -0.4])
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        deriv = np.imag(rotation_from_vector(1e-30j * e) @ v) / 1e-30
        assert np.allclose(deriv, np.cross(e, v), atol=1e-15)


def test_perturb_moves_about_the_pivot():
    m = FlatMirror("m", np.array([1.0, 2.0, 3.0]), np.eye(3))
    pivot = np.array([0.0, 0.0, 1.0])
    dof = np.array([0.01, -0.02, 0.03, 0.0, 0.0, 0.1])
    moved = perturb(m, dof, pivot)
    expected = pivot + dof[:3] + rotation_from_vector(dof[3:]) @ (m.position - pivot)
    assert np.allclose(moved.position, expected, atol=1e-15)
    assert np.allclose(moved.rotation, rotation_from_vector(dof[3:]), atol=1e-15)
    with pytest.raises(ValueError, match="dof"):
        perturb(m, np.zeros(5), pivot)
