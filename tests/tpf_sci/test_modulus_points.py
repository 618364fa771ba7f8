"""Variant modulus study on the reduced basis (small model): against full re-analyses, identical
on serial and 2-worker backends, and the ``modulus-study`` command."""

from __future__ import annotations

import csv
import importlib
import json
import subprocess
import sys

import numpy as np
import pytest

from blocks.execution import ProcessBackend, SerialBackend
from blocks.freqgrid import frequency_grid
from blocks.performance import analyze
from tpf_sci.cli.main import main
from tpf_sci.design.vector import DesignError, save_design
from tpf_sci.model.integrated import OUTPUTS, select_variant
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model, run_simulation
from tpf_sci.model.variants import MODEL_NAMES
from tpf_sci.studies.lattice import GridLattice, LatticeSpectrum, on_lattice
from tpf_sci.studies.trades import scaled
from tpf_sci.studies.trades.modulus_points import (
    ModulusData,
    ModulusPoint,
    study_lattice,
    variant_modulus_study,
)
from tpf_sci.studies.uncertainty import ReanalysisData

VARIANT = "CL_ISO_ACS_SN_OC"
DESIGN, CONSTANTS = small_model()


@pytest.fixture(scope="module")
def shared(cache):
    model = build_model(DESIGN, CONSTANTS, cache_dir=cache)
    return ModulusData.from_reanalysis(ReanalysisData.build(model, cache_dir=cache))


@pytest.mark.parametrize("scale", [0.8, 1.15])
def test_point_matches_a_full_reanalysis(shared, cache, scale):
    point = ModulusPoint(VARIANT)(scale, shared)
    d, c = scaled(DESIGN, CONSTANTS, "truss_modulus", scale)
    ref = run_simulation(d, c, variants=[VARIANT], cache_dir=cache)  # new FE solve, own grid
    rms = np.array([ref.rms(VARIANT, o) for o in OUTPUTS])
    assert np.max(np.abs(point["rms"] / rms - 1)) < 2e-3
    assert point["first_hz"] == pytest.approx(ref.model.first_flexible_hz, rel=1e-5)


@pytest.mark.parametrize("variant", MODEL_NAMES)
def test_core_evaluator_equals_the_engine(shared, variant):
    """The default evaluator (the plant's modal terms, `variant_psd`) gives the engine's RMS to
    rounding for every Table 7.3 variant, on the point's own grid and on the study lattice."""
    lattice = study_lattice(shared, [0.8, 1.2], variant)
    for on in (None, lattice):
        core = ModulusPoint(variant, on)(0.9, shared)["rms"]
        engine = ModulusPoint(variant, on, "engine")(0.9, shared)["rms"]
        np.testing.assert_allclose(core, engine, rtol=1e-12, atol=0)


def test_an_unknown_evaluator_is_refused_by_name():
    with pytest.raises(DesignError, match="evaluator must be one of"):
        ModulusPoint(VARIANT, evaluator="fast")


def test_study_is_identical_on_serial_and_two_workers(shared):
    scales = np.linspace(0.8, 1.2, 4)
    first = variant_modulus_study(shared, scales, VARIANT, SerialBackend(), chunk_size=2)
    again = variant_modulus_study(shared, scales, VARIANT, SerialBackend(), chunk_size=2)
    with ProcessBackend(2) as backend:
        workers = variant_modulus_study(shared, scales, VARIANT, backend, chunk_size=2)
    assert first.rms.shape == (4, len(OUTPUTS)) and first.output_names == OUTPUTS
    for other in (again, workers):
        np.testing.assert_array_equal(other.rms, first.rms)
        np.testing.assert_array_equal(other.first_hz, first.first_hz)
    # a stiffer truss raises the first mode
    assert np.all(np.diff(first.first_hz) > 0)


