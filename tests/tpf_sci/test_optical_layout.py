"""TPF SCI optical layout: geometry, equal pathlengths, and aperture-1 sensitivities against the
thesis's hand calculations (4.5) expressed in our frame."""

import dataclasses

import numpy as np
import pytest

from models.optics import ApertureMissError, Rays, optical_sensitivities, trace
from models.optics.sensitivity import beam_metrics, input_rays
from tpf_sci.design.layout import aperture_x, critical_points
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.optics.layout import LayoutOptions, optical_trains
from tpf_sci.optics.plots import plot_ray_trace

DESIGN, CONSTANTS = DesignVector(), ConstantsVector()
F1, F2 = DESIGN.primary_roc / 2, DESIGN.secondary_roc / 2
M = -F1 / F2
PS = DESIGN.ps_separation
SI = PS + CONSTANTS.baseline / 2 + CONSTANTS.image_distance  # secondary to image plane


def _chief_pl(train):
    return float(
        trace(train.surfaces, input_rays(train.surfaces, train.surfaces, train.beam, False)).opl[
            -1, 0
        ]
    )


@pytest.mark.parametrize("return_fold", ["roof", "flat"])
def test_equal_nominal_pathlengths(return_fold):
    trains = optical_trains(DESIGN, CONSTANTS, LayoutOptions(return_fold=return_fold))
    z_ref = trains[0].beam.reference_point[2]
    z_p = critical_points(DESIGN, CONSTANTS)["primary1"][2]
    expected = (z_ref - z_p) + 2 * PS + CONSTANTS.baseline / 2 + CONSTANTS.image_distance
    for t in trains:
        assert _chief_pl(t) == pytest.approx(expected, rel=1e-14), t.aperture


def test_tapered_truss_pathlength_difference_is_twice_the_height_difference():
    design = DesignVector.tapered(0.3)
    trains = optical_trains(design, CONSTANTS)
    pts = critical_points(design, CONSTANTS)
    dz = pts["primary2"][2] - pts["primary1"][2]
    assert dz > 0.1
    assert _chief_pl(trains[0]) - _chief_pl(trains[1]) == pytest.approx(2 * dz, rel=1e-12)


@pytest.mark.parametrize("return_fold", ["roof", "flat"])
def test_nominal_beams_meet_on_the_common_image_plane(return_fold):
    trains = optical_trains(DESIGN, CONSTANTS, LayoutOptions(return_fold=return_fold))
    centres = {tuple(t.surfaces[-1].position) for t in trains}
    assert len(centres) == 1
    for t in trains:
        m = beam_metrics(t.surfaces, t.surfaces, t.beam, tilt="lsq")
        for name in ("BSx", "BSy", "WTx", "WTy"):
            assert abs(m[name]) < 1e-12, (t.aperture, name)
        res = trace(t.surfaces, input_rays(t.surfaces, t.surfaces, t.beam, False))
        assert np.allclose(res.directions[-1, 0], [0, 0, 1], atol=1e-14)


def test_surfaces_and_node_mapping():
    trains = optical_trains(DESIGN, CONSTANTS)
    one, two = trains[0], trains[1]
    assert [s.name for s in one.surfaces] == [
        "primary1",
        "secondary1",
        "fold1",
        "combiner1",
        "image1",
    ]
    assert one.nodes == ("primary1", "secondary1", "primary1", "combiner", "combiner")
    assert [s.name for s in two.surfaces] == [
        "primary2",
        "secondary2",
        "fold2",
        "roof2a",
        "roof2b",
        "combiner2",
        "image2",
    ]
    assert two.nodes[3:5] == ("primary3", "primary3")
    x = aperture_x(CONSTANTS)
    assert two.surfaces[3].position[0] == pytest.approx(x[2])
    own = optical_trains(DESIGN, CONSTANTS, LayoutOptions(extra_fold_node="own"))[1]
    assert own.nodes[3:5] == ("primary2", "primary2")
    assert np.allclose(own.pivots[4], own.surfaces[4].position)
    flat = optical_trains(DESIGN, CONSTANTS, LayoutOptions(return_fold="flat"))[2]
    assert [s.name for s in flat.surfaces][3] == "return3"
    assert flat.nodes[3] == "primary2"


@pytest.fixture(scope="module")
def aperture1():
    t = optical_trains(DESIGN, CONSTANTS)[0]
    out = {}
    for chief_ray in ("stop", "fixed"):
        beam = dataclasses.replace(t.beam, chief_ray=chief_ray)
        for tilt in ("lsq", "chief"):
            out[chief_ray, tilt] = optical_sensitivities(t.surfaces, t.pivots, beam, tilt=tilt)
    return out


