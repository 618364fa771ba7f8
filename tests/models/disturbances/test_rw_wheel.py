"""Wheel harmonic tables: packaged data, loading, validation."""

import numpy as np
import pytest

from models.disturbances.errors import DisturbanceError
from models.disturbances.wheel import HarmonicTable, ithaco_e_wheel, load_wheel_model

GOOD = """
model = "test wheel"
speed_unit = "rpm"
[radial_force]
unit = "N/rpm^2"
h = [1.0, 2.0]
C = [1e-8, 2e-8]
[axial_force]
unit = "N/rpm^2"
h = [1.0]
C = [3e-8]
[radial_torque]
unit = "N*m/rpm^2"
h = [1.5]
C = [4e-8]
"""


def test_ithaco_table_matches_reference_values():
    w = ithaco_e_wheel()
    assert len(w.radial_force.h) == 10
    assert len(w.axial_force.h) == 9
    assert len(w.radial_torque.h) == 10
    assert w.axial_force.C[3] == 8.36e-09
    # fundamental = static imbalance 0.716 g cm through C = (2 pi / 60)^2 U (source comment)
    U = 0.716e-3 * 1e-2
    assert w.radial_force.C[0] == pytest.approx((2 * np.pi / 60) ** 2 * U, rel=1e-3)
    U_dyn = 29.536e-3 * 1e-4
    assert w.radial_torque.C[0] == pytest.approx((2 * np.pi / 60) ** 2 * U_dyn, rel=1e-3)
    assert w.h_max == 6.39


def test_load_from_file(tmp_path):
    p = tmp_path / "w.toml"
    p.write_text(GOOD)
    w = load_wheel_model(p)
    assert w.name == "test wheel"
    assert w.radial_force.amplitudes(100.0) == pytest.approx([1e-4, 2e-4])
    assert w.radial_torque.frequencies(600.0) == pytest.approx([15.0])


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("C = [1e-8, 2e-8]", "C = [1e-8]", "equal lengths"),
        ("h = [1.0, 2.0]", "h = [1.0, -2.0]", r"radial_force.h\[1\] must be > 0"),
        ("C = [3e-8]", "C = [0.0]", r"axial_force.C\[0\] must be > 0"),
        ('unit = "N*m/rpm^2"', 'unit = "N/rpm^2"', "radial_torque.unit"),
        ('speed_unit = "rpm"', 'speed_unit = "rad/s"', "speed_unit"),
        ("[axial_force]", "[axial]", r"missing table \[axial_force\]"),
    ],
)
def test_bad_files_give_clear_errors(tmp_path, old, new, message):
    p = tmp_path / "w.toml"
    p.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(DisturbanceError, match=message):
        load_wheel_model(p)


def test_table_rejects_unequal_lengths_directly():
    with pytest.raises(ValueError, match="equal lengths, got 2 and 1"):
        HarmonicTable("radial_force", (1.0, 2.0), (1e-8,), "N/rpm^2")
