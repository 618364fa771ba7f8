"""`models.structure.modal.modal_transfer` against the modal dynamic stiffness it inverts (the
closed-form band integrals of these modes are tested in ``tests/blocks/test_closed_form.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from models.structure.modal import modal_transfer, modal_transfer_derivative


@pytest.fixture(scope="module")
def plant():
    """12 modes 0.5-60 Hz (two nearly coincident), damping 0.1-5 %."""
    rng = np.random.default_rng(3)
    f = np.sort(np.r_[rng.uniform(0.5, 60, 10), 17.0, 17.02])
    return 2 * np.pi * f, rng.uniform(0.001, 0.05, f.size)


def test_modal_transfer_inverts_the_modal_dynamic_stiffness(plant):
    omega, zeta = np.r_[0.0, plant[0]], np.r_[0.0, plant[1]]  # with a rigid-body mode
    f = np.geomspace(1e-3, 1e3, 301)
    g = modal_transfer(omega, zeta, f)
    w = 2 * np.pi * f[:, None]
    stiffness = omega**2 - w**2 + 2j * zeta * omega * w
    np.testing.assert_allclose(g * stiffness, 1.0, rtol=1e-14, atol=0)
    first = modal_transfer(omega, zeta, f, modes_first=True)
    assert first.flags.c_contiguous and first.shape == (omega.size, f.size)
    np.testing.assert_array_equal(first, g.T)


@pytest.mark.parametrize("which", ["d_eigenvalue", "d_omega", "d_zeta"])
def test_modal_transfer_derivative_matches_central_differences(plant, which):
    """Each term of the derivative against a central difference of `modal_transfer` in that
    quantity alone (the eigenvalue w^2 in the stiffness, w in the damping term, zeta)."""
    omega, zeta = plant
    f = np.geomspace(0.1, 100.0, 401)
    step = {"d_eigenvalue": 1e-6 * omega**2, "d_omega": 1e-6 * omega, "d_zeta": 1e-6 * zeta}[which]
    w = 2 * np.pi * f[:, None]

    def g_of(h: float) -> np.ndarray:
        lam = omega**2 + (h * step if which == "d_eigenvalue" else 0)
        om = omega + (h * step if which == "d_omega" else 0)
        z = zeta + (h * step if which == "d_zeta" else 0)
        return 1.0 / (lam - w**2 + 2j * z * om * w)

    fd = (g_of(1.0) - g_of(-1.0)) / 2
    g = modal_transfer(omega, zeta, f)
    exact = modal_transfer_derivative(g, omega, zeta, f, **{which: step})
    np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
