"""`models.structure.modal.modal_transfer` against the modal dynamic stiffness it inverts (the
closed-form band integrals of these modes are tested in ``tests/blocks/test_closed_form.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from models.structure.modal import modal_transfer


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
