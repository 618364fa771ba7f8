"""Linear sensitivities of an afocal Cassegrain + fold + image plane against paraxial hand
formulas (thesis 4.5), geometry, and step-size independence."""

import dataclasses

import numpy as np
import pytest

from models.optics import (
    Beam,
    ConicMirror,
    FlatMirror,
    ImagePlane,
    OpticsError,
    bs_deriv,
    frame_from_normal,
    optical_sensitivities,
    pl_deriv,
    trace,
    wt_deriv,
)
from models.optics.sensitivity import input_rays

R1, R2, K1, K2 = 7.0, -0.4076273, -0.9999964, -0.9999393
F1, F2 = R1 / 2, R2 / 2
M = -F1 / F2
PS = (R1 + R2) / 2
LEG = 5.0  # fold to image plane


def _telescope():
    """Primary at the origin (axis +z), secondary above, fold at the primary vertex sending the
    beam to +x, image plane LEG further (local axes e1 = +z... chosen as z, y, propagation x)."""
    down = np.diag([1.0, -1.0, -1.0])
    surfaces = [
        ConicMirror("primary", np.zeros(3), np.eye(3), 1.75, roc=R1, conic=K1),
        ConicMirror("secondary", np.array([0, 0, PS]), down, 0.2, roc=R2, conic=K2),
        FlatMirror("fold", np.zeros(3), frame_from_normal([1, 0, 1], [1, 0, -1]), 0.2),
        ImagePlane("image", np.array([LEG, 0, 0]), frame_from_normal([1, 0, 0], [0, 0, 1])),
    ]
    pivots = [s.position for s in surfaces]
    beam = Beam(reference_point=(0, 0, 6.0), pupil_radius=1.75)
    return surfaces, pivots, beam


SI = PS + LEG


@pytest.fixture(scope="module")
def chief():
    s, p, b = _telescope()
    return optical_sensitivities(s, p, b, tilt="chief")


def test_pathlength_translation_sensitivity_is_d_in_minus_d_out(chief):
    s, _, b = _telescope()
    res = trace(s, input_rays(s, s, b, bundle=False))
    d_before = np.vstack([b.direction, res.directions[:-1, 0]])
    for j, surf in enumerate(s):
        expected = d_before[j] - (res.directions[j, 0] if surf.reflects else 0.0)
        assert np.allclose(chief["PL"][j, :3], expected, atol=1e-12), surf.name


def test_primary_tilt_wavefront_tilt_is_two_m(chief):
    # signs depend on the image-plane axes (tested on the TPF layout); magnitudes here
    assert abs(chief["WTx"][0, 3]) == pytest.approx(2 * M, rel=1e-9)
    assert abs(chief["WTy"][0, 4]) == pytest.approx(2 * M, rel=1e-9)


def test_primary_tilt_beam_shear_is_two_ps_plus_two_m_si(chief):
    assert abs(chief["BSy"][0, 3]) == pytest.approx(2 * PS + 2 * M * SI, rel=1e-9)
    assert abs(chief["BSx"][0, 4]) == pytest.approx(2 * PS + 2 * M * SI, rel=1e-9)


def test_primary_decenter_shear_fixed_and_stop_following_chief_ray(chief):
    s, p, b = _telescope()
    fixed = optical_sensitivities(s, p, dataclasses.replace(b, chief_ray="fixed"), tilt="chief")
    hand = (PS + M * SI) / F1
    assert abs(fixed["BSy"][0, 1]) == pytest.approx(hand, rel=1e-9)
    assert abs(chief["BSy"][0, 1]) == pytest.approx(hand + 1 / M, rel=1e-9)
    # the secondary does not set the chief ray: both definitions agree
    assert fixed["BSy"][1, 1] == pytest.approx(chief["BSy"][1, 1], rel=1e-12)
    assert abs(chief["BSy"][1, 1]) == pytest.approx(M * SI / F1, rel=1e-9)


