"""Disturbance sources beside the wheels (issue 16 acceptance), on the reduced-size model: a new
source at a node the generator does not place, added through the public API alone, works with
the table, the per-source contributions, a block trade of its field and a Monte Carlo run; the
cryocooler worked example with exact tones."""

from __future__ import annotations

import numpy as np
import pytest

from blocks import FunctionSpectrum, Port, SourceBlock
from blocks.performance import analyze
from blocks.uncertainty import Uniform
from models.disturbances.cryocooler import Cryocooler
from models.dof import LOAD_LABELS, LOAD_UNITS
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import VariantError
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import SimulationOptions, build_model, run_simulation
from tpf_sci.model.sources import (
    DisturbanceSource,
    OptionalFilter,
    cryocooler_disturbance,
    source_contributions,
)
from tpf_sci.structure.spacecraft import build_spacecraft
from tpf_sci.studies.explore import Explorer
from tpf_sci.studies.explore_core import wiring_problem
from tpf_sci.studies.trades import block_sweep
from tpf_sci.studies.uncertainty import TPFUncertaintyModel
from tpf_sci.studies.uncertainty_report import run_uncertainty

DESIGN, CONSTANTS = small_model()
VARIANTS = ("OL", "CL_ISO_ACS_SN_OC")


# ----- the new source, through the public API (about 20 lines) --------------------------------
def delay_line(level: float) -> SourceBlock:
    """A delay-line reaction force: white along y, ``level`` N^2/Hz, 1-60 Hz."""

    def psd(f):
        inside = (f >= 1.0) & (f <= 60.0)
        return inside[:, None, None] * np.diag([0.0, level, 0.0, 0.0, 0.0, 0.0])[None]

    return SourceBlock(
        "odl",
        Port("loads", LOAD_LABELS, LOAD_UNITS),
        FunctionSpectrum(psd, 6, [1.0, 60.0], (1.0, 60.0)),
        parameters={"level": level},
        rebuild=lambda p: delay_line(p["level"]),
    )


def quarter_truss_node() -> int:
    """A truss node near x = baseline / 4: no critical point of the generator."""
    sc = build_spacecraft(DESIGN, CONSTANTS)
    ids = sc.node_groups["truss"]
    x = np.array([sc.model.coordinates[sc.model.node_index(i), 0] for i in ids])
    return int(ids[np.argmin(np.abs(x - CONSTANTS.baseline / 4))])


@pytest.fixture(scope="module")
def odl():
    node = quarter_truss_node()
    return DisturbanceSource("odl", node, lambda d, c: delay_line(1e-4), {"odl_level": "level"})


@pytest.fixture(scope="module")
def models(tmp_path_factory, odl):
    cache = tmp_path_factory.mktemp("fe")
    with_odl = run_simulation(
        DESIGN,
        CONSTANTS,
        variants=VARIANTS,
        cache_dir=cache,
        options=SimulationOptions(sources=(odl,)),
    )
    without = run_simulation(DESIGN, CONSTANTS, variants=VARIANTS, cache_dir=cache)
    return with_odl, without


def test_the_new_source_loads_its_node_and_adds_variance(models, odl):
    with_odl, without = models
    assert with_odl.model.plant.input_nodes == {
        "rwa": without.model.plant.input_nodes["rwa"],
        "odl": odl.node,
    }
    for v in VARIANTS:
        split = source_contributions(with_odl.model, v)
        total = with_odl.results[v].performance.variance
        np.testing.assert_allclose(split.total, total, rtol=1e-12)
        assert set(split.variance) == ({"rwa", "odl"} if v == "OL" else {"rwa", "sn", "odl"})
        # the sources are independent: removing the new one leaves the old model's variance
        # (on the same grid: the new source's band edges are breakpoints of the model's grid)
        old = analyze(without.model.variant(v), with_odl.model.grid).variance
        rest = sum(var for name, var in split.variance.items() if name != "odl")
        np.testing.assert_allclose(rest, old, rtol=1e-10)
        assert np.all(split.variance["odl"] > 0)
        assert sum(split.shares("OPD13").values()) == pytest.approx(1.0, abs=1e-12)


def test_a_block_trade_of_the_source_field(models):
    """block_sweep's RMS against analyze with the parameter set, its derivative against the
    variance being linear in the level."""
    model = models[0].model
    sweep = block_sweep(model, "OL", "odl_level", [5e-5, 2e-4])
    for k, level in enumerate(sweep.values):
        diagram = model.variant("OL")
        diagram.replace(diagram.block("odl").with_parameters(level=level))
        np.testing.assert_allclose(sweep.rms[k], analyze(diagram, model.grid).rms, rtol=1e-10)
    split = source_contributions(model, "OL")
    expected = split.variance["odl"] / 1e-4 / (2 * sweep.rms[1])  # d rms / d level at 2e-4
    np.testing.assert_allclose(sweep.d_rms[1], expected, rtol=1e-8)


