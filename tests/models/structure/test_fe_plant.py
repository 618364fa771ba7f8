"""ModalPlant block: diagonal response against python-control on its own state space."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from fe_helpers import beam_line

from models.structure import solve_modes
from models.structure.plant import ModalPlant


@pytest.fixture(scope="module")
def modes():
    model = beam_line(8, 2.0)
    return solve_modes(model, 3000.0)  # free-free: 6 rigid modes kept


@pytest.fixture(scope="module")
def plant(modes):
    return ModalPlant("plant", modes, {"u": 1, "v": (5, "26")}, {"tip": 9, "mid": (5, "3")}, 0.01)


def test_ports(plant, modes):
    assert plant.n_inputs == 8 and plant.n_outputs == 7
    assert plant.input_port("v").labels == ("Fy", "Tz")
    assert plant.output_port("mid").labels == ("z",)
    assert plant.output_port("tip").units[3] == "rad"
    np.testing.assert_array_equal(plant.natural_frequencies_hz[:6], 0.0)
    assert plant.modes is modes


def test_response_equals_control_frequency_response(plant):
    f = np.geomspace(0.3, 2500.0, 40)
    sys = plant.statespace()
    assert sys.nstates == 2 * plant.modes.n_modes
    ref = ct.frequency_response(sys, 2 * np.pi * f)
    ours = plant.response(f)
    ref_arr = np.moveaxis(
        np.asarray(ref.complex).reshape(plant.n_outputs, plant.n_inputs, -1), -1, 0
    )
    # relative to the output row and input column scales at each frequency (entries that are
    # zero by symmetry are roundoff in both and are compared on that scale)
    mag = np.abs(ref_arr)
    scale = np.sqrt(mag.max(axis=2, keepdims=True) * mag.max(axis=1, keepdims=True))
    # measured 2.5e-15 with the scaled states (w q, q'), 5.8e-12 with (q, q')
    assert np.max(np.abs(ours - ref_arr) / scale) < 1e-13


def test_mode_contributions_sum_to_response(plant):
    f = np.array([1.0, 37.0, 400.0])
    parts = plant.mode_contributions(f)
    assert parts.shape == (3, plant.modes.n_modes, plant.n_outputs, plant.n_inputs)
    H = plant.response(f)
    tol = 1e-12 * np.abs(H).max()
    np.testing.assert_allclose(parts.sum(axis=1), H, rtol=1e-12, atol=tol)
    g, C, B = plant.modal_terms(f)
    np.testing.assert_allclose(np.einsum("ok,fk,ki->foi", C, g, B), H, rtol=1e-12, atol=tol)


def test_damping_derivative_and_rebuild(plant, modes):
    f = np.array([5.0, 80.0, 600.0])
    h = 1e-7
    numeric = (
        plant.with_parameters(zeta=0.01 + h).response(f)
        - plant.with_parameters(zeta=0.01 - h).response(f)
    ) / (2 * h)
    analytic = plant.response_derivative(f, "zeta")
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * np.abs(analytic).max())
    per_mode = ModalPlant("p2", modes, {"u": 1}, {"y": 9}, np.full(modes.n_modes, 0.02))
    assert per_mode.parameters == {}
    np.testing.assert_allclose(per_mode.damping_ratios, 0.02)
    with pytest.raises(ValueError, match="damping"):
        ModalPlant("p3", modes, {"u": 1}, {"y": 9}, [0.01, 0.02])
    with pytest.raises(ValueError, match="node 77"):
        ModalPlant("p4", modes, {"u": 77}, {"y": 9}, 0.01)
