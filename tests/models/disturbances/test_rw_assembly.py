"""Wheel assembly: rotation to the body frame, mounts, offsets, bad orientations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from blocks.spectra import power_band_psd
from models.disturbances.assembly import (
    WheelAssembly,
    WheelMount,
    orthogonal_mounts,
    pyramid_mounts,
)
from models.disturbances.broadband import SpeedRange, harmonic_mean_square, table_psd, wheel_psd
from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import ithaco_e_wheel

F = np.linspace(1.0, 330.0, 400)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rotation_preserves_trace_and_force_torque_blocks(seed):
    R = Rotation.random(random_state=seed).as_matrix()
    wheel = ithaco_e_wheel()
    a = WheelAssembly(wheel=wheel, mounts=(WheelMount(R),))
    S_w = wheel_psd(wheel, F, a.speeds)
    S_b = a.psd(F)
    for blk in (slice(0, 3), slice(3, 6), slice(0, 6)):
        tr_w = np.trace(S_w[:, blk, blk], axis1=1, axis2=2)
        tr_b = np.trace(S_b[:, blk, blk], axis1=1, axis2=2)
        assert np.allclose(tr_b, tr_w, rtol=1e-12, atol=0)
    assert np.allclose(
        np.linalg.eigvalsh(S_b), np.linalg.eigvalsh(S_w), atol=1e-12 * S_w.real.max()
    )


def test_default_orthogonal_assembly_channels():
    wheel = ithaco_e_wheel()
    a = WheelAssembly()
    assert a.n_wheels == 3 and a.total_mass_kg == pytest.approx(32.4)
    axes = np.array([m.spin_axis for m in a.mounts])
    assert np.allclose(axes, np.eye(3))
    S = a.psd(F)
    rf = table_psd(wheel.radial_force, F, a.speeds)
    af = table_psd(wheel.axial_force, F, a.speeds)
    rt = table_psd(wheel.radial_torque, F, a.speeds)
    for k in range(3):
        # each body force axis: one wheel's axial force plus two wheels' radial force
        assert np.allclose(S[:, k, k].real, af + 2 * rf, rtol=1e-12)
        assert np.allclose(S[:, 3 + k, 3 + k].real, 2 * rt, rtol=1e-12)
    assert np.allclose(S, np.conj(np.transpose(S, (0, 2, 1))))
    # the z wheel's radial pair is in quadrature in body x-y; x and y wheels add none there
    assert np.allclose(S[:, 0, 1], 1j * rf)


def test_pyramid_magic_angle_is_orthogonal_and_same_total_trace():
    mounts = pyramid_mounts()
    axes = np.array([m.spin_axis for m in mounts])
    assert np.allclose(axes @ axes.T, np.eye(3), atol=1e-12)
    tr_p = np.trace(WheelAssembly(mounts=mounts).psd(F), axis1=1, axis2=2)
    tr_o = np.trace(WheelAssembly(mounts=orthogonal_mounts()).psd(F), axis1=1, axis2=2)
    assert np.allclose(tr_p, tr_o, rtol=1e-12)
    assert len(pyramid_mounts(4, 30.0)) == 4


def test_offset_adds_r_cross_f_torque():
    wheel = ithaco_e_wheel()
    d = 0.3
    a = WheelAssembly(mounts=(WheelMount(np.eye(3), offset_m=np.array([0.0, 0.0, d])),))
    S = a.psd(F)
    rf = table_psd(wheel.radial_force, F, a.speeds)
    rt = table_psd(wheel.radial_torque, F, a.speeds)
    # Tx_node = Tx - d Fy: independent force and torque, so the variances add
    assert np.allclose(S[:, 3, 3].real, rt + d**2 * rf, rtol=1e-12)
    assert np.allclose(S[:, 3, 1], -d * rf)


def test_spin_sense_conjugates_cross_spectrum():
    a = WheelAssembly(mounts=(WheelMount(np.eye(3), spin_sense=-1),))
    b = WheelAssembly(mounts=(WheelMount(np.eye(3)),))
    assert np.allclose(a.psd(F), np.conj(b.psd(F)))


@pytest.mark.parametrize(
    "R",
    [
        np.diag([1.0, 1.0, -1.0]),  # reflection
        np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),  # not orthogonal
        2 * np.eye(3),
    ],
)
def test_not_a_rotation_is_rejected(R):
    with pytest.raises(DisturbanceError, match="not a rotation"):
        WheelMount(R)


def test_other_bad_mounts():
    with pytest.raises(DisturbanceError, match="3x3"):
        WheelMount(np.eye(2))
    with pytest.raises(DisturbanceError, match="spin_sense"):
        WheelMount(np.eye(3), spin_sense=2)
    with pytest.raises(DisturbanceError, match="offset_m"):
        WheelMount(np.eye(3), offset_m=np.array([0.0, 1.0]))
    with pytest.raises(DisturbanceError, match="mounts is empty"):
        WheelAssembly(mounts=())
    with pytest.raises(DisturbanceError, match="wheel_mass_kg"):
        WheelAssembly(wheel_mass_kg=-1.0)
    with pytest.raises(DisturbanceError, match="SpeedRange"):
        WheelAssembly(speeds=(0, 3000))
    assert WheelAssembly(speeds=SpeedRange(100.0, 200.0)).band_edges()[0] == pytest.approx(100 / 60)


def test_assembly_psd_is_the_sum_of_the_wheels_transformed_psds():
    """`WheelAssembly.psd` (one scalar PSD per harmonic table times constant matrices) against
    the sum over mounts of ``T S_wheel T^T`` evaluated wheel by wheel (`wheel_psds`), with
    mixed spin senses and offsets."""
    mounts = tuple(
        WheelMount(
            Rotation.random(random_state=k).as_matrix(),
            spin_sense=(-1) ** k,
            offset_m=np.array([0.1 * k, -0.2, 0.3]),
        )
        for k in range(3)
    )
    a = WheelAssembly(mounts=mounts)
    f = np.concatenate([F, [0.0]])
    ref = a.wheel_psds(f).sum(axis=0)
    np.testing.assert_allclose(a.psd(f), ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    with pytest.raises(DisturbanceError, match="finite"):
        a.psd(np.array([1.0, np.nan]))


@pytest.mark.parametrize(
    "assembly",
    [
        WheelAssembly(),
        WheelAssembly(mounts=pyramid_mounts(4, 40.0), speeds=SpeedRange(300.0, 2500.0)),
    ],
)
def test_power_bands_reproduce_the_psd(assembly):
    """The f^4 bands (one per distinct harmonic band, wheels merged) are the PSD, away from the
    band edges (where the PSD takes the mean of its one-sided limits), and integrate to the
    harmonics' mean squares."""
    bands = assembly.power_bands()
    edges = assembly.band_edges()
    w = assembly.wheel
    harmonics = np.unique(
        np.r_[w.radial_force.h_array, w.axial_force.h_array, w.radial_torque.h_array]
    )
    assert all(b.power == 4 for b in bands) and len(bands) == harmonics.size
    f = np.geomspace(0.05, 1.1 * edges[-1], 4001)
    f = f[np.min(np.abs(f[:, None] / edges[None, edges > 0] - 1), axis=1) > 1e-9]
    S = assembly.psd(f)
    np.testing.assert_allclose(power_band_psd(bands, f, 6), S, rtol=0, atol=1e-14 * np.abs(S).max())
    total = sum(b.level * (b.hi_hz**5 - b.lo_hz**5) / 5 for b in bands)  # int K f^4 df
    per_wheel = sum(
        axes * harmonic_mean_square(c, assembly.speeds)
        for table, axes in ((w.radial_force, 2), (w.axial_force, 1), (w.radial_torque, 2))
        for c in table.c_array
    )  # a rotation keeps the trace of the force and torque blocks (no offsets)
    np.testing.assert_allclose(np.trace(total), assembly.n_wheels * per_wheel, rtol=1e-12)
