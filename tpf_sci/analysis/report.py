"""Tables of results in the thesis's units: Table 7.4 (with requirements), 7.1, 7.2, the Cmatrix.

Reports use nm for OPD, nrad for DWT and um for DBS (Table 4.1); the model works in SI.
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

from tpf_sci.design.vector import ConstantsVector
from tpf_sci.model.simulation import SimulationResult, TPFModel
from tpf_sci.thesis import TABLE_7_1, TABLE_7_2, TABLE_7_4, TABLE_7_4_OUTPUTS
from tpf_sci.vocabulary import (
    OUTPUTS,
    REPORT_UNITS,
    metric,
    report_requirements,
    report_scale,
    report_unit,
)

__all__ = [
    "cmatrix_text",
    "mass_json",
    "mass_text",
    "modes_json",
    "modes_text",
    "table_json",
    "table_text",
    "thesis_gap_text",
]

#: The named causes of the gap to the thesis and their size as measured on the nominal model
#: (notebooks ch7_performance, ch3_structure, modeling_choices); printed under Table 7.4.
GAP_CAUSES = (
    "Measured on the nominal model (notebooks/ch7_performance.ipynb): OPD 3-5x the thesis "
    "(OL OPD12 260.9 vs 62.14 nm), DWT 2.4-2.7x. Named causes, none tuned away:",
    "* OPD: along-baseline (x) motion of the nodes carrying the relay optics (folds, return "
    "optics, combiner) makes 75 % (OL) and 70 % (CL_ISO_ACS_SN_OC) of the OPD12 variance; the "
    "thesis gives neither its full Cmatrix nor where its relay optics attach.",
    "* DWT, DBS: telescope tilt set by the structure; our torsion modes are ~40 % stiffer than "
    "the thesis's 3.79 and 4.44 Hz (mount and standoff geometry unstated; ch3_structure.ipynb).",
    "* Choices the thesis leaves open (ACS roll-off, chief ray, tilt definition, sensor-noise "
    "corner, ACS torque path, wheel mounting) each move RMS by up to 10-40 % "
    "(notebooks/modeling_choices.ipynb); the unknown wheel orientation adds to it.",
)


def table_json(result: SimulationResult) -> dict[str, Any]:
    """Table 7.4 as ``{"units", "requirements", "models": {name: {output: rms}}}``."""
    return {
        "units": {m: unit for m, (unit, _) in REPORT_UNITS.items()},
        "requirements": report_requirements(result.model.constants),
        "models": {
            name: {o: r.rms[o] * report_scale(o) for o in OUTPUTS}
            for name, r in result.results.items()
        },
        "rms_error": {
            name: {o: r.rms_error[o] * report_scale(o) for o in OUTPUTS}
            for name, r in result.results.items()
        },
    }


def table_text(result: SimulationResult, outputs: tuple[str, ...] = OUTPUTS) -> str:
    """All variants x outputs with requirement and pass/fail marks, then the thesis comparison."""
    req = report_requirements(result.model.constants)
    head = f"{'model':<18}" + "".join(f"{o:>10}" for o in outputs)
    units = f"{'':<18}" + "".join(f"{'[' + report_unit(o) + ']':>10}" for o in outputs)
    lines = ["RMS performance (* = meets requirement)", head, units]
    for name, r in result.results.items():
        cells = []
        for o in outputs:
            value = r.rms[o] * report_scale(o)
            cells.append(f"{value:>9.4g}{'*' if value <= req[metric(o)] else ' '}")
        lines.append(f"{name:<18}" + "".join(cells))
    lines.append(f"{'requirement':<18}" + "".join(f"{req[metric(o)]:>9.4g} " for o in outputs))
    return "\n".join(lines) + "\n\n" + thesis_comparison(result) + "\n\n" + thesis_gap_text(result)


def thesis_gap_text(result: SimulationResult) -> str:
    """A few lines on the gap to the thesis: the range of ours / thesis in this run per output,
    then the named causes and their measured size (`GAP_CAUSES`)."""
    ratios = {o: [] for o in TABLE_7_4_OUTPUTS}
    for name, r in result.results.items():
        for o, theirs in zip(TABLE_7_4_OUTPUTS, TABLE_7_4.get(name, ()), strict=False):
            ratios[o].append(r.rms[o] * report_scale(o) / theirs)
    if not any(ratios.values()):
        return ""
    spans = ", ".join(f"{o} {min(v):.2g}-{max(v):.2g}x" for o, v in ratios.items() if v)
    lines = [f"Why ours differs from the thesis. This run: ours / thesis = {spans}."]
    if result.model.constants.f_max_hz < ConstantsVector().f_max_hz:
        lines.append(
            f"(this run stops at f_max_hz = {result.model.constants.f_max_hz:g} Hz, "
            "not the thesis's 278 Hz: its ratios are not a comparison)"
        )
    return "\n".join(textwrap.fill(x, 100, subsequent_indent="  ") for x in [*lines, *GAP_CAUSES])


def thesis_comparison(result: SimulationResult) -> str:
    """Our Table 7.4 outputs beside the thesis's values, with the ratio ours/thesis."""
    lines = ["Table 7.4: ours vs thesis (ratio ours/thesis); relative error estimate of ours"]
    lines.append(f"{'model':<18}" + "".join(f"{o:>30}" for o in TABLE_7_4_OUTPUTS))
    for name, r in result.results.items():
        if name not in TABLE_7_4:
            continue
        cells = []
        for o, theirs in zip(TABLE_7_4_OUTPUTS, TABLE_7_4[name], strict=True):
            ours = r.rms[o] * report_scale(o)
            err = r.rms_error[o] / r.rms[o] if r.rms[o] > 0 else np.nan
            cells.append(f"{ours:>9.4g} vs {theirs:<7.4g}({ours / theirs:4.2f}) {err:5.0e}")
        lines.append(f"{name:<18}" + "".join(f"{c:>30}" for c in cells))
    return "\n".join(lines)


