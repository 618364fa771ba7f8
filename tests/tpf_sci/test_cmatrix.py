"""Cmatrix: names, physical invariants under rigid-body motion, geometry term by term, I/O."""

import os

import numpy as np
import pytest

from models.optics import trace
from models.optics.sensitivity import input_rays
from tpf_sci.design.layout import CRITICAL_NODES, aperture_x, critical_points
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.optics.cmatrix import COLUMN_NAMES, Cmatrix, compute_cmatrix
from tpf_sci.optics.layout import LayoutOptions, optical_trains
from tpf_sci.vocabulary import OUTPUTS

DESIGN, CONSTANTS = DesignVector(), ConstantsVector()
M = -DESIGN.primary_roc / DESIGN.secondary_roc
PS = DESIGN.ps_separation
SI = PS + CONSTANTS.baseline / 2 + CONSTANTS.image_distance
X = aperture_x(CONSTANTS)
THETA = 1.0  # linear map: any value


def _rigid(design, translation, rotation):
    """54 node motions of a rigid-body motion of the whole spacecraft about the origin."""
    pts = critical_points(design, CONSTANTS)
    rot = np.asarray(rotation, float)
    return np.concatenate(
        [
            np.concatenate([np.asarray(translation, float) + np.cross(rot, pts[n]), rot])
            for n in CRITICAL_NODES
        ]
    )


def _check(c, q, expected):
    """|C q - expected| <= 1e-9 of the size of the terms that were summed (per row)."""
    y = c.matrix @ q
    scale = np.maximum(np.abs(c.matrix) @ np.abs(q), 1.0)
    bad = np.abs(y - expected) > 1e-9 * scale
    assert not bad.any(), dict(zip(np.array(c.rows)[bad], y[bad], strict=True))


@pytest.fixture(scope="module")
def default():
    return compute_cmatrix(DESIGN, CONSTANTS)


def test_names_and_shape(default):
    assert default.matrix.shape == (15, 54)
    assert default.rows == tuple(
        [
            "OPD12",
            "OPD13",
            "OPD14",
            "DWTx12",
            "DWTy12",
            "DWTx13",
            "DWTy13",
            "DWTx14",
            "DWTy14",
            "DBSx12",
            "DBSy12",
            "DBSx13",
            "DBSy13",
            "DBSx14",
            "DBSy14",
        ]
    )
    assert default.columns[:7] == (
        "combiner.x",
        "combiner.y",
        "combiner.z",
        "combiner.rx",
        "combiner.ry",
        "combiner.rz",
        "primary1.x",
    )
    assert default.columns[-1] == "secondary4.rz"
    assert default.rows == OUTPUTS and default.columns == COLUMN_NAMES


def _geometric_delay(rotation_y):
    return np.concatenate([(X[0] - X[1:]) * rotation_y, np.zeros(12)])


@pytest.mark.parametrize("tilt", ["lsq", "chief"])
def test_rigid_body_invariants(tilt):
    c = compute_cmatrix(DESIGN, CONSTANTS, tilt=tilt)
    for axis in range(3):
        _check(c, _rigid(DESIGN, np.eye(3)[axis], np.zeros(3)), np.zeros(15))
    # rotation about y: aperture at x moves by dz = -theta x, its external path grows by theta x
    _check(c, _rigid(DESIGN, np.zeros(3), [0, THETA, 0]), _geometric_delay(THETA))
    # rotations about x and z (apertures share y = 0 and z offsets cancel in differences)
    _check(c, _rigid(DESIGN, np.zeros(3), [THETA, 0, 0]), np.zeros(15))
    _check(c, _rigid(DESIGN, np.zeros(3), [0, 0, THETA]), np.zeros(15))


def test_tapered_truss_rigid_rotation_shears_by_m_times_height_difference():
    # with a taper the inner primaries sit dz higher, so their secondary-to-image distance is
    # dz shorter; the exit beams all tilt by M theta, and the shears differ by M dz theta
    design = DesignVector.tapered(0.3)
    c = compute_cmatrix(design, CONSTANTS, tilt="chief")
    for axis in range(3):
        _check(c, _rigid(design, np.eye(3)[axis], np.zeros(3)), np.zeros(15))
    pts = critical_points(design, CONSTANTS)
    dz = {k: pts[f"primary{k}"][2] - pts["primary1"][2] for k in (2, 3, 4)}
    expected_y, expected_x = _geometric_delay(THETA), np.zeros(15)
    for k in (2, 3, 4):
        expected_y[OUTPUTS.index(f"DBSx1{k}")] = -M * dz[k] * THETA
        expected_x[OUTPUTS.index(f"DBSy1{k}")] = -M * dz[k] * THETA
    _check(c, _rigid(design, np.zeros(3), [0, THETA, 0]), expected_y)
    _check(c, _rigid(design, np.zeros(3), [THETA, 0, 0]), expected_x)


