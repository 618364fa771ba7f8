"""The vocabulary of the TPF SCI model: its outputs, their units, report scales, requirements.

One place for the names every module shares (the node DOF labels and units live one layer down,
in `models.dof`, since the subsystem models use them too):

* the 15 performance outputs (thesis eqs. 4.39-4.53) and their metric ``OPD``, ``DWT``, ``DBS``;
* SI unit of each metric (m, rad, m) and the report unit with its factor from SI (nm, nrad, um);
* the RMS requirements (thesis Table 4.1) and the sensor-noise levels (half of them, thesis 5.2),
  read from a `tpf_sci.design.vector.ConstantsVector`.

Standard library only, so that the command line can check names before it loads numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tpf_sci.design.vector import ConstantsVector

__all__ = [
    "METRICS",
    "OUTPUTS",
    "REPORT_UNITS",
    "SI_UNITS",
    "metric",
    "output_units",
    "report_requirements",
    "report_scale",
    "report_unit",
    "requirement",
    "requirements",
    "sensor_noise_level",
]

#: The 15 performance outputs (thesis eqs. 4.39-4.53), in the Cmatrix's row order.
OUTPUTS = (
    "OPD12", "OPD13", "OPD14",
    "DWTx12", "DWTy12", "DWTx13", "DWTy13", "DWTx14", "DWTy14",
    "DBSx12", "DBSy12", "DBSx13", "DBSy13", "DBSx14", "DBSy14",
)  # fmt: skip
#: Metrics: optical path difference, differential wavefront tilt, differential beam shear.
METRICS = ("OPD", "DWT", "DBS")
#: SI unit of each metric.
SI_UNITS = {"OPD": "m", "DWT": "rad", "DBS": "m"}
#: Report unit of each metric and its factor from SI.
REPORT_UNITS = {"OPD": ("nm", 1e9), "DWT": ("nrad", 1e9), "DBS": ("um", 1e6)}


def metric(output: str) -> str:
    """``OPD``, ``DWT`` or ``DBS`` of an output name; ValueError naming an unknown one."""
    if output[:3] not in METRICS:
        raise ValueError(f"unknown performance output {output!r}; outputs are {OUTPUTS}")
    return output[:3]


def output_units(output: str) -> str:
    """SI unit of a performance output: ``m`` for OPD and DBS, ``rad`` for DWT."""
    return SI_UNITS[metric(output)]


def report_unit(output: str) -> str:
    """Report unit of an output: ``nm``, ``nrad`` or ``um``."""
    return REPORT_UNITS[metric(output)][0]


def report_scale(output: str) -> float:
    """Factor from SI to the report unit of an output."""
    return REPORT_UNITS[metric(output)][1]


def _by_metric(constants: ConstantsVector, prefix: str) -> dict[str, float]:
    return {m: getattr(constants, f"{prefix}_{m.lower()}") for m in METRICS}


def requirement(constants: ConstantsVector, output: str) -> float:
    """RMS requirement on one output, SI (``constants.requirement_opd`` ...; Table 4.1)."""
    return _by_metric(constants, "requirement")[metric(output)]


def requirements(constants: ConstantsVector) -> dict[str, float]:
    """RMS requirement of each of the 15 outputs, SI."""
    return {name: requirement(constants, name) for name in OUTPUTS}


def report_requirements(constants: ConstantsVector) -> dict[str, float]:
    """RMS requirement per metric in report units (Table 4.1: nm, nrad, um)."""
    level = _by_metric(constants, "requirement")
    return {m: level[m] * REPORT_UNITS[m][1] for m in METRICS}


def sensor_noise_level(constants: ConstantsVector, output: str) -> float:
    """Sensor-noise RMS of one output, SI (``constants.sensor_noise_opd`` ...; thesis 5.2)."""
    return _by_metric(constants, "sensor_noise")[metric(output)]