def test_a_monte_carlo_run_with_the_source(models):
    """Same samples with and without the source: it only adds variance."""
    dists = {"modal_damping": Uniform(0.004, 0.006)}
    runs = [
        run_uncertainty(dists, 3, model=m.model, variant="OL", seed=1, with_first_order=False)
        for m in models
    ]
    for o in ("OPD12", "DWTy13"):
        assert np.all(runs[0].monte_carlo.outputs[o] > runs[1].monte_carlo.outputs[o])


def test_cryocooler_tones_are_exact_and_follow_the_drive_frequency(tmp_path):
    cryo = Cryocooler(drive_hz=30.0, amplitudes_n=(0.1, 0.05))
    opts = SimulationOptions(sources=(cryocooler_disturbance(cryo),))
    model = build_model(DESIGN, CONSTANTS, options=opts, cache_dir=tmp_path)
    ol = model.variant("OL")
    split = source_contributions(model, "OL")
    # |H(f0)|^2 A^2 / 2 by hand: the plant's response at the combiner through the Cmatrix
    plant, C = model.plant, model.cmatrix.matrix
    f0 = np.array([30.0, 60.0])
    H = np.einsum("ok,fk,ik->foi", plant.phi_out, plant.modal_terms(f0)[0], plant.phi_in)
    rows = [i for i, p in enumerate(plant.inputs) if p.name == "cryo"]
    assert rows
    cols = slice(6 * rows[0], 6 * rows[0] + 6)
    Hc = np.einsum("yo,fok->fyk", C, H[:, : C.shape[1], cols])[:, :, 0]  # x force
    expected = np.sum(np.abs(Hc) ** 2 * (np.array([0.1, 0.05]) ** 2 / 2)[:, None], axis=0)
    np.testing.assert_allclose(
        split.variance["cryo"], expected, rtol=1e-10, atol=1e-12 * expected.max()
    )
    cryo_alone = ol.variant(disable=["rwa"])
    moved = cryo_alone.copy()
    moved.replace(moved.block("cryo").with_parameters(drive_hz=31.0))
    ratio = analyze(moved, model.grid).variance / analyze(cryo_alone, model.grid).variance
    assert np.max(np.abs(ratio - 1)) > 0.01


# ----- a new optional filter block with its own variant token ---------------------------------
def test_an_optional_filter_with_its_own_token(tmp_path, odl):
    """An isolator under the delay line, token DLI: on in ``OL_DLI``, bypassed in ``OL``."""
    from models.filters import Isolator

    ports = [Port(n, LOAD_LABELS, LOAD_UNITS) for n in ("u", "y")]
    dli = OptionalFilter(
        "dli", "DLI", "odl", lambda d, c: Isolator("dli", *ports, 0.5, 0.7), {"dli_hz": "corner_hz"}
    )
    opts = SimulationOptions(sources=(odl,), filters=(dli,))
    variants = ["OL", "OL_DLI", "CL_ISO_ACS_SN_OC_DLI"]
    res = run_simulation(DESIGN, CONSTANTS, variants=variants, options=opts, cache_dir=tmp_path)
    model = res.model
    on, off = source_contributions(model, "OL_DLI"), source_contributions(model, "OL")
    np.testing.assert_allclose(on.variance["rwa"], off.variance["rwa"], rtol=1e-12)
    assert np.all(on.variance["odl"] < off.variance["odl"])
    assert "dli" in model.variant("CL_ISO_ACS_SN_OC_DLI").block_names
    assert "dli" not in model.variant("CL_ISO_ACS_SN_OC").block_names
    sweep = block_sweep(model, "OL_DLI", "dli_hz", [0.5])
    np.testing.assert_allclose(sweep.rms[0], res.results["OL_DLI"].performance.rms, rtol=1e-10)
    with pytest.raises(VariantError, match="OL_DLI_ISO"):
        model.variant("OL_DLI_ISO")
    with pytest.raises(DesignError, match="token"):
        OptionalFilter("x", "x1", "optics", lambda d, c: None)


def test_the_modal_core_refuses_another_source_and_the_studies_use_the_engine(models):
    """The explorer's core composes the wheels and the sensor noise only: a model with another
    source is refused by name by the explorer, and a study sample falls back to the engine."""
    with_odl, without = models
    assert wiring_problem(without.model.full) is None
    assert "'odl'" in wiring_problem(with_odl.model.full)
    with pytest.raises(DesignError, match="'odl'"):
        Explorer(with_odl.model, structural=False)
    params = {"modal_damping": 0.005}
    core = TPFUncertaintyModel(variant="OL")(params, with_odl.model)
    assert core == TPFUncertaintyModel(variant="OL", evaluator="engine")(params, with_odl.model)