def test_aperture1_pathlength_matches_thesis_in_our_frame(aperture1):
    # thesis eq. 4.17 (CODE-V local z points away from the star at the primary): +2 primary,
    # -2 secondary. Ours: z toward the star, so -2 / +2. Folds turn d_in into d_out and give
    # d_in - d_out: fold1 (-z -> +x): (-1, 0, -1); combiner (+x -> +z): (+1, 0, -1), the
    # thesis's -1/+1 pair in its local fold frames; image plane: +1 along its normal.
    pl = aperture1["stop", "chief"]["PL"]
    expected = np.zeros((5, 6))
    expected[0, 2], expected[1, 2] = -2, 2
    expected[2, [0, 2]] = -1, -1
    expected[3, [0, 2]] = 1, -1
    expected[4, 2] = 1
    # lever arm: the combiner fold sits (z_beam - z_combiner) above the combiner node
    pts = critical_points(DESIGN, CONSTANTS)
    expected[3, 4] = pts["primary1"][2] - pts["combiner"][2]
    assert np.allclose(pl, expected, atol=1e-12)


def test_aperture1_wavefront_tilt_for_primary_rotation(aperture1):
    lsq = aperture1["stop", "lsq"]
    chief = aperture1["stop", "chief"]
    assert lsq["WTx"][0, 3] == pytest.approx(33.6176, rel=5e-3)  # thesis eq. 4.18
    assert lsq["WTy"][0, 4] == pytest.approx(-33.6176, rel=5e-3)
    assert chief["WTx"][0, 3] == pytest.approx(2 * M, rel=1e-6)  # eq. 4.19
    assert chief["WTy"][0, 4] == pytest.approx(-2 * M, rel=1e-6)


def test_aperture1_beam_shear_hand_formulas(aperture1):
    for key in aperture1:
        bs = aperture1[key]
        # eq. 4.36: primary rotation; in our frame rx shears along -y, ry along -x
        assert bs["BSy"][0, 3] == pytest.approx(-(2 * PS + 2 * M * SI), rel=1e-4)
        assert bs["BSx"][0, 4] == pytest.approx(-(2 * PS + 2 * M * SI), rel=1e-4)
    # eq. 4.37 without its printed factor 1/2 (which would give 62.5; the thesis quotes 124.6 and
    # CODE-V 125.06): (PS + M SI) / f1 = 125.056 for the fixed ray
    hand = (PS + M * SI) / F1
    fixed, stop = aperture1["fixed", "chief"], aperture1["stop", "chief"]
    assert fixed["BSy"][0, 1] == pytest.approx(hand, rel=1e-4)
    assert fixed["BSx"][0, 0] == pytest.approx(-hand, rel=1e-4)
    assert stop["BSy"][0, 1] == pytest.approx(hand + 1 / M, rel=1e-4)
    # secondary decenter (thesis -124.11 in its frame)
    assert fixed["BSy"][1, 1] == pytest.approx(-M * SI / F1, rel=1e-4)


def test_layout_options_validate():
    with pytest.raises(DesignError, match="return_fold"):
        LayoutOptions(return_fold="mirror")
    with pytest.raises(DesignError, match="extra_fold_node"):
        LayoutOptions(extra_fold_node="combiner")
    with pytest.raises(DesignError, match="roof_height"):
        LayoutOptions(roof_height=-1.0)
    with pytest.raises(DesignError, match="roof_height"):
        optical_trains(DESIGN, CONSTANTS.replace(image_distance=0.2))


def test_ray_trace_plot_draws_all_apertures():
    fig = plot_ray_trace(DESIGN, CONSTANTS, n_rays=3)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert {f"aperture {k}" for k in range(1, 5)} <= set(labels)
    assert len(fig.axes) == 2


def test_rays_class_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="rays"):
        Rays(np.zeros((2, 3)), np.zeros((3, 3)))


def test_flats_follow_the_beam_size_in_design_trades():
    design = DESIGN.replace(primary_diameter=5.0, secondary_diameter=0.5)
    t = optical_trains(design, CONSTANTS)[1]
    sens = optical_sensitivities(t.surfaces, t.pivots, t.beam, tilt="chief")
    assert sens["WTx"][0, 3] == pytest.approx(2 * M, rel=1e-6)
    small = optical_trains(design, CONSTANTS, LayoutOptions(fold_diameter=0.4))[1]
    with pytest.raises(ApertureMissError, match="fold2"):
        optical_sensitivities(small.surfaces, small.pivots, small.beam)