def test_decenter_tilt_consistent_with_decenter_shear(chief):
    # a decentered secondary tilts the exit beam by d/|f2| and shears it by that tilt times the
    # secondary-to-image distance
    tilt = chief["WTx"][1, 1]
    assert abs(tilt) == pytest.approx(1 / abs(F2), rel=1e-9)
    assert abs(chief["BSy"][1, 1]) == pytest.approx(abs(tilt) * SI, rel=1e-9)


def test_lsq_and_chief_tilt_agree_for_a_flat(chief):
    s, p, b = _telescope()
    lsq = optical_sensitivities(s, p, dataclasses.replace(b, n_rings=3, n_azimuth=8))
    # flats add no aberration: both definitions agree for fold and image plane
    for m in ("WTx", "WTy"):
        assert np.allclose(lsq[m][2:], chief[m][2:], atol=1e-9)
    # the tilted primary adds coma, part of which is Zernike tilt
    assert abs(lsq["WTx"][0, 3]) == pytest.approx(33.66, rel=1e-3)


def test_rigid_translation_of_the_whole_train_gives_no_shear_or_tilt(chief):
    for k in range(3):
        for m in ("WTx", "WTy", "BSx", "BSy"):
            assert abs(chief[m][:, k].sum()) < 1e-9
        # only the external leg changes, by d_star . t (moving toward the star shortens it)
        assert chief["PL"][:, k].sum() == pytest.approx(np.eye(3)[k] @ [0, 0, -1], abs=1e-12)


@pytest.mark.parametrize("tilt", ["chief", "lsq"])
def test_derivatives_independent_of_step_size(tilt):
    s, p, b = _telescope()
    b = dataclasses.replace(b, n_rings=3, n_azimuth=8)
    ref = optical_sensitivities(s, p, b, tilt=tilt)
    scale = {m: np.max(np.abs(ref[m])) for m in ref.values}
    # complex step: exact up to rounding, which the plane fit over a 0.1 m beam of 15 m
    # pathlengths amplifies to ~1e-11 of the largest entry
    for h in (1e-10, 1e-30):
        other = optical_sensitivities(s, p, b, tilt=tilt, step=h)
        for m in ref.values:
            assert np.allclose(other[m], ref[m], rtol=0, atol=1e-10 * scale[m])
    central = [
        optical_sensitivities(s, p, b, tilt=tilt, method="central", step=h) for h in (1e-6, 1e-5)
    ]
    for c in central:
        for m in ref.values:
            assert np.allclose(c[m], ref[m], rtol=0, atol=1e-6 * scale[m]), m


def test_wrappers_have_thesis_shapes():
    s, p, b = _telescope()
    assert pl_deriv(s, p, b).shape == (4, 6)
    assert wt_deriv(s, p, dataclasses.replace(b, n_rings=2, n_azimuth=6), axis="y").shape == (4, 6)
    assert bs_deriv(s, p, b).shape == (4, 12)
    with pytest.raises(OpticsError, match="axis"):
        wt_deriv(s, p, b, axis="z")


@pytest.mark.parametrize(
    "kwargs, match",
    [(dict(tilt="zernike"), "tilt"), (dict(method="forward"), "method"), (dict(step=-1.0), "step")],
)
def test_bad_options_raise(kwargs, match):
    s, p, b = _telescope()
    with pytest.raises(OpticsError, match=match):
        optical_sensitivities(s, p, b, **kwargs)


def test_bad_beam_raises():
    with pytest.raises(OpticsError, match="chief_ray"):
        Beam(chief_ray="marginal")
    with pytest.raises(OpticsError, match="direction"):
        Beam(direction=(0, 0, 0))


def test_perturbation_pushing_ray_off_a_mirror_names_it():
    s, p, b = _telescope()
    s[1] = dataclasses.replace(s[1], aperture_radius=0.1005)  # the beam footprint is ~0.1 m
    with pytest.raises(OpticsError, match="secondary"):
        optical_sensitivities(s, p, b, method="central", step=1e-2)