def test_command_json_csv_progress_and_throughput(tmp_path, cache, capsys):
    design = tmp_path / "small.toml"
    save_design(design, DESIGN, CONSTANTS)
    out = tmp_path / "study.csv"
    argv = [
        "modulus-study",
        "--points",
        "3",
        "--range",
        "0.9",
        "1.1",
        "--json",
        "--out",
        str(out),
        "--design",
        str(design),
        "--cache",
        str(cache),
        "--chunk-size",
        "1",
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["scales"] == pytest.approx([0.9, 1.0, 1.1])
    assert np.shape(data["rms"]) == (3, 15) and data["outputs"] == list(OUTPUTS)
    rows = list(csv.reader(out.open()))
    assert rows[0][:3] == ["scale", "first_hz", "OPD12_nm"] and len(rows) == 4
    assert float(rows[2][2]) == pytest.approx(1e9 * data["rms"][1][0], rel=1e-9)
    err = captured.err.splitlines()
    assert sum("3/3" in line or "1/3" in line or "2/3" in line for line in err) == 3  # per step
    assert "modulus-study: 3 points in" in err[-1] and err[-1].endswith("points/s")


#: Usage errors of modulus-study, then the heavy packages loaded.
_LIGHT_SCRIPT = """
import sys
from tpf_sci.cli.main import main

for argv in (["modulus-study", "--points", "0"], ["modulus-study", "--range", "1.2", "0.8"],
             ["modulus-study", "--range", "0", "1"], ["modulus-study", "--variant", "CL_FOO"],
             ["modulus-study", "--out", "/nonexistent/dir/x.csv"],
             ["modulus-study", "--backend", "cluster"], ["modulus-study", "--help"]):
    try:
        print(main(argv))
    except SystemExit as exc:
        print(exc.code)
heavy = {"numpy", "scipy", "matplotlib", "control", "dask", "distributed", "networkx", "tqdm",
         "blocks", "models"}
print(sorted({m.split(".")[0] for m in sys.modules} & heavy))
"""


def test_usage_errors_are_one_line_before_the_numerical_stack():
    proc = subprocess.run(
        [sys.executable, "-c", _LIGHT_SCRIPT], capture_output=True, text=True, check=True
    )
    lines = proc.stdout.strip().splitlines()
    assert lines[-1] == "[]"
    assert [line for line in lines if line in ("0", "2")] == ["2"] * 6 + ["0"]
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == 6 and all(e.startswith("tpf-sci: error: ") for e in errors)
    for needle in (
        "--points must be >= 1",
        "--range must be 0 < LO <= HI",
        "CL_FOO",
        "does not exist",
        "unknown backend",
    ):
        assert sum(needle in e for e in errors) >= 1, needle


@pytest.mark.parametrize(
    ("argv", "target", "needle"),
    [
        (
            ["sweep", "truss_modulus", "6e10", "8e10", "3"],
            "tpf_sci.cli.run_sweep.cmd_sweep",
            "sweep: 3 points in",
        ),
        (
            ["uncertainty", "--samples", "7"],
            "tpf_sci.cli.run_uncertainty.uncertainty_main",
            "uncertainty: 7 points in",
        ),
    ],
)
def test_sweep_and_uncertainty_print_throughput(monkeypatch, capsys, argv, target, needle):
    module, name = target.rsplit(".", 1)
    calls = []
    monkeypatch.setattr(importlib.import_module(module), name, calls.append)
    assert main(argv) == 0 and len(calls) == 1
    line = capsys.readouterr().err.splitlines()[-1]  # after any progress lines
    assert line.startswith(needle) and line.endswith("points/s")


def test_shared_lattice_grid_and_spectra(shared):
    """A point's grid on the study lattice: the lattice's graded points inside the point's own
    band plus its ends; the tabulated spectra equal the originals there and off the lattice;
    the RMS agrees with the point's own grid within that grid's error estimate."""
    scales = np.linspace(0.8, 1.2, 5)
    lattice = study_lattice(shared, scales, VARIANT)
    own_point, lattice_point = ModulusPoint(VARIANT), ModulusPoint(VARIANT, lattice)
    full, _ = own_point.diagram(0.9, shared)
    own = frequency_grid(full, points_per_bandwidth=shared.model.options.points_per_bandwidth)
    tabulated = on_lattice(full, lattice, [b.name for b in full.sources])
    grid = lattice.grid(tabulated)
    assert (grid.f_hz[0], grid.f_hz[-1]) == (own.f_hz[0], own.f_hz[-1])
    assert np.all(np.isin(grid.f_hz[1:-1], lattice.lattice(full).f_hz))
    off = np.array([0.37, 1.2345, 7.77])
    for src in full.sources:
        table = tabulated.block(src.name).spectrum
        assert isinstance(table, LatticeSpectrum) and table is not src.spectrum
        assert table.diagonal == (src.name == "sn")  # independent noise channels: the diagonal
        np.testing.assert_array_equal(table(grid.f_hz), src.spectrum(grid.f_hz))
        np.testing.assert_array_equal(table(off), src.spectrum(off))
        for f in (grid.f_hz, off):  # the auto-spectra read from the table (or not)
            auto = np.einsum("fii->fi", src.spectrum(f)).real
            np.testing.assert_array_equal(table.auto_psd(f), auto)
    perf = analyze(select_variant(full, VARIANT), own, check_stability=False)
    on = lattice_point(0.9, shared)["rms"]
    assert np.all(np.abs(on - perf.rms) <= perf.rms_error_grid) and np.any(on != perf.rms)
    with pytest.raises(DesignError, match="outside the lattice"):
        GridLattice(1.0, 10.0, 1e-3, 4.0).grid(full)


def test_a_core_wired_otherwise_goes_to_the_engine(cache):
    """The ACS torques joining after the isolator: the core does not apply (named), and a
    modulus point evaluated with the core asked for gives the engine's numbers."""
    from tpf_sci.model.integrated import IntegratedOptions
    from tpf_sci.model.simulation import SimulationOptions
    from tpf_sci.studies.explore_core import variant_rms, wiring_problem

    options = SimulationOptions(integrated=IntegratedOptions(acs_through_isolator=False))
    model = build_model(DESIGN, CONSTANTS, options=options, cache_dir=cache)
    assert "'plant' must be driven by" in wiring_problem(model.full)
    core = variant_rms(model.full, model.grid, VARIANT)
    engine = analyze(select_variant(model.full, VARIANT), model.grid, check_stability=False)
    np.testing.assert_array_equal(core, engine.rms)
