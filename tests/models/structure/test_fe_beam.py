"""3D beam element against Euler-Bernoulli, bar and torsion theory (cantilever and free-free)."""

from __future__ import annotations

import numpy as np
import pytest
from fe_helpers import ALU, SECTION, beam_line, random_rotation

from models.structure import BeamSection, FEModel, assemble, rigid_body_modes, solve_modes

L = 2.0
# Roots of cos(bL) cosh(bL) = -1 (cantilever) and = +1 (free-free).
CANTILEVER_ROOT = 1.8751040687119611
FREE_ROOT = 4.7300407448627040


def _bending(root: float, inertia: float) -> float:
    return root**2 / (2 * np.pi * L**2) * np.sqrt(ALU.E * inertia / (ALU.rho * SECTION.A))


def _closest(freqs: np.ndarray, target: float) -> float:
    return float(freqs[np.argmin(np.abs(freqs - target))])


def _direction_energy(modes, index: int, dof: int) -> float:
    """Fraction of the mode's translational amplitude in global direction ``dof``."""
    shape = modes.shapes[:, index].reshape(-1, 6)[:, :3]
    return float(np.sum(shape[:, dof] ** 2) / np.sum(shape**2))


def _cantilever(n_el: int, mass: str = "consistent"):
    model = beam_line(n_el, L)
    model.add_spc(1, "123456")
    return solve_modes(model, 2000.0, n_rigid=0, beam_mass=mass)


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_cantilever_converges_to_theory(mass):
    c_axial = np.sqrt(ALU.E / ALU.rho)
    c_torsion = np.sqrt(ALU.G * SECTION.J / (ALU.rho * SECTION.Ip))
    exact = {
        "bend_z (Iy)": _bending(CANTILEVER_ROOT, SECTION.Iy),
        "bend_y (Iz)": _bending(CANTILEVER_ROOT, SECTION.Iz),
        "axial": c_axial / (4 * L),
    }
    if mass == "consistent":  # lumped CBAR mass has no torsional inertia
        exact["torsion"] = c_torsion / (4 * L)
    errors = {n: {} for n in (4, 8, 16)}
    for n in errors:
        f = _cantilever(n, mass).frequencies_hz
        errors[n] = {k: abs(_closest(f, v) / v - 1) for k, v in exact.items()}
    for key in exact:
        assert errors[8][key] < errors[4][key] and errors[16][key] < errors[8][key], key
    fine = errors[16]
    if mass == "consistent":
        assert fine["bend_z (Iy)"] < 1e-6 and fine["bend_y (Iz)"] < 1e-6
        assert fine["axial"] < 5e-4 and fine["torsion"] < 5e-4
        # bending converges as h^4, bar/torsion as h^2
        assert errors[8]["bend_y (Iz)"] / errors[16]["bend_y (Iz)"] > 12
        assert errors[8]["axial"] / errors[16]["axial"] == pytest.approx(4.0, rel=0.02)
    else:
        assert fine["bend_z (Iy)"] < 5e-3 and fine["axial"] < 5e-3


def test_bending_planes_follow_orientation():
    """Iz resists bending in the local x-y plane; local y = global y for orientation (0,1,0)."""
    modes = _cantilever(10)
    f = modes.frequencies_hz
    i_iy = int(np.argmin(np.abs(f - _bending(CANTILEVER_ROOT, SECTION.Iy))))
    i_iz = int(np.argmin(np.abs(f - _bending(CANTILEVER_ROOT, SECTION.Iz))))
    assert _direction_energy(modes, i_iy, 2) > 0.999  # Iy: motion along z
    assert _direction_energy(modes, i_iz, 1) > 0.999  # Iz: motion along y


def test_free_free_beam():
    model = beam_line(20, L)
    modes = solve_modes(model, 2000.0, n_rigid=6)
    f = modes.frequencies_hz
    assert np.all(f[:6] == 0.0) and f[6] > 1.0
    exact = {
        "Iy": _bending(FREE_ROOT, SECTION.Iy),
        "Iz": _bending(FREE_ROOT, SECTION.Iz),
        "axial": np.sqrt(ALU.E / ALU.rho) / (2 * L),
        "torsion": np.sqrt(ALU.G * SECTION.J / (ALU.rho * SECTION.Ip)) / (2 * L),
    }
    for key, value in exact.items():
        tol = 1e-5 if key in ("Iy", "Iz") else 3e-3
        assert _closest(f, value) == pytest.approx(value, rel=tol), key


def test_rotated_beam_has_same_frequencies_and_rigid_modes():
    """A skew beam in a random orientation: same spectrum; K annihilates rigid-body motion."""
    rot = random_rotation(3)
    straight = beam_line(6, L)
    skew = FEModel()
    for nid, x in zip(straight.node_ids, straight.coordinates, strict=True):
        skew.add_node(nid, rot @ x + np.array([0.3, -1.0, 2.0]))
    for b in straight.beams:
        skew.add_beam(b.n1, b.n2, b.section, b.material, rot @ np.array(b.orientation))
    f0 = solve_modes(straight, 5000.0).frequencies_hz
    f1 = solve_modes(skew, 5000.0).frequencies_hz
    np.testing.assert_allclose(f1, f0, rtol=1e-9, atol=1e-6)
    K, _ = assemble(skew)
    R = rigid_body_modes(skew.coordinates)
    assert np.abs(K @ R).max() < 1e-12 * abs(K).max()


def test_beam_mass_matrix_total_mass():
    model = beam_line(5, L, section=BeamSection.rod(0.01))
    for kind in ("consistent", "lumped"):
        _, M = assemble(model, beam_mass=kind)
        R = rigid_body_modes(model.coordinates)
        expected = ALU.rho * np.pi * 0.01**2 * L
        np.testing.assert_allclose(np.diag(R.T @ M @ R)[:3], expected, rtol=1e-12)


def test_rod_section():
    s = BeamSection.rod(0.02)
    assert s.A == pytest.approx(np.pi * 4e-4)
    assert s.Iy == s.Iz == pytest.approx(np.pi * 0.02**4 / 4)
    assert s.J == pytest.approx(s.Ip)