def test_fixed_chief_ray_breaks_translation_invariance_by_one_over_m():
    c = compute_cmatrix(DESIGN, CONSTANTS, chief_ray="fixed")
    _check(c, _rigid(DESIGN, np.zeros(3), [0, THETA, 0]), _geometric_delay(THETA))
    # rotation about z moves aperture k by x_k theta along y relative to its fixed chief ray;
    # the ray then crosses the pupil off-centre and exits shifted by that offset / M
    expected = np.zeros(15)
    for k in (2, 3, 4):
        expected[OUTPUTS.index(f"DBSy1{k}")] = -(X[0] - X[k - 1]) * THETA / M
    _check(c, _rigid(DESIGN, np.zeros(3), [0, 0, THETA]), expected)


def test_flat_return_fold_mirrors_the_inner_images():
    # thesis layout: the inner trains have one reflection more, so their exit beams tilt the
    # other way when the star moves across the baseline: 2 M theta of DWTy, and the chief ray
    # through the stop shears by (PS + M SI) theta per aperture
    c = compute_cmatrix(DESIGN, CONSTANTS, return_fold="flat", tilt="chief")
    expected = _geometric_delay(THETA)
    for k in (2, 3):
        expected[OUTPUTS.index(f"DWTy1{k}")] = -2 * M * THETA
        expected[OUTPUTS.index(f"DBSx1{k}")] = -2 * (PS + M * SI) * THETA
    _check(c, _rigid(DESIGN, np.zeros(3), [0, THETA, 0]), expected)
    for axis in range(3):
        _check(c, _rigid(DESIGN, np.eye(3)[axis], np.zeros(3)), np.zeros(15))


def test_thesis_node_reading_breaks_rigid_body_invariance():
    c = compute_cmatrix(DESIGN, CONSTANTS, extra_fold_node="own")
    y = c.matrix @ _rigid(DESIGN, np.zeros(3), [0, THETA, 0])
    assert abs(y[0] - (X[0] - X[1])) > 0.1


def test_opd_translation_terms_follow_the_geometry(default):
    # d PL / d (surface translation) = d_in - d_out for every surface hit at its vertex by the
    # chief ray, summed onto the surface's node: an independent assembly from nominal rays
    trains = optical_trains(DESIGN, CONSTANTS)
    pl = []
    for t in trains:
        row = np.zeros(54)
        res = trace(t.surfaces, input_rays(t.surfaces, t.surfaces, t.beam, False))
        d_in = np.vstack([t.beam.direction, res.directions[:-1, 0]])
        for j, (surf, node) in enumerate(zip(t.surfaces, t.nodes, strict=True)):
            d_out = res.directions[j, 0] if surf.reflects else 0.0
            col = 6 * CRITICAL_NODES.index(node)
            row[col : col + 3] += d_in[j] - d_out
        pl.append(row)
    trans = np.array([i % 6 < 3 for i in range(54)])
    for k in (2, 3, 4):
        got = default.matrix[OUTPUTS.index(f"OPD1{k}")][trans]
        assert np.allclose(got, (pl[0] - pl[k - 1])[trans], atol=1e-12)
    # along-baseline motion matters: the aperture-1 fold moving toward the centre shortens its leg
    assert default.entry("OPD14", "primary1.x") == pytest.approx(-1.0, abs=1e-12)
    assert default.entry("OPD14", "primary4.x") == pytest.approx(-1.0, abs=1e-12)


def test_save_load_roundtrip(tmp_path, default):
    path = tmp_path / "cmatrix.npz"
    default.save(path)
    back = Cmatrix.load(path)
    assert np.array_equal(back.matrix, default.matrix)
    assert back.rows == default.rows and back.columns == default.columns
    assert os.listdir(tmp_path) == ["cmatrix.npz"]
    bad = tmp_path / "bad.npz"
    np.savez(bad, other=np.zeros(3))
    with pytest.raises(DesignError, match="not a Cmatrix"):
        Cmatrix.load(bad)


def test_entry_and_validation(default):
    # primary (-2) and fold 1 (-1) share the node
    assert default.entry("OPD12", "primary1.z") == pytest.approx(-3.0, abs=1e-12)
    with pytest.raises(KeyError, match="primary9"):
        default.entry("OPD12", "primary9.z")
    with pytest.raises(DesignError, match="shape"):
        Cmatrix(np.zeros((15, 50)))
    with pytest.raises(DesignError, match="non-finite"):
        Cmatrix(np.full((15, 54), np.nan))


def test_layout_options_override(default):
    c = compute_cmatrix(DESIGN, CONSTANTS, layout=LayoutOptions(roof_height=0.25))
    # the roof height only moves lever arms of rotations: translation columns unchanged
    trans = np.array([i % 6 < 3 for i in range(54)])
    assert np.allclose(c.matrix[:, trans], default.matrix[:, trans], atol=1e-9)


def test_cmatrix_independent_of_differentiation_step():
    ref = compute_cmatrix(DESIGN, CONSTANTS, tilt="chief").matrix
    scale = np.max(np.abs(ref), axis=1, keepdims=True)
    for step in (1e-6, 1e-5):
        c = compute_cmatrix(DESIGN, CONSTANTS, tilt="chief", method="central", step=step).matrix
        assert np.all(np.abs(c - ref) <= 1e-6 * scale)