def modes_json(model: TPFModel, n: int = 6) -> list[dict[str, Any]]:
    """First ``n`` flexible modes: number (1-based), frequency (Hz), description."""
    rows = model.mode_table[:n]
    return [{"mode": int(k), "frequency_hz": float(f), "description": d} for k, f, d in rows]


def modes_text(model: TPFModel, n: int = 6) -> str:
    """Table 7.1 beside ours."""
    lines = [f"{'mode':>4} {'ours [Hz]':>10} {'thesis [Hz]':>11}  ours / thesis description"]
    thesis = {k: (f, d) for k, f, d in TABLE_7_1}
    for row in modes_json(model, n):
        f_t, d_t = thesis.get(row["mode"], (float("nan"), "-"))
        lines.append(
            f"{row['mode']:>4} {row['frequency_hz']:>10.4f} {f_t:>11.4f}  "
            f"{row['description']} / {d_t}"
        )
    lines.append(
        f"modes below {model.constants.f_max_hz:g} Hz: {model.solution.modes.frequencies_hz.size}"
    )
    return "\n".join(lines)


def mass_json(model: TPFModel) -> dict[str, float]:
    """Table 7.2: mass per component, kg."""
    return {k.lower(): float(v) for k, v in model.mass_breakdown.items()}


def mass_text(model: TPFModel) -> str:
    """Table 7.2 beside ours."""
    lines = [f"{'component':<12}{'ours [kg]':>10}{'thesis [kg]':>12}"]
    for key, value in mass_json(model).items():
        lines.append(f"{key:<12}{value:>10.1f}{TABLE_7_2.get(key, float('nan')):>12.1f}")
    return "\n".join(lines)


def cmatrix_text(model: TPFModel, threshold: float = 1e-9) -> str:
    """Non-negligible Cmatrix entries, row by row, in SI (m/m, m/rad, rad/m, rad/rad)."""
    C = model.cmatrix
    lines = []
    scale = np.max(np.abs(C.matrix))
    for i, row in enumerate(C.rows):
        terms = [
            f"{C.matrix[i, j]:+.6g} {col}"
            for j, col in enumerate(C.columns)
            if abs(C.matrix[i, j]) > threshold * scale
        ]
        lines.append(f"{row}: " + " ".join(terms))
    return "\n".join(lines)
