"""The vocabulary module: outputs, units, report scales, requirements (thesis Table 4.1)."""

import subprocess
import sys

import pytest

from tpf_sci.design.vector import ConstantsVector
from tpf_sci.vocabulary import (
    OUTPUTS,
    metric,
    output_units,
    report_requirements,
    report_scale,
    report_unit,
    requirement,
    requirements,
    sensor_noise_level,
)


def test_outputs_are_three_opd_six_dwt_six_dbs_per_baseline_pair():
    assert len(OUTPUTS) == len(set(OUTPUTS)) == 15
    assert [metric(o) for o in OUTPUTS] == ["OPD"] * 3 + ["DWT"] * 6 + ["DBS"] * 6
    assert {o[-2:] for o in OUTPUTS} == {"12", "13", "14"}


def test_units_and_report_scales():
    assert [output_units(o) for o in ("OPD13", "DWTy12", "DBSx14")] == ["m", "rad", "m"]
    assert [report_unit(o) for o in ("OPD13", "DWTy12", "DBSx14")] == ["nm", "nrad", "um"]
    assert [report_scale(o) for o in ("OPD13", "DWTy12", "DBSx14")] == [1e9, 1e9, 1e6]


def test_requirements_are_table_4_1_and_the_sensor_noise_thesis_5_2():
    c = ConstantsVector()
    assert report_requirements(c) == pytest.approx({"OPD": 1.01, "DWT": 50.81, "DBS": 1.59})
    assert requirement(c, "DWTx13") == pytest.approx(50.81e-9)
    assert requirements(c) == {o: requirement(c, o) for o in OUTPUTS}
    noise = {"OPD": 0.505e-9, "DWT": 25.4e-9, "DBS": 0.795e-6}  # about half the requirements
    assert {o: sensor_noise_level(c, o) for o in OUTPUTS} == {o: noise[o[:3]] for o in OUTPUTS}
    assert requirement(ConstantsVector(requirement_dbs=2e-6), "DBSy12") == 2e-6


def test_unknown_output_is_named():
    with pytest.raises(ValueError, match="'PL12'"):
        metric("PL12")


def test_vocabulary_loads_no_numerical_package():
    script = "import sys, tpf_sci.vocabulary; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
